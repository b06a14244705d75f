"""The illumination kernel against its twin and against exact values of the formula."""
import dataclasses
import math

import numpy as np
import pytest
from hypothesis import Phase, assume, given, settings, strategies as st

from renderer.pack import pack_lights, pack_materials, positive_exponent
from renderer.scene import Light, Material
from renderer.shade import illuminate, illuminate_tangent
from renderer.shadows import NO_MAPS
from tests.reference import naive


def f32(v):
    return tuple(np.float32(x) for x in v)


def shade(n, p, v, material, lights, ambient=(0.0, 0.0, 0.0), t=None):
    mats, _ = pack_materials({"m": material})
    args = (mats[0], pack_lights(lights), np.asarray(ambient, dtype=np.float32), *NO_MAPS)
    if t is not None:
        return np.array(illuminate_tangent(f32(n), f32(t), f32(p), f32(v), *args),
                        dtype=np.float64)
    return np.array(illuminate(f32(n), f32(p), f32(v), *args), dtype=np.float64)


def unit(v):
    v = np.asarray(v, dtype=np.float64)
    return tuple(v / np.linalg.norm(v))


def test_lambert_at_60_degrees_is_half():
    m = Material(color=(1.0, 1.0, 1.0), diffuse=0.7, specular=0.0)
    light = Light(type="directional", key_path="l", intensity=2.0,
                  direction=unit((-math.sin(math.radians(60)), -math.cos(math.radians(60)), 0)))
    out = shade((0, 1, 0), (0, 0, 0), (0, 1, 0), m, [light])
    assert np.allclose(out, 0.5 * 0.7 * 2.0, rtol=1e-6)


def test_highlight_peaks_where_r_equals_v():
    m = Material(color=(0, 0, 0), diffuse=0.0, specular=0.6, shininess=50.0)
    l_dir = unit((1.0, -1.0, 0.0))                    # travels down-right; L = (-1, 1)/sqrt2
    light = Light(type="directional", key_path="l", direction=l_dir)
    r = unit((1.0, 1.0, 0.0))                         # the mirror direction about N = +Y
    peak = shade((0, 1, 0), (0, 0, 0), r, m, [light])
    assert np.allclose(peak, 0.6, rtol=1e-5)       # float32: 50 ulps of (R.V)^50
    for off in (0.05, -0.05, 0.2):
        v = unit((1.0 + off, 1.0 - off, 0.3 * off))
        assert (shade((0, 1, 0), (0, 0, 0), v, m, [light]) < peak).all()


def test_shininess_zero_is_a_constant_highlight():
    # 0^0 = 1: with n = 0 the highlight is k_s wherever N.L > 0, even where R.V <= 0.
    m = Material(color=(0, 0, 0), diffuse=0.0, specular=0.25, shininess=0.0)
    light = Light(type="directional", key_path="l", direction=(0.0, -1.0, 0.0))
    away = shade((0, 1, 0), (0, 0, 0), unit((1.0, -0.2, 0.0)), m, [light])
    assert np.allclose(away, 0.25)
    behind = Light(type="directional", key_path="l", direction=(0.0, 1.0, 0.0))
    assert np.allclose(shade((0, 1, 0), (0, 0, 0), (0, 1, 0), m, [behind]), 0.0)


@pytest.mark.parametrize("highlight", ["phong", "blinn"])
@pytest.mark.parametrize("n", [1e-178, 1e-46, 1e-30])
def test_a_tiny_positive_shininess_is_not_zero(highlight, n):
    # 0^n = 0 for any n > 0: where R.V <= 0 (N.H <= 0) there is no highlight, however small n
    # is (below float32's smallest positive number it would round to 0, and 0^0 = 1); where
    # R.V > 0, x^n = 1 to rounding.
    m = Material(color=(0, 0, 0), diffuse=0.0, specular=0.25, shininess=n, highlight=highlight)
    light = Light(type="directional", key_path="l", direction=unit((1.0, -1.0, 0.0)))
    away = unit((-1.0, 0.05, 0.0)) if highlight == "phong" else unit((-0.2, -1.0, 0.0))
    assert np.all(shade((0, 1, 0), (0, 0, 0), away, m, [light]) == 0.0)
    toward = shade((0, 1, 0), (0, 0, 0), unit((1.0, 1.0, 0.0)), m, [light])
    assert np.allclose(toward, 0.25, rtol=1e-6)


