"""The study's arithmetic (error metrics on images with known differences, combinations,
the Pareto front, the log-log fit) and `shadeline study` end to end through CliRunner."""
import csv
import json
import math

import numpy as np
import pytest
from click.testing import CliRunner

from cli.main import cli
from renderer import metrics
from renderer import study as lib
from renderer import study_report as report
from renderer.scene_file import parse_scene

SCENE = """
[render]
width = 24
height = 18
[camera]
position = [0.0, 0.0, 4.0]
fov = 40.0
[ambient]
intensity = 0.1
[materials.m]
color = [0.9, 0.3, 0.2]
specular = 0.5
shininess = 40.0
[[lights]]
type = "point"
position = [3.0, 3.0, 4.0]
[[objects]]
primitive = "icosphere"
subdivisions = 1
material = "m"
"""


def blank(h=4, w=5, alpha=1.0):
    img = np.zeros((h, w, 4))
    img[..., 3] = alpha
    return img


# ---- metrics ----------------------------------------------------------------------------------

def test_rmse_max_and_psnr_of_a_known_difference():
    a, b = blank(), blank()
    b[1, 2, 0] = 0.5                       # one channel of one pixel of 4 x 5 x 3 values
    assert metrics.mse(a, b) == pytest.approx(0.25 / 60)
    assert metrics.rmse(a, b) == pytest.approx(math.sqrt(0.25 / 60))
    assert metrics.max_abs(a, b) == 0.5
    assert metrics.psnr(a, b) == pytest.approx(10 * math.log10(60 / 0.25))
    assert metrics.psnr(a, a) == math.inf
    b[..., :3] += 0.1                      # a uniform offset of 0.1 everywhere on top
    assert metrics.max_abs(a, b) == pytest.approx(0.6)
    expected = (59 * 0.01 + 0.36) / 60
    assert metrics.rmse(a, b) == pytest.approx(math.sqrt(expected))


def test_alpha_is_not_a_colour_channel():
    a, b = blank(alpha=1.0), blank(alpha=0.0)
    assert metrics.rmse(a, b) == 0.0 and metrics.max_abs(a, b) == 0.0


def test_silhouette_counts_exactly():
    a, b = blank(alpha=0.0), blank(alpha=0.0)
    a[0, 0:3, 3] = 1.0                     # three pixels covered only in a
    b[3, 4, 3] = 0.25                      # one partly covered only in b
    a[2, 2, 3], b[2, 2, 3] = 0.5, 1.0      # covered in both: not a silhouette pixel
    assert metrics.silhouette_pixels(a, b) == 4
    assert metrics.coverage_error(a, b) == pytest.approx(3 + 0.25 + 0.5)


def test_interior_rmse_ignores_partly_covered_pixels():
    a, b = blank(), blank()
    a[0, 0, 3] = 0.5
    a[0, 0, :3] = 1.0                      # a big error on an edge pixel
    a[1, 1, 1] = 0.2                       # a small one inside
    assert metrics.rmse_interior(a, b) == pytest.approx(math.sqrt(0.04 / (19 * 3)))
    assert metrics.rmse_interior(blank(alpha=0.5), blank()) is None


def test_compare_without_alpha_leaves_silhouette_out():
    out = metrics.compare(blank(), blank(), has_alpha=False)
    assert out["silhouette_pixels"] is None and out["coverage_error"] is None
    assert out["rmse"] == 0.0


def test_peak_finds_the_brightest_pixel_centre():
    img = blank()
    img[2, 3, :3] = 1.0
    value, (x, y) = metrics.peak(img)
    assert value == pytest.approx(1.0) and (x, y) == (3.5, 2.5)


# ---- the study's bookkeeping ------------------------------------------------------------------

def test_split_values_keeps_arrays_and_strings_whole():
    assert lib.split_values('1, 2,[0, 1, 0],"a,b"') == ["1", "2", "[0, 1, 0]", '"a,b"']
    assert lib.parse_vary("objects[0].rotate=[0,0,0],[0,5,0]") == (
        "objects[0].rotate", ["[0,0,0]", "[0,5,0]"])


@pytest.mark.parametrize("bad", ["render.samples", "=1,2", "render.samples=1,,4"])
def test_malformed_vary_is_a_study_error(bad):
    with pytest.raises(lib.StudyError):
        lib.parse_vary(bad)


def test_combinations_first_key_slowest():
    combos = lib.combinations([("a", ["1", "2"]), ("b", ["x", "y", "z"])])
    assert len(combos) == 6
    assert combos[0] == [("a", "1"), ("b", "x")] and combos[3] == [("a", "2"), ("b", "x")]


