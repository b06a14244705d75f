"""docs/ROBUSTNESS.md's tables and figures, rendered from docs/robustness.json.

    python bench/report_robustness.py           # rewrite docs/ROBUSTNESS.md's sections
    python bench/report_robustness.py --check   # exit 1 where the page is not what the JSON gives

`make robustness` (bench/robustness.py) measures; this renders. Each table row is the promise
(what), the test that proves it, the bound its assertion holds (the tests' constants, from
the JSON where the script recorded them) and the measured cell, from the JSON. The section
markers are `<!-- robustness:KEY -->` (bench/sections.py: the mechanism and how to add a
section). Standard library only: the docs test imports this module.
"""
import json
import os
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
sys.path.insert(0, HERE)

import sections as generated  # noqa: E402
from sections import count, sci, share, sig, table  # noqa: E402

JSON = os.path.join(ROOT, "docs", "robustness.json")
PREFIX = "robustness"


def load(path=JSON):
    if not os.path.exists(path):
        return {}
    with open(path) as f:
        return json.load(f)


# -------------------------------------------------------------------------------------------
# Cells

def _missing(what):
    return f"not measured ({what}: not in `docs/robustness.json`; run `make robustness`)"


def _test(d, name):
    return d.get("suite", {}).get("tests", {}).get(name)


def suite_cell(d, name, exercising=None):
    """What the suite's run of test `name` (file::function) gave: its examples or cases,
    whether they passed, and how many exercised the property."""
    t = _test(d, name)
    if t is None:
        return _missing(name.split("::")[-1])
    bad = t["failed"] + t["skipped"]
    if "exercised" in t:
        hits, total = t["exercised"]
        text = f"{total} examples"
    elif "max_examples" in t:
        text = f"{t['max_examples']} examples"
    elif t["cases"] > 1:
        text = f"{t['cases']} cases"
    else:
        text = ""
    verdict = "pass" if not bad else f"**{t['failed']} FAILED, {t['skipped']} skipped**"
    text = f"{text} {verdict}".strip()
    if "exercised" in t and exercising:
        fraction = d["suite"].get("exercised_fraction")
        text += (f", {hits} ({share(hits, total)}) {exercising}"
                 + (f" (≥ {fraction * 100:.0f} % asserted)" if fraction else ""))
    return text


def sweep_cell(d, key, label):
    """The sweep of generator `key` (huge, clipping) against the exact rational reference."""
    s = d.get("sweeps", {})
    t = s.get(key)
    if t is None:
        return _missing(f"sweep of {key}")
    past = t["corner_past_guard_band"]
    corners = (f"corners at most {sci(past)} sample past 2^21" if past is not None and past > 0
               else "no corner past 2^21")
    differ = f", of which {count(t['band_differ'])} differ from the unsnapped reference"
    if t["band_differ"]:
        differ += (f" (all within {sig(t['band_differ_max_distance'])} sample of the exact "
                   f"edge; the band is at most {sig(s['snap_band_max'])} wide)")
    return (f"Sweep of {count(t['triangles'])} more, {share(t['exercised'], t['triangles'])} "
            f"{label}: {count(t['inside'])} samples decided inside, {count(t['band'])} in the "
            f"band{differ}; **{t['wrong_outside_band']}** wrong outside the band; "
            f"**{t['pieces_mismatches']}** mismatches against the pieces' integer reference, "
            f"{t['samples_hit_twice']} samples hit twice; {corners}")


# -------------------------------------------------------------------------------------------
# Sections

