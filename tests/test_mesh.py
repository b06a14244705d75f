"""Mesh files, their errors, and the render mesh's vertex normals."""
import os
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st
from hypothesis.extra import numpy as hnp

from renderer.errors import MeshError
from renderer.mesh import load_mesh_file, object_mesh, vertex_normals
from renderer.primitives import primitive
from renderer.scene import SceneObject


@pytest.fixture(autouse=True)
def private_cache(tmp_path, monkeypatch):
    monkeypatch.setenv("SHADELINE_CACHE_DIR", str(tmp_path / "cache"))


def ico(subdivisions=1):
    import trimesh
    return trimesh.creation.icosphere(subdivisions=subdivisions)


def unit(v):
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def face_unit_normals(positions, faces):
    corners = positions[faces]
    return unit(np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0]))


def assert_unit(normals):
    assert np.isfinite(normals).all()
    np.testing.assert_allclose(np.linalg.norm(normals, axis=1), 1.0, atol=1e-6)


# --- loading -------------------------------------------------------------------------------

@pytest.mark.parametrize("ext, vertices", [("obj", 42), ("ply", 42), ("off", 42), ("stl", 240), ("glb", 42)])
def test_formats_load_with_their_counts(tmp_path, ext, vertices):
    sphere = ico(1)
    path = tmp_path / f"ico.{ext}"
    sphere.export(path)
    positions, faces, _ = load_mesh_file(path)
    assert positions.shape == (vertices, 3) and positions.dtype == np.float64
    assert faces.shape == (80, 3) and faces.dtype == np.int32
    # the same triangles, in the same order, as the mesh written (PLY stores float32)
    np.testing.assert_allclose(positions[faces], sphere.vertices[sphere.faces], atol=1e-6)


# Latin-1 text (a comment, a solid or header name) in files that are otherwise fine: read as
# Latin-1 where it is not UTF-8, without trimesh's charset detection (not a dependency).
LATIN1 = "caf\xe9 \xa9 ma\xf1ana".encode("latin-1")