def test_pareto_front():
    pts = [(1.0, 5.0), (2.0, 3.0), (2.5, 4.0), (3.0, 1.0), (0.5, 9.0), (3.0, 1.0)]
    assert report.pareto_front(pts) == [4, 0, 1, 3]


def test_loglog_slope():
    x = np.array([10.0, 100.0, 1000.0])
    slope, intercept = report.fit_loglog(x, 3.0 * x ** -0.5)
    assert slope == pytest.approx(-0.5) and 10 ** intercept == pytest.approx(3.0)


def test_reference_samples_rule():
    scenes = [parse_scene(SCENE, overrides=[f"render.samples={s}"]) for s in (1, 4, 16)]
    assert lib.reference_samples_rule("analytic", scenes, ["render.shading"]) is None
    assert lib.reference_samples_rule("analytic", scenes, ["render.samples"]) == 256
    assert lib.reference_samples_rule("converged", scenes, ["render.samples"]) == 64
    assert lib.reference_samples_rule("analytic", scenes, ["render.samples"], 50) == 49


def test_converged_scene_is_finer_phong_and_perspective_correct():
    scene = parse_scene(SCENE, overrides=["render.shading=flat",
                                          "render.perspective_correct=false"])
    ref = lib.normalized_scene(scene, "converged", 16, {0: {"subdivisions": 3}})
    assert ref.render.shading == "phong" and ref.render.perspective_correct
    assert ref.render.samples == 16 and ref.objects[0].params["subdivisions"] == 7


# ---- shadeline study --------------------------------------------------------------------------

@pytest.fixture
def scene(tmp_path):
    p = tmp_path / "tiny.toml"
    p.write_text(SCENE)
    return p


def invoke(*args):
    return CliRunner().invoke(cli, [str(a) for a in args], catch_exceptions=False)


def test_study_writes_one_row_per_combination(scene, tmp_path):
    out = tmp_path / "study"
    r = invoke("study", scene, "--vary", "render.shading=flat,phong",
               "--vary", "objects[0].subdivisions=1,2,3", "--repeat", "1", "-o", out)
    assert r.exit_code == 0, r.output
    for name in ("study.csv", "study.json", "pareto.png", "sheet.png"):
        assert (out / name).stat().st_size > 0
    with open(out / "study.csv") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 6
    assert [(row["render.shading"], row["objects[0].subdivisions"]) for row in rows][:2] == [
        ("flat", "1"), ("flat", "2")]
    for row in rows:
        assert float(row["seconds"]) > 0 and float(row["rmse"]) > 0
    data = json.loads((out / "study.json").read_text())
    assert len(data["rows"]) == 6 and data["reference"]["kind"] == "analytic"
    assert data["rows"][0]["settings"] == {"render.shading": "flat", "objects[0].subdivisions": 1}
    # The table on stdout, progress on stderr.
    assert "rmse" in r.stdout and "study:" in r.stderr
    # Phong at the finest tessellation beats flat at the coarsest.
    assert float(rows[5]["rmse"]) < float(rows[0]["rmse"])


def test_study_quiet_and_converged_reference(scene, tmp_path):
    r = invoke("study", scene, "--vary", "render.samples=1,4", "--reference", "converged",
               "--reference-samples", "16", "--repeat", "1", "--no-plots", "-q",
               "-o", tmp_path / "s")
    assert r.exit_code == 0, r.output
    assert r.stderr == ""
    data = json.loads((tmp_path / "s" / "study.json").read_text())
    assert data["reference"]["kind"] == "converged"
    assert data["reference"]["images"][0]["samples"] == 16


def test_study_against_an_image_file(scene, tmp_path):
    from renderer import reference
    from renderer.output import write_image
    exact = reference.render_analytic(parse_scene(SCENE))
    write_image(tmp_path / "ref.exr", exact.astype(np.float32))
    r = invoke("study", scene, "--vary", "render.shading=gouraud,phong", "--reference",
               tmp_path / "ref.exr", "--repeat", "1", "--no-plots", "-q", "-o", tmp_path / "f")
    assert r.exit_code == 0, r.output
    with open(tmp_path / "f" / "study.csv") as f:
        rows = list(csv.DictReader(f))
    auto = invoke("study", scene, "--vary", "render.shading=gouraud,phong", "--repeat", "1",
                  "--no-plots", "-q", "-o", tmp_path / "a")
    assert auto.exit_code == 0
    with open(tmp_path / "a" / "study.csv") as f:
        analytic = list(csv.DictReader(f))
    for a, b in zip(rows, analytic):        # the same reference, through a float32 file
        assert float(a["rmse"]) == pytest.approx(float(b["rmse"]), rel=1e-4)


