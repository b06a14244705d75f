"""The one place the stages meet: meshes -> pack -> project, clip, bin -> raster + shade.

`render(scene)` returns the final linear RGBA image (background under it, alpha = covered
share of samples, exposure applied), the requested AOVs and the statistics `--stats` prints.

What did not change since the last render is not made again (`Reuse`): the object meshes and
their normals (keyed by what builds them: the primitive and its parameters, or the mesh
file's path, size and modification time, and the normals settings), the world-space
geometry (keyed by every object's mesh, transform, material and shading), the shadow maps
of that geometry (keyed by the light's view), the compiled kernels and the working memory.
A changed object makes its geometry again; nothing is reused past a change of what made it.
"""
from collections import OrderedDict
from dataclasses import dataclass, field
import math
import os
import sys
import time

import numpy as np

from .effects import as_rendered, light_reach, object_bounds, scene_effects
from .errors import ResourceError

from .render_file import AOV_NAMES
MAX_SAMPLE_EXTENT = 2 ** 20        # width x sqrt(samples): the guard band needs the headroom


@dataclass
class RenderResult:
    rgba: np.ndarray                 # (H, W, 4) float32
    aovs: dict = field(default_factory=dict)   # name -> (H, W, C) float32
    stats: dict = field(default_factory=dict)


def samples_per_axis(scene):
    return int(round(scene.render.samples ** 0.5))


_cpus = None


def _threads():
    """An upper bound on the worker threads (without importing numba): the CPUs, counted
    once (os.cpu_count reads a file of the kernel's at every call)."""
    global _cpus
    if _cpus is None:
        _cpus = os.cpu_count() or 1
    return _cpus


def scratch_bytes(width, per_axis, transparent, want_aovs, threads, columns=None):
    """Each thread's working memory: a band's sample buffer (and its layer index), the
    samples of a row of pixels (of the `columns` made, default all), a chunk of shading
    points."""
    from .pack import BAND_PIXEL_ROWS, LAYER_INDEX_BYTES, SAMPLE_BYTES
    band = BAND_PIXEL_ROWS * per_axis * width * per_axis
    row = (width if columns is None else columns) * per_axis * per_axis
    per_thread = band * (SAMPLE_BYTES + (LAYER_INDEX_BYTES if transparent else 0))
    per_thread += row * (16 + (12 if want_aovs else 0)) + 64 * 1024
    return threads * per_thread


def pixel_bytes(aovs=()):
    """Bytes per pixel of what a render hands out and holds while it makes it: rgba, the
    depth and normal AOVs, the fragment count and its float copy."""
    want_aovs = "depth" in aovs or "normal" in aovs
    per_pixel = 16 + 1                                   # rgba, covered
    per_pixel += 16 if want_aovs else 0                  # depth, normal
    per_pixel += 8 if "fragments" in aovs else 0         # the count and its float copy
    return per_pixel


def fixed_bytes(scene, aovs=(), columns=None):
    """Memory a render needs whatever part of the image it makes: the shadow maps and each
    thread's working memory (`columns`: how many columns of pixels it shades)."""
    want_aovs = "depth" in aovs or "normal" in aovs
    transparent = any(m.opacity < 1 for m in scene.materials.values())
    return map_bytes(scene) + scratch_bytes(scene.render.width, samples_per_axis(scene),
                                            transparent, want_aovs, _threads(), columns)


def estimate_bytes(scene, aovs=(), rows=None, columns=None):
    """Memory the frame buffers need to make the image's rows y0 <= y < y1 (`rows`, default
    all) and columns x0 <= x < x1 (`columns`, default all) in one piece (the mesh is extra,
    and loaded only after this check)."""
    r = scene.render
    h = r.height if rows is None else rows[1] - rows[0]
    w = r.width if columns is None else columns[1] - columns[0]
    need = h * w * pixel_bytes(aovs) + fixed_bytes(scene, aovs, w)
    if "fragments" in aovs and w < r.width:
        need += h * r.width * 4                          # counted over whole rows
    return need


