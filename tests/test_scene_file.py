"""The scene front end: TOML -> --set overrides -> validated scene objects (SCENE_FORMAT.md)."""
import json
import math
import os
import re
from datetime import date
from types import MappingProxyType

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from renderer.errors import SceneError
from renderer.scene import (FOG_MODES, FRESNEL_MODELS, HIGHLIGHTS, LIGHT_TYPES, NORMAL_MODES,
                            PRIMITIVE_PARAMS, PRIMITIVES, SHADING_MODES, Fog, Material, Scene)
from renderer.scene_file import (apply_override, check_scene, load_scene, override_shading,
                                 parse_scene)

EXAMPLE = """
[render]
width = 640
height = 480
shading = "phong"

[camera]
position = [0.0, 0.5, 4.0]
look_at = [0.0, 0.0, 0.0]
fov = 40.0

[ambient]
intensity = 0.1

[materials.plastic]
color = [0.9, 0.3, 0.2]
diffuse = 0.7
specular = 0.5
shininess = 40.0

[[lights]]
type = "point"
position = [3.0, 3.0, 4.0]

[[objects]]
primitive = "icosphere"
subdivisions = 4
material = "plastic"
"""

# A light and an object that make a scene renderable, for snippets that need one.
CUBE = '[[objects]]\nprimitive = "cube"\n'


def parse(text, overrides=()):
    return parse_scene(text, "scene.toml", overrides)


def error_of(text, overrides=()):
    with pytest.raises(SceneError) as info:
        parse(text, overrides)
    return info.value


def unit_length(v):
    return math.isclose(math.hypot(*v), 1.0, rel_tol=1e-12)


# ---------------------------------------------------------------------------------------
# Good scenes: values and defaults
# ---------------------------------------------------------------------------------------

def test_contract_example_loads_with_its_values():
    s = parse(EXAMPLE)
    assert isinstance(s, Scene)
    assert (s.render.width, s.render.height, s.render.shading) == (640, 480, "phong")
    assert s.camera.position == (0.0, 0.5, 4.0)
    assert s.camera.fov_y_degrees == 40.0
    assert s.ambient.intensity == 0.1
    plastic = s.materials["plastic"]
    assert plastic.name == "plastic"
    assert plastic.color == (0.9, 0.3, 0.2)
    assert (plastic.diffuse, plastic.specular, plastic.shininess) == (0.7, 0.5, 40.0)
    (light,) = s.lights
    assert light.type == "point" and light.key_path == "lights[0]"
    assert light.position == (3.0, 3.0, 4.0)
    (obj,) = s.objects
    assert obj.primitive == "icosphere" and obj.material == "plastic" and obj.mesh is None
    assert dict(obj.params) == {"radius": 1.0, "subdivisions": 4}
    assert s.fog is None
    assert s.path.name == "scene.toml"


def test_contract_example_fills_every_default():
    s = parse(EXAMPLE)
    assert s.render.samples == 1 and s.render.perspective_correct is True
    assert s.render.background == (0.0, 0.0, 0.0) and s.render.cull_backfaces is True
    assert s.render.exposure == 0.0
    assert s.camera.up == (0.0, 1.0, 0.0)
    assert (s.camera.near, s.camera.far) == (0.1, 1000.0)
    assert s.ambient.color == (1.0, 1.0, 1.0)
    assert s.materials["default"] == Material()
    assert s.materials["default"].diffuse == 0.8
    plastic = s.materials["plastic"]
    assert (plastic.ambient, plastic.highlight, plastic.fresnel, plastic.opacity) == (
        1.0, "phong", "none", 1.0)
    light = s.lights[0]
    assert light.color == (1.0, 1.0, 1.0) and light.intensity == 1.0 and not light.shadows
    assert light.attenuation == (1.0, 0.0, 0.0)
    obj = s.objects[0]
    assert obj.name == "object 0" and obj.key_path == "objects[0]" and obj.index == 0
    assert obj.translate == (0.0, 0.0, 0.0) and obj.rotate_degrees == (0.0, 0.0, 0.0)
    assert obj.scale == (1.0, 1.0, 1.0) and obj.shading is None
    assert obj.normals == "smooth" and obj.crease_angle_degrees == 60.0
    assert s.shading_of(obj) == "phong"


def test_empty_scene_is_all_defaults():
    s = parse("")
    assert s.render.width == 640 and s.camera.position == (0.0, 0.0, 5.0)
    assert list(s.materials) == ["default"]
    assert s.lights == () and s.objects == () and s.fog is None


def test_load_scene_reads_a_file_like_parse(tmp_path):
    p = tmp_path / "scene.toml"
    p.write_text(EXAMPLE)
    s = load_scene(p)
    assert s.path == p
    assert s.materials == parse(EXAMPLE).materials
    assert check_scene(p) == []
    assert check_scene(str(p)) == []


def test_raw_holds_the_tables_after_overrides():
    s = parse(EXAMPLE, ["camera.fov=30", "render.shading=flat"])
    assert isinstance(s.raw, MappingProxyType)
    assert s.raw["camera"]["fov"] == 30 and s.raw["render"]["shading"] == "flat"
    assert s.raw["materials"]["plastic"]["shininess"] == 40.0


def test_directions_are_normalized():
    s = parse("""
[camera]
up = [0.0, 3.0, 0.5]
[[lights]]
type = "directional"
direction = [0, -2, 0]
[[lights]]
type = "spot"
position = [0, 4, 0]
direction = [1, -1, 0]
""")
    assert s.lights[0].direction == (0.0, -1.0, 0.0)
    assert unit_length(s.lights[1].direction)
    assert s.lights[1].direction[0] == pytest.approx(math.sqrt(0.5))
    assert unit_length(s.camera.up)
    assert s.camera.up[2] / s.camera.up[1] == pytest.approx(0.5 / 3.0)


