"""The normal kernels of renderer/mesh.py against their twin, tests/reference/naive_normals.py (the
vectorized numpy they replaced): the same vertices in the same order, the same faces and the
same normals, bit for bit, for every mode, on random meshes and on every primitive."""
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st
from hypothesis.extra import numpy as hnp

from renderer import mesh
from renderer.primitives import primitive
from renderer.scene import SceneObject
from tests.reference import naive_normals

REPO = Path(__file__).resolve().parent.parent


@pytest.fixture(autouse=True)
def private_cache(tmp_path, monkeypatch):
    monkeypatch.setenv("SHADELINE_CACHE_DIR", str(tmp_path / "cache"))


def assert_identical(got, expected):
    """Same arrays: dtype, shape and every bit (NaN payloads and the sign of zero included)."""
    assert len(got) == len(expected)
    for k, (g, e) in enumerate(zip(got, expected)):
        g, e = np.asarray(g), np.asarray(e)
        assert g.dtype == e.dtype and g.shape == e.shape, (k, g.dtype, e.dtype, g.shape, e.shape)
        differ = g.reshape(-1).view(np.uint8) != e.reshape(-1).view(np.uint8)
        assert not differ.any(), (k, np.flatnonzero(differ)[:10])


def both(positions, faces, mode, crease, file_normals=None):
    """(kernels' result, twin's result), or the exception type each raised."""
    results = []
    for module in (mesh, naive_normals):
        try:
            with np.errstate(all="ignore"):
                results.append(module.vertex_normals(positions, faces, mode, crease, file_normals=file_normals))
        except Exception as exc:  # noqa: BLE001 - compared below
            results.append(type(exc))
    return results


def assert_same_as_twin(positions, faces, mode, crease, file_normals=None):
    got, expected = both(positions, faces, mode, crease, file_normals)
    if isinstance(expected, type):
        assert got is expected or (issubclass(expected, IndexError) and got is IndexError), (got, expected)
        return
    assert not isinstance(got, type), got
    assert_identical(got, expected)


# --- random meshes -----------------------------------------------------------------------

#: coordinates that collide often (duplicate positions, -0.0 against 0.0, collinear and
#: coplanar faces), any float, and the tiny and the huge
COORDINATES = st.one_of(
    st.sampled_from([0.0, -0.0, 1.0, -1.0, 0.5, 2.0]),
    st.floats(-1e6, 1e6, allow_nan=False, allow_infinity=False),
    st.sampled_from([1e-300, -1e300, 1e300]),
)
CREASES = st.one_of(st.sampled_from([0.0, 30.0, 45.0, 60.0, 89.99999, 90.0, 90.00001, 120.0, 179.9, 180.0, 200.0]),
                    st.floats(0, 180))


@st.composite
def random_meshes(draw, finite=False):
    """Positions (some rows copies of others, with -0.0 for 0.0) and faces with repeated,
    negative, shared and reversed indices: degenerate faces, non-manifold edges, any winding."""
    count = draw(st.integers(1, 12))
    positions = draw(hnp.arrays(np.float64, (count, 3), elements=COORDINATES, fill=st.nothing()))
    copies = draw(st.lists(st.tuples(st.integers(0, count - 1), st.integers(0, count - 1)), max_size=4))
    for target, source in copies:
        positions[target] = np.where(positions[source] == 0, draw(st.sampled_from([0.0, -0.0])), positions[source])
    if not finite and draw(st.integers(0, 4)) == 0:  # now and then an infinity or a NaN
        where = draw(st.tuples(st.integers(0, count - 1), st.integers(0, 2)))
        positions[where] = draw(st.sampled_from([np.inf, -np.inf, np.nan]))
        if draw(st.booleans()):
            positions[draw(st.integers(0, count - 1))] = positions[where[0]]  # equal, yet not merged if NaN
    index = st.integers(-count, count - 1) if draw(st.booleans()) else st.integers(0, count - 1)
    faces = draw(hnp.arrays(np.int64, (draw(st.integers(0, 40)), 3), elements=index, fill=st.nothing()))
    dtype = draw(st.sampled_from([np.int32, np.int64]))
    return positions, faces.astype(dtype)