def test_latin1_comment_in_an_obj_is_read(tmp_path):
    path = tmp_path / "cafe.obj"
    path.write_bytes(b"# " + LATIN1 + b"\nv 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    positions, faces, _ = load_mesh_file(path)
    assert positions.tolist() == [[0, 0, 0], [1, 0, 0], [0, 1, 0]] and faces.tolist() == [[0, 1, 2]]


def test_latin1_comment_in_an_off_is_read(tmp_path):
    path = tmp_path / "cafe.off"
    path.write_bytes(b"OFF\n# " + LATIN1 + b"\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n")
    positions, faces, _ = load_mesh_file(path)
    assert len(positions) == 3 and faces.tolist() == [[0, 1, 2]]


def test_latin1_in_a_binary_ply_header_is_read(tmp_path):
    sphere = ico(1)
    data = sphere.export(file_type="ply", encoding="binary")
    first_line_end = data.index(b"\n") + 1
    path = tmp_path / "cafe.ply"
    path.write_bytes(data[:first_line_end] + b"comment " + LATIN1 + b"\n" + data[first_line_end:])
    positions, faces, _ = load_mesh_file(path)
    assert positions.shape == (42, 3) and faces.shape == (80, 3)
    np.testing.assert_allclose(positions[faces], sphere.vertices[sphere.faces], atol=1e-6)


@pytest.mark.parametrize("encoding", ["binary", "ascii"])
def test_latin1_in_an_stl_name_is_read(tmp_path, encoding):
    sphere = ico(1)
    data = sphere.export(file_type="stl" if encoding == "binary" else "stl_ascii")
    if isinstance(data, str):
        data = data.encode("ascii")
    if encoding == "binary":     # the 80-byte header
        data = (LATIN1 + b" " * 80)[:80] + data[80:]
    else:                        # solid NAME ... endsolid NAME
        data = b"solid " + LATIN1 + data[data.index(b"\n"):]
    path = tmp_path / "cafe.stl"
    path.write_bytes(data)
    positions, faces, _ = load_mesh_file(path)
    assert faces.shape == (80, 3)
    np.testing.assert_allclose(positions[faces], sphere.vertices[sphere.faces], atol=1e-6)


def test_obj_vertex_order_is_kept(tmp_path):
    path = tmp_path / "quad.obj"
    path.write_text("v 1 1 0\nv 0 0 0\nv 1 0 0\nv 0 1 0\nf 2 3 1 4\n")
    positions, faces, normals = load_mesh_file(path)
    assert positions.tolist() == [[1, 1, 0], [0, 0, 0], [1, 0, 0], [0, 1, 0]]
    assert len(faces) == 2 and normals is None  # the quad triangulated


def test_glb_with_two_meshes_is_merged_with_node_transforms(tmp_path):
    import trimesh
    box, sphere = trimesh.creation.box(), ico(1)
    scene = trimesh.Scene()
    scene.add_geometry(box, node_name="box", transform=trimesh.transformations.translation_matrix([5, 0, 0]))
    scene.add_geometry(sphere, node_name="sphere")
    scene.add_geometry(sphere, node_name="mirrored", geom_name="sphere",
                       transform=np.diag([-1.0, 1.0, 1.0, 1.0]) @ trimesh.transformations.translation_matrix([0, 9, 0]))
    path = tmp_path / "two.glb"
    scene.export(path)
    positions, faces, _ = load_mesh_file(path)
    assert positions.shape == (8 + 42 + 42, 3) and faces.shape == (12 + 80 + 80, 3)
    # every part is where its node put it, and still wound outwards (the mirror reversed it)
    corners = positions[faces]
    normals = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
    centroids = corners.mean(axis=1)
    for centre in ([5, 0, 0], [0, 0, 0], [0, 9, 0]):
        near = np.linalg.norm(centroids - centre, axis=1) < 1.5
        assert near.sum() in (12, 80)
        assert (np.einsum("ij,ij->i", normals[near], centroids[near] - centre) > 0).all()


def test_glb_normals_follow_their_node_transforms(tmp_path):
    import trimesh
    sphere = ico(1)
    with_normals = trimesh.Trimesh(sphere.vertices, sphere.faces, vertex_normals=sphere.vertices, process=False)
    scene = trimesh.Scene()
    squash = np.diag([2.0, 1.0, 0.5, 1.0])
    squash[:3, 3] = [0, 4, 0]
    scene.add_geometry(with_normals, node_name="squashed", transform=squash)
    scene.add_geometry(with_normals, node_name="mirrored", geom_name="geometry_0",
                       transform=np.diag([1.0, -1.0, 1.0, 1.0]))
    path = tmp_path / "normals.glb"
    scene.export(path)
    positions, faces, normals = load_mesh_file(path)
    assert positions.shape == (2 * 42, 3) and normals.shape == positions.shape
    # an ellipsoid's outward normal is the gradient of x²/a² + y²/b² + z²/c²
    centred = positions - [0, 4, 0]
    ellipsoid = np.abs(centred[:, 1]) < 1.5
    expected = np.where(ellipsoid[:, None], unit(centred * [1 / 4, 1, 4]), unit(positions))
    np.testing.assert_allclose(unit(normals), expected, atol=1e-6)


def test_obj_with_two_objects_is_merged(tmp_path):
    path = tmp_path / "two.obj"
    path.write_text("o one\nv 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n"
                    "o two\nv 0 0 5\nv 1 0 5\nv 0 1 5\nf 4 5 6\n")
    positions, faces, _ = load_mesh_file(path)
    assert positions.shape == (6, 3) and faces.shape == (2, 3)
    assert sorted(positions[faces][:, :, 2].mean(axis=1).tolist()) == [0.0, 5.0]


def test_obj_normals_are_read(tmp_path):
    path = tmp_path / "n.obj"
    path.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\n"
                    "vn 0 0 1\nvn 0 0 2\nvn 0 0 1\nvn 1 1 1\n"
                    "f 1//1 2//2 3//3\nf 1//1 4//4 2//2\n")
    positions, faces, normals = load_mesh_file(path)
    assert normals is not None and normals.shape == positions.shape
    assert normals.tolist() == [[0, 0, 1], [0, 0, 2], [0, 0, 1], [1, 1, 1]]
    _, _, rendered = vertex_normals(positions, faces, "file", 60, file_normals=normals)
    np.testing.assert_allclose(rendered, unit(np.array(normals, dtype=float)))