def test_huge_direction_components_normalize():
    s = parse('[[lights]]\ntype = "directional"\ndirection = [1e308, 1e308, -1e308]\n')
    d = s.lights[0].direction
    assert unit_length(d) and d[0] == pytest.approx(1 / math.sqrt(3))


def test_ints_become_floats_and_int_params_stay_ints():
    s = parse("""
[camera]
fov = 40
position = [1, 2, 3]
[[objects]]
primitive = "sphere"
radius = 2
segments = 12
""")
    assert s.camera.fov_y_degrees == 40.0 and type(s.camera.fov_y_degrees) is float
    assert all(type(c) is float for c in s.camera.position)
    params = s.objects[0].params
    assert type(params["radius"]) is float and params["radius"] == 2.0
    assert type(params["segments"]) is int and params["segments"] == 12
    assert type(params["rings"]) is int and params["rings"] == 16


@pytest.mark.parametrize("primitive", PRIMITIVES)
def test_params_hold_every_parameter_with_defaults(primitive):
    s = parse(f'[[objects]]\nprimitive = "{primitive}"\n')
    params = s.objects[0].params
    assert isinstance(params, MappingProxyType)
    assert dict(params) == PRIMITIVE_PARAMS[primitive]


def test_mesh_object_has_no_params(tmp_path):
    (tmp_path / "bunny.obj").write_text("")
    s = parse_scene('[[objects]]\nmesh = "bunny.obj"\n', tmp_path / "scene.toml")
    assert s.objects[0].params == {} and s.objects[0].primitive is None


def test_object_fields_and_names():
    s = parse("""
[[objects]]
primitive = "cube"
name = "box"
translate = [1, 2, 3]
rotate = [10, 20, 30]
scale = 2
shading = "flat"
normals = "faceted"
crease_angle = 30
[[objects]]
primitive = "plane"
scale = [1, -1, 2]
""")
    box, plane = s.objects
    assert box.name == "box" and plane.name == "object 1" and plane.index == 1
    assert plane.key_path == "objects[1]"
    assert box.translate == (1.0, 2.0, 3.0) and box.rotate_degrees == (10.0, 20.0, 30.0)
    assert box.scale == (2.0, 2.0, 2.0) and plane.scale == (1.0, -1.0, 2.0)
    assert box.shading == "flat" and s.shading_of(box) == "flat" and s.shading_of(plane) == "phong"
    assert box.normals == "faceted" and box.crease_angle_degrees == 30.0


def test_light_records_per_type():
    s = parse("""
[[lights]]
type = "directional"
direction = [0, 0, -1]
color = [1, 0.5, 0]
intensity = 2
[[lights]]
type = "point"
position = [1, 2, 3]
attenuation = [1, 0.1, 0.01]
shadows = true
[[lights]]
type = "spot"
position = [0, 5, 0]
direction = [0, -1, 0]
cutoff = 20
exponent = 4
[[lights]]
type = "area"
position = [0, 3, 0]
edge1 = [1, 0, 0]
edge2 = [0, 0, 1]
samples = 9
""")
    d, p, sp, a = s.lights
    assert d.direction == (0.0, 0.0, -1.0) and d.position is None
    assert d.radiance == (2.0, 1.0, 0.0)
    assert p.position == (1.0, 2.0, 3.0) and p.attenuation == (1.0, 0.1, 0.01) and p.shadows
    assert sp.cutoff_degrees == 20.0 and sp.exponent == 4.0 and sp.direction == (0.0, -1.0, 0.0)
    assert a.edge1 == (1.0, 0.0, 0.0) and a.edge2 == (0.0, 0.0, 1.0) and a.samples == 9
    assert [l.key_path for l in s.lights] == ["lights[0]", "lights[1]", "lights[2]", "lights[3]"]


def test_spot_defaults():
    s = parse('[[lights]]\ntype = "spot"\nposition = [0, 1, 0]\ndirection = [0, -1, 0]\n')
    assert s.lights[0].cutoff_degrees == 30.0 and s.lights[0].exponent == 0.0


def test_fog_table_makes_fog():
    s = parse('[fog]\nmode = "exp2"\ndensity = 0.2\ncolor = [1, 1, 1]\n')
    assert s.fog == Fog(mode="exp2", color=(1.0, 1.0, 1.0), density=0.2)
    assert parse("[fog]\n").fog == Fog()


def test_default_material_exists_and_may_be_redefined():
    s = parse(CUBE)
    assert s.objects[0].material == "default" and s.materials["default"] == Material()
    s = parse('[materials.default]\ndiffuse = 0.25\n' + CUBE + 'material = "default"\n')
    assert s.materials["default"].diffuse == 0.25 and s.materials["default"].name == "default"


def test_material_with_quoted_name():
    s = parse('[materials."red paint"]\ncolor = [1, 0, 0]\n' + CUBE + 'material = "red paint"\n')
    assert s.materials["red paint"].color == (1.0, 0.0, 0.0)