@st.composite
def lattice_meshes(draw):
    """Triangles of distinct corners on a 3 x 3 x 3 lattice (-0.0 for some zeros): mostly
    nonzero area, coplanar, at right angles or 45, 60, ... degrees, sharing edges by the
    dozen, wound either way; and the same positions repeated."""
    lattice = np.array([[x, y, z] for x in (-1.0, 0.0, 1.0) for y in (-1.0, 0.0, 1.0) for z in (-1.0, 0.0, 1.0)])
    rows = draw(st.lists(st.integers(0, 26), min_size=3, max_size=20))
    positions = lattice[rows]
    positions[draw(hnp.arrays(np.bool_, positions.shape, fill=st.nothing())) & (positions == 0)] = -0.0
    corners = st.lists(st.integers(0, len(rows) - 1), min_size=3, max_size=3, unique=True)
    faces = np.array(draw(st.lists(corners, min_size=1, max_size=60)))
    return positions, faces


@pytest.mark.slow
@settings(max_examples=400, deadline=None)
@given(random_meshes(), CREASES)
def test_smooth_of_any_mesh_is_the_twins(mesh_arrays, crease):
    assert_same_as_twin(*mesh_arrays, "smooth", crease)


@pytest.mark.slow
@settings(max_examples=300, deadline=None)
@given(lattice_meshes(), CREASES)
def test_smooth_of_lattice_meshes_is_the_twins(mesh_arrays, crease):
    assert_same_as_twin(*mesh_arrays, "smooth", crease)


@settings(max_examples=150, deadline=None)
@given(random_meshes(), CREASES)
def test_faceted_of_any_mesh_is_the_twins(mesh_arrays, crease):
    assert_same_as_twin(*mesh_arrays, "faceted", crease)


@settings(max_examples=150, deadline=None)
@given(random_meshes(finite=True), st.data())
def test_file_normals_of_any_mesh_are_the_twins(mesh_arrays, data):
    positions, faces = mesh_arrays
    file_normals = data.draw(hnp.arrays(np.float64, positions.shape,
                                        elements=st.sampled_from([0.0, -0.0, 1.0, -2.0, 1e-300, 3.5])))
    assert_same_as_twin(positions, faces, "file", 60.0, file_normals)


@st.composite
def hinges(draw):
    """Two triangles on the edge (0,0,0)-(1,0,0), folded by any angle, wound either way, with
    the crease at, just below or just above the angle between their normals."""
    fold = draw(st.floats(0, 180))
    radians = np.radians(fold)
    tip = [0.5, np.cos(radians), np.sin(radians)]
    positions = np.array([[0.0, 0, 0], [1, 0, 0], [0.5, -1, 0], tip])
    second = [1, 0, 3] if draw(st.booleans()) else [0, 1, 3]
    crease = draw(st.sampled_from([fold, 180.0 - fold])) + draw(st.sampled_from([0.0, -1e-9, 1e-9, -1e-6, 1e-6]))
    return positions, np.array([[0, 1, 2], second]), crease


@settings(max_examples=200, deadline=None)
@given(hinges())
def test_creases_at_the_fold_angle_are_the_twins(hinge):
    positions, faces, crease = hinge
    assert_same_as_twin(positions, faces, "smooth", crease)


# --- every primitive, and the same as triangle soup ------------------------------------------

PRIMITIVES = [
    ("cube", {}), ("cube", {"size": 3.0}),
    ("sphere", {}), ("sphere", {"segments": 3, "rings": 2}), ("sphere", {"segments": 40, "rings": 17}),
    ("icosphere", {"subdivisions": 0}), ("icosphere", {"subdivisions": 1}), ("icosphere", {"subdivisions": 3}),
    ("icosphere", {}), ("icosphere", {"subdivisions": 5, "radius": 0.01}),
    ("plane", {}), ("plane", {"divisions": 7}),
    ("cylinder", {}), ("cylinder", {"segments": 3}), ("cylinder", {"segments": 7}), ("cylinder", {"segments": 64}),
    ("torus", {}), ("torus", {"segments": 5, "rings": 3}),
]


