"""Lights that reach nothing and shadows that can fall on nothing are dropped by the effect
analysis (effects.light_reach), conservatively: a dropped light is not packed and the image
is bit-identical to the render that keeps it."""
import itertools
import math
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner
from hypothesis import event, given, settings, strategies as st

from cli.main import cli
from renderer import pipeline
from renderer.effects import (analyse, as_rendered, light_reach, object_bounds, scene_effects,
                              _in_cone, _nothing_to_shadow)
from renderer.pack import pack_scene
from renderer.scene_file import load_scene, parse_scene

ROOT = Path(__file__).resolve().parent.parent

# A ball over a floor, seen from the front and above; {lights} and {extra} fill in.
STAGE = """
[render]
width = 48
height = 32
{render}
[camera]
position = [0.0, 3.0, 7.0]
look_at = [0.0, 0.0, 0.0]
fov = 40.0
[ambient]
intensity = 0.1
[materials.m]
color = [0.8, 0.6, 0.4]
diffuse = 0.8
specular = 0.4
shininess = 20.0
{lights}
[[objects]]
primitive = "icosphere"
subdivisions = 2
material = "m"
[[objects]]
primitive = "plane"
size = 8.0
translate = [0.0, -1.0, 0.0]
material = "m"
{extra}
"""
SUN = '[[lights]]\ntype = "directional"\ndirection = [0.3, -1.0, -0.4]\n'


def stage(lights, extra="", render=""):
    return parse_scene(STAGE.format(lights=lights, extra=extra, render=render))


def area(facing_down, shadows=True):
    edges = ("[2.0, 0.0, 0.0]", "[0.0, 0.0, 2.0]")
    e1, e2 = edges if facing_down else edges[::-1]
    return (f'[[lights]]\ntype = "area"\nposition = [-1.0, 4.0, -1.0]\nedge1 = {e1}\n'
            f'edge2 = {e2}\nsamples = 4\nintensity = 0.8\nshadows = {str(shadows).lower()}\n'
            "shadow_map_size = 64\n")


def spot(direction, cutoff=20.0, shadows=True):
    return (f'[[lights]]\ntype = "spot"\nposition = [0.0, 5.0, 0.0]\n'
            f"direction = {direction}\ncutoff = {cutoff}\nintensity = 1.5\n"
            f"shadows = {str(shadows).lower()}\nshadow_map_size = 128\n")


def assert_dropped_light_changes_nothing(scene, light_index):
    """The light is dropped: not packed, no shadow map; the image is bit-identical."""
    reach = light_reach(scene, object_bounds(scene))
    assert not reach[light_index].lights
    packed = pack_scene(as_rendered(scene, reach), pipeline.load_meshes(scene))
    kept = pack_scene(scene, pipeline.load_meshes(scene))
    assert len(packed.lights) < len(kept.lights)
    dropped, full = pipeline.render(scene), pipeline.render(scene, drop=False)
    assert dropped.stats["shadow_maps"] < full.stats["shadow_maps"] or (
        full.stats["shadow_maps"] == 0)
    assert dropped.rgba.tobytes() == full.rgba.tobytes()
    return dropped, full


# --- the shipped scene --------------------------------------------------------------------

def test_the_effects_scene_area_light_lights_the_scene_softly():
    path = ROOT / "scenes" / "effects.toml"
    small = ["render.width=160", "render.height=100", "render.samples=1"]
    scene = load_scene(path, small)
    assert "area" in scene_effects(scene)
    assert light_reach(scene, object_bounds(scene))[1].lights
    lit = pipeline.render(scene).rgba
    dark = pipeline.render(load_scene(path, small + ["lights[1].intensity=0"])).rgba
    change = np.abs(lit[..., :3] - dark[..., :3]).max(axis=2)
    # Removing it darkens much of the image, by a fair amount, and brightens nothing.
    assert (change > 0.01).mean() > 0.3 and change.max() > 0.1
    assert (lit[..., :3] >= dark[..., :3]).all()


# --- area lights --------------------------------------------------------------------------

def test_an_area_light_facing_away_from_everything_is_dropped():
    scene = stage(SUN + area(facing_down=False))
    found = analyse(scene)
    assert not found["area"].on
    assert "lights[1]" in found["area"].why and "edge1 × edge2" in found["area"].why
    assert found["shadows"].on is False or "lights[1]" not in found["shadows"].sources
    dropped, full = assert_dropped_light_changes_nothing(scene, 1)
    assert dropped.stats["variant"] != full.stats["variant"]          # no area code at all
    assert "area" not in dropped.stats["effects"]


