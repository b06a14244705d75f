"""docs/ACCURACY.md's band-count section is what its committed JSON renders
(bench/report_spectral.py), and the JSON says what the section claims."""
import importlib
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "bench"))
report = importlib.import_module("report_spectral")


def test_the_section_is_what_the_committed_json_renders():
    text = Path(report.DOC).read_text()
    assert report.expected(text, report.load()) == text, \
        "docs/ACCURACY.md's spectral section is stale: run `python bench/report_spectral.py`"


def test_the_section_needs_its_markers_once():
    text = Path(report.DOC).read_text()
    with pytest.raises(ValueError, match="markers"):
        report.expected(text.replace("<!-- accuracy:spectral -->", ""), report.load())
    with pytest.raises(ValueError, match="markers"):
        report.expected(text + "\n<!-- accuracy:spectral -->\n<!-- /accuracy:spectral -->\n",
                        report.load())


def test_below_one_is_where_every_larger_band_count_stays_below_one():
    data = report.load()
    rows = data["rows"]
    assert [r["wavelengths"] for r in rows] == [3, 4, 8, 16, 32, 64]
    for key, column in (("mean", "delta_e2000"), ("p95", "delta_e2000_p95"),
                        ("max", "delta_e2000_max")):
        n = data["below_one"][key]
        assert n is not None, key
        assert all(r[column] < 1 for r in rows if r["wavelengths"] >= n), key
        before = [r for r in rows if r["wavelengths"] < n]
        assert before and before[-1][column] >= 1, key
    # A changed figure changes the section.
    changed = dict(data, rows=[dict(r, delta_e2000=0.12345) for r in rows])
    assert "0.12" in report.section_spectral(changed)
    assert report.section_spectral(changed) != report.section_spectral(data)