@pytest.mark.parametrize("name, params", PRIMITIVES)
def test_every_primitive_is_the_twins(name, params):
    positions, faces = primitive(name, params)
    for crease in (0.0, 30.0, 60.0, 90.0, 179.0, 180.0):
        assert_same_as_twin(positions, faces, "smooth", crease)
    assert_same_as_twin(positions, faces, "faceted", 60.0)
    assert_same_as_twin(positions, faces, "file", 60.0, file_normals=positions * [1.0, 0.0, 1.0])


@pytest.mark.parametrize("name, params", [("icosphere", {"subdivisions": 2}), ("cylinder", {"segments": 40}),
                                          ("torus", {}), ("cube", {})])
def test_primitive_soup_shuffled_and_rewound_is_the_twins(name, params):
    # what an STL holds: three vertices per face, in shuffled order, some faces wound the other way
    positions, faces = primitive(name, params)
    rng = np.random.default_rng(len(faces))
    faces = faces[rng.permutation(len(faces))]
    flip = rng.random(len(faces)) < 0.3
    faces[flip] = faces[flip][:, ::-1]
    soup = positions[faces].reshape(-1, 3)
    soup_faces = rng.permutation(len(soup))
    soup[soup_faces] = soup.copy()
    soup_faces = soup_faces.reshape(-1, 3)
    for crease in (0.0, 60.0, 180.0):
        assert_same_as_twin(soup, soup_faces, "smooth", crease)


def test_a_fan_of_many_faces_non_manifold_and_degenerate_is_the_twins():
    # one vertex in 3 x 50 faces: past the kernel's pairwise test, through its chains; every
    # rim edge shared by three faces (two the same way), some faces of zero area
    count = 50
    angles = np.arange(count) * 2 * np.pi / count
    rim = np.stack([np.cos(angles), np.sin(angles), 0.2 * np.sin(3 * angles)], axis=1)
    positions = np.concatenate([[[0.0, 0.0, 0.0]], rim, rim[:5]])  # five rim vertices twice
    centre, ring, ring1 = 0, 1 + np.arange(count), 1 + (np.arange(count) + 1) % count
    faces = np.concatenate([np.stack([np.full(count, centre), ring, ring1], axis=1),
                            np.stack([np.full(count, centre), ring1, ring], axis=1),
                            np.stack([np.full(count, centre), ring, ring1], axis=1)[::-1],
                            [[centre, 1, 1], [centre, count + 1, 1], [2, 2, 2]]])
    assert (faces == centre).sum() > 2 * mesh._LOCAL_DEGREE
    for crease in (0.0, 10.0, 45.0, 90.0, 180.0):
        assert_same_as_twin(positions, faces, "smooth", crease)


def test_a_large_icosphere_is_the_twins():
    positions, faces = primitive("icosphere", {"subdivisions": 6})
    for crease in (0.0, 60.0):
        assert_same_as_twin(positions, faces, "smooth", crease)
    assert_same_as_twin(positions, faces, "faceted", 60.0)


def test_object_mesh_is_the_twins_cast_to_float32():
    for name, params in PRIMITIVES[::3]:
        obj = SceneObject(index=0, name="o", key_path="objects[0]", primitive=name, params=params)
        positions, faces, normals = naive_normals.vertex_normals(*primitive(name, params), "smooth", 60.0)
        normals = normals.astype(np.float32)
        normals /= np.linalg.norm(normals, axis=1, keepdims=True)
        assert_identical(mesh.object_mesh(obj), (positions, faces, normals))


# --- the pieces -----------------------------------------------------------------------------

@settings(max_examples=200, deadline=None)
@given(random_meshes())
def test_face_normals_are_the_twins(mesh_arrays):
    positions, faces = mesh_arrays
    with np.errstate(all="ignore"):
        assert_identical(mesh.face_normals(positions, faces), naive_normals.face_normals(positions, faces))


def test_the_dot_product_is_einsums_to_the_bit():
    # the crease test compares the kernel's dot product with a limit: at einsum's value it must
    # join, one ulp above it not (a numpy that sums in another order fails here, not at random)
    rng = np.random.default_rng(5)
    normals = rng.standard_normal((2000, 3)) * 10.0 ** rng.integers(-3, 3, (2000, 1))
    dots = np.einsum("ij,ij->i", normals[0::2], normals[1::2])
    for k, dot in enumerate(dots):
        for limit, joined in ((dot, True), (np.nextafter(dot, np.inf), False)):
            parent = np.arange(2)
            mesh._join_if_smooth(parent, normals, float(limit), 0, 1, 2 * k, 2 * k + 1)
            assert (parent[1] == 0) == joined, (k, dot)


