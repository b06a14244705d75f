"""Issue 3: the hard cases stay numerically stable, each promise proved by its own test;
docs/ROBUSTNESS.md lists every promise, the test that proves it and the figure measured.
The files are test_robustness_coverage / _clip / _interpolation / _shading / _determinism.

Promise 2: clipping: nothing behind the eye, near/far/guard band exactly as the exact
reference says.
"""
import math

import numpy as np
from hypothesis import given, settings, strategies as st

from renderer.clip import GUARD_BAND_SAMPLES
from renderer.raster import SUBPIXEL
from renderer.transform import clip_from_camera
from tests.exercised import exercised, mostly_exercised
from tests.test_clip import outside_a_plane
from tests.test_raster import clip_corners
from tests.test_robustness_coverage import (
    FH, HH, HW, assert_exact_outside_the_snap_band, clip_and_raster, examples, fan, mesh_scene,
    pieces_reference, raster_xy, render_meshes, wedge)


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