def map_bytes(scene):
    """Memory the shadow maps of `scene` will take (for the memory guard; shadows.py makes them)."""
    total = 0
    for light in scene.lights:
        if not light.shadows:
            continue
        if light.type == "area":
            total += 6 * light.samples * light.map_size ** 2
        else:
            faces = 1 if light.type == "directional" or (
                light.type == "spot" and light.cutoff_degrees <= 60) else 6
            total += faces * light.map_size ** 2
    return total * 20 + reflection_bytes(scene)   # the map, plus the sample buffer


#: bytes per texel of a reflection map: its RGBA, and the frame it is rendered through
REFLECTION_TEXEL_BYTES = 16 + 17 + 16


def reflection_bytes(scene):
    """Memory the environment image and the reflection maps of `scene` may take
    (reflection.py makes them): per reflective object, a cube map of reflection_map_size²
    texels a face or a planar mirror's image of the frame's size, whichever is larger (its
    flatness is known once its mesh is)."""
    from .effects import reflects
    env = scene.environment
    image = 0
    if env is not None and env.kind == "image":
        # Its texels, read once, and their copy in the kernels' texel array.
        from .environment import EnvironmentImageError, load_image
        try:
            image = 2 * load_image(env.image).nbytes
        except EnvironmentImageError:
            image = 0                        # validation names the file
    if len(scene.objects) < 2:
        return image
    r = scene.render
    total = 0
    for obj in scene.objects:
        m = scene.materials[obj.material]
        if reflects(m):
            total += max(6 * m.reflection_map_size ** 2, r.width * r.height)
    return total * REFLECTION_TEXEL_BYTES + image


#: seconds a reading of the available memory stands for (frames of a sequence come faster
#: than memory changes: each read /proc/meminfo, some 3 % of a small frame)
AVAILABLE_BYTES_SECONDS = 0.5
_available = (None, 0.0)


def available_bytes():
    """MemAvailable from /proc/meminfo, else physical memory (read again once the last
    reading is AVAILABLE_BYTES_SECONDS old)."""
    import time
    global _available
    value, when = _available
    now = time.monotonic()
    if value is not None and now - when < AVAILABLE_BYTES_SECONDS:
        return value
    value = None
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    value = int(line.split()[1]) * 1024
                    break
    except OSError:
        pass
    if value is None:
        value = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    _available = (value, now)
    return value


def check_extent(scene):
    """Refuse a frame whose samples the raster grid cannot address."""
    s = samples_per_axis(scene)
    r = scene.render
    if max(r.width, r.height) * s > MAX_SAMPLE_EXTENT:
        raise ResourceError(
            f"{scene.path}: render.width/height: {r.width}x{r.height} with {r.samples} samples "
            f"is {r.width * s}x{r.height * s} samples; at most {MAX_SAMPLE_EXTENT} per side")


def check_resources(scene, aovs=(), rows=None, columns=None):
    """Refuse, before allocating anything, a frame (or the part of it `rows` and `columns`
    name) whose buffers would not fit in one piece."""
    check_extent(scene)
    r = scene.render
    need, have = estimate_bytes(scene, aovs, rows, columns), available_bytes()
    if need > 0.8 * have:
        raise ResourceError(
            f"{scene.path}: render.width/height: {r.width}x{r.height} with {r.samples} samples "
            f"needs {need / 2**30:.1f} GiB of frame buffers; {have / 2**30:.1f} GiB available")


