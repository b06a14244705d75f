"""Many images from one command (CLI.md, "Many images"), through the CLI: frames and scenes in
one process, each image what a render from nothing gives; --stats as JSON Lines; --jobs
workers byte-identical to --jobs 1; --resume after a run killed with SIGKILL; an image that
fails not stopping the rest; a worker killed mid-run and its image tried again."""
import json
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
from click.testing import CliRunner

from cli.main import cli
from renderer import animation, pipeline, render_file
from renderer.errors import RenderError
from renderer.scene_file import load_scene
from tests.images import pixel_bytes, read_image as read

oiio = pytest.importorskip("OpenImageIO")

SCENE = """
[render]
width = 32
height = 24
[camera]
position = [0.0, 0.0, 4.0]
fov = 40.0
[ambient]
intensity = 0.1
[materials.m]
color = [0.9, 0.3, 0.2]
specular = 0.5
shininess = 30.0
[[lights]]
type = "point"
position = [3.0, 3.0, 4.0]
shadows = true
shadow_map_size = 64
[[objects]]
primitive = "sphere"
segments = 12
rings = 6
material = "m"
[[objects]]
primitive = "plane"
size = 6.0
translate = [0.0, -1.0, 0.0]
[animation]
start = 1
end = 6
[[animation.tracks]]
path = "objects[0].rotate"
frames = [1, 6]
values = [[0, 0, 0], [0, 60, 0]]
[[animation.tracks]]
path = "camera.position"
frames = [1, 6]
values = [[0.0, 0.0, 4.0], [1.0, 1.0, 4.0]]
interpolation = "smooth"
"""

STATIC = SCENE[:SCENE.index("[animation]")]


@pytest.fixture
def scene(tmp_path):
    p = tmp_path / "anim.toml"
    p.write_text(SCENE)
    return p


def invoke(*args):
    return CliRunner().invoke(cli, [str(a) for a in args])


def header(path):
    """Every metadata attribute of an image but its times (of the render, of the write)."""
    spec = read(path)[1]
    return {a.name: a.value for a in spec.extra_attribs
            if a.name not in ("shadeline:render_seconds", "DateTime")}


def stats_lines(result):
    return [json.loads(line) for line in result.stdout.splitlines()]


# --- one process, many images ----------------------------------------------------------------

def test_an_animation_renders_every_frame_under_the_default_names(scene, tmp_path,
                                                                  monkeypatch):
    monkeypatch.chdir(tmp_path)
    r = invoke("render", scene, "-q", "--stats")
    assert r.exit_code == 0, r.output
    names = [f"anim_{f:04d}.png" for f in range(1, 7)]
    assert sorted(p.name for p in tmp_path.glob("*.png")) == names
    lines = stats_lines(r)
    assert [(s["scene"], s["frame"], s["output"]) for s in lines] == \
        [(str(scene), f, n) for f, n in zip(range(1, 7), names)]
    for s in lines:                       # every key of the one-image --stats, per image
        assert {"width", "height", "triangles", "pixels_shaded", "effects", "variant",
                "seconds"} <= set(s)
        assert set(s["seconds"]) >= {"load", "geometry", "raster", "shade", "write", "total"}
    assert len({pixel_bytes(tmp_path / n) for n in names}) == 6      # every frame differs


def test_each_image_of_a_sequence_is_its_frame_rendered_from_nothing(scene, tmp_path):
    r = invoke("render", scene, "-q", "-o", tmp_path / "f_#.exr", "--aov", "depth")
    assert r.exit_code == 0, r.output
    first = load_scene(scene)
    for frame in range(1, 7):
        fresh = pipeline.render(animation.frame_scene(first, frame), aovs=("depth",),
                                reuse=None)
        pixels, _ = read(tmp_path / f"f_{frame}.exr")
        assert pixels[..., :4].tobytes() == fresh.rgba.tobytes(), frame
        assert pixels[..., 4].tobytes() == fresh.aovs["depth"][..., 0].tobytes(), frame


