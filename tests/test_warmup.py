"""renderer/warmup.py: on a new machine, a process of its own compiles the band pass's
shading-point kernel and the scene's variant, then the kernels of clipping and shadow maps
and those variants share (shade_once.py), while the first render compiles its own; a later
scene with shadows or reflection then compiles only its variant."""
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from renderer import batch, warmup

REPO = Path(__file__).resolve().parents[1]
#: the generic kernels the warm-up is for (clip.py's and raster.py's whole-map pass, the
#: PNG's sRGB encoding, the smooth normals a first render ran in Python), and those of
#: shade_once.py a scene with shadows calls
GENERIC = {"_clip_world_faces", "_clip_one", "_clip_polygon", "_project_pieces",
           "_raster_image", "shadow_points", "_quantize8", "_merge_kernel",
           "_face_normals_kernel", "_cluster_corners", "_cluster_normals"}


@pytest.fixture
def cold(tmp_path, monkeypatch):
    """An empty cache of our own, the warm-up switched on, two cores."""
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("SHADELINE_CACHE_DIR", "cache")          # relative: made absolute
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path / "cache" / "numba"))
    monkeypatch.setenv(warmup.SWITCH, "1")
    monkeypatch.setattr(batch, "cores", lambda: 2)
    monkeypatch.setattr(warmup, "_started", None)
    return tmp_path / "cache"


def _index(cache, name):
    folder = cache / "numba" / "renderer"
    folder.mkdir(parents=True, exist_ok=True)
    (folder / f"{name}-1.py311.nbi").write_bytes(b"")


def test_wanted_only_where_it_helps(cold, monkeypatch):
    assert warmup.wanted()
    monkeypatch.setenv(warmup.SWITCH, "0")
    assert not warmup.wanted()
    monkeypatch.setenv(warmup.SWITCH, "1")
    monkeypatch.setattr(batch, "cores", lambda: 1)
    assert not warmup.wanted()                            # no core to spare
    monkeypatch.setattr(batch, "cores", lambda: 2)
    _index(cold, "clip._clip_world_faces")
    assert not warmup.wanted()                            # compiled already


def test_an_index_beside_the_sources_counts_too(cold, monkeypatch, tmp_path):
    # Without $NUMBA_CACHE_DIR Numba keeps the indexes in __pycache__ itself
    from renderer import jit
    folder = tmp_path / "__pycache__"
    monkeypatch.setattr(jit, "cache_folders", lambda: [folder])
    assert not warmup._cached("resolve", "render_bands")
    folder.mkdir()
    (folder / "resolve.render_bands-703.py311.nbi").write_bytes(b"")
    assert warmup._cached("resolve", "render_bands")
    assert not warmup._cached("clip", "_clip_world_faces")


def test_not_where_the_render_kernels_are_cached_already(cold):
    # This process would not be compiling for seconds: the warm-up would compete with it.
    _index(cold, "resolve.render_bands")
    assert not warmup.wanted()


def test_not_with_a_cache_nobody_else_reads(tmp_path, monkeypatch, cold):
    blocker = tmp_path / "a-file"
    blocker.write_text("not a folder")
    monkeypatch.setenv("SHADELINE_CACHE_DIR", str(blocker))
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(blocker / "numba"))
    assert not warmup.wanted()


def test_it_starts_once_per_process_and_is_left_to_finish_at_exit(cold, monkeypatch):
    import subprocess
    started, stopped = [], []

    class FakeProcess:
        def __init__(self, command, **kwargs):
            started.append((command, kwargs))

        def poll(self):
            return None

        def kill(self):
            stopped.append(self)

        def wait(self):
            pass

    exits = []
    monkeypatch.setattr(subprocess, "Popen", FakeProcess)
    monkeypatch.setattr("atexit.register", lambda f, *a: exits.append((f, a)))
    first = warmup.start_if_cold(["diffuse", "ambient"])
    assert isinstance(first, FakeProcess) and warmup.start_if_cold(["ambient"]) is first
    assert len(started) == 1
    command, kwargs = started[0]
    # A module of its own (never the caller's script again), told the effects in order.
    assert command[1:] == ["-m", "renderer.warmup", '["ambient", "diffuse"]']
    assert str(REPO) in kwargs["env"]["PYTHONPATH"].split(os.pathsep)
    assert kwargs["cwd"] == str(REPO)            # not the caller's folder
    assert os.path.isabs(kwargs["env"]["SHADELINE_CACHE_DIR"])
    assert kwargs["env"][warmup.SWITCH] == "0"   # its own renders start no warm-up again
    assert warmup.compiling(["ambient", "diffuse"]) and not warmup.compiling(["ambient"])
    (leave, args), = exits
    leave(*args)
    assert stopped == []                         # its later steps are for the next scene


def test_at_exit_a_warm_up_still_waiting_for_its_variant_goes_on_without(monkeypatch):
    process = _Lines([])
    process.awaiting = True
    warmup._leave(process)
    assert process.closed and not process.awaiting and process.told == []


