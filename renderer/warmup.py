"""On a new machine: the generic kernels a later scene may need, compiled on a spare core
while the first render compiles its own.

A first render compiles the kernels every scene uses (projection, set-up, the raster and
resolve passes: 8 of the 11 s a new machine spends on scenes/default.toml) on one core, and
the other core idles. Two kernels' worth of code are generic but needed only by some scenes:
clipping at the near plane and the guard band, and the whole-map raster pass of shadow maps
(1.3 s to compile; a scene with shadows needs both, and so does one whose geometry crosses
the near plane). They compile then, in a process of their own (`start_if_cold`), so that the
first scene with shadows pays for its variant alone.

Nothing waits for that process: it is a daemon, stopped at this process's exit if it is not
done (Numba writes each cache file whole, so a stopped compile leaves nothing half-made). It
starts only where it can help: the render kernels not compiled yet (this process is about to
spend seconds compiling), the clipping kernels not either, a cache that other processes
share, a second core, and not inside a worker process of --jobs or a cluster.
"""
import os

#: the environment variable that turns the warm-up off (SHADELINE_WARMUP=0)
SWITCH = "SHADELINE_WARMUP"

# A point light with shadows above a floor that reaches behind it: its cube map's side faces
# clip the floor at their near planes.
_SCENE = """
[render]
width = 8
height = 8
[camera]
position = [0.0, 1.0, 3.0]
[[lights]]
type = "point"
position = [0.0, 1.0, 0.0]
shadows = true
shadow_map_size = 16
[[objects]]
primitive = "plane"
scale = [20.0, 1.0, 20.0]
[[objects]]
primitive = "sphere"
translate = [0.0, 0.3, 0.0]
scale = [0.3, 0.3, 0.3]
"""

_started = None


def _cached(module, qualname):
    """Whether Numba's on-disk cache holds an index for kernel `qualname` of `module`."""
    from .jit import cache_folders
    pattern = f"{module}.{qualname}-*.nbi"
    return any(any(folder.rglob(pattern)) for folder in cache_folders() if folder.is_dir())


def wanted():
    """Whether a warm-up would help this process now (see the module's docstring)."""
    import multiprocessing

    from .batch import cores
    from .variants import _shared_cache
    if os.environ.get(SWITCH, "1") == "0" or multiprocessing.parent_process() is not None:
        return False
    if cores() < 2 or os.environ.get("NUMBA_DISABLE_JIT", "0") not in ("", "0"):
        return False
    return (not _cached("resolve", "render_bands") and not _cached("clip", "_clip_world_faces")
            and _shared_cache())


def start_if_cold():
    """Start the warm-up process once per process where `wanted()`; returns it (or None)."""
    global _started
    if _started is not None:
        return _started or None
    _started = False
    if not wanted():
        return None
    import multiprocessing
    process = multiprocessing.get_context("spawn").Process(
        target=compile_generic, name="shadeline-warmup", daemon=True)
    process.start()
    _started = process
    return process


def compile_generic():
    """Compile (or load) the kernels of clipping and of shadow maps: what the warm-up process
    runs, with the argument types a scene's render gives them."""
    from . import pipeline, shadows
    from .pack import pack_scene
    from .scene_file import parse_scene
    scene = parse_scene(_SCENE, "<warm-up>")
    geometry = pipeline._geometry(scene, None, None)
    packed = pack_scene(scene, None, geometry.packed, bands=3, full=False)
    return shadows.build(scene, packed)
