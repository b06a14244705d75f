"""On a new machine: the scene's variant and the generic kernels a later scene may need,
compiled on a spare core while the first render compiles the rest.

A first render compiles the kernels every scene uses (projection, set-up, the raster and
resolve passes: most of the 11 s a new machine spent on scenes/default.toml) and the scene's
variant, one after the other on one core, while the other core idles. The render now starts
a process of its own (`start_if_cold`) that compiles, on that core,

1. the scene's variant, which the render does not wait for until it must call it: the
   kernels that call a variant are compiled first, with the type every variant's entry
   point has (jit.shading_entry_type; pipeline._variant), and the variant is then loaded
   from the cache;
2. then the generic kernels that only some scenes need: clipping at the near plane and the
   guard band, and the whole-map raster pass of shadow maps, so that the first scene with
   shadows, or with geometry across the near plane, pays for its variant alone;
3. last, the kernels every variant with shadows or reflection shares (shade_once.py: the
   shadow maps' visibility, the reflection term), through a tiny scene's render.

Nothing is lost if that process fails or is slow: a render that finds it gone compiles the
variant itself. It is a daemon, stopped at this process's exit if it is not done (Numba
writes each cache file whole, so a stopped compile leaves nothing half-made). It starts only
where it can help: the render kernels not compiled yet (this process is about to spend
seconds compiling), the clipping kernels not either, a cache that other processes share, a
second core, and not inside a worker process of --jobs or a cluster.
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


def start_if_cold(effects=None):
    """Start the warm-up process once per process where `wanted()`, compiling the variant of
    `effects` (a list, or None for none) and then the generic kernels; returns it (or None).
    It is `python -m renderer.warmup`, not a multiprocessing child: that would run the
    caller's own script again in it, where the script has no `if __name__ == "__main__"`."""
    global _started
    if _started is not None:
        return _started or None
    _started = False
    if not wanted():
        return None
    import atexit
    import json
    import subprocess
    import sys
    from pathlib import Path
    # Run from the package's own folder (a `renderer` folder where the user works must not
    # stand in for this one), with the cache folders made absolute where they were not.
    home = str(Path(__file__).resolve().parent.parent)
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([home] + ([env["PYTHONPATH"]]
                                                  if env.get("PYTHONPATH") else []))
    for key in ("SHADELINE_CACHE_DIR", "NUMBA_CACHE_DIR", "XDG_CACHE_HOME"):
        if env.get(key):
            env[key] = os.path.abspath(env[key])
    argument = "-" if effects is None else json.dumps(sorted(effects))
    try:
        process = subprocess.Popen([sys.executable, "-m", "renderer.warmup", argument],
                                   stdin=subprocess.DEVNULL, stdout=subprocess.PIPE,
                                   stderr=subprocess.DEVNULL, env=env, cwd=home, text=True)
    except OSError:
        return None
    process.effects = None if effects is None else sorted(effects)
    process.variant_done = effects is None
    atexit.register(_stop, process)
    _started = process
    return process


def _stop(process):
    if process.poll() is None:
        process.kill()
        process.wait()


def decline():
    """No warm-up process for this one (a command that compiles its variants in processes of
    its own already: `cost`)."""
    global _started
    if _started is None:
        _started = False


def compiling(effects):
    """Whether the warm-up process was handed the variant of `effects` and has not said it
    is done with it."""
    process = _started or None
    return (process is not None and not process.variant_done
            and process.effects == sorted(effects))


def wait_for(effects):
    """Until the warm-up process is done with the variant of `effects` (at once where it is
    not compiling it; where it ends without, the caller compiles the variant itself)."""
    if compiling(effects):
        _started.stdout.readline()           # its line, or "" as it ends
        _started.variant_done = True


def _main(argument):
    """The warm-up process: the variant of the effects `argument` names (JSON, or "-"),
    a line on stdout once it is in the cache, then the generic kernels, then the shared
    ones (the module's steps 1 to 3)."""
    import json
    import signal
    signal.signal(signal.SIGINT, signal.SIG_IGN)      # the caller stops it
    from .cache import choose_numba_cache
    choose_numba_cache()
    if argument != "-":
        from .variants import load
        load(json.loads(argument))
    print("variant", flush=True)
    compile_generic()
    compile_shared()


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


# One reflective sphere lit by a light with shadows (kept: render(drop=False); it has no other
# object to shadow) and nothing else to reflect: its variant calls the kernels every
# variant with shadows or reflection shares (shade_once.py), with the types any variant gives
# them.
_SHARED_SCENE = """
[render]
width = 8
height = 8
[camera]
position = [0.0, 0.0, 3.0]
[materials.mirror]
reflectivity = 0.5
[[lights]]
type = "point"
position = [1.0, 2.0, 2.0]
shadows = true
shadow_map_size = 16
[[objects]]
primitive = "sphere"
material = "mirror"
"""


def compile_shared():
    """Compile (or load) shade_once.py's kernels: a render of a tiny scene whose variant calls
    them (compiling that variant as well, which no other scene may need)."""
    from . import pipeline
    from .scene_file import parse_scene
    return pipeline.render(parse_scene(_SHARED_SCENE, "<warm-up>"), reuse=None, drop=False)


if __name__ == "__main__":
    import sys
    _main(sys.argv[1])