def test_frames_and_scenes_in_one_process_reuse_what_did_not_change(tmp_path):
    # Only the camera moves: the two meshes, the geometry and the point light's six shadow
    # maps are made once for all six frames, and once more for nothing in a second scene
    # file of the same objects (its light elsewhere: its own maps).
    moving_camera = SCENE[:SCENE.index("[[animation.tracks]]\npath = \"objects[0]")] + \
        SCENE[SCENE.index("[[animation.tracks]]\npath = \"camera"):]
    (tmp_path / "a.toml").write_text(moving_camera)
    (tmp_path / "b.toml").write_text(moving_camera.replace("position = [3.0, 3.0, 4.0]",
                                                           "position = [-3.0, 3.0, 4.0]"))
    pipeline.REUSE.clear()
    pipeline.REUSE.builds.update({k: 0 for k in pipeline.REUSE.builds})
    r = invoke("render", tmp_path / "a.toml", tmp_path / "b.toml", "-q", "-o",
               tmp_path / "{scene}_#.exr")
    assert r.exit_code == 0, r.output
    assert pipeline.REUSE.builds == {"mesh": 2, "geometry": 1, "shadow map": 12}
    for name in ("a", "b"):
        first = load_scene(tmp_path / f"{name}.toml")
        for frame in (1, 6):
            fresh = pipeline.render(animation.frame_scene(first, frame), reuse=None).rgba
            assert read(tmp_path / f"{name}_{frame}.exr")[0].tobytes() == fresh.tobytes()


def test_a_frame_past_the_end_holds_the_last_values(scene, tmp_path):
    r = invoke("render", scene, "-q", "-o", tmp_path / "f_##.png", "--frames", "6,9-10")
    assert r.exit_code == 0, r.output
    assert sorted(p.name for p in tmp_path.glob("*.png")) == ["f_06.png", "f_09.png",
                                                              "f_10.png"]
    assert pixel_bytes(tmp_path / "f_06.png") == pixel_bytes(tmp_path / "f_10.png")


def test_several_scenes_and_their_pattern(scene, tmp_path):
    other = tmp_path / "still.toml"
    other.write_text(STATIC)
    out = tmp_path / "out"
    out.mkdir()
    r = invoke("render", scene, other, "-q", "-o", out / "{scene}-#.png", "--frames", "2-3",
               "--stats")
    assert r.exit_code == 0, r.output
    assert sorted(p.name for p in out.iterdir()) == ["anim-2.png", "anim-3.png",
                                                     "still-2.png", "still-3.png"]
    assert [(Path(s["scene"]).name, s["frame"]) for s in stats_lines(r)] == \
        [("anim.toml", 2), ("anim.toml", 3), ("still.toml", 2), ("still.toml", 3)]
    # A scene without [animation] is the same scene at every frame.
    assert pixel_bytes(out / "still-2.png") == pixel_bytes(out / "still-3.png")
    # Without {scene} the names would collide: refused before anything is written.
    r = invoke("render", scene, other, "-q", "-o", tmp_path / "x_####.png")
    assert r.exit_code == 2 and "{scene}" in r.stderr and not list(tmp_path.glob("x_*"))
    r = invoke("render", scene, other, "-q", "--frames", "1", "-o", tmp_path / "x.png")
    assert r.exit_code == 2 and "several scenes need {scene}" in r.stderr


def test_one_still_scene_is_one_image_as_before(tmp_path, monkeypatch):
    (tmp_path / "still.toml").write_text(STATIC)
    monkeypatch.chdir(tmp_path)
    r = invoke("render", "still.toml", "-q", "--stats")
    assert r.exit_code == 0, r.output
    assert sorted(os.listdir(tmp_path)) == ["still.png", "still.toml"]
    s, = stats_lines(r)
    assert (s["scene"], s["frame"], s["output"]) == ("still.toml", 1, "still.png")
    # --frames makes frames of it: the frame-numbered default.
    assert invoke("render", "still.toml", "-q", "--frames", "1-2").exit_code == 0
    assert {"still_0001.png", "still_0002.png"} <= set(os.listdir(tmp_path))


