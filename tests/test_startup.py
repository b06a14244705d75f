"""What a process imports and compiles: each command run in a fresh Python, then its modules
(and, for `render`, Numba's compilations) read back. Behaviour, never time."""
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
#: the packages that cost a noticeable share of a second to import
HEAVY = {"numba", "llvmlite", "numpy", "OpenImageIO", "trimesh", "matplotlib", "dask",
         "distributed", "colour"}

# Run the CLI in this process, then write the heavy top-level packages it imported (and, with
# --count-compiles, how many functions Numba compiled rather than loaded from its cache).
PROBE = r"""
import json, sys
args, report, count = json.loads(sys.argv[1]), sys.argv[2], sys.argv[3] == "count"
import cli.main                      # picks the kernel cache folder before numba loads
if count:
    import renderer.jit
    from numba.core import base, event
    recording = event.install_recorder("numba:compile")
    recorder = recording.__enter__()
    refreshes = []
    refresh = base.BaseContext.refresh
    base.BaseContext.refresh = lambda self: (refreshes.append(1), refresh(self))[1]
    from numba.core.runtime import nrtdynmod
    runtime_compiles = []
    create_nrt = nrtdynmod.create_nrt_module
    nrtdynmod.create_nrt_module = lambda ctx: (runtime_compiles.append(1), create_nrt(ctx))[1]
    import llvmlite.binding as ll
    bitcode_parsed = []
    parse_bitcode = ll.parse_bitcode
    ll.parse_bitcode = lambda data: (bitcode_parsed.append(1), parse_bitcode(data))[1]
status = None
try:
    cli.main.main(args)
except SystemExit as e:
    status = e.code
compiled = refreshed = None
if count:
    refreshed = len(refreshes)
    recording.__exit__(None, None, None)
    compiled = sorted({ev.data["dispatcher"].py_func.__qualname__
                       for _, ev in recorder.buffer if ev.is_start})
heavy = sorted({m.split(".")[0] for m in sys.modules} & set(json.loads(sys.argv[4])))
jit = sys.modules.get("renderer.jit")
with open(report, "w") as f:
    json.dump({"status": status, "heavy": heavy, "compiled": compiled,
               "scipy_linalg": "scipy.linalg" in sys.modules, "refreshed": refreshed,
               "arraymath": "numba.np.arraymath" in sys.modules,
               "numpy_ma": "numpy.ma" in sys.modules,
               "left_out": [m for m in ("scipy", "yaml", "importlib.metadata")
                            if m not in sys.modules],
               "arrayobj": "numba.np.arrayobj" in sys.modules,
               "runtime_compiled": len(runtime_compiles) if count else None,
               "bitcode_parsed": len(bitcode_parsed) if count else None,
               "normal_kernels_run": sorted(
                   k for k, v in vars(sys.modules.get("renderer.mesh", json)).items()
                   if getattr(v, "overloads", None)),
               "inliner_patched": jit and jit._BeforeFirstCompile.patched}, f)
"""


def run(args, cache, tmp_path, count=False):
    """Run `shadeline ARGS` in a fresh interpreter with its own cache folder; return the report."""
    report = tmp_path / "report.json"
    env = {k: v for k, v in os.environ.items() if k not in ("NUMBA_CACHE_DIR", "NUMBA_DISABLE_JIT")}
    env["SHADELINE_CACHE_DIR"] = str(cache)
    result = subprocess.run(
        [sys.executable, "-c", PROBE, json.dumps([str(a) for a in args]), str(report),
         "count" if count else "", json.dumps(sorted(HEAVY))],
        cwd=tmp_path, env=env, capture_output=True, text=True, timeout=600)
    assert result.returncode == 0 and report.exists(), result.stderr
    out = json.loads(report.read_text())
    out["stdout"], out["stderr"] = result.stdout, result.stderr
    return out


@pytest.mark.parametrize("args", [
    ["--help"], ["--version"], ["render", "--help"], ["validate", "--help"],
    ["explain", "--help"], ["cost", "--help"], ["study", "--help"], ["selftest", "--help"],
])
def test_help_imports_nothing_heavy(args, tmp_path):
    r = run(args, tmp_path / "cache", tmp_path)
    assert r["status"] == 0 and ("Usage" in r["stdout"] or "version" in r["stdout"]), r
    assert r["heavy"] == []