def test_out_of_range_faces_are_refused_as_by_numpy_indexing():
    positions = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0]])
    for bad in (3, -4):
        for mode in ("smooth", "faceted"):
            with pytest.raises(IndexError):
                mesh.vertex_normals(positions, np.array([[0, 1, bad]]), mode, 60.0)


def test_no_faces_and_no_positions():
    for positions in (np.zeros((0, 3)), np.ones((4, 3))):
        for mode in ("smooth", "faceted"):
            assert_same_as_twin(positions, np.zeros((0, 3), dtype=np.int64), mode, 60.0)


PLAIN_PYTHON_CHECK = """
import numpy as np
from renderer import mesh
from renderer.primitives import primitive
from tests.reference import naive_normals
from tests.test_normal_kernels import assert_identical
rng = np.random.default_rng(2)
cases = [primitive("cube", {}), primitive("icosphere", {"subdivisions": 1}), primitive("cylinder", {"segments": 40})]
cases += [(rng.integers(-1, 2, (9, 3)) * 0.5, rng.integers(0, 9, (30, 3))) for _ in range(20)]
for positions, faces in cases:
    for mode, crease in (("smooth", 0.0), ("smooth", 60.0), ("smooth", 180.0), ("faceted", 60.0)):
        assert_identical(mesh.vertex_normals(positions, faces, mode, crease),
                         naive_normals.vertex_normals(positions, faces, mode, crease))
print("same")
"""


def test_plain_python_execution_is_the_twins_too(tmp_path):
    # the kernels run as plain Python (NUMBA_DISABLE_JIT=1) give the same bits, warning-free
    # (the hash's products of 32-bit halves never overflow a numpy uint64)
    env = dict(os.environ, NUMBA_DISABLE_JIT="1", SHADELINE_CACHE_DIR=str(tmp_path))
    result = subprocess.run([sys.executable, "-W", "error", "-c", PLAIN_PYTHON_CHECK], cwd=REPO, env=env,
                            capture_output=True, text=True, timeout=600)
    assert result.returncode == 0 and result.stdout.strip() == "same", result.stderr[-3000:]


def test_a_small_mesh_on_a_new_machine_gets_the_same_normals_from_python(monkeypatch):
    # While a warm-up process compiles (a new machine) and the kernels are not cached, a mesh
    # of at most COLD_PYTHON_FACES faces runs the kernels' Python functions, calling each
    # other's (no kernel called from Python, which would compile it): the same bits.
    from renderer import warmup
    small, large = mesh.COLD_PYTHON_FACES, mesh.COLD_PYTHON_FACES + 1
    assert mesh._kernel(mesh._cluster_corners, small) is mesh._cluster_corners  # no warm-up
    monkeypatch.setattr(warmup, "_started", True)
    monkeypatch.setattr(warmup, "_cached", lambda module, name: False)
    twin = mesh._kernel(mesh._cluster_corners, small)
    assert twin.__code__ is mesh._cluster_corners.py_func.__code__
    assert not hasattr(twin, "py_func")
    assert not hasattr(twin.__globals__["_join_if_smooth"], "py_func")
    assert not hasattr(twin.__globals__["_root"], "py_func")
    assert mesh._kernel(mesh._cluster_corners, large) is mesh._cluster_corners
    rng = np.random.default_rng(5)
    cases = [primitive("icosphere", {"subdivisions": 2}), primitive("torus", {})]
    cases += [(rng.integers(-1, 2, (9, 3)) * 0.5, rng.integers(0, 9, (30, 3))) for _ in range(20)]
    for positions, faces in cases:
        for mode, crease in (("smooth", 0.0), ("smooth", 60.0), ("smooth", 180.0),
                             ("faceted", 60.0)):
            assert_same_as_twin(positions, faces, mode, crease)
    # Once the warm-up has them in the cache, the kernels.
    monkeypatch.setattr(warmup, "_cached", lambda module, name: True)
    assert mesh._kernel(mesh._cluster_corners, small) is mesh._cluster_corners
