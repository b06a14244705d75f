"""`shadeline render --scheduler`: a real Dask scheduler and two real worker processes on
127.0.0.1, started here. The frames are those a local render makes, byte for byte; workers
need no scene file (the records and mesh arrays travel with the task); a task that fails is
retried `--retries` times; a worker killed (SIGKILL) mid-run has its frames rendered
elsewhere."""
import json
import logging
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from click.testing import CliRunner

distributed = pytest.importorskip("distributed")
oiio = pytest.importorskip("OpenImageIO")

from cli.main import cli  # noqa: E402
from renderer import batch, pipeline  # noqa: E402
from renderer.render_file import ImageOptions, render_image  # noqa: E402
from renderer.scene_file import load_scene  # noqa: E402
from tests.images import pixel_bytes as pixels, read_image, read_spec  # noqa: E402

# A real scheduler and workers per test: seconds each.
pytestmark = pytest.mark.slow

OBJ = "v -1 -1 0\nv 1 -1 0\nv 1 1 0\nv -1 1 0\nf 1 2 3\nf 1 3 4\n"

SCENE = """
[render]
width = 48
height = 36
[camera]
position = [0.0, 0.5, 4.0]
[ambient]
intensity = 0.1
[materials.m]
color = [0.9, 0.3, 0.2]
specular = 0.5
[[lights]]
type = "point"
position = [3.0, 3.0, 4.0]
[[objects]]
primitive = "sphere"
segments = 12
rings = 6
material = "m"
[[objects]]
mesh = "meshes/quad.obj"
scale = 3.0
translate = [0.0, 0.0, -1.5]
[animation]
end = 4
[[animation.tracks]]
path = "objects[0].rotate"
frames = [1, 4]
values = [[0, 0, 0], [0, 45, 0]]
"""

SLOW = SCENE.replace("width = 48\nheight = 36", "width = 240\nheight = 180\nsamples = 9") \
    .replace("end = 4", "end = 10").replace("frames = [1, 4]", "frames = [1, 10]") \
    .replace("segments = 12\nrings = 6", "segments = 96\nrings = 48")


@pytest.fixture(scope="module")
def cluster():
    """A scheduler and two single-threaded worker processes on loopback."""
    environ = dict(os.environ)            # a Nanny sets its workers' variables here too
    try:
        with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                      host="127.0.0.1", dashboard_address=None,
                                      silence_logs=logging.ERROR) as c:
            with distributed.Client(c) as client:
                client.wait_for_workers(2)
                yield c, client
    finally:
        os.environ.clear()
        os.environ.update(environ)


def write_scene(folder, text, name="anim.toml"):
    (folder / "meshes").mkdir(exist_ok=True)
    (folder / "meshes" / "quad.obj").write_text(OBJ)
    (folder / name).write_text(text)
    return folder / name


