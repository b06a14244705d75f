"""Scene objects -> contiguous arrays with fixed dtypes: the only hand-off to the kernels.

Kernels never see a scene object. Materials and lights become rows of float32 tables whose
columns are named by the constants below; the shading kernels index them by these names.
"""
from collections import namedtuple
from dataclasses import dataclass
import math

import numpy as np

from . import transform
from .scene import SHADING_MODES

# Shading modes as kernel integers.
FLAT, GOURAUD, PHONG = 0, 1, 2
MODE_CODE = {"flat": FLAT, "gouraud": GOURAUD, "phong": PHONG}
assert tuple(MODE_CODE) == SHADING_MODES

# Material table columns.
M_COLOR = 0            # 3 columns: color
M_KA = 3
M_KD = 4
M_KS = 5
M_SPEC_COLOR = 6       # 3 columns
M_SHININESS = 9
M_BLINN = 10           # 1.0 for highlight = "blinn"
M_EMISSION = 11        # 3 columns
M_OPACITY = 14
M_IOR = 15
M_K = 16
M_FRESNEL = 17         # 0 none, 1 schlick, 2 dielectric, 3 conductor
M_ANISOTROPIC = 18     # 1.0 for an anisotropic highlight with n_u != n_v
M_SHININESS_U = 19     # its n_u, n_v (M_SHININESS: their mean, Blinn's n without the effect)
M_SHININESS_V = 20
M_SPECTRUM = 21        # offset in the spectra table of its colour's and specular colour's
#                        band values (B each), -1 with RGB
M_BAND_IOR = 22        # offset in the spectra table of its n and k per band (B each), -1 when
#                        ior is a number (F is then the same in every band)
M_KR = 23              # reflectivity k_r
M_ENV_ROW = 24         # the row of the map table holding the environment it reflects (-1: none)
M_REFLECT_ROW = 25     # the first row of its object's reflection map (planar: 1 row, cube: 6
#                        rows; -1: none, the environment alone); see reflection.py
M_COLUMNS = 26
FRESNEL_CODE = {"none": 0, "schlick": 1, "dielectric": 2, "conductor": 3}

# Light table columns.
L_TYPE = 0             # LIGHT_DIRECTIONAL, LIGHT_POINT, LIGHT_SPOT
L_RADIANCE = 1         # 3 columns: Il = intensity x color
L_POSITION = 4         # 3 columns
L_DIRECTION = 7        # 3 columns, unit: the direction the light travels
L_ATTENUATION = 10     # 3 columns: c, l, q
L_COS_CUTOFF = 13
L_EXPONENT = 14
L_SHADOW_FIRST = 15    # first row of this light's shadow maps in the map table
L_SHADOW_COUNT = 16    # how many (0: no shadows; 6 for a cube map)
L_SOURCE = 17          # index of the scene light this row comes from
L_PROFILE_OFFSET = 18  # a profile's first texel (profile.texels, ahead of the shadow maps)
L_PROFILE_VERTICAL = 19    # its vertical angles (0: no profile)
L_PROFILE_HORIZONTAL = 20  # its horizontal angles
L_PROFILE_UP = 21      # 3 columns, unit: vertical angle 0
L_PROFILE_FRONT = 24   # 3 columns, unit, normal to up: horizontal angle 0
L_PROFILE_SIDE = 27    # 3 columns: front x up, horizontal angle 90
L_SPECTRUM = 30        # offset in the spectra table of its radiance's band values, -1 with RGB
L_COLUMNS = 31
# Area lights are packed as one row per sample: a point with the emitter's normal in
# L_DIRECTION, carrying Il / samples, times max(cos theta_e, 0).
LIGHT_DIRECTIONAL, LIGHT_POINT, LIGHT_SPOT, LIGHT_AREA_SAMPLE = 0, 1, 2, 3
LIGHT_CODE = {"directional": LIGHT_DIRECTIONAL, "point": LIGHT_POINT, "spot": LIGHT_SPOT,
              "area": LIGHT_AREA_SAMPLE}

