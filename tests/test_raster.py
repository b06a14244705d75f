"""The rasterizer against its twin in tests/naive.py: exact coverage, the top-left rule, no
cracks and no double hits, and the seed's interpolation along edges and spans."""
import math

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from renderer.raster import rasterize
from tests import naive


def clip_corners(points, width, height, w=(1.0, 1.0, 1.0)):
    """Raster-space corners (sample units, y down) -> clip-space corners with the given w."""
    out = np.empty((len(points), 4))
    for k, ((x, y), wk) in enumerate(zip(points, w)):
        out[k] = ((2.0 * x / width - 1.0) * wk, (1.0 - 2.0 * y / height) * wk, 0.0, wk)
    return out


IDENTITY_BARY = np.array([[0, 0], [1, 0], [0, 1]], dtype=np.float32)


def raster_many(triangles, width, height, cull=True, perspective=True, w=None):
    """Rasterize a list of raster-space triangles; returns (buffer, fragments (h, w))."""
    w = w or [(1.0, 1.0, 1.0)] * len(triangles)
    corners = np.array([clip_corners(t, width, height, wk) for t, wk in zip(triangles, w)])
    bary = np.repeat(IDENTITY_BARY[None], len(triangles), axis=0)
    source = np.arange(len(triangles), dtype=np.int32)
    buf, _ = rasterize(corners.reshape(-1, 3, 4), bary, source, width, height,
                       cull_backfaces=cull, perspective_correct=perspective,
                       count_fragments=True)
    return buf, buf.fragments.reshape(height, width)


def naive_cover(tri, width, height, cull=True, w=(1.0, 1.0, 1.0)):
    pts = [naive.snap_corner(c, width, height)[:2] for c in clip_corners(tri, width, height, w)]
    return naive.covered_samples(pts, width, height, cull)


def kernel_cover(tri, width, height, cull=True, w=(1.0, 1.0, 1.0)):
    _, frag = raster_many([tri], width, height, cull, w=[w])
    ys, xs = np.nonzero(frag)
    return set(zip(xs.tolist(), ys.tolist()))


W, H = 48, 40
coord = st.floats(-30.0, 80.0, allow_nan=False, allow_infinity=False)
point = st.tuples(coord, coord)


@st.composite
def triangles(draw):
    kind = draw(st.sampled_from(["any", "tiny", "sliver", "degenerate", "on-grid"]))
    a = draw(point)
    if kind == "tiny":
        d = st.floats(-0.02, 0.02)
        return [a, (a[0] + draw(d), a[1] + draw(d)), (a[0] + draw(d), a[1] + draw(d))]
    if kind == "sliver":
        b = draw(point)
        t = draw(st.floats(0.0, 1.0))
        off = draw(st.floats(-0.01, 0.01))
        return [a, b, (a[0] + t * (b[0] - a[0]) + off, a[1] + t * (b[1] - a[1]) - off)]
    if kind == "degenerate":
        b = draw(point)
        t = draw(st.floats(-1.0, 2.0))
        return [a, b, (a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1]))]
    if kind == "on-grid":
        # Corners on sample centres, or 1/256 of a sample off them.
        c = st.integers(-3, 50).map(lambda i: i + 0.5) | st.integers(-3, 50).map(
            lambda i: i + 0.5 + draw(st.sampled_from([-1, 1])) / 256)
        return [(draw(c), draw(c)) for _ in range(3)]
    return [a, draw(point), draw(point)]


@settings(max_examples=300, deadline=None)
@given(triangles(), st.booleans())
def test_coverage_matches_exact_reference(tri, cull):
    assert kernel_cover(tri, W, H, cull) == naive_cover(tri, W, H, cull)


@settings(max_examples=100, deadline=None)
@given(triangles(), st.floats(0.01, 1e4))
def test_coverage_is_invariant_under_scaling_w(tri, scale):
    # Every clip-space coordinate times the same positive w: the same projected triangle.
    assert kernel_cover(tri, W, H, False, (scale,) * 3) == kernel_cover(tri, W, H, False)


def test_direct3d_worked_example_square_split_on_its_diagonal():
    # A 5x5 square whose diagonal runs through five sample centres: 15 + 10 samples.
    square = [(1.0, 1.0), (6.0, 1.0), (6.0, 6.0), (1.0, 6.0)]
    upper = [square[0], square[2], square[1]]        # front faces: counter-clockwise on screen
    lower = [square[0], square[3], square[2]]
    counts = sorted([len(kernel_cover(upper, 8, 8)), len(kernel_cover(lower, 8, 8))])
    assert counts == [10, 15]
    _, frag = raster_many([upper, lower], 8, 8)
    assert frag.sum() == 25 and frag.max() == 1


def test_flat_top_and_bottom_on_a_centre_row():
    # Top edge on row 2's centres: included; bottom edge on row 6's centres: excluded.
    tri = [(1.5, 2.5), (9.5, 2.5), (5.5, 6.5)]
    rows = sorted({y for _, y in kernel_cover(tri, 12, 10, cull=False)})
    assert rows == [2, 3, 4, 5]
    flipped = [(5.5, 2.5), (9.5, 6.5), (1.5, 6.5)]
    rows = sorted({y for _, y in kernel_cover(flipped, 12, 10, cull=False)})
    assert rows == [3, 4, 5]


