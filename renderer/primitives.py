"""Built-in shapes as object-space triangle meshes.

`primitive(name, params)` returns `positions (V, 3) float64` and `faces (F, 3) int32`: centred
at the origin, +Y up, every face wound counter-clockwise seen from outside (its right-hand
normal points outwards). Parameters missing from `params` take the defaults of
`scene.PRIMITIVE_PARAMS`.

Shapes share their vertices wherever the surface is continuous (no seam duplicates), so the
closed shapes are watertight; `mesh.vertex_normals` decides per crease angle where normals
split. Quads are cut into triangles so that unweighted smooth normals come out symmetric: in a
checkerboard on the grids (sphere bands, cylinder side, torus, plane) and along a tetrahedron
of diagonals on the cube (8 shared corners). Everything is numpy. The icosphere is trimesh's
(the scene format says so), made by a numpy copy of trimesh's algorithm that gives the same
arrays bit for bit (tests/test_primitives.py checks it against trimesh), so a scene of
primitives never imports trimesh (0.2 s, more than a whole fast render); it is cached on disk.
"""
from pathlib import Path
from typing import Mapping

import numpy as np

from .scene import PRIMITIVE_PARAMS
from .cache import cache_dir, store

#: the smallest value each parameter may take (a mesh needs at least this much); lengths > 0
PARAM_MINIMUMS = {"segments": 3, "rings": 2, "subdivisions": 0, "divisions": 1}
_INTEGER_PARAMS = frozenset(PARAM_MINIMUMS)


def primitive(name: str, params: Mapping = None):
    """Positions (V, 3) float64 and faces (F, 3) int32 of the built-in shape `name`."""
    if name not in _BUILDERS:
        raise ValueError(f"unknown primitive {name!r}; expected one of {sorted(_BUILDERS)}")
    args = _checked_params(name, params or {})
    positions, faces = _BUILDERS[name](**args)
    return np.ascontiguousarray(positions, dtype=np.float64), np.ascontiguousarray(faces, dtype=np.int32)


def _checked_params(name, params):
    """Fill in the defaults and refuse values no mesh can be built from (ValueError)."""
    defaults = PRIMITIVE_PARAMS[name]
    unknown = set(params) - set(defaults)
    if unknown:
        raise ValueError(f"{name}: unknown parameter(s) {sorted(unknown)}; expected {sorted(defaults)}")
    args = {**defaults, **params}
    for key, value in args.items():
        if key in _INTEGER_PARAMS:
            if int(value) != value or value < PARAM_MINIMUMS[key]:
                raise ValueError(f"{name}: {key} must be an integer >= {PARAM_MINIMUMS[key]}, got {value!r}")
            args[key] = int(value)
        else:
            if not np.isfinite(value) or value <= 0:
                raise ValueError(f"{name}: {key} must be a finite number > 0, got {value!r}")
            args[key] = float(value)
    return args


# ---------------------------------------------------------------------------------------------
# Grid helpers: a (rows x columns) lattice of vertices, wrapped around where the shape closes.

def _grid_quads(rows, columns, wrap_columns, wrap_rows=False):
    """Corner indices (a, b, c, d) of each quad of a row-major vertex grid, counter-clockwise
    when rows grow "down" (index r+1) and columns grow "right" (index c+1) as drawn:
    a = (r, c), b = (r+1, c), c = (r+1, c+1), d = (r, c+1); and a checkerboard flag per quad,
    (r + c) odd, saying which diagonal `_split_quads` cuts along."""
    quad_rows = rows if wrap_rows else rows - 1
    quad_cols = columns if wrap_columns else columns - 1
    r, c = np.meshgrid(np.arange(quad_rows), np.arange(quad_cols), indexing="ij")
    r, c = r.ravel(), c.ravel()
    r1, c1 = (r + 1) % rows, (c + 1) % columns
    return r * columns + c, r1 * columns + c, r1 * columns + c1, r * columns + c1, (r + c) % 2 == 1


