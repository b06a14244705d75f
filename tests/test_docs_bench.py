"""docs/BENCHMARKS.md states what the committed bench JSON says, and nothing else measured.

bench/report.py renders every table and figure of the page from the committed JSON (for each
bench, bench/NAME.json, else bench/NAME-quick.json) into its marked sections; these tests
render them again and compare, check that the prose around them and the README's speed
paragraph state no measured figure by hand, and check issue 8's targets against their limits
on constructed runs.
"""
import copy
import importlib
import json
import re
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
BENCH = ROOT / "bench"
sys.path.insert(0, str(BENCH))
report = importlib.import_module("report")
targets = importlib.import_module("targets")

DOC = (ROOT / "docs" / "BENCHMARKS.md").read_text()

#: a measured figure: a number with a unit of time, size or share, or a ratio (2.1×; not
#: the × of 1920 × 1080)
FIGURE = re.compile(r"(?<![\w.\-])\d[\d,.]*\s?(?:ms|µs|us|s|kB|MB|GB|%)(?![\w])"
                    r"|(?<![\w.])\d[\d,.]*\s?×(?!\s?\d)")


def prose(text):
    """The text outside the generated sections and the code blocks."""
    text = report.MARKER.sub("", text)
    return re.sub(r"```.*?```", "", text, flags=re.S)


def committed():
    return report.sources(str(BENCH))


def test_the_page_is_what_the_committed_json_renders():
    expected = report.expected_doc(DOC, str(BENCH))
    if expected != DOC:
        import difflib
        diff = "".join(list(difflib.unified_diff(DOC.splitlines(True), expected.splitlines(True),
                                                 "docs/BENCHMARKS.md", "rendered", n=1))[:60])
        pytest.fail("docs/BENCHMARKS.md differs from the committed bench JSON; run "
                    f"`python bench/report.py`:\n{diff}")


def test_every_section_is_marked_once_and_a_stray_marker_is_refused():
    keys = [m.group("key") for m in report.MARKER.finditer(DOC)]
    assert sorted(keys) == sorted(report.SECTIONS)
    sections = report.render_sections(committed())
    with pytest.raises(ValueError, match="missing"):
        report.fill(DOC.replace("<!-- bench:frames -->", "<!-- bench:framez -->"), sections)
    twice = DOC + "\n<!-- bench:summary -->\n<!-- /bench:summary -->\n"
    with pytest.raises(ValueError, match="repeated"):
        report.fill(twice, sections)


def test_the_figure_pattern_catches_figures_and_passes_sizes():
    caught = ["takes 50 ms", "0.71 s warm", "2.1× faster", "25 % smaller", "137 kB", "7.5 µs",
              "1,134 ms"]
    passed = ["1920 × 1080", "subdivisions 3 to 8", "81,920 triangles", "33 MP", "16-bit PNGs",
              "[−1, 2]", "x_s"]
    assert all(FIGURE.search(t) for t in caught), [t for t in caught if not FIGURE.search(t)]
    assert not any(FIGURE.search(t) for t in passed), [t for t in passed if FIGURE.search(t)]


def test_no_measured_figure_is_written_by_hand():
    found = FIGURE.findall(prose(DOC))
    assert not found, f"docs/BENCHMARKS.md's prose states figures no script prints: {found}"
    readme = (ROOT / "README.md").read_text()
    speed = readme[readme.index("- **Speed**"):readme.index("- **Accuracy**")]
    assert not FIGURE.findall(speed), FIGURE.findall(speed)


def test_the_stored_targets_are_the_ones_their_data_gives():
    # Each bench stores its targets; a stored value that its own data no longer gives was
    # edited by hand (a target reworded or added since the run is not compared).
    srcs = committed()
    assert srcs, "no bench JSON committed"
    compared = 0
    for name, src in srcs.items():
        now = {r["target"]: r["value"] for r in targets.evaluate(name, src["data"])}
        for stored in src["data"].get("targets", []):
            if stored["target"] in now:
                assert stored["value"] == now[stored["target"]], (src["path"], stored)
                compared += 1
    assert compared or not any("targets" in s["data"] for s in srcs.values())


