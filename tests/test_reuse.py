"""A second render reuses what did not change (meshes, world geometry, shadow maps, working
memory, the output array nobody holds), and nothing stale: every render that reused
something is compared, bit for bit, with the same scene rendered from nothing."""
import dataclasses
import os

import numpy as np
import pytest

from renderer import pipeline
from renderer.pipeline import Reuse
from renderer.scene_file import load_scene, parse_scene

SCENE = """
[render]
width = 64
height = 48
[camera]
position = [0.0, 1.0, 4.0]
look_at = [0.0, 0.0, 0.0]
fov = 45.0
[ambient]
intensity = 0.1
[materials.m]
color = [0.9, 0.3, 0.2]
specular = 0.4
shininess = 20.0
[[lights]]
type = "point"
position = [2.0, 3.0, 2.0]
shadows = true
shadow_map_size = 64
[[objects]]
primitive = "icosphere"
subdivisions = 2
material = "m"
translate = [0.0, 0.4, 0.0]
[[objects]]
primitive = "plane"
size = 6.0
translate = [0.0, -0.7, 0.0]
"""


def fresh(scene):
    """The scene rendered from nothing (no reuse at all)."""
    return pipeline.render(scene, reuse=None)


def same(a, b):
    return a.rgba.tobytes() == b.rgba.tobytes()


@pytest.fixture
def reuse():
    return Reuse()


def test_the_same_scene_again_builds_nothing_and_draws_the_same(reuse):
    scene = parse_scene(SCENE)
    first = pipeline.render(scene, reuse=reuse)
    built = dict(reuse.builds)
    assert built == {"mesh": 2, "geometry": 1, "shadow map": 6}     # a cube map: six faces
    second = pipeline.render(scene, reuse=reuse)
    assert reuse.builds == built
    assert same(first, second) and same(second, fresh(scene))


@pytest.mark.parametrize("change", [
    ("camera", dict(position=(1.0, 2.0, 3.5))),
    ("render", dict(exposure=0.5)),
    ("ambient", dict(intensity=0.3)),
])
def test_a_new_camera_or_setting_reuses_geometry_and_shadow_maps(reuse, change):
    scene = parse_scene(SCENE)
    pipeline.render(scene, reuse=reuse)
    built = dict(reuse.builds)
    table, values = change
    changed = dataclasses.replace(scene, **{table: dataclasses.replace(getattr(scene, table),
                                                                         **values)})
    got = pipeline.render(changed, reuse=reuse)
    assert reuse.builds == built
    assert same(got, fresh(changed))


def test_a_new_material_colour_reuses_the_geometry(reuse):
    scene = parse_scene(SCENE)
    pipeline.render(scene, reuse=reuse)
    built = dict(reuse.builds)
    changed = parse_scene(SCENE.replace("color = [0.9, 0.3, 0.2]", "color = [0.2, 0.9, 0.3]"))
    got = pipeline.render(changed, reuse=reuse)
    assert reuse.builds == built
    assert same(got, fresh(changed)) and not same(got, fresh(scene))


def test_a_moved_light_renders_its_shadow_maps_again(reuse):
    scene = parse_scene(SCENE)
    pipeline.render(scene, reuse=reuse)
    built = dict(reuse.builds)
    moved = parse_scene(SCENE.replace("position = [2.0, 3.0, 2.0]", "position = [-2.0, 3.0, 2.0]"))
    got = pipeline.render(moved, reuse=reuse)
    assert reuse.builds["shadow map"] == built["shadow map"] + 6
    assert reuse.builds["geometry"] == built["geometry"]
    assert same(got, fresh(moved)) and not same(got, fresh(scene))


PLACED = 'translate = [0.0, 0.4, 0.0]'


@pytest.mark.parametrize("change", [
    'translate = [0.3, 0.4, 0.0]',
    PLACED + '\nrotate = [20.0, 30.0, 10.0]',
    PLACED + '\nscale = [1.2, 1.0, 1.0]',
    PLACED + '\nshading = "flat"',
])
def test_a_moved_object_builds_its_geometry_but_not_its_mesh(reuse, change):
    # Moved, rotated, scaled or shaded otherwise: the same object-space mesh, new geometry.
    scene = parse_scene(SCENE)
    pipeline.render(scene, reuse=reuse)
    built = dict(reuse.builds)
    moved = parse_scene(SCENE.replace(PLACED, change))
    got = pipeline.render(moved, reuse=reuse)
    assert reuse.builds["mesh"] == built["mesh"]                   # same shapes
    assert reuse.builds["geometry"] == built["geometry"] + 1
    assert reuse.builds["shadow map"] == built["shadow map"] + 6   # the casters moved
    assert same(got, fresh(moved)) and not same(got, fresh(scene))


