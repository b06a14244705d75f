"""Issue 3: the hard cases stay numerically stable, each promise proved by its own test.
This file: promise 1, coverage (and overdraw fans through the pipeline), and the helpers
the other test_robustness_*.py files share.

docs/ROBUSTNESS.md lists every promise, the test that proves it (here, in the other
test_robustness_*.py files, test_raster.py or test_clip.py), and the figure measured. The
references are tests/reference/naive.py (exact integer coverage of snapped corners, the
plain-Python clipper) and tests/reference/exact_raster.py (exact rational coverage of the
unsnapped, unclipped triangle, with its snap band).

1. coverage: integer decisions, top-left rule, no gaps or double hits, invariant under vertex
   order, winding and per-vertex positive w; huge triangles through clip + raster.
2. clipping: nothing behind the eye, near/far/guard band exactly as the exact reference says.
3. interpolation: 16384-sample spans within 1e-5, depth ordering at 1e-4 of the depth range.
4. shading: the exact value (or a derived bound) for every hard case, not only a finite one;
   scale 1e-4 / 1e5 gives the same image.
5. determinism: identical pixel bytes for any thread count, across processes.
And: the kernels agree with their own plain-Python execution (NUMBA_DISABLE_JIT=1).
"""
import itertools
import math
import os
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from renderer import pipeline
from renderer.clip import GUARD_BAND_SAMPLES, clip_triangles
from renderer.raster import SUBPIXEL, rasterize
from renderer.scene_file import parse_scene
from tests.reference import exact_raster, naive
from tests.exercised import exercised, mostly_exercised
from tests.test_raster import H, W, clip_corners, kernel_cover, naive_cover, raster_many, triangles

REPO = Path(__file__).resolve().parent.parent
#: Under NUMBA_DISABLE_JIT=1 (test_kernels_agree_with_their_plain_python_execution) the
#: kernels run as plain Python: fewer hypothesis examples there.
NO_JIT = os.environ.get("NUMBA_DISABLE_JIT") == "1"


