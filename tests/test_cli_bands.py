"""CLI.md, "Large images and parts of images", through the command line: `--region` gives the
same pixels as the full render (an EXR's data window inside its display window, other
formats cropped), `--max-memory` renders in bands streamed to the file with the same pixels
as a render in one piece and within the budget (peak memory measured in a process of its
own), a format that cannot be written in parts is refused before rendering, and an
interrupted banded render leaves no partial file."""
import json
import os
import signal
import subprocess
import sys
import textwrap
import time

import numpy as np
import pytest
from click.testing import CliRunner

from cli.main import cli
from renderer import bands, output
from renderer.scene_file import load_scene
from tests.images import read_image

oiio = pytest.importorskip("OpenImageIO")

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

SCENE = """
[render]
width = 120
height = 90
samples = {samples}
[camera]
position = [0.0, 1.2, 4.5]
[ambient]
intensity = 0.15
[materials.red]
color = [0.9, 0.2, 0.2]
specular = 0.5
shininess = 40.0
[materials.glass]
color = [0.3, 0.6, 0.9]
opacity = 0.45
specular = 0.3
[[lights]]
type = "spot"
position = [2.0, 4.0, 3.0]
direction = [-0.4, -1.0, -0.6]
cutoff = 40.0
shadows = true
shadow_map_size = 256
[[objects]]
primitive = "sphere"
material = "red"
[[objects]]
primitive = "plane"
scale = [4.0, 1.0, 4.0]
translate = [0.0, -1.0, 0.0]
[[objects]]
primitive = "cube"
material = "glass"
scale = [0.35, 0.35, 0.35]
translate = [1.1, -0.2, 1.2]
"""

# Sphere over a plane, nothing shared but the frame: what the memory tests measure.
PLAIN = """
[render]
width = 64
height = 64
[camera]
position = [0.0, 1.5, 5.0]
[ambient]
intensity = 0.2
[[lights]]
type = "directional"
direction = [-0.3, -1.0, -0.5]
[[objects]]
primitive = "sphere"
[[objects]]
primitive = "plane"
scale = [5.0, 1.0, 5.0]
translate = [0.0, -1.0, 0.0]
"""


@pytest.fixture
def scene(tmp_path):
    def make(samples=1, text=SCENE):
        path = tmp_path / f"scene{samples}.toml"
        path.write_text(text.format(samples=samples))
        return path
    return make


def invoke(*args):
    return CliRunner().invoke(cli, [str(a) for a in args], catch_exceptions=False)


def read(path):
    """Every channel as float32 (H, W, C), by name, and the spec."""
    pixels, spec = read_image(path)
    return {n: pixels[..., i] for i, n in enumerate(spec.channelnames)}, spec


def read_native(path):
    return read_image(path, "native")[0]


def forcing_bands(scene_path, aovs=(), region=None):
    """A --max-memory one byte under what the image needs in one piece: it is banded."""
    plan = bands.plan(load_scene(scene_path), aovs, region=region)
    budget = plan.whole_bytes - 1
    banded = bands.plan(load_scene(scene_path), aovs, region=region, max_memory=budget)
    assert banded.banded
    return str(budget), len(banded.bands)


# ---- --region ----

@pytest.mark.parametrize("samples", [1, 4])
def test_a_region_is_the_same_pixels_of_the_full_render_in_an_exr_data_window(
        scene, tmp_path, samples):
    s = scene(samples)
    aovs = ["--aov", "depth", "--aov", "normal", "--aov", "fragments"]
    assert invoke("render", s, "-o", tmp_path / "full.exr", "-q", *aovs).exit_code == 0
    r = invoke("render", s, "-o", tmp_path / "part.exr", "--region", "17,9,101,73", "-q",
               "--stats", *aovs)
    assert r.exit_code == 0, r.output
    stats = json.loads(r.stdout)
    assert stats["region"] == [17, 9, 101, 73] and stats["bands"] == 1
    assert (stats["width"], stats["height"]) == (120, 90)
    full, _ = read(tmp_path / "full.exr")
    part, spec = read(tmp_path / "part.exr")
    assert (spec.x, spec.y, spec.width, spec.height) == (17, 9, 84, 64)
    assert (spec.full_x, spec.full_y, spec.full_width, spec.full_height) == (0, 0, 120, 90)
    assert sorted(part) == sorted(full)
    for name in full:
        assert part[name].tobytes() == full[name][9:73, 17:101].tobytes(), name
    assert stats["pixels_shaded"] == int(np.count_nonzero(full["A"][9:73, 17:101]))