def section_source(d):
    if not d:
        return _missing("docs/robustness.json")
    m = d.get("machine", {})
    runs = d.get("runs", {})
    took = sum(r.get("seconds", 0.0) for r in runs.values())
    loads = [r["load_average_at_start"][0] for r in runs.values() if r.get("load_average_at_start")]
    loads += [r["load_average_at_end"][0] for r in runs.values() if r.get("load_average_at_end")]
    load = (f"load average {min(loads):.2f} to {max(loads):.2f} while it ran" if loads
            else "load average not recorded")
    dates = sorted(r["started"][:10] for r in runs.values() if r.get("started"))
    when = dates[0] if dates and dates[0] == dates[-1] else (
        f"{dates[0]} to {dates[-1]}" if dates else "–")
    sweeps = d.get("sweeps", {})
    return (f"*Measured by `make robustness` (`bench/robustness.py`) into "
            f"`docs/robustness.json`, {when}: {m.get('cpu_model', '–')}, "
            f"{m.get('cpus', '–')} cores, Python {m.get('python', '–')}, Numba "
            f"{m.get('numba', '–')}, shadeline {m.get('shadeline', '–')} at commit "
            f"{m.get('commit', '–')}; {took / 60:.0f} minutes, {load}. The suite's figures are "
            f"the named tests run under the CI profile (derandomized; Hypothesis also draws "
            f"constants from the modules a run has loaded, so `CI=true make test`, which loads "
            f"every test module, may draw a few other examples); the sweeps draw "
            f"{count(sweeps.get('examples', 0))} further examples of each exact-reference "
            f"generator. Float32 kernels, `fastmath` off.*")


COVERAGE = [
    ("triangles around a point on screen (corners 1–80 samples from it), tiny ones around a "
     "sample centre (0.02–0.6), slivers across a centre, corners on centres or 1/256 off = "
     "integer reference; zero-area triangles through a centre",
     "`test_raster.py::test_coverage_matches_exact_reference`, "
     "`test_raster.py::test_zero_area_triangles_cover_nothing`",
     "equal sets; nothing covered",
     lambda d: (suite_cell(d, "tests/test_raster.py::test_coverage_matches_exact_reference",
                           "covering a sample") + "; zero-area: "
                + suite_cell(d, "tests/test_raster.py::test_zero_area_triangles_cover_nothing",
                             "a segment, not a point"))),
    ("**huge triangles** (corners 1e3 to 1e9 samples off screen, built so that an edge "
     "crosses the screen: all three far, one edge through a point on screen; one or two "
     "corners on screen; a corner on a centre or 1/256 off; slivers up to 2e9 long, "
     "0.025–0.07 wide across a centre) through the full `clip_triangles` + `rasterize` path",
     "`test_robustness_coverage.py::test_huge_triangles_through_clip_and_raster_match_the_exact_"
     "reference`",
     "(a) fragments = integer reference of the clipped pieces, exactly; (b) no sample hit "
     "twice; (c) = exact rational coverage of the unclipped triangle on every sample outside "
     "the snap band; (d) every corner within the guard band + 1 sample",
     lambda d: (suite_cell(d, "tests/test_robustness_coverage.py::test_huge_triangles_through_clip_and_"
                              "raster_match_the_exact_reference", "covering the screen partly")
                + ". " + sweep_cell(d, "huge", "covering the screen partly") + "; "
                + _e12(d))),
    ("any vertex order (all six) and either winding",
     "`test_vertex_order_and_winding_do_not_change_coverage`",
     "all six orders hit exactly the reference's samples; with culling exactly one winding "
     "draws",
     lambda d: suite_cell(d, "tests/test_robustness_coverage.py::test_vertex_order_and_winding_do_not_"
                             "change_coverage", "covering a sample")),
    ("shared edges at any sub-pixel offset, rotation, start corner, diagonal and winding",
     "`test_shared_edge_once_for_any_offset_rotation_order_and_winding` (+ the fixed "
     "rotations of `test_raster.py`)",
     "no double hit; union = the two references",
     lambda d: suite_cell(d, "tests/test_robustness_coverage.py::test_shared_edge_once_for_any_offset_"
                             "rotation_order_and_winding")),
    ("a mesh of jittered cells (many edge directions) over the screen",
     "`test_jittered_mesh_covers_each_sample_exactly_once`",
     "every sample exactly once",
     lambda d: suite_cell(d, "tests/test_robustness_coverage.py::test_jittered_mesh_covers_each_sample_"
                             "exactly_once")),
    ("the same positive w on every corner",
     "`test_raster.py::test_coverage_is_invariant_under_scaling_w`",
     "equal",
     lambda d: suite_cell(d, "tests/test_raster.py::test_coverage_is_invariant_under_scaling_w",
                          "covering a sample")),
    ("**a different positive w per corner**",
     "`test_coverage_is_invariant_under_a_positive_w_per_vertex`",
     "equal for powers of two always; for any w in [1e-3, 1e6] unless a corner lies within "
     "1e-6 of a rounding tie of the 1/256 grid",
     lambda d: suite_cell(d, "tests/test_robustness_coverage.py::test_coverage_is_invariant_under_a_"
                             "positive_w_per_vertex", "covering a sample")),
    ("corners exactly on sample centres and moved 1/256 in x, y or both, all vertex orders",
     "`test_corners_on_sample_centres_and_a_step_off`",
     "= integer reference",
     lambda d: suite_cell(d, "tests/test_robustness_coverage.py::test_corners_on_sample_centres_and_a_"
                             "step_off")),
    ("flat top / flat bottom exactly on a centre row, and 1/256 above / below",
     "`test_flat_top_exactly_on_and_a_step_off_a_centre_row`, `test_flat_bottom_…`",
     "top row in at 0 and -1/256, out at +1/256; bottom row out at 0 and -1/256, in at +1/256",
     lambda d: (suite_cell(d, "tests/test_robustness_coverage.py::test_flat_top_exactly_on_and_a_step_"
                              "off_a_centre_row") + "; "
                + suite_cell(d, "tests/test_robustness_coverage.py::test_flat_bottom_exactly_on_and_a_"
                                "step_off_a_centre_row"))),
    ("vertical edges exactly on a centre column, and 1/256 left / right",
     "`test_vertical_edges_exactly_on_and_a_step_off_a_centre_column`",
     "left column in at 0 and -1/256, out at +1/256; right the opposite; halves disjoint",
     lambda d: suite_cell(d, "tests/test_robustness_coverage.py::test_vertical_edges_exactly_on_and_a_"
                             "step_off_a_centre_column")),
]


