"""`make robustness`: every figure of docs/ROBUSTNESS.md, measured, into docs/robustness.json.

docs/ROBUSTNESS.md names, for each of issue 3's promises, the test that proves it, the bound
that test asserts, and what was measured. This script measures the last part, with the test
suite's own generators, helpers and constants (imported from tests/), so that every figure
on the page is one it printed:

- suite: the named tests run through pytest under the CI profile (derandomized: the same
  examples as `CI=true make test`): per test, passed or not, its cases, its hypothesis
  `max_examples` and how many examples exercised the property (tests/exercised.py);
- sweeps: SWEEP further examples of the huge-triangle and clipping generators (default
  2000), each against the exact rational reference, counting the samples decided, those in
  the snap band and those drawn off the reference; corners 1e10 to 1e16 from the near plane;
- interpolation, shading, scale: the errors the tests bound, as the tests compute them;
- plain Python: the compiled kernels against their NUMBA_DISABLE_JIT=1 execution;
- bad input: the cases, how fast a frame too large for the memory is refused, and FUZZ
  fuzzed documents (default 1500) by outcome;
- selftest: `shadeline selftest --json` (run twice: the second, warm, is kept).

    python bench/robustness.py                     # everything (minutes on 2 cores)
    python bench/robustness.py --only sweeps shading --sweep 200
    python bench/report_robustness.py              # then docs/ROBUSTNESS.md (make robustness does)

Parts not run keep their figures from the existing docs/robustness.json.
"""
import argparse
import contextlib
import json
import math
import os
import statistics
import subprocess
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
OUT = os.path.join(ROOT, "docs", "robustness.json")
# The suite's CI profile (tests/conftest.py): derandomized, so the examples are the suite's.
os.environ.setdefault("CI", "true")
sys.path.insert(0, ROOT)
sys.path.insert(0, HERE)
os.chdir(ROOT)

import numpy as np  # noqa: E402
import pytest  # noqa: E402
from hypothesis import HealthCheck, Phase, given, settings, strategies as st  # noqa: E402

import tests.conftest  # noqa: E402,F401  (registers and loads the CI profile)
from common import load_average, machine_facts  # noqa: E402


def sweep_settings(n):
    """`n` generated examples, derandomized, no database, no shrinking (nothing is asserted:
    the sweep counts)."""
    return settings(max_examples=n, derandomize=True, database=None, deadline=None,
                    phases=[Phase.generate],
                    suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much,
                                           HealthCheck.data_too_large])


def seconds(start):
    return time.perf_counter() - start


