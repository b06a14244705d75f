"""vmath's power, exponential and normalization against numpy's float64 and exact values."""
import math

import numba
import numpy as np
import pytest

from renderer import vmath

F32 = np.float32
TINY = np.finfo(np.float32).tiny          # the smallest normal float32


@numba.njit
def _powers(x, n, out):
    for i in range(x.shape[0]):
        out[i] = vmath.power(x[i], n[i])


@numba.njit
def _exps(x, out):
    for i in range(x.shape[0]):
        out[i] = vmath.exp_neg(x[i])


def powers(x, n):
    x = np.ascontiguousarray(x, np.float32)
    n = np.broadcast_to(np.asarray(n, np.float32), x.shape).copy()
    out = np.empty_like(x)
    _powers(x, n, out)
    return out


def ulps(got, want):
    """Distance in units in the last place between two float32 arrays of the same sign."""
    return np.abs(got.view(np.int32).astype(np.int64) - want.view(np.int32).astype(np.int64))


def correctly_rounded_power(x, n):
    with np.errstate(under="ignore", over="ignore"):
        return (x.astype(np.float64) ** np.float64(n)).astype(np.float32)


def test_the_literal_coefficients_are_the_documented_fits():
    log2, exp2 = vmath.fit_coefficients()
    assert np.allclose(log2, vmath.LOG2_COEFFICIENTS, rtol=1e-12, atol=0)
    assert np.allclose(exp2, vmath.EXP2_COEFFICIENTS, rtol=1e-12, atol=0)


def bases():
    """Dense float32 bases in (0, 1]: uniform, every float32 just below 1, tiny and subnormal."""
    rng = np.random.default_rng(7)
    near_one = (np.float32(1.0) - np.arange(2000, dtype=np.float32) * np.float32(2 ** -24))
    return np.concatenate([rng.random(40000).astype(np.float32), near_one,
                           np.float32([1e-3, 1e-10, 1e-30, TINY, 1e-40, 1e-45, 1.0])])


@pytest.mark.parametrize("n", [0.5, 1.0, 2.0, 5.5, 32.0, 40.0, 200.0, 1234.5, 1e4])
def test_power_is_within_one_ulp_of_the_correctly_rounded_power(n):
    x = bases()
    got = powers(x, n)
    want = correctly_rounded_power(x, n)
    normal = want >= TINY
    assert ulps(got[normal], want[normal]).max() <= 1
    # Below float32's normal range the result is tiny either way.
    assert np.abs(got[~normal].astype(np.float64) - want[~normal]).max(initial=0.0) <= TINY


def test_power_with_continuous_exponents():
    rng = np.random.default_rng(11)
    x = rng.random(50000).astype(np.float32)
    n = (rng.random(50000) * 1e4).astype(np.float32)
    got = powers(x, n)
    with np.errstate(under="ignore"):
        want = (x.astype(np.float64) ** n.astype(np.float64)).astype(np.float32)
    normal = want >= TINY
    assert normal.sum() > 1000
    assert ulps(got[normal], want[normal]).max() <= 1


def test_power_exact_cases():
    # 0^0 = 1 (the contract), 0^n = 0, x^0 = 1, 1^n = 1, powers of two from powers of two.
    assert powers([0.0, 0.0, 0.0], [0.0, 1.0, 1e4]).tolist() == [1.0, 0.0, 0.0]
    assert powers([0.3, 1.0, 1.0], [0.0, 7.5, 1e4]).tolist() == [1.0, 1.0, 1.0]
    assert powers([0.5, 0.25, 0.5], [2.0, 3.0, 10.0]).tolist() == [0.25, 2.0 ** -6, 2.0 ** -10]


def test_exp_neg_is_within_one_ulp_of_float32_exp():
    x = np.concatenate([np.linspace(0, 100, 20001), [0.0, 1e-8, 87.0, 103.0]]).astype(np.float32)
    got = np.empty_like(x)
    _exps(x, got)
    with np.errstate(under="ignore"):
        want = np.exp(-x.astype(np.float64)).astype(np.float32)
    normal = want >= TINY
    assert ulps(got[normal], want[normal]).max() <= 1
    assert got[0] == 1.0


@numba.njit
def _normalized(x, y, z):
    return vmath.normalize(np.float32(x), np.float32(y), np.float32(z))


def test_normalize_makes_unit_vectors_and_zero_for_zero_or_non_finite():
    rng = np.random.default_rng(3)
    for v in rng.normal(size=(200, 3)) * 10.0 ** rng.integers(-15, 15, size=(200, 1)):
        got = np.array(_normalized(*v), dtype=np.float64)
        assert abs(np.linalg.norm(got) - 1.0) <= 3e-7
        assert np.allclose(got, v / np.linalg.norm(v), atol=3e-7)
    for v in [(0.0, 0.0, 0.0), (math.inf, 0.0, 0.0), (math.nan, 1.0, 0.0), (1e-31, 0.0, 0.0)]:
        assert _normalized(*v) == (0.0, 0.0, 0.0)