def _e12(d):
    g = d.get("sweeps", {}).get("guard_band")
    if g is None:
        return _missing("guard band figures")
    return f"{sci(g['e12_corner_past_guard_band'])} for a 1e12-sample triangle"


def _rows(d, spec):
    return table(["what", "test", "bound", "measured"],
                 [[what, test, bound, cell(d)] for what, test, bound, cell in spec],
                 right_from=99)


def section_coverage(d):
    return _rows(d, COVERAGE)


OVERDRAW = [
    ("fan of 3–40 triangles around a random visible point, in a plane facing the eye or tilted",
     "`test_fan_around_a_random_point_gives_one_fragment_per_pixel`",
     "fragments = 1 at every pixel",
     lambda d: suite_cell(d, "tests/test_robustness_coverage.py::test_fan_around_a_random_point_gives_"
                             "one_fragment_per_pixel")),
    ("fan centred off screen: 1e4–1e9 away in the plane z = −5 (guard band); behind the eye "
     "in the plane y + z = −5 (near plane); and both (centre ~1e6 behind and aside); one "
     "spoke forced through the screen",
     "`test_fan_centred_off_screen_is_clipped_and_gives_one_fragment_per_pixel`",
     "fragments = 1 at every pixel",
     lambda d: suite_cell(d, "tests/test_robustness_coverage.py::test_fan_centred_off_screen_is_"
                             "clipped_and_gives_one_fragment_per_pixel")),
]


def section_overdraw(d):
    return _rows(d, OVERDRAW)


def _headroom(d):
    g = d.get("sweeps", {}).get("guard_band")
    if g is None:
        return _missing("guard band figures")
    once = g["e12_triangle_fragments"] == [1, 1]
    return (f"largest term {g['largest_edge_term_over_2_60']:.1f}·2^60, "
            f"{g['int64_max_over_largest_edge_term']:.1f} times below int64's limit; the "
            f"1e12-sample triangle: {g['e12_triangle_pieces']} pieces, "
            + ("every sample once" if once else f"fragments {g['e12_triangle_fragments']}")
            + f", corners {sci(g['e12_corner_past_guard_band'])} past 2^21; "
            + suite_cell(d, "tests/test_robustness_clip.py::test_guard_band_limits_and_int64_"
                            "headroom"))