def test_a_region_of_a_png_is_the_cropped_image_and_its_aovs_beside_have_data_windows(
        scene, tmp_path):
    s = scene()
    assert invoke("render", s, "-o", tmp_path / "full.png", "--bits", "16", "--aov", "depth",
                  "-q").exit_code == 0
    assert invoke("render", s, "-o", tmp_path / "part.png", "--bits", "16", "--aov", "depth",
                  "--region", "0,30,120,31", "-q").exit_code == 0
    full, part = read_native(tmp_path / "full.png"), read_native(tmp_path / "part.png")
    assert part.shape == (1, 120, 4) and np.array_equal(part, full[30:31])
    depth, spec = read(tmp_path / "part.depth.exr")
    whole, _ = read(tmp_path / "full.depth.exr")
    assert (spec.x, spec.y, spec.full_width, spec.full_height) == (0, 30, 120, 90)
    assert depth["Z"].tobytes() == whole["Z"][30:31].tobytes()


def test_a_region_outside_the_image_is_exit_2_from_render_and_validate(scene, tmp_path):
    s = scene()
    for command in ("render", "validate"):
        r = invoke(command, s, "-o", tmp_path / "x.exr", "--region", "0,0,121,90")
        assert r.exit_code == 2 and r.stderr.count("\n") == 1, r.output
        assert "--region 0,0,121,90" in r.stderr and "render.width" in r.stderr
    assert sorted(os.listdir(tmp_path)) == ["scene1.toml"]


# ---- --max-memory: bands ----

@pytest.mark.parametrize("samples, ext, extra", [
    (1, "exr", ["--aov", "depth", "--aov", "normal", "--aov", "fragments"]),
    (4, "exr", ["--half", "--aov", "depth"]),
    (4, "png", ["--bits", "16", "--aov", "normal", "--aov", "fragments"]),
    (1, "tif", []),
])
def test_banded_is_the_render_in_one_piece(scene, tmp_path, samples, ext, extra):
    s = scene(samples)
    aovs = tuple(extra[i + 1] for i, a in enumerate(extra) if a == "--aov")
    budget, n = forcing_bands(s, aovs)
    one = invoke("render", s, "-o", tmp_path / f"one.{ext}", "-q", "--stats", *extra)
    many = invoke("render", s, "-o", tmp_path / f"many.{ext}", "-q", "--stats",
                  "--max-memory", budget, *extra)
    assert one.exit_code == many.exit_code == 0, many.output
    one_stats, many_stats = json.loads(one.stdout), json.loads(many.stdout)
    assert one_stats["bands"] == 1 and many_stats["bands"] == n > 1
    for key in ("pixels_shaded", "triangles", "effects", "transparent_fragments"):
        assert one_stats[key] == many_stats[key], key
    # What bands must carry over: the spot light's shadow map, the glass, the samples.
    assert {"shadows", "spot", "transparency"} <= set(many_stats["effects"])
    assert many_stats["transparent_fragments"] > 0 and many_stats["samples"] == samples
    files = sorted(os.listdir(tmp_path))
    for name in files:
        if name.startswith("one."):
            twin = "many." + name[len("one."):]
            assert twin in files
            assert read_native(tmp_path / name).tobytes() == \
                read_native(tmp_path / twin).tobytes(), name
    assert not any(".tmp-" in f for f in files)
    _, spec = read(tmp_path / f"many.{ext}")
    assert spec.get_int_attribute("shadeline:bands", 0) == n or ext != "exr"


def test_a_banded_region_is_the_region_of_the_render_in_one_piece(scene, tmp_path):
    s = scene(4)
    budget, n = forcing_bands(s, ("depth",), region=(5, 3, 77, 88))
    assert invoke("render", s, "-o", tmp_path / "full.exr", "-q", "--aov", "depth").exit_code == 0
    r = invoke("render", s, "-o", tmp_path / "part.exr", "-q", "--aov", "depth", "--region",
               "5,3,77,88", "--max-memory", budget)
    assert r.exit_code == 0, r.output
    full, _ = read(tmp_path / "full.exr")
    part, spec = read(tmp_path / "part.exr")
    assert (spec.x, spec.y, spec.width, spec.height) == (5, 3, 72, 85)
    for name in full:
        assert part[name].tobytes() == full[name][3:88, 5:77].tobytes(), name


# The sphere moves between the two frames: each frame's bands are that frame's.
ANIMATED = SCENE + """
[animation]
end = 2
[[animation.tracks]]
path = "objects[0].translate"
frames = [1, 2]
values = [[0.0, 0.0, 0.0], [0.4, 0.2, 0.0]]
"""


