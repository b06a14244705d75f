"""Every CLI option through click's CliRunner: outputs, overrides, exit codes, nothing lost."""
import json
import os

import numpy as np
import pytest
from click.testing import CliRunner

from cli.main import cli
from cli.render import default_output
from tests.images import read_image

oiio = pytest.importorskip("OpenImageIO")

SCENE = """
[render]
width = 40
height = 30
shading = "phong"
[camera]
position = [0.0, 0.0, 4.0]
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
subdivisions = 2
material = "red"
"""


@pytest.fixture
def scene(tmp_path):
    p = tmp_path / "scene.toml"
    p.write_text(SCENE)
    return p


def invoke(*args):
    result = CliRunner().invoke(cli, [str(a) for a in args], catch_exceptions=False)
    return result


def read(path):
    pixels, spec = read_image(path)
    return pixels, list(spec.channelnames), spec


def test_render_exr_with_stats(scene, tmp_path):
    out = tmp_path / "a.exr"
    r = invoke("render", scene, "-o", out, "--stats", "-q")
    assert r.exit_code == 0, r.output
    stats = json.loads(r.stdout)
    assert stats["width"] == 40 and stats["height"] == 30 and stats["triangles"] > 0
    assert stats["effects"] == ["ambient", "diffuse", "specular"]
    assert set(stats["seconds"]) >= {"load", "geometry", "raster", "shade", "write", "total"}
    img, names, spec = read(out)
    assert img.shape == (30, 40, 4) and names == ["R", "G", "B", "A"]
    assert spec.format == oiio.FLOAT
    assert spec.getattribute("Software").startswith("shadeline")
    settings = json.loads(spec.getattribute("shadeline:settings"))
    assert settings["materials"]["red"]["diffuse"] == 0.8       # the default, filled in


def test_half_bits_and_formats(scene, tmp_path):
    assert invoke("render", scene, "-o", tmp_path / "h.exr", "--half", "-q").exit_code == 0
    assert read(tmp_path / "h.exr")[2].format == oiio.HALF
    assert invoke("render", scene, "-o", tmp_path / "b.png", "--bits", "16", "-q").exit_code == 0
    assert read(tmp_path / "b.png")[2].format == oiio.UINT16
    assert invoke("render", scene, "-o", tmp_path / "c.tif", "-q").exit_code == 0
    assert read(tmp_path / "c.tif")[2].format == oiio.UINT8
    assert invoke("render", scene, "-o", tmp_path / "d.hdr", "-q").exit_code == 0
    assert read(tmp_path / "d.hdr")[0].shape[2] == 3


def test_size_samples_and_shading_overrides(scene, tmp_path):
    out = tmp_path / "s.exr"
    r = invoke("render", scene, "-o", out, "--width", 24, "--height", 20, "--samples", 4,
               "--stats", "-q")
    assert r.exit_code == 0, r.output
    img, _, _ = read(out)
    assert img.shape[:2] == (20, 24)
    assert json.loads(r.stdout)["samples"] == 4
    assert set(np.unique(img[..., 3])) - {0.0, 1.0}           # antialiased edges
    flat = tmp_path / "f.exr"
    assert invoke("render", scene, "-o", flat, "--shading", "flat", "-q").exit_code == 0
    phong = tmp_path / "p.exr"
    assert invoke("render", scene, "-o", phong, "-q").exit_code == 0
    assert np.abs(read(flat)[0] - read(phong)[0]).max() > 0.01


def test_set_overrides_in_order(scene, tmp_path):
    # A white light, and the same light made green by --set: with no red or blue in the
    # light, those channels hold the ambient term alone, 0.1 x k_a (1) x colour, at every
    # covered pixel, while green is lit exactly as before. Of two --set of one key the last
    # wins: 30 then 32 wide, against the white render's --width 32 (the file says 40).
    white, green = tmp_path / "white.exr", tmp_path / "green.exr"
    assert invoke("render", scene, "-o", white, "--width", 32, "-q").exit_code == 0
    r = invoke("render", scene, "-o", green, "--set", "lights[0].color=[0.0, 1.0, 0.0]",
               "--set", "render.width=30", "--set", "render.width=32", "-q")
    assert r.exit_code == 0, r.output
    lit, img = read(white)[0], read(green)[0]
    assert img.shape == lit.shape == (30, 32, 4)
    covered = img[..., 3] > 0
    assert covered.sum() > 100 and (img[..., 3] == lit[..., 3]).all()
    np.testing.assert_allclose(img[..., 0][covered], 0.1 * 0.9, rtol=1e-6)
    np.testing.assert_allclose(img[..., 2][covered], 0.1 * 0.2, rtol=1e-6)
    np.testing.assert_allclose(img[..., 1], lit[..., 1], rtol=1e-6, atol=1e-7)
    assert lit[..., 0].max() > 0.5                  # the white light does light the red