CLIPPING = [
    ("nothing behind the eye: corners with w < 0 whose x/w, y/w land on screen",
     "`test_nothing_behind_the_eye_is_drawn` (+ `test_clip.py::test_behind_the_eye_is_dropped`)",
     "no piece, no fragment",
     lambda d: (suite_cell(d, "tests/test_robustness_clip.py::test_nothing_behind_the_eye_is_drawn")
                + "; " + suite_cell(d, "tests/test_clip.py::test_behind_the_eye_is_dropped"))),
    ("nothing behind the eye, pipeline: a fan behind the camera seen from both sides; a "
     "triangle straddling the eye's plane",
     "`test_nothing_behind_the_eye_is_drawn_through_the_pipeline`",
     "0 fragments; the straddling plane only above its horizon, once",
     lambda d: suite_cell(d, "tests/test_robustness_clip.py::test_nothing_behind_the_eye_is_drawn_"
                             "through_the_pipeline")),
    ("**near, far and guard band**: one corner in view, the edges from it at 0.2 to π − 0.2 "
     "to each other on screen, one more corner in view and one outside or two outside: "
     "behind the near plane (or the eye), past far, or beyond the guard band, up to 1e9 "
     "camera-space units away",
     "`test_near_far_and_guard_band_clipping_match_the_exact_reference`",
     "as for huge triangles: pieces = integer reference, no double hit, = exact rational "
     "reference (exact near/far clipping, no guard band) outside the snap band",
     lambda d: (suite_cell(d, "tests/test_robustness_clip.py::test_near_far_and_guard_band_"
                              "clipping_match_the_exact_reference",
                           "cut by a plane and still covering a sample")
                + ". " + sweep_cell(d, "clipping", "cut by a plane and still covering a sample"))),
    ("the clipper against its plain-Python twin: one corner inside, one outside a plane, the "
     "third anywhere",
     "`test_clip.py::test_clipping_matches_the_twin`",
     "the same pieces",
     lambda d: suite_cell(d, "tests/test_clip.py::test_clipping_matches_the_twin",
                          "cut and leaving something")),
    ("guard band limits, int64 headroom, a 1e12-sample triangle",
     "`test_guard_band_limits_and_int64_headroom`",
     "bound < 2^62; covers the screen once; corners ≤ 2^21 + 1",
     _headroom),
]


def section_clipping(d):
    return _rows(d, CLIPPING)


def section_near_plane(d):
    sweeps = d.get("sweeps", {}).get("near_plane_magnitudes")
    test = suite_cell(d, "tests/test_robustness_clip.py::test_near_plane_clipping_stays_exact_for_"
                         "corners_1e15_away")
    if sweeps is None:
        return f"`test_near_plane_clipping_stays_exact_for_corners_1e15_away`: {test}."
    per = sweeps[0]["triangles"]
    wrong = sum(s["wrong"] for s in sweeps)
    undefined = sum(s.get("reference_undefined", 0) for s in sweeps)
    lo, hi = sweeps[0]["exponent"], sweeps[-1]["exponent"] + 1
    detail = ("0 wrong at every magnitude" if not wrong else "wrong: " + ", ".join(
        f"{s['wrong']} at 1e{s['exponent']}" for s in sweeps if s["wrong"]))
    if undefined:
        detail += f" ({undefined} whose float64 corner itself lost the near term: not compared)"
    return (f"`test_near_plane_clipping_stays_exact_for_corners_1e15_away` (40 triangles at "
            f"1e15–1e16, near = 0.5, all as the exact reference says outside the snap band): "
            f"{test}. Sweeps of {per} such triangles in every decade from 1e{lo} to 1e{hi}: "
            f"{detail}.")


def _interp(d, key, fmt=sci):
    i = d.get("interpolation")
    if i is None or key not in i:
        return _missing("interpolation figures")
    return fmt(i[key])


def _bound(d):
    i = d.get("interpolation", {})
    return sci(i["bound"], 0) if "bound" in i else "–"


def _depth_key(d):
    k = d.get("interpolation", {}).get("depth_key")
    if k is None:
        return _missing("the depth-key sweep")
    return (f"worst relative error {sci(k['relative'])} over {count(k['samples'])} samples of "
            f"{count(k['triangles'])} triangles")