def finite(value):
    """`value` with every non-finite float (a maximum over nothing) made None, for JSON."""
    if isinstance(value, dict):
        return {k: finite(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [finite(v) for v in value]
    if isinstance(value, (float, np.floating)):
        return float(value) if math.isfinite(value) else None
    if isinstance(value, np.integer):
        return int(value)
    return value


# -------------------------------------------------------------------------------------------
# suite: the tests the page names, under the CI profile

#: the tests docs/ROBUSTNESS.md names (file::function); parametrized ones count every case
SUITE = [
    "tests/test_raster.py::test_coverage_matches_exact_reference",
    "tests/test_raster.py::test_zero_area_triangles_cover_nothing",
    "tests/test_raster.py::test_coverage_is_invariant_under_scaling_w",
    "tests/test_raster.py::test_long_span_does_not_drift",
    "tests/test_raster.py::test_perspective_correct_interpolation",
    "tests/test_robustness_coverage.py::test_huge_triangles_through_clip_and_raster_match_the_exact_reference",
    "tests/test_robustness_coverage.py::test_vertex_order_and_winding_do_not_change_coverage",
    "tests/test_robustness_coverage.py::test_shared_edge_once_for_any_offset_rotation_order_and_winding",
    "tests/test_robustness_coverage.py::test_jittered_mesh_covers_each_sample_exactly_once",
    "tests/test_robustness_coverage.py::test_coverage_is_invariant_under_a_positive_w_per_vertex",
    "tests/test_robustness_coverage.py::test_corners_on_sample_centres_and_a_step_off",
    "tests/test_robustness_coverage.py::test_flat_top_exactly_on_and_a_step_off_a_centre_row",
    "tests/test_robustness_coverage.py::test_flat_bottom_exactly_on_and_a_step_off_a_centre_row",
    "tests/test_robustness_coverage.py::test_vertical_edges_exactly_on_and_a_step_off_a_centre_column",
    "tests/test_robustness_coverage.py::test_fan_around_a_random_point_gives_one_fragment_per_pixel",
    "tests/test_robustness_coverage.py::test_fan_centred_off_screen_is_clipped_and_gives_one_fragment_per_pixel",
    "tests/test_robustness_clip.py::test_nothing_behind_the_eye_is_drawn",
    "tests/test_robustness_clip.py::test_nothing_behind_the_eye_is_drawn_through_the_pipeline",
    "tests/test_robustness_clip.py::test_near_far_and_guard_band_clipping_match_the_exact_reference",
    "tests/test_robustness_clip.py::test_guard_band_limits_and_int64_headroom",
    "tests/test_robustness_clip.py::test_near_plane_clipping_stays_exact_for_corners_1e15_away",
    "tests/test_robustness_interpolation.py::test_perspective_correct_span_of_16384_samples_does_not_drift",
    "tests/test_robustness_interpolation.py::test_affine_16384_sample_span_and_column_do_not_drift",
    "tests/test_robustness_interpolation.py::test_surfaces_1e4_of_the_depth_range_apart_keep_their_order",
    "tests/test_robustness_shading.py::test_shading_of_the_hard_cases_stays_finite",
    "tests/test_robustness_shading.py::test_zero_and_cancelling_vertex_normals_stay_finite",
    "tests/test_robustness_shading.py::test_the_same_scene_scaled_gives_the_same_image",
    "tests/test_robustness_shading.py::test_a_large_finite_exposure_gives_a_finite_image",
    "tests/test_robustness_shading.py::test_finite_values_beyond_float32_give_a_finite_image_or_a_scene_error",
    "tests/test_robustness_determinism.py::test_identical_pixel_bytes_for_any_thread_count_and_across_processes",
    "tests/test_robustness_determinism.py::test_kernels_agree_with_their_plain_python_execution",
    "tests/test_robustness_determinism.py::test_selftest_command_passes_and_prints_the_table",
    "tests/test_pipeline.py::test_image_is_identical_for_any_thread_count",
    "tests/test_clip.py::test_behind_the_eye_is_dropped",
    "tests/test_clip.py::test_clipping_matches_the_twin",
    "tests/test_shade.py::test_shininess_zero_is_a_constant_highlight",
    "tests/test_shade.py::test_light_at_the_point_is_head_on_for_any_exponent",
    "tests/test_shade.py::test_kernel_matches_twin",
    "tests/test_bad_input.py::test_bad_input_is_one_error_line_exit_2_and_nothing_lost",
    "tests/test_bad_input.py::test_validate_refuses_everything_render_refuses",
    "tests/test_bad_input.py::test_fuzzed_documents_render_or_exit_2_with_one_error_line",
]


class _Collect:
    """A pytest plugin: per test function, its outcomes, its hypothesis settings and the
    share of its examples that exercised the property."""

    def __init__(self):
        self.tests = {}
        #: measurements taken inside a test's own run (its examples, as this run drew them)
        self.inside = {}

    @pytest.hookimpl(hookwrapper=True)
    def pytest_runtest_call(self, item):
        """Around the tests whose figures are per example: record them as they run."""
        record = INSIDE.get(item.name)
        if record is None:
            yield
            return
        with record(item.module) as figures:
            yield
        self.inside[item.name] = figures

    def _entry(self, nodeid):
        return self.tests.setdefault(nodeid.split("[")[0], {
            "cases": 0, "passed": 0, "failed": 0, "skipped": 0})

    def pytest_collection_modifyitems(self, items):
        for item in items:
            entry = self._entry(item.nodeid)
            entry["cases"] += 1
            hyp = getattr(item.obj, "_hypothesis_internal_use_settings", None)
            if hyp is not None:
                entry["max_examples"] = hyp.max_examples

    def pytest_runtest_logreport(self, report):
        if report.when == "call" or report.outcome != "passed":
            entry = self._entry(report.nodeid)
            entry[report.outcome] += 1
            if report.when == "call":
                entry["seconds"] = entry.get("seconds", 0.0) + report.duration
        if report.when == "call":
            from tests.exercised import LAST_TALLY
            name = report.nodeid.split("::")[-1].split("[")[0]
            if name in LAST_TALLY:
                self._entry(report.nodeid)["exercised"] = list(LAST_TALLY.pop(name))


def part_suite(args):
    plugin = _Collect()
    started = time.perf_counter()
    status = pytest.main(["-q", "-p", "no:cacheprovider", "-W", "ignore::DeprecationWarning",
                          *SUITE], plugins=[plugin])
    from tests.exercised import FRACTION
    return {"tests": plugin.tests, "exit_status": int(status), "seconds": seconds(started),
            "exercised_fraction": FRACTION, **plugin.inside}


# -------------------------------------------------------------------------------------------
# sweeps: the exact-reference generators, further

def _exact_inside(corners, width, height):
    """The sample centres strictly inside the exact (unsnapped, near/far-clipped) triangle,
    and its exact raster polygon."""
    from fractions import Fraction
    from tests.reference import exact_raster
    poly = exact_raster.clip_exact(corners)
    if not poly:
        return set(), []
    pts = exact_raster.project(poly, width, height)
    return exact_raster.classify(pts, width, height, snap=Fraction(0))[0], pts


def _measure_exact(corners, width, height, tally):
    """Clip and rasterize one triangle as the tests do; add to `tally` what it decided."""
    from renderer.clip import GUARD_BAND_SAMPLES
    from tests.reference import exact_raster
    from tests.test_robustness_coverage import as_set, clip_and_raster, pieces_reference, raster_xy
    pieces, frag = clip_and_raster([corners] if np.ndim(corners) == 2 else corners,
                                   width, height)
    corners = np.asarray(corners).reshape(3, 4)
    tally["triangles"] += 1
    # The pieces against the integer reference, and no sample twice.
    tally["pieces_mismatches"] += int((frag != pieces_reference(pieces, width, height)).sum())
    tally["samples_hit_twice"] += int((frag > 1).sum())
    # Every corner the rasterizer got, against the guard band.
    for c in pieces.reshape(-1, 4):
        x, y = raster_xy(c, width, height)
        tally["corner_past_guard_band"] = max(tally["corner_past_guard_band"],
                                              max(abs(x), abs(y)) - GUARD_BAND_SAMPLES)
    # Against the exact rational coverage of the unclipped triangle.
    inside, band = exact_raster.exact_coverage(corners, width, height)
    got = as_set(frag)
    tally["inside"] += len(inside)
    tally["band"] += len(band)
    tally["wrong_outside_band"] += len((inside - got) | (got - inside - band))
    exact, pts = _exact_inside(corners, width, height)
    differ = [s for s in band if (s in got) != (s in exact)]
    tally["band_differ"] += len(differ)
    for sx, sy in differ:
        tally["band_differ_max_distance"] = max(tally["band_differ_max_distance"],
                                                exact_raster.distance_to_edges(pts, sx, sy))
    return frag


def _new_tally():
    return {"triangles": 0, "exercised": 0, "inside": 0, "band": 0, "band_differ": 0,
            "band_differ_max_distance": 0.0, "wrong_outside_band": 0, "pieces_mismatches": 0,
            "samples_hit_twice": 0, "corner_past_guard_band": -math.inf}


def sweep_huge(n):
    from tests import test_robustness_coverage as tr_coverage
    from tests.test_raster import clip_corners
    tally = _new_tally()

    @sweep_settings(n)
    @given(tr_coverage.huge_triangles())
    def run(tri):
        frag = _measure_exact(clip_corners(tri, tr_coverage.HW, tr_coverage.HH), tr_coverage.HW, tr_coverage.HH, tally)
        # Exercised as the test counts it: an edge crosses the screen.
        tally["exercised"] += bool(0 < frag.sum() < tr_coverage.HW * tr_coverage.HH)
    run()
    return tally


def sweep_clipping(n):
    from tests import test_robustness_clip as tr_clip
    from tests import test_robustness_coverage as tr_coverage
    from tests.test_clip import outside_a_plane
    tally = _new_tally()

    @sweep_settings(n)
    @given(tr_clip.crossing_triangles())
    def run(corners):
        frag = _measure_exact(np.asarray(corners), tr_coverage.HW, tr_coverage.HH, tally)
        # Exercised as the test counts it: cut by a plane, and still covering a sample.
        tally["exercised"] += bool(frag.any() and outside_a_plane(corners, tr_coverage.HW, tr_coverage.HH))
    run()
    return tally


def near_plane_magnitudes(per, exponents=range(10, 16)):
    """Triangles with one corner in view and two 10^e to 10^(e+1) camera-space units away
    (test_near_plane_clipping_stays_exact_for_corners_1e15_away's, at every magnitude):
    how many are drawn off the exact reference outside the snap band."""
    from tests import test_robustness_clip as tr_clip
    from tests import test_robustness_coverage as tr_coverage
    out = []
    rng = np.random.default_rng(5)
    for e in exponents:
        wrong = undefined = 0
        for _ in range(per):
            m = 10 ** rng.uniform(e, e + 1)
            pts = [(rng.uniform(-3, 3), rng.uniform(-3, 3), rng.uniform(-30, -1))]
            pts += [tuple(rng.uniform(-m, m, 3)) for _ in range(2)]
            corners = [tuple(tr_clip.CAMERA_CLIP @ (*p, 1.0)) for p in pts]
            _, frag = tr_coverage.clip_and_raster([corners], tr_coverage.HW, tr_coverage.HH)
            try:
                tr_coverage.assert_exact_outside_the_snap_band(corners, frag, tr_coverage.HW, tr_coverage.HH)
            except AssertionError:
                wrong += 1
            except ZeroDivisionError:        # the float64 corner itself lost the near term
                undefined += 1
        out.append({"exponent": e, "triangles": per, "wrong": wrong,
                     "reference_undefined": undefined})
    return out


def guard_band_headroom():
    """test_guard_band_limits_and_int64_headroom's figures: the largest edge-function term
    against int64, and how far the pieces of a 1e12-sample triangle reach past the band."""
    from renderer.clip import GUARD_BAND_SAMPLES
    from renderer.raster import SUBPIXEL
    from tests import test_robustness_coverage as tr_coverage
    from tests.test_raster import clip_corners
    coord = int(GUARD_BAND_SAMPLES) * SUBPIXEL + SUBPIXEL
    span = 2 * coord
    worst = span * span + span * coord
    corners = clip_corners([(-1e12, -1e12), (1e12, 5.0), (10.0, 1e12)], tr_coverage.HW, tr_coverage.HH)
    pieces, frag = tr_coverage.clip_and_raster(corners, tr_coverage.HW, tr_coverage.HH)
    xy = np.array([tr_coverage.raster_xy(c, tr_coverage.HW, tr_coverage.HH) for c in pieces.reshape(-1, 4)])
    return {"guard_band_samples": GUARD_BAND_SAMPLES, "subpixel": SUBPIXEL,
            "largest_edge_term": worst, "largest_edge_term_over_2_60": worst / 2 ** 60,
            "int64_max_over_largest_edge_term": (2 ** 63 - 1) / worst,
            "e12_triangle_pieces": int(len(pieces)),
            "e12_triangle_fragments": [int(frag.min()), int(frag.max())],
            "e12_corner_past_guard_band": float(np.abs(xy).max() - GUARD_BAND_SAMPLES)}


def part_sweeps(args):
    started = time.perf_counter()
    from tests.reference import exact_raster
    # The snap band's widest point, sqrt(2)/512 sample and the 2 % slack (tests/reference/exact_raster).
    out = {"examples": args.sweep,
           "snap_band_max": math.sqrt(2) * float(exact_raster.SNAP * exact_raster.SLACK),
           "huge": sweep_huge(args.sweep),
           "clipping": sweep_clipping(args.sweep),
           "near_plane_magnitudes": near_plane_magnitudes(args.near_sweep),
           "guard_band": guard_band_headroom()}
    out["seconds"] = seconds(started)
    return out


# -------------------------------------------------------------------------------------------
# interpolation

def part_interpolation(args):
    from renderer.raster import SUBPIXEL
    from tests.reference import naive
    from tests import test_robustness_interpolation as tr_interpolation
    from tests.test_raster import (MIN_AREA2, W, H, clip_corners, raster_many, well_formed)
    out = {"bound": tr_interpolation.SPAN_BOUND}
    # The dyadic span of test_raster.test_long_span_does_not_drift.
    buf, frag = raster_many([[(0.0, 0.0), (16384.0, 0.0), (0.0, 1e6)]], 16384, 2,
                            cull=False, perspective=False)
    covered = frag[0] > 0
    out["dyadic_span"] = float(np.abs(buf.b1[:16384][covered]
                                      - ((np.arange(16384) + 0.5) / 16384)[covered]).max())
    # test_affine_16384_sample_span_and_column_do_not_drift, along a row and down a column.
    n, length = 16384, 16383.3
    snapped = math.floor(length * SUBPIXEL + 0.5) / SUBPIXEL
    out["affine_step"] = 1.0 / snapped
    for along in ("row", "column"):
        if along == "row":
            tri, width, height = [(0.0, 0.0), (length, 0.0), (0.0, 1e6)], n, 2
        else:
            tri, width, height = [(0.0, 0.0), (0.0, length), (1e6, 0.0)], 2, n
        buf, frag = raster_many([tri], width, height, cull=False, perspective=False)
        got, covered = ((buf.b1[:n], frag[0] > 0) if along == "row"
                        else (buf.b1[::2], frag[:, 0] > 0))
        out[f"affine_{along}"] = float(np.abs(got - (np.arange(n) + 0.5) / snapped)[covered].max())
    # test_perspective_correct_span_of_16384_samples_does_not_drift.
    width = 16384
    buf, frag = raster_many([[(0.0, 0.0), (16384.0, 0.0), (0.0, 1e6)]], width, 2, cull=False,
                            perspective=True, w=[(1.0, 100.0, 1.0)])
    covered = frag[0] > 0
    px = np.arange(width) + 0.5
    b1s, b2s = px / 16384.0, 0.5 / 1e6
    q = (1 - b1s - b2s) + b1s / 100.0 + b2s
    b1 = (b1s / 100.0) / q
    out["perspective_span_inverse_w_relative"] = float(
        (np.abs(buf.depth_q[:width] - q) / q)[covered].max())
    out["perspective_span_b1"] = float(np.abs(buf.b1[:width] - b1)[covered].max())
    # The depth key 1/w on random perspective triangles (test_perspective_correct_
    # interpolation's generator, w in [0.1, 1000]): the worst relative error.
    worst = {"relative": 0.0, "triangles": 0, "samples": 0}

    @sweep_settings(args.depth_sweep)
    @given(well_formed, st.tuples(*[st.floats(0.1, 1000.0)] * 3))
    def depth_key(tri, w):
        pts = [naive.snap_corner(k, W, H)[:2] for k in clip_corners(tri, W, H, w)]
        if abs(naive.edge(*pts[0], *pts[1], *pts[2])) < MIN_AREA2:
            return
        buf, frag = raster_many([tri], W, H, cull=False, perspective=True, w=[w])
        pts_px = [(x / 256, y / 256) for x, y in pts]
        qs = [1 / wk for wk in w]
        worst["triangles"] += 1
        for y, x in zip(*np.nonzero(frag)):
            exact = naive.seed_interpolate(pts_px, qs, x + 0.5, y + 0.5)
            worst["relative"] = max(worst["relative"],
                                    abs(float(buf.depth_q[y * W + x]) - exact) / exact)
            worst["samples"] += 1
    depth_key()
    out["depth_key"] = worst
    # test_surfaces_1e4_of_the_depth_range_apart_keep_their_order: pixels checked, wrong.
    out["depth_order"] = depth_order()
    return out


def depth_order():
    import itertools
    from renderer.scene_file import parse_scene  # noqa: F401  (the helpers use it)
    from tests import test_robustness_coverage as tr_coverage
    from tests import test_robustness_interpolation as tr_interpolation
    checked = wrong = cases = 0
    for (near, far), where, tilt in itertools.product([(0.1, 1000.0), (1e-3, 1e6), (1.0, 2.0)],
                                                      [0.0, 0.5, 0.9999], [0.0, 1.0]):
        delta = 1e-4 * (far - near)
        shift = delta * (1.0 + tilt * 0.6)
        d0 = min(max(near + where * (far - near), near * 1.001), far - 2 * shift)
        nearer, farther = tr_interpolation.depth_plane(d0, tilt), tr_interpolation.depth_plane(d0 + shift, tilt)
        cases += 1
        for order in ((nearer, farther, "red", "green"), (farther, nearer, "green", "red")):
            text = tr_coverage.mesh_scene(2, cull=False, near=near, far=far,
                                 materials=order[2:]) + tr_interpolation.COLOURS
            res = tr_coverage.render_meshes(text, order[:2])
            both = res.aovs["fragments"][..., 0] == 2
            checked += int(both.sum())
            ok = (np.abs(res.rgba[..., 0][both] - 1.0) <= 1e-6) & (
                res.rgba[..., 1:3][both] == 0).all(axis=-1)
            wrong += int((~ok).sum())
    return {"cases": cases, "orders": 2, "pixels_checked": checked, "pixels_wrong": wrong}


# -------------------------------------------------------------------------------------------
# shading

def hard_cases():
    """test_shading_of_the_hard_cases_stays_finite's renders, measured as it checks them."""
    import itertools
    from renderer import pipeline
    from renderer.scene_file import parse_scene
    from tests import test_robustness_shading as tr_shading
    out = {"renders": 0, "non_finite": 0, "pixels_checked": [], "depth_error": 0.0,
           "error": {}, "error_over_tolerance": {}, "gouraud_infinite_attenuation_min": math.inf}
    with tempfile.TemporaryDirectory() as folder:
        with open(os.path.join(folder, "hard.obj"), "w") as f:
            f.write(tr_shading.HARD_OBJ)
        scene_path = os.path.join(folder, "hard.toml")
        for shading, highlight in itertools.product(["flat", "gouraud", "phong"],
                                                    ["phong", "blinn"]):
            meshes = {}
            runs = itertools.product(["0.0", "1e4", "1e6"],
                                     ["[1.0, 0.0, 0.0]", "[0.0, 0.0, 1.0]"],
                                     [("true", 1, "smooth"), ("false", 4, "faceted")])
            for shininess, attenuation, (cull, samples, normals) in runs:
                text = tr_shading.HARD_SCENE.format(samples=samples, shading=shading, cull=cull,
                                            shininess=shininess, highlight=highlight,
                                            attenuation=attenuation, normals=normals)
                scene = parse_scene(text, scene_path)
                if normals not in meshes:
                    meshes[normals] = pipeline.load_meshes(scene)
                res = pipeline.render(scene, aovs=("depth", "normal", "fragments"),
                                      meshes=meshes[normals])
                out["renders"] += 1
                out["non_finite"] += int((~np.isfinite(res.rgba)).sum()) + sum(
                    int((~np.isfinite(a)).sum()) for a in res.aovs.values())
                inside, _, colour, tolerance = tr_shading.hard_expectations(
                    samples, shading, highlight, float(shininess), 1.0)
                out["pixels_checked"].append(int(inside.sum()))
                out["depth_error"] = max(out["depth_error"], float(
                    np.abs(res.aovs["depth"][..., 0][inside] - 3.0).max()))
                rgb = res.rgba[..., :3][inside].astype(np.float64)
                if shading == "gouraud" and attenuation == "[0.0, 0.0, 1.0]":
                    out["gouraud_infinite_attenuation_min"] = min(
                        out["gouraud_infinite_attenuation_min"], float(rgb.min()))
                    continue
                err = np.abs(rgb - colour[inside][:, None])
                ratio = err / tolerance[inside][:, None]
                out["error"][shading] = max(out["error"].get(shading, 0.0), float(err.max()))
                out["error_over_tolerance"][shading] = max(
                    out["error_over_tolerance"].get(shading, 0.0), float(ratio.max()))
    return out


def zero_normals():
    """test_zero_and_cancelling_vertex_normals_stay_finite's renders, measured as it checks
    them: the largest colour error per shading mode and kind of normal."""
    from renderer import pipeline
    from renderer.scene_file import parse_scene
    from tests import test_robustness_coverage as tr_coverage
    from tests import test_robustness_shading as tr_shading
    positions = np.array([[-2.0, -2.0, -5.0], [2.0, -2.0, -5.0], [-2.0, 2.0, -5.0],
                          [2.0, 2.0, -5.0]])
    faces = np.array([[0, 1, 2], [1, 3, 2]], dtype=np.int32)
    x, y, inside, _, (per_x, per_y) = tr_shading._quad_view()
    s = np.abs(x + y)
    knife = np.abs(s - 2) / math.hypot(1 / per_x, 1 / per_y) < 0.01
    out = {"renders": 0, "pixels_checked": [], "non_finite": 0, "error": {}}
    for shading in ("flat", "gouraud", "phong"):
        text = tr_coverage.mesh_scene(cull=False).replace("[render]", f'[render]\nshading = "{shading}"')
        for kind, normals in (("zero", [[0, 0, 0]] * 4), ("nan", [[np.nan, 0, 0]] * 4),
                              ("cancelling", [[0, 0, 1], [0, 0, -1], [0, 0, -1], [0, 0, 1]])):
            res = pipeline.render(parse_scene(text), aovs=("depth", "normal"),
                                  meshes=[(positions, faces, np.asarray(normals, np.float32))])
            out["renders"] += 1
            out["non_finite"] += int((~np.isfinite(res.rgba)).sum()
                                     + (~np.isfinite(res.aovs["normal"])).sum())
            if shading == "flat":
                want, check = np.full(x.shape, 0.64), inside
            elif kind != "cancelling":
                want, check = np.full(x.shape, 0.0 if shading == "gouraud" else 0.64), inside
            elif shading == "gouraud":
                want, check = 0.64 * s / 4, inside
            else:
                want, check = np.where(s > 2, 0.64, 0.0), inside & ~knife
            out["pixels_checked"].append(int(check.sum()))
            err = float(np.abs(res.rgba[..., :3][check] - want[check][:, None]).max())
            out["error"][f"{shading} {kind}"] = err
    return out


@contextlib.contextmanager
def kernel_twin(ts):
    """Around test_shade.test_kernel_matches_twin (module `ts`) as the suite runs it: each
    example's |got - want| over its bound. (Hypothesis draws some values from the constants
    of the modules loaded, so the examples are those of this run of the test.)"""
    from tests.reference import naive
    figures, ratios, left_out, last = {}, [], [0], {}
    real_bound, real_shade = ts.kernel_error_bound, ts.shade

    def bound(*a, **k):
        try:
            last["bound"] = real_bound(*a, **k)
        except ts.KnifeEdge:
            left_out[0] += 1
            raise
        last["args"] = a
        return last["bound"]

    def shade(*a, **k):
        got = real_shade(*a, **k)
        n32, p32, v32, material32, lights32, ambient32 = last["args"]
        want = np.array(naive.illuminate(n32, p32, v32, material32, lights32, ambient32))
        allowed = last["bound"] + 1e-10 * np.abs(want) + 1e-30
        ratios.append(float(np.max(np.abs(got - want) / allowed)))
        return got
    ts.kernel_error_bound, ts.shade = bound, shade
    try:
        yield figures
    finally:
        ts.kernel_error_bound, ts.shade = real_bound, real_shade
        figures.update(examples=len(ratios), left_out=left_out[0],
                       max_examples=ts.test_kernel_matches_twin
                       ._hypothesis_internal_use_settings.max_examples,
                       largest_over_bound=max(ratios, default=None),
                       median_over_bound=statistics.median(ratios) if ratios else None)


@contextlib.contextmanager
def fuzz_outcomes(tb):
    """Around test_bad_input's fuzz test (module `tb`) as the suite runs it: its examples by
    outcome (the test records each as a hypothesis event)."""
    figures, outcomes = {}, {}
    real_event = tb.event

    def event(value, *a, **k):
        outcomes[value] = outcomes.get(value, 0) + 1
        return real_event(value, *a, **k)
    tb.event = event
    try:
        yield figures
    finally:
        tb.event = real_event
        figures.update(outcomes=dict(sorted(outcomes.items())),
                       examples=sum(outcomes.values()),
                       max_examples=tb.test_fuzzed_documents_render_or_exit_2_with_one_error_line
                       ._hypothesis_internal_use_settings.max_examples)


#: test name -> the recorder of its figures, around its run in the suite
INSIDE = {"test_kernel_matches_twin": kernel_twin,
          "test_fuzzed_documents_render_or_exit_2_with_one_error_line": fuzz_outcomes}


def scale(scales=(1e-4, 1e5), extra=(1e-15, 1e-8, 1e8, 1e15)):
    """test_the_same_scene_scaled_gives_the_same_image's comparison, at its scales and a few
    more."""
    from renderer import pipeline
    from renderer.scene_file import parse_scene
    from tests import test_robustness_shading as tr_shading
    aovs = ("depth", "fragments")
    base = pipeline.render(parse_scene(tr_shading.scaled_scene(1.0)), aovs=aovs)
    out = {"bound": tr_shading.SCALE_BOUND, "pixels": int(base.rgba.shape[0] * base.rgba.shape[1]),
           "scales": []}
    for s in (*scales, *extra):
        res = pipeline.render(parse_scene(tr_shading.scaled_scene(s)), aovs=aovs)
        diff = np.abs(res.rgba - base.rgba)
        per_pixel = diff.max(axis=-1)
        depth, depth_s = base.aovs["depth"], res.aovs["depth"] / s
        covered = depth > 0
        out["scales"].append({
            "scale": s, "tested": s in scales, "max_diff": float(diff.max()),
            "pixels_differing": int((per_pixel > 0).sum()),
            "pixels_over_1e-5": int((per_pixel > 1e-5).sum()),
            "coverage_changes": int((res.rgba[..., 3] != base.rgba[..., 3]).sum()),
            "fragment_changes": int((res.aovs["fragments"] != base.aovs["fragments"]).sum()),
            "depth_relative": float(np.abs(depth_s[covered] / depth[covered] - 1).max())})
    return out


def part_shading(args):
    return {"hard_cases": hard_cases(), "zero_normals": zero_normals(), "scale": scale()}


# -------------------------------------------------------------------------------------------
# plain Python: the compiled kernels against NUMBA_DISABLE_JIT=1

_NO_JIT = """
import json, sys
import numpy as np
from tests.test_robustness_determinism import agreement_results
jit = np.load(sys.argv[1])
here = agreement_results()
print(json.dumps({k: float(np.abs(v.astype(np.float64) - jit[k]).max()) if v.size else 0.0
                  for k, v in here.items()}))
"""


def part_plain_python(args):
    from tests import test_robustness_determinism as tr_determinism
    with tempfile.TemporaryDirectory() as folder:
        path = os.path.join(folder, "jit.npz")
        np.savez(path, **tr_determinism.agreement_results())
        env = dict(os.environ, NUMBA_DISABLE_JIT="1")
        r = subprocess.run([sys.executable, "-c", _NO_JIT, path], capture_output=True,
                           text=True, env=env, cwd=ROOT, timeout=900)
        if r.returncode:
            raise RuntimeError(r.stderr[-2000:])
        diffs = json.loads(r.stdout.strip().splitlines()[-1])
        # The subset the suite runs with the JIT off: how many tests, how long.
        env["SHADELINE_JIT_RESULTS"] = path
        started = time.perf_counter()
        r = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider",
                            "-W", "ignore::DeprecationWarning", *tr_determinism.PLAIN_PYTHON_SUBSET],
                           capture_output=True, text=True, env=env, cwd=ROOT, timeout=900)
        took = seconds(started)
    summary = r.stdout.strip().splitlines()[-1] if r.stdout.strip() else r.stderr
    passed = int(summary.split(" passed")[0].split()[-1]) if " passed" in summary else 0
    return {"largest_difference": diffs, "exact_keys": list(tr_determinism.EXACT_KEYS),
            "tolerance": tr_determinism.AGREEMENT_TOLERANCE, "subset_functions": len(tr_determinism.PLAIN_PYTHON_SUBSET),
            "subset_passed": passed, "subset_summary": summary, "subset_seconds": took,
            "subset_exit_status": r.returncode}