def preflight(scene, aovs=(), output=None, bits=8, half=False, region=None, max_memory=None):
    """Every check made before a render, and how it will be made: the region lies in the
    image, the frame's buffers fit in `max_memory` (bytes; default half the available
    memory) in one piece or in bands (`bands.plan`), and, when `output` is given, the image
    can be written there at that depth (in parts, when it is banded). Returns the
    bands.BandPlan. `shadeline render` and `shadeline validate` both call this, so validate
    passes nothing render refuses."""
    from . import bands
    unknown = set(aovs) - set(AOV_NAMES)
    if unknown:
        raise ValueError(f"unknown AOV {sorted(unknown)}; known: {AOV_NAMES}")
    plan = bands.plan(scene, aovs, region=region, max_memory=max_memory)
    if output is not None:
        from .output import check_output_path, check_streamable
        check_output_path(output, bits=bits, half=half)
        if plan.banded:
            check_streamable(output, plan.why_banded())
    return plan


def exposure_gain(exposure):
    """2^exposure as a finite float64 (float32's range is applied after multiplying: 2^128 is
    no float32, 0.3 x 2^129 is). Capped at 2^1023, which takes any non-zero float32 colour past
    float32's range, and keeps 0 x gain = 0."""
    return 2.0 ** min(exposure, 1023.0)


def check_meshes(scene):
    """Every error loading the scene's meshes would raise (a MeshError naming the scene file,
    the object's key path and the mesh), without building their normals."""
    from .errors import MeshError
    from .mesh_file import check_object
    try:
        for obj in scene.objects:
            check_object(obj)
    except MeshError as e:
        raise e.in_scene(scene.path) from None


# --------------------------------------------------------------------------------------------
# What a render keeps for the next one

class _LRU:
    """At most `size` entries, the least recently used dropped first."""

    def __init__(self, size):
        self.size = size
        self.entries = OrderedDict()

    def get(self, key, make):
        if key in self.entries:
            self.entries.move_to_end(key)
            return self.entries[key]
        value = make()
        self.entries[key] = value
        while len(self.entries) > self.size:
            self.entries.popitem(last=False)
        return value

    def clear(self):
        self.entries.clear()


class Reuse:
    """Meshes, world geometry (with its shadow maps) and working memory kept between renders
    in one process; `builds` counts what was made (not found) of each kind."""

    def __init__(self, meshes=64, geometries=2, scratch=2):
        self.meshes = _LRU(meshes)
        self.geometries = _LRU(geometries)
        self.scratch = _LRU(scratch)
        self.outputs = {}                # name -> the arrays renders last handed out
        self.builds = {"mesh": 0, "geometry": 0, "shadow map": 0}

    def clear(self):
        for cache in (self.meshes, self.geometries, self.scratch):
            cache.clear()
        self.outputs.clear()


REUSE = Reuse()


def needs_tangents(scene, obj):
    """Whether `obj`'s material has an anisotropic highlight (n_u != n_v) that shows: then
    its render mesh carries tangents."""
    m = scene.materials[obj.material]
    return m.anisotropic and m.specular > 0 and max(m.specular_color) > 0


def tangent_key(scene, obj):
    """What an object's render mesh adds to its `mesh_key`: its tangent setting, when it
    carries tangents (`needs_tangents`)."""
    return ("tangent", obj.tangent) if needs_tangents(scene, obj) else ()


def mesh_key(obj):
    """What an object's object-space mesh is made from: its primitive and parameters, or its
    mesh file (path, size, modification time), and its normals settings."""
    if obj.primitive is not None:
        source = ("primitive", obj.primitive, tuple(sorted(obj.params.items())))
    else:
        try:
            st = os.stat(obj.mesh)
            stamp = (st.st_size, st.st_mtime_ns, st.st_ino)
        except OSError:
            stamp = None                     # not there: loading it reports the error
        source = ("file", str(obj.mesh), stamp)
    return source + (obj.normals, obj.crease_angle_degrees)


