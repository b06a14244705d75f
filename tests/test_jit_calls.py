"""renderer.jit.called_kernel: a kernel its callers call by its symbol, its code compiled once
and never linked into theirs. In fresh processes on a cache folder of the test's own: a
caller loaded from the cache loads the kernel it calls first (a process that calls nothing
else gets the right result); the callee's symbol is the same in every process, so one
compiled elsewhere serves the cached caller; a callee whose code changed has another
symbol, and its caller is compiled again instead of calling a name nothing defines."""
import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numba
import numpy as np
import pytest

from renderer import jit, resolve

REPO = Path(__file__).resolve().parents[1]

CALLEES = textwrap.dedent("""
    from renderer import jit

    @jit.called_kernel
    def weighted(a, k):
        s = 0.0
        for i in range(a.shape[0]):
            s += a[i] * (i + k)
        return s
""")

KERNELS = textwrap.dedent("""
    from renderer import jit
    from callees import weighted

    @jit.kernel
    def caller(a):
        t = 0.0
        for k in range(3):
            t += weighted(a, k)
        return t
""")

PROBE = textwrap.dedent("""
    import json, sys
    import numpy as np
    from numba.core import event
    import renderer.jit
    if sys.argv[1:] == ["shift"]:
        # Compile something else first: Numba numbers this process's functions apart from
        # the first process's.
        renderer.jit.numba.njit(lambda x: x + 1)(1)
        renderer.jit.numba.njit(lambda x: x + 2)(1)
    import callees, kernels
    with event.install_recorder("numba:compile") as recorder:
        value = kernels.caller(np.arange(5.0))
    compiled = sorted({e.data["dispatcher"].py_func.__name__
                       for _, e in recorder.buffer if e.is_start})
    code = str(kernels.caller.overloads[kernels.caller.signatures[0]]
               .library._get_module_for_linking())
    symbol = callees.weighted.overloads[callees.weighted.signatures[0]].fndesc.mangled_name
    lines = [line for line in code.splitlines() if symbol in line]
    print(json.dumps(dict(value=value, compiled=compiled, calls=renderer.jit.CALLS_BY_NAME,
                          symbol=symbol,
                          declared=any(line.startswith("declare") for line in lines),
                          defines=[line for line in lines if line.startswith("define")])))
""")


def _expected(a, offset=0):
    return sum(float(a[i]) * (i + k + offset) for k in range(3) for i in range(len(a)))


def _write(folder, callees=CALLEES):
    (folder / "callees.py").write_text(callees)
    (folder / "kernels.py").write_text(KERNELS)


def _run(tmp_path, *args, cache="cache"):
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_DISABLE_JIT"}
    env.update(NUMBA_CACHE_DIR=str(tmp_path / cache), SHADELINE_WARMUP="0",
               PYTHONPATH=os.pathsep.join([str(tmp_path), str(REPO)]))
    result = subprocess.run([sys.executable, "-c", PROBE, *args], cwd=tmp_path, env=env,
                            capture_output=True, text=True, timeout=600)
    assert result.returncode == 0, result.stderr
    return json.loads(result.stdout.strip().splitlines()[-1])


def test_a_caller_holds_no_copy_of_what_it_calls_and_loads_it_from_the_cache_first(tmp_path):
    _write(tmp_path)
    expected = _expected(np.arange(5.0))
    first = _run(tmp_path)
    assert first["calls"] is True
    assert first["value"] == expected
    assert first["compiled"] == ["caller", "weighted"]
    # The caller's code declares the callee's symbol and defines none of it.
    assert first["declared"] and first["defines"] == []
    # A new process loads both (the caller first asked for, its callee loaded before it).
    second = _run(tmp_path)
    assert second["value"] == expected and second["compiled"] == []


def test_a_callee_compiled_in_another_process_serves_the_cached_caller(tmp_path):
    _write(tmp_path)
    expected = _expected(np.arange(5.0))
    first = _run(tmp_path)
    # Another process, its functions numbered otherwise, on a cache of its own: the same
    # symbol.
    elsewhere = _run(tmp_path, "shift", cache="other")
    assert elsewhere["compiled"] == ["caller", "weighted"]
    assert elsewhere["symbol"] == first["symbol"]
    # Drop the callee's cache entry: compiled again (as a second process would compile it
    # beside the first), it serves the cached caller, which is not compiled again.
    for path in (tmp_path / "cache").rglob("callees.weighted-*"):
        path.unlink()
    again = _run(tmp_path, "shift")
    assert again["value"] == expected and again["compiled"] == ["weighted"]


def test_a_caller_whose_callee_changed_is_compiled_again(tmp_path):
    _write(tmp_path)
    first = _run(tmp_path)
    assert first["value"] == _expected(np.arange(5.0))
    # The callee's code changes in its own file (the caller's is untouched: Numba would
    # load the caller's cache entry as it is): the caller is compiled again against it.
    _write(tmp_path, CALLEES.replace("(i + k)", "(i + k + 1)"))
    changed = _run(tmp_path, "shift")
    assert changed["symbol"] != first["symbol"]
    assert changed["value"] == _expected(np.arange(5.0), offset=1)
    assert changed["compiled"] == ["caller", "weighted"]
    assert _run(tmp_path)["compiled"] == []       # and the new pair is cached


def test_the_called_kernels_results_match_python():
    @jit.called_kernel
    def dot(a, b):
        s = 0.0
        for i in range(a.shape[0]):
            s += a[i] * b[i]
        return s

    @numba.njit
    def norm2(a):
        return dot(a, a)

    rng = np.random.default_rng(3)
    for _ in range(5):
        a = rng.normal(size=rng.integers(0, 9))
        assert norm2(a) == pytest.approx(float(sum(x * x for x in a)), rel=1e-12)
    assert len(dot.overloads) == 1


def _module_code(dispatcher):
    return [str(dispatcher.overloads[s].library._get_module_for_linking())
            for s in dispatcher.signatures]


def _defines(code, name):
    return [line for line in code.splitlines() if line.startswith("define") and name in line]


@pytest.mark.skipif(numba.config.DISABLE_JIT, reason="inspects compiled code")
def test_the_band_kernel_calls_its_row_and_raster_kernels_without_a_copy_of_them():
    import renderer
    from renderer.scene_file import load_scene
    renderer.render(load_scene(str(REPO / "scenes" / "default.toml")))
    for code in _module_code(resolve.render_bands):
        for name in ("_shade_pixel_row", "raster_band", "_shade_chunk", "_resolve"):
            assert _defines(code, name) == [], name
        assert "_shade_pixel_row_direct" in code          # declared and called