# -------------------------------------------------------------------------------------------
# bad input

def refusal_times(repeat=5):
    """How long `render` takes to refuse the frames too large for the memory (the CLI
    through CliRunner, as the bad-input test runs it): median of `repeat`."""
    from pathlib import Path

    from click.testing import CliRunner
    from cli.main import cli
    from tests import test_bad_input as tb
    out = []
    for name in ("too large for memory", "too large with samples"):
        param = next(p for p in tb.CASES if p.id == name)
        text, files, cli_args, target, words = param.values
        times = []
        with tempfile.TemporaryDirectory() as folder, pytest.MonkeyPatch.context() as mp:
            folder = Path(folder)
            tb.prepare(folder, text, files, target, mp)
            for _ in range(repeat):
                started = time.perf_counter()
                result = CliRunner().invoke(cli, ["render", str(folder / "scene.toml"), "-o",
                                                  str(folder / target), *cli_args])
                times.append(seconds(started))
                assert result.exit_code == 2, result.output
        out.append({"case": name, "args": list(cli_args), "runs": repeat,
                    "median_s": statistics.median(times),
                    "min_s": min(times), "error": result.stderr.strip().replace(str(folder), "DIR")})
    return out


def fuzz(n):
    """`n` more documents of test_fuzzed_documents_render_or_exit_2_with_one_error_line's
    generator, through its own body, by outcome (its own examples: the suite part)."""
    from pathlib import Path
    from tests import test_bad_input as tb
    inner = tb.test_fuzzed_documents_render_or_exit_2_with_one_error_line.hypothesis.inner_test
    run = given(doc=tb.documents)(sweep_settings(n)(inner))
    with tempfile.TemporaryDirectory() as folder, fuzz_outcomes(tb) as figures:
        (Path(folder) / "m.obj").write_text(tb.GOOD_OBJ)
        try:
            run(fuzz_dir=Path(folder))
            failure = None
        except Exception as e:          # a failing example: reported, not hidden
            failure = f"{type(e).__name__}: {str(e)[:300]}"
    figures.pop("max_examples", None)
    return {**figures, "failure": failure, "limit": tb.LIMIT, "max_exposure": tb.MAX_EXPOSURE}