class _Lines:
    """A warm-up process's pipes: the lines it says, what it was told."""

    def __init__(self, lines):
        self.stdout = self
        self.stdin = self
        self.lines = list(lines)
        self.told = []
        self.closed = False

    def readline(self):
        return self.lines.pop(0) if self.lines else ""

    def write(self, text):
        self.told.append(text)

    def close(self):
        self.closed = True


def test_a_variant_named_later_is_handed_over_once_and_waited_for_by_step(monkeypatch):
    process = _Lines(["chunk\n", "row\n", "variant\n"])
    process.effects, process.variant_done, process.awaiting, process.said = (
        None, False, True, set())
    monkeypatch.setattr(warmup, "_started", process)
    assert not warmup.compiling(["ambient"])              # not named yet
    warmup.hand_over(["diffuse", "ambient"])
    warmup.hand_over(["fog"])                             # named already: nothing
    assert process.told == ['["ambient", "diffuse"]\n'] and process.closed
    assert warmup.compiling(["diffuse", "ambient"])
    warmup.wait_for("chunk")
    assert process.lines == ["row\n", "variant\n"] and warmup.compiling(["ambient", "diffuse"])
    warmup.wait_for("row")
    assert process.lines == ["variant\n"] and warmup.compiling(["ambient", "diffuse"])
    warmup.wait_for("variant")
    assert not process.lines and not warmup.compiling(["ambient", "diffuse"])


def test_a_warm_up_that_ends_early_leaves_the_render_to_compile_everything(monkeypatch):
    process = _Lines([])                                  # it said nothing, and ended
    process.effects, process.variant_done, process.awaiting, process.said = (
        ["ambient"], False, False, set())
    monkeypatch.setattr(warmup, "_started", process)
    warmup.wait_for("chunk")
    assert process.variant_done and not warmup.compiling(["ambient"])
    warmup.wait_for("variant")                            # at once


BAND_ARGUMENTS = r"""
import json, sys
from numba.core import event
from renderer import resolve, warmup
with event.install_recorder("numba:compile") as recorder:
    band_args = warmup.band_arguments()
compiled = sorted({ev.data["dispatcher"].py_func.__qualname__ for _, ev in recorder.buffer})
still = [name for name in ("render_bands", "_shade_chunk") if not
         type(getattr(resolve, name)).__name__.endswith("Dispatcher")]
print(json.dumps(dict(compiled=compiled, still=still, n=len(band_args))))
"""


