"""The Scene: plain, time-sampled data that both loaders produce and every later stage reads.

No GL, no USD, no JSON in here. Units are metres, +Y is up, matrices are 4x4 float64 for column
vectors (p' = M @ p); the loaders convert to these conventions once.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property
from typing import Any, Iterable

import numpy as np

from .track import Track

# Light kinds, also the integer codes the shaders use (shaders/include/lights.glsl).
DISTANT, SPHERE, RECT, DISK, DOME = "distant", "sphere", "rect", "disk", "dome"
CYLINDER = "cylinder"

BLINN_PHONG, PHONG = "blinn-phong", "phong"


def _const(value: Any) -> Track:
    return Track.constant(value)


def _track(value: Any):
    return field(default_factory=lambda: _const(value))


@dataclass
class Mesh:
    """Indexed triangles with one normal per vertex (face-varying data is split by the loader)."""

    name: str
    points: np.ndarray  # (N, 3) float64, object space, metres
    normals: np.ndarray  # (N, 3) float64, unit length
    triangles: np.ndarray  # (M, 3) int32
    colors: np.ndarray | None = None  # (N, 3) displayColor per vertex, multiplying the diffuse colour
    # GeomSubsets: (first triangle, triangle count) of each part; part k draws with the instance's
    # ``part_materials[k]``. Empty: the whole mesh is one part.
    parts: tuple[tuple[int, int], ...] = ()
    # Texture coordinates (the primvar a textured material's UsdPrimvarReader_float2 names) and
    # tangents (xyz, handedness w) computed from them, per vertex; None where no texture reads them.
    uvs: np.ndarray | None = None  # (N, 2)
    tangents: np.ndarray | None = None  # (N, 4)

    @cached_property
    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Object-space box; cached, as every frame's draw order and clipping range read it."""
        return self.points.min(axis=0), self.points.max(axis=0)


# UsdUVTexture wrap modes and outputs (docs/textures.md); the shaders use the index of each.
WRAPS = ("repeat", "mirror", "clamp", "black")
CHANNELS = ("rgb", "r", "g", "b", "a")


@dataclass(frozen=True)
class TextureImage:
    """One image a texture reads: a file, or the tiles of a ``<UDIM>`` path, decoded in one colour
    space. ``digest`` hashes the files' contents and the colour space, so two paths holding the
    same bytes are one image on the GPU (renderer/gl/textures.py)."""

    tiles: tuple[tuple[int, str], ...]  # (UDIM tile number, or 0 for a single file; file path)
    sizes: tuple[tuple[int, int], ...]  # (width, height) of each tile, from the file headers
    srgb: bool  # decode the RGB channels with the sRGB transfer curve (sourceColorSpace resolved)
    eight_bit: bool  # every tile is 8 bits per channel (kept 8-bit on the GPU)
    digest: str

    @property
    def udim_grid(self) -> tuple[int, int]:
        """(columns, rows) of UDIM tiles, 1001 at the bottom left; (1, 1) for a single file."""
        if self.tiles[0][0] == 0:
            return 1, 1
        return (max((t - 1001) % 10 for t, _ in self.tiles) + 1, max((t - 1001) // 10 for t, _ in self.tiles) + 1)

    @property
    def tile_size(self) -> tuple[int, int]:
        """Each tile's size on the GPU before any budget downsampling: the largest tile's."""
        return max(w for w, _ in self.sizes), max(h for _, h in self.sizes)


@dataclass(frozen=True)
class Texture:
    """A UsdUVTexture driving one material input: value = texel * scale + bias, of ``channel``,
    at st' = st_transform @ (st, 1) (UsdTransform2d), wrapped by ``wrap`` (s, t)."""

    image: TextureImage
    where: str  # the UsdUVTexture prim, for messages
    channel: str = "rgb"  # one of CHANNELS
    wrap: tuple[str, str] = ("repeat", "repeat")
    scale: tuple[float, float, float, float] = (1.0, 1.0, 1.0, 1.0)
    bias: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)
    st_transform: tuple[tuple[float, float, float], ...] = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0))  # 2x3 affine
    primvar: str = "st"  # the texture-coordinate primvar (UsdPrimvarReader_float2 inputs:varname)


# Material inputs a texture may drive: Material field -> UsdPreviewSurface input name.
TEXTURED_INPUTS = {"diffuse_color": "diffuseColor", "emissive_color": "emissiveColor", "roughness": "roughness",
                   "metallic": "metallic", "specular_color": "specularColor", "opacity": "opacity",
                   "occlusion": "occlusion", "normal": "normal"}