def _split_quads(a, b, c, d, other_diagonal=False):
    """Two triangles per quad, keeping its winding: (a, b, c) and (a, c, d), or (a, b, d) and
    (b, c, d) where `other_diagonal`. Cut in a checkerboard, every grid vertex lies either on
    all four of its quads' diagonals or on none, so it touches as many triangles on each side
    and its unweighted smooth normal is not tilted towards one neighbour (a cylinder's side
    normals come out exactly radial with an even number of segments)."""
    other = np.broadcast_to(other_diagonal, np.shape(a))[:, None]
    first = np.where(other, np.stack([a, b, d], axis=1), np.stack([a, b, c], axis=1))
    second = np.where(other, np.stack([b, c, d], axis=1), np.stack([a, c, d], axis=1))
    return np.stack([first, second], axis=1).reshape(-1, 3)


def _ring(count):
    """Angles of `count` evenly spaced points around a circle, starting at 0."""
    return np.arange(count) * (2.0 * np.pi / count)


# ---------------------------------------------------------------------------------------------
# The shapes. Angles around Y grow from +X towards -Z, which is counter-clockwise seen from +Y.

def _around_y(angle):
    """(cos, -sin) components: x and z of a unit circle in XZ, counter-clockwise seen from +Y."""
    return np.cos(angle), -np.sin(angle)


def _sphere(radius, segments, rings):
    """UV sphere: a vertex at each pole (±Y), `rings - 1` circles of latitude between them.
    V = 2 + segments * (rings - 1), F = 2 * segments * (rings - 1)."""
    # Place the latitude circles (polar angle from +Y) and the poles
    polar = np.arange(1, rings) * (np.pi / rings)
    x, z = _around_y(_ring(segments))
    band = np.stack([np.outer(np.sin(polar), x), np.repeat(np.cos(polar), segments).reshape(-1, segments),
                     np.outer(np.sin(polar), z)], axis=-1).reshape(-1, 3)
    positions = radius * np.concatenate([[[0.0, 1.0, 0.0]], band, [[0.0, -1.0, 0.0]]])
    north, south = 0, len(positions) - 1

    # Fan each pole to its circle, quads between neighbouring circles (rows run north to south)
    c = np.arange(segments)
    c1 = (c + 1) % segments
    first, last = 1, 1 + (rings - 2) * segments
    top = np.stack([np.full(segments, north), first + c, first + c1], axis=1)
    bottom = np.stack([np.full(segments, south), last + c1, last + c], axis=1)
    middle = _split_quads(*_grid_quads(rings - 1, segments, wrap_columns=True)) + first
    return positions, np.concatenate([top, middle, bottom])


def _icosphere(radius, subdivisions):
    """trimesh's icosphere of radius 1 (from the disk cache), scaled by `radius`."""
    positions, faces = _unit_icosphere(subdivisions)
    return positions * radius, faces


def _cube(size):
    """8 shared corners, 12 triangles. Each face is split along the diagonal joining its two
    "even" corners (sign product +1): the six diagonals form a tetrahedron, so every corner
    touches the same number of triangles on each of its three faces, and its unweighted
    smooth normal (crease 180) points exactly along (±1, ±1, ±1)/√3."""
    # Corner i has coordinates (±h, ±h, ±h) from the bits of i: x = bit 2, y = bit 1, z = bit 0
    h = size / 2.0
    bits = (np.arange(8)[:, None] >> np.array([2, 1, 0])) & 1
    positions = np.where(bits == 1, h, -h)

    # Each face as a quad, counter-clockwise seen from outside
    quads = np.array([
        [4, 6, 7, 5],  # +X
        [0, 1, 3, 2],  # -X
        [2, 3, 7, 6],  # +Y
        [0, 4, 5, 1],  # -Y
        [1, 5, 7, 3],  # +Z
        [0, 2, 6, 4],  # -Z
    ])
    # Start each quad at an even corner so that the split diagonal joins the even corners
    even = np.prod(np.where(bits == 1, 1, -1), axis=1) > 0
    shift = np.where(even[quads[:, 0]], 0, 1)
    quads = np.take_along_axis(quads, (np.arange(4) + shift[:, None]) % 4, axis=1)
    return positions, _split_quads(*quads.T)


