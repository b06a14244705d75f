"""Material reflectivity: k_r F(theta_v) E(R_v) specular_color. A mirror sphere in a uniform
environment shows exactly the environment; in a gradient or an image it is the ray-traced
reference; a planar mirror shows exactly the scene mirrored in its plane (against that scene
built explicitly); a cube map's error against the reference falls as reflection_map_size
grows; the hard cases (R_v of no length, grazing, edge-on and back-facing mirrors) give no
NaN; spectral rendering is refused with it."""
import dataclasses
import math

import numpy as np
import pytest
from click.testing import CliRunner

from cli.main import cli
from renderer import pipeline
from renderer.effects import analyse, scene_effects, without
from renderer.errors import SceneError
from renderer.reference import render_analytic
from renderer.scene_file import parse_scene
from tests.test_environment import sky_image, write_float_image


@pytest.fixture(autouse=True)
def private_cache(tmp_path, monkeypatch):
    monkeypatch.setenv("SHADELINE_CACHE_DIR", str(tmp_path / "cache"))


MIRROR_SPHERE = """
[render]
width = 48
height = 36
shading = "SHADING"
[camera]
position = [0.0, 0.4, 4.0]
fov = 40.0
[materials.mirror]
diffuse = 0.0
reflectivity = 1.0
[[objects]]
primitive = "icosphere"
subdivisions = 5
material = "mirror"
"""


def mirror_sphere(environment, shading="phong", extra=""):
    return MIRROR_SPHERE.replace("SHADING", shading) + extra + "[environment]\n" + environment + "\n"


@pytest.mark.parametrize("shading", ["phong", "gouraud", "flat"])
def test_a_mirror_sphere_in_a_uniform_environment_is_the_environment(shading):
    scene = parse_scene(mirror_sphere("color = [0.3, 0.6, 0.9]\nintensity = 1.5", shading))
    result = pipeline.render(scene)
    assert {"environment", "reflection"} <= set(result.stats["effects"])
    covered = result.rgba[..., 3] == 1
    assert covered.sum() > 300
    colour = np.float32(1.5) * np.float32([0.3, 0.6, 0.9])
    want = (np.float64(1.5) * np.array([0.3, 0.6, 0.9])).astype(np.float32)
    if shading == "phong":
        # Exactly: every covered pixel, and the background around it.
        assert (result.rgba[covered][:, :3] == want).all()
        assert (result.rgba[~covered][:, :3] == want).all()
    else:
        # Interpolated colours: w0 c + w1 c + w2 c, to float32 rounding.
        np.testing.assert_allclose(result.rgba[covered][:, :3], np.broadcast_to(
            want, (covered.sum(), 3)), rtol=4e-7)
    assert np.allclose(colour, want)


def test_with_a_white_background_and_no_environment_it_reflects_the_background():
    text = MIRROR_SPHERE.replace("SHADING", "phong").replace(
        "height = 36", "height = 36\nbackground = [0.5, 0.25, 1.0]")
    result = pipeline.render(parse_scene(text))
    assert "reflection" in result.stats["effects"] and "environment" not in result.stats["effects"]
    assert (result.rgba[..., :3] == np.float32([0.5, 0.25, 1.0])).all()


def _interior(result, want, margin=1):
    """Pixels both images cover fully, away from the silhouette by `margin` pixels."""
    both = (result.rgba[..., 3] == 1) & (want[..., 3] == 1)
    inner = both.copy()
    for dy in range(-margin, margin + 1):
        for dx in range(-margin, margin + 1):
            inner &= np.roll(np.roll(both, dy, 0), dx, 1)
    return inner


@pytest.mark.parametrize("environment", [
    "top = [0.9, 0.95, 1.0]\nbottom = [0.3, 0.2, 0.1]",
    'image = "sky.exr"\nintensity = 0.8'])