def shadeline(*args, cwd):
    return subprocess.Popen([sys.executable, "-m", "cli", "render", *map(str, args)], cwd=cwd,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def header(path):
    spec = read_spec(path)
    return {a.name: a.value for a in spec.extra_attribs
            if a.name not in ("shadeline:render_seconds", "DateTime")}


def names(folder):
    return sorted(p.name for p in folder.glob("f_*.exr"))


def test_frames_on_a_cluster_are_the_local_frames(cluster, tmp_path, monkeypatch):
    c, _ = cluster
    scene = write_scene(tmp_path, SCENE)
    local, remote = tmp_path / "local", tmp_path / "remote"
    local.mkdir(), remote.mkdir()
    monkeypatch.chdir(tmp_path)
    r = CliRunner().invoke(cli, ["render", "anim.toml", "-q", "-o", "local/f_#.exr",
                                 "--aov", "depth"], catch_exceptions=False)
    assert r.exit_code == 0, r.output
    # The scene file named relative to the client's folder, as a script would.
    p = shadeline("anim.toml", "-q", "-o", "remote/f_#.exr", "--aov", "depth", "--stats",
                  "--scheduler", c.scheduler_address, cwd=tmp_path)
    stdout, stderr = p.communicate(timeout=300)
    assert p.returncode == 0, stderr
    stats = [json.loads(line) for line in stdout.splitlines()]
    assert sorted((s["frame"], s["output"]) for s in stats) == \
        [(f, f"remote/f_{f}.exr") for f in range(1, 5)]
    assert {s["threads"] for s in stats} == {max(1, (os.cpu_count() or 1) // 2)}
    assert names(local) == names(remote) == [f"f_{f}.exr" for f in range(1, 5)]
    for name in names(local):
        assert pixels(local / name) == pixels(remote / name), name
        assert header(local / name) == header(remote / name), name
    assert header(remote / "f_1.exr")["shadeline:scene"] == str(scene)


def test_a_frame_too_large_for_the_budget_has_its_bands_rendered_on_the_cluster(cluster,
                                                                                tmp_path):
    # Frames 2 and 3 in bands of 16 rows or so: each band a task, written here in order.
    from renderer import bands
    c, _ = cluster
    path = write_scene(tmp_path, SCENE)
    whole = bands.plan(load_scene(path, frame=2), ("depth",)).whole_bytes
    budget = str(whole - 1)
    n = len(bands.plan(load_scene(path, frame=2), ("depth",), max_memory=whole - 1).bands)
    assert n > 1
    r = CliRunner().invoke(cli, ["render", str(path), "-q", "--frames", "2-3", "--aov", "depth",
                                 "-o", str(tmp_path / "local_#.exr")], catch_exceptions=False)
    assert r.exit_code == 0, r.output
    p = shadeline("anim.toml", "-q", "--frames", "2-3", "--aov", "depth", "-o", "remote_#.exr",
                  "--stats", "--max-memory", budget, "--scheduler", c.scheduler_address,
                  cwd=tmp_path)
    stdout, stderr = p.communicate(timeout=300)
    assert p.returncode == 0, stderr
    stats = [json.loads(line) for line in stdout.splitlines()]
    assert sorted((s["frame"], s["bands"]) for s in stats) == [(2, n), (3, n)]
    for f in (2, 3):
        assert pixels(tmp_path / f"remote_{f}.exr") == pixels(tmp_path / f"local_{f}.exr")
        assert header(tmp_path / f"remote_{f}.exr")["shadeline:bands"] == n
    assert not [name for name in os.listdir(tmp_path) if name.startswith(".")]
    # A region in one piece is a task of its own; the EXR keeps its data window.
    p = shadeline("anim.toml", "-q", "--frames", "2", "-o", "part_#.exr", "--region",
                  "7,5,40,30", "--scheduler", c.scheduler_address, cwd=tmp_path)
    assert p.communicate(timeout=300)[1] == "" and p.returncode == 0
    spec = read_spec(tmp_path / "part_2.exr")
    assert (spec.x, spec.y, spec.width, spec.height, spec.full_width) == (7, 5, 33, 25, 48)
    whole = read_image(tmp_path / "local_2.exr")[0]
    part = read_image(tmp_path / "part_2.exr")[0]
    assert part[..., :4].tobytes() == whole[5:30, 7:40, :4].tobytes()


def test_a_scheduler_file_names_the_cluster(cluster, tmp_path):
    c, _ = cluster
    write_scene(tmp_path, SCENE)
    file = tmp_path / "scheduler.json"
    # What `dask scheduler --scheduler-file` writes, as far as a client reads it.
    file.write_text(json.dumps({"type": "Scheduler", "address": c.scheduler_address}))
    p = shadeline("anim.toml", "-q", "-o", "f_#.png", "--frames", "2", "--scheduler", file,
                  cwd=tmp_path)
    assert p.communicate(timeout=300)[1] == "" and p.returncode == 0
    assert (tmp_path / "f_2.png").exists()


def test_a_worker_needs_no_scene_file(cluster, tmp_path):
    _, client = cluster
    path = write_scene(tmp_path, SCENE)
    scene = load_scene(path, frame=3)
    meshes = pipeline.load_meshes(scene)
    expected = render_image(scene, ImageOptions(), reuse=pipeline.Reuse()).rgba
    (tmp_path / "meshes" / "quad.obj").unlink()               # gone, here and everywhere
    path.unlink()
    got = client.submit(batch.render_remote, scene, ImageOptions(), meshes, pure=False)
    rendered = got.result(timeout=300)
    assert rendered.rgba.tobytes() == expected.tobytes()
    assert rendered.stats["frame"] == 3


# A fault on the workers: the first render of frame 3 anywhere on the cluster fails (a marker
# file, made once, says which render was first). Sent by value: workers cannot import tests.

def install_fault(marker):
    import os as _os

    from renderer import pipeline as _pipeline
    from renderer.errors import RenderError
    real = getattr(_pipeline, "_real_render", _pipeline.render)
    _pipeline._real_render = real

    def render(scene, **kwargs):
        if scene.frame == 3:
            try:
                fd = _os.open(marker, _os.O_CREAT | _os.O_EXCL | _os.O_WRONLY)
            except FileExistsError:
                pass
            else:
                _os.close(fd)
                raise RenderError("a failure on the worker")
        return real(scene, **kwargs)
    _pipeline.render = render


def remove_fault():
    from renderer import pipeline as _pipeline
    _pipeline.render = getattr(_pipeline, "_real_render", _pipeline.render)


@pytest.mark.parametrize("retries, status", [("0", 1), ("1", 0)])
def test_a_failed_task_is_retried_as_told(cluster, tmp_path, retries, status):
    import cloudpickle
    c, client = cluster
    write_scene(tmp_path, SCENE)
    cloudpickle.register_pickle_by_value(sys.modules[__name__])
    try:
        client.run(install_fault, str(tmp_path / "failed-once"))
        p = shadeline("anim.toml", "-q", "-o", "f_#.png", "--scheduler", c.scheduler_address,
                      "--retries", retries, cwd=tmp_path)
        stdout, stderr = p.communicate(timeout=300)
    finally:
        client.run(remove_fault)
        cloudpickle.unregister_pickle_by_value(sys.modules[__name__])
    assert p.returncode == status, stderr
    made = sorted(q.name for q in tmp_path.glob("f_*.png"))
    if status:
        assert made == ["f_1.png", "f_2.png", "f_4.png"]
        first, last = stderr.strip().splitlines()
        assert "f_3.png" in first and "a failure on the worker" in first
        assert last == "error: 1 of 4 images failed: f_3.png"
    else:
        assert made == [f"f_{f}.png" for f in range(1, 5)] and stderr == ""
    assert (tmp_path / "failed-once").exists()


def test_a_worker_killed_mid_run_has_its_frames_rendered_elsewhere(cluster, tmp_path):
    c, client = cluster
    write_scene(tmp_path, SLOW, "slow.toml")
    local = tmp_path / "local"
    local.mkdir()
    p = shadeline("slow.toml", "-q", "-o", "local/f_##.exr", cwd=tmp_path)
    assert p.communicate(timeout=600)[0] == "" and p.returncode == 0
    out = tmp_path / "out"
    out.mkdir()
    pids = client.run(os.getpid)
    p = shadeline("slow.toml", "-q", "-o", "out/f_##.exr", "--scheduler", c.scheduler_address,
                  cwd=tmp_path)
    try:
        # Once the first frame is back, kill a worker that is rendering one.
        deadline = time.monotonic() + 300
        while not names(out):
            assert p.poll() is None and time.monotonic() < deadline, p.communicate()
            time.sleep(0.02)
        busy = [a for a, keys in client.processing().items()
                if any(str(k).startswith("shadeline-") for k in keys)]
        assert busy, "no worker was rendering"
        os.kill(pids[busy[0]], signal.SIGKILL)
        stdout, stderr = p.communicate(timeout=600)
    finally:
        p.kill()
    assert p.returncode == 0, stderr
    assert names(out) == names(local) == [f"f_{f:02d}.exr" for f in range(1, 11)]
    for name in names(local):
        assert pixels(out / name) == pixels(local / name), name
    assert not [n for n in os.listdir(out) if n.startswith(".")]
    client.wait_for_workers(2, timeout=120)          # the nanny brings it back
