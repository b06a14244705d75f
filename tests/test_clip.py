"""Homogeneous clipping against its twin: the same pieces, nothing behind the eye, and
bit-identical new vertices on an edge two triangles share."""
import math

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from renderer.clip import clip_triangles, guard_band
from renderer.transform import clip_from_camera
from tests.reference import naive
from tests.exercised import exercised, mostly_exercised

WS, HS = 64, 48
num = st.floats(-50.0, 50.0, allow_nan=False)
CLIP_FROM_CAMERA = clip_from_camera(60.0, WS / HS, 0.5, 40.0)        # near 0.5, far 40
TAN_X, TAN_Y = math.tan(math.radians(30.0)) * WS / HS, math.tan(math.radians(30.0))


def to_clip(p):
    return tuple(CLIP_FROM_CAMERA @ (*p, 1.0))


def on_ray(ndc_x, ndc_y, depth):
    """The camera-space point at `depth` in front of the eye that projects to NDC (x, y)."""
    return (ndc_x * depth * TAN_X, ndc_y * depth * TAN_Y, -depth)


# Camera-space points in front of, beside and behind the eye, projected to clip space.
clip_vertex = st.tuples(num, num, num).map(to_clip)
ndc = st.floats(-1.5, 1.5)
#: inside every plane, not on one: a depth between 0.55 and 39.5, NDC within +-1.5
inside = st.builds(on_ray, ndc, ndc, st.floats(0.55, 39.5)).map(to_clip)
#: outside one plane (or more): nearer than near or behind the eye, past far, or beyond the
#: guard band (NDC 1e5 to 1e9 out; the band is at 65535 across, 87380 up and down)
far_out = st.floats(5.0, 9.0).map(lambda e: 10.0 ** e)
beyond_band, in_depth = far_out | far_out.map(lambda x: -x), st.floats(0.5, 40.0)
outside = st.one_of(st.tuples(num, num, st.floats(-0.49, 50.0)),
                    st.tuples(num, num, st.floats(-1000.0, -40.01)),
                    st.builds(on_ray, beyond_band, ndc, in_depth),
                    st.builds(on_ray, ndc, beyond_band, in_depth)).map(to_clip)


@st.composite
def straddling(draw, n):
    """`n` clip-space corners, the first inside every plane, the second outside one, the rest
    anywhere (one time in 20 all anywhere: wholly outside, behind the eye, ...)."""
    if draw(st.integers(0, 19)) == 0:
        return [draw(clip_vertex) for _ in range(n)]
    return [draw(inside), draw(outside)] + [draw(st.one_of(inside, outside, clip_vertex))
                                            for _ in range(n - 2)]


def run(corners):
    positions = np.asarray(corners, dtype=np.float64).reshape(-1, 4)
    faces = np.arange(len(positions), dtype=np.int32).reshape(-1, 3)
    return clip_triangles(positions, faces, WS, HS)


def outside_a_plane(corners, width=WS, height=HS):
    """Whether any corner lies outside the near, far or a guard-band plane (or behind the eye):
    whether clipping has anything to do."""
    gx, gy = guard_band(width, height)
    return any(z < -w or z > w or abs(x) > gx * w or abs(y) > gy * w for x, y, z, w in corners)


def polygon_area_ndc(poly):
    pts = [(p[0] / p[3], p[1] / p[3]) for p in poly]
    return 0.5 * sum(pts[i][0] * pts[(i + 1) % len(pts)][1] - pts[(i + 1) % len(pts)][0]
                     * pts[i][1] for i in range(len(pts)))


@mostly_exercised()
@pytest.mark.slow
@settings(max_examples=300, deadline=None)
@given(straddling(3), st.permutations(range(3)))
def test_clipping_matches_the_twin(case, order):
    a, b, c = (case[i] for i in order)
    corners, bary, source = run([a, b, c])
    gx, gy = guard_band(WS, HS)
    poly = naive.clip_triangle([a, b, c], gx, gy)
    # Exercised: something is left, and clipping had to cut it.
    exercised(poly and outside_a_plane([a, b, c]))
    if not poly:
        assert len(corners) == 0
        return
    # The kernel's fan covers the twin's polygon: same vertices, same area.
    assert len(corners) == len(poly) - 2
    fan_area = sum(polygon_area_ndc(tri) for tri in corners)
    assert np.isclose(fan_area, polygon_area_ndc(poly), rtol=1e-9, atol=1e-9)
    got = {tuple(np.round(v, 9)) for tri in corners for v in tri}
    want = {tuple(np.round(v[:4], 9)) for v in poly}
    assert got == want
    # Nothing behind the eye or past the far plane; barycentrics reproduce the positions.
    src = np.array([a, b, c])
    for tri, bc in zip(corners, bary):
        assert (tri[:, 3] > 0).all()
        assert (tri[:, 2] >= -tri[:, 3] - 1e-9).all() and (tri[:, 2] <= tri[:, 3] + 1e-9).all()
        for v, (b1, b2) in zip(tri, bc):
            again = (1 - b1 - b2) * src[0] + b1 * src[1] + b2 * src[2]
            assert np.allclose(again, v, rtol=1e-5, atol=1e-5 * np.abs(src).max())
    assert (source == 0).all()


def test_wholly_inside_is_passed_through_untouched():
    tri = [(-0.5, -0.5, 0.0, 1.0), (0.5, -0.5, 0.0, 1.0), (0.0, 0.5, 0.5, 2.0)]
    corners, bary, source = run(tri)
    assert len(corners) == 1 and (corners[0] == np.array(tri)).all()
    assert (bary[0] == [[0, 0], [1, 0], [0, 1]]).all()


def test_behind_the_eye_is_dropped():
    # Every vertex has w < 0 (behind the camera): nothing may wrap around onto the screen.
    tri = [(-0.5, -0.5, 2.0, -1.0), (0.5, -0.5, 2.0, -1.0), (0.0, 0.5, 2.0, -1.0)]
    corners, _, _ = run(tri)
    assert len(corners) == 0


@mostly_exercised()
@pytest.mark.slow
@settings(max_examples=300, deadline=None)
@given(straddling(4), st.booleans())
def test_shared_edge_gets_bit_identical_points(case, swap):
    a, b, c, d = case
    if swap:                                  # the inside corner second on the shared edge
        a, b = b, a
    # Triangles (a, b, c) and (b, a, d) share the edge a-b, walked in opposite directions.
    # A corner on that edge has weight exactly 0 for the third vertex (b2 == 0): the points
    # each triangle puts on the shared edge must be the same bits.
    corners, bary, source = run([a, b, c, b, a, d])
    on_edge = [{tuple(v) for tri, bc, s in zip(corners, bary, source) if s == k
                for v, (_, b2) in zip(tri, bc) if b2 == 0.0} for k in (0, 1)]
    # Exercised: both triangles survive and clipping put a new point on the shared edge.
    both = (source == 0).any() and (source == 1).any()
    exercised(both and on_edge[0] - {tuple(a), tuple(b)})
    if both:
        assert on_edge[0] == on_edge[1]
