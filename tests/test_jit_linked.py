"""renderer.jit.linked_inline_kernel: a helper compiled once, its code inlined by LLVM into
every caller (no call left), with the results of the plain-Python function."""
import math

import numba
import numpy as np
import pytest

import renderer
from renderer import jit, lookup, resolve
from renderer.scene_file import parse_scene


def _optimized_code(dispatcher, signature):
    """The LLVM module a compiled kernel links into its callers: its own code optimized,
    with what it inlined (the same text whether it was compiled here or loaded from the
    on-disk cache, where inspect_llvm has nothing to show)."""
    return str(dispatcher.overloads[signature].library._get_module_for_linking())


def _calls_to(llvm_ir, name):
    """The call instructions of an LLVM module's text that name `name`."""
    return [line for line in llvm_ir.splitlines()
            if ("call " in line or "invoke " in line) and name in line]


def _length(x, y):
    if not (x > 0.0 or x < 0.0 or y > 0.0 or y < 0.0):
        return 0.0
    return math.sqrt(x * x + y * y)


def test_a_linked_helper_compiles_once_and_leaves_no_call_in_its_callers():
    helper = numba.njit(forceinline=True)(_length)
    assert jit.linked_inline_kernel(_length).targetoptions["forceinline"] is True

    @numba.njit
    def caller(a, b):
        return helper(a, b) + 2.0 * helper(b, a + 1.0)

    for a, b in [(3.0, 4.0), (0.0, 0.0), (-1.5, 2.25), (1e-300, 0.0)]:
        assert caller(a, b) == _length(a, b) + 2.0 * _length(b, a + 1.0)
    assert len(helper.overloads) == 1                 # one compile for both call sites
    assert _calls_to(_optimized_code(caller, caller.signatures[0]), "_length") == []
    # The control: a helper LLVM may not inline stays a call (so the check can fail).
    kept = numba.njit(_dbg_optnone=True)(_length)

    @numba.njit
    def caller_of_kept(a, b):
        return kept(a, b) + 2.0 * kept(b, a + 1.0)

    assert caller_of_kept(3.0, 4.0) == _length(3.0, 4.0) + 2.0 * _length(4.0, 4.0)
    assert _calls_to(_optimized_code(caller_of_kept, caller_of_kept.signatures[0]), "_length")


SKY = """
[render]
width = 12
height = 8
[camera]
position = [0.0, 0.5, 3.0]
[environment]
top = [0.3, 0.5, 0.9]
bottom = [0.8, 0.8, 0.7]
[[objects]]
primitive = "sphere"
"""


@pytest.mark.skipif(numba.config.DISABLE_JIT, reason="inspects compiled code")
def test_the_row_kernels_hold_the_environment_lookup_inlined():
    # The environment behind the sphere: the band kernel's two row kernels (one sample a
    # pixel, and supersampled) read it through _environment_backdrop and environment_at.
    renderer.render(parse_scene(SKY))
    assert lookup.environment_at.targetoptions.get("forceinline") is True
    rows = (resolve._shade_pixel_row, resolve._shade_pixel_row_direct)
    assert all(row.signatures for row in rows)
    for row in rows:
        for signature in row.signatures:
            code = _optimized_code(row, signature)
            assert _calls_to(code, "environment_at") == []
            assert _calls_to(code, "_environment_backdrop") == []
    for signature in resolve.render_bands.signatures:     # called by name (jit.called_kernel)
        code = _optimized_code(resolve.render_bands, signature)
        assert _calls_to(code, "raster_band") and _calls_to(code, "_shade_pixel_row")


def test_a_kernel_with_linked_helpers_computes_what_its_python_does():
    # _face_normal (linked) from resolve's kernels and from Python agree to the bit.
    positions = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 2.0, 0.5],
                          [1.0, 1.0, 1.0]], np.float64)
    faces = np.array([[0, 1, 2], [0, 0, 3], [1, 3, 2]], np.int64)
    for f in range(len(faces)):
        got = resolve._face_normal(positions, faces, f)
        want = resolve._face_normal.py_func(positions, faces, f)
        assert [np.float32(v).tobytes() for v in got] == [np.float32(v).tobytes()
                                                          for v in want]
