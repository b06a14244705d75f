"""Every figure in docs/ is one a script printed: the pages are what their committed JSON
renders, and the prose around the generated sections states no measured figure.

bench/sections.py is the mechanism (marked sections, one per figure-bearing table or
sentence); bench/docs.py lists the pages: docs/BENCHMARKS.md (bench/report.py, from
bench/*.json: also tests/test_docs_bench.py), docs/ACCURACY.md (bench/report_accuracy.py,
from docs/accuracy/) and docs/ROBUSTNESS.md (bench/report_robustness.py, from
docs/robustness.json). A bound a test asserts is a specification, not a measurement: where
the prose states one, it must be the test's constant (SPECIFICATIONS below).
"""
import copy
import importlib
import json
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "bench"))
sections = importlib.import_module("sections")
docs = importlib.import_module("docs")
report_accuracy = importlib.import_module("report_accuracy")
report_robustness = importlib.import_module("report_robustness")

PAGES = {page.doc: page for page in docs.PAGES}

#: a measured figure in prose: a number with a unit of time, size or share; a ratio (2.1×,
#: ÷3.7); a float written with a mantissa (4.4e-8, 6.1e-5); a decimal of two places or more
#: (0.83, 0.0028, 1.57); a count grouped in thousands (57,024; 271 181); "N of M";
#: "N times". Specifications are written without them (1e-5, 2^21, 1/256, 0.5, 22.5°).
FIGURE = re.compile(
    r"(?<![\w.\-])\d[\d,.]*\s?(?:ms|µs|us|s|kB|MB|GB|GiB|%)(?![\w])"
    r"|(?<![\w.])\d[\d,.]*\s?×(?!\s?\d)|÷\s?\d"
    r"|(?<![\w.])\d+\.\d+e[-−+]?\d+"
    r"|(?<![\w.])\d+\.\d{2,}"
    r"|(?<![\w.])\d{1,3}(?:[, ]\d{3})+(?![\w.])"
    r"|(?<![\w.])\d+ of \d+"
    r"|(?<![\w.])\d[\d.]* times\b")

#: bounds the prose states, each a test's constant: (page, the text as the page has it,
#: the constant it states)
SPECIFICATIONS = [
    ("docs/ROBUSTNESS.md", "fails unless at least {} % do",
     lambda: f"{importlib.import_module('tests.exercised').FRACTION * 100:.0f}"),
    ("docs/ROBUSTNESS.md", "marked \"(≥ {} % asserted)\"",
     lambda: f"{importlib.import_module('tests.exercised').FRACTION * 100:.0f}"),
    ("docs/ROBUSTNESS.md", "`exact_raster` widens it by {} % for the float error",
     lambda: f"{float(importlib.import_module('tests.reference.exact_raster').SLACK - 1) * 100:.0f}"),
]


def stated(spec):
    page, text, constant = spec
    return text.format(constant())


def prose(doc):
    """The page's hand-written text, without its sections, code blocks and the
    specifications checked below."""
    text = sections.prose(PAGES[doc].text(), PAGES[doc].prefix)
    for spec in SPECIFICATIONS:
        if spec[0] == doc:
            text = text.replace(stated(spec), "")
    return text


# --- the pages are what their JSON renders ----------------------------------------------------

@pytest.mark.parametrize("doc", sorted(PAGES))
def test_the_page_is_what_its_committed_json_renders(doc):
    diff = PAGES[doc].differs()
    assert not diff, f"{doc} differs from its committed JSON; run `make docs`:\n{diff}"


