"""docs/ACCURACY.md's anisotropy and profile sections (bench/report_accuracy.py's
`section_anisotropy` and `section_profile`, from docs/accuracy/anisotropy/ and profile/) say
what their JSON says, and the measured no-ops are what issue 13's target asks: the same
variant and the same bytes. That the page is what the committed JSON renders, and that the
prose states no figure, is tests/test_docs_figures.py's."""
import copy
import importlib
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "bench"))
report_accuracy = importlib.import_module("report_accuracy")


def loaded(part):
    data = report_accuracy.load()
    assert data[part]["analysis"] is not None, f"no docs/accuracy/{part}/analysis.json"
    assert data[part]["study"] is not None, f"no docs/accuracy/{part}/study.json"
    return data


@pytest.mark.parametrize("part", ["anisotropy", "profile"])
def test_each_section_is_on_the_page_once(part):
    text = report_accuracy.PAGE.text()
    assert text.count(f"<!-- accuracy:{part} -->") == 1
    assert part in report_accuracy.SECTIONS and part in report_accuracy.STUDIES


def test_the_measured_no_ops_got_the_plain_variant_and_bytes():
    a = loaded("anisotropy")["anisotropy"]["analysis"]["cost"]["cases"]
    p = loaded("profile")["profile"]["analysis"]["cost"]["cases"]
    assert {c["shading"] for c in a} == {c["shading"] for c in p} == {"gouraud", "phong"}
    for c in a:
        assert c["equal_same_variant"] and c["equal_is_blinn_bytes"], c
        assert c["equal"]["variant"] == c["blinn"]["variant"] != c["anisotropic"]["variant"]
        assert "anisotropy" in c["anisotropic"]["effects"]
        assert "anisotropy" not in c["equal"]["effects"]
    for c in p:
        assert c["constant_same_variant"] and c["constant_is_none_bytes"], c
        assert c["constant"]["variant"] == c["none"]["variant"] != c["profile"]["variant"]
        assert "profile" in c["profile"]["effects"]
        assert "profile" not in c["constant"]["effects"]


def test_the_stretch_is_the_closed_forms():
    # The rendered half-maximum points lie where the closed form puts them, within a tenth
    # of a pixel (tests/test_anisotropy.py asserts a hundredth on the same scene).
    s = loaded("anisotropy")["anisotropy"]["analysis"]["stretch"]
    for axis in ("T", "B"):
        assert abs(s[axis]["rendered_error_px"]) < 0.1, (axis, s[axis])
    assert s["stretch_rendered"] > 2


def test_a_changed_figure_changes_the_anisotropy_section():
    data = loaded("anisotropy")
    before = report_accuracy.section_anisotropy(data)
    changed = copy.deepcopy(data)
    changed["anisotropy"]["analysis"]["cost"]["cases"][0]["ratio_anisotropic"] = 7.25
    changed["anisotropy"]["analysis"]["cost"]["cases"][1]["equal_same_variant"] = False
    after = report_accuracy.section_anisotropy(changed)
    assert after != before and "**7.25×**" in after and "**another variant**" in after
    assert "**another variant**" not in before


def test_a_changed_figure_changes_the_profile_section():
    data = loaded("profile")
    before = report_accuracy.section_profile(data)
    changed = copy.deepcopy(data)
    changed["profile"]["analysis"]["cost"]["cases"][0]["ratio_profile"] = 3.5
    changed["profile"]["analysis"]["cost"]["cases"][1]["constant_is_none_bytes"] = False
    for row in changed["profile"]["analysis"]["rows"]:
        if row["shading"] == "phong":
            row["rmse_interior"] = 4.2e-3
    after = report_accuracy.section_profile(changed)
    assert after != before and "**3.50×**" in after and "**other bytes**" in after
    assert "its error is 4.2e-3 for every table and division" in after
