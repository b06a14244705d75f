"""On a new machine: the scene's variant and the generic kernels a later scene may need,
compiled on a spare core while the first render compiles the rest.

A first render compiles the kernels every scene uses (projection, set-up, the raster and
resolve passes: most of the 11 s a new machine spent on scenes/default.toml) and the scene's
variant, one after the other on one core, while the other core idles. The render now starts
a process of its own (`start_if_cold`, as the render begins) that compiles, on that core,

1. the shading-point kernel of the band pass (resolve._shade_chunk: resolving samples into
   points and handing them to the variant), then the kernel of a row of pixels made of
   several samples or of transparent fragments (resolve._shade_pixel_row, which calls it),
   for the argument types the band kernel will call them with: they are the same for every
   scene, and come from the render of a tiny scene up to its band kernel, run as plain
   Python (`band_arguments`: no kernel is compiled for it). The render meanwhile compiles
   the mesh, set-up and raster kernels, then, once the shading-point kernel is in the
   cache, the kernel of a row of one sample per pixel (_shade_pixel_row_direct) and the
   layer lists' allocation, then waits for the other row kernel before it compiles the band
   kernel that calls them all;
2. the 8-bit sRGB encoding of a PNG's pixels (the render's last kernel), then the scene's
   variant (its effects handed over on stdin once the render knows them: `hand_over`),
   which the render does not wait for until it must call it: the band kernel is compiled
   first, with the type every variant's entry point has (jit.shading_entry_type;
   pipeline._variant), and the variant is then loaded from the cache;
3. then the kernels of smooth normals (the first render ran their Python functions on its
   small meshes: mesh.COLD_PYTHON_FACES) and the generic kernels that only some scenes
   need: clipping at the near plane and the guard band, and the whole-map raster pass of
   shadow maps, so that the first scene with shadows, or with geometry across the near
   plane, pays for its variant alone;
4. last, the kernels every variant with shadows or reflection shares (shade_once.py: the
   shadow maps' visibility, the reflection term), through a tiny scene's render.

Nothing is lost if that process fails or is slow: a render that finds it gone compiles the
variant itself. A render that ends before it is done leaves it to finish on its own (a few
seconds: the first render now ends before the warm-up's last steps, which are for the next
scene); told no variant by then, it compiles none. Numba writes each cache file whole, so a
compile stopped midway leaves nothing half-made, and one made twice is the same. It starts only
where it can help: the render kernels not compiled yet (this process is about to spend
seconds compiling), the clipping kernels not either, a cache that other processes share, a
second core, and not inside a worker process of --jobs or a cluster.
"""
import json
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
    """Whether Numba's on-disk cache holds an index for kernel `qualname` of `module`: in a
    cache folder itself (__pycache__ beside the sources) or in one of its folders per source
    folder ($NUMBA_CACHE_DIR), where Numba puts them."""
    from .jit import cache_folders
    pattern = f"{module}.{qualname}-*.nbi"
    return any(any(folder.glob(pattern)) or any(folder.glob(f"*/{pattern}"))
               for folder in cache_folders() if folder.is_dir())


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


#: start_if_cold's `effects` for a variant named later (hand_over)
LATER = "later"


def start_if_cold(effects=None):
    """Start the warm-up process once per process where `wanted()`, compiling the variant of
    `effects` (a list; None for none; LATER: the one `hand_over` names) and then the generic
    kernels; returns it (or None). It is `python -m renderer.warmup`, not a multiprocessing
    child: that would run the caller's own script again in it, where the script has no
    `if __name__ == "__main__"`."""
    global _started
    if _started is not None:
        return _started or None
    _started = False
    if not wanted():
        return None
    import atexit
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
    env[SWITCH] = "0"                 # its own renders start no warm-up process of theirs
    later = isinstance(effects, str) and effects == LATER
    argument = ("?" if later else "-" if effects is None else json.dumps(sorted(effects)))
    try:
        process = subprocess.Popen([sys.executable, "-m", "renderer.warmup", argument],
                                   stdin=subprocess.PIPE if later else subprocess.DEVNULL,
                                   stdout=subprocess.PIPE, stderr=subprocess.DEVNULL,
                                   env=env, cwd=home, text=True)
    except OSError:
        return None
    process.effects = None if effects is None or later else sorted(effects)
    process.variant_done = effects is None
    process.awaiting = later
    process.said = set()
    atexit.register(_leave, process)
    _started = process
    return process


