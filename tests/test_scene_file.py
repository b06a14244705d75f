"""The scene front end: TOML -> --set overrides -> validated scene objects (SCENE_FORMAT.md).
The files are test_scene_file.py (good scenes: values and defaults, and the helpers the others
share) / _validation / _overrides / _fuzz.
"""
import math
from types import MappingProxyType

import pytest

from renderer.errors import SceneError
from renderer.scene import PRIMITIVE_PARAMS, PRIMITIVES, Fog, Material, Scene
from renderer.scene_file import check_scene, load_scene, parse_scene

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
