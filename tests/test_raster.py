"""The rasterizer against its twin in tests/reference/naive.py: exact coverage, the top-left rule, no
cracks and no double hits, and the seed's interpolation along edges and spans."""
import math

import numpy as np
import pytest
from hypothesis import assume, given, settings, strategies as st

from renderer.raster import rasterize
from tests.reference import naive
from tests.exercised import exercised, mostly_exercised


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
#: a sample centre of the W x H screen, where a triangle is built around
sample_centre = st.tuples(st.integers(0, W - 1), st.integers(0, H - 1)).map(
    lambda t: (t[0] + 0.5, t[1] + 0.5))
on_screen = st.tuples(st.floats(0.5, W - 0.5), st.floats(0.5, H - 0.5))
direction = st.sampled_from([0.0, math.pi / 4, math.pi / 2]) | st.floats(0.0, 2 * math.pi)


def log_uniform(low, high):
    return st.floats(math.log(low), math.log(high)).map(math.exp)


@st.composite
def around(draw, centre, radius):
    """Three corners at `radius`-drawn distances around `centre` (raster space, y down), at
    angles 2 pi / 3 +- 0.5 apart: every gap below pi, so `centre` is strictly inside."""
    start = draw(st.floats(0.0, 2 * math.pi))
    corners = []
    for k in range(3):
        a = start + 2 * math.pi * k / 3 + draw(st.floats(-0.25, 0.25))
        r = draw(radius)
        corners.append((centre[0] + r * math.cos(a), centre[1] - r * math.sin(a)))
    return corners


#: which kinds `triangles` draws, by weight. Each covers a sample by construction (but for
#: the 1/256 snap: 3 misses in 6000 draws); zero-area triangles, which cover nothing, have a
#: test of their own (test_zero_area_triangles_cover_nothing)
KINDS = ["any"] * 2 + ["tiny", "sliver", "on-grid"]


@st.composite
def triangles(draw, kinds=KINDS):
    """Raster-space triangles (sample units, y down) on and around the W x H screen:
    - any: around a point on screen, corners 1 to 80 samples from it (many reach off
      screen; with uneven distances, long and thin);
    - tiny: around a sample centre, corners 0.02 to 0.6 sample from it;
    - sliver: 0.03 to 0.3 sample wide and up to 120 long, across a sample centre 0.004 to
      0.02 sample inside its long edge;
    - on-grid: corners on sample centres 1.5 to 12 samples around one, each coordinate
      maybe 1/256 of a sample off.
    Either winding."""
    kind = draw(st.sampled_from(kinds))
    if kind == "any":
        tri = draw(around(draw(on_screen), log_uniform(1.0, 80.0)))
    elif kind == "tiny":
        tri = draw(around(draw(sample_centre), log_uniform(0.02, 0.6)))
    elif kind == "sliver":
        (sx, sy), phi = draw(sample_centre), draw(direction)
        u, n = (math.cos(phi), -math.sin(phi)), (math.sin(phi), math.cos(phi))
        l1, l2 = draw(log_uniform(0.5, 60.0)), draw(log_uniform(0.5, 60.0))
        inside, width = draw(st.floats(0.004, 0.02)), draw(st.floats(0.03, 0.3))
        t = draw(st.floats(-0.5, 0.5)) * min(l1, l2)
        tri = [(sx - l1 * u[0] - inside * n[0], sy - l1 * u[1] - inside * n[1]),
               (sx + l2 * u[0] - inside * n[0], sy + l2 * u[1] - inside * n[1]),
               (sx + t * u[0] + width * n[0], sy + t * u[1] + width * n[1])]
    elif kind == "on-grid":
        # Around a sample centre, each corner moved to the nearest centre, then maybe 1/256
        # of a sample off it in x and y.
        off = st.sampled_from([0, 0, -1, 1]).map(lambda k: k / 256)
        tri = [(math.floor(x) + 0.5 + draw(off), math.floor(y) + 0.5 + draw(off))
               for x, y in draw(around(draw(sample_centre), log_uniform(1.5, 12.0)))]
    else:
        raise ValueError(f"unknown kind {kind!r}")
    return tri[::-1] if draw(st.booleans()) else tri


