"""Vertex normals: what an object looks like in object space, ready to pack.

- `load_mesh_file(path)` (mesh_file.py, which needs no kernels): any file trimesh loads,
  several meshes merged, every way it can be broken turned into a `MeshError` naming the file.
- `vertex_normals(positions, faces, mode, crease_angle_degrees)`: the render mesh, its vertices
  split wherever the normal must differ (faceted faces, creases).
- `object_mesh(obj)`: both for a `SceneObject`; with `tangents=True` also the anisotropic
  highlight's unit tangents, one per render-mesh vertex, built on its normals (so a crease
  that splits a normal splits the tangent too): `tangent_frame`.

Smooth normals are four serial kernels (a hash table merges equal positions, a counting sort
lists each vertex's corners, a small union-find per vertex joins them across smooth edges, the
clusters' normals are summed), bit-identical to the vectorized numpy they replaced
(tests/reference/naive_normals.py): 1.3M triangles in about a quarter of a second of CPU, not 2-3 s.
"""
import os
from typing import NamedTuple

import numpy as np

from .errors import MeshError
from .jit import inline_kernel, kernel
from .mesh_file import check_file_normals, check_uv, load_mesh_file, object_shape  # noqa: F401
from .scene import NORMAL_MODES

#: the normal of a vertex whose faces all have zero area (it shades nothing anyway)
FALLBACK_NORMAL = (0.0, 0.0, 1.0)
#: a face is "zero-area" when its cross product, edges scaled to a largest component of 1, is
#: at most this long: exactly degenerate, or collinear up to rounding
_DEGENERATE = 1e-12
#: slack on the crease test so coplanar faces share a normal despite rounding
_CREASE_SLACK = 1e-12
#: up to this many corners at a vertex, the corners across each edge are found by scanning
#: back; beyond, through a table by vertex (linear in the corners, whatever the degree)
_LOCAL_DEGREE = 16


#: at most this many faces, a mesh's normals come from the kernels' Python functions where a
#: warm-up process compiles on a new machine and the kernels are not in the cache yet: their
#: compile (about 1 s there) costs more than those functions take on a mesh this small (about a
#: tenth of a second for the 5,120 faces of scenes/default.toml's sphere), bit for bit the
#: same normals (tests/test_normal_kernels.py); the warm-up compiles them for the next run
COLD_PYTHON_FACES = 8192


def _kernel(kernel, face_count):
    """`kernel`, or its Python twin for a small mesh on a new machine (COLD_PYTHON_FACES)."""
    if face_count <= COLD_PYTHON_FACES and hasattr(kernel, "py_func"):
        from . import warmup
        if warmup.started() and not warmup._cached("mesh", kernel.py_func.__name__):
            return _python_twins()[kernel.py_func.__name__]
    return kernel


_twins = None


def _python_twins():
    """This module's kernels as their Python functions, calling each other's (not the
    kernels, which a call from Python would compile)."""
    global _twins
    if _twins is None:
        import types
        scope = dict(globals())
        _twins = {name: types.FunctionType(value.py_func.__code__, scope, name,
                                           value.py_func.__defaults__)
                  for name, value in scope.items() if hasattr(value, "py_func")}
        scope.update(_twins)
    return _twins


# ---------------------------------------------------------------------------------------------
# Normals

def vertex_normals(positions, faces, mode, crease_angle_degrees=60.0, file_normals=None,
                   file="<mesh>", key_path=None):
    """The render mesh: (positions' (V', 3) float64, faces' (F, 3) int32, normals' (V', 3)
    float64 unit), one output vertex per distinct (position, normal).

    - "faceted": three vertices of its own per face, carrying the face normal.
    - "smooth": vertices at identical positions merged; around each vertex the faces connected
      through shared edges whose normals differ by at most the crease angle form a cluster,
      and each cluster gets one vertex with the normalized unweighted mean of its faces' unit
      normals. Zero-area faces contribute nothing and join no cluster.
    - "file": `file_normals` normalized, positions and faces unchanged; MeshError naming
      `file` when there are none, or when one is NaN or infinite.

    A vertex whose normal would be zero (faces that cancel, or only zero-area faces) gets the
    normal of its first adjacent face with nonzero area, else FALLBACK_NORMAL: never NaN."""
    positions = np.asarray(positions, dtype=np.float64).reshape(-1, 3)
    faces = _integer_faces(faces)
    if mode == "faceted":
        return _faceted(positions, faces)
    if mode == "smooth":
        return _smooth(positions, faces, crease_angle_degrees)
    if mode == "file":
        check_file_normals(positions, file_normals, file, key_path)
        return _from_file(positions, faces, file_normals)
    raise ValueError(f"unknown normals mode {mode!r}; expected one of {NORMAL_MODES}")