@pytest.mark.parametrize("snippet", [
    "[render]\nsamples = 4\n",
    "[render]\nsamples = 16\n",
    "[render]\nexposure = -3.5\n",
    "[camera]\nfov = 179.9\n",
    "[camera]\nnear = 0.001\nfar = 0.002\n",
    "[materials.m]\nambient = 0\ndiffuse = 1\nspecular = 1\nopacity = 0\nshininess = 0\n",
    '[materials.m]\nfresnel = "conductor"\nior = 0.2\nk = 3\n',
    '[[lights]]\ntype = "spot"\nposition = [0, 1, 0]\ndirection = [0, -1, 0]\ncutoff = 90\n',
    '[[lights]]\ntype = "point"\nposition = [0, 1, 0]\nattenuation = [0, 0, 1]\nintensity = 0\n',
    '[[objects]]\nprimitive = "cube"\ncrease_angle = 0\n',
    '[[objects]]\nprimitive = "cube"\ncrease_angle = 180\n',
    '[[objects]]\nprimitive = "icosphere"\nsubdivisions = 0\n',
    '[[objects]]\nprimitive = "icosphere"\nsubdivisions = 10\n',
    '[[objects]]\nprimitive = "sphere"\nrings = 2\nsegments = 3\n',
    '[[objects]]\nprimitive = "torus"\nrings = 3\nminor_radius = 2\n',
    '[fog]\nmode = "exp"\nstart = 5\nend = 5\n',
    '[fog]\nstart = 10\nend = 2\n',
    "[camera]\nposition = [0, 5, 0]\nup = [0, 0, -1]\n",
    "[ambient]\nintensity = 0\ncolor = [0, 0, 0]\n",
    "lights = []\nobjects = []\n",
])
def test_boundary_values_are_accepted(snippet):
    assert isinstance(parse(snippet), Scene)


# ---------------------------------------------------------------------------------------
# Bad scenes: every error names the file and the key path
# ---------------------------------------------------------------------------------------