def examples(n):
    return max(5, n // 20) if NO_JIT else n


# ---------------------------------------------------------------------------------------
# Helpers: clip + raster as the pipeline does, and the references
# ---------------------------------------------------------------------------------------

def clip_and_raster(corners, width, height, cull=False):
    """Clip-space triangles (n, 3, 4) through clip_triangles and rasterize; returns the
    pieces handed to the rasterizer and the fragment count per sample (height, width)."""
    positions = np.asarray(corners, dtype=np.float64).reshape(-1, 4)
    faces = np.arange(len(positions), dtype=np.int32).reshape(-1, 3)
    pieces, bary, source = clip_triangles(positions, faces, width, height)
    buf, _ = rasterize(pieces, bary, source, width, height, cull_backfaces=cull,
                       count_fragments=True)
    return pieces, buf.fragments.reshape(height, width)


def pieces_reference(pieces, width, height):
    """How often naive.covered_samples covers each sample, over every clipped piece."""
    counts = np.zeros((height, width), dtype=np.int64)
    for tri in pieces:
        pts = [naive.snap_corner(c, width, height)[:2] for c in tri]
        for x, y in naive.covered_samples(pts, width, height, cull_backfaces=False):
            counts[y, x] += 1
    return counts


def as_set(frag):
    ys, xs = np.nonzero(frag)
    return set(zip(xs.tolist(), ys.tolist()))


def assert_exact_outside_the_snap_band(corners, frag, width, height):
    """The drawn samples against the exact coverage of the unsnapped triangle (clipped at
    near and far only): equal on every sample outside the snap band. Returns (samples in the
    band, band samples where the two differ)."""
    inside, band = exact_raster.exact_coverage(corners, width, height)
    got = as_set(frag)
    assert not inside - got, f"missed {sorted(inside - got)[:5]}"
    assert not got - inside - band, f"drew {sorted(got - inside - band)[:5]}"
    return len(band), len((got ^ inside) & band)


def raster_xy(corner, width, height):
    x, y, _, w = corner
    return (x / w + 1.0) * 0.5 * width, (1.0 - y / w) * 0.5 * height


# ---------------------------------------------------------------------------------------
# Promise 1: coverage
# ---------------------------------------------------------------------------------------

HW, HH = 32, 24                       # a small screen for the exact (slow) references
#: a point on screen at least one sample inside its border
on_screen = st.tuples(st.floats(1.0, HW - 1.0), st.floats(1.0, HH - 1.0))
#: a sample centre, or 1/256 of a sample off it in x and/or y
on_centre = st.tuples(st.integers(0, HW - 1), st.integers(0, HH - 1), st.sampled_from([-1, 0, 1]),
                      st.sampled_from([-1, 0, 1])).map(
    lambda t: (t[0] + 0.5 + t[2] / 256, t[1] + 0.5 + t[3] / 256))
#: 1e3 to 1e9 samples: how far the far corners are
far = st.floats(3.0, 9.0).map(lambda e: 10.0 ** e)
angle = st.floats(0.0, 2 * math.pi)
#: the angle a triangle's two edges make at a corner, away from 0 and pi
wedge = st.floats(0.2, math.pi - 0.2)


def towards(p, a, r):
    """The point `r` samples from `p` in the direction at angle `a` (raster space)."""
    return (p[0] + r * math.cos(a), p[1] + r * math.sin(a))


@st.composite
def huge_triangles(draw):
    """Raster-space triangles (sample units) reaching 1e3 to 1e9 samples off screen, built
    so that an edge crosses the screen and so cover it partly (checked: >= 80 %):
    - huge: every corner far away, one edge through a point on screen;
    - one on screen: one corner on screen, the edges from it at 0.2 to pi - 0.2 to each other;
    - two on screen: two corners on screen a sample or more apart, the third far away, its
      edge from the first at 0.2 to pi - 0.2 to theirs;
    - on a centre: as one on screen, the corner on a sample centre or 1/256 off it;
    - sliver through the screen: up to 2e9 long, 0.025 to 0.07 wide, across a sample
      centre 0.005 to 0.02 inside its long edge.
    Either winding."""
    kind = draw(st.sampled_from(["huge", "one on screen", "two on screen", "on a centre",
                                 "sliver through the screen"]))
    if kind == "huge":
        p, a = draw(on_screen), draw(angle)
        t = draw(st.floats(-1.0, 1.0)) * draw(far)
        apex = towards(towards(p, a, t), a + draw(st.sampled_from([-1, 1])) * math.pi / 2,
                       draw(far))
        tri = [towards(p, a, -draw(far)), towards(p, a, draw(far)), apex]
    elif kind in ("one on screen", "on a centre"):
        p, a = draw(on_screen if kind == "one on screen" else on_centre), draw(angle)
        tri = [p, towards(p, a, draw(far)), towards(p, a + draw(wedge), draw(far))]
    elif kind == "two on screen":
        p, q = draw(on_screen), draw(on_screen)
        if math.dist(p, q) < 1.0:                  # two corners at least a sample apart
            q = (p[0] + 2.0 if p[0] < HW / 2 else p[0] - 2.0, p[1])
        a = math.atan2(q[1] - p[1], q[0] - p[0])
        tri = [p, q, towards(p, a + draw(wedge), draw(far))]
    else:
        (sx, sy), a = draw(on_centre), draw(angle)
        u, n = (math.cos(a), math.sin(a)), (-math.sin(a), math.cos(a))
        l1, l2 = draw(far), draw(far)
        inside, width = draw(st.floats(0.005, 0.02)), draw(st.floats(0.02, 0.05))
        t = draw(st.floats(-0.5, 0.5)) * min(l1, l2)
        tri = [(sx - l1 * u[0] - inside * n[0], sy - l1 * u[1] - inside * n[1]),
               (sx + l2 * u[0] - inside * n[0], sy + l2 * u[1] - inside * n[1]),
               (sx + t * u[0] + width * n[0], sy + t * u[1] + width * n[1])]
    return tri[::-1] if draw(st.booleans()) else tri


@mostly_exercised()
@settings(max_examples=examples(150), deadline=None)
@given(huge_triangles())
def test_huge_triangles_through_clip_and_raster_match_the_exact_reference(tri):
    corners = clip_corners(tri, HW, HH)                       # w = 1, z = 0
    pieces, frag = clip_and_raster(corners, HW, HH)
    # Exercised: an edge crosses the screen (some samples covered, not all).
    exercised(0 < frag.sum() < HW * HH)
    # The guard band: every corner the rasterizer gets lies within +-2^21 samples (+1 for the
    # float error of the intersection), so its snapped coordinates are within +-(2^29 + 256)
    # and no edge function exceeds 2^62 (test_guard_band_limits_and_int64_headroom).
    for c in pieces.reshape(-1, 4):
        x, y = raster_xy(c, HW, HH)
        assert max(abs(x), abs(y)) <= GUARD_BAND_SAMPLES + 1      # + 1: float error of clipping
    # The rasterizer is exact on the pieces it is given (the integer reference), and the fan
    # of pieces never hits a sample twice.
    assert (frag == pieces_reference(pieces, HW, HH)).all()
    assert frag.max() <= 1
    # Against the unclipped triangle in exact rationals: equal outside the snap band.
    assert_exact_outside_the_snap_band(corners, frag, HW, HH)


@mostly_exercised()
@settings(max_examples=examples(150), deadline=None)
@given(triangles())
def test_vertex_order_and_winding_do_not_change_coverage(tri):
    # All six vertex orders in one pass: a sample is hit by all six or by none (each triangle
    # adds at most one fragment), and the set is the exact reference's.
    want = naive_cover(tri, W, H, cull=False)
    exercised(want)
    _, frag = raster_many([[tri[i] for i in p] for p in itertools.permutations(range(3))],
                          W, H, cull=False)
    assert set(np.unique(frag)) <= {0, 6} and as_set(frag) == want
    # With culling exactly one of the two windings is drawn (none when it has no area).
    buf, frag = raster_many([tri, tri[::-1]], W, H, cull=True)
    assert frag.max() <= 1 and as_set(frag) == want
    assert len(set(np.unique(buf.sample_id)) - {-1}) <= 1


@settings(max_examples=examples(150), deadline=None)
@given(st.floats(0.0, 1.0), st.floats(0.0, 1.0), st.floats(0.0, 360.0), st.floats(1.0, 19.0),
       st.booleans(), st.integers(0, 2), st.integers(0, 2), st.booleans())
def test_shared_edge_once_for_any_offset_rotation_order_and_winding(ox, oy, angle, r, diagonal,
                                                                   rot1, rot2, flip):
    # A square at a random sub-pixel offset and rotation, split on either diagonal, each half
    # starting at any corner, both wound either way: every sample once, none twice.
    cx, cy = 24.0 + ox, 20.0 + oy
    a, b, c, d = [(cx + r * math.cos(math.radians(angle + 90 * k)),
                   cy - r * math.sin(math.radians(angle + 90 * k))) for k in range(4)]
    tris = [[a, b, c], [a, c, d]] if diagonal else [[a, b, d], [b, c, d]]
    tris = [t[k:] + t[:k] for t, k in zip(tris, (rot1, rot2))]
    if flip:
        tris = [t[::-1] for t in tris]
    _, frag = raster_many(tris, W, H, cull=False)
    assert frag.max() <= 1
    halves = [naive_cover(t, W, H, cull=False) for t in tris]
    assert not halves[0] & halves[1]
    assert as_set(frag) == halves[0] | halves[1]


@settings(max_examples=examples(40), deadline=None)
@given(st.integers(0, 2 ** 32 - 1), st.integers(2, 12), st.floats(0.0, 0.2))
def test_jittered_mesh_covers_each_sample_exactly_once(seed, n, jitter):
    # A mesh over more than the screen: a grid whose inner points are jittered (quads stay
    # convex), each quad split on a random diagonal, each triangle in a random vertex order.
    rng = np.random.default_rng(seed)
    xs, ys = np.linspace(-3.0, W + 3.0, n + 1), np.linspace(-3.0, H + 3.0, n + 1)
    grid = np.stack(np.meshgrid(xs, ys), axis=-1)
    cell = np.array([xs[1] - xs[0], ys[1] - ys[0]])
    grid[1:-1, 1:-1] += rng.uniform(-jitter, jitter, grid[1:-1, 1:-1].shape) * cell
    tris = []
    for j in range(n):
        for i in range(n):
            p00, p10, p01, p11 = (tuple(grid[j, i]), tuple(grid[j, i + 1]),
                                  tuple(grid[j + 1, i]), tuple(grid[j + 1, i + 1]))
            halves = ([[p00, p10, p11], [p00, p11, p01]] if rng.random() < 0.5
                      else [[p00, p10, p01], [p10, p11, p01]])
            for t in halves:
                k = int(rng.integers(3))
                t = t[k:] + t[:k]
                tris.append(t if rng.random() < 0.5 else t[::-1])
    _, frag = raster_many(tris, W, H, cull=False)
    assert frag.min() == 1 and frag.max() == 1


def _snap_tie(v):
    """Whether v * 256 is within 1e-6 of a rounding tie (where one ulp may flip the snap)."""
    s = v * SUBPIXEL + 0.5
    return abs(s - round(s)) < 1e-6


@mostly_exercised()
@settings(max_examples=examples(150), deadline=None)
@given(triangles(), st.tuples(*[st.floats(1e-3, 1e6)] * 3), st.integers(-20, 20))
def test_coverage_is_invariant_under_a_positive_w_per_vertex(tri, scales, power):
    # test_raster scales all three corners by one w; here each corner gets its own. Powers of
    # two (exact in floating point) must give identical coverage with no exception; any w
    # too, unless a corner sits within 1e-6 of a rounding tie of the 1/256 grid (where the
    # one-ulp change of x w / w may move the snap). One pass: every sample hit by all or none.
    ws = [(1.0,) * 3, (2.0 ** power,) * 3]
    if not any(_snap_tie(x) or _snap_tie(y) for x, y in tri):
        ws.append(scales)
    _, frag = raster_many([tri] * len(ws), W, H, cull=False, w=ws)
    exercised(frag.any())
    assert set(np.unique(frag)) <= {0, len(ws)}


E = 1 / 256
ON_CENTRE_SHIFTS = [(0, 0), (E, 0), (-E, 0), (0, E), (0, -E), (E, E), (-E, -E), (E, -E), (-E, E)]


@pytest.mark.parametrize("dx, dy", ON_CENTRE_SHIFTS)
def test_corners_on_sample_centres_and_a_step_off(dx, dy):
    # Corners exactly on centres (they are on the edges there: the top-left rule decides),
    # and all moved by 1/256 of a sample, in every vertex order.
    tri = [(2.5 + dx, 2.5 + dy), (12.5 + dx, 4.5 + dy), (6.5 + dx, 11.5 + dy)]
    want = naive_cover(tri, 16, 14, cull=False)
    assert want
    for perm in itertools.permutations(range(3)):
        assert kernel_cover([tri[i] for i in perm], 16, 14, cull=False) == want


@pytest.mark.parametrize("offset, top_row_in", [(0, True), (E, False), (-E, True)])
def test_flat_top_exactly_on_and_a_step_off_a_centre_row(offset, top_row_in):
    y = 2.5 + offset                          # the top edge: on row 2's centres, below, above
    tri = [(1.5, y), (9.5, y), (5.5, 6.5)]
    cover = kernel_cover(tri, 12, 10, cull=False)
    assert cover == naive_cover(tri, 12, 10, cull=False)
    assert (2 in {r for _, r in cover}) == top_row_in


@pytest.mark.parametrize("offset, bottom_row_in", [(0, False), (E, True), (-E, False)])
def test_flat_bottom_exactly_on_and_a_step_off_a_centre_row(offset, bottom_row_in):
    y = 6.5 + offset                          # the bottom edge: on row 6's centres, below, above
    tri = [(5.5, 2.5), (9.5, y), (1.5, y)]
    cover = kernel_cover(tri, 12, 10, cull=False)
    assert cover == naive_cover(tri, 12, 10, cull=False)
    assert (6 in {r for _, r in cover}) == bottom_row_in


@pytest.mark.parametrize("offset, left_in, right_in", [(0, True, False), (E, False, True),
                                                      (-E, True, False)])
def test_vertical_edges_exactly_on_and_a_step_off_a_centre_column(offset, left_in, right_in):
    # Left edge on column 2's centres, right edge on column 7's, both moved by `offset`.
    x0, x1 = 2.5 + offset, 7.5 + offset
    rect = [(x0, 0.0), (x1, 0.0), (x1, 8.0), (x0, 8.0)]
    halves = [[rect[0], rect[2], rect[1]], [rect[0], rect[3], rect[2]]]
    cover = set()
    for t in halves:
        part = kernel_cover(t, 10, 8, cull=False)
        assert part == naive_cover(t, 10, 8, cull=False) and not part & cover
        cover |= part
    columns = {c for c, _ in cover}
    assert (2 in columns) == left_in and (7 in columns) == right_in
    assert {3, 4, 5, 6} <= columns


# ---------------------------------------------------------------------------------------
# Overdraw, in the manner of piglit: fans through the whole pipeline, fragments AOV
# ---------------------------------------------------------------------------------------

FW, FH = 48, 40
TAN = math.tan(math.radians(20.0))          # fov 40: the visible slopes
FAN_SCENE = """
[render]
width = {width}
height = {height}
cull_backfaces = {cull}
[camera]
position = [0.0, 0.0, 0.0]
look_at = [0.0, 0.0, -1.0]
fov = 40.0
near = {near!r}
far = {far!r}
[[lights]]
type = "directional"
direction = [0.0, 0.0, -1.0]
{objects}"""


def mesh_scene(n_objects=1, width=FW, height=FH, cull=True, near=0.1, far=1000.0,
               materials=None):
    objects = "".join(
        '[[objects]]\nprimitive = "plane"\n'
        + (f'material = "{materials[i]}"\n' if materials else "") for i in range(n_objects))
    return FAN_SCENE.format(width=width, height=height, cull=str(cull).lower(), near=near,
                            far=far, objects=objects)


def render_meshes(text, meshes, aovs=("fragments",)):
    """Render `text` with its objects replaced by the (positions, faces) in `meshes`."""
    full = []
    for positions, faces in meshes:
        positions = np.asarray(positions, dtype=np.float64)
        normals = np.tile(np.float32([0.0, 0.0, 1.0]), (len(positions), 1))
        full.append((positions, np.asarray(faces, dtype=np.int32), normals))
    return pipeline.render(parse_scene(text), aovs=aovs, meshes=full)


def fan(centre, e1, e2, through, spokes, radius):
    """A fan of `spokes` triangles around `centre` in the plane spanned by unit e1, e2 (front
    face towards e1 x e2), one spoke passing through the point `through`."""
    centre, e1, e2 = (np.asarray(v, dtype=np.float64) for v in (centre, e1, e2))
    d = np.asarray(through, dtype=np.float64) - centre
    start = math.atan2(d @ e2, d @ e1)
    ring = [centre + radius * (math.cos(a) * e1 + math.sin(a) * e2)
            for a in start + 2 * math.pi * np.arange(spokes) / spokes]
    positions = np.array([centre] + ring)
    faces = [(0, 1 + k, 1 + (k + 1) % spokes) for k in range(spokes)]
    return positions, faces


def visible_point_on_plane(sx, sy, plane):
    """The point the ray (sx, sy, -1) from the eye hits on `plane` ("front": z = -5;
    "tilted": y + z = -5, which passes behind the eye below it)."""
    t = 5.0 if plane == "front" else 5.0 / (1.0 - sy)
    return (t * sx, t * sy, -t)


slope_x = st.floats(-TAN * FW / FH, TAN * FW / FH)
slope_y = st.floats(-TAN, TAN)


@settings(max_examples=examples(40), deadline=None)
@given(slope_x, slope_y, slope_x, slope_y, st.integers(3, 40), st.sampled_from(["front", "tilted"]))
def test_fan_around_a_random_point_gives_one_fragment_per_pixel(cx, cy, tx, ty, spokes, plane):
    centre = visible_point_on_plane(cx, cy, plane)
    e2 = (0.0, 1.0, 0.0) if plane == "front" else (0.0, 1 / math.sqrt(2), -1 / math.sqrt(2))
    mesh = fan(centre, (1.0, 0.0, 0.0), e2, visible_point_on_plane(tx, ty, plane), spokes, 100.0)
    frag = render_meshes(mesh_scene(), [mesh]).aovs["fragments"][..., 0]
    assert frag.min() == 1 and frag.max() == 1


@st.composite
def off_screen_fans(draw):
    kind = draw(st.sampled_from(["guard band", "near plane", "near plane and guard band"]))
    spokes = draw(st.integers(3, 40))
    if kind == "guard band":
        # In the plane z = -5 facing the eye, centred 1e4 to 1e9 away (off screen by up to
        # ~1e10 samples): every triangle crossing the screen is clipped to the guard band.
        r = 10 ** draw(st.floats(4.0, 9.0))
        a = draw(st.floats(0.0, 2 * math.pi))
        centre, e2, plane = (r * math.cos(a), r * math.sin(a), -5.0), (0.0, 1.0, 0.0), "front"
    else:
        # In the plane y + z = -5 (front towards the eye), centred behind the eye, so that
        # every triangle reaching the screen crosses the near plane.
        big = 1e6 if kind == "near plane and guard band" else 10.0
        u = draw(st.floats(-big, big))
        v = draw(st.floats(0.05, big))
        centre, e2, plane = (u, -5.0 - v, v), (0.0, 1 / math.sqrt(2), -1 / math.sqrt(2)), "tilted"
    through = visible_point_on_plane(draw(slope_x), draw(slope_y), plane)
    radius = 4.0 * (float(np.linalg.norm(centre)) + 50.0)
    return kind, fan(centre, (1.0, 0.0, 0.0), e2, through, spokes, radius)


@settings(max_examples=examples(60), deadline=None)
@given(off_screen_fans())
def test_fan_centred_off_screen_is_clipped_and_gives_one_fragment_per_pixel(case):
    kind, mesh = case
    res = render_meshes(mesh_scene(), [mesh])
    frag = res.aovs["fragments"][..., 0]
    assert frag.min() == 1 and frag.max() == 1, kind
    assert res.stats["triangles"] > 0