def test_validate_imports_no_numba_and_no_trimesh_for_primitives(tmp_path):
    # A fresh cache folder: the icosphere is made, not read
    r = run(["validate", REPO / "scenes" / "default.toml"], tmp_path / "cache", tmp_path)
    assert r["status"] == 0, r["stderr"]
    assert set(r["heavy"]) <= {"numpy"}


def test_validate_of_a_mesh_file_imports_trimesh(tmp_path):
    # The control: the probe does see an import when there is one
    r = run(["validate", REPO / "scenes" / "mesh.toml"], tmp_path / "cache", tmp_path)
    assert r["status"] == 0, r["stderr"]
    assert "trimesh" in r["heavy"] and "numba" not in r["heavy"]


def test_explain_imports_no_numba(tmp_path):
    r = run(["explain", REPO / "scenes" / "effects.toml"], tmp_path / "cache", tmp_path)
    assert r["status"] == 0 and r["stdout"], r["stderr"]
    assert not set(r["heavy"]) & {"numba", "llvmlite", "OpenImageIO", "trimesh", "matplotlib"}


@pytest.mark.slow
def test_a_second_render_process_compiles_nothing_and_never_imports_trimesh(tmp_path):
    """Two processes on one fresh cache folder: the first compiles every kernel the scene
    needs, the second loads them all from Numba's on-disk cache."""
    cache = tmp_path / "cache"
    args = ["render", REPO / "scenes" / "default.toml", "-o", tmp_path / "out.png", "-q"]
    first = run(args, cache, tmp_path, count=True)
    assert first["status"] == 0, first["stderr"]
    assert len(first["compiled"]) > 5           # the counter counts: an empty cache compiles
    stored = sorted((cache / "meshes").glob("*.npz"))
    assert (cache / "numba").is_dir() and (tmp_path / "out.png").exists()
    second = run(args, cache, tmp_path, count=True)
    assert second["status"] == 0, second["stderr"]
    assert second["compiled"] == []
    # The inliner is patched as the first compile starts (a process that compiles nothing
    # leaves it alone); Numba's search for a BLAS never imports scipy.linalg.
    assert first["inliner_patched"] is True and second["inliner_patched"] is None
    assert not first["scipy_linalg"] and not second["scipy_linalg"]
    # Loading a kernel from the cache skips the refresh of Numba's compile contexts (and the
    # import of its numpy support that comes with it); compiling one refreshes them.
    assert second["refreshed"] == 0 and not second["arraymath"]
    assert first["refreshed"] > 0 and first["arraymath"]
    # Nor does it import numpy.ma (the type of an array argument), nor the module of the
    # carray a shading variant calls (its environment), nor compile Numba's runtime (read
    # from the cache the first process wrote); the compiling process does the last two.
    assert not second["numpy_ma"] and not second["arrayobj"] and second["runtime_compiled"] == 0
    assert first["arrayobj"] and first["runtime_compiled"] == 1
    # Nor parse any loaded kernel's IR: that waits for a compile that links it in. Nor
    # import scipy, yaml or importlib.metadata (Numba's extensions were searched for once).
    assert second["bitcode_parsed"] == 0
    assert second["left_out"] == ["scipy", "yaml", "importlib.metadata"]
    assert list(cache.glob("numba/nrt-*.pickle"))
    # The objects' render meshes come from the disk cache: no normal kernel runs.
    assert second["normal_kernels_run"] == [] and "_merge_kernel" in first["normal_kernels_run"]
    assert stored and sorted((cache / "meshes").glob("*.npz")) == stored
    for r in (first, second):
        assert "trimesh" not in r["heavy"] and "matplotlib" not in r["heavy"]
        assert "dask" not in r["heavy"] and "distributed" not in r["heavy"]
        assert "colour" not in r["heavy"]          # an RGB scene needs no colorimetry
        assert "numba" in r["heavy"]             # the kernels did run


