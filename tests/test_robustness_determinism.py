"""Issue 3: the hard cases stay numerically stable, each promise proved by its own test;
docs/ROBUSTNESS.md lists every promise, the test that proves it and the figure measured.
The files are test_robustness_coverage / _clip / _interpolation / _shading / _determinism.

Promise 5: determinism: identical pixel bytes for any thread count, across processes.
And: the kernels agree with their own plain-Python execution (NUMBA_DISABLE_JIT=1), and
`shadeline selftest`.
"""
import os
import subprocess
import sys

import numpy as np
import pytest

from renderer import pipeline
from renderer.clip import clip_triangles
from renderer.raster import rasterize
from renderer.scene_file import parse_scene
from tests.test_robustness_clip import CAMERA_CLIP
from tests.test_robustness_coverage import HH, HW, REPO
from tests.images import read_image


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
    pixels, spec = read_image(path)
    return list(spec.channelnames), pixels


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
    "tests/test_robustness_determinism.py::test_plain_python_execution_matches_the_compiled_kernels",
    "tests/test_robustness_coverage.py::test_corners_on_sample_centres_and_a_step_off",
    "tests/test_robustness_coverage.py::test_flat_top_exactly_on_and_a_step_off_a_centre_row",
    "tests/test_robustness_coverage.py::test_flat_bottom_exactly_on_and_a_step_off_a_centre_row",
    "tests/test_robustness_coverage.py::test_vertical_edges_exactly_on_and_a_step_off_a_centre_column",
    "tests/test_robustness_coverage.py::test_huge_triangles_through_clip_and_raster_match_the_exact_reference",
    "tests/test_robustness_clip.py::test_near_far_and_guard_band_clipping_match_the_exact_reference",
    "tests/test_robustness_coverage.py::test_shared_edge_once_for_any_offset_rotation_order_and_winding",
    "tests/test_robustness_clip.py::test_nothing_behind_the_eye_is_drawn",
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
