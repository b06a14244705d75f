"""The illumination kernel against its twin and against exact values of the formula."""
import dataclasses
import math

import numpy as np
import pytest
from hypothesis import assume, given, settings, strategies as st

from renderer.pack import pack_lights, pack_materials
from renderer.scene import Light, Material
from renderer.shade import illuminate
from renderer.shadows import NO_MAPS
from tests import naive


def f32(v):
    return tuple(np.float32(x) for x in v)


def shade(n, p, v, material, lights, ambient=(0.0, 0.0, 0.0)):
    mats, _ = pack_materials({"m": material})
    return np.array(illuminate(f32(n), f32(p), f32(v), mats[0], pack_lights(lights),
                               np.asarray(ambient, dtype=np.float32), *NO_MAPS),
                    dtype=np.float64)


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


@st.composite
def lights(draw):
    kind = draw(st.sampled_from(["directional", "point", "spot"]))
    common = dict(key_path="l", color=draw(colour), intensity=draw(st.floats(0, 3)))
    if kind == "directional":
        return Light(type=kind, direction=unit(draw(vec)), **common)
    att = (draw(st.floats(0.5, 2)), draw(st.floats(0, 1)), draw(st.floats(0, 1)))
    if kind == "point":
        return Light(type=kind, position=draw(pos), attenuation=att, **common)
    return Light(type=kind, position=draw(pos), direction=unit(draw(vec)), attenuation=att,
                 cutoff_degrees=draw(st.floats(1, 90)), exponent=draw(st.floats(0, 20)), **common)


@st.composite
def materials(draw):
    return Material(color=draw(colour), ambient=draw(st.floats(0, 1)),
                    diffuse=draw(st.floats(0, 1)), specular=draw(st.floats(0, 1)),
                    specular_color=draw(colour),
                    shininess=draw(st.sampled_from([0.0, 1.0, 5.5, 32.0, 200.0])),
                    highlight=draw(st.sampled_from(["phong", "blinn"])),
                    emission=draw(colour))


@settings(max_examples=400, deadline=None)
@given(vec, pos, vec, materials(), st.lists(lights(), max_size=4), colour)
def test_kernel_matches_twin(n, p, v, material, light_list, ambient):
    n, v = unit(n), unit(v)

    def r32(vector):
        return vector and tuple(float(np.float32(x)) for x in vector)

    # Compare in float64 from the same float32-rounded inputs the kernel sees.
    n32, p32, v32 = r32(n), r32(p), r32(v)
    lights32 = [dataclasses.replace(light, position=r32(light.position),
                                    direction=r32(light.direction)) for light in light_list]
    # Skip the knife edges where float32 and float64 may fall on opposite sides of a
    # discontinuity of the formula: N.L = 0 (the highlight's gate), the spot's cone, and a
    # light at the point itself.
    for light in lights32:
        if light.type == "directional":
            to_light = tuple(-x for x in light.direction)
        else:
            offset = tuple(a - b for a, b in zip(light.position, p32))
            assume(naive._dot(offset, offset) > 1e-8)
            to_light = naive._unit(offset)
            if light.type == "spot":
                cos_axis = -naive._dot(to_light, light.direction)
                assume(abs(cos_axis - math.cos(math.radians(light.cutoff_degrees))) > 1e-4)
        assume(abs(naive._dot(n32, to_light)) > 1e-4)
    got = shade(n, p, v, material, light_list, ambient)
    want = np.array(naive.illuminate(n32, p32, v32, material, lights32, ambient))
    assert np.all(np.isfinite(got))
    # float32 against float64: (R.V)^200 amplifies rounding 200-fold.
    assert np.allclose(got, want, rtol=2e-3, atol=2e-3), (got, want)


@pytest.mark.parametrize("n", [0.0, 1e4, 1e6])
def test_extreme_exponents_stay_finite(n):
    m = Material(specular=1.0, shininess=n)
    light = Light(type="point", key_path="l", position=(0.0, 0.0, 0.0))
    out = shade((0, 1, 0), (0, 0, 0), (0, 1, 0), m, [light])   # light exactly at the point
    assert np.isfinite(out).all()