def test_a_bad_mesh_is_refused_before_the_first_of_many_images(tmp_path):
    (tmp_path / "bad.obj").write_text("v nan 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    (tmp_path / "m.toml").write_text(SCENE + '[[objects]]\nmesh = "bad.obj"\n')
    r = invoke("render", tmp_path / "m.toml", "-q", "-o", tmp_path / "f_#.png")
    assert r.exit_code == 2, r.output
    line, = r.stderr.strip().splitlines()
    assert line.startswith(f"error: {tmp_path / 'm.toml'}: objects[2].mesh: ") and \
        "bad.obj" in line
    assert list(tmp_path.glob("f_*")) == []


def test_a_malformed_frame_spec_is_exit_2(scene, tmp_path):
    r = invoke("render", scene, "-o", tmp_path / "f_#.png", "--frames", "3-1")
    assert r.exit_code == 2 and r.stderr.startswith("error: --frames 3-1"), r.output
    assert list(tmp_path.glob("f_*")) == []


def test_an_image_is_written_while_the_next_renders(scene, tmp_path, monkeypatch):
    # Frame 1's write waits until frame 2's render has begun: were the writes made in turn
    # with the renders, it would wait in vain.
    real_render, real_write = pipeline.render, render_file.write_rendered
    second_started = threading.Event()
    seen = []

    def render(scene, **kwargs):
        if scene.frame == 2:
            second_started.set()
        return real_render(scene, **kwargs)

    def write(rendered, path, options):
        if rendered.stats["frame"] == 1:
            seen.append((second_started.wait(timeout=30),
                         threading.current_thread() is threading.main_thread()))
        return real_write(rendered, path, options)
    monkeypatch.setattr(pipeline, "render", render)
    monkeypatch.setattr(render_file, "write_rendered", write)
    r = invoke("render", scene, "-q", "-o", tmp_path / "f_#.png", "--frames", "1-3")
    assert r.exit_code == 0, r.output
    assert seen == [(True, False)]
    assert len(list(tmp_path.glob("f_*.png"))) == 3


# --- failures ------------------------------------------------------------------------------

def failing_on(frames, error, monkeypatch, times=None):
    """pipeline.render raising `error` for the frames `frames` (each the first `times`
    times, or always)."""
    real = pipeline.render
    count = {}

    def render(scene, **kwargs):
        if scene.frame in frames:
            count[scene.frame] = count.get(scene.frame, 0) + 1
            if times is None or count[scene.frame] <= times:
                raise error
        return real(scene, **kwargs)
    monkeypatch.setattr(pipeline, "render", render)
    return count


def test_an_image_that_fails_does_not_stop_the_rest(scene, tmp_path, monkeypatch):
    failing_on({2, 5}, RenderError("the render failed"), monkeypatch)
    r = invoke("render", scene, "-q", "-o", tmp_path / "f_#.png", "--stats")
    assert r.exit_code == 1, r.output
    assert sorted(p.name for p in tmp_path.glob("f_*")) == ["f_1.png", "f_3.png", "f_4.png",
                                                           "f_6.png"]
    assert [s["frame"] for s in stats_lines(r)] == [1, 3, 4, 6]
    lines = r.stderr.strip().splitlines()
    assert lines[:2] == [f"error: {tmp_path}/f_{f}.png ({scene} frame {f}): the render failed"
                         for f in (2, 5)]
    assert lines[2] == f"error: 2 of 6 images failed: {tmp_path}/f_2.png, {tmp_path}/f_5.png"
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]