@dataclass
class Material:
    """UsdPreviewSurface inputs Luces uses, with the spec's defaults."""

    name: str = "default"
    diffuse_color: Track = _track((0.18, 0.18, 0.18))
    specular_color: Track = _track((0.0, 0.0, 0.0))
    use_specular_workflow: bool = False
    metallic: Track = _track(0.0)
    roughness: Track = _track(0.5)
    emissive_color: Track = _track((0.0, 0.0, 0.0))
    opacity: Track = _track(1.0)
    shaders: dict[str, Any] = field(default_factory=dict)  # "surface" -> its ShaderBinding (renderer/usershaders)
    textures: dict[str, Texture] = field(default_factory=dict)  # a TEXTURED_INPUTS key -> its texture
    # A MeshLightAPI gprim's own material: its surface also shows this light's radiance (the light of
    # its rect emitters, renderer/lighting/mesh_lights.py), whatever a script does to that light.
    emitted_by: str | None = None


@dataclass
class Instance:
    """One placement of a mesh: the prim that owns it, its world transform and material."""

    path: str
    mesh: int  # index into Scene.meshes
    material: int  # index into Scene.materials
    transform: Track  # (4, 4) object-to-world
    visible: Track = _track(True)
    double_sided: bool = False
    cast_shadows: bool = True
    part_materials: tuple[int, ...] = ()  # one material per part of the mesh (Mesh.parts)


@dataclass(frozen=True)
class InstanceGroup:
    """Instances of one prototype gprim that one PointInstancer places: the same mesh, materials
    and flags, so the GL may draw them in one instanced call (renderer/gl/geometry.py). Their
    Instances stay what every stage reads; a group only says they may be drawn together."""

    path: str  # the PointInstancer prim
    members: tuple[int, ...]  # indices into Scene.instances, two or more


@dataclass
class Camera:
    """A UsdGeom camera. Apertures and their offsets are in mm for a perspective camera, in tenths
    of a metre for an orthographic one (renderer/scene/camera.py)."""

    path: str
    transform: Track  # camera-to-world; the camera looks down its -Z, +Y up
    focal_length: Track = _track(50.0)
    horizontal_aperture: Track = _track(20.955)
    vertical_aperture: Track = _track(15.2908)
    horizontal_aperture_offset: Track = _track(0.0)
    vertical_aperture_offset: Track = _track(0.0)
    projection: str = "perspective"  # or "orthographic"
    exposure: Track = _track(0.0)  # stops
    exposure_iso: Track = _track(100.0)
    exposure_time: Track = _track(1.0)  # seconds
    exposure_f_stop: Track = _track(1.0)
    exposure_responsivity: Track = _track(1.0)
    near: float = 0.1  # metres
    far: float = 1.0e4
    framing: bool = False  # made by the loader for a stage without a camera


@dataclass
class ShadowSettings:
    """UsdLux ShadowAPI plus Luces' ``luces:shadow:*`` knobs."""

    enable: Track = _track(True)
    color: Track = _track((0.0, 0.0, 0.0))
    distance: Track = _track(-1.0)
    falloff: Track = _track(-1.0)
    falloff_gamma: Track = _track(1.0)
    resolution: int = 1024
    bias: float = 1.0
    normal_offset: float = 1.0
    filter: str = "auto"  # renderer/shadows/settings.py, drawn_filter
    kernel: int = 1
    cascades: int = 0  # distant lights: maps along the view depth; 0: the plan chooses
    cascade_split_lambda: float = 0.75
    contact: float = 0.0  # contact-shadow march length (m); 0: off


@dataclass
class DomeSettings:
    """What a DomeLight lights with: a lat-long texture or SH coefficients (``luces:sh:*``).

    Neither given: a constant dome of the light's colour (the ambient term, no SH code).
    ``radiance_sh`` is filled by renderer/lighting/environment.py: radiance coefficients of the
    environment at unit intensity in the dome's local frame.
    """

    texture: str | None = None
    texture_format: str = "automatic"  # UsdLux inputs:texture:format (renderer/lighting/envmap.py)
    pole_axis: str = "scene"  # UsdLux poleAxis: scene, Y or Z
    coefficients: np.ndarray | None = None  # authored (n, 3) radiance coefficients
    order: int = 2
    extract_sun: bool = False
    shadowed: bool = False
    per_vertex: bool = False
    stage_up: str = "Y"  # the file's up axis, for poleAxis = "scene"
    radiance_sh: np.ndarray | None = None  # in the map's own frame (pole rotation not applied)


@dataclass(frozen=True)
class IesSettings:
    """UsdLux ShapingAPI ``shaping:ies:*``: the profile file (resolved path), its angle scale and
    normalize switch; ``profile`` is the parsed file (renderer/lighting/ies.py), read by the loader."""

    file: str = ""
    angle_scale: float = 0.0
    normalize: bool = False
    profile: Any = None

    def table(self) -> Any:
        """The (vertical, horizontal) float32 table that multiplies the light's emission."""
        return self.profile.table(self.angle_scale, self.normalize)

    def describe(self) -> str:
        """The profile and how it is applied, in one line."""
        scale = f", angleScale {self.angle_scale:g}" if self.angle_scale else ""
        return f"{self.profile.describe()}{scale}{', normalized' if self.normalize else ''}"


