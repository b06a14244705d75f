"""Built-in shapes: counts, surfaces, outward winding, closedness, and the icosphere cache."""
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from renderer import primitives
from renderer.primitives import primitive
from renderer.scene import PRIMITIVE_PARAMS

REPO = Path(__file__).resolve().parents[1]
CLOSED = ("sphere", "icosphere", "cube", "cylinder", "torus")


@pytest.fixture(autouse=True)
def private_cache(tmp_path, monkeypatch):
    """Every test gets its own icosphere cache, so none reads or fills the user's."""
    folder = tmp_path / "cache"
    monkeypatch.setenv("SHADELINE_CACHE_DIR", str(folder))
    return folder


def face_normals(positions, faces):
    corners = positions[faces]
    return np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])


def signed_volume(positions, faces):
    corners = positions[faces]
    return np.einsum("ij,ij->i", corners[:, 0], np.cross(corners[:, 1], corners[:, 2])).sum() / 6.0


def edge_use_counts(faces):
    """How many faces use each undirected edge, and whether each directed edge occurs once."""
    directed = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    _, directed_counts = np.unique(directed, axis=0, return_counts=True)
    _, undirected_counts = np.unique(np.sort(directed, axis=1), axis=0, return_counts=True)
    return undirected_counts, directed_counts


# --- counts --------------------------------------------------------------------------------

@pytest.mark.parametrize("name, params, vertices, faces", [
    ("sphere", {}, 2 + 32 * 15, 2 * 32 * 15),
    ("sphere", {"segments": 5, "rings": 3}, 2 + 5 * 2, 2 * 5 * 2),
    ("sphere", {"segments": 3, "rings": 2}, 2 + 3, 2 * 3),
    ("icosphere", {}, 642, 1280),
    ("icosphere", {"subdivisions": 0}, 12, 20),
    ("cube", {}, 8, 12),
    ("plane", {}, 4, 2),
    ("plane", {"divisions": 7}, 64, 98),
    ("cylinder", {}, 2 * 32 + 2, 4 * 32),
    ("cylinder", {"segments": 3}, 8, 12),
    ("torus", {}, 48 * 24, 2 * 48 * 24),
    ("torus", {"segments": 3, "rings": 3}, 9, 18),
])
def test_counts(name, params, vertices, faces):
    positions, triangles = primitive(name, params)
    assert positions.shape == (vertices, 3) and positions.dtype == np.float64
    assert triangles.shape == (faces, 3) and triangles.dtype == np.int32
    assert triangles.min() == 0 and triangles.max() == vertices - 1  # every vertex used


@pytest.mark.parametrize("name", sorted(PRIMITIVE_PARAMS))
def test_defaults_are_the_scene_formats(name):
    explicit = primitive(name, dict(PRIMITIVE_PARAMS[name]))
    implicit = primitive(name, {})
    assert all(np.array_equal(a, b) for a, b in zip(explicit, implicit))


@pytest.mark.parametrize("name", sorted(PRIMITIVE_PARAMS))
def test_no_duplicate_vertices_and_no_degenerate_faces(name):
    positions, faces = primitive(name, {})
    assert len(np.unique(positions, axis=0)) == len(positions)
    assert (np.linalg.norm(face_normals(positions, faces), axis=1) > 1e-9).all()


# --- surfaces ------------------------------------------------------------------------------

@pytest.mark.parametrize("name, params", [("sphere", {"radius": 2.5}), ("icosphere", {"radius": 0.3})])
def test_sphere_vertices_lie_on_the_sphere(name, params):
    positions, _ = primitive(name, params)
    np.testing.assert_allclose(np.linalg.norm(positions, axis=1), params["radius"], rtol=1e-12)


def test_uv_sphere_has_single_vertex_poles_on_y():
    positions, faces = primitive("sphere", {"radius": 2.0, "segments": 7, "rings": 5})
    for pole in ([0.0, 2.0, 0.0], [0.0, -2.0, 0.0]):
        at_pole = np.flatnonzero(np.all(np.isclose(positions, pole), axis=1))
        assert len(at_pole) == 1
        assert (faces == at_pole[0]).any(axis=1).sum() == 7  # a fan of `segments` triangles
    # 4 circles of latitude, 7 vertices each, at the polar angles k * 180 / 5
    heights = np.unique(np.round(positions[:, 1], 9))
    np.testing.assert_allclose(np.sort(heights), np.sort(2.0 * np.cos(np.arange(6) * np.pi / 5)), atol=1e-9)


def test_cube_corners_and_faces_are_axis_aligned():
    positions, faces = primitive("cube", {"size": 3.0})
    assert set(map(tuple, positions)) == {(x, y, z) for x in (-1.5, 1.5) for y in (-1.5, 1.5) for z in (-1.5, 1.5)}
    normals = face_normals(positions, faces)
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    axes = {tuple(n) for n in np.round(normals, 12) + 0.0}
    assert axes == {(1, 0, 0), (-1, 0, 0), (0, 1, 0), (0, -1, 0), (0, 0, 1), (0, 0, -1)}


