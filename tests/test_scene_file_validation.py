"""The scene front end: TOML -> --set overrides -> validated scene objects (SCENE_FORMAT.md).
The files are test_scene_file.py (good scenes: values and defaults, and the helpers the others
share) / _validation / _overrides / _fuzz.

Bad scenes: every error names the file and the key path; mesh paths; check_scene
reports every problem.
"""
import json

import pytest

from renderer.errors import SceneError
from renderer.scene_file import check_scene, load_scene
from tests.test_scene_file import CUBE, EXAMPLE, error_of, parse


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
