"""What an object is made of before its normals: a primitive's or a mesh file's positions
and faces (and the file's normals), with every way a file can be broken turned into a
`MeshError` naming it. Numpy (and trimesh, for files) only: `validate` and `explain` read
shapes through here without loading a compiler.
"""
import io
from pathlib import Path
from typing import NamedTuple, Optional

import numpy as np

from . import primitives
from .errors import MeshError

#: formats whose text trimesh decodes as UTF-8 (all of an OBJ or OFF, an ASCII STL, a PLY's header)
_TEXT_FORMATS = ("obj", "off", "stl", "ply")


class Shape(NamedTuple):
    positions: np.ndarray            # (V, 3) float64, object space
    faces: np.ndarray                # (F, 3) int
    file_normals: Optional[np.ndarray]   # (V, 3) float64, or None
    source: object                   # the file, or "<primitive NAME>", for messages
    key_path: str                    # the key a MeshError names
    uv: Optional[np.ndarray] = None  # (V, 2) float64 texture coordinates of a file, or None


def object_shape(obj):
    """The Shape of a SceneObject: its primitive's, or its mesh file's."""
    if obj.primitive is not None:
        positions, faces = primitives.primitive(obj.primitive, obj.params)
        return Shape(positions, faces, None, f"<primitive {obj.primitive}>",
                     f"{obj.key_path}.normals")
    key_path = f"{obj.key_path}.mesh"
    positions, faces, file_normals, uv = load_mesh_file(obj.mesh, key_path=key_path, uv=True)
    return Shape(positions, faces, file_normals, obj.mesh, key_path, uv)


def check_file_normals(positions, file_normals, file, key_path):
    """normals = "file" needs normals in the file, finite: else a MeshError naming `file`."""
    if file_normals is None:
        raise MeshError(file, 'normals = "file", but the file holds no vertex normals', key_path)
    if np.shape(file_normals) != np.shape(positions):
        raise ValueError(f"file_normals has shape {np.shape(file_normals)}, positions "
                         f"{np.shape(positions)}")
    if not np.isfinite(file_normals).all():
        raise MeshError(file, "non-finite vertex normals (NaN or infinity)", key_path)


def check_uv(shape, obj):
    """tangent = "uv" needs the file's texture coordinates, finite: else a MeshError naming
    the file and the object's `tangent`."""
    if obj.tangent != "uv":
        return
    where = f"{obj.key_path}.tangent"
    if shape.uv is None:
        raise MeshError(shape.source, 'tangent = "uv", but the file holds no texture '
                        'coordinates', where)
    if not np.isfinite(shape.uv).all():
        raise MeshError(shape.source, "non-finite texture coordinates (NaN or infinity)", where)


def check_object(obj):
    """Every MeshError `mesh.object_mesh(obj)` could raise, without building its normals;
    returns its Shape."""
    shape = object_shape(obj)
    if obj.normals == "file":
        check_file_normals(np.asarray(shape.positions, dtype=np.float64).reshape(-1, 3),
                           shape.file_normals, shape.source, shape.key_path)
    check_uv(shape, obj)
    return shape


def load_mesh_file(path, key_path=None, uv=False):
    """Positions (V, 3) float64, faces (F, 3) int32 and the file's vertex normals (V, 3) float64
    or None, from any file trimesh loads; a file holding several meshes is merged into one with
    each node's transform applied. Raises MeshError naming the file. With `uv`, also the
    file's texture coordinates (V, 2) float64 or None (trimesh keeps them for OBJ `vt` and
    glTF TEXCOORD_0, splitting vertices where they differ; only when every mesh has them).

    File normals: those trimesh read from the file (OBJ `vn`, PLY nx/ny/nz, glTF NORMAL),
    recognised by trimesh's loaders storing them in the mesh's cache before anything asks for
    them; when only some of the meshes in a file carry them, the merged mesh has none."""
    path = Path(path)
    _check_readable(path, key_path)
    scene = _trimesh_scene(path, key_path)
    positions, faces, normals, coordinates = _merged(scene, path, key_path)
    _check_mesh(positions, faces, path, key_path)
    if uv:
        return positions, faces.astype(np.int32), normals, coordinates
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
    has_uv = all(p[3] is not None for p in parts)
    uv = np.concatenate([p[3] for p in parts]) if has_uv else None
    return positions, faces, normals, uv


def _transformed(geometry, transform, path, key_path):
    """(positions, faces, file normals or None) of one mesh under a 4x4 node transform; a
    mirroring transform reverses the winding so outward faces stay counter-clockwise."""
    # Read what the file gave before touching anything lazily computed
    normals = _file_normals(geometry)
    uv = _file_uv(geometry)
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
    return positions, faces, normals, uv


def _file_uv(geometry):
    """The texture coordinates the file held per vertex, or None."""
    try:
        uv = getattr(geometry.visual, "uv", None)
    except Exception:  # a visual that cannot say: treat as "no texture coordinates"
        return None
    if uv is None:
        return None
    uv = np.array(uv, dtype=np.float64)
    return uv if uv.shape == (len(geometry.vertices), 2) else None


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