def test_a_bug_in_one_image_is_named_and_the_rest_render(scene, tmp_path, monkeypatch):
    failing_on({3}, ZeroDivisionError("a bug"), monkeypatch)
    r = invoke("render", scene, "-q", "-o", tmp_path / "f_#.png")
    assert r.exit_code == 1
    assert "f_3.png" in r.stderr and "internal error: ZeroDivisionError: a bug" in r.stderr
    assert len(list(tmp_path.glob("f_*.png"))) == 5


@pytest.mark.parametrize("retries, status, images", [(None, 1, 5), ("1", 1, 5), ("2", 0, 6)])
def test_retries_try_a_failed_image_again(scene, tmp_path, monkeypatch, retries, status,
                                          images):
    count = failing_on({4}, RenderError("flaky"), monkeypatch, times=2)
    args = ["--retries", retries] if retries else []
    r = invoke("render", scene, "-q", "-o", tmp_path / "f_#.png", *args)
    assert r.exit_code == status, r.output
    assert count[4] == 1 + int(retries or 0) and len(list(tmp_path.glob("f_*.png"))) == images


def test_ctrl_c_in_a_sequence_leaves_only_complete_images(scene, tmp_path, monkeypatch):
    from renderer import output
    real = output._write_one

    def interrupted_at_frame_3(final, temp, *args, **kwargs):
        if final.endswith("f_3.png"):
            with open(temp, "wb") as f:
                f.write(b"half an image")
            raise KeyboardInterrupt
        return real(final, temp, *args, **kwargs)
    monkeypatch.setattr(output, "_write_one", interrupted_at_frame_3)
    r = invoke("render", scene, "-q", "-o", tmp_path / "f_#.png")
    assert r.exit_code == 130 and r.stderr.strip() == "", r.output
    assert sorted(os.listdir(tmp_path)) == ["anim.toml", "f_1.png", "f_2.png"]


def test_jobs_and_a_scheduler_are_one_or_the_other(scene, tmp_path):
    r = invoke("render", scene, "-o", tmp_path / "f_#.png", "--jobs", 2, "--scheduler",
               "tcp://127.0.0.1:8786")
    assert r.exit_code == 2 and "--jobs and --scheduler" in r.stderr
    r = invoke("render", scene, "-o", tmp_path / "f_#.png", "--scheduler", tmp_path / "none")
    assert r.exit_code == 2 and "neither an address" in r.stderr
    assert list(tmp_path.glob("f_*")) == []


def test_the_progress_counts_images_and_the_time_left(monkeypatch):
    from renderer import progress as progress_module

    class Terminal:
        text = ""

        def isatty(self):
            return True

        def write(self, s):
            self.text += s

        def flush(self):
            pass
    term = Terminal()
    monkeypatch.setattr(progress_module.sys, "stderr", term)
    now = [100.0]
    p = progress_module.Progress(enabled=True, clock=lambda: now[0], images=12)
    now[0] += 2.0
    for _ in range(3):
        p.image_done()
    p.tick()
    assert term.text.startswith("\rshadeline: 3/12 images, 6 s left")     # 2 s per 3 images
    assert term.text.endswith("2.0 s")


# --- worker processes ----------------------------------------------------------------------

