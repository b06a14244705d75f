"""`shadeline explain` and `shadeline cost`, through CliRunner, and `effects.without`."""
import json
from pathlib import Path

import pytest
from click.testing import CliRunner

from cli.main import cli
from renderer.effects import EFFECT_NAMES, analyse, scene_effects, without
from renderer.scene_file import parse_scene

PROFILE = Path(__file__).resolve().parent.parent / "scenes" / "profiles" / "wallwash.ies"
SCENE = """
[render]
width = 32
height = 24
wavelengths = 8
[camera]
position = [0.0, 0.0, 4.0]
[ambient]
intensity = 0.1
[materials.m]
color = [0.8, 0.5, 0.2]
specular = 0.5
shininess = 20.0
highlight = "anisotropic"
shininess_u = 10.0
shininess_v = 40.0
fresnel = "schlick"
emission = [0.05, 0.0, 0.0]
opacity = 0.8
[[lights]]
type = "spot"
position = [2.0, 2.0, 3.0]
direction = [-2.0, -2.0, -3.0]
attenuation = [1.0, 0.1, 0.0]
shadows = true
shadow_map_size = 64
profile = "PROFILE"
[[lights]]
type = "area"
position = [-1.0, 2.0, 2.0]
edge1 = [0.0, 0.0, -1.0]
edge2 = [1.0, 0.0, 0.0]
samples = 4
[fog]
mode = "exp"
density = 0.05
[environment]
top = [0.2, 0.3, 0.5]
bottom = [0.1, 0.1, 0.1]
[[objects]]
primitive = "icosphere"
subdivisions = 1
material = "m"
[[objects]]
primitive = "plane"
size = 8.0
translate = [0.0, -1.5, 0.0]
material = "m"
""".replace("PROFILE", str(PROFILE))
#: reflections are RGB only (refused with wavelengths > 3): the spectral scene has every
#: other effect, the RGB one reflection
IN_BANDS = sorted(set(EFFECT_NAMES) - {"reflection"})


@pytest.fixture
def scene_file(tmp_path):
    p = tmp_path / "s.toml"
    p.write_text(SCENE)
    return p


def test_every_effect_can_be_turned_on_and_removed():
    scene = parse_scene(SCENE)
    assert scene_effects(scene) == IN_BANDS
    rgb = parse_scene(SCENE.replace("wavelengths = 8", "wavelengths = 3").replace(
        "opacity = 0.8", "opacity = 0.8\nreflectivity = 0.5"))
    assert scene_effects(rgb) == sorted(set(EFFECT_NAMES) - {"spectral"})
    reduced = without(rgb, "reflection")
    assert set(scene_effects(rgb)) - set(scene_effects(reduced)) == {"reflection"}
    for effect in IN_BANDS:
        reduced = without(scene, effect)
        assert effect not in scene_effects(reduced), effect
        # Only that effect goes (fresnel and anisotropy ride on specular).
        gone = set(IN_BANDS) - set(scene_effects(reduced))
        riders = {"fresnel", "anisotropy"} if effect == "specular" else set()
        assert gone == {effect} | riders, effect


def test_explain_shows_only_the_terms_that_are_on(scene_file, tmp_path):
    r = CliRunner().invoke(cli, ["explain", str(scene_file)])
    assert r.exit_code == 0, r.output
    out = r.stdout
    for text in ("emission_c", "k_a · Ia_c · color_c", "A · S · P · V · Il_c", "F(θ)",
                 "then fog", "then transparency", "area lights", "max(N·H, 0)^e",
                 "e = (n_u (H·T)² + n_v (H·B)²)",
                 "per band: c runs over 8 bands of 380–730 nm"):
        assert text in out, text
    assert "lights[0]: spot" in out and "materials.m:" in out
    plain = tmp_path / "plain.toml"
    plain.write_text("[[lights]]\ntype = \"directional\"\ndirection = [0, -1, 0]\n"
                     "[[objects]]\nprimitive = \"cube\"\n")
    out = CliRunner().invoke(cli, ["explain", str(plain)]).stdout
    assert "Σ lights Il_c · ( k_d · color_c · max(N·L, 0) )" in out
    assert "emission" not in out.split("terms:")[0] and "fog" not in out.split("terms:")[0]
    assert "no [fog] table" in out and "no material in use has k_s > 0" in out


def test_explain_names_why_a_no_op_effect_is_off():
    found = analyse(parse_scene(SCENE.replace("density = 0.05", "density = 0.0")
                                .replace("intensity = 0.1", "intensity = 0.0")))
    assert not found["fog"].on and "factor is 1" in found["fog"].why
    assert not found["ambient"].on and "intensity is 0" in found["ambient"].why
    assert found["shadows"].sources == ("lights[0]",)


def test_cost_reports_every_effect(tmp_path):
    # Three effects (each variant compiles once per fresh cache: keep the set small).
    p = tmp_path / "small.toml"
    p.write_text("[render]\nwidth = 24\nheight = 16\n[ambient]\nintensity = 0.2\n"
                 "[materials.m]\nemission = [0.1, 0.0, 0.0]\n"
                 '[[lights]]\ntype = "directional"\ndirection = [0, -1, -1]\n'
                 '[[objects]]\nprimitive = "icosphere"\nsubdivisions = 1\nmaterial = "m"\n')
    r = CliRunner().invoke(cli, ["cost", str(p), "--repeat", "1", "--json", "-q"])
    assert r.exit_code == 0, r.output
    rows = json.loads(r.stdout)
    assert rows[0]["effect"] == "(all)"
    assert [row["effect"] for row in rows[1:]] == ["ambient", "diffuse", "emission"]
    for row in rows[1:]:
        assert row["variant"] != rows[0]["variant"]
        assert row["max_diff"] > 0 and row["rmse"] > 0       # each changes the image
    # Removing the emission of 0.1 (unlit, added everywhere the sphere covers) changes a
    # covered pixel by exactly 0.1 in red.
    assert rows[3]["max_diff"] == pytest.approx(0.1, rel=1e-6)
    text = CliRunner().invoke(cli, ["cost", str(p), "--repeat", "1", "-q"]).stdout
    assert "all effects:" in text and "emission" in text


def test_cost_and_explain_refuse_bad_scenes(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("[render]\nwidth = 0\n")
    for command in ("explain", "cost"):
        r = CliRunner().invoke(cli, [command, str(bad)])
        assert r.exit_code == 2 and "render.width" in r.stderr