def _depth_order(d):
    o = d.get("interpolation", {}).get("depth_order")
    if o is None:
        return _missing("the depth-order figures")
    return f"{count(o['pixels_checked'])} pixels checked, {o['pixels_wrong']} wrong"


def _affine(d):
    i = d.get("interpolation", {})
    if "affine_row" not in i:
        return _missing("interpolation figures")
    row, col = i["affine_row"], i["affine_column"]
    return (f"{sci(row)} both" if sci(row) == sci(col)
            else f"row {sci(row)}, column {sci(col)}") + (
        f" (half an ulp of 1.0 in float32 is {sci(2.0 ** -25)})")


INTERPOLATION = [
    ("16384-sample span, affine, step 1/16384 (dyadic: float32 adds it exactly)",
     "`test_raster.py::test_long_span_does_not_drift`", _bound,
     lambda d: _interp(d, "dyadic_span")),
    ("**16384-sample span and 16384-row column, affine, step 1/16383.30078125** (rounded "
     "every sample)",
     "`test_affine_16384_sample_span_and_column_do_not_drift[row/column]`", _bound, _affine),
    ("**16384-sample span, perspective-correct, w from 1 to 100**",
     "`test_perspective_correct_span_of_16384_samples_does_not_drift`",
     lambda d: f"{_bound(d)} relative on 1/w, {_bound(d)} absolute on b1",
     lambda d: (f"1/w: {_interp(d, 'perspective_span_inverse_w_relative')} relative; b1: "
                f"{_interp(d, 'perspective_span_b1')}")),
    ("depth key 1/w (float32) on random perspective triangles, w in [0.1, 1000]",
     "(sweep; `test_raster.py::test_perspective_correct_interpolation` asserts 1e-5·max 1/w "
     "for w in [0.1, 50])",
     lambda d: "—", _depth_key),
    ("**two surfaces 1e-4 of the depth range apart stay ordered**: planes facing the eye and "
     "tilted (depth varying across the view), at near, mid and just before far, for (near, "
     "far) = (0.1, 1000), (1e-3, 1e6), (1, 2), drawn in both orders",
     "`test_surfaces_1e4_of_the_depth_range_apart_keep_their_order` (18 cases × 2 orders)",
     lambda d: "the nearer colour at every pixel where both are rasterized: red exactly 1 "
               "(k_d = 1, N·L = 1; 1e-6), green and blue 0",
     _depth_order),
]


def section_interpolation(d):
    return table(["what", "test", "bound", "measured"],
                 [[what, test, bound(d), cell(d)] for what, test, bound, cell in INTERPOLATION],
                 right_from=99)


def section_depth_margin(d):
    k = d.get("interpolation", {}).get("depth_key")
    if k is None:
        return _missing("the depth-key sweep")
    return (f"The depth key's error is {sci(k['relative'])} relative (the sweep above), "
            f"{sig(1e-4 / k['relative'])} times smaller than that.")


def _hard(d):
    h = d.get("shading", {}).get("hard_cases")
    if h is None:
        return _missing("the hard-case figures")
    pixels = sorted(set(h["pixels_checked"]))
    pixels = f"{pixels[0]} pixels each" if len(pixels) == 1 else f"{pixels[0]}–{pixels[-1]} pixels"
    e, r = h["error"], h["error_over_tolerance"]
    depth = ("depth exactly 3" if h["depth_error"] == 0
             else f"depth within {sci(h['depth_error'])} of 3")
    return (f"{h['renders']} renders, {pixels}: {h['non_finite']} non-finite; colour error ≤ "
            f"{sci(e['flat'])} flat ({sig(r['flat'])} of its bound), {sci(e['phong'])} Phong "
            f"({sig(r['phong'])}), {sci(e['gouraud'])} Gouraud ({sig(r['gouraud'])}); "
            f"Gouraud with attenuation [0,0,1]: at least {sci(h['gouraud_infinite_attenuation_min'])}; "
            f"{depth}")