def _plane(size, divisions):
    """size x size square in XZ at y = 0 facing +Y: a (divisions + 1)² vertex grid, rows along
    +Z, columns along +X; V = (divisions + 1)², F = 2 divisions²."""
    steps = np.linspace(-size / 2.0, size / 2.0, divisions + 1)
    z, x = np.meshgrid(steps, steps, indexing="ij")
    positions = np.stack([x.ravel(), np.zeros(x.size), z.ravel()], axis=1)
    # A row step is +Z, a column step +X: (+Z) x (+X) = +Y, so quads (a, b, c, d) face up
    return positions, _split_quads(*_grid_quads(divisions + 1, divisions + 1, wrap_columns=False))


def _cylinder(radius, height, segments):
    """Axis Y from -height/2 to +height/2, capped: two circles of `segments` vertices shared by
    the side and the caps, plus a centre vertex per cap; V = 2 segments + 2, F = 4 segments."""
    # Top circle, bottom circle, then the two cap centres
    x, z = _around_y(_ring(segments))
    h = height / 2.0
    top = np.stack([radius * x, np.full(segments, h), radius * z], axis=1)
    bottom = top * [1.0, -1.0, 1.0]
    positions = np.concatenate([top, bottom, [[0.0, h, 0.0], [0.0, -h, 0.0]]])
    top_centre, bottom_centre = 2 * segments, 2 * segments + 1

    # Side quads run top row to bottom row; caps fan from their centres
    side = _split_quads(*_grid_quads(2, segments, wrap_columns=True))
    s = np.arange(segments)
    s1 = (s + 1) % segments
    top_cap = np.stack([np.full(segments, top_centre), s, s1], axis=1)
    bottom_cap = np.stack([np.full(segments, bottom_centre), segments + s1, segments + s], axis=1)
    return positions, np.concatenate([side, top_cap, bottom_cap])


def _torus(major_radius, minor_radius, segments, rings):
    """Axis Y: `segments` tube cross-sections around Y, `rings` vertices around each tube;
    V = segments * rings, F = 2 segments * rings."""
    # Vertex (s, r): around the main axis by angle u_s, around the tube by angle v_r
    x, z = _around_y(_ring(segments))
    v = _ring(rings)
    distance = major_radius + minor_radius * np.cos(v)
    positions = np.stack([np.outer(x, distance), np.tile(minor_radius * np.sin(v), (segments, 1)),
                          np.outer(z, distance)], axis=-1).reshape(-1, 3)
    # Rows are tube sections (around Y), columns go around the tube starting outside and upwards
    return positions, _split_quads(*_grid_quads(segments, rings, wrap_columns=True, wrap_rows=True))


_BUILDERS = {
    "sphere": _sphere,
    "icosphere": _icosphere,
    "cube": _cube,
    "plane": _plane,
    "cylinder": _cylinder,
    "torus": _torus,
}


# ---------------------------------------------------------------------------------------------
# The icosphere: trimesh's arrays (`trimesh.creation.icosphere`), made here and cached on disk.