@pytest.mark.parametrize("extra", [[], ["--jobs", "2"]])
def test_every_frame_of_an_animation_is_banded_and_cropped_as_one_image(scene, tmp_path,
                                                                        extra):
    s = scene(4, ANIMATED)
    budget, n = forcing_bands(s, ("depth",), region=(5, 3, 77, 88))
    assert invoke("render", s, "-o", tmp_path / "full_#.exr", "-q", "--aov",
                  "depth").exit_code == 0
    # With --jobs 2 each worker gets half of --max-memory: twice the budget, the same bands.
    workers = 2 if extra else 1
    r = invoke("render", s, "-o", tmp_path / "part_#.exr", "-q", "--aov", "depth", "--stats",
               "--region", "5,3,77,88", "--max-memory", int(budget) * workers, *extra)
    assert r.exit_code == 0, r.output
    stats = sorted((json.loads(line) for line in r.stdout.splitlines()),
                   key=lambda s: s["frame"])
    assert [(s["frame"], s["bands"], s["region"]) for s in stats] == \
        [(1, n, [5, 3, 77, 88]), (2, n, [5, 3, 77, 88])]
    fulls = [read(tmp_path / f"full_{f}.exr")[0] for f in (1, 2)]
    assert fulls[0]["R"].tobytes() != fulls[1]["R"].tobytes()
    for f, full in zip((1, 2), fulls):
        part, spec = read(tmp_path / f"part_{f}.exr")
        assert (spec.x, spec.y, spec.width, spec.height) == (5, 3, 72, 85)
        assert spec.get_int_attribute("shadeline:bands") == n
        assert spec.get_int_attribute("shadeline:frame") == f
        for name in full:
            assert part[name].tobytes() == full[name][3:88, 5:77].tobytes(), (f, name)
    assert not any(".tmp-" in name for name in os.listdir(tmp_path))


def test_an_image_that_must_be_banded_into_a_format_that_cannot_take_it_is_refused(
        scene, tmp_path, monkeypatch):
    if oiio.ImageOutput.create(str(tmp_path / "x.webp")) is None:
        pytest.skip("this OpenImageIO writes no WebP")
    s = scene()
    budget, n = forcing_bands(s)
    (tmp_path / "keep.webp").write_bytes(b"precious")
    from renderer import pipeline
    rendered = []
    monkeypatch.setattr(pipeline, "_render", lambda *a: rendered.append(a))
    for command in ("render", "validate"):
        r = invoke(command, s, "-o", tmp_path / "keep.webp", "--max-memory", budget)
        assert r.exit_code == 2 and r.stderr.count("\n") == 1, r.output
        assert "keep.webp" in r.stderr and "cannot be written in parts" in r.stderr
        assert f"{n} bands" in r.stderr and ".exr" in r.stderr
    assert rendered == [] and (tmp_path / "keep.webp").read_bytes() == b"precious"
    assert sorted(os.listdir(tmp_path)) == ["keep.webp", "scene1.toml"]
    # In one piece the same format is no problem.
    monkeypatch.undo()
    assert invoke("render", s, "-o", tmp_path / "keep.webp", "-q").exit_code == 0
    assert read_native(tmp_path / "keep.webp").shape == (90, 120, 4)


def test_bad_budgets_are_usage_errors(scene):
    for value in ("lots", "0", "-5M", "1.5.3G"):
        r = invoke("render", scene(), "--max-memory", value)
        assert r.exit_code == 2 and "--max-memory" in r.stderr and r.stderr.count("\n") == 1


def test_progress_counts_bands_with_the_time_left():
    from cli import render as render_module

    class Clock:
        now = 100.0

        def __call__(self):
            return self.now
    clock = Clock()
    progress = render_module.Progress(enabled=False, clock=clock)
    progress("shade")
    assert progress.line(3.0) == "shadeline: shade         3.0 s"
    clock.now += 8.0
    progress.bands(2, 10)                 # two bands in 8 s: 32 s for the other eight
    assert progress.line(8.0) == "shadeline: band 2/10, 32 s left    8.0 s"
    assert progress.line(10.0) == "shadeline: band 2/10, 30 s left   10.0 s"
    clock.now += 32.0
    progress.bands(10, 10)
    assert progress.line(40.0) == "shadeline: band 10/10, 0 s left   40.0 s"
    # Among many images: the images' count, and the band of the one being made.
    many = render_module.Progress(enabled=False, clock=clock, images=3)
    many.image_done()
    many.bands(1, 4)
    assert many.line(50.0).startswith("shadeline: 1/3 images, band 1/4 ")
    many.image_done()                       # the next image starts without a band count
    assert many.line(60.0).startswith("shadeline: 2/3 images, 30 s left ")