def _leave(process):
    """At this process's exit: a warm-up still waiting to be told a variant goes on without
    one (its later steps are for the next scene's render)."""
    if getattr(process, "awaiting", False):
        process.awaiting = False
        try:
            process.stdin.close()
        except OSError:
            pass


def decline():
    """No warm-up process for this one (a command that compiles its variants in processes of
    its own already: `cost`)."""
    global _started
    if _started is None:
        _started = False


def hand_over(effects):
    """Name the variant to a warm-up process started for one named LATER (once; nothing
    where there is none, or where it was named already)."""
    process = _started or None
    if process is None or not getattr(process, "awaiting", False):
        return
    process.awaiting = False
    process.effects = sorted(effects)
    try:
        process.stdin.write(json.dumps(process.effects) + "\n")
        process.stdin.close()
    except (OSError, ValueError):
        process.variant_done = True          # gone: the render compiles its variant itself


def started():
    """Whether this process started a warm-up process (a new machine: the render kernels
    were not in the cache as it began)."""
    return bool(_started)


def compiling(effects):
    """Whether the warm-up process was handed the variant of `effects` and has not said it
    is done with it."""
    process = _started or None
    return (process is not None and not process.variant_done
            and process.effects == sorted(effects))


#: what the warm-up process says, in this order, as each is in the cache: the shading-point
#: kernel, the row kernel, the variant
STEPS = ("chunk", "row", "variant")


def wait_for(step):
    """Until the warm-up process says `step` (one of STEPS) or ends (then the caller compiles
    it itself); at once where no warm-up process is compiling a variant."""
    process = _started or None
    if process is None or process.variant_done:
        return
    said = getattr(process, "said", set())
    while step not in said:
        line = process.stdout.readline()     # its next line, or "" as it ends
        if not line:
            said.update(STEPS)
            break
        said.add(line.strip())
    if "variant" in said:
        process.variant_done = True


def _main(argument):
    """The warm-up process: the shading-point kernel, a line "chunk" on stdout once it is
    in the cache; the row kernel, a line "row"; the variant of the effects `argument` names
    (JSON; "-" for none; "?": the JSON line stdin brings), after the sRGB encoding, a line
    "variant"; then the generic kernels, then the shared ones (the module's steps 1 to 4)."""
    import signal
    import sys
    signal.signal(signal.SIGINT, signal.SIG_IGN)      # the caller stops it
    decline()                                         # its own renders start none
    from .cache import choose_numba_cache
    choose_numba_cache()
    try:
        band_args = band_arguments()
    except Exception:                 # (the render compiles them all itself)
        band_args = None
    compile_callee("_shade_chunk", band_args)
    _say("chunk")
    compile_callee("_shade_pixel_row", band_args)
    _say("row")
    # The render's last kernel, before the variant: the render compiles the band kernel
    # meanwhile, which takes longer than both, and reached the encoding before the warm-up
    # had it cached when it came after.
    compile_output()
    if argument == "?":
        argument = sys.stdin.readline().strip() or "-"
    if argument != "-":
        from .variants import load
        load(json.loads(argument))
    _say("variant")
    compile_generic()
    compile_shared()


def compile_output():
    """Compile (or load) the 8-bit sRGB encoding of a PNG's pixels (srgb._quantize8), which
    the first render calls last."""
    import numpy as np

    from . import srgb
    return srgb.quantize(np.zeros((1, 1, 4), np.float32))