# Shadow-map table columns (float64): one row per map.
S_CLIP_FROM_WORLD = 0  # 16 columns, row-major
S_RESOLUTION = 16
S_OFFSET = 17          # first texel in the concatenated map array
S_ORTHOGRAPHIC = 18    # 1.0 for a directional light's orthographic map
S_NEAR = 19
S_FAR = 20
S_SCALE = 21           # clip_from_world's x scale: texel size = 2 depth / (res * scale)
S_FILTER = 22          # percentage-closer filter radius in texels
S_BIAS = 23            # slope-scaled bias, in texels
S_COLUMNS = 24

# Bytes the raster pass keeps: per sample (depth key, triangle id, b1, b2), per sample of a
# transparent layer index (its start and fill count), per transparent fragment. The memory
# guard (pipeline.estimate_bytes) counts with these, without loading the kernels.
SAMPLE_BYTES = 16
LAYER_INDEX_BYTES = 12
FRAGMENT_BYTES = 16
#: rows of pixels per band of the raster pass (times sqrt(samples) rows of samples)
BAND_PIXEL_ROWS = 16

# The spectra table (float32, one array): the band count B (3 with RGB), the 3 x B matrix
# from band values to linear sRGB (its red row, then green, then blue: the identity with
# RGB), the ambient light's band values (B), then the blocks the material and light rows
# point to (M_SPECTRUM, M_BAND_IOR, L_SPECTRUM). With RGB and no tabulated ior, the header
# alone.
SP_BANDS = 0
SP_TO_RGB = 1


def sp_ambient(bands):
    """Offset of the ambient light's band values in a spectra table of `bands` bands."""
    return SP_TO_RGB + 3 * bands


# Fog parameters (float32).
FOG_MODE, FOG_START, FOG_END, FOG_DENSITY, FOG_COLOR = 0, 1, 2, 3, 4
FOG_CODE = {"linear": 0, "exp": 1, "exp2": 2}
FOG_COLUMNS = 7


# Bundles of arrays the shading kernels take, one kind each.
#: the surfaces: world positions (V, 3) float64 and their float32 copy, unit normals (V, 3)
#: float32, faces (F, 3) int32, each face's material row (F,) int32 and shading mode (F,) int8,
#: the Gouraud colours of the vertices (V, 2, 3) and the flat colours of the faces (F, 2, 3)
#: float32, front and back (one row each where no face needs them); unit tangents (V, 3)
#: float32 for anisotropic highlights (one row of zeros when no object needs them)
Surfaces = namedtuple("Surfaces", "positions positions32 normals faces face_material face_mode "
                                  "vertex_colors face_colors tangents")
#: what the illumination formula reads: the material and light tables, Ia (3,), the eye (3,)
#: float64, the shadow maps (texels,) float32 with their table (n, S_COLUMNS) float64, fog,
#: the spectra table (float32)
Lighting = namedtuple("Lighting", "materials lights ambient eye shadow_maps shadow_info fog "
                                  "spectra")
#: the image being made, rows first_row.. and columns first_column.. of the whole (all of it,
#: or a part): rgba (h, w, 4), depth (h, w), normal (h, w, 3) float32 (1x1 without AOVs),
#: fragments (H W,) int32 of the whole (counted during the raster pass when samples = 1, else
#: 1 element), per band of rows how many of its pixels a surface covers
Image = namedtuple("Image", "rgba depth normal fragments covered first_row first_column")
#: each thread's working memory (first axis: the thread): the band's sample buffer (q, id,
#: b1, b2), its transparent layers' starts and fill counts, the colour, alpha and normal of
#: the samples of one row of pixels, the order of one sample's fragments, a chunk of shading
#: points (their float columns, slots, triangles, material rows: see CHUNK) and a one-element
#: fragment count that counts nothing (the transparent passes')
Scratch = namedtuple("Scratch", "q id b1 b2 layer_start layer_fill colour alpha normal order "
                                "points point_slot point_tri point_material no_count")