def load_meshes(scene, reuse=None):
    """Object-space render meshes (positions, faces, unit normals), one per object (from
    `reuse` where it has them); a MeshError names the scene file, the object's key path and
    the mesh."""
    from .errors import MeshError
    from .mesh import object_mesh

    def build(obj):
        if reuse is not None:
            reuse.builds["mesh"] += 1
        return object_mesh(obj, tangents=needs_tangents(scene, obj))
    try:
        if reuse is None:
            return [build(obj) for obj in scene.objects]
        return [reuse.meshes.get(mesh_key(obj) + tangent_key(scene, obj),
                                 lambda obj=obj: build(obj))
                for obj in scene.objects]
    except MeshError as e:
        raise e.in_scene(scene.path) from None


@dataclass
class _Geometry:
    packed: object                   # pack.PackedGeometry
    bounds: list                     # effects.object_bounds: each object's world box
    shadow_maps: dict                # shadows.build's `reuse`


def _geometry(scene, meshes, reuse, meshes_key=None):
    """The scene's world-space geometry, packed; reused while every object is the same (with
    `meshes` given, only under `meshes_key`, the key its caller gives them)."""
    from .pack import pack_geometry

    def build(meshes):
        return _Geometry(pack_geometry(scene, meshes), object_bounds(scene, meshes), {})
    if reuse is None or (meshes is not None and meshes_key is None):
        return build(load_meshes(scene, reuse) if meshes is None else meshes)
    if meshes is None:
        keys = [mesh_key(o) for o in scene.objects]
    else:
        keys = [("given", meshes_key, i) for i in range(len(scene.objects))]
    key = (tuple((k, o.translate, o.rotate_degrees, o.scale, o.material,
                  scene.shading_of(o)) for k, o in zip(keys, scene.objects)),
           tuple(scene.materials))
    key += (tuple(tangent_key(scene, o) for o in scene.objects),)

    def build_reused():
        reuse.builds["geometry"] += 1
        return build(load_meshes(scene, reuse) if meshes is None else meshes)
    return reuse.geometries.get(key, build_reused)


def _scratch(reuse, threads, width, per_axis, transparent, want_aovs, columns):
    """Each thread's working memory (pack.Scratch) for shading `columns` of the `width`
    pixels of a row, kept for the next render of that size."""
    from .pack import CHUNK, POINT_COLUMNS, Scratch
    from .raster import BAND_PIXEL_ROWS
    from .resolve import MAX_LAYERS

    def build():
        band = BAND_PIXEL_ROWS * per_axis * width * per_axis
        row = columns * per_axis * per_axis
        layers = band if transparent else 0
        return Scratch(
            q=np.zeros((threads, band), np.float32), id=np.zeros((threads, band), np.int32),
            b1=np.zeros((threads, band), np.float32), b2=np.zeros((threads, band), np.float32),
            layer_start=np.zeros((threads, layers + 1), np.int64),
            layer_fill=np.zeros((threads, max(layers, 1)), np.int32),
            colour=np.zeros((threads, row, 3), np.float32),
            alpha=np.zeros((threads, row), np.float32),
            normal=np.zeros((threads, row if want_aovs else 1, 3), np.float32),
            order=np.zeros((threads, MAX_LAYERS), np.int64),
            points=np.zeros((threads, POINT_COLUMNS * CHUNK), np.float32),
            point_slot=np.zeros((threads, CHUNK), np.int64),
            point_tri=np.zeros((threads, CHUNK), np.int32),
            point_material=np.zeros((threads, CHUNK), np.int32),
            no_count=np.zeros((threads, 1), np.int32))
    if reuse is None:
        return build()
    return reuse.scratch.get((threads, width, per_axis, transparent, want_aovs, columns),
                             build)


# --------------------------------------------------------------------------------------------
# A frame

