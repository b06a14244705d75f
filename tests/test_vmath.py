"""vmath's power, exponential and normalization against numpy's float64 and exact values; its
log2 and exp2 within their polynomial fits' errors."""
import math

import numba
import numpy as np
import pytest

from renderer import vmath

F32 = np.float32
TINY = np.finfo(np.float32).tiny          # the smallest normal float32
EPS64 = 2.0 ** -52
#: the fits' relative errors on their intervals (vmath's docstring), measured on a Chebyshev
#: grid of 4000 nodes each by `fit_coefficients`' own data
LOG2_FIT_ERROR = 2.1e-11
EXP2_FIT_ERROR = 3.8e-14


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
    # The same polynomials to a few float64 ulps of their values over each interval. (Not
    # the same coefficients digit for digit: the monomial basis is ill-conditioned, and the
    # fit's least squares gives high-order terms 1e-6 apart from one LAPACK build to the next
    # for polynomials that agree to 4e-16.)
    from numpy.polynomial import polynomial
    log2, exp2 = vmath.fit_coefficients()
    for fitted, literal, lo, hi in ((log2, vmath.LOG2_COEFFICIENTS, math.sqrt(0.5) - 1,
                                     math.sqrt(2.0) - 1),
                                    (exp2, vmath.EXP2_COEFFICIENTS, -0.5, 0.5)):
        assert len(fitted) == len(literal)
        t = np.linspace(lo, hi, 10001)
        want = polynomial.polyval(t, fitted)
        assert np.max(np.abs(polynomial.polyval(t, literal) - want)) <= 8 * np.spacing(
            np.max(np.abs(want)))


def call(function, *columns):
    """`function` (a vmath kernel, called from Python) at each row of the columns."""
    return np.array([function(*row) for row in zip(*columns)])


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