@pytest.mark.parametrize("doc", sorted(PAGES))
def test_every_section_is_marked_once_and_a_stray_marker_is_refused(doc):
    page = PAGES[doc]
    text = page.text()
    keys = [m.group("key") for m in sections.marker(page.prefix).finditer(text)]
    assert sorted(keys) == sorted(page.sections)
    rendered = page.render()
    first = keys[0]
    with pytest.raises(ValueError, match="missing"):
        sections.fill(text.replace(f"<!-- {page.prefix}:{first} -->",
                                   f"<!-- {page.prefix}:{first}x -->"), rendered, page.prefix)
    twice = text + f"\n<!-- {page.prefix}:{first} -->\n<!-- /{page.prefix}:{first} -->\n"
    with pytest.raises(ValueError, match="repeated"):
        sections.fill(twice, rendered, page.prefix)


def test_bench_docs_check_agrees():
    r = subprocess.run([sys.executable, str(ROOT / "bench" / "docs.py"), "--check"],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr[-3000:]


# --- the prose states no measured figure -------------------------------------------------------

def test_the_figure_pattern_catches_figures_and_passes_specifications():
    caught = ["takes 50 ms", "2.1× faster", "25 % smaller", "largest 4.4e-8", "6.1e-5 sample",
              "0.83 of its bound", "0.0028 sample", "order 1.57", "57,024 pixels",
              "271 181 samples", "19 of 40", "falls ÷3.7", "3 times less"]
    passed = ["bound 1e-5", "2^21 samples", "1/256 of a sample", "k_s 0.5", "n = 40",
              "1920 × 1080", "1e13–1e16", "fov 40", "[0.1, 1000]", "2e-6", "22.5°",
              "a 179.99° fold"]
    assert all(FIGURE.search(t) for t in caught), [t for t in caught if not FIGURE.search(t)]
    missed = [t for t in passed if FIGURE.search(t)]
    # A decimal of two places is caught, specification or not: the pages say such a
    # parameter in a section (a table row) or as a fraction.
    assert missed == ["a 179.99° fold"], missed


@pytest.mark.parametrize("doc", ["docs/ACCURACY.md", "docs/ROBUSTNESS.md"])
def test_no_measured_figure_is_written_by_hand(doc):
    # (docs/BENCHMARKS.md's prose names its rows' triangle counts: tests/test_docs_bench.py
    # checks it with a pattern for times, sizes and ratios.)
    found = FIGURE.findall(prose(doc))
    assert not found, f"{doc}'s prose states figures no script prints: {found}"


def test_the_readme_states_no_measured_figure_outside_the_speed_paragraph():
    readme = (ROOT / "README.md").read_text()
    speed = readme[readme.index("- **Speed**"):readme.index("- **Accuracy**")]
    text = re.sub(r"```.*?```", "", readme.replace(speed, ""), flags=re.S)
    text = re.sub(r"`[^`\n]*`", "", text)           # commands and names: `--bits 8|16`
    found = FIGURE.findall(text)
    assert not found, f"README.md states figures no script prints: {found}"


@pytest.mark.parametrize("spec", SPECIFICATIONS, ids=lambda s: s[1][:30])
def test_the_bounds_the_prose_states_are_the_tests_constants(spec):
    assert stated(spec) in PAGES[spec[0]].text(), (
        f"{spec[0]} should say {stated(spec)!r}, the test's constant")


# --- the JSON is the tests' own ---------------------------------------------------------------

def robustness():
    data = report_robustness.load()
    if not data:
        pytest.skip("no docs/robustness.json committed")
    return data


def test_the_robustness_json_has_every_test_the_page_names_and_all_passed():
    data = robustness()
    tests = data["suite"]["tests"]
    robustness_script = (ROOT / "bench" / "robustness.py").read_text()
    named = set(re.findall(r'"(tests/test_\w+\.py::test_\w+)"', robustness_script))
    assert named <= set(tests), sorted(named - set(tests))
    failed = {k: v for k, v in tests.items() if v["failed"] or v["skipped"] or not v["passed"]}
    assert not failed, failed
    assert data["suite"]["exit_status"] == 0


def test_the_examples_and_bounds_the_page_shows_are_the_tests_settings_now():
    # The page says "N examples" and "bound B" from the JSON; a test whose max_examples or
    # bound changed since `make robustness` ran makes the page untrue: rerun it.
    data = robustness()
    changed = []
    for name, t in data["suite"]["tests"].items():
        if "max_examples" not in t:
            continue
        path, function = name.split("::")
        module = importlib.import_module(path[:-3].replace("/", "."))
        now = getattr(module, function)._hypothesis_internal_use_settings.max_examples
        if now != t["max_examples"]:
            changed.append((name, t["max_examples"], now))
    assert not changed, f"max_examples changed since make robustness: {changed}"
    from tests import exercised, test_bad_input
    from tests import test_robustness_interpolation, test_robustness_shading
    assert data["suite"]["exercised_fraction"] == exercised.FRACTION
    assert data["interpolation"]["bound"] == test_robustness_interpolation.SPAN_BOUND
    assert data["shading"]["scale"]["bound"] == test_robustness_shading.SCALE_BOUND
    assert data["bad_input"]["cases"] == len(test_bad_input.CASES)
    assert data["bad_input"]["fuzz"]["limit"] == test_bad_input.LIMIT


def test_a_changed_figure_changes_the_robustness_page_where_it_is_shown():
    data = robustness()
    changed = copy.deepcopy(data)
    changed["interpolation"]["depth_order"]["pixels_wrong"] = 7
    changed["sweeps"]["huge"]["wrong_outside_band"] = 3
    name = "tests/test_raster.py::test_coverage_matches_exact_reference"
    changed["suite"]["tests"][name]["failed"] = 1
    page = report_robustness.PAGE
    before, after = page.render(data), page.render(changed)
    assert "57,024 pixels checked, 7 wrong" in after["interpolation"].replace(
        f"{data['interpolation']['depth_order']['pixels_checked']:,}", "57,024")
    assert "**3** wrong outside the band" in after["coverage"]
    assert "FAILED" in after["coverage"] and "FAILED" not in before["coverage"]
    assert report_robustness.section_source({}).startswith("not measured")


def test_a_timing_from_a_loaded_machine_says_so():
    data = report_accuracy.load()
    if not data["summary"].get("runs"):
        pytest.skip("no docs/accuracy/summary.json committed")
    loaded = copy.deepcopy(data)
    cpus = loaded["summary"]["machine"]["cpus"]
    loaded["summary"]["runs"]["shading"].update(load_average_at_start=[cpus + 1.5, 0, 0],
                                                load_average_at_end=[cpus + 2.0, 0, 0])
    quiet = copy.deepcopy(data)
    quiet["summary"]["runs"]["shading"].update(load_average_at_start=[0.1, 0, 0],
                                               load_average_at_end=[0.2, 0, 0])
    assert "only indicative" in report_accuracy.section_shading(loaded)
    assert "only indicative" not in report_accuracy.section_shading(quiet)
    assert "load average 0.10 → 0.20" in report_accuracy.section_shading(quiet)


def test_a_comparison_on_the_accuracy_page_follows_its_figures():
    data = report_accuracy.load()
    if data["shading"]["study"] is None:
        pytest.skip("no shading study committed")
    worse = copy.deepcopy(data)
    for row in worse["shading"]["study"]["rows"]:
        if row["settings"]["render.shading"] == "phong" and \
                row["settings"]["objects[0].subdivisions"] == 3:
            row["rmse_interior"] = 1.0
    assert "it beats Gouraud" in report_accuracy.section_phong(data)
    text = report_accuracy.section_phong(worse)
    assert "does not beat" in text and "most accurate at 8 of 9" in text


def test_the_accuracy_commands_are_the_ones_bench_accuracy_runs():
    # command.txt is written by the run; a study whose spec changed since makes the page's
    # command (rendered from command.txt) untrue: rerun `make accuracy`.
    code = ("import json, accuracy; print(json.dumps({n: accuracy.command_line(n, s) "
            "for n, s in accuracy.STUDIES.items()}))")
    r = subprocess.run([sys.executable, "-c", code], cwd=ROOT / "bench", capture_output=True,
                       text=True, timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
    want = json.loads(r.stdout.strip().splitlines()[-1])
    for name, line in want.items():
        got = (ROOT / "docs" / "accuracy" / name / "command.txt").read_text().strip()
        if name == "area":          # its file reference lives in a temporary folder
            got = re.sub(r"--reference \S+", "--reference FILE", got)
        assert got == line, name


# --- shadeline selftest --json ----------------------------------------------------------------

def test_selftest_json_writes_each_case_and_the_machine(tmp_path, monkeypatch):
    from click.testing import CliRunner
    from cli.main import cli
    from renderer import selftest
    monkeypatch.setattr(selftest, "CASES", [("a good case", lambda: (True, "0 of 3 wrong")),
                                            ("a bad case", lambda: (False, "2 of 3 wrong"))])
    out = tmp_path / "st.json"
    r = CliRunner().invoke(cli, ["selftest", "--json", str(out)], catch_exceptions=False)
    assert r.exit_code == 1 and "a bad case" in r.stdout
    data = json.loads(out.read_text())
    assert [(c["name"], c["passed"], c["figure"]) for c in data["cases"]] == [
        ("a good case", True, "0 of 3 wrong"), ("a bad case", False, "2 of 3 wrong")]
    assert data["passed"] is False and all(c["seconds"] >= 0 for c in data["cases"])
    assert data["bounds"] == {"span_drift": selftest.SPAN_BOUND,
                              "scale_invariance": selftest.SCALE_BOUND}
    assert data["machine"]["cpus"] >= 1 and "numba" in data["machine"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["st.json"]


def test_selftest_json_to_a_missing_folder_is_refused_before_running(tmp_path, monkeypatch):
    from click.testing import CliRunner
    from cli.main import cli
    from renderer import selftest
    ran = []
    monkeypatch.setattr(selftest, "CASES", [("a case", lambda: ran.append(1) or (True, "ok"))])
    target = tmp_path / "missing" / "st.json"
    r = CliRunner().invoke(cli, ["selftest", "--json", str(target)])
    assert r.exit_code == 2 and not ran
    lines = r.stderr.splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ") and str(target) in lines[0]
    assert list(tmp_path.iterdir()) == []


def test_the_motion_sections_follow_their_figures():
    data = report_accuracy.load()
    if data["motion"]["analysis"] is None:
        pytest.skip("no motion study committed")
    a = data["motion"]["analysis"]
    crossing = a["below_limit"]["gouraud"]["triangles"]
    assert f"below 1/255 at {crossing:,} triangles" in report_accuracy.section_motion_flicker(data)
    never = copy.deepcopy(data)
    never["motion"]["analysis"]["below_limit"]["gouraud"] = None
    assert "stays above 1/255 over the whole sweep" in \
        report_accuracy.section_motion_flicker(never)
    strip = report_accuracy._motion_at(a, "gouraud", 16)
    assert f"| Gouraud | {sections.sig(strip['peak_min'], 3)} – " in \
        report_accuracy.section_motion(data)


def test_a_part_rerun_alone_keeps_the_other_parts_commit_on_the_page():
    data = report_accuracy.load()
    if not data["summary"].get("runs"):
        pytest.skip("no docs/accuracy/summary.json committed")
    same = copy.deepcopy(data)
    for run in same["summary"]["runs"].values():
        run["commit"] = "aaaaaaaaaaaa"
    assert "at commit aaaaaaaaaaaa" in report_accuracy.section_run(same)
    mixed = copy.deepcopy(same)
    next(iter(mixed["summary"]["runs"].values()))["commit"] = "bbbbbbbbbbbb"
    text = report_accuracy.section_run(mixed)
    assert "at the commits below" in text and "| bbbbbbbbbbbb |" in text and \
        "| aaaaaaaaaaaa |" in text