@pytest.mark.parametrize("extra", [[], ["--jobs", "2"]])
def test_many_images_here_or_on_workers_never_import_dask(tmp_path, extra):
    # Dask is imported by --scheduler only. The kernel cache is the user's own (warm).
    from renderer.cache import cache_dir
    scene = tmp_path / "turn.toml"
    scene.write_text((REPO / "scenes" / "default.toml").read_text().replace(
        "width = 640\nheight = 480", "width = 32\nheight = 24") + TURN)
    r = run(["render", scene, "-o", tmp_path / "f_#.png", "-q", *extra], cache_dir(),
            tmp_path)
    assert r["status"] == 0, r["stderr"]
    assert sorted(p.name for p in tmp_path.glob("f_*.png")) == ["f_1.png", "f_2.png"]
    assert "dask" not in r["heavy"] and "distributed" not in r["heavy"]
    assert "numba" in r["heavy"] or extra                       # rendered here, or by workers


TURN = """
[animation]
end = 2
[[animation.tracks]]
path = "objects[0].rotate"
frames = [1, 2]
values = [[0, 0, 0], [0, 10, 0]]
"""


# The end of the process: `console` (the console script and `python -m cli`) skips the
# interpreter's teardown, and keeps everything else an exit does.

TEARDOWN_PROBE = r"""
import atexit, sys
import cli.main
atexit.register(lambda: print("exit handler ran", flush=True))
class Teardown:
    def __del__(self):
        print("teardown ran", flush=True)
kept = Teardown()      # a module global: deleted only when the interpreter clears the modules
sys.argv = ["shadeline", "--version"]
getattr(cli.main, ENTRY)()
"""


@pytest.mark.parametrize("entry, teardown", [("console", False), ("main", True)])
def test_console_runs_exit_handlers_and_skips_the_teardown(entry, teardown, tmp_path):
    code = TEARDOWN_PROBE.replace("ENTRY", repr(entry))
    r = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True,
                       text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    lines = r.stdout.splitlines()
    assert lines[0].startswith("shadeline, version") and "exit handler ran" in lines
    assert ("teardown ran" in lines) == teardown     # main: the control, torn down as usual


@pytest.mark.skipif((os.cpu_count() or 1) < 2, reason="needs two cores for two threads")
def test_console_skips_the_teardown_after_a_render_on_two_threads(tmp_path):
    # The kernels' worker threads stay idle after a render; they must not send the process
    # through the interpreter's teardown (0.3 s of a warm render's 1 s).
    scene = tmp_path / "s.toml"
    scene.write_text("[render]\nwidth = 32\nheight = 24\n[[lights]]\ntype = \"directional\"\n"
                     "direction = [0.0, -1.0, -1.0]\n[[objects]]\nprimitive = \"sphere\"\n")
    code = TEARDOWN_PROBE.replace("ENTRY", repr("console")).replace(
        'sys.argv = ["shadeline", "--version"]',
        f'sys.argv = ["shadeline", "render", {str(scene)!r}, "-o", '
        f'{str(tmp_path / "s.png")!r}, "-q", "--threads", "2"]')
    r = subprocess.run([sys.executable, "-c", code], cwd=REPO, capture_output=True, text=True,
                       timeout=600)
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "s.png").is_file()
    assert "exit handler ran" in r.stdout.splitlines()
    assert "teardown ran" not in r.stdout.splitlines()


def python_m_cli(*args, cwd):
    return subprocess.run([sys.executable, "-m", "cli", *map(str, args)], cwd=cwd,
                          capture_output=True, text=True, timeout=600)


def test_console_keeps_the_exit_status_and_the_error_line(tmp_path):
    r = python_m_cli("validate", tmp_path / "missing.toml", cwd=REPO)
    assert r.returncode == 2 and r.stdout == ""
    assert r.stderr.count("\n") == 1 and r.stderr.startswith("error: ") and "missing.toml" in r.stderr
    assert python_m_cli("--version", cwd=REPO).returncode == 0


def test_console_output_through_a_pipe_is_whole():
    from click.testing import CliRunner
    from cli.main import cli
    scene = REPO / "scenes" / "effects.toml"
    expected = CliRunner().invoke(cli, ["explain", str(scene)], catch_exceptions=False).output
    r = python_m_cli("explain", scene, cwd=REPO)
    assert r.returncode == 0 and len(expected) > 200 and r.stdout == expected