def _normals(d):
    z = d.get("shading", {}).get("zero_normals")
    if z is None:
        return _missing("the zero-normal figures")
    others = max(v for k, v in z["error"].items() if k != "gouraud cancelling")
    pixels = sorted(set(z["pixels_checked"]))
    return (f"{z['renders']} renders, {spread_int(pixels)} pixels each: {z['non_finite']} "
            f"non-finite; error ≤ {sci(others)}, Gouraud cancelling "
            f"{sci(z['error']['gouraud cancelling'])}")


def spread_int(values):
    return str(values[0]) if len(values) == 1 else f"{values[0]}–{values[-1]}"


def _twin(d):
    k = d.get("suite", {}).get("test_kernel_matches_twin")
    if k is None:
        return _missing("the kernel-twin figures")
    return (f"{k['examples']} examples ({k['left_out']} more left out at a branch's knife "
            f"edge): largest error {sig(k['largest_over_bound'])} of its bound, median "
            f"{sig(k['median_over_bound'])}; "
            + suite_cell(d, "tests/test_shade.py::test_kernel_matches_twin"))


def _scale(d):
    s = d.get("shading", {}).get("scale")
    if s is None:
        return _missing("the scale figures")
    tested = [r for r in s["scales"] if r["tested"]]
    extra = [r for r in s["scales"] if not r["tested"]]
    parts = [f"{sci(r['scale'], 0)}: max diff {sci(r['max_diff'])} "
             f"({count(r['pixels_differing'])} of {count(s['pixels'])} pixels differ at all, "
             f"{r['pixels_over_1e-5']} by more than 1e-5)" for r in tested]
    changes = sum(r["coverage_changes"] + r["fragment_changes"] for r in tested)
    text = "; ".join(parts) + (f"; {changes} coverage or fragment changes; depth "
                               + " and ".join(sci(r["depth_relative"]) for r in tested)
                               + " relative")
    if extra:
        text += (". Not in the test: " + ", ".join(sci(r["scale"], 0) for r in extra)
                 + f" give at most {sci(max(r['max_diff'] for r in extra))}, "
                 f"{sum(r['coverage_changes'] for r in extra)} coverage changes")
    return text


def _scale_bound(d):
    s = d.get("shading", {}).get("scale", {})
    b = sci(s["bound"], 0) if "bound" in s else "–"
    return (f"max abs difference of any channel ≤ {b}; alpha and fragments identical at every "
            f"pixel; depth/s within 1e-5 relative")