def test_plane_is_a_regular_grid_facing_up():
    size, divisions = 3.0, 4
    positions, faces = primitive("plane", {"size": size, "divisions": divisions})
    assert (positions[:, 1] == 0).all()
    steps = np.linspace(-size / 2, size / 2, divisions + 1)
    grid = {(x, z) for x in steps for z in steps}
    assert set(zip(positions[:, 0], positions[:, 2])) == grid
    normals = face_normals(positions, faces)
    assert (normals[:, 1] > 0).all() and np.allclose(normals[:, [0, 2]], 0)
    np.testing.assert_allclose(np.abs(normals[:, 1]).sum() / 2, size * size)  # covers the square once
    undirected, directed = edge_use_counts(faces)
    assert (directed == 1).all() and set(undirected) == {1, 2}  # consistent, open only at the rim


def test_cylinder_vertices_on_side_and_caps():
    radius, height = 0.7, 3.0
    positions, faces = primitive("cylinder", {"radius": radius, "height": height, "segments": 9})
    ring = np.hypot(positions[:, 0], positions[:, 2])
    on_rim = np.isclose(ring, radius)
    on_axis = np.isclose(ring, 0)
    assert (on_rim | on_axis).all() and on_axis.sum() == 2
    np.testing.assert_allclose(np.abs(positions[:, 1]), height / 2)
    assert np.isclose(positions[:, 1].min(), -height / 2) and np.isclose(positions[:, 1].max(), height / 2)


def test_torus_vertices_lie_on_the_tube():
    major, minor = 2.0, 0.5
    positions, _ = primitive("torus", {"major_radius": major, "minor_radius": minor, "segments": 11, "rings": 7})
    ring = np.hypot(positions[:, 0], positions[:, 2])
    np.testing.assert_allclose(np.hypot(ring - major, positions[:, 1]), minor, rtol=1e-12)


# --- winding and closedness ----------------------------------------------------------------

def outward_reference(name, positions, faces):
    """A point of the shape's "inside" for each face: the centre, the axis, or the tube circle."""
    centroids = positions[faces].mean(axis=1)
    if name == "torus":
        major = PRIMITIVE_PARAMS["torus"]["major_radius"]
        around = centroids * [1.0, 0.0, 1.0]
        return around * (major / np.linalg.norm(around, axis=1, keepdims=True))
    if name == "cylinder":
        normals = face_normals(positions, faces)
        cap = np.abs(normals[:, 1]) > 1e-9
        return np.where(cap[:, None], centroids * [1.0, 0.0, 1.0], centroids * [0.0, 1.0, 0.0])
    return np.zeros_like(centroids)


@pytest.mark.parametrize("name", CLOSED)
def test_closed_shapes_wind_outwards(name):
    positions, faces = primitive(name, {})
    assert signed_volume(positions, faces) > 0
    centroids = positions[faces].mean(axis=1)
    outward = centroids - outward_reference(name, positions, faces)
    assert (np.einsum("ij,ij->i", face_normals(positions, faces), outward) > 0).all()


@pytest.mark.parametrize("name, volume", [
    ("cube", 8.0), ("sphere", 4 / 3 * np.pi), ("icosphere", 4 / 3 * np.pi),
    ("cylinder", 2 * np.pi), ("torus", 2 * np.pi ** 2 * 0.25 ** 2)])
def test_closed_shape_volumes(name, volume):
    assert signed_volume(*primitive(name, {})) == pytest.approx(volume, rel=0.03)


@pytest.mark.parametrize("name", CLOSED)
def test_closed_shapes_are_watertight(name):
    import trimesh
    positions, faces = primitive(name, {})
    undirected, directed = edge_use_counts(faces)
    assert (undirected == 2).all() and (directed == 1).all()
    mesh = trimesh.Trimesh(positions, faces, process=False)
    assert mesh.is_watertight and mesh.is_winding_consistent


def test_parameters_scale_the_shapes():
    positions, _ = primitive("cube", {"size": 5.0})
    assert np.ptp(positions, axis=0).tolist() == [5.0, 5.0, 5.0]
    positions, _ = primitive("cylinder", {"radius": 2.0, "height": 0.5})
    np.testing.assert_allclose(np.ptp(positions, axis=0), [4.0, 0.5, 4.0], atol=1e-9)
    positions, _ = primitive("torus", {"major_radius": 3.0, "minor_radius": 1.0})
    np.testing.assert_allclose(np.ptp(positions, axis=0), [8.0, 2.0, 8.0], atol=1e-2)


# --- bad parameters ------------------------------------------------------------------------

