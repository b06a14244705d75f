"""The scene front end: TOML -> --set overrides -> validated scene objects (SCENE_FORMAT.md).
The files are test_scene_file.py (good scenes: values and defaults, and the helpers the others
share) / _validation / _overrides / _fuzz.

--set KEY=VALUE overrides, override_shading, and the effects the contract adds.
"""
import math
import re

import pytest

from renderer.errors import SceneError
from renderer.scene import Scene
from renderer.scene_file import apply_override, load_scene, override_shading
from tests.test_scene_file import CUBE, EXAMPLE, error_of, parse


# ---------------------------------------------------------------------------------------
# --set KEY=VALUE
# ---------------------------------------------------------------------------------------

def override_error(tables, assignment):
    with pytest.raises(SceneError) as info:
        apply_override(tables, assignment, "scene.toml")
    return info.value


def test_override_creates_missing_tables_the_contract_allows():
    tables = {}
    apply_override(tables, "materials.red.shininess=64", "scene.toml")
    apply_override(tables, "camera.fov=30", "scene.toml")
    apply_override(tables, "fog.mode=exp", "scene.toml")
    assert tables == {"materials": {"red": {"shininess": 64}}, "camera": {"fov": 30},
                      "fog": {"mode": "exp"}}


def test_override_adds_a_key_to_an_existing_table():
    tables = {"lights": [{"type": "point", "position": [0, 0, 0]}]}
    apply_override(tables, "lights[0].intensity=2", "scene.toml")
    assert tables["lights"][0] == {"type": "point", "position": [0, 0, 0], "intensity": 2}


def test_override_replaces_values_and_array_elements():
    tables = {"objects": [{"primitive": "cube", "translate": [0, 0, 0]}]}
    apply_override(tables, "objects[0].translate=[1, 2, 3]", "scene.toml")
    apply_override(tables, "objects[0].translate[2]=9.5", "scene.toml")
    assert tables["objects"][0]["translate"] == [1, 2, 9.5]


@pytest.mark.parametrize("text, value", [
    ("render.shading=gouraud", "gouraud"),
    ('render.shading="flat"', "flat"),
    ("render.width=48", 48),
    ("render.fov=30.5", 30.5),
    ("render.cull_backfaces=false", False),
    ("lights[0].color=[1.0, 0.0, 0.0]", [1.0, 0.0, 0.0]),
    ("render.shading= phong ", "phong"),
    ("render.shading=", ""),
    ("render.x=1\ny = 2", "1\ny = 2"),
    ("render.x={a = 1}", {"a": 1}),
    ("render.x=nan", None),
])
def test_override_values_are_toml_else_plain_strings(text, value):
    tables = {"lights": [{}]}
    apply_override(tables, text, "scene.toml")
    key = text.partition("=")[0]
    got = tables["lights"][0]["color"] if key.startswith("lights") else tables["render"][key[7:]]
    if value is None:
        assert math.isnan(got)
    else:
        assert got == value and type(got) is type(value)


def test_override_with_quoted_key_segment():
    tables = {}
    apply_override(tables, 'materials."red paint".diffuse=0.5', "scene.toml")
    assert tables == {"materials": {"red paint": {"diffuse": 0.5}}}


def test_override_index_past_the_end():
    e = override_error({"lights": [{"type": "point"}]}, "lights[5].color=[1,0,0]")
    assert e.key_path == "lights[5].color"
    assert e.message.startswith("--set lights[5].color=[1,0,0]: ")
    assert "past the end" in e.message and "1 entry" in e.message
    e = override_error({"lights": [{"type": "point"}]}, "lights[1]={}")
    assert "past the end" in e.message


def test_override_index_into_a_missing_array():
    e = override_error({}, "lights[0].color=[1,0,0]")
    assert e.key_path == "lights[0].color" and "past the end" in e.message


def test_override_through_a_non_table():
    e = override_error({"render": {"width": 640}}, "render.width.x=1")
    assert e.key_path == "render.width.x"
    assert e.message.startswith("--set render.width.x=1: ") and "render.width is not a table" in e.message
    e = override_error({"lights": [3]}, "lights[0].color=1")
    assert "lights[0] is not a table" in e.message


def test_override_index_on_a_non_array():
    e = override_error({"render": {"width": 640}}, "render[0]=1")
    assert "render is not an array" in e.message


@pytest.mark.parametrize("assignment, key", [
    ("render.foo.bar=1", "render.foo.bar"),
    ("lights[0].attenuation.c=1", "lights[0].attenuation.c"),
    ("rendr.width=3", "rendr.width"),
    ("materials.red.sub.x=1", "materials.red.sub.x"),
])
def test_override_does_not_create_tables_outside_the_contract(assignment, key):
    tables = {"render": {}, "lights": [{"type": "point"}]}
    e = override_error(tables, assignment)
    assert e.key_path == key and "does not exist" in e.message
    assert tables == {"render": {}, "lights": [{"type": "point"}]}