SHADING = [
    ("a mesh file with faces that cancel (zero-length averaged normals), zero-area (collinear "
     "and repeated corner), a 1e-9 sliver, duplicated vertices, a 179.99° fold; a point light "
     "exactly at a vertex (distance 0) with attenuation [1,0,0] and [0,0,1], a spot exactly at "
     "a vertex with exponent 1e6, a light behind the surface (N·L < 0), one grazing it "
     "(R·V < 0); shininess 0, 1e4, 1e6; Phong and Blinn; flat, Gouraud, Phong; culled and "
     "two-sided; 1 and 4 samples; smooth and faceted normals",
     "`test_shading_of_the_hard_cases_stays_finite` (6 × 12 renders)",
     lambda d: ("every value finite; at every pixel farther than 0.01 px from the visible "
                "triangle's edges: fragments exactly 2 culled / 3 two-sided inside, 0 outside, "
                "alpha 1 / 0, depth 3 (3e-6), normal exactly +z; colour the formula's: flat "
                "0.08 + 0.64·N·L + [n = 0] at the centroid, Phong the same per sample, Gouraud "
                "the barycentric blend of the vertex colours with the head-on lights at two "
                "vertices, to 2e-6 relative (Gouraud: + slope/512 per sample for snapping); "
                "Gouraud with attenuation [0,0,1] (A = 1/0 at those vertices): finite and "
                "> 1e20"),
     _hard),
    ("normals handed to the kernels zero, NaN, and opposite at the ends of an edge",
     "`test_zero_and_cancelling_vertex_normals_stay_finite` (3 modes × 3)",
     lambda d: ("finite; coverage exactly the quad's (0.01 px); colour 0.64·max(n_z, 0) of the "
                "normal each mode uses: flat 0.64; zero/NaN: Gouraud 0, Phong 0.64 (the face "
                "normal); cancelling: Gouraud 0.64·\\|x+y\\|/4, Phong 0.64 where \\|x+y\\| > 2 "
                "and 0 inside; 2e-6 (Gouraud: + 1.2e-4 for snapping)"),
     _normals),
    ("0^0 = 1; a light exactly at the point with n = 0, 1e4, 1e6, Phong and Blinn",
     "`test_shade.py::test_shininess_zero_is_a_constant_highlight`, "
     "`test_light_at_the_point_is_head_on_for_any_exponent`",
     lambda d: "head-on: A·(0.64 + 1) (1e-6 relative), A = 1/c; off-axis (N·V)^n, (N·H)^n",
     lambda d: (suite_cell(d, "tests/test_shade.py::test_shininess_zero_is_a_constant_highlight")
                + "; " + suite_cell(d, "tests/test_shade.py::test_light_at_the_point_is_head_"
                                       "on_for_any_exponent"))),
    ("the illumination kernel against its float64 twin: shininess continuous to 1e4, points "
     "up to 1e6 from the origin, lights grazing, 1e-6 from the point or at it, views grazing "
     "or near the mirror direction",
     "`test_shade.py::test_kernel_matches_twin`",
     lambda d: ("per example, from a running error analysis of the kernel's float32 "
                "operations (in the test's comment)"),
     _twin),
    ("**the same scene scaled by 1e-4 and 1e5** (camera, clip planes, lights, objects; "
     "attenuation l, q by 1/s, 1/s²); 64×48, 4 samples, phong / gouraud / flat objects, "
     "point + spot + directional lights",
     "`test_the_same_scene_scaled_gives_the_same_image[1e-4, 1e5]`",
     _scale_bound, _scale),
]


def section_shading(d):
    return table(["what", "test", "bound", "measured"],
                 [[what, test, bound(d), cell(d)] for what, test, bound, cell in SHADING],
                 right_from=99)


def section_large_values(d):
    return ("`test_a_large_finite_exposure_gives_a_finite_image`: "
            + suite_cell(d, "tests/test_robustness_shading.py::test_a_large_finite_exposure_gives_a_"
                            "finite_image")
            + "; `test_finite_values_beyond_float32_give_a_finite_image_or_a_scene_error`: "
            + suite_cell(d, "tests/test_robustness_shading.py::test_finite_values_beyond_float32_give_a_"
                            "finite_image_or_a_scene_error") + ".")


DETERMINISM = [
    ("thread counts, in one process",
     "`test_pipeline.py::test_image_is_identical_for_any_thread_count` (1/2/1)",
     "identical bytes",
     lambda d: suite_cell(d, "tests/test_pipeline.py::test_image_is_identical_for_any_thread_"
                             "count")),
    ("**five separate processes** (`python -m cli render … --threads 1, 2, 3, 4, 2`, "
     "`NUMBA_NUM_THREADS=4`, 64×48, 4 samples, three shading modes, depth + normal + "
     "fragments AOVs) writing EXR files",
     "`test_identical_pixel_bytes_for_any_thread_count_and_across_processes`",
     "the pixel data read back (9 float channels) identical bytes; `--stats` reports the "
     "thread count asked for",
     lambda d: suite_cell(d, "tests/test_robustness_determinism.py::test_identical_pixel_bytes_for_any_"
                             "thread_count_and_across_processes")),
]


def section_determinism(d):
    return _rows(d, DETERMINISM)


def section_plain_python(d):
    p = d.get("plain_python")
    if p is None:
        return _missing("the plain-Python figures")
    largest = max(p["largest_difference"].values())
    arrays = ("**every array bit-identical** (largest difference 0)" if largest == 0
              else f"largest difference {sci(largest)} (tolerance {sci(p['tolerance'])}), the "
                   f"exact arrays ({', '.join(p['exact_keys'])}) "
                   + ("identical" if all(p['largest_difference'][k] == 0
                                         for k in p['exact_keys']) else "**differing**"))
    run = d.get("runs", {}).get("plain_python", {})
    return (f"Measured: {arrays}; the subset, {p['subset_functions']} test functions, "
            f"{p['subset_passed']} tests: `{p['subset_summary']}` "
            f"({generated.load_note(run.get('load_average_at_start'))}). The suite's own "
            "run: " + suite_cell(d, "tests/test_robustness_determinism.py::test_kernels_agree_with_their_"
                                    "plain_python_execution") + ".")


