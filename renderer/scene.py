"""Frozen scene objects: what the scene file means, validated, with every default filled in.

These are the plain records between `scene_file.py` (which alone validates) and `pack.py`
(which alone turns them into kernel arrays). Vectors are tuples of floats; directions are
already unit length. Nothing here touches numpy or numba.
"""
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType
from typing import Mapping, Optional

Vec3 = tuple[float, float, float]

SHADING_MODES = ("flat", "gouraud", "phong")
HIGHLIGHTS = ("phong", "blinn", "anisotropic")
#: an object's `tangent` given by name (else a vec3 axis in object space)
TANGENT_MODES = ("radial", "uv")
FRESNEL_MODELS = ("none", "schlick", "dielectric", "conductor")
LIGHT_TYPES = ("directional", "point", "spot", "area")
PRIMITIVES = ("sphere", "icosphere", "cube", "plane", "cylinder", "torus")
NORMAL_MODES = ("smooth", "faceted", "file")
FOG_MODES = ("linear", "exp", "exp2")
INTERPOLATIONS = ("linear", "smooth", "step")
#: the tabulated materials a material's `ior` may name (renderer/data/ior/NAME.csv)
IOR_TABLES = ("gold", "silver", "copper", "aluminium", "chromium", "glass-bk7")

# Parameters of each primitive and their defaults (SCENE_FORMAT.md, "Primitive parameters").
PRIMITIVE_PARAMS = {
    "sphere": {"radius": 1.0, "segments": 32, "rings": 16},
    "icosphere": {"radius": 1.0, "subdivisions": 3},
    "cube": {"size": 2.0},
    "plane": {"size": 2.0, "divisions": 1},
    "cylinder": {"radius": 1.0, "height": 2.0, "segments": 32},
    "torus": {"major_radius": 1.0, "minor_radius": 0.25, "segments": 48, "rings": 24},
}


@dataclass(frozen=True)
class RenderSettings:
    width: int = 640
    height: int = 480
    shading: str = "phong"
    samples: int = 1
    perspective_correct: bool = True
    background: Vec3 = (0.0, 0.0, 0.0)
    cull_backfaces: bool = True
    exposure: float = 0.0
    wavelengths: int = 3                # 3: RGB; N > 3: N bands of 380-730 nm


@dataclass(frozen=True)
class Camera:
    position: Vec3 = (0.0, 0.0, 5.0)
    look_at: Vec3 = (0.0, 0.0, 0.0)
    up: Vec3 = (0.0, 1.0, 0.0)          # unit length, not parallel to the view direction
    fov_y_degrees: float = 45.0
    near: float = 0.1
    far: float = 1000.0


@dataclass(frozen=True)
class Ambient:
    color: Vec3 = (1.0, 1.0, 1.0)
    intensity: float = 0.0


@dataclass(frozen=True)
class Material:
    name: str = "default"
    color: Vec3 = (0.8, 0.8, 0.8)
    ambient: float = 1.0                # k_a
    diffuse: float = 0.8                # k_d
    specular: float = 0.0               # k_s
    specular_color: Vec3 = (1.0, 1.0, 1.0)
    shininess: float = 32.0             # n
    highlight: str = "phong"            # "phong": (R.V)^n, "blinn": (N.H)^n, "anisotropic"
    fresnel: str = "none"
    #: a float (n), a name of IOR_TABLES, or a tuple of (wavelength_nm, n, k) rows (then the
    #: table gives k as well)
    ior: object = 1.5
    k: float = 0.0
    emission: Vec3 = (0.0, 0.0, 0.0)
    opacity: float = 1.0
    shininess_u: Optional[float] = None  # anisotropic: n_u along the tangent (None: shininess)
    shininess_v: Optional[float] = None  # n_v along the bitangent N x T (None: shininess)
    reflectivity: float = 0.0           # k_r: adds k_r F(theta_v) E(R_v) specular_color
    reflection_map_size: int = 256      # texels per side of a curved object's cube map

    @property
    def exponents(self) -> tuple[float, float]:
        """(n_u, n_v) of the anisotropic highlight: shininess_u and shininess_v, each
        defaulting to shininess."""
        return (self.shininess if self.shininess_u is None else self.shininess_u,
                self.shininess if self.shininess_v is None else self.shininess_v)

    @property
    def anisotropic(self) -> bool:
        """An anisotropic highlight that is not Blinn's: n_u != n_v (with n_u = n_v the
        Ashikhmin-Shirley exponent is exactly n, the blinn highlight)."""
        n_u, n_v = self.exponents
        return self.highlight == "anisotropic" and n_u != n_v

    @property
    def tabulated(self) -> bool:
        """Whether `ior` is a table (a name or rows) giving n and k per wavelength."""
        return not isinstance(self.ior, (int, float))