def part_bad_input(args):
    from tests import test_bad_input as tb
    return {"cases": len(tb.CASES), "refusal": refusal_times(), "fuzz": fuzz(args.fuzz)}


# -------------------------------------------------------------------------------------------
# selftest

def part_selftest(args):
    """`shadeline selftest --json` twice, in processes of their own: the first may load (or
    compile) the kernels; the second is the warm run the page shows."""
    from common import shadeline_command
    runs = []
    with tempfile.TemporaryDirectory() as folder:
        for k in range(2):
            path = os.path.join(folder, f"selftest{k}.json")
            started = time.perf_counter()
            r = subprocess.run([*shadeline_command(), "selftest", "--json", path],
                               capture_output=True, text=True, timeout=900, cwd=ROOT)
            took = seconds(started)
            with open(path) as f:
                data = json.load(f)
            data.update(command_seconds=took, exit_status=r.returncode, table=r.stdout)
            runs.append(data)
    runs[1]["first_command_seconds"] = runs[0]["command_seconds"]
    return runs[1]


# -------------------------------------------------------------------------------------------

PARTS = {"suite": part_suite, "sweeps": part_sweeps, "interpolation": part_interpolation,
         "shading": part_shading, "plain_python": part_plain_python,
         "bad_input": part_bad_input, "selftest": part_selftest}