@mostly_exercised()
@pytest.mark.slow
@settings(max_examples=300, deadline=None)
@given(triangles(), st.booleans())
def test_coverage_matches_exact_reference(tri, cull):
    # Exercised: the triangle covers a sample when drawn two-sided (culled or not here).
    two_sided = naive_cover(tri, W, H, cull=False)
    exercised(two_sided)
    assert kernel_cover(tri, W, H, cull) == (naive_cover(tri, W, H) if cull else two_sided)


@mostly_exercised()
@settings(max_examples=100, deadline=None)
@given(triangles(), st.floats(0.01, 1e4))
def test_coverage_is_invariant_under_scaling_w(tri, scale):
    # Every clip-space coordinate times the same positive w: the same projected triangle.
    unscaled = kernel_cover(tri, W, H, False)
    exercised(unscaled)
    assert kernel_cover(tri, W, H, False, (scale,) * 3) == unscaled


@st.composite
def zero_area_triangles(draw):
    """Triangles of zero area on the 1/256 grid (so snapping keeps them so): corners
    s + t v for a sample centre s, a step v != 0 of whole 1/16 samples and whole t, the first
    t < 0 and the second >= 0, so the segment runs through s; two corners may coincide."""
    s, step = draw(sample_centre), st.integers(-16, 16)
    i, j = draw(step), draw(step)
    v = (i / 16, j / 16) if (i, j) != (0, 0) else (1 / 16, 0.0)
    ts = [draw(st.integers(-40, -1)), draw(st.integers(0, 40)), draw(st.integers(-40, 40))]
    tri = [(s[0] + t * v[0], s[1] + t * v[1]) for t in draw(st.permutations(ts))]
    return s, v, tri


@mostly_exercised()
@settings(max_examples=100, deadline=None)
@given(zero_area_triangles(), st.booleans())
def test_zero_area_triangles_cover_nothing(case, cull):
    # Every sample centre on the segment has all three edge functions 0: the top-left rule
    # (or a check for zero area) must keep it out. Exercised: the segment is not a point.
    centre, step, tri = case
    exercised(len(set(tri)) > 1)
    assert naive_cover(tri, W, H, cull) == set()
    assert kernel_cover(tri, W, H, cull) == set()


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


#: triangles of at least ~5 samples around a point on screen (corners 2 to 80 samples from
#: it): well conditioned for the interpolation bounds, and covering samples
well_formed = on_screen.flatmap(lambda centre: around(centre, log_uniform(2.0, 80.0)))
MIN_AREA2 = 256 * 256 * 4                 # twice the area of 2 samples, on the 1/256 grid


@mostly_exercised()
@settings(max_examples=60, deadline=None)
@given(well_formed)
def test_affine_interpolation_is_the_seeds(tri):
    pts = [naive.snap_corner(k, W, H)[:2] for k in clip_corners(tri, W, H)]
    assume(abs(naive.edge(*pts[0], *pts[1], *pts[2])) >= MIN_AREA2)      # never fails
    buf, frag = raster_many([tri], W, H, cull=False, perspective=False)
    exercised(frag.any())
    pts_px = [(x / 256, y / 256) for x, y in pts]
    for y, x in zip(*np.nonzero(frag)):
        s = y * W + x
        for values, got in (((0.0, 1.0, 0.0), buf.b1[s]), ((0.0, 0.0, 1.0), buf.b2[s])):
            want = naive.seed_interpolate(pts_px, values, x + 0.5, y + 0.5)
            assert abs(got - want) < 2e-5, (x, y, got, want)


@mostly_exercised()
@settings(max_examples=60, deadline=None)
@given(well_formed, st.tuples(st.floats(0.1, 50), st.floats(0.1, 50), st.floats(0.1, 50)))
def test_perspective_correct_interpolation(tri, w):
    pts = [naive.snap_corner(k, W, H)[:2] for k in clip_corners(tri, W, H, w)]
    assume(abs(naive.edge(*pts[0], *pts[1], *pts[2])) >= MIN_AREA2)      # never fails
    buf, frag = raster_many([tri], W, H, cull=False, perspective=True, w=[w])
    exercised(frag.any())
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