@pytest.mark.parametrize("name, params", [
    ("sphere", {"segments": 2}), ("sphere", {"rings": 1}), ("sphere", {"radius": 0.0}),
    ("sphere", {"segments": 4.5}), ("icosphere", {"subdivisions": -1}),
    ("plane", {"divisions": 0}), ("cube", {"size": float("nan")}), ("torus", {"minor_radius": -1.0}),
    ("cube", {"radius": 1.0}),
])
def test_bad_parameters_are_refused(name, params):
    with pytest.raises(ValueError, match=name):
        primitive(name, params)


def test_unknown_primitive_is_refused():
    with pytest.raises(ValueError, match="teapot"):
        primitive("teapot", {})


# --- icosphere: trimesh's, made without trimesh, cached ---------------------------------------

@pytest.mark.parametrize("subdivisions", [0, 1, 2, 3, 4, 5, 6, 7])
def test_icosphere_is_trimeshs_exactly(subdivisions):
    import trimesh
    expected = trimesh.creation.icosphere(subdivisions=subdivisions, radius=1.0)
    for _ in range(2):  # made, then read back from the cache
        positions, faces = primitive("icosphere", {"subdivisions": subdivisions})
        assert np.array_equal(positions, expected.vertices)
        assert np.array_equal(faces, expected.faces)


def test_icosphere_radius_scales_trimeshs_unit_sphere():
    import trimesh
    expected = trimesh.creation.icosphere(subdivisions=2, radius=2.5)
    positions, faces = primitive("icosphere", {"subdivisions": 2, "radius": 2.5})
    np.testing.assert_allclose(positions, expected.vertices, rtol=1e-14, atol=1e-14)
    assert np.array_equal(faces, expected.faces)


def test_cache_dir_follows_the_environment(monkeypatch, tmp_path):
    monkeypatch.setenv("SHADELINE_CACHE_DIR", str(tmp_path / "a"))
    assert primitives.cache_dir() == tmp_path / "a"
    monkeypatch.delenv("SHADELINE_CACHE_DIR")
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert primitives.cache_dir() == tmp_path / "xdg" / "shadeline"
    monkeypatch.delenv("XDG_CACHE_HOME")
    monkeypatch.setenv("HOME", str(tmp_path / "home"))
    assert primitives.cache_dir() == tmp_path / "home" / ".cache" / "shadeline"


def test_cache_file_is_keyed_by_subdivisions(private_cache):
    primitive("icosphere", {"subdivisions": 2})
    files = sorted(p.name for p in (private_cache / "primitives").iterdir())
    assert files == ["icosphere-2.npz"]
    primitive("icosphere", {"subdivisions": 1})
    assert len(list((private_cache / "primitives").iterdir())) == 2  # no temporary files left


def run_python(code, cache):
    env = {**os.environ, "SHADELINE_CACHE_DIR": str(cache)}
    result = subprocess.run([sys.executable, "-c", code], cwd=REPO, env=env,
                            capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr
    return result.stdout.strip()


def test_an_icosphere_never_imports_trimesh(private_cache):
    code = ("import sys; from renderer.primitives import primitive, icosphere_cache_path; "
            "cached = icosphere_cache_path(3).exists(); "
            "p, f = primitive('icosphere', {'subdivisions': 3}); "
            "print(cached, len(f), 'trimesh' in sys.modules)")
    assert run_python(code, private_cache) == "False 1280 False"  # first: made and cached
    assert run_python(code, private_cache) == "True 1280 False"   # then: from the cache


@pytest.mark.parametrize("damage", [b"", b"not a zip file at all", None])
def test_a_corrupt_cache_is_regenerated(private_cache, damage):
    import trimesh
    primitive("icosphere", {"subdivisions": 2})
    path = primitives.icosphere_cache_path(2)
    if damage is None:  # a sound .npz holding the wrong arrays
        np.savez(path, positions=np.zeros((3, 3)), faces=np.zeros((1, 3), dtype=np.int32))
    else:
        path.write_bytes(damage)
    positions, faces = primitive("icosphere", {"subdivisions": 2})
    expected = trimesh.creation.icosphere(subdivisions=2)
    assert np.array_equal(positions, expected.vertices) and np.array_equal(faces, expected.faces)
    assert primitives._read_icosphere(path, 2) is not None  # rewritten, sound again


def test_an_unwritable_cache_folder_is_skipped(monkeypatch, tmp_path):
    import trimesh
    blocker = tmp_path / "a-file"
    blocker.write_text("the cache folder cannot be made below a file, even by root")
    monkeypatch.setenv("SHADELINE_CACHE_DIR", str(blocker / "cache"))
    positions, faces = primitive("icosphere", {"subdivisions": 1})
    expected = trimesh.creation.icosphere(subdivisions=1)
    assert np.array_equal(positions, expected.vertices) and np.array_equal(faces, expected.faces)
    assert list(tmp_path.iterdir()) == [blocker]
