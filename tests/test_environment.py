"""[environment]: the table's validation (one error line naming file and key, exit 2), the
lookup kernel against the float64 reference (colour, gradient, equirectangular image: the
u, v conventions by closed form), the environment as the background per sample, and that a
scene without one keeps its variant and its bytes."""
import math

import numpy as np
import pytest
from click.testing import CliRunner
from hypothesis import given, settings, strategies as st

from cli.main import cli
from renderer import pipeline
from renderer.effects import analyse, scene_effects
from renderer.environment import load_image, pack_row
from renderer.lookup import environment_at
from renderer.errors import SceneError
from renderer.reference import environment_radiance, render_analytic
from renderer.scene_file import parse_scene
from tests.images import read_image


@pytest.fixture(autouse=True)
def private_cache(tmp_path, monkeypatch):
    monkeypatch.setenv("SHADELINE_CACHE_DIR", str(tmp_path / "cache"))


def write_float_image(path, pixels):
    """pixels (H, W, C) as a float EXR (or whatever the extension names) via OpenImageIO."""
    import OpenImageIO as oiio
    pixels = np.ascontiguousarray(pixels, dtype=np.float32)
    h, w, c = pixels.shape
    out = oiio.ImageOutput.create(str(path))
    assert out.open(str(path), oiio.ImageSpec(w, h, c, oiio.FLOAT))
    assert out.write_image(pixels)
    out.close()
    return path


def sky_image(width=16, height=8):
    """A smooth equirectangular test image: every texel different, red by column, green by
    row, blue a mix."""
    i, j = np.meshgrid(np.arange(width), np.arange(height))
    return np.stack([(i + 1) / width, (j + 1) / height, 0.5 + 0.25 * np.sin(i + 2.0 * j)],
                    axis=2)


SPHERE = """
[render]
width = 40
height = 30
[camera]
position = [0.0, 0.0, 4.0]
fov = 50.0
[materials.m]
color = [0.8, 0.4, 0.2]
[[lights]]
type = "directional"
direction = [-1.0, -1.0, -1.0]
[[objects]]
primitive = "icosphere"
subdivisions = 3
material = "m"
"""


# --- the table ------------------------------------------------------------------------------

@pytest.mark.parametrize("table, key, words", [
    ("color = [1, 1, 1]\ntop = [1, 1, 1]\nbottom = [0, 0, 0]", "environment.top",
     "not color and top"),
    ("color = [1, 1, 1]\nimage = \"x.exr\"", "environment.image", "not color and image"),
    ("top = [1, 1, 1]", "environment.bottom", "top needs bottom"),
    ("bottom = [1, 1, 1]", "environment.top", "bottom needs top"),
    ("intensity = 2.0", "environment", "expected color, or top and bottom, or image"),
    ("colour = [1, 1, 1]", "environment.colour", "did you mean 'color'"),
    ("color = [1, -1, 1]", "environment.color[1]", ">= 0"),
    ("color = [1, 1, 1]\nintensity = -1.0", "environment.intensity", ">= 0"),
    ("image = \"missing.exr\"", "environment.image", "file not found: missing.exr"),
])
def test_bad_tables_name_the_key(table, key, words):
    with pytest.raises(SceneError) as e:
        parse_scene(SPHERE + "[environment]\n" + table)
    assert e.value.key_path == key and words in str(e.value)


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_an_image_with_a_texel_that_is_not_finite_is_refused(tmp_path, bad):
    pixels = sky_image()
    pixels[3, 5, 1] = bad
    write_float_image(tmp_path / "sky.exr", pixels)
    scene = tmp_path / "s.toml"
    scene.write_text(SPHERE + '[environment]\nimage = "sky.exr"\n')
    r = CliRunner().invoke(cli, ["render", str(scene), "-o", str(tmp_path / "out.png")])
    assert r.exit_code == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error:")
    assert "environment.image" in lines[0] and "sky.exr" in lines[0]
    assert "texel (5, 3)" in lines[0] and "finite" in lines[0]
    assert not (tmp_path / "out.png").exists()


def test_an_unreadable_image_names_path_and_key(tmp_path):
    (tmp_path / "sky.exr").write_bytes(b"not an image at all")
    scene = tmp_path / "s.toml"
    scene.write_text(SPHERE + '[environment]\nimage = "sky.exr"\n')
    r = CliRunner().invoke(cli, ["validate", str(scene)])
    assert r.exit_code == 2
    assert "environment.image" in r.stderr and "sky.exr" in r.stderr
    assert "cannot read the image" in r.stderr


def test_negative_texels_read_as_zero_and_integer_images_as_srgb(tmp_path):
    pixels = sky_image()
    pixels[0, 0] = [-0.5, 0.25, -1e-3]
    write_float_image(tmp_path / "sky.exr", pixels)
    got = load_image(tmp_path / "sky.exr")
    assert got[0, 0].tolist() == [0.0, 0.25, 0.0]
    np.testing.assert_array_equal(got[1:], pixels[1:].astype(np.float32))
    import OpenImageIO as oiio
    grey = np.full((2, 4, 3), 128, dtype=np.uint8)
    out = oiio.ImageOutput.create(str(tmp_path / "g.png"))
    out.open(str(tmp_path / "g.png"), oiio.ImageSpec(4, 2, 3, oiio.UINT8))
    out.write_image(grey)
    out.close()
    expected = ((128 / 255 + 0.055) / 1.055) ** 2.4
    np.testing.assert_allclose(load_image(tmp_path / "g.png"), expected, rtol=1e-6)


