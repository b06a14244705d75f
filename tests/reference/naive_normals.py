"""The vectorized-numpy smooth / faceted / file normals that renderer/mesh.py computed before
its Numba kernels: kept verbatim (from commit 7a1609b) as the slow twin the kernels are tested
against, output for output, bit for bit. Nothing here imports numba.
"""
import numpy as np

from renderer.errors import MeshError
from renderer.scene import NORMAL_MODES

FALLBACK_NORMAL = (0.0, 0.0, 1.0)
_DEGENERATE = 1e-12
_CREASE_SLACK = 1e-12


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
    faces = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
    if mode == "faceted":
        return _faceted(positions, faces)
    if mode == "smooth":
        return _smooth(positions, faces, crease_angle_degrees)
    if mode == "file":
        if file_normals is None:
            raise MeshError(file, 'normals = "file", but the file holds no vertex normals', key_path)
        if np.shape(file_normals) != positions.shape:
            raise ValueError(f"file_normals has shape {np.shape(file_normals)}, positions {positions.shape}")
        if not np.isfinite(file_normals).all():
            raise MeshError(file, "non-finite vertex normals (NaN or infinity)", key_path)
        return _from_file(positions, faces, file_normals)
    raise ValueError(f"unknown normals mode {mode!r}; expected one of {NORMAL_MODES}")