def test_ply_normals_are_read_and_others_are_none(tmp_path):
    import trimesh
    box = trimesh.creation.box()
    with_normals = trimesh.Trimesh(box.vertices, box.faces, vertex_normals=unit(box.vertices), process=False)
    with_normals.export(tmp_path / "n.ply")
    trimesh.Trimesh(box.vertices, box.faces, process=False).export(tmp_path / "plain.ply")
    box.export(tmp_path / "box.stl")
    _, _, normals = load_mesh_file(tmp_path / "n.ply")
    np.testing.assert_allclose(normals, unit(box.vertices), atol=1e-6)
    assert load_mesh_file(tmp_path / "plain.ply")[2] is None
    assert load_mesh_file(tmp_path / "box.stl")[2] is None


# --- loading errors ------------------------------------------------------------------------

def refused(path, match):
    with pytest.raises(MeshError, match=match) as info:
        load_mesh_file(path, key_path="objects[2].mesh")
    message = str(info.value)
    assert str(path) in message and "objects[2].mesh" in message and "Traceback" not in message
    assert info.value.exit_code == 2
    return message


def test_missing_file(tmp_path):
    refused(tmp_path / "missing.obj", "not found")


def test_folder_instead_of_file(tmp_path):
    (tmp_path / "dir.obj").mkdir()
    refused(tmp_path / "dir.obj", "folder")


@pytest.mark.parametrize("ext", ["obj", "stl", "ply", "glb", "off"])
def test_empty_file(tmp_path, ext):
    path = tmp_path / f"empty.{ext}"
    path.write_bytes(b"")
    refused(path, "empty")


@pytest.mark.parametrize("ext", ["stl", "ply", "glb", "obj", "off"])
def test_garbage_bytes(tmp_path, ext):
    path = tmp_path / f"garbage.{ext}"
    path.write_bytes(np.random.default_rng(7).integers(0, 256, 400, dtype=np.uint8).tobytes())
    refused(path, "cannot be read|no triangle faces")  # which one depends on trimesh's text fallback