def test_blinn_uses_the_half_vector():
    m = Material(color=(0, 0, 0), diffuse=0.0, specular=1.0, shininess=8.0, highlight="blinn")
    light = Light(type="directional", key_path="l", direction=(0.0, -1.0, 0.0))
    v = unit((1.0, 1.0, 0.0))
    h = unit(np.array((0.0, 1.0, 0.0)) + np.array(v))
    want = np.dot(h, (0, 1, 0)) ** 8
    assert np.allclose(shade((0, 1, 0), (0, 0, 0), v, m, [light]), want, rtol=1e-6)


def test_attenuation_spot_and_ambient_emission():
    m = Material(color=(0.5, 1.0, 0.25), ambient=0.4, diffuse=1.0, emission=(0.1, 0.0, 0.0))
    point = Light(type="point", key_path="l", position=(0.0, 2.0, 0.0),
                  attenuation=(1.0, 0.5, 0.25))
    out = shade((0, 1, 0), (0, 0, 0), (0, 1, 0), m, [point], ambient=(0.2, 0.2, 0.2))
    a = 1 / (1 + 0.5 * 2 + 0.25 * 4)
    assert np.allclose(out, np.array([0.1, 0, 0]) + 0.4 * 0.2 * np.array(m.color)
                       + a * np.array(m.color), rtol=1e-6)
    spot = Light(type="spot", key_path="l", position=(0.0, 2.0, 0.0), direction=(0.0, -1.0, 0.0),
                 cutoff_degrees=20.0, exponent=3.0)
    inside = shade((0, 1, 0), (0.3, 0, 0), (0, 1, 0), Material(color=(1, 1, 1), diffuse=1.0),
                   [spot])
    L = unit((-0.3, 2.0, 0.0))
    assert np.allclose(inside, L[1] ** 3 * L[1], rtol=1e-5)     # S = cos^3, N.L = L_y
    outside = shade((0, 1, 0), (2.0, 0, 0), (0, 1, 0), Material(color=(1, 1, 1)), [spot])
    assert np.allclose(outside, 0.0)


# ---------------------------------------------------------------------------------------
# The kernel against its twin, within a bound derived from float32 rounding
# ---------------------------------------------------------------------------------------
#
# The twin (tests/reference/naive.py) evaluates the formula in float64 from exactly the float32 values
# the kernel is given (every input rounded as pack.py rounds it), so the two differ only by
# the kernel's own float32 arithmetic. That difference is bounded per example by a running
# error analysis that follows the kernel's operations in their order:
#
# - every float32 operation rounds to nearest: fl(a op b) = (a op b)(1 + delta) + eta, with
#   |delta| <= U = 2^-24 and |eta| <= ETA = 2^-150 (half the smallest subnormal: underflow);
#   sqrt is correctly rounded too, and the float32 pow (libm's powf) within 2U (measured
#   ~1.2U over 2e6 random cases);
# - a quantity is carried as (x, e): x its exact value from the exact inputs (in float64), e a
#   bound on how far the kernel's float32 value may be from it. Propagation, with a and b
#   off by ea and eb:
#       a + b:  ea + eb                              then + U (|x| + e)   (the rounding)
#       a * b:  |a| eb + |b| ea + ea eb                   + U (|x| + e) + ETA
#       a / b:  (ea + |a/b| eb) / (|b| - eb)             + U (|x| + e) + ETA
#       sqrt a: max(sqrt(a + ea) - sqrt a, sqrt a - sqrt(max(a - ea, 0)))   + U (|x| + e)
#       x^n:    max((x + ex)^n - x^n, x^n - max(x - ex, 0)^n)     + 2U (|x^n| + e) + ETA
#       max(x, 0): ex (it is 1-Lipschitz)
#   The power rule is exact, not linearized: to first order it is n x^(n-1) ex, the exponent
#   amplifying the error of the cosine (x = R.V, N.H or the spot's cosine) n-fold, which is
#   what dominates at n = 1e4; at x = 0 it is ex^n, the error of clamping a cosine that
#   rounding moved across 0. The attenuation 1 / (c + l d + q d^2) has all terms >= 0, so its
#   relative error is a weighted mean of theirs (~2U for c, ~6U for l d, ~11U for q d^2, d's
#   own 3.5U included) plus U: the division is perfectly conditioned, and a large d only
#   matters through the relative error of d, never through cancellation. Subtracting the
#   light's position from the point's (up to 1e6 apart from the origin) rounds relative to the
#   *difference* (U |dx|), so a light near a distant point is no harder than a near one.
# - the twin's own float64 rounding (1e-16 relative, times n for the power) and the neglected
#   products of roundings are covered by 1e-10 |want| + 1e-30.
#
# Where the kernel branches (N.L > 0, the spot's cone) the float32 value may take the other
# branch than the exact one only when it lies within its bound of the edge; and a vector
# whose length is below 1e-15 or within rounding of 0 (L + V for L ~ -V) has no float32
# direction. Those examples are left out (`assume`: a few of the CI profile's, about 3 % of
# random ones), nothing else; a light exactly at the point (d = 0 in float32, L = N) is
# compared like any other.
#
# How close the errors come to the bound, and how many examples are left out, are measured
# by `make robustness` (docs/robustness.json, ROBUSTNESS.md section 4): the derandomized
# examples depend on which modules are loaded, so the figures belong to that run. Over
# 20000 random examples none passed the bound, the largest a single rounding of a sum lying
# near the midpoint of two float32 numbers: the bound's own worst case. A change of 1e-5
# (relative) in the
# highlight, the diffuse term or the quadratic attenuation coefficient fails the test, and so
# does 1e-3 in c, l, the spot factor, the exponent n, the ambient term, the emission, the
# radiance, R's factor 2 or V in Blinn's H.