@pytest.mark.parametrize("args, message", [
    (["--vary", "render.shadin=flat"], "render.shadin"),
    (["--vary", "render.shading=flat,bogus"], "render.shading"),
    (["--vary", "objects[3].subdivisions=1"], "objects[3]"),
    (["--vary", "render.samples"], "--vary"),
    (["--vary", "render.samples=1", "--reference", "nowhere.exr"], "nowhere.exr"),
])
def test_bad_vary_or_reference_is_one_error_line_and_exit_2(scene, tmp_path, args, message):
    r = invoke("study", scene, *args, "-o", tmp_path / "x")
    assert r.exit_code == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error:") and message in lines[0]


def test_analytic_reference_refused_for_a_cube(tmp_path):
    p = tmp_path / "cube.toml"
    p.write_text(SCENE.replace('primitive = "icosphere"\nsubdivisions = 1', 'primitive = "cube"'))
    r = invoke("study", p, "--vary", "render.samples=1", "--reference", "analytic",
               "-o", tmp_path / "x")
    assert r.exit_code == 2 and "objects[0].primitive" in r.stderr
    ok = invoke("study", p, "--vary", "render.shading=flat", "--repeat", "1", "--no-plots",
                "-q", "-o", tmp_path / "y")
    assert ok.exit_code == 0, ok.output            # auto: converged
    assert json.loads((tmp_path / "y" / "study.json").read_text())["reference"]["kind"] == \
        "converged"


# ---- what the study warns about, the warm-up, the plots ---------------------------------------

MODES = SCENE.replace('material = "m"\n', 'material = "m"\nshading = "flat"\n') + """
[[objects]]
primitive = "icosphere"
subdivisions = 1
translate = [1.5, 0.0, 0.0]
material = "m"
shading = "phong"
[materials.unused]
shininess = 10.0
"""


def test_a_varied_key_that_changes_no_scene_is_warned_about(tmp_path):
    p = tmp_path / "modes.toml"
    p.write_text(MODES)
    # Every object sets its own shading: render.shading changes nothing rendered.
    varies = lib.parse_varies(["render.shading=flat,gouraud,phong",
                               "objects[0].subdivisions=1,2"])
    scenes = lib.load_combinations(p, varies)
    assert lib.unchanged_key_warnings(varies, scenes) == [
        "--vary render.shading: no value changes what is rendered (every object sets its own "
        "shading); its rows measure the same scene"]
    # Two spellings of one value are one scene; an unused material changes nothing.
    varies = lib.parse_varies(["render.exposure=2,2.0", "materials.unused.shininess=5,50",
                               "materials.m.shininess=5,50"])
    warned = lib.unchanged_key_warnings(varies, lib.load_combinations(p, varies))
    assert len(warned) == 2
    assert warned[0].startswith("--vary render.exposure: no value changes")
    assert "(no object uses materials.unused)" in warned[1]
    # Where an object follows [render].shading, the key matters.
    varies = lib.parse_varies(["render.shading=flat,phong"])
    plain = tmp_path / "plain.toml"
    plain.write_text(SCENE)
    scenes = lib.load_combinations(plain, varies)
    assert lib.unchanged_key_warnings(varies, scenes) == []


def test_study_prints_the_warning_and_keeps_it_in_the_json(tmp_path):
    p = tmp_path / "modes.toml"
    p.write_text(MODES)
    r = invoke("study", p, "--vary", "render.shading=flat,phong", "--repeat", "1",
               "--no-plots", "-q", "-o", tmp_path / "s")
    assert r.exit_code == 0, r.output
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("warning: --vary render.shading:"), r.stderr
    data = json.loads((tmp_path / "s" / "study.json").read_text())
    assert data["warnings"] == [lines[0][len("warning: "):]]
    # Written through a temporary and renamed, with the permissions the umask gives.
    import os
    umask = os.umask(0)
    os.umask(umask)
    for name in ("study.json", "study.csv"):
        assert (tmp_path / "s" / name).stat().st_mode & 0o777 == 0o666 & ~umask
    assert sorted(os.listdir(tmp_path / "s")) == ["study.csv", "study.json"]


class _Clock:
    """A fake clock that returns the scripted durations, one per render, in order."""

    def __init__(self, durations):
        self.now, self.durations = 0.0, list(durations)

    def __call__(self):
        return self.now

    def render(self, scene):
        from types import SimpleNamespace
        self.now += self.durations.pop(0)
        return SimpleNamespace(stats={"seconds": {"load": 0.001}, "triangles": 1,
                                      "pixels_shaded": 1})