@pytest.mark.parametrize("ext", ["stl", "ply", "glb"])
def test_truncated_binary_file(tmp_path, ext):
    full = tmp_path / f"full.{ext}"
    ico(2).export(full)
    path = tmp_path / f"cut.{ext}"
    path.write_bytes(full.read_bytes()[: len(full.read_bytes()) // 2])
    refused(path, "cannot be read|no triangle faces")


def test_unknown_format(tmp_path):
    path = tmp_path / "mesh.xyz123"
    path.write_text("1 2 3\n")
    refused(path, "cannot be read")


@pytest.mark.parametrize("name, text", [
    ("points.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\n"),
    ("line.obj", "v 0 0 0\nv 1 0 0\nl 1 2\n"),
    ("comments.obj", "# nothing but a comment\n"),
])
def test_no_faces(tmp_path, name, text):
    path = tmp_path / name
    path.write_text(text)
    refused(path, "no triangle faces")


def test_point_cloud_ply_has_no_faces(tmp_path):
    import trimesh
    path = tmp_path / "cloud.ply"
    trimesh.PointCloud(np.random.default_rng(1).random((10, 3))).export(path)
    refused(path, "no triangle faces")


@pytest.mark.parametrize("name, text", [
    ("nan.obj", "v nan 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n"),
    ("inf.obj", "v 0 0 0\nv 1 inf 0\nv 0 1 0\nf 1 2 3\n"),
    ("inf.off", "OFF\n3 1 0\n-inf 0 0\n1 0 0\n0 1 0\n3 0 1 2\n"),
    ("nan.ply", "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
                "property float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n"
                "0 0 0\n1 nan 0\n0 1 0\n3 0 1 2\n"),
])
def test_non_finite_vertices(tmp_path, name, text):
    path = tmp_path / name
    path.write_text(text)
    refused(path, r"non-finite vertex coordinates \(NaN or infinity\)")


@pytest.mark.parametrize("name, text", [
    ("far.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 9\n"),
    ("far.off", "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 7\n"),
    ("far.ply", "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
                "property float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n"
                "0 0 0\n1 0 0\n0 1 0\n3 0 1 5\n"),
])
def test_face_indices_out_of_range(tmp_path, name, text):
    path = tmp_path / name
    path.write_text(text)
    refused(path, "out of range|out of bounds|outside the range")


@pytest.mark.skipif(os.name != "posix" or os.geteuid() == 0, reason="root reads any file")
def test_permission_denied(tmp_path):
    path = tmp_path / "secret.obj"
    path.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    path.chmod(0)
    try:
        refused(path, "permission denied")
    finally:
        path.chmod(0o600)


# --- normals: faceted ----------------------------------------------------------------------

def test_faceted_gives_every_face_its_own_vertices():
    positions, faces = primitive("icosphere", {"subdivisions": 2})
    out_positions, out_faces, normals = vertex_normals(positions, faces, "faceted", 60)
    assert out_positions.shape == (3 * len(faces), 3) and out_faces.shape == faces.shape
    assert np.array_equal(out_positions[out_faces], positions[faces])
    assert len(np.unique(out_faces)) == 3 * len(faces)
    np.testing.assert_allclose(normals[out_faces], np.repeat(face_unit_normals(positions, faces)[:, None], 3, 1))


# --- normals: smooth -----------------------------------------------------------------------

def test_smooth_icosphere_is_radial_with_one_normal_per_vertex():
    for subdivisions, tolerance in ((3, 1e-2), (7, 1e-3)):
        positions, faces = primitive("icosphere", {"subdivisions": subdivisions})
        out_positions, out_faces, normals = vertex_normals(positions, faces, "smooth", 60)
        assert len(out_positions) == len(positions)
        assert np.linalg.norm(normals - unit(out_positions), axis=1).max() < tolerance


def naive_smooth(positions, faces):
    """Per vertex, the normalized mean of its faces' unit normals: the seed's step 1, by loop."""
    normals = face_unit_normals(positions, faces)
    return {tuple(positions[v]): unit(normals[(faces == v).any(axis=1)].mean(axis=0))
            for v in range(len(positions))}


@pytest.mark.parametrize("name", ["icosphere", "sphere", "torus"])
def test_smooth_is_the_unweighted_mean_of_face_normals(name):
    positions, faces = primitive(name, {})
    expected = naive_smooth(positions, faces)
    out_positions, _, normals = vertex_normals(positions, faces, "smooth", 60)
    assert len(out_positions) == len(expected)
    for p, n in zip(out_positions, normals):
        np.testing.assert_allclose(n, expected[tuple(p)], atol=1e-12)


def test_cube_stays_faceted_at_the_default_crease():
    positions, faces = primitive("cube", {})
    out_positions, out_faces, normals = vertex_normals(positions, faces, "smooth", 60)
    assert len(out_positions) == 24  # 8 corners x 3 faces
    np.testing.assert_allclose(normals[out_faces], np.repeat(face_unit_normals(positions, faces)[:, None], 3, 1))


def test_cube_crease_180_gives_diagonal_corner_normals():
    positions, faces = primitive("cube", {})
    out_positions, _, normals = vertex_normals(positions, faces, "smooth", 180)
    assert len(out_positions) == 8
    np.testing.assert_allclose(normals, np.sign(out_positions) / np.sqrt(3), atol=1e-12)


def test_crease_angle_is_inclusive():
    positions, faces = primitive("cube", {})
    assert len(vertex_normals(positions, faces, "smooth", 90)[0]) == 8     # 90 is not more than 90
    assert len(vertex_normals(positions, faces, "smooth", 89.9)[0]) == 24


def test_cylinder_splits_at_the_rims_only():
    positions, faces = primitive("cylinder", {"segments": 16})
    out_positions, out_faces, normals = vertex_normals(positions, faces, "smooth", 60)
    assert len(out_positions) == 2 * 2 * 16 + 2  # rim vertices twice: side and cap
    side = np.abs(normals[:, 1]) < 1e-12
    np.testing.assert_allclose(normals[side], unit(out_positions[side] * [1, 0, 1]), atol=1e-12)
    np.testing.assert_allclose(np.abs(normals[~side][:, 1]), 1.0)


def test_uv_sphere_and_torus_smooth_normals_are_not_tilted():
    # checkerboard diagonals: no tilt towards a neighbour, except next to the poles, where a
    # fan of one triangle per side meets quads of one or two
    positions, faces = primitive("sphere", {})
    out_positions, _, normals = vertex_normals(positions, faces, "smooth", 60)
    error = np.linalg.norm(normals - unit(out_positions), axis=1)
    near_pole = np.abs(out_positions[:, 1]) > np.cos(np.pi / 16) - 1e-9  # the poles and rings 1
    assert error[~near_pole].max() < 1e-4 and error[near_pole].max() < 0.05
    positions, faces = primitive("torus", {})
    out_positions, _, normals = vertex_normals(positions, faces, "smooth", 60)
    tube_centre = unit(out_positions * [1, 0, 1]) * 1.0
    assert np.linalg.norm(normals - unit(out_positions - tube_centre), axis=1).max() < 1e-4


def test_flat_plane_at_crease_zero_stays_smooth():
    positions, faces = primitive("plane", {"divisions": 5})
    out_positions, _, normals = vertex_normals(positions, faces, "smooth", 0)
    assert len(out_positions) == len(positions)
    np.testing.assert_allclose(normals, [[0, 1, 0]] * len(normals))


def test_smooth_merges_identical_positions():
    sphere = ico(2)
    soup = sphere.vertices[sphere.faces].reshape(-1, 3)  # what an STL holds
    soup_faces = np.arange(len(soup)).reshape(-1, 3)
    out_positions, _, normals = vertex_normals(soup, soup_faces, "smooth", 60)
    assert len(out_positions) == len(sphere.vertices)
    expected = naive_smooth(sphere.vertices, sphere.faces)
    for p, n in zip(out_positions, normals):
        np.testing.assert_allclose(n, expected[tuple(p)], atol=1e-12)


def test_negative_zero_is_the_same_position():
    positions = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0], [-0.0, 0, 0], [0, 0, 1]])
    faces = np.array([[0, 1, 2], [3, 4, 1]])
    assert len(vertex_normals(positions, faces, "smooth", 180)[0]) == 4