def main():
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--only", nargs="*", choices=list(PARTS), help="run only these parts")
    ap.add_argument("--sweep", type=int, default=2000,
                    help="examples of each exact-reference generator (default 2000)")
    ap.add_argument("--near-sweep", type=int, default=300,
                    help="triangles per magnitude from the near plane (default 300)")
    ap.add_argument("--depth-sweep", type=int, default=2000,
                    help="random perspective triangles for the depth key (default 2000)")
    ap.add_argument("--fuzz", type=int, default=1500,
                    help="fuzzed documents beyond the suite's (default 1500)")
    ap.add_argument("-o", "--output", default=OUT, help="the JSON file (docs/robustness.json)")
    args = ap.parse_args()
    data = {}
    if os.path.exists(args.output):
        with open(args.output) as f:
            data = json.load(f)
    data["machine"] = machine_facts()
    runs = data.setdefault("runs", {})
    for name in args.only or PARTS:
        print(f"\n== {name}", flush=True)
        runs[name] = {"load_average_at_start": load_average(),
                      "started": time.strftime("%Y-%m-%d %H:%M:%S")}
        started = time.perf_counter()
        data[name] = finite(PARTS[name](args))
        runs[name].update(seconds=seconds(started), load_average_at_end=load_average())
        print(json.dumps(data[name], indent=1, default=float)[:3000], flush=True)
        with open(args.output, "w") as f:        # after every part: a crash keeps what ran
            json.dump(data, f, indent=1, allow_nan=False, default=float)
            f.write("\n")
    print(f"\nwrote {os.path.relpath(args.output, ROOT)}")


if __name__ == "__main__":
    main()
