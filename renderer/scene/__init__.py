"""Plain-data scene model shared by the USD and JSON loaders (see DESIGN.md)."""
from .model import (BLINN_PHONG, CYLINDER, DISK, DISTANT, DOME, PHONG, RECT, SPHERE, Camera, DomeSettings, IesSettings,
                    Instance, InstanceGroup, Light, Material, Mesh, Scene, ShadowSettings, Texture,
                    TextureImage, collection_link, in_collection)
from .track import HELD, LINEAR, Track

__all__ = ["BLINN_PHONG", "CYLINDER", "DISK", "DISTANT", "DOME", "PHONG", "RECT", "SPHERE", "Camera", "DomeSettings",
           "IesSettings", "Instance", "InstanceGroup", "Light", "Material", "Mesh", "Scene", "ShadowSettings", "Texture",
           "TextureImage", "collection_link", "in_collection",
           "HELD", "LINEAR", "Track"]
