"""Issue 3: the hard cases stay numerically stable, each promise proved by its own test.

docs/ROBUSTNESS.md lists every promise, the test here (or in test_raster.py / test_clip.py)
that proves it, and the figure measured. The references are tests/reference/naive.py (exact integer
coverage of snapped corners, the plain-Python clipper) and tests/reference/exact_raster.py (exact
rational coverage of the unsnapped, unclipped triangle, with its snap band).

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
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from renderer import pipeline
from renderer.clip import GUARD_BAND_SAMPLES, clip_triangles
from renderer.raster import SUBPIXEL, rasterize
from renderer.scene_file import parse_scene
from renderer.selftest import SCALE_BOUND, scaled_scene   # the selftest's own scene and bound
from renderer.transform import clip_from_camera
from tests.reference import exact_raster, naive
from tests.exercised import exercised, mostly_exercised
from tests.test_clip import outside_a_plane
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


# ---------------------------------------------------------------------------------------
# Promise 2: clipping
# ---------------------------------------------------------------------------------------

CAMERA_CLIP = clip_from_camera(60.0, HW / HH, 0.5, 40.0)      # near 0.5, far 40


TAN_Y = math.tan(math.radians(30.0))                          # CAMERA_CLIP's fov 60


def camera_point(ndc, depth):
    """The camera-space point at `depth` along the view ray through `ndc` (a negative depth
    is behind the eye, on the ray's continuation: it projects to the same `ndc`)."""
    return (ndc[0] * depth * TAN_Y * HW / HH, ndc[1] * depth * TAN_Y, -depth)


@st.composite
def crossing_triangles(draw):
    """Clip-space triangles built so that clipping has work and something is left (checked:
    >= 80 % are cut and still cover a sample): one corner in view, at NDC within +-0.9 and
    a depth in [0.6, 39]; the two edges from it at 0.2 to pi - 0.2 to each other on screen,
    their other corners on the view rays through points 0.3 to 2 (in NDC) along them:
    either one more corner in view and one outside, or two outside. Outside is,
    up to 10^e camera-space units away (e from 0 to 9): behind the near plane (at a depth
    of 0.2 to 0.49, or 0.5 or more behind the eye), past the far plane, or beyond the
    guard band (NDC 3e5 to 3e9 away at a depth in view). Any vertex order."""
    reach = 10.0 ** draw(st.floats(0.0, 9.0))
    view = (draw(st.floats(-0.9, 0.9)), draw(st.floats(-0.9, 0.9)))
    first = draw(st.floats(0.0, 2 * math.pi))
    directions = [first, first + draw(st.sampled_from([-1, 1])) * draw(wedge)]
    in_depth = st.floats(0.6, 39.0)

    def corner(a, where):
        if where == "beyond the guard band":
            r, depth = 10.0 ** draw(st.floats(5.5, 9.5)), draw(in_depth)
        else:
            r = draw(st.floats(0.3, 2.0))
            depth = draw({"in view": in_depth,
                          "behind the near plane": st.floats(0.2, 0.49)
                          | st.floats(0.5, 0.5 + reach).map(lambda d: -d),
                          "past the far plane": st.floats(40.01, 40.0 + reach)}[where])
        return camera_point((view[0] + r * math.cos(a), view[1] + r * math.sin(a)), depth)

    outside = st.sampled_from(["behind the near plane", "past the far plane",
                               "beyond the guard band"])
    wheres = [draw(outside), draw(st.sampled_from(["in view"]) | outside)]
    pts = [camera_point(view, draw(in_depth))] + [corner(a, w) for a, w in
                                                  zip(directions, wheres)]
    order = draw(st.permutations(range(3)))
    return [tuple(CAMERA_CLIP @ (*pts[i], 1.0)) for i in order]


@mostly_exercised()
@settings(max_examples=examples(200), deadline=None)
@given(crossing_triangles())
def test_near_far_and_guard_band_clipping_match_the_exact_reference(corners):
    pieces, frag = clip_and_raster([corners], HW, HH)
    # Exercised: clipping had something to cut, and what is left covers a sample.
    exercised(frag.any() and outside_a_plane(corners, HW, HH))
    assert (pieces[..., 3] > 0).all()
    assert (frag == pieces_reference(pieces, HW, HH)).all()
    assert frag.max() <= 1
    assert_exact_outside_the_snap_band(corners, frag, HW, HH)


def test_near_plane_clipping_stays_exact_for_corners_1e15_away():
    # One corner in view, two up to 1e15 - 1e16 camera-space units away (near = 0.5):
    # measured today, 125 of 300 such triangles have samples wrong outside the snap band
    # (none up to 1e12, 1 of 300 at 1e13).
    rng = np.random.default_rng(5)
    wrong = 0
    for _ in range(40):
        m = 10 ** rng.uniform(15, 16)
        pts = [(rng.uniform(-3, 3), rng.uniform(-3, 3), rng.uniform(-30, -1))]
        pts += [tuple(rng.uniform(-m, m, 3)) for _ in range(2)]
        corners = [tuple(CAMERA_CLIP @ (*p, 1.0)) for p in pts]
        _, frag = clip_and_raster([corners], HW, HH)
        try:
            assert_exact_outside_the_snap_band(corners, frag, HW, HH)
        except AssertionError:
            wrong += 1
    assert wrong == 0, f"{wrong} of 40 triangles drawn off the exact reference"


behind_w = st.floats(-1e6, -1e-9)


@settings(max_examples=examples(100), deadline=None)
@given(st.lists(st.tuples(st.floats(-1.0, 1.0), st.floats(-1.0, 1.0), st.floats(-1.0, 1.0),
                          behind_w), min_size=3, max_size=3))
def test_nothing_behind_the_eye_is_drawn(ndc_and_w):
    # Corners behind the eye (w < 0) whose x/w, y/w, z/w land on the screen: a renderer that
    # divides before clipping would draw them; nothing may be drawn.
    corners = [(x * w, y * w, z * w, w) for x, y, z, w in ndc_and_w]
    pieces, frag = clip_and_raster([corners], HW, HH)
    assert len(pieces) == 0 and frag.sum() == 0


def test_nothing_behind_the_eye_is_drawn_through_the_pipeline():
    # A fan behind the camera (plane z = +5), seen from either side, and one straddling the
    # eye's plane z = 0 far out to the sides: no fragment lands on the screen from behind.
    behind = fan((0.3, -0.2, 5.0), (1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (1.0, 1.0, 5.0), 9, 1e4)
    turned = (behind[0], [f[::-1] for f in behind[1]])
    frag = render_meshes(mesh_scene(2, cull=False), [behind, turned]).aovs["fragments"]
    assert frag.sum() == 0
    straddle = ([(-1e5, 1.0, -1e5), (1e5, 1.0, -1e5), (0.0, 1.0, 1e5)], [(0, 1, 2)])
    res = render_meshes(mesh_scene(1, cull=False), [straddle])
    frag = res.aovs["fragments"][..., 0]
    # The plane y = 1 is seen from below: only rows above the horizon (the top half).
    assert frag.max() == 1 and frag[FH // 2 + 1:].sum() == 0 and frag[:FH // 2 - 1].min() == 1


def test_guard_band_limits_and_int64_headroom():
    # The rasterizer's largest edge-function term: |dx (Y - ay)| + |dy ax| with coordinates
    # within +-2^21 samples (+-2^29 on the 1/256 grid) and a sample centre on screen.
    coord = int(GUARD_BAND_SAMPLES) * SUBPIXEL + SUBPIXEL           # one sample of slack
    span = 2 * coord
    worst = span * span + span * coord
    assert worst < 2 ** 62 < 2 ** 63 - 1
    assert GUARD_BAND_SAMPLES == 2.0 ** 21
    # A triangle reaching 1e12 samples off screen still fans into guard-band pieces.
    corners = clip_corners([(-1e12, -1e12), (1e12, 5.0), (10.0, 1e12)], HW, HH)
    pieces, frag = clip_and_raster(corners, HW, HH)
    assert len(pieces) >= 1 and frag.min() == 1 and frag.max() == 1
    xy = np.array([raster_xy(c, HW, HH) for c in pieces.reshape(-1, 4)])
    assert np.abs(xy).max() <= GUARD_BAND_SAMPLES + 1     # the one sample of slack above


# ---------------------------------------------------------------------------------------
# Promise 3: interpolation
# ---------------------------------------------------------------------------------------

SPAN_BOUND = 1e-5


def test_perspective_correct_span_of_16384_samples_does_not_drift():
    # One 16384-sample row whose w runs from 1 to 100: 1/w and the perspective-correct
    # barycentrics, advanced incrementally in float32, against the exact values.
    width, height = 16384, 2
    tri = [(0.0, 0.0), (16384.0, 0.0), (0.0, 1e6)]
    buf, frag = raster_many([tri], width, height, cull=False, perspective=True,
                            w=[(1.0, 100.0, 1.0)])
    covered = frag[0] > 0
    assert covered.sum() > 16000
    px = np.arange(width) + 0.5
    b1_screen, b2_screen = px / 16384.0, 0.5 / 1e6          # affine barycentrics on row 0
    q_exact = (1 - b1_screen - b2_screen) + b1_screen / 100.0 + b2_screen
    b1_exact = (b1_screen / 100.0) / q_exact
    q_err = np.abs(buf.depth_q[:width] - q_exact)[covered] / q_exact[covered]
    b1_err = np.abs(buf.b1[:width] - b1_exact)[covered]
    assert q_err.max() < SPAN_BOUND, q_err.max()
    assert b1_err.max() < SPAN_BOUND, b1_err.max()


@pytest.mark.parametrize("along", ["row", "column"])
def test_affine_16384_sample_span_and_column_do_not_drift(along):
    # test_raster's drift test steps by 1/16384, which float32 adds exactly; here the step is
    # 1/16383.30078125 (the corner snapped to 1/256), rounded at every sample. Along a row the
    # value is advanced incrementally; down a column every row starts from the plane equation.
    n, length = 16384, 16383.3
    snapped = math.floor(length * SUBPIXEL + 0.5) / SUBPIXEL
    if along == "row":
        tri, width, height = [(0.0, 0.0), (length, 0.0), (0.0, 1e6)], n, 2
    else:
        tri, width, height = [(0.0, 0.0), (0.0, length), (1e6, 0.0)], 2, n
    buf, frag = raster_many([tri], width, height, cull=False, perspective=False)
    got, covered = (buf.b1[:n], frag[0] > 0) if along == "row" else (buf.b1[::2], frag[:, 0] > 0)
    assert covered.sum() >= n - 1
    err = np.abs(got - (np.arange(n) + 0.5) / snapped)[covered]
    assert err.max() < SPAN_BOUND, err.max()


COLOURS = """
[materials.red]
color = [1.0, 0.0, 0.0]
diffuse = 1.0
[materials.green]
color = [0.0, 1.0, 0.0]
diffuse = 1.0
"""


def depth_plane(d0, tilt, reach=0.6, n=6):
    """The plane depth = d0 + tilt * y (y up in camera space) as a grid of triangles over the
    view slopes |x/depth|, |y/depth| <= reach, wound towards the eye."""
    positions, faces = [], []
    for j in range(n + 1):
        for i in range(n + 1):
            sx, sy = -reach + 2 * reach * i / n, -reach + 2 * reach * j / n
            d = d0 / (1.0 - tilt * sy)
            positions.append((sx * d, sy * d, -d))
    for j in range(n):
        for i in range(n):
            a = j * (n + 1) + i
            faces += [(a, a + 1, a + n + 2), (a, a + n + 2, a + n + 1)]
    return positions, faces


@pytest.mark.parametrize("near, far", [(0.1, 1000.0), (1e-3, 1e6), (1.0, 2.0)])
@pytest.mark.parametrize("where", [0.0, 0.5, 0.9999])
@pytest.mark.parametrize("tilt", [0.0, 1.0])
def test_surfaces_1e4_of_the_depth_range_apart_keep_their_order(near, far, where, tilt):
    # Two planes at least delta = 1e-4 (far - near) apart along every view ray, anywhere in
    # [near, far]; drawn in both orders, the nearer one (red) wins wherever both are drawn.
    delta = 1e-4 * (far - near)
    shift = delta * (1.0 + tilt * 0.6)          # the depth gap on a ray is shift / (1 - tilt sy)
    d0 = min(max(near + where * (far - near), near * 1.001), far - 2 * shift)
    nearer, farther = depth_plane(d0, tilt), depth_plane(d0 + shift, tilt)
    for order in ((nearer, farther, "red", "green"), (farther, nearer, "green", "red")):
        text = mesh_scene(2, cull=False, near=near, far=far, materials=order[2:]) + COLOURS
        res = render_meshes(text, order[:2])
        both = res.aovs["fragments"][..., 0] == 2
        assert both.sum() > FW * FH // 8
        # red (k_d = 1, colour (1, 0, 0), normal +z, L = +z): exactly 1; green 0.
        assert (np.abs(res.rgba[..., 0][both] - 1.0) <= 1e-6).all()
        assert (res.rgba[..., 1:3][both] == 0).all()


# ---------------------------------------------------------------------------------------
# Promise 4: shading
# ---------------------------------------------------------------------------------------

HARD_OBJ = """\
# a good triangle, and the same triangle reversed: faces that cancel
v 0 0 0
v 1 0 0
v 0 1 0
f 1 2 3
f 1 3 2
# zero area: collinear corners, and a repeated corner
v 2 0 0
v 3 0 0
v 4 0 0
f 4 5 6
f 1 1 2
# a sliver, 1e-9 thick
v -1 -1 0
v 1 -1 1e-9
v 3 -1.000000001 0
f 7 8 9
# duplicated vertices at the positions of 1, 2, 3
v 0 0 0
v 1 0 0
v 0 1 0
f 10 11 12
# a fold of 179.99 degrees: normals that almost cancel
v 0 2 0
v 1 2 0
v 0.5 2.5 0
v 0.5 2.5 -0.0001
f 13 14 15
f 14 13 16
"""

HARD_SCENE = """
[render]
width = 24
height = 20
samples = {samples}
shading = "{shading}"
cull_backfaces = {cull}
[camera]
position = [0.5, 0.5, 3.0]
look_at = [0.5, 0.5, 0.0]
near = 0.01
[ambient]
intensity = 0.1
[materials.m]
specular = 1.0
shininess = {shininess}
highlight = "{highlight}"
# a point light exactly at vertex 1 (distance 0), a spot exactly at vertex 2 with a 1e6
# exponent, a light behind the surface (N.L < 0) and one grazing it (R.V < 0 at the eye)
[[lights]]
type = "point"
position = [0.0, 0.0, 0.0]
attenuation = {attenuation}
[[lights]]
type = "spot"
position = [1.0, 0.0, 0.0]
direction = [0.0, 0.0, -1.0]
attenuation = {attenuation}
exponent = 1e6
[[lights]]
type = "directional"
direction = [0.0, 0.0, 1.0]
[[lights]]
type = "point"
position = [0.5, 0.5, -5.0]
[[lights]]
type = "point"
position = [-30.0, 0.5, 0.001]
[[objects]]
mesh = "hard.obj"
material = "m"
normals = "{normals}"
crease_angle = 180.0
"""


def assert_finite(res):
    assert np.isfinite(res.rgba).all()
    for name, aov in res.aovs.items():
        assert np.isfinite(aov).all(), name
    covered = res.rgba[..., 3] > 0
    if "normal" in res.aovs and covered.any():
        lengths = np.linalg.norm(res.aovs["normal"][covered], axis=1)
        assert np.abs(lengths - 1).max() < 1e-5           # renormalized, never zero


# What the hard scene must show, derived from its text. The camera at E = (0.5, 0.5, 3) looks
# straight down -z (fov 45, 24 x 20): the plane z = 0 is parallel to the image, every point
# of it at depth 3, and a sample at raster (sx, sy) (pixel units) sees
#     x = 0.5 + 3 tan(22.5) (2 sx / 24 - 1) 1.2,   y = 0.5 + 3 tan(22.5) (1 - 2 sy / 20).
# Only the triangle O = (0,0,0), X = (1,0,0), Y = (0,1,0) is in view (the sliver, the fold
# and the zero-area faces lie outside it or cover nothing), three times: faces 1 2 3 and
# 10 11 12 (front) and 1 3 2 (back). So at a pixel centre inside it: 2 fragments culled, 3
# two-sided; depth 3; normal +z (the front copy, drawn first, keeps the tie; the back one
# flipped is +z too).
# Its colour at a point P = (x, y, 0), N = +z, k_a = 1, Ia = 0.1, colour 0.8, k_d = 0.8,
# k_s = 1: lights 1 to 4 give nothing anywhere but at a vertex: the point light at O and the
# spot at X lie in the plane (N.L = 0, the spot's cosine 0 < cos 30), the directional light
# and the point at z = -5 are behind it (N.L < 0). Light 5, at Q = (-30, 0.5, 0.001), grazes
# it: N.L = 0.001 / |Q - P| ~ 3.3e-5, and R.V <= 0.17, N.H <= 0.71 (so ^1e4 and ^1e6 are 0)
# while ^0 = 1. So C(P) = 0.08 + 0.64 (0.001 / |Q - P|) + [n = 0].
# At the vertices the lights at distance 0 are head-on (L = N, R = N, the spot's cosine 1):
#     C(O) = C(O) + A (0.64 + s(O)),  C(X) = C(X) + A (0.64 + s(X)),  C(Y) as it is,
# s = (N.V)^n or (N.H)^n (V towards the eye), A = 1/c: 1 for attenuation [1, 0, 0], and for
# [0, 0, 1] the formula's 1 / 0 (the kernel's finite stand-in is 1 / 1e-30).
# flat: C(centroid); phong: C at each sample; gouraud: the vertex colours weighted by the
# barycentrics of P, which on this triangle are (1 - x - y, x, y) (perspective-correct =
# affine here: the depth is constant).
HARD_EYE = np.array([0.5, 0.5, 3.0])
HARD_Q = np.array([-30.0, 0.5, 0.001])
HARD_TAN = math.tan(math.radians(22.5))
#: px from an edge of the triangle, in the image, below which a pixel is not checked
HARD_MARGIN = 0.01


def hard_plane_point(sx, sy):
    """Where the ray through raster (sx, sy) (pixel units, 24 x 20) meets z = 0."""
    return (0.5 + 3 * HARD_TAN * (2 * sx / 24 - 1) * 1.2, 0.5 + 3 * HARD_TAN * (1 - 2 * sy / 20))


def hard_colour(x, y, shininess):
    """C(P) of the comment above, away from the vertices."""
    d = np.sqrt((HARD_Q[0] - x) ** 2 + (HARD_Q[1] - y) ** 2 + HARD_Q[2] ** 2)
    return 0.08 + 0.64 * HARD_Q[2] / d + (1.0 if shininess == 0 else 0.0)


def hard_vertex_colours(shininess, highlight, a):
    """C(O), C(X), C(Y) for Gouraud, with A = a for the two lights at distance 0."""
    out = []
    for p, at_light in (((0.0, 0.0), True), ((1.0, 0.0), True), ((0.0, 1.0), False)):
        c = hard_colour(*p, shininess)
        if at_light:
            v = HARD_EYE - (*p, 0.0)
            v /= np.linalg.norm(v)
            cos = v[2] if highlight == "phong" else (v + (0, 0, 1))[2] / np.linalg.norm(
                v + (0, 0, 1))
            c += a * (0.64 + cos ** shininess)
        out.append(c)
    return out


def hard_expectations(samples, shading, highlight, shininess, a):
    """Per pixel (20, 24): whether every sample lies inside the triangle (farther than
    HARD_MARGIN px from its edges), outside it, and the expected colour and its tolerance
    (float32 plus, for Gouraud, what snapping the corners by 1/512 sample may move it)."""
    k = math.isqrt(samples)
    offsets = (np.arange(k) + 0.5) / k
    sy, sx = np.mgrid[0:20, 0:24]
    inside = np.ones((20, 24), dtype=bool)
    outside = np.ones((20, 24), dtype=bool)
    colour = np.zeros((20, 24))
    # Pixels per world unit, and the edges' distances in pixels.
    per_x, per_y = 24 / (2 * 3 * HARD_TAN * 1.2), 20 / (2 * 3 * HARD_TAN)
    c_o, c_x, c_y = hard_vertex_colours(shininess, highlight, a)
    for oy in offsets:
        for ox in offsets:
            x, y = hard_plane_point(sx + ox, sy + oy)
            dist = np.minimum.reduce([x * per_x, y * per_y,
                                      (1 - x - y) / math.hypot(1 / per_x, 1 / per_y)])
            inside &= dist > HARD_MARGIN
            outside &= dist < -HARD_MARGIN
            if shading == "flat":
                colour += hard_colour(1 / 3, 1 / 3, shininess)
            elif shading == "phong":
                colour += hard_colour(x, y, shininess)
            else:
                colour += (1 - x - y) * c_o + x * c_x + y * c_y
    colour /= samples
    tolerance = 2e-6 * np.abs(colour)
    if shading == "gouraud":
        slope = abs(c_x - c_o) / per_x + abs(c_y - c_o) / per_y     # per pixel, screen-affine
        tolerance += 2 * slope / (512 * k)
    return inside, outside, colour, tolerance


@pytest.mark.parametrize("shading", ["flat", "gouraud", "phong"])
@pytest.mark.parametrize("highlight", ["phong", "blinn"])
def test_shading_of_the_hard_cases_stays_finite(tmp_path, shading, highlight):
    (tmp_path / "hard.obj").write_text(HARD_OBJ)
    meshes = {}
    runs = itertools.product(["0.0", "1e4", "1e6"], ["[1.0, 0.0, 0.0]", "[0.0, 0.0, 1.0]"],
                             [("true", 1, "smooth"), ("false", 4, "faceted")])
    for shininess, attenuation, (cull, samples, normals) in runs:
        text = HARD_SCENE.format(samples=samples, shading=shading, cull=cull,
                                 shininess=shininess, highlight=highlight,
                                 attenuation=attenuation, normals=normals)
        scene = parse_scene(text, tmp_path / "hard.toml")
        if normals not in meshes:
            meshes[normals] = pipeline.load_meshes(scene)
        res = pipeline.render(scene, aovs=("depth", "normal", "fragments"),
                              meshes=meshes[normals])
        assert res.stats["pixels_shaded"] > 0
        assert_finite(res)
        # Coverage, fragments, depth and normal, exactly as the comment above derives them.
        inside, outside, colour, tolerance = hard_expectations(
            samples, shading, highlight, float(shininess), 1.0)
        frag = res.aovs["fragments"][..., 0]
        assert inside.sum() >= 20
        assert (frag[inside] == (2 if cull == "true" else 3)).all() and (frag[outside] == 0).all()
        alpha = res.rgba[..., 3]
        assert (alpha[inside] == 1).all() and (alpha[outside] == 0).all()
        assert np.abs(res.aovs["depth"][..., 0][inside] - 3.0).max() < 3e-6
        assert (res.aovs["normal"][inside] == (0.0, 0.0, 1.0)).all()
        # The colour: exact but where a light at distance 0 makes A = 1 / 0 (Gouraud with
        # attenuation [0, 0, 1]): there it is finite, and huge where those vertices weigh in.
        rgb = res.rgba[..., :3][inside]
        if shading == "gouraud" and attenuation == "[0.0, 0.0, 1.0]":
            assert (rgb > 1e20).all()
            continue
        err = np.abs(rgb - colour[inside][:, None])
        assert (err <= tolerance[inside][:, None]).all(), (err.max(), shading, shininess)


def _quad_view(margin=0.01):
    """For the 4 x 4 quad at z = -5 seen by mesh_scene's camera (the origin, looking down
    -z, fov 40, 48 x 40): the world (x, y) at each pixel centre, which pixels lie inside it
    and outside it (farther than `margin` px from its edges), and px per world unit."""
    sy, sx = np.mgrid[0:FH, 0:FW] + 0.5
    x = 5 * TAN * (2 * sx / FW - 1) * FW / FH
    y = 5 * TAN * (1 - 2 * sy / FH)
    per_x, per_y = FW / (2 * 5 * TAN * FW / FH), FH / (2 * 5 * TAN)
    edge = np.minimum((2 - np.abs(x)) * per_x, (2 - np.abs(y)) * per_y)
    return x, y, edge > margin, edge < -margin, (per_x, per_y)


@pytest.mark.parametrize("shading", ["flat", "gouraud", "phong"])
def test_zero_and_cancelling_vertex_normals_stay_finite(shading):
    # Normals handed to the kernels as they are: zero, non-finite, and opposite at the ends of
    # an edge (so the interpolated normal passes through zero). The light shines along -z
    # (L = +z), the material is k_d = 0.8, colour 0.8, nothing else: a normal n gives
    # 0.64 max(n_z, 0). pack.py makes a NaN normal a zero one. Then, exactly:
    # - flat: the face normal, +z: 0.64 everywhere;
    # - zero (or NaN) normals: Gouraud evaluates with n = 0: 0; Phong, finding the
    #   interpolated normal zero, uses the face normal: 0.64;
    # - +z, -z, -z, +z at the corners (-2,-2), (2,-2), (-2,2), (2,2): Gouraud weights the
    #   corner colours 0.64 and 0 by the barycentrics, 0.64 |x + y| / 4 on both halves;
    #   Phong's interpolated normal is (|x + y| / 2 - 1) (+-z): lit (0.64) where |x + y| > 2,
    #   0 where |x + y| < 2 (where it is zero: the face normal).
    positions = np.array([[-2.0, -2.0, -5.0], [2.0, -2.0, -5.0], [-2.0, 2.0, -5.0],
                          [2.0, 2.0, -5.0]])
    faces = np.array([[0, 1, 2], [1, 3, 2]], dtype=np.int32)
    text = mesh_scene(cull=False).replace("[render]", f'[render]\nshading = "{shading}"')
    x, y, inside, outside, (per_x, per_y) = _quad_view()
    s = np.abs(x + y)
    knife = np.abs(s - 2) / math.hypot(1 / per_x, 1 / per_y) < 0.01     # px from |x+y| = 2
    for kind, normals in (("zero", [[0, 0, 0]] * 4), ("nan", [[np.nan, 0, 0]] * 4),
                          ("cancelling", [[0, 0, 1], [0, 0, -1], [0, 0, -1], [0, 0, 1]])):
        normals = np.asarray(normals, dtype=np.float32)
        res = pipeline.render(parse_scene(text), aovs=("depth", "normal"),
                              meshes=[(positions, faces, normals)])
        assert np.isfinite(res.rgba).all() and np.isfinite(res.aovs["normal"]).all()
        alpha = res.rgba[..., 3]
        assert (alpha[inside] == 1).all() and (alpha[outside] == 0).all()
        assert inside.sum() > FW * FH * 3 // 4 and outside.sum() > 0
        tolerance = 2e-6
        if shading == "flat":
            want, check = np.full(x.shape, 0.64), inside
        elif kind != "cancelling":
            want, check = np.full(x.shape, 0.0 if shading == "gouraud" else 0.64), inside
        elif shading == "gouraud":
            # + what snapping the corners by 1/512 px may move a colour of this slope
            want, check = 0.64 * s / 4, inside
            tolerance += 2 * 0.16 * (1 / per_x + 1 / per_y) / 512
        else:
            want, check = np.where(s > 2, 0.64, 0.0), inside & ~knife
            assert (check & (s > 2)).sum() > 100 and (check & (s < 2)).sum() > 100
        err = np.abs(res.rgba[..., :3][check] - want[check][:, None])
        assert err.max() <= tolerance, (kind, err.max())




@pytest.mark.parametrize("s", [1e-4, 1e5])
def test_the_same_scene_scaled_gives_the_same_image(s):
    aovs = ("depth", "fragments")
    base = pipeline.render(parse_scene(scaled_scene(1.0)), aovs=aovs)
    scaled = pipeline.render(parse_scene(scaled_scene(s)), aovs=aovs)
    diff = np.abs(scaled.rgba - base.rgba)
    assert diff.max() <= SCALE_BOUND, diff.max()
    # Coverage does not move at all: the same alpha and fragments at every pixel.
    assert (scaled.rgba[..., 3] == base.rgba[..., 3]).all()
    assert (scaled.aovs["fragments"] == base.aovs["fragments"]).all()
    depth, depth_s = base.aovs["depth"], scaled.aovs["depth"] / s
    covered = depth > 0
    assert np.abs(depth_s[covered] / depth[covered] - 1).max() < 1e-5


EXPOSURE_SCENE = """
[render]
width = 16
height = 12
exposure = {exposure}
[[lights]]
type = "directional"
direction = [0.0, 0.0, -1.0]
[[objects]]
primitive = "icosphere"
subdivisions = 1
"""


FLOAT32_MAX = float(np.finfo(np.float32).max)


@pytest.mark.parametrize("exposure", [128.0, 129.0, 200.0, -140.0])
def test_a_large_finite_exposure_gives_a_finite_image(exposure):
    # The final colour times 2^exposure, then float32's range: every channel is exactly
    # min(c 2^e, FLOAT32_MAX) of the exposure-0 image c (a power of two scales a float
    # exactly: one rounding, at float32's ends only), alpha unchanged. 2^128 and beyond are not
    # float32 numbers, but 0.3 x 2^129 = 2.0e38 is; 2^-140 is a subnormal.
    base = pipeline.render(parse_scene(EXPOSURE_SCENE.format(exposure=0.0))).rgba
    res = pipeline.render(parse_scene(EXPOSURE_SCENE.format(exposure=exposure))).rgba
    want = np.minimum(base[..., :3].astype(np.float64) * 2.0 ** exposure, FLOAT32_MAX)
    assert (res[..., :3] == want.astype(np.float32)).all()
    assert (res[..., 3] == base[..., 3]).all() and (base[..., 3] > 0).sum() > 20
    # Beyond 2^128 some channels reach float32's largest value (at 129 not all: c < 1/2).
    lit = base[..., :3] > 0
    assert (res[..., :3][lit] == FLOAT32_MAX).any() == (exposure > 128)


F20 = float(np.float32(1e20))


@pytest.mark.parametrize("overrides, unit, factor", [
    (["lights[0].intensity=1e39"], [], (FLOAT32_MAX,) * 3),
    (["materials.default.color=[1e39, 0.5, 0.5]"], ["materials.default.color=[1.0, 0.5, 0.5]"],
     (FLOAT32_MAX, 1.0, 1.0)),
    (["render.background=[1e39, 0.0, 0.0]"], [], None),
    (["lights[0].intensity=1e20", "materials.default.color=[1e20, 0.5, 0.5]"],
     ["materials.default.color=[1.0, 0.5, 0.5]"], (F20 * F20, F20, F20))])
def test_finite_values_beyond_float32_give_a_finite_image_or_a_scene_error(overrides, unit,
                                                                            factor):
    # Every number enters the kernels as its float32 (pack.to_float32: 1e39 becomes
    # FLOAT32_MAX, 1e20 its nearest float32), and each colour leaves clamped to float32's
    # range. The formula is linear in the light's intensity and in a colour, so the image is
    # the same scene with those values 1 (`unit`), times their float32 values, clamped: within
    # float32 rounding (3 roundings, 2e-7); where 1e20 x 1e20 x the unit image passes 3.4e38
    # the channel is FLOAT32_MAX. (The exact formula with 1e39 itself would be up to 2.9x
    # brighter wherever that is still below FLOAT32_MAX: the image is that of the clamped
    # scene.) A background of 1e39 is FLOAT32_MAX where nothing is drawn.
    from renderer.errors import SceneError
    try:
        scene = parse_scene(EXPOSURE_SCENE.format(exposure=0.0), overrides=overrides)
    except SceneError:
        return                                       # refusing it is a fine answer too
    got = pipeline.render(scene).rgba
    assert np.isfinite(got).all()
    base = pipeline.render(parse_scene(EXPOSURE_SCENE.format(exposure=0.0),
                                       overrides=unit)).rgba
    assert (got[..., 3] == base[..., 3]).all()
    covered = base[..., 3] == 1
    assert covered.sum() > 20 and (~covered).sum() > 20
    if factor is None:
        assert (got[covered] == base[covered]).all()
        assert (got[~covered][:, :3] == (FLOAT32_MAX, 0.0, 0.0)).all()
        return
    want = np.minimum(base[..., :3].astype(np.float64) * factor, FLOAT32_MAX)
    assert (np.abs(got[..., :3] - want) <= 2e-7 * want).all()
    if overrides[0].endswith("1e20"):
        # red passes float32's range wherever drawn (the unit image's red is >= 0.25 there)
        assert (got[..., 0][covered] == FLOAT32_MAX).all()


# ---------------------------------------------------------------------------------------
# Promise 5: determinism across thread counts and processes
# ---------------------------------------------------------------------------------------

DETERMINISM_SCENE = """
[render]
width = 64
height = 48
samples = 4
[camera]
position = [0.3, 0.4, 4.0]
fov = 40.0
[ambient]
intensity = 0.1
[materials.red]
color = [0.9, 0.2, 0.2]
specular = 0.4
[[lights]]
type = "point"
position = [3.0, 3.0, 4.0]
[[objects]]
primitive = "icosphere"
subdivisions = 3
material = "red"
translate = [-1.0, 0.0, 0.0]
shading = "phong"
[[objects]]
primitive = "torus"
material = "red"
rotate = [50.0, 0.0, 0.0]
translate = [1.0, 0.0, 0.0]
shading = "gouraud"
[[objects]]
primitive = "cube"
scale = 0.5
rotate = [30.0, 40.0, 0.0]
translate = [0.0, 1.2, -1.0]
shading = "flat"
"""


def read_pixels(path):
    import OpenImageIO as oiio
    inp = oiio.ImageInput.open(str(path))
    assert inp is not None, oiio.geterror()
    names = list(inp.spec().channelnames)
    pixels = np.asarray(inp.read_image(format="float"))
    inp.close()
    return names, pixels


def test_identical_pixel_bytes_for_any_thread_count_and_across_processes(tmp_path):
    scene = tmp_path / "det.toml"
    scene.write_text(DETERMINISM_SCENE)
    env = dict(os.environ, NUMBA_NUM_THREADS="4")
    images = []
    for threads in (1, 2, 3, 4, 2):                   # five processes; 2 threads twice
        out = tmp_path / f"t{threads}_{len(images)}.exr"
        r = subprocess.run([sys.executable, "-m", "cli", "render", str(scene), "-o", str(out),
                            "--threads", str(threads), "--aov", "depth", "--aov", "normal",
                            "--aov", "fragments", "--stats", "-q"],
                           capture_output=True, text=True, timeout=300, env=env, cwd=REPO)
        assert r.returncode == 0, r.stderr
        import json
        assert json.loads(r.stdout)["threads"] == threads
        images.append(read_pixels(out))
    names, first = images[0]
    assert names[:4] == ["R", "G", "B", "A"] and "fragments" in names
    assert (first[..., 3] > 0).sum() > 500
    for other_names, pixels in images[1:]:
        assert other_names == names and pixels.tobytes() == first.tobytes()


# ---------------------------------------------------------------------------------------
# The kernels and their plain-Python execution agree (NUMBA_DISABLE_JIT=1)
# ---------------------------------------------------------------------------------------

AGREEMENT_SCENE = """
[render]
width = 20
height = 16
samples = 4
cull_backfaces = false
[camera]
position = [0.3, 0.4, 3.0]
fov = 50.0
near = 1.5
[ambient]
intensity = 0.1
[materials.red]
color = [0.9, 0.2, 0.2]
specular = 0.4
shininess = 20.0
[[lights]]
type = "point"
position = [3.0, 3.0, 4.0]
[[objects]]
primitive = "icosphere"
subdivisions = 1
material = "red"
translate = [-0.6, 0.0, 0.0]
shading = "phong"
[[objects]]
primitive = "cube"
scale = 0.6
rotate = [30.0, 40.0, 0.0]
translate = [0.7, 0.0, 0.5]
shading = "gouraud"
[[objects]]
primitive = "plane"
size = 1e6
translate = [0.0, -0.8, 0.0]
shading = "flat"
"""


def agreement_results():
    """Raster buffers of a few clipped triangles and a small render, for the comparison."""
    rng = np.random.default_rng(3)
    corners = np.array([[CAMERA_CLIP @ (*rng.uniform(-1e4, 1e4, 2), rng.uniform(-1e4, 10), 1.0)
                         for _ in range(3)] for _ in range(6)]
                       + [[CAMERA_CLIP @ (*rng.uniform(-3, 3, 2), rng.uniform(-20, -1), 1.0)
                           for _ in range(3)] for _ in range(6)])
    positions = corners.reshape(-1, 4)
    faces = np.arange(len(positions), dtype=np.int32).reshape(-1, 3)
    pieces, bary, source = clip_triangles(positions, faces, HW, HH)
    buf, _ = rasterize(pieces, bary, source, HW, HH, cull_backfaces=False, count_fragments=True)
    res = pipeline.render(parse_scene(AGREEMENT_SCENE), aovs=("depth", "normal", "fragments"))
    return {"pieces": pieces, "bary": bary, "source": source, "sample_id": buf.sample_id,
            "fragments": buf.fragments, "depth_q": buf.depth_q, "b1": buf.b1, "b2": buf.b2,
            "rgba": res.rgba, "depth": res.aovs["depth"], "normal": res.aovs["normal"],
            "pixel_fragments": res.aovs["fragments"]}


#: what must agree bit for bit, and the tolerance of the rest (float32 maths in Python)
EXACT_KEYS = ("source", "sample_id", "fragments", "pixel_fragments")
AGREEMENT_TOLERANCE = 1e-5


@pytest.mark.skipif(not os.environ.get("SHADELINE_JIT_RESULTS"),
                    reason="run by test_kernels_agree_with_their_plain_python_execution")
def test_plain_python_execution_matches_the_compiled_kernels():
    jit = np.load(os.environ["SHADELINE_JIT_RESULTS"])
    here = agreement_results()
    for key, value in here.items():
        assert value.shape == jit[key].shape, key
        if key in EXACT_KEYS:
            assert (value == jit[key]).all(), key
        else:
            diff = np.abs(value.astype(np.float64) - jit[key])
            assert diff.max() <= AGREEMENT_TOLERANCE, (key, diff.max())


#: test functions (cheap, deterministic or few examples) that also run with the JIT off
PLAIN_PYTHON_SUBSET = [
    "tests/test_robustness.py::test_plain_python_execution_matches_the_compiled_kernels",
    "tests/test_robustness.py::test_corners_on_sample_centres_and_a_step_off",
    "tests/test_robustness.py::test_flat_top_exactly_on_and_a_step_off_a_centre_row",
    "tests/test_robustness.py::test_flat_bottom_exactly_on_and_a_step_off_a_centre_row",
    "tests/test_robustness.py::test_vertical_edges_exactly_on_and_a_step_off_a_centre_column",
    "tests/test_robustness.py::test_huge_triangles_through_clip_and_raster_match_the_exact_reference",
    "tests/test_robustness.py::test_near_far_and_guard_band_clipping_match_the_exact_reference",
    "tests/test_robustness.py::test_shared_edge_once_for_any_offset_rotation_order_and_winding",
    "tests/test_robustness.py::test_nothing_behind_the_eye_is_drawn",
    "tests/test_raster.py::test_direct3d_worked_example_square_split_on_its_diagonal",
    "tests/test_raster.py::test_flat_top_and_bottom_on_a_centre_row",
    "tests/test_raster.py::test_vertical_edges_on_a_centre_column",
    "tests/test_raster.py::test_nearer_wins_and_ties_keep_the_first",
    "tests/test_clip.py::test_wholly_inside_is_passed_through_untouched",
    "tests/test_clip.py::test_behind_the_eye_is_dropped",
]


def test_kernels_agree_with_their_plain_python_execution(tmp_path):
    results = tmp_path / "jit.npz"
    np.savez(results, **agreement_results())
    env = dict(os.environ, NUMBA_DISABLE_JIT="1", SHADELINE_JIT_RESULTS=str(results))
    r = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider",
                        "-W", "ignore::DeprecationWarning", *PLAIN_PYTHON_SUBSET],
                       capture_output=True, text=True, timeout=600, env=env, cwd=REPO)
    summary = r.stdout.strip().splitlines()[-1] if r.stdout.strip() else r.stderr
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-2000:]
    assert "passed" in summary and "skipped" not in summary and "failed" not in summary, summary