# A light's linking collection (includes, excludes, includeRoot); None links everything.
Link = tuple[tuple[str, ...], tuple[str, ...], bool] | None


@dataclass
class Light:
    """One UsdLux light. Radiometric inputs are kept as authored; renderer/scene/radiometry.py
    turns them into emitted quantities."""

    path: str
    kind: str
    transform: Track  # light-to-world; lights emit along their -Z
    intensity: Track = _track(1.0)
    exposure: Track = _track(0.0)
    color: Track = _track((1.0, 1.0, 1.0))
    enable_color_temperature: Track = _track(False)
    color_temperature: Track = _track(6500.0)
    normalize: bool = False
    diffuse: Track = _track(1.0)
    specular: Track = _track(1.0)
    visible: Track = _track(True)
    radius: Track = _track(0.5)  # sphere, disk, cylinder (metres)
    treat_as_point: bool = False
    length: Track = _track(1.0)  # cylinder, along its local X (metres)
    treat_as_line: bool = False
    angle: Track = _track(0.53)  # distant, degrees
    width: Track = _track(1.0)  # rect (metres)
    height: Track = _track(1.0)
    texture: str = ""  # rect: inputs:texture:file, resolved; "" none (renderer/lighting/emission_texture.py)
    cone_angle: Track = _track(90.0)  # ShapingAPI, degrees; >= 90 means no cone
    cone_softness: Track = _track(0.0)
    focus: Track = _track(0.0)
    ies: IesSettings | None = None  # ShapingAPI shaping:ies:* (None: no profile)
    shadow: ShadowSettings = field(default_factory=ShadowSettings)
    # collection:shadowLink as (includes, excludes, includeRoot); None: every caster
    shadow_link: Link = None
    # collection:lightLink, the same form; None: the light lights every geometry. A plain value, not
    # a track: USD collection membership is not time-sampled (a script may override it per frame)
    light_link: Link = None
    dome: DomeSettings | None = None  # DomeLights only
    extracted_from: str | None = None  # a sun cut out of this DomeLight's map (renderer/lighting/environment.py)
    shaders: dict[str, Any] = field(default_factory=dict)  # "light", "shadowFilter" -> ShaderBinding

    @property
    def is_spot(self) -> bool:
        return bool(np.any(self.cone_angle.values < 90.0))


@dataclass
class Scene:
    """Everything a render needs, over the whole frame range."""

    source: str
    job_files: tuple[str, ...] = ()  # the render jobs that changed it, outermost first (their edits count too)
    meshes: list[Mesh] = field(default_factory=list)
    materials: list[Material] = field(default_factory=lambda: [Material()])
    instances: list[Instance] = field(default_factory=list)
    instance_groups: list[InstanceGroup] = field(default_factory=list)  # PointInstancer instances drawn together
    lights: list[Light] = field(default_factory=list)
    cameras: list[Camera] = field(default_factory=list)
    start: float = 1.0
    end: float = 1.0
    fps: float = 24.0
    specular_model: str = BLINN_PHONG
    ambient: Track = _track((0.0, 0.0, 0.0))
    warnings: list[str] = field(default_factory=list)
    up_axis: str = "Y"  # the file's up axis (the Scene itself is always +Y up)
    render_defaults: dict[str, Any] = field(default_factory=dict)  # e.g. supersample, from the file
    environment_stats: Any = None  # renderer/lighting/environment.py: projections done, cache hits, suns

    def camera(self, path: str | None = None) -> Camera:
        if path is None:
            return self.cameras[0]
        for cam in self.cameras:
            if cam.path == path:
                return cam
        from ..errors import SceneError

        known = ", ".join(c.path for c in self.cameras) or "none"
        raise SceneError(f"no camera at {path}", file=self.source, hint=f"cameras in the scene: {known}")


def collection_link(includes: Iterable[str] = (), excludes: Iterable[str] = (), include_root: bool = True) -> Link:
    """A linking collection (``collection:lightLink`` or ``collection:shadowLink``) as a Light
    holds it; None when it links everything (UsdLux's default: includeRoot true, nothing excluded)."""
    includes, excludes = tuple(str(p) for p in includes), tuple(str(p) for p in excludes)
    if include_root and not excludes:
        return None
    return includes, excludes, bool(include_root)


def in_collection(link: Link, path: str) -> bool:
    """Whether the prim at ``path`` is a member of a light's linking collection: lit by it for
    ``collection:lightLink``, casting its shadow for ``collection:shadowLink``. As
    UsdCollectionMembershipQuery decides (expandPrims): the nearest of the prim and its ancestors
    named in includes or excludes says, an exclude winning a tie; none named: ``includeRoot``."""
    if link is None:
        return True
    includes, excludes, include_root = link
    while True:
        if path in excludes:
            return False
        if path in includes:
            return True
        if path in ("/", ""):
            return include_root
        path = path.rsplit("/", 1)[0] or "/"