def test_an_area_light_facing_the_scene_is_kept():
    scene = stage(SUN + area(facing_down=True))
    assert "area" in scene_effects(scene) and "shadows" in scene_effects(scene)
    assert pipeline.render(scene).stats["shadow_maps"] == 4 * 6


def test_an_area_light_in_the_plane_of_a_box_face_is_kept():
    # The floor's box is flat: a light in its plane, facing up, may still graze it.
    scene = stage(SUN + '[[lights]]\ntype = "area"\nposition = [5.0, -1.0, 5.0]\n'
                  "edge1 = [0.0, 0.0, 1.0]\nedge2 = [1.0, 0.0, 0.0]\n")
    assert light_reach(scene, object_bounds(scene))[1].lights


@settings(max_examples=200)
@given(st.tuples(st.floats(-3, 3), st.one_of(st.floats(1.2, 4), st.floats(-4, -1.2)),
                 st.floats(-3, 3)),               # above the ball or below the floor
       st.floats(-0.8, 0.8), st.floats(-0.8, 0.8), st.booleans())
def test_a_dropped_area_light_has_every_box_point_behind_it(corner, tilt1, tilt2, up):
    # Near-horizontal rectangles, emitting up or down, tilted up to ~40°: whenever the test
    # says "reaches nothing", no point of any box is in front of the plane.
    e1, e2 = [1.0, tilt1, 0.0], [0.0, tilt2, 1.0]         # e1 x e2 points down
    if up:
        e1, e2 = e2, e1
    text = ('[[lights]]\ntype = "area"\nposition = {}\nedge1 = {}\nedge2 = {}\n'
            .format(list(map(float, corner)), e1, e2))
    scene = stage(text)
    bounds = object_bounds(scene)
    if light_reach(scene, bounds)[0].lights:
        event("kept")
        return
    event("dropped")
    normal = np.cross(e1, e2)
    rng = np.random.default_rng(0)
    for lo, hi in bounds:
        points = lo + rng.random((200, 3)) * (hi - lo)
        corners = np.array(list(itertools.product(*zip(lo, hi))))
        assert ((np.vstack([points, corners]) - corner) @ normal < 0).all()


# --- spot lights --------------------------------------------------------------------------

def test_a_spot_aimed_away_from_everything_is_dropped():
    scene = stage(SUN + spot("[0.0, 1.0, 0.0]"))                  # straight up
    found = analyse(scene)
    assert not found["spot"].on and "cone misses" in found["spot"].why
    dropped, _ = assert_dropped_light_changes_nothing(scene, 1)
    assert dropped.stats["shadow_maps"] == 0


def test_a_spot_whose_cone_grazes_a_box_is_kept():
    # Aimed at the floor's far corner region: the floor's box is in the cone.
    scene = stage(SUN + spot("[1.0, -1.0, 0.0]", cutoff=5.0))
    assert "spot" in scene_effects(scene)


@pytest.mark.slow
@settings(max_examples=300)
@given(st.lists(st.floats(-6, 6), min_size=3, max_size=3),
       st.lists(st.floats(-1, 1), min_size=3, max_size=3).filter(
           lambda v: np.linalg.norm(v) > 0.1),
       st.floats(1.0, 90.0), st.floats(0.01, 2.0), st.lists(st.floats(-3, 3), min_size=3,
                                                            max_size=3))
def test_the_cone_test_never_misses_a_point_in_the_cone(apex, axis, cutoff, radius, centre):
    # A sphere the test says the cone misses holds no point inside the cone.
    axis = np.asarray(axis) / np.linalg.norm(axis)
    centre, apex = np.asarray(centre), np.asarray(apex)
    if _in_cone(centre[None], np.array([radius]), apex, axis, math.radians(cutoff))[0]:
        return
    rng = np.random.default_rng(1)
    d = rng.normal(size=(500, 3))
    points = centre + d / np.linalg.norm(d, axis=1)[:, None] * radius * rng.random((500, 1))
    to = points - apex
    cos = to @ axis / np.linalg.norm(to, axis=1)
    assert (cos < math.cos(math.radians(cutoff))).all()