def section_bad_input(d):
    b = d.get("bad_input")
    if b is None:
        return _missing("the bad-input figures")
    name = "tests/test_bad_input.py::test_bad_input_is_one_error_line_exit_2_and_nothing_lost"
    t = _test(d, name)
    run = d.get("runs", {}).get("bad_input", {})
    refusals = ", ".join(
        f"`{' '.join(r['args'])}`: {sig(r['median_s'] * 1e3)} ms" for r in b["refusal"])
    validate = suite_cell(d, "tests/test_bad_input.py::test_validate_refuses_everything_"
                             "render_refuses")
    return (f"`tests/test_bad_input.py::test_bad_input_is_one_error_line_exit_2_and_nothing_"
            f"lost`: {b['cases']} cases through the CLI (CliRunner), "
            + (suite_cell(d, name) if t else _missing("its run"))
            + f"; the same cases through `validate`: {validate}. A frame too large for the "
            f"memory is refused before any allocation, in (median of "
            f"{b['refusal'][0].get('runs', '–')} runs through CliRunner, "
            f"{generated.load_note(run.get('load_average_at_start'))}) {refusals}.")


def section_fuzz(d):
    suite = d.get("suite", {}).get("test_fuzzed_documents_render_or_exit_2_with_one_error_line")
    sweep = d.get("bad_input", {}).get("fuzz")
    if suite is None or sweep is None:
        return _missing("the fuzz figures")

    def outcomes(r, failure=None):
        o = r["outcomes"]
        rendered, refused = o.get("exit 0", 0), o.get("exit 2", 0)
        other = r["examples"] - rendered - refused
        return (f"{count(rendered)} rendered ({share(rendered, r['examples'])}), "
                f"{count(refused)} exit 2, "
                + ("nothing else" if not other and not failure
                   else f"**{other} other: {failure}**"))
    test = suite_cell(d, "tests/test_bad_input.py::test_fuzzed_documents_render_or_exit_2_"
                         "with_one_error_line")
    limit = f"{sweep['limit']:.0e}".replace("e+", "e")
    return (f"{suite['examples']} examples in the suite ({test.split()[-1]}): "
            f"{outcomes(suite)}; an extra "
            f"run of {count(sweep['examples'])} examples: {outcomes(sweep, sweep['failure'])}. "
            f"Numbers reach ±{limit}, exposures ±{sweep['max_exposure']:g} and text any "
            f"character.")


def section_selftest(d):
    s = d.get("selftest")
    if s is None:
        return _missing("the selftest figures")
    m = s.get("machine", {})
    load = generated.load_note(m.get("load_average"))
    return (f"`shadeline selftest`, {len(s['cases'])} cases, run by `make robustness` "
            f"({m.get('cpus', '–')} cores, {m.get('threads', '–')} threads, {load}), warm:\n\n"
            "```\n" + s["table"].rstrip() + "\n```\n\n"
            f"The whole command took {s['command_seconds']:.1f} s; the run before it, which "
            f"loaded the kernels from Numba's cache (or compiled them), "
            f"{s['first_command_seconds']:.1f} s.")


SECTIONS = {"source": section_source, "coverage": section_coverage,
            "overdraw": section_overdraw, "clipping": section_clipping,
            "near-plane": section_near_plane, "interpolation": section_interpolation,
            "depth-margin": section_depth_margin, "shading": section_shading,
            "large-values": section_large_values, "determinism": section_determinism,
            "plain-python": section_plain_python, "bad-input": section_bad_input,
            "fuzz": section_fuzz, "selftest": section_selftest}

#: the page, for bench/docs.py (`make docs`)
PAGE = generated.Page("docs/ROBUSTNESS.md", PREFIX, SECTIONS, load)


if __name__ == "__main__":
    sys.exit(generated.main([PAGE]))