def test_a_mirror_sphere_in_a_varying_environment_is_the_reference(tmp_path, environment):
    write_float_image(tmp_path / "sky.exr", sky_image(64, 32))
    scene = parse_scene(mirror_sphere(environment), path=str(tmp_path / "s.toml"))
    result = pipeline.render(scene)
    want = render_analytic(scene)
    inner = _interior(result, want)
    assert inner.sum() > 300
    error = np.abs(result.rgba[inner][:, :3] - want[inner][:, :3])
    # The icosphere's interpolated normals against the exact sphere's.
    assert error.mean() < 2e-3 and error.max() < 3e-2, (error.mean(), error.max())
    empty = (result.rgba[..., 3] == 0) & (want[..., 3] == 0)
    np.testing.assert_allclose(result.rgba[empty][:, :3], want[empty][:, :3], atol=1e-5)


def test_fresnel_weights_the_reflection_as_the_reference():
    text = mirror_sphere("top = [1.0, 1.0, 1.0]\nbottom = [0.2, 0.3, 0.4]").replace(
        "reflectivity = 1.0", 'reflectivity = 0.7\nfresnel = "schlick"\nior = 1.6\n'
        'specular_color = [1.0, 0.8, 0.6]\ndiffuse = 0.5\ncolor = [0.2, 0.3, 0.8]').replace(
        "diffuse = 0.0\n", "")
    text += '[[lights]]\ntype = "point"\nposition = [2.0, 3.0, 4.0]\n'
    scene = parse_scene(text)
    result = pipeline.render(scene)
    assert "reflection" in result.stats["effects"]
    want = render_analytic(scene)
    inner = _interior(result, want)
    error = np.abs(result.rgba[inner][:, :3] - want[inner][:, :3])
    assert error.mean() < 3e-3 and error.max() < 4e-2, (error.mean(), error.max())
    # And F matters: the same without it is another image, which the reference tells apart.
    none = dataclasses.replace(scene, materials={**scene.materials, "mirror": dataclasses.replace(
        scene.materials["mirror"], fresnel="none")})
    assert np.abs(pipeline.render(none).rgba[inner] - want[inner]).mean() > 10 * error.mean()


# --- planar mirrors ---------------------------------------------------------------------------

FLOOR_SCENE = """
[render]
width = 64
height = 48
[camera]
position = [0.3, 1.6, 5.0]
look_at = [0.0, 0.2, 0.0]
fov = 45.0
[ambient]
intensity = 0.1
[materials.mirror]
diffuse = 0.0
ambient = 0.0
reflectivity = 1.0
[materials.red]
color = [0.9, 0.2, 0.1]
specular = 0.4
shininess = 30.0
[materials.blue]
color = [0.1, 0.3, 0.9]
[[lights]]
type = "point"
position = [2.0, 4.0, 3.0]
[environment]
color = [0.2, 0.3, 0.4]
"""

FLOOR = """
[[objects]]
primitive = "plane"
size = 8.0
material = "mirror"
"""

ABOVE = """
[[objects]]
primitive = "sphere"
radius = 0.6
translate = [0.0, 0.9, 0.0]
rotate = [0.0, 30.0, 0.0]
material = "red"
[[objects]]
primitive = "cube"
size = 0.8
translate = [1.2, 0.5, -0.8]
rotate = [0.0, 20.0, 0.0]
material = "blue"
"""

# The same objects mirrored in y = 0 (a mirroring scale keeps their outward faces front),
# lit by the light mirrored.
MIRRORED = """
[[objects]]
primitive = "sphere"
radius = 0.6
translate = [0.0, -0.9, 0.0]
rotate = [0.0, 30.0, 0.0]
scale = [1.0, -1.0, 1.0]
material = "red"
[[objects]]
primitive = "cube"
size = 0.8
translate = [1.2, -0.5, -0.8]
rotate = [0.0, 20.0, 0.0]
scale = [1.0, -1.0, 1.0]
material = "blue"
"""


def _mirror_pixels(result, scene):
    """Where the floor is the visible surface: the depth of the floor drawn alone (the same
    rasterization: exactly equal)."""
    floor = dataclasses.replace(scene, objects=scene.objects[:1])
    alone = pipeline.render(floor, aovs=("depth",)).aovs["depth"][..., 0]
    depth = result.aovs["depth"][..., 0]
    return (alone > 0) & (depth == alone)