# ---- memory, measured in a process of its own ----

# The peak of the process's own memory map, VmHWM: getrusage's ru_maxrss carries over the
# exec from the fork (the peak of this test process, which a Dask cluster or a render here
# makes larger than what is measured).
MEASURE = textwrap.dedent("""
    import resource, sys
    import cli.main
    try:
        cli.main.main(sys.argv[2:])
    except SystemExit as e:
        status = e.code
    from renderer.bands import peak_resident_bytes
    with open(sys.argv[1], "w") as f:
        f.write(f"{status} {peak_resident_bytes()}")
""")


def peak_bytes(tmp_path, *args):
    """Run `shadeline ARGS` in a process of its own; its peak resident memory in bytes."""
    report = tmp_path / "peak.txt"
    subprocess.run([sys.executable, "-c", MEASURE, str(report), *map(str, args)], check=True,
                   cwd=ROOT, timeout=600)
    status, peak = report.read_text().split()
    assert status in ("0", "None"), status
    return int(peak)


@pytest.mark.slow
def test_peak_memory_stays_within_a_budget_that_forces_bands(tmp_path):
    # 2400 x 2400 pixels: 98 MB of frame buffers (rgba and coverage) in one piece. A 24 MB
    # budget makes bands of about a hundred rows, three in flight (13 MB).
    s = tmp_path / "plain.toml"
    s.write_text(PLAIN)
    size = ["--width", 2400, "--height", 2400]
    # Once to compile and cache the kernels (compiling takes memory of its own), then the
    # process's memory with an image of 64 x 64 pixels: what every run has.
    peak_bytes(tmp_path, "render", s, "-o", tmp_path / "tiny.exr", "-q")
    baseline = peak_bytes(tmp_path, "render", s, "-o", tmp_path / "tiny.exr", "-q")
    whole = peak_bytes(tmp_path, "render", s, "-o", tmp_path / "whole.exr", "-q", *size)
    budget = 24 * 2 ** 20
    banded = peak_bytes(tmp_path, "render", s, "-o", tmp_path / "banded.exr", "-q", *size,
                        "--max-memory", "24M")
    plan = bands.plan(load_scene(s, ["render.width=2400", "render.height=2400"]),
                      max_memory=budget)
    assert plan.banded and len(plan.bands) >= 20
    # In one piece the image's buffers show; in bands only the budget does.
    assert whole - baseline > 80 * 2 ** 20, (whole, baseline)
    assert banded - baseline < budget + 8 * 2 ** 20, (banded, baseline)
    a, _ = read(tmp_path / "whole.exr")
    b, spec = read(tmp_path / "banded.exr")
    assert all(a[n].tobytes() == b[n].tobytes() for n in "RGBA")
    assert spec.get_int_attribute("shadeline:bands") == len(plan.bands)


# ---- interrupted ----

def start_banded_render(tmp_path):
    """`shadeline render` of a banded image in a process of its own; returns it, the target,
    and once the streamed file's temporary exists."""
    s = tmp_path / "plain.toml"
    s.write_text(PLAIN)
    target = tmp_path / "big.exr"
    p = subprocess.Popen([sys.executable, "-m", "cli", "render", str(s), "-o", str(target),
                          "-q", "--width", "3000", "--height", "6000", "--samples", "4",
                          "--max-memory", "32M"], cwd=ROOT, stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 300
    while not output.temporaries_of(target):
        assert p.poll() is None, p.communicate()
        assert time.monotonic() < deadline
        time.sleep(0.01)
    return p, target


@pytest.mark.slow
def test_a_banded_render_killed_mid_render_leaves_no_image_and_only_its_temporary(tmp_path):
    p, target = start_banded_render(tmp_path)
    time.sleep(0.5)
    p.send_signal(signal.SIGKILL)
    p.communicate(timeout=60)
    assert p.returncode == -signal.SIGKILL
    left = output.temporaries_of(target)
    assert not target.exists() and len(left) == 1
    # What is left is the hidden temporary of that target, which the scheme names (and
    # --resume, or anyone, removes); nothing else was written.
    assert sorted(os.listdir(tmp_path)) == sorted(["plain.toml", os.path.basename(left[0])])
    os.remove(left[0])


def test_a_banded_render_interrupted_by_ctrl_c_exits_130_leaving_nothing(tmp_path):
    p, target = start_banded_render(tmp_path)
    time.sleep(0.5)
    p.send_signal(signal.SIGINT)
    stdout, stderr = p.communicate(timeout=300)
    assert p.returncode == 130 and stderr.strip() == "", stderr
    assert sorted(os.listdir(tmp_path)) == ["plain.toml"]