# Texels per side of a shadow map when a light gives no shadow_map_size.
DEFAULT_SHADOW_MAP_SIZE = 1024
DEFAULT_AREA_SHADOW_MAP_SIZE = 256       # each area-light sample's cube map


@dataclass(frozen=True)
class Light:
    type: str                           # one of LIGHT_TYPES
    key_path: str                       # "lights[2]", for messages
    color: Vec3 = (1.0, 1.0, 1.0)
    intensity: float = 1.0
    shadows: bool = False
    temperature: Optional[float] = None  # kelvin: a blackbody of luminance 1, not `color`
    position: Optional[Vec3] = None     # point, spot, area (a corner)
    direction: Optional[Vec3] = None    # directional, spot; unit length
    attenuation: Vec3 = (1.0, 0.0, 0.0)  # (c, l, q): A = 1 / (c + l d + q d^2)
    cutoff_degrees: float = 30.0        # spot
    exponent: float = 0.0               # spot
    edge1: Optional[Vec3] = None        # area
    edge2: Optional[Vec3] = None        # area
    samples: int = 16                   # area
    shadow_map_size: int = 0            # texels per side; 0: 1024, or 256 per area sample
    shadow_filter: int = 1              # percentage-closer filter radius (1: 3x3 texels)
    shadow_bias: float = 1.0            # slope-scaled depth bias, in texels
    profile: Optional[Path] = None      # point, spot: an IES LM-63 file (renderer/profile.py)
    profile_up: Vec3 = (0.0, -1.0, 0.0)  # unit: the profile's vertical angle 0 (the nadir)
    profile_front: Vec3 = (0.0, 0.0, 1.0)  # unit: horizontal angle 0 (made normal to up)

    @property
    def radiance(self) -> Vec3:
        """Il = intensity x color (a light with a temperature: x its blackbody's linear sRGB,
        spectral.blackbody_rgb, packed by pack.py)."""
        return tuple(self.intensity * c for c in self.color)

    @property
    def map_size(self) -> int:
        """Texels per side of each of its shadow maps (shadow_map_size, or the default)."""
        return self.shadow_map_size or (DEFAULT_AREA_SHADOW_MAP_SIZE if self.type == "area"
                                        else DEFAULT_SHADOW_MAP_SIZE)


@dataclass(frozen=True)
class SceneObject:
    index: int                          # position in [[objects]]
    name: str                           # "object N" unless named
    key_path: str                       # "objects[3]", for messages
    primitive: Optional[str] = None     # exactly one of primitive / mesh
    mesh: Optional[Path] = None         # resolved against the scene file's folder
    params: Mapping[str, float] = field(default_factory=lambda: MappingProxyType({}))
    material: str = "default"
    translate: Vec3 = (0.0, 0.0, 0.0)
    rotate_degrees: Vec3 = (0.0, 0.0, 0.0)
    scale: Vec3 = (1.0, 1.0, 1.0)
    shading: Optional[str] = None       # None: the scene's [render].shading
    normals: str = "smooth"
    crease_angle_degrees: float = 60.0
    #: the anisotropic highlight's tangent: a unit vec3 axis in object space, "radial" or "uv"
    tangent: object = (1.0, 0.0, 0.0)

    def __reduce__(self):
        return _rebuild, (type(self), _plain_fields(self))