def test_a_planar_mirror_shows_the_mirrored_scene_exactly():
    scene = parse_scene(FLOOR_SCENE + FLOOR + ABOVE)
    result = pipeline.render(scene, aovs=("depth",))
    explicit = parse_scene(FLOOR_SCENE.replace("[2.0, 4.0, 3.0]", "[2.0, -4.0, 3.0]") + MIRRORED)
    want = pipeline.render(explicit)
    assert result.stats["reflection_maps"] == {"planar": 1, "cube": 0}
    mirror = _mirror_pixels(result, scene)
    # The mirrored objects and the environment around them are both in it.
    seen = mirror & (want.rgba[..., 3] == 1)
    assert seen.sum() > 100 and (mirror & (want.rgba[..., 3] == 0)).sum() > 100
    np.testing.assert_array_equal(result.rgba[mirror][:, :3], want.rgba[mirror][:, :3])


def test_a_planar_mirror_against_the_ray_traced_reference():
    text = (FLOOR_SCENE + FLOOR + ABOVE.replace('primitive = "cube"\nsize = 0.8',
                                                'primitive = "sphere"\nradius = 0.4'))
    scene = parse_scene(text.replace('primitive = "sphere"', 'primitive = "icosphere"\n'
                                                             'subdivisions = 5'))
    result = pipeline.render(scene, aovs=("depth",))
    want = render_analytic(scene)
    mirror = _mirror_pixels(result, scene) & _interior(result, want, 0)
    error = np.abs(result.rgba[mirror][:, :3] - want[mirror][:, :3])
    # Where the reflection meets a sphere's silhouette the polygons and the exact sphere
    # differ by a pixel; elsewhere the image is the reference's.
    assert np.median(error) < 1e-5 and np.mean(error) < 0.01, (np.median(error), error.mean())


@pytest.mark.parametrize("shading", ["flat", "gouraud"])
def test_a_planar_mirror_is_evaluated_where_its_shading_evaluates_the_formula(shading):
    # Flat: once per triangle, at its centroid (the image there); Gouraud: at the vertices
    # (those off the image see the environment), colours interpolated. No NaN either way.
    text = FLOOR_SCENE + FLOOR.replace('material = "mirror"',
                                       f'material = "mirror"\nshading = "{shading}"') + ABOVE
    scene = parse_scene(text)
    result = pipeline.render(scene, aovs=("depth",))
    assert np.isfinite(result.rgba).all()
    mirror = _mirror_pixels(result, scene)
    colours = {tuple(c) for c in result.rgba[mirror][:, :3]}
    if shading == "flat":
        assert len(colours) <= 2
    else:
        # The floor's four corners see nothing but the environment (the objects lie
        # between them): so does every pixel of it, to float32 rounding.
        np.testing.assert_allclose(result.rgba[mirror][:, :3],
                                   np.broadcast_to([0.2, 0.3, 0.4], (mirror.sum(), 3)),
                                   rtol=1e-6)


@pytest.mark.parametrize("camera, cull", [("[0.0, 0.0, 5.0]", True), ("[0.3, -1.5, 5.0]", True),
                                          ("[0.3, -1.5, 5.0]", False)])
def test_an_edge_on_or_back_facing_mirror_gives_no_nan(camera, cull):
    text = FLOOR_SCENE.replace("[0.3, 1.6, 5.0]", camera) + FLOOR + ABOVE.replace(
        'primitive = "cube"\nsize = 0.8', 'primitive = "sphere"\nradius = 0.4')
    text = text.replace("height = 48", f"height = 48\ncull_backfaces = {str(cull).lower()}")
    scene = parse_scene(text)
    result = pipeline.render(scene)
    assert np.isfinite(result.rgba).all()
    # Edge-on, or culled from behind: no mirror image is made.
    assert result.stats["reflection_maps"]["planar"] == 0
    if not cull:
        # Seen from below, two-sided: the back of the mirror reflects what is below it (the
        # environment only: nothing is there), the objects above it stay hidden.
        want = render_analytic(scene)
        inner = _interior(result, want)
        error = np.abs(result.rgba[inner][:, :3] - want[inner][:, :3])
        assert np.median(error) < 1e-5


# --- cube maps --------------------------------------------------------------------------------