def _say(step):
    """Tell the render `step` is done (nothing where it has ended and closed the pipe)."""
    import sys
    try:
        print(step, flush=True)
    except (BrokenPipeError, OSError, ValueError):
        try:
            sys.stdout = open(os.devnull, "w")
        except OSError:
            pass


#: the modules whose kernels a render up to its band kernel may call
_KERNEL_MODULES = ("clip", "environment", "lookup", "mesh", "pack", "primitives", "raster",
                   "reflection", "resolve", "shade_once", "shadows", "srgb", "vmath")


class _BandArguments(Exception):
    """Carries the band kernel's arguments out of a render stopped just before it."""


def band_arguments(plain_python=True):
    """The arguments pipeline._render hands the band kernel (resolve.render_bands, after
    the worker numbers and the entry point) for the warm-up's tiny scene, from its render up
    to that kernel, with every kernel of the renderer run as its Python function (or, with
    `plain_python` false, compiled as ever: the tests' control): no kernel is compiled, and
    the arrays and bundles have the types a compiled render gives them. The kernels are
    swapped in their modules for the call: only where nothing else renders meanwhile (the
    warm-up process, before its compiles)."""
    import importlib
    import sys

    from numba.core.dispatcher import Dispatcher

    from . import pipeline
    from .scene_file import parse_scene
    scene = parse_scene(_SCENE, "<warm-up>")
    swapped = []
    if plain_python:
        for name in _KERNEL_MODULES:   # (the pipeline imports some only as it needs them)
            importlib.import_module(f"{__package__}.{name}")
        swapped = [(module, name, value) for key, module in list(sys.modules.items())
                   if key == "renderer" or key.startswith("renderer.")
                   for name, value in list(vars(module).items())
                   if isinstance(value, Dispatcher)]

    def stop(_effects, band_args):
        raise _BandArguments(band_args)

    for module, name, value in swapped:
        setattr(module, name, value.py_func)
    swapped.append((pipeline, "_variant", pipeline._variant))
    pipeline._variant = stop
    try:
        pipeline.render(scene, reuse=None)
    except _BandArguments as got:
        return got.args[0]
    finally:
        for module, name, value in swapped:
            setattr(module, name, value)
    raise RuntimeError("the warm-up's render never reached its band kernel")


def compile_callee(name, band_args):
    """Compile (or load) resolve's kernel `name`, one the band kernel calls, for the types it
    calls it with (`band_args`: the band kernel's arguments, band_arguments(); nothing where
    they are None)."""
    from . import resolve
    from .jit import shading_entry_type
    if band_args is None:
        return None
    arguments = resolve.callee_arguments(band_args)[name]
    return compile_with(getattr(resolve, name), arguments,
                        {0: shading_entry_type} if arguments[0] is None else None)


def compile_with(kernel, arguments, types=None):
    """Compile (or load) `kernel` for the types of `arguments` (`types`: position -> a
    Numba type given instead); returns the overload's entry point."""
    types = types or {}
    return kernel.compile(tuple(types[i] if i in types else kernel.typeof_pyval(a)
                                for i, a in enumerate(arguments)))


def compile_generic():
    """Compile (or load) the kernels of smooth normals (a first render ran their Python
    functions: mesh.COLD_PYTHON_FACES; this process starts no warm-up of its own, so they
    are the kernels), of clipping and of shadow maps: what the warm-up
    process runs, with the argument types a scene's render gives them."""
    from . import mesh, pipeline, primitives, shadows
    from .pack import pack_scene
    from .scene_file import parse_scene
    # The normals' kernels themselves: a render takes the tiny scene's meshes from the disk
    # cache of render meshes once they are there, and runs none.
    mesh.vertex_normals(*primitives.primitive("sphere"), "smooth")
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

    # The module the pipeline imports, not this copy of it run as __main__: one _started.
    from renderer import warmup
    warmup._main(sys.argv[1])