@dataclass(frozen=True)
class Fog:
    mode: str = "linear"
    color: Vec3 = (0.5, 0.5, 0.5)
    start: float = 0.0
    end: float = 100.0
    density: float = 0.05


@dataclass(frozen=True)
class Environment:
    """The [environment] table: exactly one of `color`, `top` + `bottom` (a sky gradient by
    the direction's Y) or `image` (an equirectangular file, read by environment.py), times
    `intensity`; `background`: whether it is the background too (no [render] background)."""
    color: Optional[Vec3] = None
    top: Optional[Vec3] = None
    bottom: Optional[Vec3] = None
    image: Optional[Path] = None
    intensity: float = 1.0
    background: bool = True

    @property
    def kind(self) -> str:
        """"color", "gradient" or "image"."""
        return ("image" if self.image is not None else
                "gradient" if self.top is not None else "color")


@dataclass(frozen=True)
class Track:
    """One [[animation.tracks]] entry: the key `path` (as --set takes it) holds `values[i]`
    at key frame `frames[i]`; vectors are tuples."""
    path: str
    frames: tuple[int, ...]
    values: tuple
    interpolation: str = "linear"       # one of INTERPOLATIONS


@dataclass(frozen=True)
class Animation:
    """The [animation] table: the frames a render covers by default, their rate, the tracks."""
    start: int = 1
    end: int = 1
    fps: float = 24.0
    tracks: tuple[Track, ...] = ()

    @property
    def frames(self) -> range:
        return range(self.start, self.end + 1)

    def time_of(self, frame: int) -> float:
        """Frame `frame`'s time in seconds: (frame - start) / fps."""
        return (frame - self.start) / self.fps


@dataclass(frozen=True)
class Scene:
    path: Path                          # the scene file ("<string>" for scenes made in code)
    render: RenderSettings = RenderSettings()
    camera: Camera = Camera()
    ambient: Ambient = Ambient()
    materials: Mapping[str, Material] = field(
        default_factory=lambda: MappingProxyType({"default": Material()}))
    lights: tuple[Light, ...] = ()
    objects: tuple[SceneObject, ...] = ()
    fog: Optional[Fog] = None
    environment: Optional[Environment] = None
    #: the effective tables after --set overrides (for image metadata and `explain`)
    raw: Mapping = field(default_factory=lambda: MappingProxyType({}))
    #: the [animation] table (None: a single frame, frame 1) and the frame this scene is
    animation: Optional[Animation] = None
    frame: int = 1
    #: the file's tables as read and the --set overrides, from which animation.frame_scene
    #: makes the scene of any other frame
    source: Mapping = field(default_factory=lambda: MappingProxyType({}))
    overrides: tuple[str, ...] = ()

    def shading_of(self, obj: SceneObject) -> str:
        return obj.shading or self.render.shading

    def __reduce__(self):
        # Pickled (for worker processes and Dask tasks) with its read-only tables as dicts.
        return _rebuild, (type(self), _plain_fields(self))


def _plain_fields(record):
    """A record's fields, each read-only mapping as a dict."""
    from dataclasses import fields
    return {f.name: dict(v) if isinstance(v, MappingProxyType) else v
            for f in fields(record) for v in (getattr(record, f.name),)}


def _rebuild(cls, values):
    """The record `cls(**values)` with its mappings read-only again (the pickle's inverse)."""
    return cls(**{k: MappingProxyType(v) if isinstance(v, dict) else v
                  for k, v in values.items()})



def effective_settings(scene: Scene) -> dict:
    """Every setting of `scene`, defaults filled in, as plain JSON-able data (for image
    headers and `--stats`)."""
    from dataclasses import fields, is_dataclass

    def plain(x):
        if is_dataclass(x):
            return {f.name: plain(getattr(x, f.name)) for f in fields(x)
                    if f.name not in ("raw", "source", "overrides")}
        if isinstance(x, Mapping):
            return {str(k): plain(v) for k, v in x.items()}
        if isinstance(x, (tuple, list)):
            return [plain(v) for v in x]
        if isinstance(x, Path):
            return str(x)
        return x

    return plain(scene)