#: trimesh's icosahedron (trimesh/resources/creation.json), the icosphere's level 0
_ICOSAHEDRON_VERTICES = (
    (-0.5257311121191336, 0.85065080835204, 0.0), (0.5257311121191336, 0.85065080835204, 0.0),
    (-0.5257311121191336, -0.85065080835204, 0.0), (0.5257311121191336, -0.85065080835204, 0.0),
    (0.0, -0.5257311121191336, 0.85065080835204), (0.0, 0.5257311121191336, 0.85065080835204),
    (0.0, -0.5257311121191336, -0.85065080835204), (0.0, 0.5257311121191336, -0.85065080835204),
    (0.85065080835204, 0.0, -0.5257311121191336), (0.85065080835204, 0.0, 0.5257311121191336),
    (-0.85065080835204, 0.0, -0.5257311121191336), (-0.85065080835204, 0.0, 0.5257311121191336),
)
_ICOSAHEDRON_FACES = (
    (0, 11, 5), (0, 5, 1), (0, 1, 7), (0, 7, 10), (0, 10, 11), (1, 5, 9), (5, 11, 4),
    (11, 10, 2), (10, 7, 6), (7, 1, 8), (3, 9, 4), (3, 4, 2), (3, 2, 6), (3, 6, 8), (3, 8, 9),
    (4, 9, 5), (2, 4, 11), (6, 2, 10), (8, 6, 7), (9, 8, 1),
)


def icosphere_cache_path(subdivisions: int) -> Path:
    """Where the unit icosphere of `subdivisions` is cached."""
    return cache_dir() / "primitives" / f"icosphere-{subdivisions}.npz"


def _unit_icosphere(subdivisions):
    """Unit-radius icosphere: from the cache when it holds a sound copy, else made and cached."""
    path = icosphere_cache_path(subdivisions)
    cached = _read_icosphere(path, subdivisions)
    if cached is not None:
        return cached
    positions, faces = _trimesh_icosphere(subdivisions)
    store(path, lambda file: np.savez(file, positions=positions, faces=faces))
    return positions, faces


def _trimesh_icosphere(subdivisions):
    """`trimesh.creation.icosphere(subdivisions, radius=1)`, step for step in the same numpy
    operations: split every face in four at its edges' midpoints, push every vertex onto the
    unit sphere, repeat."""
    positions = np.array(_ICOSAHEDRON_VERTICES, dtype=np.float64)
    faces = np.array(_ICOSAHEDRON_FACES, dtype=np.int64)
    for _ in range(subdivisions):
        # One midpoint per edge, numbered as trimesh's unique_rows sorts them: by (max, min)
        edges = np.sort(faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), axis=1)
        _, first, inverse = np.unique(edges[:, 0] | (edges[:, 1] << 32),
                                      return_index=True, return_inverse=True)
        middle = positions[edges[first]].mean(axis=1)
        m = inverse.reshape(-1, 3) + len(positions)
        # Four faces per face, in trimesh.remesh.subdivide's order and winding
        faces = np.column_stack([faces[:, 0], m[:, 0], m[:, 2], m[:, 0], faces[:, 1], m[:, 1],
                                 m[:, 2], m[:, 1], faces[:, 2], m[:, 0], m[:, 1], m[:, 2]]).reshape(-1, 3)
        positions = np.vstack((positions, middle))
        _onto_unit_sphere(positions)
    if subdivisions <= 0:
        _onto_unit_sphere(positions)
    return positions, faces.astype(np.int32)


def _onto_unit_sphere(positions):
    """Move each vertex along its direction to radius 1, in trimesh's arithmetic (np.dot for
    the squared length, then v += v / |v| * (1 - |v|)), in place."""
    length = np.sqrt(np.dot(positions ** 2, [1, 1, 1]))
    unit = positions / length.reshape(-1, 1)
    positions += unit * (1.0 - length).reshape(-1, 1)


def _read_icosphere(path, subdivisions):
    """The cached arrays, or None when the file is missing, unreadable or not what it should be."""
    try:
        with np.load(path, allow_pickle=False) as data:
            positions, faces = data["positions"], data["faces"]
    except Exception:  # missing, truncated, not a zip, wrong keys: regenerate
        return None
    vertex_count, face_count = 10 * 4 ** subdivisions + 2, 20 * 4 ** subdivisions
    sound = (positions.dtype == np.float64 and positions.shape == (vertex_count, 3)
             and faces.dtype == np.int32 and faces.shape == (face_count, 3)
             and np.isfinite(positions).all()
             and faces.min() >= 0 and faces.max() < vertex_count)
    return (positions, faces) if sound else None