CUBE_SCENE = """
[render]
width = 48
height = 48
[camera]
position = [0.0, 0.0, 3.0]
fov = 30.0
[materials.mirror]
diffuse = 0.0
reflectivity = 1.0
reflection_map_size = SIZE
[materials.a]
color = [0.9, 0.2, 0.1]
emission = [0.3, 0.0, 0.0]
[materials.b]
color = [0.1, 0.8, 0.2]
emission = [0.0, 0.2, 0.0]
[[lights]]
type = "directional"
direction = [-0.3, -1.0, -0.5]
[environment]
top = [0.8, 0.9, 1.0]
bottom = [0.1, 0.1, 0.1]
[[objects]]
primitive = "icosphere"
subdivisions = 5
radius = 0.5
material = "mirror"
[[objects]]
primitive = "icosphere"
subdivisions = 4
radius = 1.5
translate = [5.0, 1.0, 4.0]
material = "a"
[[objects]]
primitive = "icosphere"
subdivisions = 4
radius = 2.0
translate = [-4.0, -1.0, 6.0]
material = "b"
"""


def cube_errors(sizes):
    errors = []
    for size in sizes:
        scene = parse_scene(CUBE_SCENE.replace("SIZE", str(size)))
        result = pipeline.render(scene)
        want = render_analytic(scene)
        inner = _interior(result, want)
        errors.append(float(np.abs(result.rgba[inner][:, :3] - want[inner][:, :3]).mean()))
    return errors


def test_cube_map_error_falls_as_the_map_grows():
    # What stays at the largest size is the map's parallax (seen from the centre, the rays
    # leave the surface) and the tessellation: docs/ACCURACY.md measures the whole curve.
    errors = cube_errors([8, 32, 128])
    assert errors[0] > errors[1] > errors[2], errors
    assert errors[2] < 0.7 * errors[0], errors


def test_a_large_cube_map_is_the_reference_but_for_parallax():
    scene = parse_scene(CUBE_SCENE.replace("SIZE", "256"))
    result = pipeline.render(scene)
    want = render_analytic(scene)
    inner = _interior(result, want)
    error = np.abs(result.rgba[..., :3] - want[..., :3]).max(axis=2)[inner]
    # Most of the mirror is the reference; the rest is the reflected spheres' edges, moved
    # by the map's parallax.
    assert np.median(error) < 5e-4 and np.percentile(error, 90) < 3e-3, (
        np.median(error), np.percentile(error, 90))


def _twin_cube_at(faces, size, d):
    """A cube map's value in the direction d, written from the faces' cameras as
    shadows.CUBE_FACES names them (forward, up; right = forward x up): the face of d's
    dominant axis, x = d.right / d.forward and y = d.up / d.forward on it, bilinear between
    texel centres, clamped to the face. `faces` (6, size, size, 4)."""
    from renderer.shadows import CUBE_FACES
    d = np.asarray(d, dtype=np.float64)
    axis = int(np.argmax(np.abs(d)))
    face = 2 * axis + (0 if d[axis] > 0 else 1)
    forward, up = (np.asarray(v, dtype=np.float64) for v in CUBE_FACES[face])
    right = np.cross(forward, up)
    x, y = d @ right / (d @ forward), d @ up / (d @ forward)
    u = min(max((x + 1) / 2 * size - 0.5, 0.0), size - 1.0)
    v = min(max((1 - y) / 2 * size - 0.5, 0.0), size - 1.0)
    i0, j0 = int(math.floor(u)), int(math.floor(v))
    i1, j1 = min(i0 + 1, size - 1), min(j0 + 1, size - 1)
    wu, wv = u - i0, v - j0
    texels = faces[face]
    top = texels[j0, i0] * (1 - wu) + texels[j0, i1] * wu
    bottom = texels[j1, i0] * (1 - wu) + texels[j1, i1] * wu
    return top * (1 - wv) + bottom * wv