# A chunk of shading points keeps its float columns end to end in one array, each CHUNK
# long, at these offsets (its slots, triangle ids and material rows in arrays of their own): two
# columns are always a multiple of CHUNK apart, which the compiler can see, so a loop that
# writes one column and reads another vectorizes.
CHUNK = 256                  # shading points at a time: their columns stay in the L1 cache
(PX, PY, PZ,                 # position
 NX, NY, NZ,                 # unit normal, facing the viewer
 VX, VY, VZ,                 # unit vector to the eye
 LX, LY, LZ,                 # unit vector to the light being added
 ATT,                        # its A S V
 NDL,                        # N.L
 COS,                        # R.V (or N.H)
 WEIGHT,                     # k_s F(theta)
 CR, CG, CB,                 # the colour
 B1, B2,                     # the sample's barycentrics
 TX, TY, TZ) = (k * CHUNK for k in range(24))   # the tangent (anisotropy), unit, normal to N
POINT_COLUMNS = 24

#: The illumination formula's entry point, one per kernel variant (shade.shade_points): a C
#: function over a chunk of points, called through a pointer by the image's kernels
#: (resolve.py), which are compiled once for every variant. Arguments: the chunk's float
#: columns and material rows, how many points, then the tables (pointer, rows): materials,
#: lights, ambient (3), eye (3, float64), texels (the lights' profiles, then the shadow maps:
#: with_profiles), shadow-map table, fog, the spectra table; and `finish`: 1 to also keep
#: the colours finite and fog them (samples), 0 not (vertices and faces).
SHADE_ARGUMENTS = (("f", "pointer"), ("material", "pointer"), ("n", "count"),
                   ("materials", "pointer"), ("n_materials", "count"), ("lights", "pointer"),
                   ("n_lights", "count"), ("ambient", "pointer"), ("eye", "pointer"),
                   ("shadow_maps", "pointer"), ("n_texels", "count"), ("shadow_info", "pointer"),
                   ("n_maps", "count"), ("fog", "pointer"), ("spectra", "pointer"),
                   ("n_spectra", "count"), ("finish", "count"))


@dataclass
class PackedGeometry:
    """Every object's triangles in world space, concatenated: what a new camera, new lights or
    new materials leave unchanged (packed once and reused, see pipeline.py)."""
    positions_world: np.ndarray      # (V, 3) float64
    positions32: np.ndarray          # (V, 3) float32, the same rounded
    normals_world: np.ndarray        # (V, 3) float32, unit
    faces: np.ndarray                # (F, 3) int32, counter-clockwise seen from the front
    face_material: np.ndarray        # (F,) int32, row of the material table
    face_mode: np.ndarray            # (F,) int8, FLAT / GOURAUD / PHONG
    material_names: tuple            # the material table's rows, by name
    tangents_world: np.ndarray = None   # (V, 3) float32 unit, or (1, 3) zeros: none needed
    object_faces: np.ndarray = None  # (objects,) int64: each object's face count, in order


@dataclass
class PackedScene:
    """Whole-scene arrays. Vertices of all objects are concatenated; faces index them."""
    positions_world: np.ndarray      # (V, 3) float64
    positions32: np.ndarray          # (V, 3) float32
    normals_world: np.ndarray        # (V, 3) float32, unit
    faces: np.ndarray                # (F, 3) int32, counter-clockwise seen from the front
    face_material: np.ndarray        # (F,) int32, row of `materials`
    face_mode: np.ndarray            # (F,) int8, FLAT / GOURAUD / PHONG
    materials: np.ndarray            # (M, M_COLUMNS) float32
    material_names: tuple
    lights: np.ndarray               # (L, L_COLUMNS) float32 (area lights: a row per sample)
    fog: np.ndarray                  # (FOG_COLUMNS,) float32
    ambient: np.ndarray              # (3,) float32: Ia = intensity x color
    eye: np.ndarray                  # (3,) float64
    clip_from_world: np.ndarray      # (4, 4) float64
    tangents_world: np.ndarray = None   # (V, 3) float32 unit, or (1, 3) zeros: none needed
    profile_texels: np.ndarray = None   # (k,) float32: the lights' profiles (pack_profiles)
    spectra: np.ndarray = None       # the spectra table (float32)