def test_full_files_come_before_quick_ones_and_absent_ones_say_so(tmp_path):
    quick = {"bench": "mesh", "marker": "quick"}
    (tmp_path / "mesh-quick.json").write_text(json.dumps(quick))
    got = report.sources(str(tmp_path))
    assert set(got) == {"mesh"} and got["mesh"]["quick"] and got["mesh"]["path"] == \
        "bench/mesh-quick.json"
    (tmp_path / "mesh.json").write_text(json.dumps({"bench": "mesh", "marker": "full"}))
    got = report.sources(str(tmp_path))
    assert got["mesh"]["data"]["marker"] == "full" and not got["mesh"]["quick"]
    assert report.sources(str(tmp_path), quick_only=True)["mesh"]["data"]["marker"] == "quick"
    sections = report.render_sections({})
    for key in ("frames", "compile", "effects", "write", "process", "batch"):
        assert "not measured yet" in sections[key], key


# --- the targets against their limits, on constructed runs ----------------------------------

def frame_row(shading="phong", cull="true", threads=2, frame=0.05, gl=0.05, **extra):
    return dict(section="shading", case="x", threads=threads, triangles=81920, width=1920,
                height=1080, frame_s=frame, gl_frame_s=gl,
                params=dict(shading=shading, cull=cull, subdivisions=6), **extra)


@pytest.mark.parametrize("frame, gl, passed", [(0.045, 0.05, True), (0.05, 0.05, True),
                                               (0.0501, 0.05, False), (0.2, 0.05, False)])
def test_a_phong_frame_passes_at_most_as_slow_as_llvmpipe(frame, gl, passed):
    rows = targets.evaluate("results", {"rows": [frame_row(frame=frame, gl=gl)]})
    frame_targets = [r for r in rows if r["target"].startswith("frame")]
    assert len(frame_targets) == 1
    assert frame_targets[0]["value"] == pytest.approx(frame / gl)
    assert frame_targets[0]["passed"] is passed


def test_only_phong_rows_at_two_threads_measured_once_are_targets():
    rows = [frame_row(shading="flat", gl=None), frame_row(threads=1, frame=1.0),
            frame_row(frame=1.0, same_as="triangles: subdivisions 6"),
            frame_row(cull="false", frame=0.04), frame_row(gl=None)]
    got = [r for r in targets.evaluate("results", {"rows": rows, "gl_skipped": "no GL"})
           if r["target"].startswith("frame")]
    assert [(("two-sided" in r["target"]), r["passed"]) for r in got] == [(True, True),
                                                                          (False, None)]
    assert "no GL" in got[1]["measured"]


def test_the_whole_process_limits_are_one_and_one_point_three():
    cases = [dict(width=1920, height=1080, triangles=81920, shadeline_s=1.05, gl_s=1.0),
             dict(width=640, height=480, triangles=20480, shadeline_s=1.25, gl_s=1.0),
             dict(width=800, height=600, triangles=5, shadeline_s=9.0, gl_s=1.0)]
    got = [r for r in targets.evaluate("results", {"process": {"cases": cases}})
           if r["target"].startswith("whole")]
    assert [(r["limit"], r["passed"]) for r in got] == [(1.0, False), (1.3, True)]
    assert got[1]["value"] == pytest.approx(1.25)


def test_compile_targets_take_first_run_minus_warm_and_skip_shading_modes():
    data = dict(cold=dict(seconds=4.9, warm_s=0.8),
                variants=[dict(name="fog", kind="effect", first_s=3.5, warm_s=0.8,
                               compile_s=2.7),
                          dict(name="shadows", kind="effect", first_s=4.0, warm_s=0.8,
                               compile_s=3.2),
                          dict(name="flat", kind="shading", first_s=9.0, warm_s=0.8,
                               compile_s=8.2)],
                cost_cold=dict(seconds=20.5))
    got = targets.evaluate("compile", data)
    assert [(r["value"], r["passed"]) for r in got] == [(4.9, True), (2.7, True), (3.2, False),
                                                        (20.5, False)]
    assert targets.evaluate("compile", dict(cold=None, variants=[], cost_cold=None,
                                            cost_skipped="not run"))[-1]["passed"] is None


