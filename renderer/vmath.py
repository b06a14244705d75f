"""Powers and exponentials built from multiplies, adds and bit casts, so loops around them
vectorize; and the zero-safe normalization every kernel uses.

This llvmlite is not built with Intel's SVML (../shared/PERF_NOTES.md), so `x ** n`,
`math.exp` and `math.log` in a kernel are calls into the scalar C library and the loop around
them stays scalar. These replacements split a float64 into exponent and mantissa with a bit
cast and evaluate short polynomials:

    log2(x) = e + log2(m),   m in [sqrt(1/2), sqrt(2)),   log2(1 + t) = t P(t)
    2^y     = 2^k (1 + f Q(f)),   k = round(y),   f = y - k in [-1/2, 1/2]

P (degree 12) and Q (degree 8) are Chebyshev fits (`fit_coefficients` recomputes them; the
test suite checks the literals below against it): relative errors 2.1e-11 and 3.8e-14 on
their intervals. Worked in float64 and rounded once to float32, `power(x, n)` is within one
unit in the last place of the correctly rounded float32 x^n wherever x^n is a normal
float32, for n up to 1e4 (tests/test_vmath.py checks that against numpy's float64 power);
exact where the result is a power of two from a power of two (x = 1/2, n = 2 gives 1/4), and
x^0 = 1 for every x >= 0 (0^0 = 1, the contract's convention).
"""
import math

import numpy as np

from .jit import bits_float64, float64_bits, inline_kernel, linked_inline_kernel

# log2(1 + t) / t on [sqrt(1/2) - 1, sqrt(2) - 1], lowest degree first.
LOG2_COEFFICIENTS = (
    1.4426950408685875, -0.7213475208603309, 0.48089836146415055, -0.36067367650753207,
    0.2885372878320677, -0.24045306863133167, 0.2061754881187859, -0.18030295972296173,
    0.15876961993883923, -0.14313069465927197, 0.1447283180623616, -0.14294375906999793,
    0.0775156399759827)
# (2^f - 1) / f on [-1/2, 1/2], lowest degree first.
EXP2_COEFFICIENTS = (
    0.6931471805599463, 0.24022650695812955, 0.05550410866464784, 0.00961812915940459,
    0.0013333558201456262, 0.00015403455851376892, 1.5252672553109571e-05,
    1.325522515865726e-06, 1.0205973890220443e-07)
(_L0, _L1, _L2, _L3, _L4, _L5, _L6, _L7, _L8, _L9, _L10, _L11, _L12) = LOG2_COEFFICIENTS
(_E0, _E1, _E2, _E3, _E4, _E5, _E6, _E7, _E8) = EXP2_COEFFICIENTS
_SQRT2 = math.sqrt(2.0)
_MANTISSA = 0x000FFFFFFFFFFFFF
_ONE_BITS = 0x3FF0000000000000
_Y_MIN = -1000.0          # 2^-1000 is 0 in float32, and 2^k stays a normal float64
_Y_MAX = 1000.0           # likewise +inf
_ZERO32 = np.float32(0.0)
_TINY32 = np.float32(1e-30)


def fit_coefficients():
    """Recompute the two coefficient tuples: Chebyshev fits on 4000 Chebyshev nodes,
    converted to the monomial basis (P: degree 12, Q: degree 8)."""
    from numpy.polynomial import chebyshev, polynomial

    def fit(fun, lo, hi, degree):
        k = np.arange(4000)
        x = np.cos(np.pi * (k + 0.5) / 4000) * (hi - lo) / 2 + (hi + lo) / 2
        series = chebyshev.Chebyshev.fit(x, fun(x), degree, domain=[lo, hi])
        return tuple(float(c) for c in series.convert(
            kind=polynomial.Polynomial, domain=[-1, 1], window=[-1, 1]).coef)

    log2 = fit(lambda t: np.log1p(t) / t / math.log(2), math.sqrt(0.5) - 1, _SQRT2 - 1, 12)
    exp2 = fit(lambda f: np.expm1(f * math.log(2)) / f, -0.5, 0.5, 8)
    return log2, exp2


@linked_inline_kernel
def log2(x):
    """log2 of a positive, finite, normal float64 (every float32 is one, subnormal float32s
    too; a subnormal float64 is not split right), to 2.1e-11 relative."""
    bits = float64_bits(x)
    e = (bits >> 52) - 1023
    m = bits_float64((bits & _MANTISSA) | _ONE_BITS)          # in [1, 2)
    high = m > _SQRT2
    m = m * 0.5 if high else m
    e = e + 1 if high else e
    t = m - 1.0
    p = _L0 + t * (_L1 + t * (_L2 + t * (_L3 + t * (_L4 + t * (_L5 + t * (_L6 + t * (
        _L7 + t * (_L8 + t * (_L9 + t * (_L10 + t * (_L11 + t * _L12)))))))))))
    return np.float64(e) + t * p


@linked_inline_kernel
def exp2(y):
    """2^y for a float64 y (clamped to [-1000, 1000]), to 3.8e-14 relative."""
    y = min(max(y, _Y_MIN), _Y_MAX)
    k = math.floor(y + 0.5)
    f = y - k
    q = _E0 + f * (_E1 + f * (_E2 + f * (_E3 + f * (_E4 + f * (_E5 + f * (_E6 + f * (
        _E7 + f * _E8)))))))
    return (1.0 + f * q) * bits_float64(np.int64(k + 1023) << 52)


@linked_inline_kernel
def power(x, n):
    """x^n for float32 x >= 0 (callers clamp) and n >= 0, as float32; 0^0 = 1, 0^n = 0."""
    xd = np.float64(x)
    nd = np.float64(n)
    positive = xd > 0.0
    y = nd * log2(xd if positive else 1.0)
    r = exp2(y)
    r = r if positive else (1.0 if nd == 0.0 else 0.0)
    return np.float32(r)


@inline_kernel
def normalize(x, y, z):
    """A float32 vector made unit length, or (0, 0, 0) for a zero (or non-finite) one."""
    length = math.sqrt(x * x + y * y + z * z)
    if not (length > _TINY32 and length < np.float32(np.inf)):
        return _ZERO32, _ZERO32, _ZERO32
    inv = np.float32(1.0) / np.float32(length)
    return x * inv, y * inv, z * inv


@inline_kernel
def exp_neg(x):
    """e^-x for a float32 x, as float32 (fog factors)."""
    return np.float32(exp2(-np.float64(x) * 1.4426950408889634))