U = 2.0 ** -24
ETA = 2.0 ** -150


class Bounded:
    """An intermediate of the kernel: exact value x (float64) and error bound e (>= 0)."""
    __slots__ = ("x", "e")

    def __init__(self, x, e=0.0):
        self.x, self.e = float(x), float(e)

    @staticmethod
    def of(value):
        return value if isinstance(value, Bounded) else Bounded(value)

    def _rounded(self, x, e, eta=0.0):
        return Bounded(x, e + U * (abs(x) + e) + eta)

    def __add__(self, other):
        other = Bounded.of(other)
        return self._rounded(self.x + other.x, self.e + other.e)

    __radd__ = __add__

    def __sub__(self, other):
        other = Bounded.of(other)
        return self._rounded(self.x - other.x, self.e + other.e)

    def __rsub__(self, other):
        return Bounded.of(other) - self

    def __neg__(self):
        return Bounded(-self.x, self.e)

    def __mul__(self, other):
        other = Bounded.of(other)
        e = abs(self.x) * other.e + abs(other.x) * self.e + self.e * other.e
        return self._rounded(self.x * other.x, e, ETA)

    __rmul__ = __mul__

    def __truediv__(self, other):
        other = Bounded.of(other)
        x = self.x / other.x
        margin = abs(other.x) - other.e
        e = (self.e + abs(x) * other.e) / margin if margin > 0 else math.inf
        return self._rounded(x, e, ETA)

    def __rtruediv__(self, other):
        return Bounded.of(other) / self

    def sqrt(self):
        x = math.sqrt(self.x)
        e = max(math.sqrt(self.x + self.e) - x, x - math.sqrt(max(self.x - self.e, 0.0)))
        return self._rounded(x, e)

    def clamp0(self):
        return Bounded(max(self.x, 0.0), self.e)

    def power(self, n):
        """self^n for self >= 0 (a clamped cosine) and an exact exponent n >= 0."""
        lo, hi = max(self.x - self.e, 0.0), self.x + self.e
        x = self.x ** n                                      # 0^0 = 1
        e = max(hi ** n - x, x - lo ** n)
        return Bounded(x, e + 2 * U * (abs(x) + e) + ETA)

    def power_of(self, n, n_range):
        """self^n for self >= 0 and a computed exponent n (Bounded) that lies in n_range
        (lo, hi) whatever its rounding: x^n is monotonic in x and in n, so its extremes lie
        at the corners of the two intervals."""
        lo, hi = max(self.x - self.e, 0.0), self.x + self.e
        n_lo = max(n.x - n.e, n_range[0])
        n_hi = min(n.x + n.e, n_range[1])
        x = self.x ** n.x
        e = max(abs(c - x) for c in (lo ** n_lo, lo ** n_hi, hi ** n_lo, hi ** n_hi))
        return Bounded(x, e + 2 * U * (abs(x) + e) + ETA)


class KnifeEdge(Exception):
    """The kernel's float32 value may fall on the other side of a branch than the exact one."""