BAD = [
    # the contract tests' cases
    ('[[lights]]\ntype = "point"\nposition = [1.0, 2.0]\n', "lights[0].position", "expected 3 numbers"),
    ("[materials.m]\nshinines = 3.0\n", "materials.m.shinines", "did you mean 'shininess'?"),
    ("[render]\nwidth = 0\n", "render.width", ">= 1"),
    ('[render]\nshading = "toon"\n', "render.shading", '"flat", "gouraud", "phong"'),
    ("[camera]\nfov = nan\n", "camera.fov", "expected a finite number"),
    # [render]
    ("[render]\nheight = -3\n", "render.height", ">= 1"),
    ("[render]\nwidth = 640.0\n", "render.width", "integer"),
    ('[render]\nwidth = "640"\n', "render.width", "integer"),
    ("[render]\nsamples = 3\n", "render.samples", "perfect square"),
    ("[render]\nsamples = 0\n", "render.samples", "perfect square"),
    ("[render]\nperspective_correct = 1\n", "render.perspective_correct", "true or false"),
    ("[render]\ncull_backfaces = \"yes\"\n", "render.cull_backfaces", "true or false"),
    ("[render]\nbackground = [0.1, -0.2, 0]\n", "render.background[1]", ">= 0"),
    ("[render]\nbackground = [0, 0]\n", "render.background", "expected 3 numbers"),
    ("[render]\nexposure = inf\n", "render.exposure", "finite"),
    ("[render]\nwidht = 3\n", "render.widht", "did you mean 'width'?"),
    # [camera]
    ("[camera]\nfov = 0\n", "camera.fov", "(0, 180)"),
    ("[camera]\nfov = 180\n", "camera.fov", "(0, 180)"),
    ("[camera]\nnear = 0\n", "camera.near", "> 0"),
    ("[camera]\nnear = 10\nfar = 5\n", "camera.far", "near < far"),
    ("[camera]\nnear = 2000\n", "camera.near", "near < far"),
    ("[camera]\nposition = [1, 2, 3]\nlook_at = [1, 2, 3]\n", "camera.look_at", "differ"),
    ("[camera]\nposition = [0, 0, 0]\n", "camera.position", "differ"),
    ("[camera]\nposition = [0, 5, 0]\n", "camera.up", "parallel"),
    ("[camera]\nup = [0, 0, 2]\n", "camera.up", "parallel"),
    ("[camera]\nup = [0, 0, 0]\n", "camera.up", "nonzero"),
    ("[camera]\nposition = [0, 0, 5, 1]\n", "camera.position", "expected 3 numbers"),
    ('[camera]\nlook_at = [0, "a", 0]\n', "camera.look_at[1]", "expected a number"),
    ("[camera]\nfield_of_view = 3\n", "camera.field_of_view", "unknown key"),
    # [ambient]
    ("[ambient]\nintensity = -0.1\n", "ambient.intensity", ">= 0"),
    ("[ambient]\ncolor = [1, 1, -1]\n", "ambient.color[2]", ">= 0"),
    # [materials.NAME]
    ("[materials.m]\ndiffuse = 1.5\n", "materials.m.diffuse", "[0, 1]"),
    ("[materials.m]\nambient = -0.5\n", "materials.m.ambient", "[0, 1]"),
    ("[materials.m]\nspecular = 2\n", "materials.m.specular", "[0, 1]"),
    ("[materials.m]\nopacity = 1.01\n", "materials.m.opacity", "[0, 1]"),
    ("[materials.m]\nshininess = -1\n", "materials.m.shininess", ">= 0"),
    ("[materials.m]\nior = 0\n", "materials.m.ior", "> 0"),
    ("[materials.m]\nk = -1\n", "materials.m.k", ">= 0"),
    ('[materials.m]\nhighlight = "blin"\n', "materials.m.highlight", "did you mean 'blinn'?"),
    ('[materials.m]\nfresnel = "fresnel"\n', "materials.m.fresnel", '"schlick"'),
    ("[materials.m]\ncolor = [0.5, 0.5, -0.5]\n", "materials.m.color[2]", ">= 0"),
    ("[materials.m]\nspecular_color = 1\n", "materials.m.specular_color", "expected 3 numbers"),
    ("[materials.m]\nemission = [0, -1, 0]\n", "materials.m.emission[1]", ">= 0"),
    ("[materials]\nm = 3\n", "materials.m", "expected a table"),
    ("materials = 3\n", "materials", "expected a table"),
    ('[materials."a b"]\nshine = 1\n', 'materials."a b".shine', "unknown key"),
    # [[lights]]
    ("[[lights]]\nposition = [0, 0, 0]\n", "lights[0].type", "missing required key"),
    ('[[lights]]\ntype = "laser"\n', "lights[0].type", '"directional", "point", "spot", "area"'),
    ('[[lights]]\ntype = "directional"\n', "lights[0].direction", "missing required key"),
    ('[[lights]]\ntype = "point"\n', "lights[0].position", "missing required key"),
    ('[[lights]]\ntype = "spot"\nposition = [0, 0, 0]\n', "lights[0].direction", "missing required key"),
    ('[[lights]]\ntype = "area"\nposition = [0, 0, 0]\nedge1 = [1, 0, 0]\n', "lights[0].edge2",
     "missing required key"),
    ('[[lights]]\ntype = "directional"\ndirection = [0, 0, 0]\n', "lights[0].direction", "nonzero"),
    ('[[lights]]\ntype = "point"\nposition = [0, 0, 0]\nintensity = -1\n', "lights[0].intensity", ">= 0"),
    ('[[lights]]\ntype = "point"\nposition = [0, 0, 0]\ncolor = [-1, 0, 0]\n', "lights[0].color[0]", ">= 0"),
    ('[[lights]]\ntype = "point"\nposition = [0, 0, 0]\nshadows = "no"\n', "lights[0].shadows", "true or false"),
    ('[[lights]]\ntype = "point"\nposition = [0, 0, 0]\nattenuation = [0, 0, 0]\n',
     "lights[0].attenuation", "not all zero"),
    ('[[lights]]\ntype = "point"\nposition = [0, 0, 0]\nattenuation = [1, -0.1, 0]\n',
     "lights[0].attenuation[1]", ">= 0"),
    ('[[lights]]\ntype = "point"\nposition = [0, 0, 0]\nattenuation = [1, 0]\n',
     "lights[0].attenuation", "expected 3 numbers"),
    ('[[lights]]\ntype = "point"\nposition = [0, 0, 0]\ndirection = [0, -1, 0]\n',
     "lights[0].direction", "unknown key for a point light"),
    ('[[lights]]\ntype = "point"\nposition = [0, 0, 0]\ncutoff = 10\n', "lights[0].cutoff", "only spot lights"),
    ('[[lights]]\ntype = "spot"\nposition = [0, 0, 0]\ndirection = [0, 1, 0]\nedge1 = [1, 0, 0]\n',
     "lights[0].edge1", "only area lights"),
    ('[[lights]]\ntype = "point"\nposition = [0, 0, 0]\nsamples = 4\n', "lights[0].samples", "only area lights"),
    ('[[lights]]\ntype = "directional"\ndirection = [0, 1, 0]\nattenuation = [1, 0, 0]\n',
     "lights[0].attenuation", "unknown key for a directional light"),
    ('[[lights]]\ntype = "directional"\ndirection = [0, 1, 0]\nposition = [0, 0, 0]\n',
     "lights[0].position", "unknown key"),
    ('[[lights]]\ntype = "spot"\nposition = [0, 0, 0]\ndirection = [0, 1, 0]\ncutoff = 0\n',
     "lights[0].cutoff", "(0, 90]"),
    ('[[lights]]\ntype = "spot"\nposition = [0, 0, 0]\ndirection = [0, 1, 0]\ncutoff = 90.5\n',
     "lights[0].cutoff", "(0, 90]"),
    ('[[lights]]\ntype = "spot"\nposition = [0, 0, 0]\ndirection = [0, 1, 0]\nexponent = -2\n',
     "lights[0].exponent", ">= 0"),
    ('[[lights]]\ntype = "area"\nposition = [0, 0, 0]\nedge1 = [1, 0, 0]\nedge2 = [0, 1, 0]\nsamples = 8\n',
     "lights[0].samples", "perfect square"),
    ('[[lights]]\ntype = "area"\nposition = [0, 0, 0]\nedge1 = [1, 0, 0]\nedge2 = [-2, 0, 0]\n',
     "lights[0].edge2", "edge1 x edge2"),
    ('[[lights]]\ntype = "area"\nposition = [0, 0, 0]\nedge1 = [0, 0, 0]\nedge2 = [0, 1, 0]\n',
     "lights[0].edge2", "edge1 x edge2"),
    ('[[lights]]\ntype = "directional"\ndirection = [0, 1, 0]\n[[lights]]\ntype = "point"\n'
     'position = [1.0, 2.0]\n', "lights[1].position", "expected 3 numbers"),
    ("lights = 3\n", "lights", "array of tables"),
    ("lights = [1]\n", "lights[0]", "expected a table"),
    ("[lights]\ntype = \"point\"\n", "lights", "array of tables"),
    # [[objects]]
    ("[[objects]]\nname = \"x\"\n", "objects[0]", "exactly one of"),
    ('[[objects]]\nprimitive = "cube"\nmesh = "a.obj"\n', "objects[0]", "exactly one of"),
    ('[[objects]]\nprimitive = "cuboid"\n', "objects[0].primitive", '"sphere", "icosphere"'),
    ('[[objects]]\nprimitive = "spher"\n', "objects[0].primitive", "did you mean 'sphere'?"),
    ('[[objects]]\nmesh = "missing.obj"\n', "objects[0].mesh", "file not found: missing.obj"),
    ('[[objects]]\nmesh = 3\n', "objects[0].mesh", "expected a string"),
    ('[[objects]]\nprimitive = "cube"\nname = 3\n', "objects[0].name", "expected a string"),
    ('[[objects]]\nprimitive = "cube"\nmaterial = "gold"\n', "objects[0].material", 'unknown material "gold"'),
    ('[materials.plastic]\n[[objects]]\nprimitive = "cube"\nmaterial = "plastik"\n', "objects[0].material",
     "did you mean 'plastic'?"),
    ('[[objects]]\nprimitive = "cube"\ntranslate = [0, 0]\n', "objects[0].translate", "expected 3 numbers"),
    ('[[objects]]\nprimitive = "cube"\nrotate = [0, 0, inf]\n', "objects[0].rotate[2]", "finite"),
    ('[[objects]]\nprimitive = "cube"\nscale = 0\n', "objects[0].scale", "other than 0"),
    ('[[objects]]\nprimitive = "cube"\nscale = [1, 0, 1]\n', "objects[0].scale[1]", "other than 0"),
    ('[[objects]]\nprimitive = "cube"\nscale = "big"\n', "objects[0].scale", "a number or 3 numbers"),
    ('[[objects]]\nprimitive = "cube"\nscale = [1, 1]\n', "objects[0].scale", "expected 3 numbers"),
    ('[[objects]]\nprimitive = "cube"\nshading = "toon"\n', "objects[0].shading", '"gouraud"'),
    ('[[objects]]\nprimitive = "cube"\nnormals = "vertex"\n', "objects[0].normals", '"faceted"'),
    ('[[objects]]\nprimitive = "cube"\ncrease_angle = 181\n', "objects[0].crease_angle", "[0, 180]"),
    ('[[objects]]\nprimitive = "cube"\ncrease_angle = -1\n', "objects[0].crease_angle", "[0, 180]"),
    ('[[objects]]\nprimitive = "cube"\ncolour = [1, 0, 0]\n', "objects[0].colour", "unknown key"),
    ('[[objects]]\nprimitive = "sphere"\nradius = 0\n', "objects[0].radius", "> 0"),
    ('[[objects]]\nprimitive = "sphere"\nsegments = 2\n', "objects[0].segments", ">= 3"),
    ('[[objects]]\nprimitive = "sphere"\nsegments = 8.0\n', "objects[0].segments", "integer"),
    ('[[objects]]\nprimitive = "sphere"\nrings = 1\n', "objects[0].rings", ">= 2"),
    ('[[objects]]\nprimitive = "torus"\nrings = 2\n', "objects[0].rings", ">= 3"),
    ('[[objects]]\nprimitive = "torus"\nmajor_radius = -1\n', "objects[0].major_radius", "> 0"),
    ('[[objects]]\nprimitive = "torus"\nminor_radius = 0\n', "objects[0].minor_radius", "> 0"),
    ('[[objects]]\nprimitive = "icosphere"\nsubdivisions = 11\n', "objects[0].subdivisions", "[0, 10]"),
    ('[[objects]]\nprimitive = "icosphere"\nsubdivisions = -1\n', "objects[0].subdivisions", "[0, 10]"),
    ('[[objects]]\nprimitive = "plane"\ndivisions = 0\n', "objects[0].divisions", ">= 1"),
    ('[[objects]]\nprimitive = "cube"\nsize = -2\n', "objects[0].size", "> 0"),
    ('[[objects]]\nprimitive = "cylinder"\nheight = 0\n', "objects[0].height", "> 0"),
    ('[[objects]]\nprimitive = "cube"\nradius = 1\n', "objects[0].radius", "unknown key for a cube"),
    ('[[objects]]\nprimitive = "torus"\nradius = 1\n', "objects[0].radius", "only sphere, icosphere and cylinder"),
    ('[[objects]]\nprimitive = "sphere"\nsubdivisions = 2\n', "objects[0].subdivisions", "only icosphere"),
    ('[[objects]]\nprimitive = "sphere"\nradiuss = 2\n', "objects[0].radiuss", "did you mean 'radius'?"),
    ("objects = [3]\n", "objects[0]", "expected a table"),
    ("objects = {primitive = \"cube\"}\n", "objects", "array of tables"),
    (CUBE + '[[objects]]\nprimitive = "cube"\nsize = 0\n', "objects[1].size", "> 0"),
    # [fog]
    ('[fog]\nmode = "fast"\n', "fog.mode", '"linear", "exp", "exp2"'),
    ("[fog]\ndensity = -0.1\n", "fog.density", ">= 0"),
    ("[fog]\ncolor = [0.5, -0.5, 0.5]\n", "fog.color[1]", ">= 0"),
    ("[fog]\nstart = 5\nend = 5\n", "fog.end", "end != start"),
    ("[fog]\nstart = 100\n", "fog.start", "end != start"),
    ("[fog]\nstart = -inf\n", "fog.start", "finite"),
    ("[fog]\ndensty = 0.1\n", "fog.densty", "did you mean 'density'?"),
    ("fog = 1\n", "fog", "expected a table"),
    # top level
    ("[rendr]\nwidth = 3\n", "rendr", "did you mean 'render'?"),
    ("[materal.x]\n", "materal", "did you mean 'materials'?"),
    ("title = 'x'\n", "title", "unknown key"),
    ("render = 3\n", "render", "expected a table"),
    ("[[camera]]\nfov = 3\n", "camera", "expected a table"),
]