FLOAT32_MAX = float(np.finfo(np.float32).max)
#: the smallest positive float32: a positive exponent below it would round to 0, and 0^0 = 1
FLOAT32_SMALLEST = float(np.finfo(np.float32).smallest_subnormal)


def positive_exponent(n):
    """An exponent n >= 0 for float32: 0 stays 0 (0^0 = 1), a positive one stays positive
    (0^n = 0) however small."""
    return max(n, FLOAT32_SMALLEST) if n > 0 else 0.0


def to_float32(values):
    """float64 values as float32, clamped to float32's range (a finite 1e39 stays finite)."""
    return np.clip(np.asarray(values, dtype=np.float64), -FLOAT32_MAX,
                   FLOAT32_MAX).astype(np.float32)


def pack_materials(materials):
    names = tuple(materials)
    table = np.zeros((len(names), M_COLUMNS), dtype=np.float64)
    for row, name in enumerate(names):
        m = materials[name]
        table[row, M_COLOR:M_COLOR + 3] = m.color
        table[row, M_KA], table[row, M_KD], table[row, M_KS] = m.ambient, m.diffuse, m.specular
        table[row, M_SPEC_COLOR:M_SPEC_COLOR + 3] = m.specular_color
        table[row, M_SHININESS] = positive_exponent(m.shininess)
        table[row, M_BLINN] = 1.0 if m.highlight == "blinn" else 0.0
        if m.highlight == "anisotropic":
            # Blinn's N.H; with n_u = n_v exactly Blinn's highlight of that n, and without the
            # anisotropy effect Blinn's of their mean (effects.without).
            # Each stays positive when packed if positive (positive_exponent), their mean too.
            n_u, n_v = (positive_exponent(e) for e in m.exponents)
            table[row, M_BLINN] = 1.0
            table[row, M_SHININESS] = positive_exponent((n_u + n_v) / 2)
            table[row, M_ANISOTROPIC] = 1.0 if m.anisotropic else 0.0
            table[row, M_SHININESS_U], table[row, M_SHININESS_V] = n_u, n_v
        table[row, M_EMISSION:M_EMISSION + 3] = m.emission
        table[row, M_OPACITY] = m.opacity
        # A tabulated ior: n and k per band, in the spectra table (pack_spectra).
        table[row, M_IOR], table[row, M_K] = (1.0, 0.0) if m.tabulated else (m.ior, m.k)
        table[row, M_FRESNEL] = FRESNEL_CODE[m.fresnel]
        table[row, M_SPECTRUM] = table[row, M_BAND_IOR] = -1.0
        table[row, M_KR] = m.reflectivity
        table[row, M_ENV_ROW] = table[row, M_REFLECT_ROW] = -1.0
    return to_float32(table), names


def area_samples(light):
    """An area light's sample points: the centres of a sqrt(n) x sqrt(n) grid of cells."""
    s = int(round(math.sqrt(light.samples)))
    corner, e1, e2 = (np.asarray(v, dtype=np.float64) for v in
                      (light.position, light.edge1, light.edge2))
    u = (np.arange(s) + 0.5) / s
    return (corner + u[:, None, None] * e1 + u[None, :, None] * e2).reshape(-1, 3)


def radiance(light):
    """Il = intensity x color in linear sRGB (a temperature: its blackbody's colour)."""
    if light.temperature is None:
        return light.radiance
    from .spectral import blackbody_rgb
    return tuple(light.intensity * c for c in blackbody_rgb(light.temperature))