@settings(max_examples=12, deadline=None)
@given(st.sampled_from(["[0.0, 1.0, 0.0]", "[1.0, 0.2, 0.0]", "[0.0, -1.0, 0.0]",
                        "[0.0, 0.3, 1.0]", "[-1.0, -0.1, 0.0]", "[0.7, -0.7, 0.0]"]),
       st.sampled_from([5.0, 20.0, 45.0]))
def test_a_dropped_spot_never_changes_the_image(direction, cutoff):
    scene = stage(SUN + spot(direction, cutoff=cutoff))
    a, b = pipeline.render(scene), pipeline.render(scene, drop=False)
    assert a.rgba.tobytes() == b.rgba.tobytes()


# --- shadows ------------------------------------------------------------------------------

ONE = """
[render]
width = 64
height = 48
{render}
[camera]
position = [0.0, 1.0, 5.0]
[materials.m]
color = [0.8, 0.8, 0.8]
specular = 0.5
[[lights]]
type = "directional"
direction = [1.0, -0.3, -0.5]
shadows = true
[[objects]]
primitive = "{primitive}"
material = "m"
rotate = [10.0, 20.0, 0.0]
{extra}
"""


@pytest.mark.parametrize("primitive", ["icosphere", "sphere", "cube", "cylinder", "plane"])
def test_one_convex_object_has_nothing_to_shadow(primitive):
    scene = parse_scene(ONE.format(primitive=primitive, render="", extra=""))
    found = analyse(scene)
    assert not found["shadows"].on
    assert f"one convex {primitive} cannot shadow itself" in found["shadows"].why
    dropped = pipeline.render(scene, aovs=("normal",))
    kept = pipeline.render(scene, drop=False)
    assert dropped.stats["shadow_maps"] == 0 and kept.stats["shadow_maps"] == 1
    # The shadow map only ever darkened the object where light grazes it (N·L < 0.2: the
    # map's self-shadowing near the terminator); everywhere else the image is the same.
    a, b = dropped.rgba[..., :3], kept.rgba[..., :3]
    assert (b <= a).all()
    to_light = -np.array([1.0, -0.3, -0.5]) / np.linalg.norm([1.0, -0.3, -0.5])
    n_dot_l = dropped.aovs["normal"] @ to_light
    changed = (a != b).any(axis=2)
    assert (n_dot_l[changed] < 0.2).all()
    assert (n_dot_l >= 0.2).sum() > 50                   # and much of it is lit squarely


@pytest.mark.parametrize("primitive, extra, render", [
    ("torus", "", ""),                                     # not convex: it shadows itself
    ("icosphere", "", "cull_backfaces = false"),           # its inside may show, in shadow
    ("icosphere", '[[objects]]\nprimitive = "cube"\nsize = 0.5\ntranslate = [-2.5, 0.8, 1.2]\n'
                  'material = "m"\n', ""),                 # a cube towards the light
])
def test_shadows_that_can_fall_are_kept(primitive, extra, render):
    scene = parse_scene(ONE.format(primitive=primitive, render=render, extra=extra))
    assert "shadows" in scene_effects(scene)


def test_a_plane_lit_from_both_sides_still_cannot_shadow_itself():
    scene = parse_scene(ONE.format(primitive="plane", render="cull_backfaces = false",
                                   extra=""))
    assert "shadows" not in scene_effects(scene)


def test_objects_side_by_side_under_the_light_cast_no_shadow_on_each_other():
    beside = ('[[objects]]\nprimitive = "icosphere"\ntranslate = [0.0, 0.0, 5.0]\n'
              'material = "m"\n')
    text = ONE.format(primitive="icosphere", render="", extra=beside).replace(
        "direction = [1.0, -0.3, -0.5]", "direction = [0.0, -1.0, 0.0]")
    scene = parse_scene(text)
    found = analyse(scene)
    assert not found["shadows"].on and "between it and another object" in found["shadows"].why
    # Move one under the other: now it can.
    assert "shadows" in scene_effects(parse_scene(text.replace("[0.0, 0.0, 5.0]",
                                                               "[0.0, -3.0, 0.0]")))


def test_the_ball_over_the_floor_keeps_its_shadows():
    scene = stage(SUN.replace("\n", "\nshadows = true\n", 1))
    assert "shadows" in scene_effects(scene)


@pytest.mark.slow
@settings(max_examples=300)
@given(st.sampled_from(["point", "directional"]),
       st.lists(st.floats(-4, 4), min_size=3, max_size=3),
       st.lists(st.lists(st.floats(-3, 3), min_size=3, max_size=3), min_size=2, max_size=3),
       st.lists(st.floats(0.2, 1.5), min_size=3, max_size=3))