# --- the lookup -----------------------------------------------------------------------------

directions = st.tuples(*[st.floats(-1, 1)] * 3).filter(
    lambda v: math.sqrt(sum(x * x for x in v)) > 1e-3)


def _lookup(environment, d, texels_offset=0):
    row, texels = pack_row(environment, texels_offset)
    texels = np.concatenate([np.zeros(texels_offset, np.float32), texels]) \
        if texels_offset else texels
    if not len(texels):
        texels = np.zeros(1, np.float32)
    return np.array(environment_at(row, texels, np.float32(d[0]), np.float32(d[1]),
                                   np.float32(d[2])), dtype=np.float64)


@settings(max_examples=200, deadline=None)
@given(directions)
def test_the_kernel_is_the_reference_for_every_kind(tmp_path_factory, d):
    folder = tmp_path_factory.mktemp("env")
    write_float_image(folder / "sky.exr", sky_image())
    for table in ('color = [0.2, 0.5, 0.9]\nintensity = 1.5',
                  'top = [0.2, 0.4, 1.0]\nbottom = [0.3, 0.2, 0.1]\nintensity = 0.5',
                  'image = "sky.exr"\nintensity = 2.0'):
        scene = parse_scene(SPHERE + "[environment]\n" + table, path=str(folder / "s.toml"))
        d32 = np.array(d, dtype=np.float32).astype(np.float64)
        want = environment_radiance(scene, d32[None, :])[0]
        got = _lookup(scene.environment, d, texels_offset=7)
        np.testing.assert_allclose(got, want, rtol=2e-6, atol=2e-6)


def test_the_image_conventions_in_closed_form(tmp_path):
    # 8 x 4 texels: u = 0 at -Z lies between the last and the first column, +X at u = 1/4
    # between columns 1 and 2, the horizon (v = 1/2) between rows 1 and 2; straight up is
    # clamped to row 0.
    pixels = sky_image(8, 4)
    write_float_image(tmp_path / "sky.exr", pixels)
    scene = parse_scene(SPHERE + '[environment]\nimage = "sky.exr"\n',
                        path=str(tmp_path / "s.toml"))
    p = pixels.astype(np.float32).astype(np.float64)
    mean = (lambda *texels: sum(texels) / len(texels))
    np.testing.assert_allclose(_lookup(scene.environment, (0, 0, -1)),
                               mean(p[1, 7], p[1, 0], p[2, 7], p[2, 0]), rtol=1e-6)
    np.testing.assert_allclose(_lookup(scene.environment, (1, 0, 0)),
                               mean(p[1, 1], p[1, 2], p[2, 1], p[2, 2]), rtol=1e-6)
    np.testing.assert_allclose(_lookup(scene.environment, (0, 0, 1)),
                               mean(p[1, 3], p[1, 4], p[2, 3], p[2, 4]), rtol=1e-6)
    up = _lookup(scene.environment, (0, 1, 0))
    assert any(np.allclose(up, mean(p[0, i], p[0, (i + 1) % 8]), rtol=1e-6) for i in range(8))


def test_the_gradient_in_closed_form():
    scene = parse_scene(SPHERE + "[environment]\ntop = [1.0, 0.5, 0.0]\nbottom = [0.0, 0.5, 1.0]"
                        "\nintensity = 2.0\n")
    for d, t in (((0, 1, 0), 1.0), ((0, -1, 0), 0.0), ((1, 0, 0), 0.5), ((0, 1, 1), 0.5 + 0.5
                                                                          * math.sqrt(0.5))):
        want = 2.0 * (np.array([0.0, 0.5, 1.0]) + t * np.array([1.0, 0.0, -1.0]))
        np.testing.assert_allclose(_lookup(scene.environment, d), want, rtol=1e-6, atol=1e-7)
    # A zero direction reads as +Y: no NaN.
    np.testing.assert_allclose(_lookup(scene.environment, (0, 0, 0)), [2.0, 1.0, 0.0])


# --- the background -------------------------------------------------------------------------

@pytest.mark.parametrize("samples", [1, 4])
def test_the_background_is_the_environment_per_sample(tmp_path, samples):
    write_float_image(tmp_path / "sky.exr", sky_image(32, 16))
    for table in ('top = [0.2, 0.4, 1.0]\nbottom = [0.3, 0.2, 0.1]', 'image = "sky.exr"'):
        scene = parse_scene(SPHERE.replace("height = 30", f"height = 30\nsamples = {samples}")
                            + "[environment]\n" + table, path=str(tmp_path / "s.toml"))
        result = pipeline.render(scene)
        assert "environment" in result.stats["effects"]
        want = render_analytic(scene)
        empty = (result.rgba[..., 3] == 0) & (want[..., 3] == 0)
        assert empty.sum() > 600
        np.testing.assert_allclose(result.rgba[empty][:, :3], want[empty][:, :3], rtol=1e-5,
                                   atol=1e-5)
        # The surface is drawn over it as before (alpha = coverage).
        covered = (result.rgba[..., 3] == 1) & (want[..., 3] == 1)
        assert np.abs(result.rgba[covered] - want[covered]).max() < 0.02