@pytest.mark.parametrize("mode, crease", [("smooth", 0), ("smooth", 30), ("smooth", 60),
                                          ("smooth", 180), ("faceted", 60)])
@pytest.mark.parametrize("name", ["cube", "cylinder", "torus", "sphere"])
def test_splitting_keeps_positions_and_faces(name, mode, crease):
    positions, faces = primitive(name, {"segments": 7} if name != "cube" else {})
    out_positions, out_faces, normals = vertex_normals(positions, faces, mode, crease)
    assert out_faces.shape == faces.shape and out_faces.dtype == np.int32
    assert np.array_equal(out_positions[out_faces], positions[faces])  # the same triangles, in order
    assert set(map(tuple, out_positions)) <= set(map(tuple, positions))
    assert_unit(normals)


def test_cancelling_faces_give_finite_unit_normals():
    positions = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0]])
    faces = np.array([[0, 1, 2], [0, 2, 1]])  # coincident, opposite windings
    for crease in (60, 180):
        out_positions, out_faces, normals = vertex_normals(positions, faces, "smooth", crease)
        assert_unit(normals)
    # at 180 the sum cancels: every vertex takes its first face's normal
    np.testing.assert_allclose(normals, [[0, 0, 1]] * len(normals))


def test_zero_area_faces_contribute_nothing():
    positions = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0], [2, 0, 0], [5, 5, 5]])
    faces = np.array([[0, 1, 2], [0, 1, 3], [4, 4, 4], [1, 0, 2]])  # a sliver, a point, a twin
    for mode in ("smooth", "faceted"):
        out_positions, out_faces, normals = vertex_normals(positions, faces, mode, 180)
        assert_unit(normals)
        assert np.array_equal(out_positions[out_faces], positions[faces])
    _, out_faces, normals = vertex_normals(positions, faces[:2], "smooth", 60)
    np.testing.assert_allclose(normals[out_faces[0]], [[0, 0, 1]] * 3)


def test_huge_and_tiny_coordinates_stay_finite():
    triangle = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0]])
    for scale in (1e-300, 1e300):
        _, _, normals = vertex_normals(triangle * scale, np.array([[0, 1, 2]]), "smooth", 60)
        np.testing.assert_allclose(normals, [[0, 0, 1]] * 3)


def test_non_manifold_edge_joins_all_its_smooth_faces():
    # three faces on edge (0, 1): two coplanar ones joined through it, one at 90 degrees apart
    positions = np.array([[0.0, 0, 0], [1, 0, 0], [0.5, 1, 0], [0.5, -1, 0], [0.5, 0, 1]])
    faces = np.array([[0, 1, 2], [0, 4, 1], [1, 0, 3]])
    out_positions, out_faces, normals = vertex_normals(positions, faces, "smooth", 60)
    assert out_faces[0, 0] == out_faces[2, 1] and out_faces[0, 1] == out_faces[2, 0]
    assert out_faces[1, 0] != out_faces[0, 0]
    assert_unit(normals)


# --- normals: file -------------------------------------------------------------------------

