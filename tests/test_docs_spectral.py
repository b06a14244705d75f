"""docs/ACCURACY.md's band-count section (bench/report_accuracy.py's `section_spectral`, from
docs/accuracy/spectral/analysis.json) says what its JSON says. That the page is what the
committed JSON renders, and that the prose states no figure, is tests/test_docs_figures.py's."""
import copy
import importlib
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "bench"))
report_accuracy = importlib.import_module("report_accuracy")


def spectral():
    data = report_accuracy.load()
    assert data["spectral"]["analysis"] is not None, "no docs/accuracy/spectral/analysis.json"
    return data


def test_the_section_is_on_the_page_once():
    text = report_accuracy.PAGE.text()
    assert text.count("<!-- accuracy:spectral -->") == 1
    assert "spectral" in report_accuracy.SECTIONS


def test_below_one_is_where_every_larger_band_count_stays_below_one():
    analysis = spectral()["spectral"]["analysis"]
    rows = analysis["rows"]
    assert [r["wavelengths"] for r in rows] == [3, 4, 8, 16, 32, 64]
    for key, column in (("mean", "delta_e2000"), ("p95", "delta_e2000_p95"),
                        ("max", "delta_e2000_max")):
        n = analysis["below_one"][key]
        assert n is not None, key
        assert all(r[column] < 1 for r in rows if r["wavelengths"] >= n), key
        before = [r for r in rows if r["wavelengths"] < n]
        assert before and before[-1][column] >= 1, key


def test_a_changed_figure_changes_the_section_and_its_comparison():
    data = spectral()
    before = report_accuracy.section_spectral(data)
    changed = copy.deepcopy(data)
    for r in changed["spectral"]["analysis"]["rows"]:
        r["delta_e2000"] = 0.12345 if r["wavelengths"] > 3 else 5.0
    after = report_accuracy.section_spectral(changed)
    assert "| 0.12 |" in after and after != before
    assert "every band count does better than RGB in the mean (5.0)" in after
    worse = copy.deepcopy(data)
    for r in worse["spectral"]["analysis"]["rows"]:
        r["delta_e2000"] = {3: 1.0, 4: 2.0, 8: 1.5}.get(r["wavelengths"], 0.1)
    assert "4, 8 bands do worse than RGB in the mean (1.0)" in \
        report_accuracy.section_spectral(worse)