def test_override_suggests_the_top_level_table():
    assert "did you mean 'render'?" in override_error({}, "rendr.width=3").message


@pytest.mark.parametrize("assignment", ["render.width", "=3", "a..b=1", "a.=1", "lights[x]=1",
                                        "lights[-1].color=1", ".a=1", "a b=1", "[0]=1"])
def test_malformed_override(assignment):
    e = override_error({"lights": [{}]}, assignment)
    assert "--set" in e.message and "expected KEY=VALUE" in e.message or "malformed key" in e.message


def test_overrides_apply_in_order_before_validation():
    s = parse(EXAMPLE, ["camera.fov=30", "camera.fov=50", "render.width=48"])
    assert s.camera.fov_y_degrees == 50.0 and s.render.width == 48
    s = parse(EXAMPLE, ["materials.red.shininess=64", 'objects[0].material="red"'])
    assert s.materials["red"].shininess == 64.0 and s.objects[0].material == "red"
    s = parse(EXAMPLE, ["lights[0].color=[1.0, 0.0, 0.0]", "render.shading=gouraud"])
    assert s.lights[0].color == (1.0, 0.0, 0.0) and s.render.shading == "gouraud"


def test_overrides_are_validated_like_the_file():
    e = error_of(EXAMPLE, ["render.width=0"])
    assert e.key_path == "render.width"
    e = error_of(EXAMPLE, ["materials.plastic.shinines=3"])
    assert e.key_path == "materials.plastic.shinines" and "did you mean 'shininess'?" in e.message
    e = error_of(EXAMPLE, ["render.shading=toon"])
    assert e.key_path == "render.shading"
    e = error_of(EXAMPLE, ["lights[0].direction=[0,1,0]"])
    assert e.key_path == "lights[0].direction"


def test_load_scene_raises_a_bad_override(tmp_path):
    p = tmp_path / "scene.toml"
    p.write_text(EXAMPLE)
    with pytest.raises(SceneError) as info:
        load_scene(p, ["lights[5].color=[1,0,0]"])
    assert info.value.key_path == "lights[5].color" and "--set" in info.value.message
    assert load_scene(p, ["render.width=48"]).render.width == 48


# ---------------------------------------------------------------------------------------
# override_shading, and the effects the contract adds
# ---------------------------------------------------------------------------------------

def test_override_shading_is_for_every_object():
    s = parse(EXAMPLE + 'shading = "flat"\n' + CUBE + 'shading = "gouraud"\n')
    assert [o.shading for o in s.objects] == ["flat", "gouraud"]
    t = override_shading(s, "phong")
    assert t.render.shading == "phong"
    assert [o.shading for o in t.objects] == [None, None]
    assert all(t.shading_of(o) == "phong" for o in t.objects)
    assert t.raw["render"]["shading"] == "phong"
    assert all("shading" not in o for o in t.raw["objects"])
    # the original scene is untouched
    assert [o.shading for o in s.objects] == ["flat", "gouraud"]
    assert s.raw["objects"][0]["shading"] == "flat"


def test_override_shading_without_a_render_table():
    t = override_shading(parse(CUBE), "flat")
    assert t.render.shading == "flat" and t.raw["render"] == {"shading": "flat"}


def test_override_shading_refuses_an_unknown_mode():
    with pytest.raises(SceneError, match="render.shading"):
        override_shading(parse(EXAMPLE), "toon")


@pytest.mark.parametrize("snippet", [
    '[[lights]]\ntype = "area"\nposition = [0, 3, 0]\nedge1 = [1, 0, 0]\nedge2 = [0, 0, 1]\n',
    '[[lights]]\ntype = "point"\nposition = [0, 3, 0]\nshadows = true\nshadow_map_size = 64\n'
    'shadow_filter = 2\nshadow_bias = 1.5\n',
    "[materials.glass]\nopacity = 0.5\n",
    '[materials.gold]\nfresnel = "conductor"\nk = 3\n',
    '[fog]\nmode = "exp2"\n',
])
def test_every_effect_of_the_contract_is_accepted(snippet):
    assert isinstance(parse(EXAMPLE + snippet), Scene)


@pytest.mark.parametrize("snippet, key", [
    ('[[lights]]\ntype = "point"\nposition = [0, 3, 0]\nshadow_map_size = 8\n',
     "lights[1].shadow_map_size"),
    ('[[lights]]\ntype = "point"\nposition = [0, 3, 0]\nshadow_filter = -1\n',
     "lights[1].shadow_filter"),
    ('[[lights]]\ntype = "point"\nposition = [0, 3, 0]\nshadow_bias = -1.0\n',
     "lights[1].shadow_bias"),
])
def test_shadow_settings_are_validated(snippet, key):
    with pytest.raises(SceneError, match=re.escape(key)):
        parse(EXAMPLE + snippet)