def test_a_render_background_wins_and_the_unseen_environment_is_no_effect():
    with_background = SPHERE.replace("height = 30", "height = 30\nbackground = [0.1, 0.2, 0.3]")
    plain = parse_scene(with_background)
    hidden = parse_scene(with_background + "[environment]\ntop = [1, 1, 1]\nbottom = [0, 0, 0]\n")
    found = analyse(hidden)
    assert not found["environment"].on and "background is set" in found["environment"].why
    a, b = pipeline.render(plain), pipeline.render(hidden)
    assert a.stats["variant"] == b.stats["variant"] and a.stats["effects"] == b.stats["effects"]
    assert a.rgba.tobytes() == b.rgba.tobytes()


def test_without_an_environment_the_variant_and_the_bytes_are_todays():
    # A uniform environment of the background colour draws the same bytes as the colour:
    # its path in the image's kernels changes nothing else, and the formula's variant of a
    # scene with the environment as its only new effect is the variant without it.
    colour = "[0.25, 0.5, 0.75]"
    plain = parse_scene(SPHERE.replace("height = 30", f"height = 30\nbackground = {colour}"))
    shown = parse_scene(SPHERE + f"[environment]\ncolor = {colour}\n")
    a, b = pipeline.render(plain), pipeline.render(shown)
    assert "environment" not in a.stats["effects"] and "reflection" not in a.stats["effects"]
    assert b.stats["effects"] == sorted(a.stats["effects"] + ["environment"])
    assert a.stats["variant"] == b.stats["variant"]
    assert a.rgba[..., :3].tobytes() == b.rgba[..., :3].tobytes()
    assert a.rgba.tobytes() == b.rgba.tobytes()
    assert scene_effects(plain) == a.stats["effects"]


def test_the_environment_behind_a_spectral_render_is_the_rgb_one():
    # The background is added, never multiplied: in bands it is the same environment.
    text = SPHERE + "[environment]\ntop = [0.2, 0.4, 1.0]\nbottom = [0.3, 0.2, 0.1]\n"
    rgb = pipeline.render(parse_scene(text))
    bands = pipeline.render(parse_scene(text.replace("height = 30", "height = 30\n"
                                                     "wavelengths = 8")))
    assert "spectral" in bands.stats["effects"] and "environment" in bands.stats["effects"]
    empty = rgb.rgba[..., 3] == 0
    assert empty.sum() > 600
    assert rgb.rgba[empty].tobytes() == bands.rgba[empty].tobytes()


def test_the_environment_in_bands_and_in_a_region(tmp_path):
    # A banded image and a region are the same pixels as the whole.
    write_float_image(tmp_path / "sky.exr", sky_image(32, 16))
    scene = parse_scene(SPHERE + '[environment]\nimage = "sky.exr"\n',
                        path=str(tmp_path / "s.toml"))
    whole = pipeline.render(scene).rgba
    part = pipeline.render(scene, rows=(5, 21), columns=(3, 31)).rgba
    assert part.tobytes() == whole[5:21, 3:31].tobytes()


def test_the_cli_writes_the_environment(tmp_path):
    scene = tmp_path / "s.toml"
    scene.write_text(SPHERE + "[environment]\ncolor = [0.5, 0.25, 0.125]\nintensity = 2.0\n")
    r = CliRunner().invoke(cli, ["render", str(scene), "-o", str(tmp_path / "o.exr"),
                                 "--stats", "-q"])
    assert r.exit_code == 0, r.output
    import json
    stats = json.loads(r.stdout.strip().splitlines()[-1])
    assert "environment" in stats["effects"]
    image, _ = read_image(tmp_path / "o.exr")
    assert image[0, 0].tolist() == [1.0, 0.5, 0.25, 0.0]


def test_set_adds_an_environment_and_a_track_animates_it(tmp_path):
    scene = tmp_path / "s.toml"
    scene.write_text(SPHERE + "[animation]\nend = 3\n[[animation.tracks]]\n"
                     "path = \"environment.intensity\"\nframes = [1, 3]\nvalues = [1.0, 3.0]\n")
    r = CliRunner().invoke(cli, ["render", str(scene), "-o", str(tmp_path / "f_#.exr"), "-q",
                                 "--set", "environment.color=[0.25, 0.125, 0.5]"])
    assert r.exit_code == 0, r.output
    first, _ = read_image(tmp_path / "f_1.exr")
    last, _ = read_image(tmp_path / "f_3.exr")
    assert first[0, 0, :3].tolist() == [0.25, 0.125, 0.5]
    assert last[0, 0, :3].tolist() == [0.75, 0.375, 1.5]