def _dot(a, b):
    return (a[0] * b[0] + a[1] * b[1]) + a[2] * b[2]


def _normalize(x, y, z):
    length = (x * x + y * y + z * z).sqrt()
    if not (length.x > 1e-15 and length.e < 0.5 * length.x):
        # Too short for float32, or rounding decides its direction (L + V with L ~ -V).
        raise KnifeEdge("a vector too short to normalize")
    inv = 1.0 / length
    return [c * inv for c in (x, y, z)]


def _tangent_frame(N, t):
    """shade.tangent_frame on Bounded values: t - (t.N) N normalized (the fallbacks too)."""
    for a in (t, (0.0, 0.0, 1.0), (1.0, 0.0, 0.0)):
        a = [Bounded(c) for c in a]
        d = _dot(a, N)
        proj = [c - d * nc for c, nc in zip(a, N)]
        length2 = _dot(proj, proj)
        limit = 1e-8 * sum(c.x * c.x for c in a)
        if abs(length2.x - limit) <= length2.e + 1e-7 * limit:
            raise KnifeEdge("a tangent at the threshold of parallel")
        if length2.x > limit:
            return _normalize(*proj)
    raise KnifeEdge("no tangent")


def _anisotropic_power(N, T, H, n_u, n_v):
    """shade.anisotropic_power on Bounded values."""
    nh = _dot(N, H)
    B = [N[1] * T[2] - N[2] * T[1], N[2] * T[0] - N[0] * T[2], N[0] * T[1] - N[1] * T[0]]
    ht, hb = _dot(H, T), _dot(H, B)
    a, b = ht * ht, hb * hb
    total = a + b
    if abs(total.x - 1e-30) <= total.e:
        raise KnifeEdge("H along N, to rounding")
    if total.x <= 1e-30:
        e = Bounded(0.5) * (Bounded(n_u) + n_v)
    else:
        e = (Bounded(n_u) * a + Bounded(n_v) * b) / total
    span = (min(n_u, n_v) * (1 - 8 * U), max(n_u, n_v) * (1 + 8 * U))
    return nh.clamp0().power_of(e, span)


def kernel_error_bound(n, p, v, m, lights, ambient, t=None):
    """Per channel, how far renderer.shade.illuminate's float32 result may be from the exact
    formula at these float32 inputs: its operations, in its order, under the rules above
    (`t`: an anisotropic highlight's tangent, made unit and normal to N first)."""
    N, P, V = ([Bounded(c) for c in vector] for vector in (n, p, v))
    T = _tangent_frame(N, t) if m.anisotropic else None
    out = [Bounded(m.emission[c]) + (Bounded(m.ambient) * ambient[c]) * m.color[c]
           for c in range(3)]
    for light in lights:
        if not (light.intensity > 0 and max(light.color) > 0):
            continue                                         # not packed: no term
        if light.type == "directional":
            L = [-Bounded(c) for c in light.direction]
            a_s = Bounded(1.0)
        else:
            offset = [Bounded(lp) - pp for lp, pp in zip(light.position, P)]
            d = (offset[0] * offset[0] + offset[1] * offset[1] + offset[2] * offset[2]).sqrt()
            L = N if d.x == 0 else _normalize(*offset)      # at the point itself: head-on
            c, lin, q = light.attenuation
            a_s = 1.0 / ((Bounded(c) + lin * d) + (q * d) * d)
            if light.type == "spot":
                cos_axis = -_dot(L, light.direction)
                cut64 = math.cos(math.radians(light.cutoff_degrees))
                cut32 = float(np.float32(cut64))
                if abs(cos_axis.x - cut64) <= cos_axis.e + abs(cut32 - cut64):
                    raise KnifeEdge("on the spot's cone")
                if cos_axis.x < cut64:
                    continue
                a_s = a_s * cos_axis.clamp0().power(light.exponent)
        n_dot_l = _dot(N, L)
        if abs(n_dot_l.x) <= n_dot_l.e:
            raise KnifeEdge("N.L = 0: the highlight's gate")
        if n_dot_l.x < 0:
            continue
        diffuse = m.diffuse * n_dot_l
        highlight = Bounded(0.0)
        if m.specular > 0:
            exponent = m.exponents[0] if m.highlight == "anisotropic" else m.shininess
            if m.highlight in ("blinn", "anisotropic"):
                H = _normalize(*[a + b for a, b in zip(L, V)])
                cos_spec = _dot(N, H)
            else:
                R = [(2.0 * n_dot_l) * nc - lc for nc, lc in zip(N, L)]
                cos_spec = _dot(R, V)
            if m.anisotropic:
                highlight = m.specular * _anisotropic_power(N, T, H, *m.exponents)
            else:
                highlight = m.specular * cos_spec.clamp0().power(exponent)
        radiance = light.radiance
        for ch in range(3):
            out[ch] = out[ch] + (a_s * radiance[ch]) * (diffuse * m.color[ch]
                                                        + highlight * m.specular_color[ch])
    return np.array([o.e for o in out])


