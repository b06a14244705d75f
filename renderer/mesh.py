"""Mesh files and vertex normals: what an object looks like in object space, ready to pack.

- `load_mesh_file(path)`: any file trimesh loads, several meshes merged, every way it can be
  broken turned into a `MeshError` naming the file.
- `vertex_normals(positions, faces, mode, crease_angle_degrees)`: the render mesh, its vertices
  split wherever the normal must differ (faceted faces, creases).
- `object_mesh(obj)`: both for a `SceneObject`.

Everything is vectorized numpy; a 1.3M-triangle mesh takes a few seconds, not minutes.
"""
import io
from pathlib import Path

import numpy as np

from . import primitives
from .errors import MeshError
from .scene import NORMAL_MODES

#: the normal of a vertex whose faces all have zero area (it shades nothing anyway)
FALLBACK_NORMAL = (0.0, 0.0, 1.0)
#: a face is "zero-area" when its cross product, edges scaled to a largest component of 1, is
#: at most this long: exactly degenerate, or collinear up to rounding
_DEGENERATE = 1e-12
#: formats whose text trimesh decodes as UTF-8 (all of an OBJ or OFF, an ASCII STL, a PLY's header)
_TEXT_FORMATS = ("obj", "off", "stl", "ply")
#: slack on the crease test so coplanar faces share a normal despite rounding
_CREASE_SLACK = 1e-12


# ---------------------------------------------------------------------------------------------
# Loading

def load_mesh_file(path, key_path=None):
    """Positions (V, 3) float64, faces (F, 3) int32 and the file's vertex normals (V, 3) float64
    or None, from any file trimesh loads; a file holding several meshes is merged into one with
    each node's transform applied. Raises MeshError naming the file.

    File normals: those trimesh read from the file (OBJ `vn`, PLY nx/ny/nz, glTF NORMAL),
    recognised by trimesh's loaders storing them in the mesh's cache before anything asks for
    them; when only some of the meshes in a file carry them, the merged mesh has none."""
    path = Path(path)
    _check_readable(path, key_path)
    scene = _trimesh_scene(path, key_path)
    positions, faces, normals = _merged(scene, path, key_path)
    _check_mesh(positions, faces, path, key_path)
    return positions, faces.astype(np.int32), normals


def _check_readable(path, key_path):
    """Refuse a path that is missing, a folder, unreadable or empty, before trimesh sees it."""
    try:
        with open(path, "rb") as file:
            first = file.read(1)
    except FileNotFoundError:
        raise MeshError(path, "file not found", key_path) from None
    except IsADirectoryError:
        raise MeshError(path, "is a folder, not a mesh file", key_path) from None
    except PermissionError:
        raise MeshError(path, "permission denied (the file cannot be read)", key_path) from None
    except OSError as exc:
        raise MeshError(path, f"cannot be read: {exc.strerror or exc}", key_path) from None
    if not first:
        raise MeshError(path, "empty file", key_path)


def _trimesh_scene(path, key_path):
    """trimesh's Scene of the file, vertex order kept; any failure of its loaders is a MeshError."""
    import trimesh  # heavy: only when a scene has mesh files
    try:
        recoded = _utf8_text(path)
        if recoded is None:
            return trimesh.load_scene(str(path), process=False)
        return trimesh.load_scene(io.BytesIO(recoded), file_type=path.suffix.lstrip(".").lower(),
                                  resolver=trimesh.resolvers.FilePathResolver(str(path)),
                                  process=False)
    except Exception as exc:  # trimesh raises anything on a broken file: report, no traceback
        kind = path.suffix.lstrip(".").upper() or "a mesh"
        detail = str(exc) or type(exc).__name__
        if isinstance(exc, ImportError):  # trimesh's last resort, decoding garbage as text
            detail = f"not valid {kind} data; decoding it as text failed: {detail}"
        raise MeshError(path, f"cannot be read as {kind} ({detail})", key_path) from None


def _utf8_text(path):
    """The file's bytes with its text re-encoded as UTF-8, or None when nothing needs it.

    trimesh decodes the text of OBJ, OFF and ASCII STL files (and PLY headers) as UTF-8 and
    otherwise guesses the encoding with charset_normalizer, which is not installed with it:
    a Latin-1 comment would refuse the file. Text that is not UTF-8 is read as Latin-1 here
    (every byte is a Latin-1 character), so trimesh sees UTF-8. Binary data is left as it is."""
    kind = path.suffix.lstrip(".").lower()
    if kind not in _TEXT_FORMATS:
        return None
    data = path.read_bytes()
    # The text part: a PLY's header (its body may be binary); an STL's whole file unless binary.
    if kind == "ply":
        end = data.find(b"end_header")
        if end < 0:
            return None
        end = data.find(b"\n", end)
        text_end = len(data) if end < 0 else end + 1
    elif kind == "stl" and len(data) >= 84 and (
            84 + 50 * int.from_bytes(data[80:84], "little") == len(data)):
        return None                          # binary STL: trimesh reads its header itself
    else:
        text_end = len(data)
    try:
        data[:text_end].decode("utf-8")
        return None
    except UnicodeDecodeError:
        return data[:text_end].decode("latin-1").encode("utf-8") + data[text_end:]