@pytest.mark.parametrize("snippet, key, words", BAD, ids=[f"{k}|{w}" for _, k, w in BAD])
def test_bad_scene_names_the_key(snippet, key, words):
    e = error_of(snippet)
    assert e.file == "scene.toml"
    assert e.key_path == key, str(e)
    assert str(e).startswith(f"scene.toml: {key}: ")
    assert words in e.message, str(e)


@pytest.mark.parametrize("snippet, key, words", BAD, ids=[f"{k}|{w}" for _, k, w in BAD])
def test_check_scene_reports_the_same_problem(tmp_path, snippet, key, words):
    p = tmp_path / "scene.toml"
    p.write_text(snippet)
    problems = check_scene(p)
    assert problems and all(isinstance(e, SceneError) for e in problems)
    assert key in [e.key_path for e in problems]
    with pytest.raises(SceneError) as info:
        load_scene(p)
    assert str(info.value) == str(problems[0])


def test_message_style_matches_the_contract():
    e = error_of('[[lights]]\ntype = "point"\nposition = [1.0, 2.0]\n')
    assert str(e) == "scene.toml: lights[0].position: expected 3 numbers, got [1.0, 2.0]"
    e = error_of("[materials.m]\nshinines = 3.0\n")
    assert str(e) == "scene.toml: materials.m.shinines: unknown key (did you mean 'shininess'?)"