def f32_record(record, fields):
    """A Material or Light with the named float fields (numbers or vectors) rounded to
    float32, as pack.py hands them to the kernel."""
    def r32(value):
        if value is None:
            return None
        if isinstance(value, tuple):
            return tuple(float(np.float32(x)) for x in value)
        return float(np.float32(value))
    return dataclasses.replace(record, **{f: r32(getattr(record, f)) for f in fields})


def as_packed(material, lights):
    """The material and lights as the kernel sees them: every float rounded to float32, the
    radiance (intensity x colour, rounded once) carried as the colour with intensity 1."""
    # An exponent > 0 stays > 0 however small (pack.positive_exponent), n_u and n_v too.
    material = dataclasses.replace(material, shininess=positive_exponent(material.shininess),
                                   **{k: positive_exponent(getattr(material, k))
                                      for k in ("shininess_u", "shininess_v")
                                      if getattr(material, k) is not None})
    material = f32_record(material, ("color", "ambient", "diffuse", "specular",
                                     "specular_color", "shininess", "emission", "shininess_u",
                                     "shininess_v"))
    out = []
    for light in lights:
        light = f32_record(dataclasses.replace(light, exponent=positive_exponent(light.exponent)),
                           ("position", "direction", "attenuation", "exponent"))
        radiance = tuple(float(np.float32(c)) for c in light.radiance)
        out.append(dataclasses.replace(light, color=radiance, intensity=1.0))
    return material, out


def _perpendicular(a, hint):
    """A unit vector perpendicular to the unit vector a, from a hint (any direction)."""
    t = np.cross(a, hint)
    if np.linalg.norm(t) < 1e-6:
        t = np.cross(a, (1.0, 0.0, 0.0) if abs(a[0]) < 0.9 else (0.0, 1.0, 0.0))
    return t / np.linalg.norm(t)


@pytest.mark.parametrize("cutoff", [20.0, 45.0, 80.0])
def test_spot_cone_edge_is_at_the_cutoff_angle(cutoff):
    # cutoff is the half angle between the axis and the cone's edge: a floor point 0.05
    # degrees inside it gets S = cos^e, one 0.05 degrees outside nothing.
    spot = Light(type="spot", key_path="l", position=(0.0, 2.0, 0.0), direction=(0.0, -1.0, 0.0),
                 cutoff_degrees=cutoff, exponent=2.0)
    m = Material(color=(1, 1, 1), diffuse=1.0)
    for angle, lit in ((cutoff - 0.05, True), (cutoff + 0.05, False)):
        x = 2.0 * math.tan(math.radians(angle))
        out = shade((0, 1, 0), (x, 0, 0), (0, 1, 0), m, [spot])
        cos = math.cos(math.radians(angle))                    # the spot's cos and N.L
        assert np.allclose(out, cos ** 2 * cos if lit else 0.0, rtol=1e-5, atol=0.0), angle


vec = st.tuples(st.floats(-1, 1), st.floats(-1, 1), st.floats(-1, 1)).filter(
    lambda v: 1e-3 < math.sqrt(sum(x * x for x in v)))
pos = st.tuples(st.floats(-10, 10), st.floats(-10, 10), st.floats(-10, 10))
colour = st.tuples(st.floats(0, 1), st.floats(0, 1), st.floats(0, 1))
#: a coordinate near the origin or up to 1e6 from it
far_pos = st.one_of(pos, st.tuples(*[st.floats(-1e6, 1e6)] * 3))
#: 10^a for a in [lo, hi]: continuous, every decade equally likely
def decades(lo, hi):
    return st.floats(lo, hi).map(lambda a: 10.0 ** a)