def face_normals(positions, faces):
    """Unit normal (F, 3) of each face and whether it has nonzero area (F,) bool; zero-area
    faces get a zero normal. Edges are scaled first, so no coordinate overflows or underflows."""
    positions = np.ascontiguousarray(positions, dtype=np.float64).reshape(-1, 3)
    faces = _kernel_faces(_integer_faces(faces), len(positions))
    normals = np.empty((len(faces), 3), dtype=np.float64)
    valid = np.empty(len(faces), dtype=np.bool_)
    _kernel(_face_normals_kernel, len(faces))(positions, faces, normals, valid)
    return normals, valid


def _integer_faces(faces):
    """(F, 3) integer indices: int32 as given, anything else as int64."""
    faces = np.asarray(faces)
    return (faces if faces.dtype == np.int32 else faces.astype(np.int64)).reshape(-1, 3)


def _kernel_faces(faces, vertex_count):
    """`faces` as the kernels take them, contiguous int32; IndexError (as numpy's indexing would
    raise) for an index no vertex has. Negative ones count from the end, as in numpy: the
    kernels index the same way."""
    if vertex_count > np.iinfo(np.int32).max:
        raise ValueError(f"{vertex_count} vertices: more than 2^31 - 1")
    if faces.size and (faces.min() < -vertex_count or faces.max() >= vertex_count):
        bad = faces.max() if faces.max() >= vertex_count else faces.min()
        raise IndexError(f"face index {bad} is out of bounds for {vertex_count} vertices")
    return np.ascontiguousarray(faces, dtype=np.int32)


def _faceted(positions, faces):
    """Each face its own three vertices and its face normal."""
    normals, valid = face_normals(positions, faces)
    normals[~valid] = FALLBACK_NORMAL
    corner_positions = positions[faces].reshape(-1, 3)
    corner_faces = np.arange(3 * len(faces), dtype=np.int32).reshape(-1, 3)
    return corner_positions, corner_faces, np.repeat(normals, 3, axis=0)


def _from_file(positions, faces, file_normals):
    """The file's (finite) normals normalized; zero ones replaced by a face normal."""
    normals = np.array(file_normals, dtype=np.float64).reshape(-1, 3)
    length = np.linalg.norm(normals, axis=1)
    good = np.isfinite(length) & (length > 0)
    normals[good] /= length[good, None]
    if not good.all():
        normals[~good] = _first_face_normals(len(positions), faces, *face_normals(positions, faces))[~good]
    return positions, faces.astype(np.int32), normals


def _smooth(positions, faces, crease_angle_degrees):
    """Merge equal positions, cluster the corners around each vertex across smooth edges, and
    give each cluster the mean of its unit face normals. Corner i is corner i % 3 of face i // 3;
    the output vertices are the clusters in the order of their first corner. (The steps are
    functions of their own so that bench/bench_mesh.py can time each.)"""
    merged = _merged_corners(positions, faces)
    normals, valid = _merged_face_normals(merged)
    output_of_corner, root_corner = _corner_clusters(merged, normals, valid, crease_angle_degrees)
    return _cluster_vertices(merged, normals, valid, output_of_corner, root_corner)


class _Merged(NamedTuple):
    """Positions merged: what the later steps of _smooth need."""
    canonical: np.ndarray      # (V, 3) the positions, -0.0 made 0.0
    faces: np.ndarray          # (F, 3) int32 indices into `canonical`
    corner_vertex: np.ndarray  # (3F,) int32 each corner's distinct position, numbered by first corner
    corner_start: np.ndarray   # (V' + 1,) int32 where each distinct position's corners start, listed by position
    max_degree: int            # the most corners of one


def _merged_corners(positions, faces):
    """Merge vertices at identical positions and count the corners of each."""
    faces = _kernel_faces(faces, len(positions))
    canonical = positions + 0.0  # turns -0.0 into 0.0
    row_count = len(canonical)
    corner_vertex = np.empty(faces.size, dtype=np.int32)
    corner_start = np.zeros(row_count + 1, dtype=np.int32)
    table = np.full(1 << max(1, (2 * row_count - 1).bit_length()), -1, dtype=np.int32)  # a power of two >= 2 V
    vertex_count, max_degree = _kernel(_merge_kernel, len(faces))(canonical, canonical.view(np.uint64), faces.reshape(-1), table,
                                             np.empty(row_count, dtype=np.int32), np.full(row_count, -1, dtype=np.int32),
                                             corner_vertex, corner_start)
    return _Merged(canonical, faces, corner_vertex, corner_start[:vertex_count + 1], max_degree)