def pack_lights(lights):
    """One row per light that shines (intensity and colour not 0: a dark light costs nothing),
    and per sample of an area light."""
    rows = []
    for index, light in enumerate(lights):
        if not (light.intensity > 0 and max(light.color) > 0):
            continue
        row = np.zeros(L_COLUMNS, dtype=np.float64)
        row[L_TYPE] = LIGHT_CODE[light.type]
        row[L_RADIANCE:L_RADIANCE + 3] = radiance(light)
        row[L_SPECTRUM] = -1.0
        if light.position is not None:
            row[L_POSITION:L_POSITION + 3] = light.position
        if light.direction is not None:
            row[L_DIRECTION:L_DIRECTION + 3] = light.direction
        row[L_ATTENUATION:L_ATTENUATION + 3] = light.attenuation
        row[L_COS_CUTOFF] = math.cos(math.radians(light.cutoff_degrees))
        row[L_EXPONENT] = positive_exponent(light.exponent)
        row[L_SOURCE] = index
        if light.type != "area":
            rows.append(row)
            continue
        normal = np.cross(light.edge1, light.edge2)
        row[L_DIRECTION:L_DIRECTION + 3] = normal / np.linalg.norm(normal)
        points = area_samples(light)
        row[L_RADIANCE:L_RADIANCE + 3] = np.asarray(radiance(light)) / len(points)
        for p in points:
            sample = row.copy()
            sample[L_POSITION:L_POSITION + 3] = p
            rows.append(sample)
    return to_float32(np.array(rows, dtype=np.float64).reshape(-1, L_COLUMNS))


def pack_profiles(lights, table):
    """The candela tables of the `lights` (the list pack_lights packed into `table`) that
    have a profile, as the kernel reads them (profile.texels, one after another), each row
    of such a light given its place and frame (the L_PROFILE columns; front made normal to
    up); (0,) float32 when no light has one. They go ahead of the shadow maps in the
    kernels' texel array (`with_profiles`)."""
    from . import profile
    parts, offset, placed = [], 0, {}
    for row in table:
        source = int(row[L_SOURCE])
        light = lights[source]
        if light.profile is None:
            continue
        if source not in placed:
            table_of = profile.load(light.profile)
            parts.append(profile.texels(table_of))
            placed[source] = offset, table_of
            offset += len(parts[-1])
        first, table_of = placed[source]
        up = np.asarray(light.profile_up, dtype=np.float64)
        front = np.asarray(light.profile_front, dtype=np.float64)
        front = front - np.dot(front, up) * up
        front /= np.linalg.norm(front)
        row[L_PROFILE_OFFSET] = first
        row[L_PROFILE_VERTICAL] = len(table_of.vertical)
        row[L_PROFILE_HORIZONTAL] = len(table_of.horizontal)
        row[L_PROFILE_UP:L_PROFILE_UP + 3] = up
        row[L_PROFILE_FRONT:L_PROFILE_FRONT + 3] = front
        row[L_PROFILE_SIDE:L_PROFILE_SIDE + 3] = np.cross(front, up)
    if offset >= 1 << 24:
        raise ValueError("light profiles past 2^24 texels")
    return np.concatenate(parts) if parts else np.zeros(0, np.float32)


def with_profiles(profile_texels, shadow_maps, shadow_info):
    """The kernels' texel array and map table with the profiles' texels ahead of the shadow
    maps (each map's S_OFFSET moved past them): new arrays, the given ones untouched."""
    info = np.array(shadow_info, dtype=np.float64)
    info[:, S_OFFSET] += len(profile_texels)
    return np.concatenate([profile_texels, shadow_maps]).astype(np.float32), info


def needs_spectra(scene):
    """Whether an RGB render of `scene` needs a spectra table: a tabulated ior weighting a
    highlight (read per channel at the primaries' dominant wavelengths)."""
    return any(m.tabulated and m.fresnel != "none" for m in scene.materials.values())