def test_aovs_in_exr_and_beside_png(scene, tmp_path):
    out = tmp_path / "a.exr"
    r = invoke("render", scene, "-o", out, "--aov", "depth", "--aov", "normal",
               "--aov", "fragments", "-q")
    assert r.exit_code == 0, r.output
    img, names, _ = read(out)
    for ch in ("Z", "N.X", "N.Y", "N.Z", "fragments"):
        assert ch in names
    z = img[..., names.index("Z")]
    assert abs(z[15, 20] - 3.0) < 0.05 and z[0, 0] == 0
    png = tmp_path / "b.png"
    assert invoke("render", scene, "-o", png, "--aov", "depth", "-q").exit_code == 0
    assert (tmp_path / "b.depth.exr").exists()


def test_threads_give_identical_images(scene, tmp_path):
    for n in (1, 2):
        assert invoke("render", scene, "-o", tmp_path / f"t{n}.exr", "--threads", n,
                      "-q").exit_code == 0
    assert np.array_equal(read(tmp_path / "t1.exr")[0], read(tmp_path / "t2.exr")[0])


def test_default_output_name(scene, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert default_output(str(scene)) == "scene.png"
    assert invoke("render", scene, "-q").exit_code == 0
    assert (tmp_path / "scene.png").exists()


@pytest.mark.parametrize("args, needle", [
    (["--set", "camera.fov=0"], "camera.fov"),
    (["--set", "lights[3].color=[1,1,1]"], "lights[3]"),
    (["--set", "materials.red.shinines=3"], "shininess"),
    (["--set", "render.width.x=1"], "render.width"),
    (["--set", "fog.density=-0.1"], "fog.density"),
    (["--samples", "3"], "render.samples"),
    (["--bits", "12"], "--bits"),
    (["--shading", "toon"], "--shading"),
    (["--aov", "albedo"], "--aov"),
    (["--width", "0"], "--width"),
    (["--nonsense"], "--nonsense"),
])
def test_bad_input_is_one_error_line_exit_2_nothing_written(scene, tmp_path, args, needle):
    out = tmp_path / "never.png"
    r = invoke("render", scene, "-o", out, *args)
    assert r.exit_code == 2, r.output
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error:") and needle in lines[0], r.stderr
    assert "Traceback" not in r.output
    assert not out.exists()


@pytest.mark.parametrize("target", ["missing/out.png", "out.unknownext", "out"])
def test_bad_output_path(scene, tmp_path, target):
    r = invoke("render", scene, "-o", tmp_path / target)
    assert r.exit_code == 2 and r.stderr.startswith("error:"), r.output


def folder_bytes(folder):
    """Every file under `folder`, hidden ones too, by relative path: its bytes."""
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*"))
            if p.is_file()}


def test_existing_file_survives_a_failed_render(scene, tmp_path):
    out = tmp_path / "keep.png"
    out.write_bytes(b"precious")
    before = folder_bytes(tmp_path)
    r = invoke("render", scene, "-o", out, "--set", "render.width=-1")
    assert r.exit_code == 2
    assert folder_bytes(tmp_path) == before           # the same files, the same bytes


def test_a_render_failing_while_writing_leaves_no_temporary_and_the_old_file(scene, tmp_path,
                                                                             monkeypatch):
    # The disk fills up once the image's temporary has been written: the old file keeps its
    # bytes and the temporary is removed (no file appears, hidden or not).
    import errno

    from renderer import output
    write_one = output._write_one
    written = []

    def write_then_fail(final, temp, *args, **kwargs):
        write_one(final, temp, *args, **kwargs)
        written.append(temp)
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), temp)
    monkeypatch.setattr(output, "_write_one", write_then_fail)
    out = tmp_path / "keep.png"
    out.write_bytes(b"precious")
    before = folder_bytes(tmp_path)
    r = invoke("render", scene, "-o", out, "-q")
    assert r.exit_code == 2 and r.stderr.startswith("error:") and "keep.png" in r.stderr
    assert len(written) == 1 and os.path.dirname(written[0]) == str(tmp_path)
    assert folder_bytes(tmp_path) == before


def test_a_render_whose_aov_file_cannot_be_written_leaves_the_image_alone(scene, tmp_path):
    # out.png and out.depth.exr are written together: when the AOV's place is taken by a
    # folder, the earlier out.png must not have been replaced either.
    out = tmp_path / "keep.png"
    out.write_bytes(b"precious")
    (tmp_path / "keep.depth.exr").mkdir()
    before = folder_bytes(tmp_path)
    r = invoke("render", scene, "-o", out, "--aov", "depth", "-q")
    assert r.exit_code == 2, r.output
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error:") and "keep.depth.exr" in lines[0]
    assert folder_bytes(tmp_path) == before and (tmp_path / "keep.depth.exr").is_dir()