def test_unknown_key_without_a_close_match_lists_the_known_keys():
    e = error_of("[ambient]\nzzz = 1\n")
    assert e.key_path == "ambient.zzz" and "color, intensity" in e.message


def test_file_name_is_used_as_given(tmp_path):
    p = tmp_path / "sub" / "my scene.toml"
    p.parent.mkdir()
    p.write_text("[render]\nwidth = 0\n")
    (e,) = check_scene(p)
    assert e.file == str(p) and str(e).startswith(f"{p}: render.width: ")


@pytest.mark.parametrize("value", ["nan", "inf", "-inf", "+nan", "1e400"])
@pytest.mark.parametrize("template, key", [
    ("[render]\nexposure = {v}\n", "render.exposure"),
    ("[camera]\nfov = {v}\n", "camera.fov"),
    ("[camera]\nposition = [0, {v}, 5]\n", "camera.position[1]"),
    ("[render]\nbackground = [{v}, 0, 0]\n", "render.background[0]"),
    ("[materials.m]\nshininess = {v}\n", "materials.m.shininess"),
    ('[[lights]]\ntype = "directional"\ndirection = [0, 0, {v}]\n', "lights[0].direction[2]"),
    ('[[objects]]\nprimitive = "sphere"\nradius = {v}\n', "objects[0].radius"),
    ('[[objects]]\nprimitive = "sphere"\nscale = {v}\n', "objects[0].scale"),
    ("[fog]\nend = {v}\n", "fog.end"),
])
def test_non_finite_numbers_are_rejected(template, key, value):
    e = error_of(template.format(v=value))
    assert e.key_path == key and "expected a finite number" in e.message


def test_huge_integer_is_not_finite_as_a_float():
    e = error_of("[camera]\nfov = " + "9" * 400 + "\n")
    assert e.key_path == "camera.fov" and "finite" in e.message


@pytest.mark.parametrize("snippet, key", [
    ("[camera]\nfov = true\n", "camera.fov"),
    ("[render]\nwidth = true\n", "render.width"),
    ("[render]\nsamples = true\n", "render.samples"),
    ("[ambient]\nintensity = false\n", "ambient.intensity"),
    ("[camera]\nposition = [true, 0, 5]\n", "camera.position[0]"),
    ('[[objects]]\nprimitive = "cube"\nscale = true\n', "objects[0].scale"),
    ('[[objects]]\nprimitive = "sphere"\nsegments = true\n', "objects[0].segments"),
    ("[render]\nexposure = 1979-05-27\n", "render.exposure"),
    ("[render]\nexposure = [1]\n", "render.exposure"),
    ("[render]\nexposure = {a = 1}\n", "render.exposure"),
])
def test_non_numbers_where_a_number_is_expected(snippet, key):
    e = error_of(snippet)
    assert e.key_path == key and "expected" in e.message and "got" in e.message


def test_toml_syntax_error_keeps_line_and_column():
    e = error_of("this is = = not toml\n")
    assert e.key_path is None
    assert str(e).startswith("scene.toml: invalid TOML: ")
    assert "line 1" in e.message and "column" in e.message
    e = error_of("[render]\nwidth = 3\nheight = = 4\n")
    assert "line 3" in e.message


def test_duplicate_key_is_a_syntax_error():
    e = error_of("[render]\nwidth = 3\nwidth = 4\n")
    assert "invalid TOML" in e.message and "line" in e.message


def test_missing_scene_file(tmp_path):
    p = tmp_path / "nope.toml"
    for problems in (check_scene(p), ):
        (e,) = problems
        assert e.file == str(p) and e.key_path is None
        assert "cannot read scene file" in e.message
    with pytest.raises(SceneError, match="cannot read scene file"):
        load_scene(p)


def test_directory_as_scene_file(tmp_path):
    with pytest.raises(SceneError, match="cannot read scene file"):
        load_scene(tmp_path)


def test_non_utf8_scene_file(tmp_path):
    p = tmp_path / "latin1.toml"
    p.write_bytes(b'[materials.caf\xe9]\n')
    (e,) = check_scene(p)
    assert "invalid TOML" in e.message and "UTF-8" in e.message


# ---------------------------------------------------------------------------------------
# Mesh paths
# ---------------------------------------------------------------------------------------

def test_mesh_resolves_against_the_scene_folder(tmp_path, monkeypatch):
    (tmp_path / "models").mkdir()
    (tmp_path / "models" / "bunny.obj").write_text("")
    scene = tmp_path / "scene.toml"
    scene.write_text('[[objects]]\nmesh = "models/bunny.obj"\n')
    monkeypatch.chdir("/")
    s = load_scene(scene)
    assert s.objects[0].mesh == tmp_path / "models" / "bunny.obj"
    assert s.objects[0].mesh.is_absolute()