@pytest.mark.slow
def test_jobs_give_byte_identical_images(scene, tmp_path):
    for jobs in (1, 2):
        (tmp_path / f"j{jobs}").mkdir()
        r = invoke("render", scene, "-q", "-o", tmp_path / f"j{jobs}" / "f_#.exr",
                   "--aov", "normal", "--jobs", jobs, "--stats")
        assert r.exit_code == 0, r.output
        lines = stats_lines(r)
        assert sorted(s["frame"] for s in lines) == list(range(1, 7))
        if jobs == 2:                         # each worker its share of the cores
            share = max(1, len(os.sched_getaffinity(0)) // 2)
            assert {s["threads"] for s in lines} == {share}
    for frame in range(1, 7):
        a, b = (tmp_path / f"j{j}" / f"f_{frame}.exr" for j in (1, 2))
        assert pixel_bytes(a) == pixel_bytes(b), frame
        assert header(a) == header(b), frame


ROOT = Path(__file__).resolve().parent.parent

SLOW = SCENE.replace("width = 32\nheight = 24", "width = 240\nheight = 180\nsamples = 9") \
    .replace("end = 6", "end = 10").replace("frames = [1, 6]", "frames = [1, 10]") \
    .replace("segments = 12\nrings = 6", "segments = 96\nrings = 48") \
    .replace("shadow_map_size = 64", "shadow_map_size = 1024")


def shadeline(*args, **kwargs):
    return subprocess.Popen([sys.executable, "-m", "cli", "render", *map(str, args)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, **kwargs)


def wait_for(condition, timeout=300, what="the condition"):
    deadline = time.monotonic() + timeout
    while not condition():
        assert time.monotonic() < deadline, f"timed out waiting for {what}"
        time.sleep(0.02)


def images_in(folder):
    return sorted(p.name for p in folder.glob("f_*.png"))


def workers_of(pid):
    import psutil
    return [c for c in psutil.Process(pid).children()
            if any("spawn_main" in part for part in c.cmdline())]


@pytest.fixture(scope="module")
def slow_reference(tmp_path_factory):
    """The slow scene and its 10 frames rendered in one uninterrupted run."""
    folder = tmp_path_factory.mktemp("reference")
    (folder / "slow.toml").write_text(SLOW)
    p = shadeline(folder / "slow.toml", "-q", "-o", folder / "f_##.png")
    out, err = p.communicate(timeout=600)
    assert p.returncode == 0, err
    return folder


@pytest.mark.slow
@pytest.mark.parametrize("jobs", [1, 2])
def test_a_run_killed_mid_sequence_resumes_exactly_the_missing_images(slow_reference,
                                                                       tmp_path, jobs):
    scene = tmp_path / "slow.toml"
    scene.write_text(SLOW)
    out = tmp_path / "out"
    out.mkdir()
    p = shadeline(scene, "-q", "-o", out / "f_##.png", "--jobs", jobs)
    try:
        wait_for(lambda: images_in(out) or p.poll() is not None, what="the first image")
        workers = workers_of(p.pid) if jobs > 1 else []
        p.send_signal(signal.SIGKILL)
        p.wait(timeout=60)
    finally:
        p.kill()
    for w in workers:                     # the workers end with their parent
        w.wait(timeout=60)
    done = images_in(out)
    assert 0 < len(done) < 10, done
    # Only complete images: each is the uninterrupted run's, pixel for pixel.
    for name in done:
        assert pixel_bytes(out / name) == pixel_bytes(slow_reference / name), name
    stamps = {name: os.stat(out / name).st_mtime_ns for name in done}
    # A temporary an interrupted write leaves (as a kill mid-write would).
    (out / ".f_10.png.tmp-0123456789ab.png").write_bytes(b"half an image")
    r = shadeline(scene, "-q", "-o", out / "f_##.png", "--resume", "--stats", "--jobs", jobs)
    stdout, stderr = r.communicate(timeout=600)
    assert r.returncode == 0, stderr
    rendered = sorted(Path(json.loads(line)["output"]).name for line in stdout.splitlines())
    assert rendered == sorted(set(images_in(slow_reference)) - set(done))
    assert sorted(os.listdir(out)) == images_in(slow_reference)      # no temporary left
    for name in images_in(slow_reference):
        assert pixel_bytes(out / name) == pixel_bytes(slow_reference / name), name
    assert {name: os.stat(out / name).st_mtime_ns for name in done} == stamps
    # A second --resume has nothing to do.
    r = shadeline(scene, "-q", "-o", out / "f_##.png", "--resume", "--stats")
    assert r.communicate(timeout=300)[0] == "" and r.returncode == 0


@pytest.mark.slow
@pytest.mark.parametrize("retries", [0, 1])
def test_a_worker_killed_mid_run_fails_its_image_or_retries_it(slow_reference, tmp_path,
                                                               retries):
    scene = tmp_path / "slow.toml"
    scene.write_text(SLOW)
    out = tmp_path / "out"
    out.mkdir()
    p = shadeline(scene, "-q", "-o", out / "f_##.png", "--jobs", 2, "--retries", retries)
    try:
        wait_for(lambda: images_in(out) or p.poll() is not None, what="the first image")
        victim = workers_of(p.pid)[0]
        victim.send_signal(signal.SIGKILL)
        stdout, stderr = p.communicate(timeout=600)
    finally:
        p.kill()
    if retries:
        assert p.returncode == 0, stderr
        assert images_in(out) == images_in(slow_reference)
    else:
        assert p.returncode == 1, stderr
        lines = stderr.strip().splitlines()
        assert len(lines) == 2 and "worker process died (killed by SIGKILL)" in lines[0], stderr
        assert lines[1].startswith("error: 1 of 10 images failed: ")
        assert len(images_in(out)) == 9
    for name in images_in(out):
        assert pixel_bytes(out / name) == pixel_bytes(slow_reference / name), name
    assert not [n for n in os.listdir(out) if n.startswith(".")]


@pytest.mark.slow
def test_jobs_share_the_memory_budget(scene, tmp_path):
    # A budget one image fits in one piece, but not two at once: with --jobs 2 each worker
    # gets half of it and makes its images in bands, the same bytes.
    from renderer import bands
    sets = ["render.width=256", "render.height=256"]
    whole = bands.plan(load_scene(scene, overrides=sets), (), max_memory=2 ** 40).whole_bytes
    budget = int(whole * 1.6)
    used = {}
    for jobs in (1, 2):
        (tmp_path / f"j{jobs}").mkdir()
        r = invoke("render", scene, "-q", "-o", tmp_path / f"j{jobs}" / "f_#.png",
                   "--frames", "1-2", "--set", sets[0], "--set", sets[1], "--max-memory",
                   budget, "--jobs", jobs, "--stats")
        assert r.exit_code == 0, r.output
        used[jobs] = sorted(s["bands"] for s in stats_lines(r))
    assert used[1] == [1, 1]
    assert min(used[2]) > 1, used
    for frame in (1, 2):
        a, b = (tmp_path / f"j{j}" / f"f_{frame}.png" for j in (1, 2))
        assert pixel_bytes(a) == pixel_bytes(b), frame


def test_the_budget_is_shared_among_the_workers():
    from renderer.batch import shared_budget
    from renderer.render_file import ImageOptions
    options = ImageOptions(max_memory=1000)
    assert shared_budget(options, 1) is options
    assert shared_budget(options, 4).max_memory == 250
    assert shared_budget(ImageOptions(), 2).max_memory > 0          # half the available, halved


def test_a_share_too_small_for_a_band_says_so(scene, tmp_path):
    from renderer import bands
    sets = ["render.width=256", "render.height=256"]
    # The smallest budget that takes a band of 16 rows (one image alone fits it).
    low, high = 1, 2 ** 34
    while high - low > 1:
        mid = (low + high) // 2
        try:
            bands.plan(load_scene(scene, overrides=sets), (), max_memory=mid)
            high = mid
        except Exception:
            low = mid
    r = invoke("render", scene, "-q", "-o", tmp_path / "f_#.png", "--frames", "1-2",
               "--set", sets[0], "--set", sets[1], "--max-memory", high, "--jobs", 2)
    assert r.exit_code == 2
    assert "each worker's share: --jobs 2" in r.stderr and r.stderr.count("error:") == 1
    assert not list(tmp_path.glob("f_*"))