def face_normals(positions, faces):
    """Unit normal (F, 3) of each face and whether it has nonzero area (F,) bool; zero-area
    faces get a zero normal. Edges are scaled first, so no coordinate overflows or underflows."""
    first = positions[faces[:, 0]]
    with np.errstate(invalid="ignore", over="ignore"):  # edges past 1e308: not finite, not valid
        edge1, edge2 = positions[faces[:, 1]] - first, positions[faces[:, 2]] - first
        scale = np.maximum(np.abs(edge1).max(axis=1, initial=0.0), np.abs(edge2).max(axis=1, initial=0.0))
        scale = np.where(scale > 0, scale, 1.0)[:, None]
        normals = np.cross(edge1 / scale, edge2 / scale)
        length = np.linalg.norm(normals, axis=1)
    valid = np.isfinite(length) & (length > _DEGENERATE)
    normals = np.where(valid[:, None], normals / np.where(valid, length, 1.0)[:, None], 0.0)
    return normals, valid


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
    give each cluster the mean of its unit face normals."""
    # Merge vertices at identical positions; corner i is corner i % 3 of face i // 3
    unique_positions, merged = merge_positions(positions)
    merged_faces = merged[faces]
    normals, valid = face_normals(unique_positions, merged_faces)
    corner_vertex = merged_faces.ravel()

    # Cluster the corners: one output vertex per (vertex, cluster)
    first, second = _smooth_corner_pairs(merged_faces, normals, valid, crease_angle_degrees)
    root_of_corner = _connected_components(3 * len(faces), first, second)
    is_root = root_of_corner == np.arange(len(root_of_corner))
    corner_index = np.flatnonzero(is_root)  # a cluster's root is its first corner
    output_of_corner = (np.cumsum(is_root) - 1)[root_of_corner]

    # Sum the unit normals of each cluster's faces and normalize
    corner_normals = np.repeat(normals, 3, axis=0)
    sums = np.stack([np.bincount(output_of_corner, corner_normals[:, k], len(corner_index)) for k in range(3)], axis=1)
    output_vertex = corner_vertex[corner_index]
    out_normals = _normalized_or_first_face(sums, output_vertex, merged_faces, normals, valid)
    out_faces = output_of_corner.reshape(-1, 3).astype(np.int32)
    return unique_positions[output_vertex], out_faces, out_normals


def merge_positions(positions):
    """Distinct rows of `positions` (exactly equal coordinates, -0.0 = 0.0) and, for each input
    row, the index of its distinct row. A lexsort: much faster than np.unique(axis=0)."""
    canonical = positions + 0.0  # turns -0.0 into 0.0
    if len(canonical) == 0:
        return canonical, np.zeros(0, dtype=np.int64)
    order = np.lexsort(canonical.T[::-1])
    ordered = canonical[order]
    starts = np.ones(len(ordered), dtype=bool)
    starts[1:] = np.any(ordered[1:] != ordered[:-1], axis=1)
    inverse = np.empty(len(ordered), dtype=np.int64)
    inverse[order] = np.cumsum(starts) - 1
    return ordered[starts], inverse


def _smooth_corner_pairs(faces, normals, valid, crease_angle_degrees):
    """Pairs of corners (at the same vertex, on two faces sharing an edge through it) whose face
    normals differ by at most the crease angle; zero-area faces pair with nothing."""
    # Half-edges: corner k of face f runs to corner (k + 1) % 3; group them by undirected edge
    face_count = len(faces)
    start = faces.ravel()
    end = faces[:, [1, 2, 0]].ravel()
    corner = np.arange(3 * face_count)
    next_corner = (corner - corner % 3) + (corner % 3 + 1) % 3
    keep = valid[corner // 3] & (start != end)
    start, end, corner, next_corner = start[keep], end[keep], corner[keep], next_corner[keep]
    edge_key = np.minimum(start, end) * (faces.max(initial=0) + 1) + np.maximum(start, end)
    order = np.argsort(edge_key)
    edge_key = edge_key[order]
    same_edge = edge_key[1:] == edge_key[:-1]

    # Pair every two half-edges of a group (two for a manifold edge, more where it is not)
    i, j = _pairs_within_runs(same_edge, len(edge_key))
    i, j = order[i], order[j]
    fi, fj = corner[i] // 3, corner[j] // 3
    cos_limit = -np.inf if crease_angle_degrees >= 180 else np.cos(np.radians(crease_angle_degrees))
    smooth = (fi != fj) & (np.einsum("ij,ij->i", normals[fi], normals[fj]) >= cos_limit - _CREASE_SLACK)
    i, j = i[smooth], j[smooth]

    # Join the corners at each end of the shared edge: start with start when the half-edges run
    # the same way (inconsistent winding), start with end when they run opposite ways
    same_way = start[i] == start[j]
    at_start_j = np.where(same_way, corner[j], next_corner[j])
    at_end_j = np.where(same_way, next_corner[j], corner[j])
    first = np.concatenate([corner[i], next_corner[i]])
    second = np.concatenate([at_start_j, at_end_j])
    return first, second


def _pairs_within_runs(same_as_previous, n):
    """Index pairs (i, j), i < j, of elements in the same run of a sorted sequence of n, where
    `same_as_previous[k]` says element k + 1 continues the run of element k."""
    # Runs of at most two (every edge manifold): each run is one pair
    if not (same_as_previous[1:] & same_as_previous[:-1]).any():
        i = np.flatnonzero(same_as_previous)
        return i, i + 1
    run_start = np.flatnonzero(np.concatenate([[True], ~same_as_previous]))
    run_length = np.diff(np.append(run_start, n))
    # Each element pairs with every later element of its run
    element_run_end = np.repeat(run_start + run_length, run_length)
    later = element_run_end - np.arange(n) - 1
    i = np.repeat(np.arange(n), later)
    # j = i + 1, i + 2, ...: offsets counted within each element's block of pairs
    block_start = np.repeat(np.cumsum(later) - later, later)
    j = i + 1 + (np.arange(len(i)) - block_start)
    return i, j


def _connected_components(count, first, second):
    """Label of each of `count` nodes: the smallest node of its component under the edges
    (first[k], second[k]). Vectorized union-find: hook roots onto smaller roots, then jump
    pointers until every node points at its root; repeat until no edge joins two roots."""
    parent = np.arange(count)
    while True:
        root_a, root_b = parent[first], parent[second]
        differ = root_a != root_b
        if not differ.any():
            return parent
        low = np.minimum(root_a[differ], root_b[differ])
        high = np.maximum(root_a[differ], root_b[differ])
        np.minimum.at(parent, high, low)
        # Compress: every node points straight at its root
        while True:
            grand = parent[parent]
            if np.array_equal(grand, parent):
                break
            parent = grand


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


def _normalized_or_first_face(sums, vertex, faces, normals, valid):
    """Each row of `sums` normalized; where it has (next to) no length, the first-face normal of
    its vertex `vertex[row]` instead (faces that cancel, or only zero-area ones)."""
    length = np.linalg.norm(sums, axis=1)
    good = np.isfinite(length) & (length > _DEGENERATE)
    result = sums / np.where(good, length, 1.0)[:, None]
    if not good.all():
        fallback = _first_face_normals(int(faces.max()) + 1, faces, normals, valid)
        result[~good] = fallback[vertex[~good]]
    return result
