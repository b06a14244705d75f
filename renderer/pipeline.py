"""The one place the stages meet: load meshes -> pack -> transform -> clip -> raster -> shade.

`render(scene)` returns the final linear RGBA image (background under it, alpha = covered
share of samples, exposure applied), the requested AOVs and the statistics `--stats` prints.
"""
from dataclasses import dataclass, field
import math
import os
import time

import numpy as np

from . import transform
from .effects import as_rendered, light_reach, object_bounds, scene_effects
from .errors import ResourceError

AOV_NAMES = ("depth", "normal", "fragments")
MAX_SAMPLE_EXTENT = 2 ** 20        # width x sqrt(samples): the guard band needs the headroom


@dataclass
class RenderResult:
    rgba: np.ndarray                 # (H, W, 4) float32
    aovs: dict = field(default_factory=dict)   # name -> (H, W, C) float32
    stats: dict = field(default_factory=dict)


def samples_per_axis(scene):
    return int(round(scene.render.samples ** 0.5))


def estimate_bytes(scene, aovs=()):
    """Memory the frame buffers need (the mesh is extra, and loaded only after this check)."""
    from .pack import LAYER_INDEX_BYTES, SAMPLE_BYTES
    s = samples_per_axis(scene)
    pixels = scene.render.width * scene.render.height
    per_sample = SAMPLE_BYTES + (4 if "fragments" in aovs and s == 1 else 0)
    if any(m.opacity < 1 for m in scene.materials.values()):
        per_sample += LAYER_INDEX_BYTES   # each sample's slice of the fragment lists
    per_pixel = 16 + 1 + 16 + (4 if "fragments" in aovs else 0)
    if "fragments" in aovs and s > 1:
        per_pixel += SAMPLE_BYTES   # the coverage pass at pixel centres
    return pixels * (s * s * per_sample + per_pixel) + map_bytes(scene)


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
    return total * 20        # the map, plus the sample buffer it is rendered through


def available_bytes():
    """MemAvailable from /proc/meminfo, else physical memory."""
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    return os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")


def check_resources(scene, aovs=()):
    """Refuse, before allocating anything, a frame whose buffers would not fit."""
    s = samples_per_axis(scene)
    r = scene.render
    if max(r.width, r.height) * s > MAX_SAMPLE_EXTENT:
        raise ResourceError(
            f"{scene.path}: render.width/height: {r.width}x{r.height} with {r.samples} samples "
            f"is {r.width * s}x{r.height * s} samples; at most {MAX_SAMPLE_EXTENT} per side")
    need, have = estimate_bytes(scene, aovs), available_bytes()
    if need > 0.8 * have:
        raise ResourceError(
            f"{scene.path}: render.width/height: {r.width}x{r.height} with {r.samples} samples "
            f"needs {need / 2**30:.1f} GiB of frame buffers; {have / 2**30:.1f} GiB available")


def preflight(scene, aovs=(), output=None, bits=8, half=False):
    """Every check made before a render: the frame's buffers fit (`check_resources`) and,
    when `output` is given, the image can be written there at that depth. `shadeline render`
    and `shadeline validate` both call this, so validate passes nothing render refuses."""
    unknown = set(aovs) - set(AOV_NAMES)
    if unknown:
        raise ValueError(f"unknown AOV {sorted(unknown)}; known: {AOV_NAMES}")
    check_resources(scene, aovs)
    if output is not None:
        from .output import check_output_path
        check_output_path(output, bits=bits, half=half)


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


def load_meshes(scene):
    """Object-space render meshes (positions, faces, unit normals), one per object; a
    MeshError names the scene file, the object's key path and the mesh."""
    from .errors import MeshError
    from .mesh import object_mesh
    try:
        return [object_mesh(obj) for obj in scene.objects]
    except MeshError as e:
        raise e.in_scene(scene.path) from None


def render(scene, *, aovs=(), meshes=None, progress=None, effects=None, drop=True):
    """Render `scene`. `meshes` may pass already loaded object meshes; `progress(stage)` is
    called as each stage starts; `effects` overrides the analysis (for tests and `cost`);
    `drop=False` keeps the lights and shadows the analysis finds reach nothing (for tests:
    the image is the same). A corrupt entry in Numba's on-disk cache is dropped and its
    kernels compiled again."""
    from .jit import retry_on_corrupt_cache
    return retry_on_corrupt_cache(lambda: _render(scene, aovs, meshes, progress, effects, drop))