def test_no_shadow_is_missed_between_spheres(kind, light_at, centres, radii):
    # When the analysis says nothing can shadow, no segment from the light to a point of
    # one ball passes through another ball (icospheres lie inside their spheres).
    lights = (f'[[lights]]\ntype = "point"\nposition = {list(map(float, light_at))}\n'
              if kind == "point" else
              f'[[lights]]\ntype = "directional"\ndirection = {list(map(float, light_at))}\n')
    if kind == "directional" and np.linalg.norm(light_at) < 0.1:
        return
    objects = "".join(f'[[objects]]\nprimitive = "icosphere"\nradius = {r}\n'
                      f"translate = {list(map(float, c))}\n"
                      for c, r in zip(centres, radii))
    scene = parse_scene(lights + "shadows = true\n" + objects)
    bounds = object_bounds(scene)
    lo, hi = np.array([b[0] for b in bounds]), np.array([b[1] for b in bounds])
    if _nothing_to_shadow(scene, scene.lights[0], (lo + hi) / 2,
                          np.linalg.norm(hi - lo, axis=1) / 2) is None:
        return
    rng = np.random.default_rng(2)
    c, r = np.asarray(centres), np.asarray(radii[:len(centres)])
    for j, i in itertools.permutations(range(len(c)), 2):       # receiver j, occluder i
        d = rng.normal(size=(300, 3))
        points = c[j] + d / np.linalg.norm(d, axis=1)[:, None] * r[j]
        if kind == "point":
            start, seg = np.asarray(light_at, float), None
            seg = points - start
            t = np.clip(((c[i] - start) * seg).sum(1) / (seg * seg).sum(1), 0, 1)
            closest = start + t[:, None] * seg
        else:
            towards = -np.asarray(light_at) / np.linalg.norm(light_at)
            t = np.maximum((c[i] - points) @ towards, 0)
            closest = points + t[:, None] * towards
        assert (np.linalg.norm(closest - c[i], axis=1) >= r[i] - 1e-9).all()


# --- explain ------------------------------------------------------------------------------

def test_explain_says_which_lights_are_dropped_and_why(tmp_path):
    path = tmp_path / "s.toml"
    path.write_text(STAGE.format(lights=SUN + area(facing_down=False)
                                 + spot("[0.0, 1.0, 0.0]"), extra="", render=""))
    result = CliRunner().invoke(cli, ["explain", str(path)])
    assert result.exit_code == 0, result.output
    out = result.stdout
    assert "area         off  lights[1]: it emits away from every object" in out
    assert "spot         off  lights[2]: its 20° cone misses every object's bounding box" in out
    light_lines = out.split("lights:\n")[-1]
    assert "lights[1]: area" in light_lines and "dropped: it emits away" in light_lines
    assert "lights[2]: spot" in light_lines and "dropped: its 20° cone" in light_lines
    one = tmp_path / "one.toml"
    one.write_text(ONE.format(primitive="icosphere", render="", extra=""))
    out = CliRunner().invoke(cli, ["explain", str(one)]).stdout
    assert "shadows      off  lights[0]: nothing to shadow: one convex icosphere" in out
    assert "shadows dropped: nothing to shadow" in out


def test_a_render_mesh_keeps_its_box_and_the_bounds_are_the_same(tmp_path):
    # object_bounds on the render meshes (each finds its object-space box once) and on the
    # shapes read afresh: the same boxes; a mesh pickled to a worker finds its own again.
    import pickle
    scene = load_scene(ROOT / "scenes" / "effects.toml")
    meshes = pipeline.load_meshes(scene)
    fresh = object_bounds(scene)
    for _ in range(2):
        for (lo, hi), (flo, fhi) in zip(object_bounds(scene, meshes), fresh):
            assert np.array_equal(lo, flo) and np.array_equal(hi, fhi)
    mesh = meshes[0]
    assert mesh.box is mesh.box                       # found once
    positions = np.asarray(mesh[0], dtype=np.float64)
    assert np.array_equal(mesh.box[0], positions.min(axis=0))
    assert np.array_equal(mesh.box[1], positions.max(axis=0))
    again = pickle.loads(pickle.dumps(mesh))
    assert "_box" not in again.__dict__ and np.array_equal(again.box[1], mesh.box[1])