def pack_spectra(scene, bands, materials, names, lights, full=None):
    """The spectra table of `scene` rendered in `bands` bands (3: RGB), filling the
    M_SPECTRUM, M_BAND_IOR and L_SPECTRUM columns of the packed `materials` (rows in the order
    of `names`) and `lights` (pack_lights' rows) in place. Tabulated iors go in the table
    (with RGB, read at the dominant wavelengths of the primaries); when `full` (default:
    bands > 3, the `spectral` variant's tables) also every material's colour and specular
    colour, every light's radiance and the ambient light, per band (with 3 bands, as RGB:
    the spectral variant then computes what the RGB one does)."""
    full = bands > 3 if full is None else full
    header = sp_ambient(bands) + bands
    wavelengths = None
    if needs_spectra(scene) or full:
        from . import spectral
        wavelengths = spectral.band_wavelengths(bands) if needs_spectra(scene) else None
    if bands == 3:
        ambient = [scene.ambient.intensity * c for c in scene.ambient.color]
        parts = [np.array([3.0]), np.eye(3).ravel(), np.asarray(ambient, dtype=np.float64)]
        spectrum = np.asarray
    else:
        ambient = scene.ambient.intensity * spectral.spectrum(scene.ambient.color, bands)
        parts = [np.array([float(bands)]), spectral.colorimetry(bands)["to_rgb"].ravel(),
                 ambient]

        def spectrum(rgb):
            return spectral.spectrum(rgb, bands)
    offset = header

    def put(values):
        nonlocal offset
        parts.append(np.asarray(values, dtype=np.float64).ravel())
        start, offset = offset, offset + parts[-1].size
        return float(start)
    for row, name in enumerate(names):
        m = scene.materials[name]
        if full:
            materials[row, M_SPECTRUM] = put([spectrum(m.color), spectrum(m.specular_color)])
        if m.tabulated and m.fresnel != "none":
            materials[row, M_BAND_IOR] = put(spectral.ior_at(m.ior, wavelengths))
    if full:
        per_source = {}
        for row in range(lights.shape[0]):
            source = int(lights[row, L_SOURCE])
            light = scene.lights[source]
            if source not in per_source:
                if bands == 3:
                    per_source[source] = np.asarray(radiance(light), dtype=np.float64)
                elif light.temperature is not None:
                    per_source[source] = light.intensity * spectral.blackbody_bands(
                        light.temperature, bands)
                else:
                    per_source[source] = light.intensity * spectrum(light.color)
            share = 1.0 / light.samples if light.type == "area" else 1.0
            lights[row, L_SPECTRUM] = put(per_source[source] * share)
    if offset >= 2 ** 24:
        raise ValueError(f"a spectra table of {offset} values: offsets past float32's integers")
    return to_float32(np.concatenate(parts))


def pack_fog(fog):
    table = np.zeros(FOG_COLUMNS, dtype=np.float64)
    if fog is not None:
        table[FOG_MODE] = FOG_CODE[fog.mode]
        table[FOG_START], table[FOG_END], table[FOG_DENSITY] = fog.start, fog.end, fog.density
        table[FOG_COLOR:FOG_COLOR + 3] = fog.color
    return to_float32(table)


def _unit_rows(v):
    length = np.linalg.norm(v, axis=1, keepdims=True)
    return np.divide(v, length, out=np.zeros_like(v), where=length > 0)


NO_TANGENTS = np.zeros((1, 3), np.float32)


def world_tangents(m, normals_world, tangents):
    """Object-space unit tangents through the object transform m (tangent vectors go by its
    linear part), made normal to the unit world normals again (Gram-Schmidt: a non-uniform
    scale keeps them in the tangent plane, up to rounding) and unit."""
    t = np.asarray(tangents, dtype=np.float64) @ m[:3, :3].T
    n = np.asarray(normals_world, dtype=np.float64)
    t -= np.einsum("ij,ij->i", t, n)[:, None] * n
    return _unit_rows(t)