def test_the_band_arguments_come_from_python_alone_and_have_a_compiled_renders_types(
        tmp_path):
    # On an empty cache: the plain-Python render up to the band kernel compiles nothing and
    # puts every kernel back.
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_DISABLE_JIT"}
    env.update({"SHADELINE_CACHE_DIR": str(tmp_path / "c"),
                "NUMBA_CACHE_DIR": str(tmp_path / "c" / "numba"), warmup.SWITCH: "0"})
    r = subprocess.run([sys.executable, "-c", BAND_ARGUMENTS], cwd=REPO, env=env,
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    got = json.loads(r.stdout.splitlines()[-1])
    assert got == dict(compiled=[], still=[], n=12)
    # Here, against the arguments a compiled render of the same scene hands the band kernel.
    from renderer import pipeline, resolve
    python = warmup.band_arguments()
    compiled = warmup.band_arguments(plain_python=False)
    assert pipeline._variant.__name__ == "_variant"        # put back
    typeof = resolve.render_bands.typeof_pyval
    assert [typeof(a) for a in python] == [typeof(a) for a in compiled]
    made, expected = resolve.callee_arguments(python), resolve.callee_arguments(compiled)
    assert set(made) == {"raster_band", "_shade_chunk", "_shade_pixel_row",
                         "_shade_pixel_row_direct", "_layer_lists", "_environment_backdrop"}
    for name, arguments in made.items():
        kernel = getattr(resolve, name)
        assert [typeof(a) for a in arguments[1:]] == [typeof(a) for a in expected[name][1:]]
        assert len(arguments) == kernel.py_func.__code__.co_argcount


COUNT = r"""
import json, sys
import cli.main
from numba.core import event
with event.install_recorder("numba:compile") as recorder:
    try:
        cli.main.main(json.loads(sys.argv[1]))
    except SystemExit as e:
        assert not e.code, e.code
names = sorted({ev.data["dispatcher"].py_func.__qualname__ for _, ev in recorder.buffer
                if ev.is_start})
open(sys.argv[2], "w").write(json.dumps(names))
"""


def _compiled_by_a_shadow_render(tmp_path, env, effect="lights[0].shadows=true"):
    report = tmp_path / "compiled.json"
    args = ["render", str(REPO / "scenes" / "default.toml"), "-q", "-o",
            str(tmp_path / "shadows.png"), "--set", effect]
    r = subprocess.run([sys.executable, "-c", COUNT, json.dumps(args), str(report)],
                       cwd=tmp_path, env=env, capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    return set(json.loads(report.read_text()))


@pytest.mark.slow
def test_after_the_warm_up_a_shadow_scene_compiles_none_of_its_kernels(cold, tmp_path):
    # The warm-up, a real process started as a render starts it, on an empty cache.
    process = warmup.start_if_cold()
    assert process is not None
    assert process.wait(timeout=600) == 0
    assert not warmup.wanted()                       # its kernels are in the cache now
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_DISABLE_JIT"}
    env[warmup.SWITCH] = "0"
    after = _compiled_by_a_shadow_render(tmp_path, env)
    assert after and not after & GENERIC, sorted(after & GENERIC)
    mirror = "materials.plastic.reflectivity=0.5"
    assert "_reflect_points" not in _compiled_by_a_shadow_render(tmp_path, env, mirror)
    # The control: on an empty cache the same renders compile every one of them.
    env["SHADELINE_CACHE_DIR"] = str(tmp_path / "empty")
    env["NUMBA_CACHE_DIR"] = str(tmp_path / "empty" / "numba")
    assert GENERIC <= _compiled_by_a_shadow_render(tmp_path, env)
    assert "_reflect_points" in _compiled_by_a_shadow_render(tmp_path, env, mirror)


@pytest.mark.slow
def test_a_first_render_leaves_its_variant_to_the_warm_up_and_makes_the_same_image(tmp_path):
    # Two first runs on empty caches, with and without the warm-up process: the same pixels;
    # with it, the render itself compiles none of the variant's kernels (they came from the
    # other process, through the cache) and all of its own.
    import numpy as np
    import OpenImageIO as oiio
    compiled, images = {}, {}
    for switch in ("1", "0"):
        env = {k: v for k, v in os.environ.items() if k != "NUMBA_DISABLE_JIT"}
        env.update({warmup.SWITCH: switch,
                    "SHADELINE_CACHE_DIR": str(tmp_path / f"cache{switch}"),
                    "NUMBA_CACHE_DIR": str(tmp_path / f"cache{switch}" / "numba")})
        out = tmp_path / f"default{switch}.png"
        report = tmp_path / f"compiled{switch}.json"
        args = ["render", str(REPO / "scenes" / "default.toml"), "-q", "-o", str(out)]
        r = subprocess.run([sys.executable, "-c", COUNT, json.dumps(args), str(report)],
                           cwd=tmp_path, env=env, capture_output=True, text=True, timeout=600)
        assert r.returncode == 0, r.stderr
        compiled[switch] = set(json.loads(report.read_text()))
        images[switch] = oiio.ImageInput.open(str(out)).read_image("uint8")
    # The shading-point kernel and a row kernel too came from the warm-up (the types it
    # compiled them for are the ones the band kernel calls them with), and the PNG's
    # encoding (in the cache before the warm-up says "variant"); the raster pass, the other
    # row kernel, the layers' allocation and the band kernel are the render's own.
    variant = {"_illuminate_points", "_shade_chunk", "_resolve", "_shade_pixel_row",
               "_quantize8"}
    assert variant <= compiled["0"] and not variant & compiled["1"]
    assert {"render_bands", "raster_band", "_shade_pixel_row_direct",
            "_layer_lists", "_environment_backdrop"} <= compiled["1"]
    # The sphere's and floor's normals came from the kernels' Python functions (small
    # meshes: mesh.COLD_PYTHON_FACES); without the warm-up, from the kernels.
    normals = {"_merge_kernel", "_face_normals_kernel", "_cluster_corners",
               "_cluster_normals"}
    assert normals <= compiled["0"] and not normals & compiled["1"]
    assert np.array_equal(images["0"], images["1"])


class _GoneWarmUp:
    """A warm-up process that ended without compiling anything."""
    effects = None
    variant_done = False

    class stdout:
        @staticmethod
        def readline():
            return ""


def test_the_band_kernel_compiled_ahead_is_the_one_the_render_calls(monkeypatch):
    # pipeline._variant compiles render_bands for the entry-point type before the variant
    # exists: the call must find that very overload (no second one), and a warm-up that
    # ended without the variant leaves the render to compile it itself, the same image.
    import numpy as np
    from renderer import pipeline, resolve
    from renderer.scene_file import load_scene
    scene = load_scene(REPO / "scenes" / "default.toml",
                       overrides=["render.width=48", "render.height=36"])
    plain = pipeline.render(scene, reuse=None)
    before = set(resolve.render_bands.signatures)
    gone = _GoneWarmUp()
    gone.effects = sorted(plain.stats["effects"])
    monkeypatch.setattr(warmup, "_started", gone)
    assert warmup.compiling(plain.stats["effects"])
    again = pipeline.render(scene, reuse=None)
    assert gone.variant_done and set(resolve.render_bands.signatures) == before
    assert np.array_equal(plain.rgba, again.rgba)


def test_declined_it_never_starts(cold):
    warmup.decline()
    assert warmup.start_if_cold(["ambient"]) is None and warmup._started is False
