"""renderer/vmath.py against numpy: the polynomials' coefficients are the fits, log2 and exp2
within the fits' errors, power and exp_neg within one unit in the last place of the correctly
rounded float32 result, and the conventions (0^0 = 1, exact powers of two)."""
import math

import numpy as np
import pytest

from renderer import vmath

F32 = np.float32
TINY32 = float(np.finfo(np.float32).tiny)       # the smallest normal float32
MAX32 = float(np.finfo(np.float32).max)
EPS64 = 2.0 ** -52
#: the fits' relative errors on their intervals (vmath's docstring), measured on a Chebyshev
#: grid of 4000 nodes each by `fit_coefficients`' own data
LOG2_FIT_ERROR = 2.1e-11
EXP2_FIT_ERROR = 3.8e-14


def call(function, *columns):
    """`function` (a vmath kernel, called from Python) at each row of the columns."""
    return np.array([function(*row) for row in zip(*columns)])


def test_the_coefficients_are_the_fits():
    log2, exp2 = vmath.fit_coefficients()
    assert np.allclose(log2, vmath.LOG2_COEFFICIENTS, rtol=1e-9, atol=0)
    assert np.allclose(exp2, vmath.EXP2_COEFFICIENTS, rtol=1e-9, atol=0)


def _split(x):
    """x = m 2^e with m in [sqrt(1/2), sqrt(2)): log2's split, by numpy's frexp."""
    mantissa, e = np.frexp(x)                      # mantissa in [1/2, 1)
    low = mantissa < math.sqrt(0.5)
    return np.where(low, 2 * mantissa, mantissa), np.where(low, e - 1, e)


def test_log2_is_within_its_fit_error():
    # Every positive float32 (what `power` hands it), subnormal ones too: random bit patterns,
    # the ends of the mantissa interval and powers of two.
    rng = np.random.default_rng(14)
    bits = rng.integers(1, 0x7F800000, 20000, dtype=np.int64).astype(np.int32)
    edges = np.nextafter(np.float32(math.sqrt(0.5)), F32([0, 1]))
    x = np.concatenate([bits.view(np.float32), edges, edges * F32(2), edges * F32(2 ** -70),
                        F32([1.0, 0.5, 2.0, 2 ** -149, 2 ** -126, 2 ** 127])]).astype(np.float64)
    got = call(vmath.log2, x)
    m, e = _split(x)
    # log2 x = e + log2 m: P's relative error on log2 m, then the rounding of t P and of the
    # sum (a few float64 ulps of the result).
    bound = LOG2_FIT_ERROR * np.abs(np.log2(m)) + 4 * EPS64 * np.abs(np.log2(x))
    assert (np.abs(got - np.log2(x)) <= bound).all()
    # The powers of two exactly.
    assert call(vmath.log2, [1.0, 0.5, 2.0 ** -149, 2.0 ** 127]).tolist() == [0, -1, -149, 127]


def test_exp2_is_within_its_fit_error():
    # Random y over the whole clamp range, and around the integers and half-integers where
    # the split f = y - round(y) changes sides.
    rng = np.random.default_rng(8)
    k = rng.integers(-999, 999, 2000).astype(np.float64)
    y = np.concatenate([rng.uniform(-1000, 1000, 20000), rng.uniform(-1, 1, 5000),
                        k, k + 0.5, np.nextafter(k + 0.5, k), np.nextafter(k + 0.5, k + 1)])
    got = call(vmath.exp2, y)
    want = np.exp2(y)
    assert (np.abs(got / want - 1) <= EXP2_FIT_ERROR + 4 * EPS64).all()
    # An integer power of two exactly.
    assert call(vmath.exp2, k).tolist() == np.exp2(k).tolist()


def _ulps_from_correctly_rounded(got, exact):
    """|got - exact rounded to float32| in float32 ulps, where the exact result is a normal
    float32 (elsewhere NaN)."""
    normal = (exact >= TINY32) & (exact <= MAX32)
    rounded = np.where(normal, exact, 1.0).astype(np.float32)
    ulps = np.abs(got.astype(np.float64) - rounded) / np.spacing(rounded).astype(np.float64)
    return np.where(normal, ulps, np.nan)


def test_power_is_faithfully_rounded():
    # Cosines in (0, 1] (and a little above) to continuous exponents from 1e-3 to 1e4, and
    # integer ones: within one ulp of the correctly rounded float32 x^n wherever that is a
    # normal float32.
    rng = np.random.default_rng(3)
    x = np.concatenate([rng.uniform(0, 1, 20000), rng.uniform(0.999, 1.0, 4000),
                        rng.uniform(1, 2, 2000)]).astype(np.float32)
    x[x == 0] = F32(0.5)
    n = np.exp(rng.uniform(math.log(1e-3), math.log(1e4), len(x))).astype(np.float32)
    n[:3000] = rng.integers(1, 200, 3000)
    n[x > 1] = np.minimum(n[x > 1], 100)                     # 2^100 is still a float32
    got = call(vmath.power, x, n).astype(np.float32)
    exact = np.power(x.astype(np.float64), n.astype(np.float64))
    ulps = _ulps_from_correctly_rounded(got, exact)
    assert np.isfinite(ulps).sum() > 0.7 * len(x)          # most results are normal floats
    assert np.nanmax(ulps) <= 1.0


def test_power_conventions():
    p = vmath.power
    assert p(F32(0), F32(0)) == 1                             # 0^0 = 1 (the contract)
    for n in (1e-3, 0.5, 1.0, 50.0, 1e4):
        assert p(F32(0), F32(n)) == 0
        assert p(F32(1), F32(n)) == 1
    for x in (1e-30, 0.3, 1.0, 7.0):
        assert p(F32(x), F32(0)) == 1
    # A power of two to an integer power: exact.
    for k in (1, 2, 5, 20):
        for m in (1, 2, 3, 6):
            assert p(F32(2.0 ** -k), F32(m)) == F32(2.0 ** (-k * m)), (k, m)


def test_exp_neg_is_faithfully_rounded():
    rng = np.random.default_rng(5)
    x = np.concatenate([rng.uniform(0, 90, 20000), rng.uniform(0, 1, 5000),
                        np.arange(0, 88)]).astype(np.float32)
    got = call(vmath.exp_neg, x).astype(np.float32)
    ulps = _ulps_from_correctly_rounded(got, np.exp(-x.astype(np.float64)))
    assert np.isfinite(ulps).sum() > 0.9 * len(x)
    assert np.nanmax(ulps) <= 1.0
    assert vmath.exp_neg(F32(0)) == 1


@pytest.mark.parametrize("vector, want", [
    ((3.0, 0.0, 4.0), (0.6, 0.0, 0.8)),
    ((0.0, 0.0, 0.0), (0.0, 0.0, 0.0)),
    ((math.inf, 0.0, 0.0), (0.0, 0.0, 0.0)),
    ((1e-31, 0.0, 0.0), (0.0, 0.0, 0.0)),
])
def test_normalize(vector, want):
    got = vmath.normalize(*(F32(c) for c in vector))
    assert np.allclose(got, want, rtol=1e-7, atol=0)