def render(scene, *, aovs=(), meshes=None, progress=None, effects=None, drop=True,
           reuse=REUSE, rows=None, columns=None, meshes_key=None):
    """Render `scene`. `meshes` may pass already loaded object meshes (and `meshes_key` a
    key naming them, under which `reuse` keeps the geometry made of them); `progress(stage)`
    is called as each stage starts; `effects` overrides the analysis (for tests and `cost`);
    `drop=False` keeps the lights and shadows the analysis finds reach nothing (for tests:
    the image is the same); `reuse` keeps what the next render may reuse (None: nothing is
    kept); `rows=(y0, y1)` and `columns=(x0, x1)` make only the pixels y0 <= y < y1,
    x0 <= x < x1 of the image (the result's rgba and AOVs are those pixels, identical to the
    same pixels of the whole: the bands that hold the rows are rasterized whole, and only
    the columns are shaded). A corrupt entry in Numba's on-disk cache is dropped and its
    kernels compiled again."""
    from .cache import resume_collection
    from .jit import retry_on_corrupt_cache
    width, height = scene.render.width, scene.render.height
    y0, y1 = (0, height) if rows is None else (int(rows[0]), int(rows[1]))
    if not 0 <= y0 < y1 <= height:
        raise ValueError(f"rows {rows} are not a part of rows 0..{height}")
    x0, x1 = (0, width) if columns is None else (int(columns[0]), int(columns[1]))
    if not 0 <= x0 < x1 <= width:
        raise ValueError(f"columns {columns} are not a part of columns 0..{width}")
    result = retry_on_corrupt_cache(lambda: _render(scene, aovs, meshes, progress, effects,
                                                    drop, reuse, y0, y1, x0, x1, meshes_key))
    # (The kernels are loaded: a command that paused the garbage collector collects again.)
    resume_collection()
    return result


def _map_render(scene, packed_geometry, mirrored_lights=False, shared=None):
    """A reflection map (reflection.py): the whole image of `scene` drawn from the given
    world geometry (its shadow maps kept in `shared` for the next face of a cube), as
    rgba (H, W, 4)."""
    geometry = _Geometry(packed_geometry, None, {} if shared is None else shared)
    r = scene.render
    result = _render(scene, (), None, None, None, False, None, 0, r.height, 0, r.width, None,
                     geometry=geometry, mirrored_lights=mirrored_lights)
    return result.rgba