@pytest.mark.parametrize("durations, warmup", [
    ((0.5, 0.1, 0.12, 0.11), 0.4),        # a slow first run: what it took beyond the fastest
    ((0.1, 0.1, 0.3, 0.2), 0.0),          # a first run faster than the median is no warm-up
    ((0.09, 0.1, 0.3, 0.2), 0.0),         # nor one faster than every warm run
])
def test_warmup_is_the_first_run_beyond_the_fastest_warm_run_never_negative(durations,
                                                                           warmup):
    clock = _Clock(durations)
    timing, _ = lib.time_render(None, 3, render=clock.render, clock=clock)
    assert timing["warmup_seconds"] == pytest.approx(warmup, abs=1e-12)
    assert timing["warmup_seconds"] >= 0
    assert timing["seconds"] == pytest.approx(sorted(durations[1:])[1])
    assert timing["first_seconds"] == pytest.approx(durations[0])


def _fake_study(points, shape=(24, 80)):
    """A Study of rows at (seconds, rmse) `points`, with images of `shape`."""
    rows, images = [], []
    for i, (t, e) in enumerate(points):
        rows.append({"label": f"gouraud, subdivisions={i}", "seconds": t, "frame_seconds": t,
                     "rmse": e})
        images.append(np.full(shape + (4,), 0.1 * (i % 5), dtype=np.float32))
    study = lib.Study(scene_path="modes.toml", varies=[("render.shading", ["flat"])],
                      reference=lib.Reference(kind="analytic"), repeat=1, rows=rows,
                      images=images, reference_images=[np.zeros(shape + (4,))] * len(rows))
    return study


@pytest.fixture
def saved_figures(monkeypatch):
    """Every matplotlib figure saved while the test runs."""
    from matplotlib.figure import Figure
    figures, save = [], Figure.savefig

    def savefig(self, *args, **kwargs):
        out = save(self, *args, **kwargs)
        figures.append((self, self.canvas.get_renderer()))    # before pyplot closes it
        return out

    monkeypatch.setattr(Figure, "savefig", savefig)
    return figures


def _inside(box, outer):
    return (box.x0 >= outer.x0 - 0.5 and box.y0 >= outer.y0 - 0.5
            and box.x1 <= outer.x1 + 0.5 and box.y1 <= outer.y1 + 0.5)


# The timings and errors of a real 12-row study (shading x subdivisions 1-4, tiny.toml),
# where four labels overlapped, plus three rows at one point (a key that changes nothing).
CLUSTERED = [(9.0e-3, 5.4e-2), (11.9e-3, 2.46e-2), (16.0e-3, 1.36e-2), (23.9e-3, 6.7e-3),
             (9.2e-3, 4.6e-2), (10.7e-3, 2.44e-2), (11.9e-3, 9.5e-3), (23.8e-3, 4.2e-3),
             (9.0e-3, 3.9e-2), (11.9e-3, 1.6e-2), (20.2e-3, 6.7e-3), (31.2e-3, 3.3e-3),
             (15.0e-3, 2.0e-2), (15.1e-3, 2.0e-2), (15.2e-3, 2.0e-2)]


def test_pareto_labels_do_not_overlap_each_other_or_the_legend(tmp_path, saved_figures):
    report.plot_pareto(_fake_study(CLUSTERED), tmp_path / "p.png")
    ((fig, renderer),) = saved_figures
    (ax,) = fig.axes
    boxes = [t.get_window_extent(renderer) for t in ax.texts]
    assert len(boxes) == len(CLUSTERED)
    boxes.append(ax.get_legend().get_window_extent(renderer))
    for i, a in enumerate(boxes):
        assert _inside(a, fig.bbox), i
        for j, b in enumerate(boxes[:i]):
            assert not a.overlaps(b), (i, j)


@pytest.mark.parametrize("rows, shape", [(3, (32, 90)), (12, (24, 32)), (1, (60, 40))])
def test_sheet_labels_and_titles_lie_inside_the_figure(tmp_path, saved_figures, rows, shape):
    report.plot_sheet(_fake_study(CLUSTERED[:rows], shape), tmp_path / "s.png")
    ((fig, renderer),) = saved_figures
    texts = [t for ax in fig.axes for t in (ax.xaxis.label, ax.yaxis.label, ax.title)
             if t.get_text()]
    assert any("error" in t.get_text() for t in texts)           # the colour bar's label
    for t in texts:
        assert _inside(t.get_window_extent(renderer), fig.bbox), t.get_text()