def _merged(scene, path, key_path):
    """Every triangle mesh of the scene moved by its node's transform and concatenated."""
    import trimesh
    parts, others = [], set()
    for node in scene.graph.nodes_geometry:
        transform, name = scene.graph[node]
        geometry = scene.geometry[name]
        if isinstance(geometry, trimesh.Trimesh) and len(geometry.faces):
            parts.append(_transformed(geometry, np.asarray(transform, dtype=np.float64), path, key_path))
        else:
            others.add(type(geometry).__name__)
    if not parts:
        found = f" (it holds only {', '.join(sorted(others))})" if others else ""
        raise MeshError(path, f"holds no triangle faces{found}", key_path)

    # Concatenate, offsetting each part's faces past the vertices before it
    offsets = np.cumsum([0] + [len(p[0]) for p in parts[:-1]])
    positions = np.concatenate([p[0] for p in parts])
    faces = np.concatenate([p[1] + offset for p, offset in zip(parts, offsets)])
    has_normals = all(p[2] is not None for p in parts)
    normals = np.concatenate([p[2] for p in parts]) if has_normals else None
    return positions, faces, normals


def _transformed(geometry, transform, path, key_path):
    """(positions, faces, file normals or None) of one mesh under a 4x4 node transform; a
    mirroring transform reverses the winding so outward faces stay counter-clockwise."""
    # Read what the file gave before touching anything lazily computed
    normals = _file_normals(geometry)
    positions = np.array(geometry.vertices, dtype=np.float64)
    faces = np.array(geometry.faces, dtype=np.int64).reshape(-1, 3)
    if len(faces) and (faces.min() < 0 or faces.max() >= len(positions)):
        raise MeshError(path, f"face indices out of range (the mesh has {len(positions)} vertices)", key_path)

    # Move the points; normals go by the inverse transpose, which keeps outward outward
    if not np.array_equal(transform, np.eye(4)):
        linear = transform[:3, :3]
        positions = positions @ linear.T + transform[:3, 3]
        if normals is not None:
            normals = normals @ _normal_matrix(linear).T
        if np.linalg.det(linear) < 0:
            faces = faces[:, ::-1].copy()
    return positions, faces, normals


def _file_normals(geometry):
    """The vertex normals the file held, or None (trimesh would compute them lazily otherwise)."""
    cache = getattr(geometry, "_cache", None)
    try:
        if cache is None or "vertex_normals" not in cache:
            return None
        normals = np.array(cache["vertex_normals"], dtype=np.float64)
    except Exception:  # a trimesh without this cache layout: treat as "no normals"
        return None
    return normals if normals.shape == (len(geometry.vertices), 3) else None


def _normal_matrix(linear):
    """The inverse transpose of `linear`, or its cofactor matrix when it is singular."""
    cofactor = np.cross(linear[[1, 2, 0]], linear[[2, 0, 1]])  # rows: cross products of rows
    det = np.linalg.det(linear)
    return cofactor / det if det != 0 else cofactor


def _check_mesh(positions, faces, path, key_path):
    """Refuse coordinates no renderer can place and indices past the vertex list."""
    if not np.isfinite(positions).all():
        raise MeshError(path, "non-finite vertex coordinates (NaN or infinity)", key_path)
    if faces.max() >= np.iinfo(np.int32).max:
        raise MeshError(path, "too many vertices (more than 2^31)", key_path)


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


# ---------------------------------------------------------------------------------------------
# Objects

def object_mesh(obj):
    """Object-space render mesh of a SceneObject: positions (V, 3) float64, faces (F, 3) int32,
    unit normals (V, 3) float32. A primitive has no file normals: normals = "file" on one is a
    MeshError naming "<primitive NAME>" and the object's `normals` key path."""
    if obj.primitive is not None:
        positions, faces = primitives.primitive(obj.primitive, obj.params)
        file_normals, source, key_path = None, f"<primitive {obj.primitive}>", f"{obj.key_path}.normals"
    else:
        key_path = f"{obj.key_path}.mesh"
        positions, faces, file_normals = load_mesh_file(obj.mesh, key_path=key_path)
        source = obj.mesh
    positions, faces, normals = vertex_normals(positions, faces, obj.normals, obj.crease_angle_degrees,
                                               file_normals=file_normals, file=source, key_path=key_path)
    normals = normals.astype(np.float32)
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)  # unit in float32 too
    return positions, faces, normals