def _merged_face_normals(merged):
    """Face normals (F, 3) and nonzero area (F,) from the merged positions."""
    normals = np.empty((len(merged.faces), 3), dtype=np.float64)
    valid = np.empty(len(merged.faces), dtype=np.bool_)
    _kernel(_face_normals_kernel, len(merged.faces))(merged.canonical, merged.faces, normals, valid)
    return normals, valid


def _corner_clusters(merged, normals, valid, crease_angle_degrees):
    """Each corner's cluster (3F,) int32, and each cluster's first corner: the corners of a
    vertex joined across edges whose faces' normals differ by at most the crease angle."""
    cos_limit = -np.inf if crease_angle_degrees >= 180 else np.cos(np.radians(crease_angle_degrees))
    corner_count, vertex_count, max_degree = merged.corner_vertex.size, len(merged.corner_start) - 1, merged.max_degree
    output_of_corner = np.empty(corner_count, dtype=np.int32)
    root_corner = np.empty(corner_count, dtype=np.int32)
    count = _kernel(_cluster_corners, len(merged.faces))(merged.corner_vertex, valid, normals, float(cos_limit - _CREASE_SLACK),
                             merged.corner_start, np.empty((corner_count, 3), dtype=np.int32),
                             np.empty(vertex_count, dtype=np.int32),
                             np.empty(max_degree, dtype=np.int64), np.empty(2 * max_degree, dtype=np.int64),
                             np.empty(2 * max_degree, dtype=np.int64), np.full(vertex_count, -1, dtype=np.int64),
                             output_of_corner, root_corner)
    return output_of_corner, root_corner[:count]


def _cluster_vertices(merged, normals, valid, output_of_corner, root_corner):
    """The render mesh: each cluster's first corner's position and the normalized sum of its
    faces' normals (where that has next to no length, its vertex's first face of nonzero area
    gives it), and the faces through the clusters."""
    out_normals = np.empty((len(root_corner), 3), dtype=np.float64)
    if _kernel(_cluster_normals, len(merged.faces))(normals, output_of_corner, out_normals):
        short = np.isnan(out_normals[:, 0])
        vertex_count = len(merged.corner_start) - 1
        fallback = _first_face_normals(vertex_count, merged.corner_vertex.reshape(-1, 3), normals, valid)
        out_normals[short] = fallback[merged.corner_vertex[root_corner[short]]]
    out_positions = merged.canonical[merged.faces.reshape(-1)[root_corner]]
    return out_positions, output_of_corner.reshape(-1, 3), out_normals


def _first_face_normals(vertex_count, faces, normals, valid):
    """Per vertex, the normal of its lowest-numbered adjacent face with nonzero area, else
    FALLBACK_NORMAL."""
    result = np.tile(np.asarray(FALLBACK_NORMAL, dtype=np.float64), (vertex_count, 1))
    face_count = len(faces)
    first_face = np.full(vertex_count, face_count)
    valid_faces = np.flatnonzero(valid)
    np.minimum.at(first_face, faces[valid_faces].ravel(), np.repeat(valid_faces, 3))
    has = first_face < face_count
    result[has] = normals[first_face[has]]
    return result


# ---------------------------------------------------------------------------------------------
# Normal kernels. Their arithmetic is numpy's, operation for operation, so that they give the
# vectorized versions' results bit for bit (tests/reference/naive_normals.py): sums of three squares as
# (x0 + x1) + x2 (np.linalg.norm's reduction), dot products as (x0 + x2) + x1 (np.einsum's
# two-lane reduction on this build), sums of normals corner by corner from 0.0 (np.bincount).

#: hash mixing constants (odd, 32-bit: every product of a 32-bit half fits in 64 bits, so the
#: plain-Python execution of the kernels never overflows either)
_LOW32, _SHIFT32, _SHIFT29 = np.uint64(0xFFFFFFFF), np.uint64(32), np.uint64(29)
_MIX1, _MIX2, _MIX3, _MIX4 = np.uint64(0x9E3779B1), np.uint64(0x85EBCA77), np.uint64(0xC2B2AE3D), np.uint64(0x27D4EB2F)