def test_file_normals_are_normalized_and_zero_ones_replaced():
    positions = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0]])
    faces = np.array([[0, 1, 2]])
    given_normals = np.array([[0, 0, 3.0], [0, 0, 0], [0, 0, 0.5]])
    out_positions, out_faces, normals = vertex_normals(positions, faces, "file", 60, file_normals=given_normals)
    assert np.array_equal(out_positions, positions) and np.array_equal(out_faces, faces)
    np.testing.assert_allclose(normals, [[0, 0, 1]] * 3)


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_non_finite_file_normals_are_an_error(bad):
    positions = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0]])
    given_normals = np.array([[0, 0, 1.0], [0, 0, 1.0], [bad, 0, 0]])
    with pytest.raises(MeshError, match="non-finite vertex normals") as info:
        vertex_normals(positions, np.array([[0, 1, 2]]), "file", 60, file_normals=given_normals,
                       file="n.obj", key_path="objects[0].mesh")
    assert "n.obj" in str(info.value)


def test_file_mode_without_normals_is_an_error():
    positions, faces = primitive("cube", {})
    with pytest.raises(MeshError, match="no vertex normals") as info:
        vertex_normals(positions, faces, "file", 60, file="cube.stl", key_path="objects[0].mesh")
    assert "cube.stl" in str(info.value)


def test_unknown_mode_is_refused():
    with pytest.raises(ValueError, match="shiny"):
        vertex_normals(*primitive("cube", {}), "shiny", 60)


# --- property: any mesh ----------------------------------------------------------------------

@st.composite
def random_meshes(draw):
    count = draw(st.integers(1, 12))
    coordinate = st.one_of(st.sampled_from([0.0, -0.0, 1.0, -1.0, 0.5]),
                           st.floats(-1e6, 1e6, allow_nan=False, allow_infinity=False))
    positions = draw(hnp.arrays(np.float64, (count, 3), elements=coordinate))
    faces = draw(hnp.arrays(np.int64, (draw(st.integers(1, 20)), 3), elements=st.integers(0, count - 1)))
    return positions, faces


@pytest.mark.slow
@settings(max_examples=300, deadline=None)
@given(random_meshes(), st.sampled_from(["smooth", "faceted"]), st.floats(0, 180))
def test_normals_of_any_mesh_are_finite_units(mesh, mode, crease):
    positions, faces = mesh
    out_positions, out_faces, normals = vertex_normals(positions, faces, mode, crease)
    assert out_faces.shape == faces.shape
    assert np.array_equal(out_positions[out_faces], positions[faces] + 0.0)
    assert_unit(normals)


# --- objects -------------------------------------------------------------------------------

def test_object_mesh_of_a_primitive():
    obj = SceneObject(index=0, name="ball", key_path="objects[0]", primitive="icosphere",
                      params={"subdivisions": 2, "radius": 2.0})
    positions, faces, normals = object_mesh(obj)
    assert positions.dtype == np.float64 and faces.dtype == np.int32 and normals.dtype == np.float32
    assert len(positions) == 162 and faces.shape == (320, 3)
    np.testing.assert_allclose(np.linalg.norm(positions, axis=1), 2.0)
    assert_unit(normals)


def test_object_mesh_of_a_file(tmp_path):
    path = tmp_path / "n.obj"
    path.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nvn 0 0 2\nvn 0 0 2\nvn 1 0 0\nf 1//1 2//2 3//3\n")
    obj = SceneObject(index=1, name="tri", key_path="objects[1]", mesh=path, normals="file")
    positions, faces, normals = object_mesh(obj)
    np.testing.assert_allclose(normals, [[0, 0, 1], [0, 0, 1], [1, 0, 0]])
    faceted = object_mesh(SceneObject(index=1, name="tri", key_path="objects[1]", mesh=path, normals="faceted"))
    np.testing.assert_allclose(faceted[2], [[0, 0, 1]] * 3)


def test_object_mesh_names_the_file_and_key_path(tmp_path):
    obj = SceneObject(index=3, name="gone", key_path="objects[3]", mesh=tmp_path / "gone.ply")
    with pytest.raises(MeshError) as info:
        object_mesh(obj)
    assert "gone.ply" in str(info.value) and "objects[3].mesh" in str(info.value)


def test_file_normals_on_a_primitive_are_an_error():
    obj = SceneObject(index=2, name="box", key_path="objects[2]", primitive="cube", normals="file")
    with pytest.raises(MeshError) as info:
        object_mesh(obj)
    assert info.value.file == "<primitive cube>" and info.value.key_path == "objects[2].normals"