def _render(scene, aovs, meshes, progress, effects, drop, reuse, y0, y1, x0, x1, meshes_key,
            geometry=None, mirrored_lights=False):
    from . import raster, resolve, shadows, warmup
    from .jit import get_threads, run_workers
    from .pack import (FLAT, GOURAUD, L_PROFILE_SIDE, M_OPACITY, Image, Lighting, Surfaces,
                       pack_scene, to_float32, with_profiles)

    def stage(name):
        if progress is not None:
            progress(name)
        return time.perf_counter()

    unknown = set(aovs) - set(AOV_NAMES)
    if unknown:
        raise ValueError(f"unknown AOV {sorted(unknown)}; known: {AOV_NAMES}")
    check_resources(scene, aovs, (y0, y1), (x0, x1))
    seconds = {}
    t = stage("load")
    # (A new machine: the other core compiles the band pass's shading-point kernel meanwhile,
    # then this render's variant, named once the effects are known.)
    warmup.start_if_cold(warmup.LATER)
    own_geometry = geometry is not None
    if not own_geometry:
        geometry = _geometry(scene, meshes, reuse, meshes_key)
    # The effects the scene turns on, without the lights that reach nothing.
    reach = light_reach(scene, geometry.bounds if drop else None)
    effects = scene_effects(scene, reach=reach) if effects is None else sorted(effects)
    scene = as_rendered(scene, reach)
    # (A new machine: the other core compiles the variant meanwhile, and what may come next.)
    warmup.hand_over(effects)
    # Bands: the scene's wavelengths when the spectral variant renders it, else RGB.
    spectral = "spectral" in effects
    packed = pack_scene(scene, None, geometry.packed,
                        bands=scene.render.wavelengths if spectral else 3, full=spectral)
    if mirrored_lights:
        # A mirrored light's profile frame changes hand: its side is the mirrored side.
        packed.lights[:, L_PROFILE_SIDE:L_PROFILE_SIDE + 3] *= -1.0
    seconds["load"] = time.perf_counter() - t

    # Geometry: every vertex to the raster grid once; faces set up, clipped where they
    # cross a plane, and binned per band of rows (opaque and transparent ones apart).
    t = stage("geometry")
    r = scene.render
    s = samples_per_axis(scene)
    ws, hs = r.width * s, r.height * s
    vertices = raster.project(packed.clip_from_world, packed.positions_world, ws, hs)
    seconds["geometry"] = time.perf_counter() - t
    t = stage("raster")
    transparent = None
    if "transparency" in effects and len(packed.faces):
        transparent = packed.materials[packed.face_material, M_OPACITY] < 1.0
        if not transparent.any():
            transparent = None
    common = dict(samples_per_axis=s, cull_backfaces=r.cull_backfaces,
                  perspective_correct=r.perspective_correct, vertices=vertices)
    setup, drawn = raster.prepare(packed.positions_world, packed.faces, packed.clip_from_world,
                                  ws, hs, select=None if transparent is None else ~transparent,
                                  **common)
    if transparent is not None:
        glass, drawn_glass = raster.prepare(packed.positions_world, packed.faces,
                                            packed.clip_from_world, ws, hs,
                                            select=transparent, **common)
        drawn += drawn_glass
    else:
        glass = _no_triangles(setup)
    seconds["raster"] = time.perf_counter() - t

    # Shade: shadow maps, Gouraud vertices and flat faces first; then, band by band, the
    # raster pass and the samples it leaves.
    t = stage("shade")
    shadow_maps, shadow_info = shadows.NO_MAPS
    if "shadows" in effects:
        before = len(geometry.shadow_maps)
        shadow_maps, shadow_info = shadows.build(
            scene, packed, None if reuse is None and not own_geometry else geometry.shadow_maps)
        if reuse is not None:
            reuse.builds["shadow map"] += len(geometry.shadow_maps) - before
            _trim_maps(geometry.shadow_maps)
    if "profile" in effects and len(packed.profile_texels):
        shadow_maps, shadow_info = with_profiles(packed.profile_texels, shadow_maps,
                                                 shadow_info)
    # The environment and the reflection maps: after the shadow maps, rows and texels.
    shadow_rows = int(len(shadow_info))
    materials, face_material = packed.materials, packed.face_material
    background = to_float32(r.background)
    reflection_maps = {"planar": 0, "cube": 0}
    if "environment" in effects or "reflection" in effects:
        from . import reflection
        (shadow_maps, shadow_info, materials, face_material, background,
         reflection_maps) = reflection.attach(
            scene, geometry.packed, effects, shadow_maps, shadow_info, materials,
            face_material, _map_render)
    lighting = Lighting(materials, packed.lights, packed.ambient, packed.eye,
                        shadow_maps, shadow_info, packed.fog, packed.spectra)
    two_sided = not r.cull_backfaces
    want_aovs = "depth" in aovs or "normal" in aovs
    threads = get_threads()
    columns = x1 - x0
    scratch = _scratch(reuse, threads, r.width, s, transparent is not None, want_aovs, columns)
    n_vertices = len(packed.positions_world)
    gouraud_faces = packed.face_mode == GOURAUD
    gouraud, flat = bool(gouraud_faces.any()), bool((packed.face_mode == FLAT).any())
    # (Filled below, once the variant is at hand.)
    vertex_colors = np.zeros((n_vertices if gouraud else 1, 2, 3), np.float32)
    face_colors = np.zeros((len(packed.faces) if flat else 1, 2, 3), np.float32)
    surfaces = Surfaces(packed.positions_world, packed.positions32, packed.normals_world,
                        packed.faces, face_material, packed.face_mode, vertex_colors,
                        face_colors, packed.tangents_world)
    whole = (y0, y1, x0, x1) == (0, r.height, 0, r.width)
    count_inline = "fragments" in aovs and s == 1 and transparent is None and whole
    n_bands = len(setup.band_start) - 1
    rows = y1 - y0
    rgba = _output(reuse, "rgba", (rows, columns, 4))
    depth = np.zeros((rows, columns) if want_aovs else (1, 1), dtype=np.float32)
    normal = np.zeros((rows, columns, 3) if want_aovs else (1, 1, 3), dtype=np.float32)
    fragments = np.zeros(r.width * r.height if count_inline else 1, np.int32)
    covered = np.zeros(n_bands, np.int64)
    image = Image(rgba, depth, normal, fragments, covered, y0, x0)
    # (Read from /proc/meminfo only where there are transparent fragments to list.)
    layers_fit = layer_capacity(threads) if transparent is not None else 0
    band_status = np.zeros(n_bands, np.int64)
    band_args = (setup, glass, surfaces, lighting, image, scratch, s, background,
                 exposure_gain(r.exposure), want_aovs, layers_fit, band_status)
    shade = _variant(effects, band_args)
    # Gouraud's vertices and flat faces lit, then every band rasterized and shaded.
    if gouraud:
        vertex_material = np.zeros(n_vertices, dtype=np.int32)
        vertex_material[packed.faces] = face_material[:, None]
        needed = np.zeros(n_vertices, dtype=np.bool_)
        needed[packed.faces[gouraud_faces]] = True
        resolve.shade_vertices(_address(shade.shade_points), packed.positions_world,
                               packed.normals_world, packed.tangents_world, vertex_material,
                               needed, lighting, two_sided, vertex_colors)
    if flat:
        resolve.shade_faces(_address(shade.shade_points), packed.positions_world, packed.faces,
                            packed.tangents_world, face_material, packed.face_mode,
                            lighting, two_sided, face_colors)
    run_workers(resolve.render_bands, _address(shade.shade_points), *band_args)
    if (band_status < 0).any():
        need = int(-band_status.min()) * 16 * threads
        raise ResourceError(f"{scene.path}: materials: the transparent surfaces need "
                            f"{need / 2**30:.1f} GiB of transparent fragments; "
                            f"{available_bytes() / 2**30:.1f} GiB available")
    if "fragments" in aovs and not count_inline:
        # Counted at the pixel centres, over the bands that hold the rows only.
        fragments = raster.count_fragments(
            packed.positions_world, packed.faces, packed.clip_from_world, r.width, r.height,
            cull_backfaces=r.cull_backfaces, rows=None if whole else (y0, y1),
            vertices=vertices if s == 1 else None)
    seconds["shade"] = time.perf_counter() - t

    out_aovs = {}
    if "depth" in aovs:
        out_aovs["depth"] = depth[..., None]
    if "normal" in aovs:
        out_aovs["normal"] = normal
    if "fragments" in aovs:
        counted = fragments.reshape(-1, r.width, 1)
        if counted.shape[0] == r.height:
            counted = counted[y0:y1]
        out_aovs["fragments"] = counted[:, x0:x1].astype(np.float32)
    stats = {
        "width": r.width,
        "height": r.height,
        "rows": [y0, y1],
        "columns": [x0, x1],
        "samples": r.samples,
        "triangles": drawn,
        "pixels_shaded": int(covered.sum()),
        "effects": list(effects),
        "variant": shade.VARIANT,
        "wavelengths": r.wavelengths if spectral else 3,
        "shadow_maps": shadow_rows if "shadows" in effects else 0,
        "reflection_maps": reflection_maps,
        "transparent_fragments": int(band_status.sum()),
        "seconds": seconds,
    }
    return RenderResult(rgba=rgba, aovs=out_aovs, stats=stats)


