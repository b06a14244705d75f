"""renderer.jit's load of a cached kernel without the refresh of Numba's compile contexts:
in fresh processes on a cache folder of the test's own, a kernel (with a C entry point among
its arguments, as the band kernel takes one) compiled by the first and loaded by the second,
which then compiles a kernel of numpy's array functions, the work the refresh prepares."""
import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

from renderer.pack import SHADE_ARGUMENTS

REPO = Path(__file__).resolve().parents[1]

KERNELS = textwrap.dedent("""
    import numba
    import numpy as np
    from renderer import jit

    @jit.shading_entry
    def entry(ARGUMENTS):
        pass

    @jit.kernel
    def scaled(a, fn, k):
        out = np.empty_like(a)
        for i in range(a.shape[0]):
            out[i] = a[i] * k
        return out
""")

PROBE = textwrap.dedent("""
    import json, sys
    import numpy as np
    import renderer.jit
    from numba.core import base, event
    refreshes = []
    refresh = base.BaseContext.refresh
    base.BaseContext.refresh = lambda self: (refreshes.append(1), refresh(self))[1]
    import kernels
    with event.install_recorder("numba:compile") as recorder:
        loaded = kernels.scaled(np.arange(4.0), kernels.entry, 2.5).tolist()
    before_compile = len(refreshes)
    compiled_load = sorted({e.data["dispatcher"].py_func.__name__
                            for _, e in recorder.buffer if e.is_start})

    # A compile that begins with a cfunc (as a shading variant's does) refreshes too.
    @renderer.jit.numba.cfunc("float64(float64)")
    def twice(x):
        return 2.0 * x

    @renderer.jit.numba.njit
    def sorted_cumulative(a):
        return np.cumsum(np.sort(a))

    fresh = sorted_cumulative(np.array([3.0, 1.0, 2.0])).tolist()
    print(json.dumps(dict(quick=renderer.jit.QUICK_LOADS, loaded=loaded,
                          compiled=compiled_load, refreshes_before_compile=before_compile,
                          refreshes_after_compile=len(refreshes), fresh=fresh,
                          twice=twice.ctypes(1.5), scipy="scipy.linalg" in sys.modules)))
""")


def _run(tmp_path):
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_DISABLE_JIT"}
    env.update(NUMBA_CACHE_DIR=str(tmp_path / "cache"), SHADELINE_WARMUP="0",
               PYTHONPATH=os.pathsep.join([str(tmp_path), str(REPO)]))
    result = subprocess.run([sys.executable, "-c", PROBE], cwd=tmp_path, env=env,
                            capture_output=True, text=True, timeout=600)
    assert result.returncode == 0, result.stderr
    return json.loads(result.stdout.strip().splitlines()[-1])


def test_a_cached_kernel_loads_without_a_refresh_and_a_later_compile_still_works(tmp_path):
    names = ", ".join(f"a{i}" for i in range(len(SHADE_ARGUMENTS)))
    (tmp_path / "kernels.py").write_text(KERNELS.replace("ARGUMENTS", names))
    first, second = _run(tmp_path), _run(tmp_path)
    assert first["quick"] is True and second["quick"] is True
    # The first process compiles the kernel (and refreshes as it does); the second loads it.
    assert "scaled" in first["compiled"] and first["refreshes_before_compile"] > 0
    assert second["compiled"] == [] and second["refreshes_before_compile"] == 0
    assert first["loaded"] == second["loaded"] == [0.0, 2.5, 5.0, 7.5]
    # After a load without it, a compile refreshes and gets numpy's array functions.
    assert second["refreshes_after_compile"] > 0
    assert second["fresh"] == first["fresh"] == [1.0, 3.0, 6.0] and second["twice"] == 3.0
    # Numba's array functions come without the scipy.linalg they look for (jit._without_scipy).
    assert not first["scipy"] and not second["scipy"]


COMPILE = r"""
import numba
from renderer import jit
assert numba.njit(lambda x: x + 1)(1) == 2
"""


def test_the_compile_log_records_each_compile_of_the_process(tmp_path):
    # SHADELINE_COMPILE_LOG: a process that compiles writes, at its exit, every compile with
    # its depth and times (what bench_compile's profile of a first run is made of).
    log = tmp_path / "log"
    log.mkdir()
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_DISABLE_JIT"}
    env.update(SHADELINE_COMPILE_LOG=str(log), NUMBA_CACHE_DIR=str(tmp_path / "numba"))
    r = subprocess.run([sys.executable, "-c", COMPILE], cwd=REPO, env=env,
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    (path,) = log.glob("compiles-*.json")
    record = json.loads(path.read_text())
    assert record["warmup_pid"] is None and record["argv"] == ["-c"]
    ((name, depth, start, end),) = record["compiles"]
    assert name == "<lambda>" and depth == 0 and 0 <= start < end <= record["ended"]