@st.composite
def towards(draw, n):
    """A unit direction from the point: anywhere, or grazing the surface (|cos| to N in
    [1e-5, 1e-2], on either side)."""
    if draw(st.booleans()):
        return np.array(unit(draw(vec)))
    cos = draw(st.sampled_from([-1.0, 1.0])) * draw(decades(-5, -2))
    t = _perpendicular(n, unit(draw(vec)))
    return cos * n + math.sqrt(1 - cos * cos) * t


@st.composite
def hard_light(draw, n, p):
    kind = draw(st.sampled_from(["directional", "point", "spot"]))
    common = dict(key_path="l", color=draw(colour), intensity=draw(st.floats(0, 3)))
    to_light = draw(towards(n))
    if kind == "directional":
        return Light(type=kind, direction=tuple(-to_light), **common)
    # From exactly at the point, through 1e-6 away (a light near the point), to 1e3.
    distance = draw(st.one_of(st.just(0.0), decades(-6, 3)))
    position = tuple(np.asarray(p) + distance * to_light)
    att = (draw(st.floats(0.5, 2)), draw(st.floats(0, 1)), draw(st.floats(0, 1)))
    if kind == "point":
        return Light(type=kind, position=position, attenuation=att, **common)
    aim = -to_light + draw(st.floats(0, 1)) * np.array(unit(draw(vec)))
    aim = unit(aim) if np.linalg.norm(aim) > 1e-3 else tuple(-to_light)
    return Light(type=kind, position=position, direction=aim, attenuation=att,
                 cutoff_degrees=draw(st.floats(1, 90)),
                 exponent=draw(st.one_of(st.just(0.0), decades(-2, 2))), **common)


@st.composite
def shading_cases(draw):
    """A point (normal, position up to 1e6 away, view), a material with any shininess up to
    1e4, up to four lights (grazing, near the point, at it), an ambient colour. The view is
    anywhere, grazing, or near the mirror direction of the first light (within 1e-4 to 0.3),
    where a high exponent still leaves a highlight."""
    n = np.array(unit(draw(vec)))
    p = draw(far_pos)
    light_list = draw(st.lists(hard_light(n, p), max_size=4))
    view = draw(st.sampled_from(["any", "grazing", "mirror"]))
    if view == "mirror" and light_list:
        first = light_list[0]
        to_light = (-np.asarray(first.direction) if first.type == "directional"
                    else np.asarray(first.position) - np.asarray(p))
        to_light = to_light / max(np.linalg.norm(to_light), 1e-300)
        mirror = 2 * (n @ to_light) * n - to_light
        v = unit(mirror + draw(decades(-4, -0.5)) * np.array(unit(draw(vec))))
        v = v if np.isfinite(v).all() and np.linalg.norm(v) > 0.5 else tuple(n)
    elif view == "grazing":
        v = tuple(draw(towards(n)))
    else:
        v = unit(draw(vec))
    material = Material(color=draw(colour), ambient=draw(st.floats(0, 1)),
                        diffuse=draw(st.floats(0, 1)), specular=draw(st.floats(0, 1)),
                        specular_color=draw(colour),
                        shininess=draw(st.one_of(st.sampled_from([0.0, 1.0]),
                                                 st.floats(0.0, 1e4), decades(-2, 4))),
                        highlight=draw(st.sampled_from(["phong", "blinn"])),
                        emission=draw(colour))
    return tuple(n), tuple(p), tuple(v), material, light_list, draw(colour)


def r32(vector):
    return vector and tuple(float(np.float32(x)) for x in vector)


# No shrinking: a failure is reported with the example as found (with got, want and the
# bound), since shrinking these forty-draw examples takes minutes.
@pytest.mark.slow
@settings(max_examples=600, deadline=None,
          phases=[Phase.explicit, Phase.reuse, Phase.generate, Phase.target])
@given(shading_cases())
def test_kernel_matches_twin(case):
    n, p, v, material, light_list, ambient = case
    # The twin gets exactly the float32 values the kernel sees.
    n32, p32, v32, ambient32 = r32(n), r32(p), r32(v), r32(ambient)
    material32, lights32 = as_packed(material, light_list)
    try:
        bound = kernel_error_bound(n32, p32, v32, material32, lights32, ambient32)
    except KnifeEdge:
        assume(False)
    got = shade(n32, p32, v32, material, light_list, ambient32)
    want = np.array(naive.illuminate(n32, p32, v32, material32, lights32, ambient32))
    assert np.all(np.isfinite(got))
    assert np.all(np.abs(got - want) <= bound + 1e-10 * np.abs(want) + 1e-30), \
        (got, want, bound)