def _variant(effects, band_args):
    """The variant of `effects`. Where the warm-up process is compiling it (a new machine),
    this process compiles the row kernels' environment lookup and the band kernel's raster
    pass meanwhile, then, once the warm-up's shading-point kernel is in the cache, the row
    kernel the warm-up leaves to it (which calls that one) and the layer lists' allocation,
    then, once the warm-up's row kernel is in the cache too, the band kernel itself (for
    every variant's entry-point type, with the types of `band_args`); the variant is then
    waited for and loaded from the cache. Where a worker of `cost` compiles it
    (variants.Precompiling), this process compiles the band kernel and all its callees
    meanwhile."""
    from . import variants, warmup
    if warmup.compiling(effects):
        # (The environment lookup of both row kernels first: the warm-up's row kernel then
        # finds it in the cache.)
        _band_kernel_ahead(band_args, ("_environment_backdrop", "raster_band", "chunk",
                                       "_shade_pixel_row_direct", "_layer_lists", "row"))
        warmup.wait_for("variant")
    precompiling = variants.compiling_elsewhere(effects)
    if precompiling is not None:
        # A worker of `cost` compiles the variant: this process compiles all the rest.
        _band_kernel_ahead(band_args, ("_environment_backdrop", "raster_band", "_shade_chunk",
                                       "_shade_pixel_row", "_shade_pixel_row_direct",
                                       "_layer_lists"))
        return precompiling.load(effects)
    return variants.load(effects)