def test_too_large_for_memory_even_in_bands_is_refused(scene, tmp_path):
    r = invoke("render", scene, "-o", tmp_path / "x.exr", "--width", 200000, "--height",
               200000, "--max-memory", "64M")
    assert r.exit_code == 2 and "render.width" in r.stderr and "GiB" in r.stderr, r.stderr
    assert "--max-memory 64M" in r.stderr and list(tmp_path.iterdir()) == [scene]


def test_validate(scene, tmp_path):
    assert invoke("validate", scene).exit_code == 0
    bad = tmp_path / "bad.toml"
    bad.write_text('[render]\nwidth = 0\nshading = "toon"\n')
    r = invoke("validate", scene, bad)
    assert r.exit_code == 2
    assert "render.width" in r.stderr and "render.shading" in r.stderr
    assert len(r.stderr.strip().splitlines()) == 2


def test_validate_checks_meshes(tmp_path):
    (tmp_path / "bad.obj").write_text("v nan 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    p = tmp_path / "m.toml"
    p.write_text('[[objects]]\nmesh = "bad.obj"\n')
    r = invoke("validate", p)
    assert r.exit_code == 2 and "bad.obj" in r.stderr


def test_an_internal_error_is_one_error_line_and_exit_1(scene, tmp_path, monkeypatch):
    # A bug, not the input's fault: exit 1 (not 2), one `error:` line, no traceback, no image.
    from renderer import pipeline

    def broken(*args, **kwargs):
        raise ZeroDivisionError("deliberately broken")
    monkeypatch.setattr(pipeline, "render", broken)
    out = tmp_path / "never.png"
    r = invoke("render", scene, "-o", out)
    assert r.exit_code == 1, r.output
    assert r.stderr.strip().splitlines() == [
        "error: internal error: ZeroDivisionError: deliberately broken "
        "(run with --debug for a traceback)"]
    assert "Traceback" not in r.output and not out.exists()


def test_debug_shows_a_traceback(scene, tmp_path):
    r = CliRunner().invoke(cli, ["--debug", "render", str(scene), "--set", "render.width=0"])
    assert r.exit_code == 2 and "Traceback" in r.stderr     # exit status as without --debug


def test_python_dash_m_cli(scene, tmp_path):
    import subprocess
    import sys
    out = tmp_path / "m.png"
    r = subprocess.run([sys.executable, "-m", "cli", "render", str(scene), "-o", str(out), "-q"],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    assert out.exists()


class _Terminal:
    """A stand-in stderr that says it is a terminal (or not)."""

    def __init__(self, tty=True):
        import threading
        self.text = ""
        self.tty = tty
        self.written = threading.Event()

    def isatty(self):
        return self.tty

    def write(self, s):
        self.text += s
        self.written.set()

    def flush(self):
        pass


class _Clock:
    """A clock that moves only when told to."""

    def __init__(self):
        self.now = 1000.0

    def __call__(self):
        return self.now


def test_progress_shows_on_a_terminal_only_after_the_delay(monkeypatch):
    from renderer import progress as progress_module
    term, clock = _Terminal(), _Clock()
    monkeypatch.setattr(progress_module.sys, "stderr", term)
    progress = progress_module.Progress(enabled=True, clock=clock)
    progress("raster")
    clock.now += 0.75
    progress.tick()
    assert term.text == ""                               # a fast render shows nothing
    clock.now += 0.75                                    # past the delay of 1 s
    progress.tick()
    assert term.text == "\rshadeline: raster        1.5 s"
    progress("shade")
    clock.now += 2.0
    progress.tick()
    assert term.text.endswith("\rshadeline: shade         3.5 s")
    progress.__exit__(None, None, None)
    # The line is wiped at the end, as wide as the widest line shown.
    assert term.text.endswith("3.5 s\r" + " " * len("shadeline: shade         3.5 s") + "\r")


@pytest.mark.parametrize("enabled, tty", [(False, True), (True, False)])
def test_progress_never_shows_with_quiet_or_off_a_terminal(monkeypatch, enabled, tty):
    from renderer import progress as progress_module
    term, clock = _Terminal(tty), _Clock()
    monkeypatch.setattr(progress_module.sys, "stderr", term)
    with progress_module.Progress(enabled=enabled, clock=clock) as progress:
        progress("raster")
        clock.now += 100.0
        progress.tick()
    assert term.text == ""


def test_progress_thread_shows_the_line_by_itself(monkeypatch):
    # Entered on a terminal with the clock past the delay, the display's own thread writes
    # the line (waiting for it, however long that takes), and leaving wipes it.
    from renderer import progress as progress_module
    term, clock = _Terminal(), _Clock()
    monkeypatch.setattr(progress_module.sys, "stderr", term)
    with progress_module.Progress(enabled=True, clock=clock) as progress:
        progress("shade")
        clock.now += 5.0
        assert term.written.wait(timeout=120)
    assert term.text.startswith("\rshadeline: shade         5.0 s")
    assert term.text.endswith("\r" + " " * len("shadeline: shade         5.0 s") + "\r")