@kernel
def _merge_kernel(canonical, bits, corner_input, table, row_number, vertex_of_number, corner_vertex, corner_start):
    """Number the distinct positions the corners reach, in order of their first corner: into
    `corner_vertex` (3F,) that of each of `corner_input`'s rows of `canonical` (V, 3); rows are
    equal when their coordinates compare equal, so a NaN row is never merged. Into
    corner_start[v] (V + 1, zeroed), where position v's corners start in a list of corners by
    position (corner_start[v + 1]: where they end). Scratch: `table`, a power of two longer
    than the rows, all -1 (open addressing on `bits`, the uint64 view of `canonical`);
    `row_number` (V,); `vertex_of_number` (V,) all -1. Returns how many positions, and the
    most corners of one."""
    # Probe linearly from the row's hash to its equal or to an empty slot
    mask = np.uint64(table.shape[0] - 1)
    count = 0
    for row in range(canonical.shape[0]):
        h = np.uint64(0)
        for k in range(3):
            h = h ^ ((bits[row, k] & _LOW32) * _MIX1) ^ ((bits[row, k] >> _SHIFT32) * _MIX2)
            h = h ^ (h >> _SHIFT29)
            h = ((h & _LOW32) * _MIX3) ^ ((h >> _SHIFT32) * _MIX4) ^ (h >> _SHIFT32)
        slot = h & mask
        while True:
            other = table[slot]
            if other < 0:
                table[slot] = row
                row_number[row] = count
                count += 1
                break
            if canonical[other, 0] == canonical[row, 0] and canonical[other, 1] == canonical[row, 1] \
                    and canonical[other, 2] == canonical[row, 2]:
                row_number[row] = row_number[other]
                break
            slot = (slot + np.uint64(1)) & mask

    # Renumber by first corner (the corners of a vertex then lie near those of the one
    # before), counting each vertex's corners
    vertex_count = 0
    max_degree = 0
    for corner in range(corner_input.shape[0]):
        number = row_number[corner_input[corner]]
        vertex = vertex_of_number[number]
        if vertex < 0:
            vertex = vertex_count
            vertex_of_number[number] = vertex
            vertex_count += 1
        corner_vertex[corner] = vertex
        corner_start[vertex + 1] += 1
        if corner_start[vertex + 1] > max_degree:
            max_degree = corner_start[vertex + 1]

    # Each vertex's corners start where the previous vertex's end
    for vertex in range(vertex_count):
        corner_start[vertex + 1] += corner_start[vertex]
    return vertex_count, max_degree


@kernel
def _face_normals_kernel(positions, faces, normals, valid):
    """np.cross of each face's two edges (scaled by their largest component) normalized, into
    `normals` (F, 3), and whether its length is finite and above _DEGENERATE into `valid`;
    zero where it is not. As face_normals computed it in numpy."""
    for face in range(faces.shape[0]):
        a, b, c = faces[face, 0], faces[face, 1], faces[face, 2]
        e1x, e1y, e1z = (positions[b, 0] - positions[a, 0], positions[b, 1] - positions[a, 1],
                         positions[b, 2] - positions[a, 2])
        e2x, e2y, e2z = (positions[c, 0] - positions[a, 0], positions[c, 1] - positions[a, 1],
                         positions[c, 2] - positions[a, 2])

        # The largest component, or 1 when all are 0 (a NaN one makes the normal NaN, so not
        # valid, whatever the scale: numpy's scale of 1 there is not seen)
        scale = 0.0
        for component in (e1x, e1y, e1z, e2x, e2y, e2z):
            if abs(component) > scale:
                scale = abs(component)
        if scale == 0.0:
            scale = 1.0
        ax, ay, az = e1x / scale, e1y / scale, e1z / scale
        bx, by, bz = e2x / scale, e2y / scale, e2z / scale

        # Cross, length, normalize
        nx = ay * bz - az * by
        ny = az * bx - ax * bz
        nz = ax * by - ay * bx
        length = np.sqrt((nx * nx + ny * ny) + nz * nz)
        if _DEGENERATE < length < np.inf:
            normals[face, 0], normals[face, 1], normals[face, 2] = nx / length, ny / length, nz / length
            valid[face] = True
        else:
            normals[face, 0], normals[face, 1], normals[face, 2] = 0.0, 0.0, 0.0
            valid[face] = False


@inline_kernel
def _root(parent, node):
    """The root of `node`'s tree, halving the path on the way."""
    while parent[node] != node:
        parent[node] = parent[parent[node]]
        node = parent[node]
    return node


@inline_kernel
def _join_if_smooth(parent, normals, cos_limit, i, j, face_i, face_j):
    """Join nodes i and j of the union-find `parent` under the smaller root when the normals of
    their faces have a dot product of at least cos_limit: every root stays its tree's first node."""
    dot = ((normals[face_i, 0] * normals[face_j, 0] + normals[face_i, 2] * normals[face_j, 2])
           + normals[face_i, 1] * normals[face_j, 1])
    if dot >= cos_limit:
        root_i, root_j = _root(parent, i), _root(parent, j)
        if root_i < root_j:
            parent[root_j] = root_i
        else:
            parent[root_i] = root_j


