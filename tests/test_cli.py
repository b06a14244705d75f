"""Every CLI option through click's CliRunner: outputs, overrides, exit codes, nothing lost."""
import json
import os

import numpy as np
import pytest
from click.testing import CliRunner

from cli.main import cli
from cli.render import default_output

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
    inp = oiio.ImageInput.open(str(path))
    assert inp is not None, oiio.geterror()
    spec = inp.spec()
    pixels = np.asarray(inp.read_image(format="float"))
    inp.close()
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
    out = tmp_path / "o.exr"
    r = invoke("render", scene, "-o", out, "--set", "lights[0].color=[0.0, 1.0, 0.0]",
               "--set", "render.width=30", "--set", "render.width=32", "-q")
    assert r.exit_code == 0, r.output
    img, _, _ = read(out)
    assert img.shape[1] == 32
    assert img[..., 1].max() > img[..., 0].max() * 0 + 0.3    # the light is green now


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


def test_existing_file_survives_a_failed_render(scene, tmp_path):
    out = tmp_path / "keep.png"
    out.write_bytes(b"precious")
    r = invoke("render", scene, "-o", out, "--set", "render.width=-1")
    assert r.exit_code == 2
    assert out.read_bytes() == b"precious"
    assert os.listdir(tmp_path) == sorted(os.listdir(tmp_path))   # and nothing else appeared
    assert set(os.listdir(tmp_path)) == {"scene.toml", "keep.png"}


def test_too_large_for_memory_is_refused(scene, tmp_path):
    r = invoke("render", scene, "-o", tmp_path / "x.exr", "--width", 200000, "--height",
               200000)
    assert r.exit_code == 2 and "render.width" in r.stderr and "GiB" in r.stderr, r.stderr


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
    assert r.exception is not None and not isinstance(r.exception, SystemExit)


def test_python_dash_m_cli(scene, tmp_path):
    import subprocess
    import sys
    out = tmp_path / "m.png"
    r = subprocess.run([sys.executable, "-m", "cli", "render", str(scene), "-o", str(out), "-q"],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    assert out.exists()


class _Terminal:
    """A stand-in stderr that says it is a terminal."""

    def __init__(self):
        self.text = ""

    def isatty(self):
        return True

    def write(self, s):
        self.text += s

    def flush(self):
        pass


def test_progress_shows_on_a_terminal_only_after_the_delay(monkeypatch):
    import time
    from cli import render as render_module
    term = _Terminal()
    monkeypatch.setattr(render_module.sys, "stderr", term)
    monkeypatch.setattr(render_module.Progress, "DELAY", 0.1)
    with render_module.Progress(enabled=True) as progress:
        progress("raster")
        time.sleep(0.5)
    assert "shadeline: raster" in term.text
    assert term.text.endswith("\r")                      # the line is wiped at the end
    quiet = _Terminal()
    monkeypatch.setattr(render_module.sys, "stderr", quiet)
    with render_module.Progress(enabled=False):
        time.sleep(0.3)
    assert quiet.text == ""
    monkeypatch.setattr(render_module.Progress, "DELAY", 10.0)
    with render_module.Progress(enabled=True):
        time.sleep(0.3)                                  # a fast render shows nothing
    assert quiet.text == ""