def _render(scene, aovs, meshes, progress, effects, drop):
    from . import clip, raster, shadows, variants
    from .pack import FLAT, GOURAUD, M_OPACITY, pack_scene, to_float32

    def stage(name):
        if progress is not None:
            progress(name)
        return time.perf_counter()

    preflight(scene, aovs)
    seconds = {}
    t = stage("load")
    if meshes is None:
        meshes = load_meshes(scene)
    # The effects the scene turns on, without the lights that reach nothing.
    reach = light_reach(scene, object_bounds(scene, meshes) if drop else None)
    effects = scene_effects(scene, reach=reach) if effects is None else sorted(effects)
    scene = as_rendered(scene, reach)
    shade = variants.load(effects)
    packed = pack_scene(scene, meshes)
    seconds["load"] = time.perf_counter() - t

    # Geometry: world -> clip space, then clip against near, far and the guard band.
    t = stage("geometry")
    r = scene.render
    s = samples_per_axis(scene)
    ws, hs = r.width * s, r.height * s
    positions_clip = transform.apply_homogeneous(packed.clip_from_world, packed.positions_world)
    corners_clip, corners_bary, source = clip.clip_triangles(positions_clip, packed.faces, ws, hs)
    seconds["geometry"] = time.perf_counter() - t

    # Raster: opaque triangles into the sample buffer, then transparent ones into per-sample
    # lists of the fragments in front of it; fragments are counted at pixel centres.
    t = stage("raster")
    transparent = np.zeros(len(source), dtype=np.bool_)
    if "transparency" in effects:
        transparent = packed.materials[packed.face_material[source], M_OPACITY] < 1.0
    count_inline = "fragments" in aovs and s == 1 and not transparent.any()
    if transparent.any():
        opaque = ~transparent
        solid = corners_clip[opaque], corners_bary[opaque], source[opaque]
    else:
        solid = corners_clip, corners_bary, source          # no copy when all are opaque
    tris = raster.Triangles(*solid, ws, hs, samples_per_axis=s,
                            cull_backfaces=r.cull_backfaces,
                            perspective_correct=r.perspective_correct)
    buf = raster.SampleBuffer(ws, hs, count_inline)
    tris.draw(buf, count_fragments=count_inline)
    drawn = tris.count
    layers = raster.Layers.empty()
    if transparent.any():
        glass = raster.Triangles(corners_clip[transparent], corners_bary[transparent],
                                 source[transparent], ws, hs, samples_per_axis=s,
                                 cull_backfaces=r.cull_backfaces,
                                 perspective_correct=r.perspective_correct)
        try:
            layers = raster.rasterize_layers(glass, buf, max_bytes=0.8 * available_bytes())
        except MemoryError as e:
            raise ResourceError(f"{scene.path}: materials: the transparent surfaces need {e}; "
                                f"{available_bytes() / 2**30:.1f} GiB available") from None
        drawn += glass.count
    fragments = None
    if "fragments" in aovs:
        if count_inline:
            fragments = buf.fragments
        else:
            centres, _ = raster.rasterize(corners_clip, corners_bary, source, r.width,
                                          r.height, cull_backfaces=r.cull_backfaces,
                                          perspective_correct=r.perspective_correct,
                                          count_fragments=True)
            fragments = centres.fragments
    seconds["raster"] = time.perf_counter() - t

    # Shade: shadow maps, Gouraud vertices and flat faces first, then every sample.
    t = stage("shade")
    shadow_maps, shadow_info = shadows.NO_MAPS
    if "shadows" in effects:
        shadow_maps, shadow_info = shadows.build(scene, packed)
    lighting = (packed.materials, packed.lights, packed.ambient, packed.eye)
    two_sided = not r.cull_backfaces
    n_vertices = len(packed.positions_world)
    vertex_material = np.zeros(n_vertices, dtype=np.int32)
    vertex_material[packed.faces] = packed.face_material[:, None]
    gouraud_vertices = np.zeros(n_vertices, dtype=np.bool_)
    gouraud_vertices[packed.faces[packed.face_mode == GOURAUD]] = True
    vertex_colors = np.zeros((n_vertices if gouraud_vertices.any() else 1, 2, 3), np.float32)
    if gouraud_vertices.any():
        shade.shade_vertices(packed.positions_world, packed.normals_world, vertex_material,
                             gouraud_vertices, *lighting, two_sided, shadow_maps, shadow_info,
                             vertex_colors)
    any_flat = bool((packed.face_mode == FLAT).any())
    face_colors = np.zeros((len(packed.faces) if any_flat else 1, 2, 3), np.float32)
    if any_flat:
        shade.shade_faces(packed.positions_world, packed.faces, packed.face_material,
                          packed.face_mode, *lighting, two_sided, shadow_maps, shadow_info,
                          face_colors)
    want_aovs = "depth" in aovs or "normal" in aovs
    rgba = np.zeros((r.height, r.width, 4), dtype=np.float32)
    depth = np.zeros((r.height, r.width) if want_aovs else (1, 1), dtype=np.float32)
    normal = np.zeros((r.height, r.width, 3) if want_aovs else (1, 1, 3), dtype=np.float32)
    covered = np.zeros((r.height, r.width), dtype=np.bool_)
    shade.shade_samples(buf.depth_q, buf.sample_id, buf.b1, buf.b2, r.width, r.height, s,
                        packed.positions_world, packed.positions_world.astype(np.float32),
                        packed.normals_world, packed.faces, packed.face_material,
                        packed.face_mode, vertex_colors, face_colors, *lighting,
                        to_float32(r.background), exposure_gain(r.exposure),
                        shadow_maps, shadow_info, packed.fog,
                        layers.start, layers.q, layers.id, layers.b1, layers.b2, want_aovs,
                        rgba, depth, normal, covered)
    seconds["shade"] = time.perf_counter() - t

    out_aovs = {}
    if "depth" in aovs:
        out_aovs["depth"] = depth[..., None]
    if "normal" in aovs:
        out_aovs["normal"] = normal
    if fragments is not None:
        out_aovs["fragments"] = fragments.reshape(r.height, r.width, 1).astype(np.float32)
    stats = {
        "width": r.width,
        "height": r.height,
        "samples": r.samples,
        "triangles": drawn,
        "pixels_shaded": int(covered.sum()),
        "effects": list(effects),
        "variant": shade.VARIANT,
        "shadow_maps": int(len(shadow_info)) if "shadows" in effects else 0,
        "transparent_fragments": int(layers.start[-1]),
        "seconds": seconds,
    }
    return RenderResult(rgba=rgba, aovs=out_aovs, stats=stats)