def test_the_png_target_is_the_shipped_row_over_openimageio_defaults():
    rows = [dict(row="OpenImageIO, defaults, straight alpha", median_s=0.2),
            dict(row="write_image, filter none", median_s=0.25),
            dict(row="write_image, level 1", median_s=0.1)]
    data = dict(shipped=dict(row="write_image, filter none"),
                frames=[dict(scene="scenes/default.toml", size="1920x1080", rows=rows)])
    got, = targets.evaluate("write", data)
    assert got["value"] == pytest.approx(1.25) and got["passed"] is False


def test_normals_count_only_at_one_point_three_million_triangles():
    small = dict(normals=dict(triangles=327680, median_s=0.1, min_s=0.1, max_s=0.1))
    big = dict(normals=dict(triangles=1310720, median_s=0.45, min_s=0.4, max_s=0.6))
    pick = [r for r in targets.evaluate("results", small) if "normals" in r["target"]]
    assert pick[0]["passed"] is None
    pick = [r for r in targets.evaluate("results", big) if "normals" in r["target"]]
    assert pick[0]["passed"] is True and pick[0]["value"] == 0.45


# --- the figures on the page are the JSON's --------------------------------------------------

def test_a_changed_frame_changes_the_page_where_it_is_shown():
    srcs = committed()
    if "results" not in srcs:
        pytest.skip("no results JSON committed")
    changed = copy.deepcopy(srcs)
    row = next((r for r in changed["results"]["data"]["rows"] if r["threads"] == 2
                and r["params"]["shading"] == "phong" and not r.get("same_as")), None)
    if row is None:
        pytest.skip("no Phong row at 2 threads in the committed results")
    row.update(frame_s=0.012345, frame_min_s=0.011, frame_max_s=0.0139, gl_frame_s=0.024690,
               gl_min_s=0.02, gl_max_s=0.03)
    frames = report.section_frames(changed)
    assert "12.3 [11.0–13.9]" in frames and "0.50" in frames
    summary = report.section_summary(changed)
    assert "12.3 ms / 24.7 ms | 0.50× | **pass**" in summary
    assert report.section_frames(srcs) != frames


def bands_row(size, seconds, peak_gib=0.5, bands=1):
    return dict(size=size, pixels=size * size, wall_s=seconds, pixels_per_s=size * size / seconds,
                peak_rss_bytes=int(peak_gib * 2 ** 30), bands=bands)


def test_the_large_image_targets_take_the_32768_row_against_the_4096_one():
    # 64 times the pixels in 80 times the time: 1.25x the 4096² row's seconds per pixel.
    rows = [bands_row(4096, 4.0), bands_row(8192, 16.0), bands_row(32768, 320.0, 1.9, 342)]
    memory, throughput, linear = targets.evaluate("bands", {"rows": rows})
    assert memory["value"] == pytest.approx(1.9, abs=1e-9) and memory["passed"] is True
    assert "342 bands" in memory["measured"]
    assert throughput["value"] == pytest.approx(1.25) and throughput["passed"] is True
    assert 1.0 < linear["value"] < 1.1 and linear["passed"] is True
    rows[-1] = bands_row(32768, 340.0, 2.01, 342)
    memory, throughput, _ = targets.evaluate("bands", {"rows": rows})
    assert memory["passed"] is False and throughput["value"] == pytest.approx(1.328125)
    assert throughput["passed"] is False
    # Without the 32768² row (a --quick run) nothing is measured.
    quick = targets.evaluate("bands", {"rows": [bands_row(1024, 1.0), bands_row(4096, 3.0)]})
    assert [r["passed"] for r in quick] == [None, None, None]
    assert targets.limit_text(memory) == "<= 2.0 GiB" and targets.value_text(memory) == "2.01 GiB"