def test_the_cube_map_lookup_is_its_twin():
    from renderer import transform
    from renderer.environment import R_CLIP_FROM_WORLD, R_CUBE, R_KIND, R_OFFSET, R_WIDTH
    from renderer.lookup import _cube_at
    from renderer.pack import S_COLUMNS
    from renderer.shadows import CUBE_FACES
    size = 6
    rng = np.random.default_rng(7)
    faces = rng.random((6, size, size, 4)).astype(np.float32)
    centre = np.array([0.3, -1.0, 2.0])
    rows = np.zeros((6, S_COLUMNS))
    for k, (axis, up) in enumerate(CUBE_FACES):
        clip = (transform.clip_from_camera(90.0, 1.0, 0.01, 10.0)
                @ transform.camera_from_world(centre, centre + np.asarray(axis, float), up))
        rows[k, R_KIND], rows[k, R_OFFSET], rows[k, R_WIDTH] = R_CUBE, k * size * size * 4, size
        rows[k, R_CLIP_FROM_WORLD:R_CLIP_FROM_WORLD + 16] = clip.ravel()
    texels = faces.ravel()
    for d in np.concatenate([rng.normal(size=(300, 3)), np.eye(3), -np.eye(3),
                             [[1, 1, 1], [1, -1, 0.999], [-0.2, 0.1, 1]]]):
        got = np.array(_cube_at(rows, 0, texels, np.float32(d[0]), np.float32(d[1]),
                                np.float32(d[2])))
        want = _twin_cube_at(faces.astype(np.float64), size, np.float32(d).astype(np.float64))
        np.testing.assert_allclose(got, want, atol=1e-6)


def test_a_cube_map_sees_the_other_objects():
    scene = parse_scene(CUBE_SCENE.replace("SIZE", "64"))
    alone = dataclasses.replace(scene, objects=scene.objects[:1])
    a, b = pipeline.render(scene), pipeline.render(alone)
    assert a.stats["reflection_maps"] == {"planar": 0, "cube": 1}
    assert b.stats["reflection_maps"] == {"planar": 0, "cube": 0}     # alone: no map
    assert np.isfinite(a.rgba).all()
    # Some mirror pixels show a reflected sphere (red or green), not the sky.
    mirror = b.rgba[..., 3] == 1
    changed = np.abs(a.rgba[..., :3] - b.rgba[..., :3]).max(axis=2) > 0.05
    assert (changed & mirror).sum() > 5


# --- the formula at single points, the analysis, the errors ----------------------------------

def _one_point(n, v, environment_row):
    """The template kernel (every flag on) at one point with a reflective material."""
    from renderer import shade
    from renderer.pack import (CB, CG, CHUNK, CR, L_COLUMNS, M_ENV_ROW, M_KR, M_REFLECT_ROW,
                               NX, POINT_COLUMNS, PX, VX, pack_materials)
    from renderer.scene import Material
    table, _ = pack_materials({"m": Material(diffuse=0.0, ambient=0.0, reflectivity=1.0)})
    table[0, M_ENV_ROW] = 0
    table[0, M_REFLECT_ROW] = -1
    f = np.zeros(POINT_COLUMNS * CHUNK, np.float32)
    f[NX:NX + 3 * CHUNK:CHUNK] = n
    f[VX:VX + 3 * CHUNK:CHUNK] = v
    f[PX] = 0.0
    spectra = shade._rgb_spectra()
    shade._illuminate_points(f, 1, table[0], np.zeros((0, L_COLUMNS), np.float32),
                             np.zeros(3, np.float32), np.zeros(1, np.float32),
                             environment_row[None, :], spectra)
    assert table[0, M_KR] == 1
    return np.array([f[CR], f[CG], f[CB]])


def test_hard_cases_at_one_point():
    from renderer.environment import uniform
    row = uniform((0.0, 0.0, 0.0))
    row[0] = 1                                   # a gradient: bottom black, top white
    row[7:10] = 1.0
    # R_v of no length (the eye at the point, V = 0): the normal's direction instead.
    np.testing.assert_allclose(_one_point((0, 1, 0), (0, 0, 0), row), 1.0)
    # Grazing (N.V = 0): R_v = -V.
    np.testing.assert_allclose(_one_point((0, 1, 0), (0, 0, 1), row), 0.5, rtol=1e-6)
    # Seen from behind the interpolated normal (N.V < 0): finite, R_v still unit.
    # R_v = 2 (-0.6) (0, 1, 0) - V = (0, -0.6, -0.8): t = (d_y + 1) / 2 = 0.2.
    np.testing.assert_allclose(_one_point((0, 1, 0), (0, -0.6, 0.8), row), 0.2, rtol=1e-6)


