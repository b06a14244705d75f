"""renderer.jit's fix to Numba's inliner: a callee's scope copied once per inlined call."""
import copy

import numba
from numba.core import ir

from renderer import jit  # noqa: F401  (registers the fix, applied as a compile starts)


def _helper(x):
    s = 0.0
    for i in range(4):
        if x > i:
            s += i
        elif x < -i:
            s -= 2 * i
        else:
            s += 0.5
    if s > 1.0:
        s = s * 3.0
    return s


def test_inlined_calls_copy_the_callee_scope_once_each_and_compute_the_same(monkeypatch):
    copies = []

    def counting_deepcopy(self, memo):
        if self.parent is not None:          # the function's scope (its parent: the globals')
            copies.append(self)
        new = ir.Scope.__new__(ir.Scope)
        memo[id(self)] = new
        for key, value in self.__dict__.items():
            setattr(new, key, copy.deepcopy(value, memo))
        return new

    monkeypatch.setattr(ir.Scope, "__deepcopy__", counting_deepcopy, raising=False)
    helper = numba.njit(inline="always")(_helper)

    @numba.njit
    def caller(x):
        return helper(x) + helper(-x) + helper(x + 1.5)

    for x in (-5.0, -1.0, 0.0, 0.25, 2.0, 7.0):
        assert caller(x) == _helper(x) + _helper(-x) + _helper(x + 1.5)
    assert jit._BeforeFirstCompile.patched is True
    blocks = len(numba.core.compiler.run_frontend(_helper).blocks)
    assert blocks >= 8
    # Three inlined calls, each copying the callee twice (Numba keeps an unmutated copy):
    # once per copy, where it used to be once per block of the callee.
    assert 0 < len(copies) <= 3 * 2 < blocks * 3