# ---------------------------------------------------------------------------------------
# `shadeline selftest`
# ---------------------------------------------------------------------------------------

def test_selftest_command_passes_and_prints_the_table():
    from click.testing import CliRunner
    from cli.main import cli
    r = CliRunner().invoke(cli, ["selftest"], catch_exceptions=False)
    assert r.exit_code == 0, r.output
    lines = r.stdout.strip().splitlines()
    assert lines[0].split()[:3] == ["case", "result", "measured"]
    rows = [line for line in lines[2:] if line.strip() and not line.startswith("all ")]
    assert len(rows) >= 8 and all(" pass " in row for row in rows), r.stdout
    assert "FAIL" not in r.stdout
    for words in ("72 rotations", "0 gaps, 0 double hits", "16384", "bound 1e-05",
                  "identical", "scale 1e-4 / 1e5"):
        assert words in r.stdout, words


def test_selftest_command_exits_1_when_a_case_fails(monkeypatch):
    from click.testing import CliRunner
    from cli.main import cli
    from renderer import selftest

    def broken():
        return False, "1 gap (deliberately broken)"
    monkeypatch.setattr(selftest, "CASES", selftest.CASES[:1] + [("a broken case", broken)])
    r = CliRunner().invoke(cli, ["selftest"], catch_exceptions=False)
    assert r.exit_code == 1
    assert "a broken case" in r.stdout and "FAIL" in r.stdout and "1 gap" in r.stdout