def test_a_new_shape_builds_its_mesh(reuse):
    scene = parse_scene(SCENE)
    pipeline.render(scene, reuse=reuse)
    built = dict(reuse.builds)
    finer = parse_scene(SCENE.replace("subdivisions = 2", "subdivisions = 3"))
    got = pipeline.render(finer, reuse=reuse)
    assert reuse.builds["mesh"] == built["mesh"] + 1
    assert same(got, fresh(finer)) and not same(got, fresh(scene))


@pytest.mark.parametrize("setting", ["crease_angle = 5.0", 'normals = "faceted"'])
def test_new_normals_settings_build_the_mesh(reuse, setting):
    # The icosphere's neighbouring faces meet at 7 to 11 degrees: a 5-degree crease or
    # faceted normals split every vertex, so the mesh (and its normals) must be built again.
    scene = parse_scene(SCENE)
    pipeline.render(scene, reuse=reuse)
    built = dict(reuse.builds)
    changed = parse_scene(SCENE.replace("subdivisions = 2", f"subdivisions = 2\n{setting}"))
    got = pipeline.render(changed, reuse=reuse)
    assert reuse.builds["mesh"] == built["mesh"] + 1
    assert same(got, fresh(changed)) and not same(got, fresh(scene))


# Two triangles whose files have the same size: only the modification time tells them apart.
OBJ_A = "v -1 -1 0\nv 1 -1 0\nv 0 1 0\nf 1 2 3\n"
OBJ_B = "v -1 -1 0\nv 1 -1 0\nv 0 0 0\nf 1 2 3\n"
assert len(OBJ_A) == len(OBJ_B)


def test_a_mesh_file_changed_on_disk_is_read_again(tmp_path, reuse):
    (tmp_path / "t.obj").write_text(OBJ_A)
    (tmp_path / "s.toml").write_text('[render]\nwidth = 32\nheight = 32\n'
                                     '[ambient]\nintensity = 1.0\n'
                                     '[[objects]]\nmesh = "t.obj"\n')
    scene = load_scene(tmp_path / "s.toml")
    first = pipeline.render(scene, reuse=reuse)
    pipeline.render(scene, reuse=reuse)
    assert reuse.builds["mesh"] == 1
    # The same name and size, new content (and a new modification time).
    (tmp_path / "t.obj").write_text(OBJ_B)
    stat = os.stat(tmp_path / "t.obj")
    os.utime(tmp_path / "t.obj", ns=(stat.st_atime_ns, stat.st_mtime_ns + 10 ** 9))
    second = pipeline.render(scene, reuse=reuse)
    assert reuse.builds["mesh"] == 2
    assert same(second, fresh(scene)) and not same(first, second)


def test_an_image_the_caller_keeps_is_never_written_again(reuse):
    scene = parse_scene(SCENE)
    other = parse_scene(SCENE.replace("position = [0.0, 1.0, 4.0]", "position = [0.0, 2.0, 4.0]"))
    kept = pipeline.render(scene, reuse=reuse)
    copy = kept.rgba.copy()
    for s in (other, scene, other):
        result = pipeline.render(s, reuse=reuse)
        assert result.rgba is not kept.rgba
    assert np.array_equal(kept.rgba, copy)


def test_an_image_nobody_keeps_lends_its_memory_to_the_next(reuse):
    scene = parse_scene(SCENE)
    address = pipeline.render(scene, reuse=reuse).rgba.ctypes.data    # dropped at once
    assert pipeline.render(scene, reuse=reuse).rgba.ctypes.data == address


def test_a_sequence_writing_one_image_while_the_next_renders_reuses_two_arrays(reuse):
    # The writer thread holds frame k while frame k + 1 renders: k - 1's array, let go, is
    # the one k + 1 gets; the one being written is never handed out.
    scene = parse_scene(SCENE)
    held = pipeline.render(scene, reuse=reuse).rgba
    addresses = {held.ctypes.data}
    for _ in range(4):
        new = pipeline.render(scene, reuse=reuse).rgba
        assert new.ctypes.data != held.ctypes.data
        addresses.add(new.ctypes.data)
        held = new
    assert len(addresses) == 2