def test_mesh_is_not_looked_for_in_the_current_folder(tmp_path, monkeypatch):
    (tmp_path / "here").mkdir()
    (tmp_path / "here" / "bunny.obj").write_text("")
    (tmp_path / "scenes").mkdir()
    scene = tmp_path / "scenes" / "scene.toml"
    scene.write_text('[[objects]]\nmesh = "bunny.obj"\n')
    monkeypatch.chdir(tmp_path / "here")
    (e,) = check_scene(scene)
    assert e.key_path == "objects[0].mesh" and "file not found: bunny.obj" in e.message


def test_missing_mesh_message(tmp_path):
    scene = tmp_path / "scene.toml"
    scene.write_text('[[objects]]\nmesh = "missing.obj"\n')
    (e,) = check_scene(scene)
    assert str(e).startswith(f"{scene}: objects[0].mesh: file not found: missing.obj")


def test_mesh_that_is_a_folder(tmp_path):
    (tmp_path / "dir.obj").mkdir()
    (e,) = check_scene_text(tmp_path, '[[objects]]\nmesh = "dir.obj"\n')
    assert e.key_path == "objects[0].mesh" and "not a file: dir.obj" in e.message


def test_mesh_with_absolute_path(tmp_path):
    mesh = tmp_path / "abs.ply"
    mesh.write_text("")
    s = parse(f'[[objects]]\nmesh = {json.dumps(str(mesh))}\n')
    assert s.objects[0].mesh == mesh


def test_mesh_name_with_nul_is_refused():
    e = error_of('[[objects]]\nmesh = "a\\u0000b.obj"\n')
    assert e.key_path == "objects[0].mesh"


def check_scene_text(folder, text, overrides=()):
    p = folder / "scene.toml"
    p.write_text(text)
    return check_scene(p, overrides)


# ---------------------------------------------------------------------------------------
# check_scene: every problem
# ---------------------------------------------------------------------------------------

def test_check_scene_reports_every_problem(tmp_path):
    problems = check_scene_text(tmp_path, """
[render]
width = 0
shading = "toon"
[camera]
fov = 200
[materials.m]
shinines = 3
[[lights]]
type = "point"
position = [1, 2]
[[objects]]
mesh = "missing.obj"
material = "nope"
""")
    keys = [e.key_path for e in problems]
    assert keys == ["render.width", "render.shading", "camera.fov", "materials.m.shinines",
                    "lights[0].position", "objects[0].mesh", "objects[0].material"]
    assert all(str(e).startswith(str(tmp_path / "scene.toml")) for e in problems)


def test_check_scene_includes_bad_overrides_and_goes_on(tmp_path):
    problems = check_scene_text(tmp_path, EXAMPLE,
                                ["lights[3].color=[1,0,0]", "render.width=0", "nonsense"])
    keys = [e.key_path for e in problems]
    assert keys == ["lights[3].color", None, "render.width"]


def test_a_syntax_error_is_one_problem(tmp_path):
    problems = check_scene_text(tmp_path, "[render\nwidth = 0\n")
    assert len(problems) == 1 and "invalid TOML" in problems[0].message


def test_check_scene_is_empty_for_a_good_scene(tmp_path):
    assert check_scene_text(tmp_path, EXAMPLE, ["camera.fov=30"]) == []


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


# ---------------------------------------------------------------------------------------
# Fuzz: any TOML document gives a Scene or a SceneError, never another exception
# ---------------------------------------------------------------------------------------