@kernel
def _cluster_corners(corner_vertex, valid, normals, cos_limit, corner_start, around, fill, parent, other_vertex,
                     chain_prev, last_entry, output_of_corner, root_corner):
    """Number the clusters of corners in order of their first corner: `output_of_corner` (3F,)
    gets each corner's cluster, `root_corner` each cluster's first corner; returns how many.
    `corner_start`: where each vertex's corners start, as _merge_kernel gives it. Scratch: `around` (3F, 3), `fill` (V,), `parent`
    (the most corners of a vertex), `other_vertex` and `chain_prev` (twice that), `last_entry`
    (V,) all -1.

    A cluster is a set of corners at one vertex joined across edges: two faces with nonzero
    area sharing the edge (v, w) join their corners at v when their normals' dot product is at
    least cos_limit (and, at w, their corners at w, which w's turn does). Whichever way each
    face runs along the edge, and however many faces share it: every two of them pair."""
    # The corners of each vertex in increasing order (a counting sort): vertex v's are rows
    # corner_start[v] to corner_start[v + 1] of `around`, each the corner and the vertices of
    # the next and the previous corner of its face (-1 for a face of zero area: it joins nothing)
    for vertex in range(fill.shape[0]):
        fill[vertex] = corner_start[vertex]
    for corner in range(corner_vertex.shape[0]):
        vertex = corner_vertex[corner]
        slot = fill[vertex]
        fill[vertex] += 1
        base = corner - corner % 3
        smooth = valid[corner // 3]
        around[slot, 0] = corner
        around[slot, 1] = corner_vertex[base + (corner % 3 + 1) % 3] if smooth else -1
        around[slot, 2] = corner_vertex[base + (corner % 3 + 2) % 3] if smooth else -1

    # Join the corners of each vertex in a union-find of their own
    for vertex in range(fill.shape[0]):
        start, degree = corner_start[vertex], corner_start[vertex + 1] - corner_start[vertex]
        if degree == 1:
            output_of_corner[around[start, 0]] = around[start, 0]
            continue

        # The vertices across each corner's two edges (entry 2k: to the next corner of its face,
        # 2k + 1: to the previous one); -1 for a face of zero area, which joins nothing
        for k in range(degree):
            parent[k] = k
            other_vertex[2 * k] = around[start + k, 1]
            other_vertex[2 * k + 1] = around[start + k, 2]

        # Chain each entry to the last one before it across the same edge: by a scan back
        # among few corners, through a table by vertex among many (linear in any degree)
        for entry in range(2 * degree):
            other = other_vertex[entry]
            chain_prev[entry] = -1
            if other < 0:
                continue
            if degree <= _LOCAL_DEGREE:
                for earlier in range(entry - 1, -1, -1):
                    if other_vertex[earlier] == other:
                        chain_prev[entry] = earlier
                        break
            else:
                chain_prev[entry] = last_entry[other]
                last_entry[other] = entry
        if degree > _LOCAL_DEGREE:
            for entry in range(2 * degree):
                if other_vertex[entry] >= 0:
                    last_entry[other_vertex[entry]] = -1

        # Every two entries of a chain are the corners at this vertex of two faces on one edge
        for entry in range(2 * degree):
            earlier = chain_prev[entry]
            while earlier >= 0:
                _join_if_smooth(parent, normals, cos_limit, earlier // 2, entry // 2,
                                around[start + earlier // 2, 0] // 3, around[start + entry // 2, 0] // 3)
                earlier = chain_prev[earlier]

        # Each corner's cluster root, the cluster's first corner, for now
        for k in range(degree):
            output_of_corner[around[start + k, 0]] = around[start + _root(parent, k), 0]

    # Number the clusters by their first corners, in place: a root precedes its corners
    count = 0
    for corner in range(output_of_corner.shape[0]):
        root = output_of_corner[corner]
        if root == corner:
            output_of_corner[corner] = count
            root_corner[count] = corner
            count += 1
        else:
            output_of_corner[corner] = output_of_corner[root]
    return count


@kernel
def _cluster_normals(normals, output_of_corner, out_normals):
    """Per cluster, the sum of its corners' face normals (from 0.0, corner by corner)
    normalized into `out_normals`; NaN where the sum has (next to) no length. Returns how many
    are NaN."""
    # Sum the normals
    for output in range(out_normals.shape[0]):
        for k in range(3):
            out_normals[output, k] = 0.0
    for corner in range(output_of_corner.shape[0]):
        output, face = output_of_corner[corner], corner // 3
        for k in range(3):
            out_normals[output, k] += normals[face, k]

    # Normalize, noting the sums that cannot be
    short = 0
    for output in range(out_normals.shape[0]):
        x, y, z = out_normals[output, 0], out_normals[output, 1], out_normals[output, 2]
        length = np.sqrt((x * x + y * y) + z * z)
        if _DEGENERATE < length < np.inf:
            out_normals[output, 0], out_normals[output, 1], out_normals[output, 2] = x / length, y / length, z / length
        else:
            out_normals[output, 0], out_normals[output, 1], out_normals[output, 2] = np.nan, np.nan, np.nan
            short += 1
    return short


# ---------------------------------------------------------------------------------------------
# Tangents (SCENE_FORMAT.md, "Anisotropic highlights")

#: below this length, a projected axis counts as parallel to the normal (scene_file's
#: PARALLEL_SINE for unit vectors)
_PARALLEL = 1e-6


@inline_kernel
def _towards(ax, ay, az, nx, ny, nz):
    """normalize(a - (a.N) N) for the unit axis a and unit normal N; where a is parallel to
    N, normalize(Z - (Z.N) N) instead, and then X (the contract's fallbacks)."""
    for attempt in range(3):
        if attempt == 1:
            ax, ay, az = 0.0, 0.0, 1.0
        elif attempt == 2:
            ax, ay, az = 1.0, 0.0, 0.0
        d = ax * nx + ay * ny + az * nz
        tx, ty, tz = ax - d * nx, ay - d * ny, az - d * nz
        length = np.sqrt(tx * tx + ty * ty + tz * tz)
        if length > _PARALLEL:
            # Once more from the unit result: with a close to N, a - (a.N) N has lost most of
            # its digits to cancellation, and only a second step leaves it normal to N.
            tx, ty, tz = tx / length, ty / length, tz / length
            d = tx * nx + ty * ny + tz * nz
            tx, ty, tz = tx - d * nx, ty - d * ny, tz - d * nz
            length = np.sqrt(tx * tx + ty * ty + tz * tz)
            return tx / length, ty / length, tz / length
    return 1.0, 0.0, 0.0


@kernel
def _axis_tangents(normals, ax, ay, az, out):
    """out[v] = normalize(a - (a.N) N) at each unit normal N (the fallbacks of _towards)."""
    for v in range(normals.shape[0]):
        out[v, 0], out[v, 1], out[v, 2] = _towards(ax, ay, az, np.float64(normals[v, 0]),
                                                   np.float64(normals[v, 1]),
                                                   np.float64(normals[v, 2]))


@kernel
def _radial_tangents(normals, out):
    """out[v] = normalize(Y x N) (around the object's Y axis); where N is parallel to Y,
    normalize(Z - (Z.N) N), then X."""
    for v in range(normals.shape[0]):
        nx, ny, nz = np.float64(normals[v, 0]), np.float64(normals[v, 1]), np.float64(normals[v, 2])
        tx, tz = nz, -nx                         # Y x N = (nz, 0, -nx)
        length = np.sqrt(tx * tx + tz * tz)
        if length > _PARALLEL:
            out[v, 0], out[v, 1], out[v, 2] = tx / length, 0.0, tz / length
        else:
            out[v, 0], out[v, 1], out[v, 2] = _towards(0.0, 0.0, 1.0, nx, ny, nz)


@kernel
def _uv_tangents(positions, faces, uv, out_faces, normals, sums, seen, out):
    """The u direction of the texture coordinates, per render-mesh vertex: each face's dP/du
    (from its corners' positions and `uv`, through the input `faces`) made unit, summed over
    the faces of each vertex of `out_faces` (the render mesh's faces, one for one with
    `faces`) with each face's sign turned to agree with the first (the highlight reads only
    the tangent's line), then projected onto the vertex's unit normal and normalized; where
    that leaves nothing (no face with usable coordinates, or a tangent along N), the
    fallbacks of _towards from Z. Scratch: `sums` (V', 3) and `seen` (V',), zeroed."""
    for f in range(faces.shape[0]):
        a, b, c = faces[f, 0], faces[f, 1], faces[f, 2]
        e1x, e1y, e1z = (positions[b, 0] - positions[a, 0], positions[b, 1] - positions[a, 1],
                         positions[b, 2] - positions[a, 2])
        e2x, e2y, e2z = (positions[c, 0] - positions[a, 0], positions[c, 1] - positions[a, 1],
                         positions[c, 2] - positions[a, 2])
        du1, dv1 = uv[b, 0] - uv[a, 0], uv[b, 1] - uv[a, 1]
        du2, dv2 = uv[c, 0] - uv[a, 0], uv[c, 1] - uv[a, 1]
        det = du1 * dv2 - du2 * dv1
        if det == 0.0 or not np.isfinite(det):
            continue                           # no u direction on this face
        # dP/du = (e1 dv2 - e2 dv1) / det
        tx = (e1x * dv2 - e2x * dv1) / det
        ty = (e1y * dv2 - e2y * dv1) / det
        tz = (e1z * dv2 - e2z * dv1) / det
        length = np.sqrt(tx * tx + ty * ty + tz * tz)
        if not (length > 0.0 and length < np.inf):
            continue
        tx, ty, tz = tx / length, ty / length, tz / length
        for k in range(3):
            v = out_faces[f, k]
            sign = 1.0
            if seen[v]:
                if sums[v, 0] * tx + sums[v, 1] * ty + sums[v, 2] * tz < 0.0:
                    sign = -1.0
            seen[v] = True
            sums[v, 0] += sign * tx
            sums[v, 1] += sign * ty
            sums[v, 2] += sign * tz
    for v in range(normals.shape[0]):
        nx, ny, nz = np.float64(normals[v, 0]), np.float64(normals[v, 1]), np.float64(normals[v, 2])
        tx, ty, tz = sums[v, 0], sums[v, 1], sums[v, 2]
        d = tx * nx + ty * ny + tz * nz
        tx, ty, tz = tx - d * nx, ty - d * ny, tz - d * nz
        length = np.sqrt(tx * tx + ty * ty + tz * tz)
        if length > _PARALLEL:
            out[v, 0], out[v, 1], out[v, 2] = tx / length, ty / length, tz / length
        else:
            out[v, 0], out[v, 1], out[v, 2] = _towards(0.0, 0.0, 1.0, nx, ny, nz)


def tangent_frame(tangent, normals, faces=None, shape=None):
    """Unit tangents (V', 3) float64 of a render mesh with unit `normals` (V', 3) and faces
    `faces` (F, 3), in object space, for an object's `tangent`: a unit vec3 axis projected
    onto each vertex's tangent plane, "radial" (Y x N) or "uv" (the u direction of `shape`'s
    texture coordinates; `shape` is the mesh_file.Shape the render mesh was built from, its
    faces one for one with `faces`). Where the axis is parallel to N: Z projected, then X."""
    normals = np.ascontiguousarray(normals)
    out = np.empty((len(normals), 3), dtype=np.float64)
    if tangent == "radial":
        _radial_tangents(normals, out)
    elif tangent == "uv":
        if shape is None or shape.uv is None:
            raise ValueError('tangent = "uv" needs the shape\'s texture coordinates')
        _uv_tangents(np.ascontiguousarray(shape.positions, dtype=np.float64),
                     _kernel_faces(_integer_faces(shape.faces), len(shape.positions)),
                     np.ascontiguousarray(shape.uv, dtype=np.float64),
                     _kernel_faces(_integer_faces(faces), len(normals)), normals,
                     np.zeros((len(normals), 3)), np.zeros(len(normals), dtype=np.bool_), out)
    else:
        a = np.asarray(tangent, dtype=np.float64)
        a = a / np.linalg.norm(a)
        _axis_tangents(normals, float(a[0]), float(a[1]), float(a[2]), out)
    return out


class RenderMesh(tuple):
    """(positions, faces, normals) of an object's render mesh, unpacked as a triple; with
    `tangents` (V', 3) float32 unit, or None when nobody asked for them."""

    def __new__(cls, positions, faces, normals, tangents=None):
        mesh = super().__new__(cls, (positions, faces, normals))
        mesh.tangents = tangents
        return mesh

    def __reduce__(self):
        # Pickled (a worker process, a Dask cluster) with its tangents, through __new__.
        return (RenderMesh, (*self, self.tangents))

    @property
    def box(self):
        """The object-space box of its positions, (lo, hi) float64 (3,) arrays: found once
        (a render mesh's arrays are not changed once made; meshes are kept and reused by
        that), not again for each frame of an object that moves."""
        box = self.__dict__.get("_box")
        if box is None:
            positions = np.asarray(self[0], dtype=np.float64).reshape(-1, 3)
            box = self._box = (positions.min(axis=0), positions.max(axis=0))
        return box


# ---------------------------------------------------------------------------------------------
# Objects

def object_mesh(obj, tangents=False):
    """Object-space render mesh of a SceneObject: positions (V, 3) float64, faces (F, 3) int32,
    unit normals (V, 3) float32 (a RenderMesh; with `tangents`, also its unit tangents (V, 3)
    float32 for the object's `tangent`). A primitive has no file normals: normals = "file" on
    one is a MeshError naming "<primitive NAME>" and the object's `normals` key path; likewise
    tangent = "uv" on a file without texture coordinates, naming its `tangent`."""
    shape = object_shape(obj)
    if tangents:
        check_uv(shape, obj)
    positions, faces, normals = _render_mesh(shape, obj.normals, obj.crease_angle_degrees)
    frame = None
    if tangents:
        frame = tangent_frame(obj.tangent, normals, faces, shape).astype(np.float32)
    return RenderMesh(positions, faces, normals, frame)


def _render_mesh(shape, mode, crease_angle_degrees):
    """`vertex_normals` of a Shape, the normals float32 unit: smooth and faceted ones from
    the disk cache of render meshes when it holds them, else made and stored there."""
    from .cache import quick_start
    key = None
    if mode in ("smooth", "faceted") and MESH_CACHE_BYTES > 0 and quick_start():
        key = _mesh_key(shape.positions, shape.faces, mode, crease_angle_degrees)
        cached = _read_mesh(key)
        if cached is not None:
            return cached
    positions, faces, normals = vertex_normals(shape.positions, shape.faces, mode,
                                               crease_angle_degrees,
                                               file_normals=shape.file_normals,
                                               file=shape.source, key_path=shape.key_path)
    normals = normals.astype(np.float32)
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)  # unit in float32 too
    if key is not None:
        _store_mesh(key, positions, faces, normals)
    return positions, faces, normals


# ---------------------------------------------------------------------------------------------
# The disk cache of render meshes: a warm process reads an object's normals, not makes them

#: the cache holds at most this many bytes, the least recently used meshes going first; 0 (or
#: SHADELINE_QUICK_START=0): no render mesh is read from the cache or stored there
MESH_CACHE_BYTES = 1 << 30
_code_digest = None


def mesh_cache_dir():
    """Where render meshes are cached: `cache_dir() / "meshes"`."""
    from .cache import cache_dir
    return cache_dir() / "meshes"


def _mesh_key(positions, faces, mode, crease_angle_degrees):
    """The file name of a render mesh: a hash of everything it is made of (the positions and
    faces as `vertex_normals` takes them, the mode, the crease angle of a smooth one) and of
    the code that makes it (this module and the kernels' flags, NumPy's version and Numba's
    install, found without importing it), so that nothing stale is ever read."""
    import hashlib
    global _code_digest
    if _code_digest is None:
        from pathlib import Path

        from .replay import _installed
        digest = hashlib.sha1(f"{np.__version__} {_installed('numba')}".encode())
        here = Path(__file__).resolve().parent
        for name in ("mesh.py", "jit.py"):
            digest.update((here / name).read_bytes())
        _code_digest = digest.digest()
    positions = np.ascontiguousarray(positions, dtype=np.float64).reshape(-1, 3)
    faces = np.ascontiguousarray(_integer_faces(faces))
    digest = hashlib.sha256(_code_digest)
    angle = float(crease_angle_degrees) if mode == "smooth" else 0.0
    digest.update(f"{mode} {angle!r} {positions.shape} {faces.dtype} {faces.shape}".encode())
    digest.update(positions.data)
    digest.update(faces.data)
    return digest.hexdigest()[:40]


def _read_mesh(key):
    """The cached (positions, faces, normals) of `key`, or None when missing, unreadable or
    not a render mesh; a hit is marked as used (its time stamp)."""
    path = mesh_cache_dir() / f"{key}.npz"
    try:
        with np.load(path, allow_pickle=False) as data:
            positions, faces, normals = data["positions"], data["faces"], data["normals"]
    except Exception:  # missing, truncated, not a zip, wrong keys: made again
        return None
    count = len(positions)
    sound = (positions.dtype == np.float64 and positions.shape == (count, 3)
             and normals.dtype == np.float32 and normals.shape == (count, 3)
             and faces.dtype == np.int32 and faces.ndim == 2 and faces.shape[1] == 3
             and (faces.size == 0 or (faces.min() >= 0 and faces.max() < count)))
    if not sound:
        return None
    try:
        os.utime(path)
    except OSError:
        pass
    return positions, faces, normals


def _store_mesh(key, positions, faces, normals):
    """Store a render mesh under `key`, then drop the least recently used meshes while the
    cache holds more than MESH_CACHE_BYTES."""
    from .cache import store
    folder = mesh_cache_dir()
    if not store(folder / f"{key}.npz", lambda file: np.savez(
            file, positions=positions, faces=np.asarray(faces, np.int32), normals=normals)):
        return
    try:
        entries = [(entry.stat().st_mtime, entry.stat().st_size, entry.path)
                   for entry in os.scandir(folder) if entry.name.endswith(".npz")]
    except OSError:
        return
    total = sum(size for _, size, _ in entries)
    for _, size, path in sorted(entries):
        if total <= MESH_CACHE_BYTES:
            break
        try:
            os.unlink(path)
            total -= size
        except OSError:
            pass