def test_the_memory_guard_counts_the_reflection_maps():
    scene = parse_scene(CUBE_SCENE.replace("SIZE", "2048"))
    without_maps = without(scene, "reflection")
    extra = pipeline.map_bytes(scene) - pipeline.map_bytes(without_maps)
    assert extra >= 6 * 2048 ** 2 * 16
    assert pipeline.estimate_bytes(scene) - pipeline.estimate_bytes(without_maps) == extra


def test_the_analysis_and_without():
    scene = parse_scene(mirror_sphere("color = [1, 1, 1]"))
    found = analyse(scene)
    assert found["reflection"].on and found["reflection"].sources == ("materials.mirror",)
    assert found["environment"].on
    assert "reflection" not in scene_effects(without(scene, "reflection"))
    assert "environment" not in scene_effects(without(scene, "environment"))
    assert "reflection" in scene_effects(without(scene, "environment"))
    black = parse_scene(mirror_sphere("color = [1, 1, 1]").replace(
        "reflectivity = 1.0", "reflectivity = 1.0\nspecular_color = [0, 0, 0]"))
    assert not analyse(black)["reflection"].on


@pytest.mark.parametrize("key, value, words", [
    ("reflectivity", "1.5", "in [0, 1]"), ("reflectivity", "-0.1", "in [0, 1]"),
    ("reflection_map_size", "4", "in [8, 4096]"), ("reflection_map_size", "64.0", "integer")])
def test_bad_material_keys(key, value, words):
    with pytest.raises(SceneError) as e:
        parse_scene(mirror_sphere("color = [1, 1, 1]").replace(
            "reflectivity = 1.0", f"{key} = {value}"))
    assert e.value.key_path == f"materials.mirror.{key}" and words in str(e.value)


def test_spectral_rendering_with_a_reflection_is_refused(tmp_path):
    scene = tmp_path / "s.toml"
    scene.write_text(mirror_sphere("color = [1, 1, 1]").replace(
        "shading = \"phong\"", "shading = \"phong\"\nwavelengths = 8"))
    r = CliRunner().invoke(cli, ["render", str(scene), "-o", str(tmp_path / "o.png")])
    assert r.exit_code == 2
    line, = r.stderr.strip().splitlines()
    assert line.startswith("error:") and "materials.mirror.reflectivity" in line
    assert "render.wavelengths" in line and not (tmp_path / "o.png").exists()
    # An environment that is only the background is fine in bands.
    ok = tmp_path / "ok.toml"
    ok.write_text(scene.read_text().replace("reflectivity = 1.0", "reflectivity = 0.0"))
    assert CliRunner().invoke(cli, ["validate", str(ok)]).exit_code == 0


def test_explain_and_stats_name_the_effects(tmp_path):
    scene = tmp_path / "s.toml"
    scene.write_text(mirror_sphere("top = [1, 1, 1]\nbottom = [0, 0, 0]"))
    out = CliRunner().invoke(cli, ["explain", str(scene)]).stdout
    assert "k_r · F(θ_v) · E(R_v) · specular_color_c" in out
    assert "R_v = 2 (N·V) N − V" in out and "t = (d_y + 1) / 2" in out
    assert "reflectivity 1" in out
    terms = out.split("terms:")[1]
    assert "reflection   on   materials.mirror" in terms
    assert "environment  on   environment" in terms
    assert "objects[0] (object 0): no other object: the environment" in out
    floor = tmp_path / "floor.toml"
    floor.write_text(FLOOR_SCENE + FLOOR + ABOVE)
    out = CliRunner().invoke(cli, ["explain", str(floor)]).stdout
    assert "objects[0] (object 0): flat: the scene mirrored in its plane" in out
    sphere = tmp_path / "cube.toml"
    sphere.write_text(CUBE_SCENE.replace("SIZE", "64"))
    out = CliRunner().invoke(cli, ["explain", str(sphere)]).stdout
    assert "objects[0] (object 0): a cube map of the other objects from its box's centre, " \
           "64² texels a face" in out