def _address(entry):
    """What the kernels called from Python take for a variant's entry point: its address
    (jit.entry_at); in plain Python (NUMBA_DISABLE_JIT) the entry itself."""
    from . import jit
    return entry if jit.PLAIN_PYTHON else entry.address


def _band_kernel_ahead(band_args, steps):
    """Compile the band kernel for every variant's entry-point type and the types of
    `band_args`, after `steps` in order: each a kernel it calls, compiled here
    (warmup.compile_callee), or one of warmup.STEPS, waited for."""
    from . import resolve, warmup
    for step in steps:
        if step in warmup.STEPS:
            warmup.wait_for(step)
        else:
            warmup.compile_callee(step, band_args)
    warmup.compile_with(resolve.render_bands, (0, 1, 0) + tuple(band_args))


def layer_capacity(threads):
    """How many transparent fragments one band may list: each of `threads` bands at once
    within 80 % of the available memory (16 bytes a fragment)."""
    return int(0.8 * available_bytes() / 16 / threads)


#: output arrays kept per name: the one a sequence writes on its writer thread while the
#: next frame renders into the other
KEPT_OUTPUTS = 2


def _output(reuse, name, shape):
    """A new float32 array for the caller to keep: one of the last KEPT_OUTPUTS handed out
    when nobody holds it any more (its pages are already mapped: writing 33 MB of fresh
    pages costs a few milliseconds of page faults), else a fresh one."""
    if reuse is None:
        return np.empty(shape, np.float32)
    kept = reuse.outputs.setdefault(name, [])
    for i in range(len(kept)):
        # Referenced only by `kept` and getrefcount's own argument.
        if kept[i].shape == shape and sys.getrefcount(kept[i]) <= 2:
            return kept[i]
    fresh = np.empty(shape, np.float32)
    kept.append(fresh)
    del kept[:-KEPT_OUTPUTS]
    return fresh


def _no_triangles(setup):
    """A Setup with the same arrays and no triangle in any band."""
    return setup._replace(band_start=np.zeros_like(setup.band_start),
                          band_tris=np.zeros(0, np.int32))


#: shadow maps kept per geometry (the lights of the last few frames)
MAX_KEPT_MAP_BYTES = 256 * 2 ** 20


def _trim_maps(maps):
    """Drop the oldest maps until those kept take at most MAX_KEPT_MAP_BYTES."""
    while sum(m.nbytes for m in maps.values()) > MAX_KEPT_MAP_BYTES and len(maps) > 1:
        maps.pop(next(iter(maps)))