@pytest.mark.parametrize("highlight", ["phong", "blinn"])
@pytest.mark.parametrize("n", [0.0, 1e4, 1e6])
@pytest.mark.parametrize("attenuation, a", [((1.0, 0.0, 0.0), 1.0), ((0.5, 3.0, 7.0), 2.0)])
def test_light_at_the_point_is_head_on_for_any_exponent(highlight, n, attenuation, a):
    # A point light exactly at the shaded point (d = 0): the contract's 'head-on' L = N, so
    # N.L = 1, R = 2 N - N = N and, with V = N, R.V = N.H = 1 and 1^n = 1 for every n (no
    # 0 * inf, no 1^inf); A = 1 / (c + l 0 + q 0) = 1 / c. With k_d = 0.8, colour 0.8,
    # k_s = 1, white light: a (0.8 x 0.8 + 1) in every channel, to float32 rounding.
    m = Material(specular=1.0, shininess=n, highlight=highlight)
    light = Light(type="point", key_path="l", position=(0.0, 0.0, 0.0), attenuation=attenuation)
    out = shade((0, 1, 0), (0, 0, 0), (0, 1, 0), m, [light])
    assert np.allclose(out, a * (0.8 * 0.8 + 1.0), rtol=1e-6, atol=0)
    # Seen from elsewhere the highlight is (N.V)^n (R = N), or (N.H)^n with H halfway
    # between N and V: at 60 degrees, 0.5^n and cos(30)^n.
    v = (0.0, 0.5, math.sqrt(3) / 2)
    cos = 0.5 if highlight == "phong" else math.cos(math.radians(30))
    want = a * (0.64 + cos ** n)
    assert np.allclose(shade((0, 1, 0), (0, 0, 0), v, m, [light]), want, rtol=1e-5, atol=0)


# ---------------------------------------------------------------------------------------
# The anisotropic highlight against its twin, within the same kind of bound
# ---------------------------------------------------------------------------------------
#
# The kernel's (N.H)^e reads e = (n_u a + n_v b) / (a + b), a = (H.T)^2, b = (H.B)^2: a mean
# of n_u and n_v, whatever the rounding of a and b (it stays within [min, max] to a few
# rounding steps: `power_of` takes that range); where a + b is small (H near N) its error is
# large but x^e, with x near 1, hardly depends on it, which the corner rule sees.

@st.composite
def anisotropic_cases(draw):
    """A shading case with an anisotropic material (n_u, n_v anywhere up to 1e4, equal ones
    too) and an interpolated tangent: normal to N, or off it by up to 0.3 of N."""
    n, p, v, material, light_list, ambient = draw(shading_cases())
    exponent = st.one_of(st.sampled_from([0.0, 1.0, 50.0]), st.floats(0.0, 1e4), decades(-2, 4))
    n_u = draw(exponent)
    n_v = draw(st.one_of(st.just(n_u), exponent))
    material = dataclasses.replace(material, highlight="anisotropic", shininess_u=n_u,
                                   shininess_v=n_v)
    t = _perpendicular(np.asarray(n), unit(draw(vec))) * draw(st.floats(0.2, 1.5))
    t = tuple(t + draw(st.floats(-0.3, 0.3)) * np.asarray(n))
    return n, p, v, material, light_list, ambient, t


@pytest.mark.slow
@settings(max_examples=300, deadline=None,
          phases=[Phase.explicit, Phase.reuse, Phase.generate, Phase.target])
@given(anisotropic_cases())
def test_anisotropic_kernel_matches_twin(case):
    n, p, v, material, light_list, ambient, t = case
    n32, p32, v32, ambient32, t32 = r32(n), r32(p), r32(v), r32(ambient), r32(t)
    material32, lights32 = as_packed(material, light_list)
    try:
        bound = kernel_error_bound(n32, p32, v32, material32, lights32, ambient32, t32)
    except KnifeEdge:
        assume(False)
    got = shade(n32, p32, v32, material, light_list, ambient32, t=t32)
    want = np.array(naive.illuminate(n32, p32, v32, material32, lights32, ambient32, t32))
    assert np.all(np.isfinite(got))
    assert np.all(np.abs(got - want) <= bound + 1e-10 * np.abs(want) + 1e-30), \
        (got, want, bound)