def test_vertical_edges_on_a_centre_column():
    # Left edge on column 2's centres: included; right edge on column 7's: excluded.
    rect = [(2.5, 0.0), (7.5, 0.0), (7.5, 8.0), (2.5, 8.0)]
    cover = kernel_cover([rect[0], rect[2], rect[1]], 10, 8, cull=False) | kernel_cover(
        [rect[0], rect[3], rect[2]], 10, 8, cull=False)
    assert sorted({x for x, _ in cover}) == [2, 3, 4, 5, 6]


@pytest.mark.parametrize("angle", np.linspace(0.0, 360.0, 73))
def test_shared_edge_exactly_once_in_any_rotation(angle):
    # A square turned about an off-grid centre, split in two: every sample once, none twice.
    cx, cy, r = 20.3, 17.9, 13.7
    corners = [(cx + r * math.cos(math.radians(angle + 90 * k)),
                cy - r * math.sin(math.radians(angle + 90 * k))) for k in range(4)]
    a, b, c, d = corners                  # counter-clockwise on screen: front faces
    tris = [[a, b, c], [a, c, d]]
    _, frag = raster_many(tris, W, H)
    assert frag.max() == 1
    expected = naive_cover(tris[0], W, H) | naive_cover(tris[1], W, H)
    assert int(frag.sum()) == len(expected)


@settings(max_examples=40, deadline=None)
@given(st.tuples(st.floats(-10, 60), st.floats(-10, 50)), st.integers(3, 40),
       st.floats(0, 360))
def test_fan_covers_each_sample_once(centre, spokes, start):
    # A fan of triangles around a random point, reaching far past the screen on every side.
    ring = [(centre[0] + 200 * math.cos(math.radians(start + 360 * k / spokes)),
             centre[1] - 200 * math.sin(math.radians(start + 360 * k / spokes)))
            for k in range(spokes)]
    tris = [[centre, ring[k], ring[(k + 1) % spokes]] for k in range(spokes)]
    _, frag = raster_many(tris, W, H)
    assert frag.min() == 1 and frag.max() == 1


@settings(max_examples=60, deadline=None)
@given(point, point, point)
def test_affine_interpolation_is_the_seeds(a, b, c):
    tri = [a, b, c]
    pts = [naive.snap_corner(k, W, H)[:2] for k in clip_corners(tri, W, H)]
    area2 = naive.edge(*pts[0], *pts[1], *pts[2])
    if abs(area2) < 256 * 256 * 4:        # well-formed triangles only: >= 2 samples of area
        return
    buf, frag = raster_many([tri], W, H, cull=False, perspective=False)
    pts_px = [(x / 256, y / 256) for x, y in pts]
    for y, x in zip(*np.nonzero(frag)):
        s = y * W + x
        for values, got in (((0.0, 1.0, 0.0), buf.b1[s]), ((0.0, 0.0, 1.0), buf.b2[s])):
            want = naive.seed_interpolate(pts_px, values, x + 0.5, y + 0.5)
            assert abs(got - want) < 2e-5, (x, y, got, want)


@settings(max_examples=60, deadline=None)
@given(point, point, point, st.tuples(st.floats(0.1, 50), st.floats(0.1, 50),
                                      st.floats(0.1, 50)))
def test_perspective_correct_interpolation(a, b, c, w):
    tri = [a, b, c]
    pts = [naive.snap_corner(k, W, H)[:2] for k in clip_corners(tri, W, H, w)]
    area2 = naive.edge(*pts[0], *pts[1], *pts[2])
    if abs(area2) < 256 * 256 * 4:
        return
    buf, frag = raster_many([tri], W, H, cull=False, perspective=True, w=[w])
    pts_px = [(x / 256, y / 256) for x, y in pts]
    q = [1 / wk for wk in w]
    for y, x in zip(*np.nonzero(frag)):
        s = y * W + x
        px, py = x + 0.5, y + 0.5
        inv_w = naive.seed_interpolate(pts_px, q, px, py)
        assert abs(buf.depth_q[s] - inv_w) <= 1e-5 * max(q)
        b1 = naive.seed_interpolate(pts_px, (0.0, q[1], 0.0), px, py) / inv_w
        b2 = naive.seed_interpolate(pts_px, (0.0, 0.0, q[2]), px, py) / inv_w
        assert abs(buf.b1[s] - b1) < 1e-4 and abs(buf.b2[s] - b2) < 1e-4


def test_long_span_does_not_drift():
    # One 16384-sample span: the incremental values stay within 1e-5 of the exact ones.
    width, height = 16384, 2
    tri = [(0.0, 0.0), (16384.0, 0.0), (0.0, 1e6)]    # b1 goes 0 -> 1 along the top row
    buf, frag = raster_many([tri], width, height, cull=False, perspective=False)
    row = np.arange(width) + 0.5
    covered = frag[0] > 0
    assert covered.sum() > 16000
    exact_b1 = row / 16384                            # x = 16384 b1 + 0 b2 on any row
    err = np.abs(buf.b1[:width][covered] - exact_b1[covered])
    assert err.max() < 1e-5, err.max()


def test_nearer_wins_and_ties_keep_the_first():
    big = [(-5.0, -5.0), (-5.0, 60.0), (60.0, -5.0)]   # front-facing
    # Same triangle twice at the same depth: the first keeps every sample.
    buf, _ = raster_many([big, big], 16, 16)
    assert set(np.unique(buf.sample_id)) == {0}       # 2 * source 0 + front
    # Nearer (smaller w, larger 1/w) second triangle wins.
    buf, _ = raster_many([big, big], 16, 16, w=[(2.0,) * 3, (1.0,) * 3])
    assert set(np.unique(buf.sample_id)) == {2}
