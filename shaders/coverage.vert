// MSAA coverage pass (renderer/gl/msaa.py): the main pass's vertex stage, compiled without the
// variant's extra outputs (only INSTANCED may be defined), so that its triangles are the main pass's.
#include "surface.vert"