def batch_run(one=1.0, separate=10.0, sequence=0.011, bare=0.010, fps1=20.0, fps2=33.0,
              dask=30.0):
    def times(x):
        return dict(median_s=x, min_s=x, max_s=x, runs=[x])

    def rate(x):
        return dict(frames_per_second=x, min=x, max=x, runs=[x], whole_command_fps=x / 2)
    return dict(rounds=1,
                processes=dict(frames=12, size="320x240", triangles=5120,
                               one_process=times(one), separate_processes=times(separate),
                               ratio=one / separate),
                sequence=dict(frames=24, size="320x240", triangles=5120,
                              sequence=times(sequence), render_and_write=times(bare),
                              ratio=sequence / bare),
                workers=dict(scene="s", frames=24, threads={"1": times(0.02), "2": times(0.02)},
                             jobs_1=rate(fps1), jobs_2=rate(fps2), jobs_speedup=fps2 / fps1,
                             dask=rate(dask), dask_over_jobs_2=fps2 / dask, cluster="c"))


@pytest.mark.parametrize("kwargs, passed", [
    (dict(), [True, True, True, True]),
    (dict(one=4.0), [True, True, True, True]),                # 0.4: at the limit passes
    (dict(one=4.1), [False, True, True, True]),
    (dict(sequence=0.0121), [True, False, True, True]),       # past 1.2x
    (dict(fps2=31.0), [True, True, False, True]),             # 1.55x: short of 1.6x
    (dict(fps2=32.0), [True, True, True, True]),              # 1.6x: reaches it
    (dict(dask=24.0), [True, True, True, False]),             # --jobs 2 1.375x the cluster
])
def test_issue_9s_targets_against_their_limits(kwargs, passed):
    got = targets.evaluate("batch", batch_run(**kwargs))
    assert [r["passed"] for r in got] == passed
    assert [r["limit"] for r in got] == [0.4, 1.2, 1.6, 1.3]
    assert [r["at_least"] for r in got] == [False, False, True, False]
    assert targets.limit_text(got[2], "≤", "×") == "≥ 1.6×"
    assert targets.limit_text(got[3], "≤", "×") == "≤ 1.3×"


def test_the_batch_section_shows_the_run_and_unmeasured_rows_say_so():
    section = report.section_batch({"batch": dict(path="bench/batch.json", quick=False,
                                                  data=batch_run())})
    assert "| 0.10× |" in section and "--jobs 2: 33.0 [33.0–33.0]" in section
    data = batch_run()
    del data["workers"]["dask"], data["workers"]["dask_over_jobs_2"]
    data["workers"]["dask_skipped"] = "--no-dask"
    rows = targets.evaluate("batch", data)
    assert rows[3]["passed"] is None and rows[3]["measured"] == "--no-dask"
    assert "The Dask row: --no-dask" in report.section_batch(
        {"batch": dict(path="bench/batch.json", quick=False, data=data)})


def test_the_batch_section_says_single_threaded_bound_only_when_its_times_show_it():
    def section(data):
        return report.section_batch({"batch": dict(path="bench/batch.json", quick=False,
                                                   data=data)})
    same = batch_run()
    assert "does not speed it up: single-threaded-bound" in section(same)
    faster = batch_run()
    faster["workers"]["threads"]["2"] = dict(median_s=0.011, min_s=0.011, max_s=0.011,
                                             runs=[0.011])
    text = section(faster)
    assert "speeds it up 1.82×: not single-threaded-bound" in text
    assert "does not speed it up" not in text
# --- issue 12's targets (bench/bench_spectral.py) ---------------------------------------------