def emit(value):
    """A value as inline TOML."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if math.isnan(value):
            return "nan"
        if math.isinf(value):
            return "inf" if value > 0 else "-inf"
        return repr(value)
    if isinstance(value, str):
        return '"' + "".join(emit_char(c) for c in value) + '"'
    if isinstance(value, date):
        return value.isoformat()
    if isinstance(value, list):
        return "[" + ", ".join(emit(v) for v in value) + "]"
    return "{" + ", ".join(f"{emit(str(k))} = {emit(v)}" for k, v in value.items()) + "}"


def emit_char(c):
    """One character of a TOML basic string: control characters, quote and backslash escaped."""
    if c in '"\\':
        return "\\" + c
    return f"\\u{ord(c):04x}" if ord(c) < 0x20 or c == "\x7f" else c


def emit_document(doc):
    return "".join(f"{emit(str(k))} = {emit(v)}\n" for k, v in doc.items())


def test_emitter_round_trips():
    import tomllib
    doc = {"render": {"width": 3, "x": [1.5, "a\"b\\c\n\x7f\U0001f600é", True, date(2020, 1, 2)]},
           "lights": [{"type": "point", "k y": {}}], "": -0.0}
    assert tomllib.loads(emit_document(doc)) == doc


KNOWN_KEYS = sorted({"width", "height", "shading", "samples", "perspective_correct", "background",
                     "cull_backfaces", "exposure", "position", "look_at", "up", "fov", "near",
                     "far", "color", "intensity", "ambient", "diffuse", "specular",
                     "specular_color", "shininess", "highlight", "fresnel", "ior", "k", "emission",
                     "opacity", "type", "shadows", "direction", "attenuation", "cutoff",
                     "exponent", "edge1", "edge2", "name", "primitive", "mesh", "material",
                     "translate", "rotate", "scale", "normals", "crease_angle", "mode", "start",
                     "end", "density"} | {k for p in PRIMITIVE_PARAMS.values() for k in p})
TOP = ["render", "camera", "ambient", "materials", "lights", "objects", "fog"]
WORDS = sorted(set(SHADING_MODES + HIGHLIGHTS + FRESNEL_MODELS + LIGHT_TYPES + PRIMITIVES
                   + NORMAL_MODES + FOG_MODES + ("default", "plastic", "missing.obj", "", ".")))

names = st.one_of(st.text("abcxyz_-. \"'[]=\\", max_size=8),
                  st.text(st.characters(blacklist_categories=("Cs",)), max_size=8))
keys = st.one_of(st.sampled_from(KNOWN_KEYS), names)
numbers = st.one_of(st.integers(-10, 10), st.integers(), st.floats(), st.sampled_from(
    [0, 1, 0.0, -0.0, 1e-320, 1e308, -1e308, math.nan, math.inf, -math.inf]))
scalars = st.one_of(numbers, st.booleans(), st.sampled_from(WORDS), names, st.dates())
vec3s = st.lists(numbers, min_size=3, max_size=3)
values = st.recursive(
    st.one_of(scalars, vec3s),
    lambda inner: st.one_of(st.lists(inner, max_size=4), st.dictionaries(keys, inner, max_size=4)),
    max_leaves=12)
tables = st.dictionaries(keys, values, max_size=8)
# Lights and objects with a good type or primitive, so that the checks beyond it run too.
lights = st.builds(lambda kind, rest: {"type": kind, **rest}, st.sampled_from(LIGHT_TYPES), tables)
objects = st.builds(lambda prim, rest: {"primitive": prim, **rest}, st.sampled_from(PRIMITIVES), tables)
top_values = st.one_of(
    tables,
    st.lists(st.one_of(tables, lights, objects), max_size=3),
    st.dictionaries(st.one_of(st.sampled_from(["plastic", "default"]), names), tables, max_size=3),
    values)
random_documents = st.dictionaries(st.one_of(st.sampled_from(TOP), names), top_values, max_size=8)

# Documents of the contract's own keys with mostly sensible values, to reach the deeper checks.
CONTRACT_KEYS = {
    "render": ["width", "height", "shading", "samples", "perspective_correct", "background",
               "cull_backfaces", "exposure"],
    "camera": ["position", "look_at", "up", "fov", "near", "far"],
    "ambient": ["color", "intensity"],
    "material": ["color", "ambient", "diffuse", "specular", "specular_color", "shininess",
                 "highlight", "fresnel", "ior", "k", "emission", "opacity"],
    "light": ["color", "intensity", "shadows", "position", "direction", "attenuation", "cutoff",
              "exponent", "edge1", "edge2", "samples"],
    "object": ["name", "mesh", "material", "translate", "rotate", "scale", "shading", "normals",
               "crease_angle"] + sorted({k for p in PRIMITIVE_PARAMS.values() for k in p}),
    "fog": ["mode", "color", "start", "end", "density"],
}
sensible = st.one_of(st.integers(0, 5), st.sampled_from([1, 4, 9, 16, 640]),
                     st.floats(0.01, 2.0), st.lists(st.floats(-2, 2), min_size=3, max_size=3),
                     st.sampled_from(WORDS), st.booleans(), values)


def contract_table(kind, max_size=4):
    return st.dictionaries(st.sampled_from(CONTRACT_KEYS[kind]), sensible, max_size=max_size)


contract_documents = st.fixed_dictionaries({}, optional={
    "render": contract_table("render"),
    "camera": contract_table("camera"),
    "ambient": contract_table("ambient"),
    "materials": st.dictionaries(st.sampled_from(["plastic", "default", "m"]),
                                 contract_table("material"), max_size=2),
    "lights": st.lists(st.builds(lambda kind, rest: {"type": kind, **rest},
                                 st.sampled_from(LIGHT_TYPES), contract_table("light", 6)),
                       max_size=2),
    "objects": st.lists(st.builds(lambda prim, rest: {"primitive": prim, **rest},
                                  st.sampled_from(PRIMITIVES), contract_table("object", 3)),
                        max_size=2),
    "fog": contract_table("fog"),
})
documents = st.one_of(random_documents, contract_documents)
override_keys = st.one_of(
    st.sampled_from(["render.width", "camera.fov", "lights[0].color", "lights[2].type",
                     "materials.red.shininess", "objects[0].material", "render.width.x",
                     "fog.mode", "objects[1].translate[0]", "render", "x.y"]),
    st.text(max_size=12))
overrides = st.one_of(st.just([]), st.lists(st.one_of(
    st.builds(lambda k, v: f"{k}={emit(v)}", override_keys, values),
    st.builds(lambda k, v: f"{k}={v}", override_keys, names),
    st.text(max_size=16)), max_size=3))


@pytest.fixture(scope="module")
def fuzz_dir(tmp_path_factory):
    folder = tmp_path_factory.mktemp("fuzz")
    (folder / "plastic").write_text("")         # a mesh name the fuzzer may use
    return folder


@pytest.mark.slow
@settings(max_examples=400, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(doc=documents, sets=overrides)
def test_fuzz_gives_a_scene_or_a_scene_error(fuzz_dir, doc, sets):
    text = emit_document(doc)
    path = fuzz_dir / "fuzz.toml"
    try:
        scene = parse_scene(text, path, sets)
    except SceneError as e:
        assert str(e).startswith(str(path))
        scene = None
    # the file path agrees with the text path, and the shading and refusal steps never crash
    path.write_text(text)
    problems = check_scene(path, sets)
    assert all(isinstance(e, SceneError) for e in problems)
    assert (scene is None) == bool(problems)
    if scene is not None:
        assert isinstance(scene, Scene)
        assert override_shading(scene, "flat").render.shading == "flat"


@settings(max_examples=200, deadline=None)
@given(text=st.text(max_size=80))
def test_fuzz_any_text(text):
    try:
        assert isinstance(parse(text), Scene)
    except SceneError as e:
        assert e.file == "scene.toml"


@settings(max_examples=200, deadline=None)
@given(assignment=st.text(max_size=30))
def test_fuzz_any_assignment(assignment):
    tables = {"render": {"width": 3}, "lights": [{"type": "point"}], "materials": {}}
    try:
        apply_override(tables, assignment, "scene.toml")
    except SceneError as e:
        assert "--set" in e.message