def pack_geometry(scene, meshes):
    """`meshes[i]` is (positions, faces, normals) in object space for scene.objects[i] (a
    mesh.RenderMesh whose `tangents`, where not None, are packed too)."""
    names = tuple(scene.materials)
    row_of = {name: i for i, name in enumerate(names)}
    positions, normals, faces, face_material, face_mode = [], [], [], [], []
    tangents = []
    any_tangents = any(getattr(mesh, "tangents", None) is not None for mesh in meshes)
    offset = 0
    for obj, mesh in zip(scene.objects, meshes):
        p, f, n = mesh
        # Object to world; a mirroring transform reverses the winding to keep outward faces front.
        m = transform.world_from_object(obj.translate, obj.rotate_degrees, obj.scale)
        f = np.asarray(f, dtype=np.int64)
        if np.linalg.det(m[:3, :3]) < 0:
            f = f[:, ::-1]
        positions.append(transform.apply_points(m, p))
        normals.append(_unit_rows(np.asarray(n, dtype=np.float64)
                                  @ transform.normal_from_object(m).T))
        if any_tangents:
            t = getattr(mesh, "tangents", None)
            tangents.append(np.zeros((len(p), 3)) if t is None else
                            world_tangents(m, normals[-1], t))
        faces.append(f + offset)
        face_material.append(np.full(len(f), row_of[obj.material], dtype=np.int32))
        face_mode.append(np.full(len(f), MODE_CODE[scene.shading_of(obj)], dtype=np.int8))
        offset += len(p)

    def cat(parts, shape, dtype):
        return np.concatenate(parts).astype(dtype) if parts else np.zeros(shape, dtype)

    positions_world = np.ascontiguousarray(cat(positions, (0, 3), np.float64))
    return PackedGeometry(
        positions_world=positions_world,
        positions32=positions_world.astype(np.float32),
        normals_world=np.ascontiguousarray(cat(normals, (0, 3), np.float32)),
        faces=np.ascontiguousarray(cat(faces, (0, 3), np.int32)),
        face_material=cat(face_material, (0,), np.int32),
        face_mode=cat(face_mode, (0,), np.int8),
        material_names=names,
        tangents_world=(np.ascontiguousarray(cat(tangents, (0, 3), np.float32))
                        if any_tangents else NO_TANGENTS),
        object_faces=np.array([len(f) for f in faces], dtype=np.int64))


def clip_from_world(scene):
    """The camera's clip_from_world = clip_from_camera . camera_from_world (float64)."""
    cam = scene.camera
    camera_from_world = transform.camera_from_world(cam.position, cam.look_at, cam.up)
    aspect = scene.render.width / scene.render.height
    return (transform.clip_from_camera(cam.fov_y_degrees, aspect, cam.near, cam.far)
            @ camera_from_world)


def pack_scene(scene, meshes, geometry=None, bands=3, full=None):
    """Every table the kernels read; `geometry` may pass the scene's PackedGeometry, already
    packed; `bands`: 3 for RGB, else the scene's wavelengths; `full`: whether the spectra
    table is the `spectral` variant's (pack_spectra)."""
    if geometry is None:
        geometry = pack_geometry(scene, meshes)
    materials, names = pack_materials(scene.materials)
    assert names == geometry.material_names
    lights = pack_lights(scene.lights)
    profile_texels = pack_profiles(scene.lights, lights)
    spectra = pack_spectra(scene, bands, materials, names, lights, full)
    return PackedScene(
        positions_world=geometry.positions_world,
        positions32=geometry.positions32,
        normals_world=geometry.normals_world,
        faces=geometry.faces,
        face_material=geometry.face_material,
        face_mode=geometry.face_mode,
        materials=materials,
        material_names=names,
        lights=lights,
        fog=pack_fog(scene.fog),
        ambient=to_float32([scene.ambient.intensity * c for c in scene.ambient.color]),
        eye=np.array(scene.camera.position, dtype=np.float64),
        clip_from_world=clip_from_world(scene),
        tangents_world=(NO_TANGENTS if geometry.tangents_world is None
                        else geometry.tangents_world),
        profile_texels=profile_texels,
        spectra=spectra,
    )