def spectral_run(bands=((0.1, 0.3),), rgb=((0.1, 0.1019, True),)):
    return dict(resolution=[960, 540], repeat=3, threads=2,
                bands=[dict(scene=f"s{i}.toml", triangles=20, medians={"3": a, "16": b},
                            frames={"3": [a], "16": [b]}, effects={"3": ["diffuse"],
                                                                    "16": ["diffuse", "spectral"]})
                       for i, (a, b) in enumerate(bands)],
                baseline=dict(commit="0123456789abcdef", chosen="the parent"),
                rgb=[dict(scene=f"r{i}.toml", medians=dict(before=a, now=b),
                          frames=dict(before=[a], now=[b]), identical=same,
                          effects=dict(before=["diffuse"], now=["diffuse"]))
                     for i, (a, b, same) in enumerate(rgb)])


def test_sixteen_bands_pass_at_most_three_times_the_rgb_frame():
    got = targets.evaluate("spectral", spectral_run(bands=((0.1, 0.3), (0.1, 0.31)), rgb=()))
    assert [(r["value"], r["passed"]) for r in got[:2]] == [
        (pytest.approx(3.0), True), (pytest.approx(3.1), False)]
    assert "16 bands / RGB" in got[0]["target"] and got[0]["limit"] == 3.0
    # Without the baseline the RGB target is there, not measured.
    assert got[2]["passed"] is None and got[2]["limit"] == 1.02


def test_rgb_frames_pass_at_most_two_percent_slower_than_before():
    got = targets.evaluate("spectral", spectral_run(
        bands=(), rgb=((0.1, 0.1019, True), (0.1, 0.1021, False))))
    assert [r["passed"] for r in got] == [True, False]
    assert targets.limit_text(got[0]) == "<= 1.02x" and targets.value_text(got[0]) == "1.019x"
    assert "(the images differ)" in got[1]["target"] and "differ" not in got[0]["target"]
    # The other targets keep their one place.
    assert targets.limit_text(dict(limit=1.2, unit="x")) == "<= 1.2x"


def test_the_spectral_section_shows_the_run():
    section = report.section_spectral({"spectral": dict(path="bench/spectral-quick.json",
                                                        quick=True, data=spectral_run(
                                                            rgb=((0.1, 0.1019, False),)))})
    assert "| **3.00** | spectral |" in section
    assert "| **1.019** | **no** |" in section and "`0123456789ab`, the parent" in section
    # One frame a side: no spread, so the ratio is within the target's margin.
    assert "spread over 0–0 % of their median" in section and "within the target's" in section
    noisy = spectral_run()
    noisy["rgb"][0]["frames"] = dict(before=[0.09, 0.1, 0.11], now=[0.1, 0.1019, 0.104])
    assert "not told from the noise" in report.section_spectral(
        {"spectral": dict(path="bench/spectral.json", quick=False, data=noisy)})
    assert "not measured yet" in report.section_spectral({})


def test_the_first_run_profile_lists_what_each_process_compiled_before_the_render_ended():
    profile = {"wall_s": 6.0, "processes": [
        {"role": "render", "ended_s": 5.0,
         "compiles": [["a", 0.5, 1.5], ["tiny", 1.5, 1.55], ["b", 2.0, 4.5]]},
        {"role": "warm-up", "ended_s": 9.0,
         "compiles": [["c", 0.8, 3.0], ["d", 4.0, 6.0], ["later", 5.5, 8.0]]}]}
    text = report.first_run_profile(profile)
    rows = [line.split("|")[1:-1] for line in text.splitlines()
            if line.strip().startswith("|") and "`" in line]
    got = [[cell.strip() for cell in row] for row in rows]
    # Sorted by start, the warm-up's clipped at the render's end, the short one and the one
    # begun after the end left out; the sums are of what each compiled up to the end.
    assert got == [["render", "`a`", "0.50", "1.50", "1.00"],
                   ["warm-up", "`c`", "0.80", "3.00", "2.20"],
                   ["render", "`b`", "2.00", "4.50", "2.50"],
                   ["warm-up", "`d`", "4.00", "5.00", "1.00"]]
    assert "ended at 5.00 s" in text
    assert "3.55 s of the render process and 3.20 s of the warm-up process" in text
