"""Environment and reflection (SCENE_FORMAT.md, "Environment and reflection"): what the
kernels get for them, made before the image.

- The environment: one row of the map table (environment.pack_row) and an image's texels,
  appended after the shadow maps; as the background (no `[render] background`), resolve.py
  reads it along the camera ray through each uncovered sample (`backdrop`).
- E(R_v) for a material with reflectivity k_r > 0: the environment, or, where other objects
  may be in the way, a reflection map of them (rendered over black, their coverage as alpha)
  over the environment, one bounce (the maps are rendered with reflectivity 0, without fog
  and without the environment: fog applies along the eye's own segment, by the reflecting
  surface's fog):
  * a flat object (all faces coplanar): the scene mirrored in its plane, exactly — the
    other objects' geometry on the camera's side of the plane (the rest clipped away at the
    plane), mirrored, with the lights mirrored, rendered through the camera itself at the
    image's size and samples; a point of the mirror looks the image up at the pixel it is
    drawn at. With the camera in the plane (the mirror edge-on) there is nothing to see.
  * any other object: a cube map of the other objects from its bounding box's centre,
    `reflection_map_size` texels a side (its material's), the six 90° faces of the shadow
    maps' cube (shadows.CUBE_FACES), looked up bilinearly in R_v's direction.
  Without other objects, the environment alone; without an [environment], [render]
  background (black by default) is what every surface reflects.
A material row is made per reflective object with a map (M_REFLECT_ROW: its map's rows), so
two objects of one material reflect each its own surroundings.
"""
import dataclasses

import numpy as np

from . import environment as env
from .pack import (M_ENV_ROW, M_KR, M_REFLECT_ROW, S_COLUMNS, to_float32)
from .scene import Camera

#: relative to an object's extent: vertices this close to its plane make it flat
FLAT_TOLERANCE = 1e-9


def environment_row(scene):
    """The map-table row and texels of what the scene's surfaces reflect and, as the
    background, show: its [environment], else a uniform one of [render] background."""
    if scene.environment is None:
        return env.uniform(scene.render.background), np.zeros(0, np.float32)
    return env.pack_row(scene.environment)


def backdrop(scene, env_row):
    """resolve.py's background with the environment behind the image: the colour, the
    environment's row, and the camera ray through the corner of sample (0, 0) with its
    steps per sample across and down (pipeline: ws x hs samples)."""
    from . import transform
    from .resolve import (BACKDROP_ACROSS, BACKDROP_CORNER, BACKDROP_DOWN, BACKDROP_LENGTH,
                          BACKDROP_ROW)
    r, cam = scene.render, scene.camera
    per_axis = int(round(r.samples ** 0.5))
    ws, hs = r.width * per_axis, r.height * per_axis
    rotation = transform.camera_from_world(cam.position, cam.look_at, cam.up)[:3, :3]
    right, up, back = rotation
    t = np.tan(np.radians(cam.fov_y_degrees) / 2.0)
    ta = t * r.width / r.height
    out = np.zeros(BACKDROP_LENGTH, dtype=np.float64)
    out[:3] = r.background
    out[BACKDROP_ROW] = env_row
    out[BACKDROP_CORNER:BACKDROP_CORNER + 3] = -back - ta * right + t * up
    out[BACKDROP_ACROSS:BACKDROP_ACROSS + 3] = (2.0 * ta / ws) * right
    out[BACKDROP_DOWN:BACKDROP_DOWN + 3] = -(2.0 * t / hs) * up
    return to_float32(out)


def object_face_ranges(packed):
    """(first, end) of each object's faces in the packed face list."""
    ends = np.cumsum(packed.object_faces)
    return list(zip(np.concatenate([[0], ends[:-1]]).tolist(), ends.tolist()))


def plane_of(positions, faces):
    """(point, unit normal) of the plane that holds every corner of `faces`, or None when
    they are not coplanar (or have no area)."""
    corners = positions[faces.ravel()]
    if not len(corners):
        return None
    e1 = positions[faces[:, 1]] - positions[faces[:, 0]]
    e2 = positions[faces[:, 2]] - positions[faces[:, 0]]
    normals = np.cross(e1, e2)
    areas = np.linalg.norm(normals, axis=1)
    if not areas.max() > 0.0:
        return None
    n = normals[int(np.argmax(areas))]
    n = n / np.linalg.norm(n)
    point = corners.mean(axis=0)
    extent = float(np.ptp(corners, axis=0).max())
    if np.abs((corners - point) @ n).max() > FLAT_TOLERANCE * max(extent, 1e-300):
        return None
    # Exactly an axis when it is one up to rounding (a plane of a primitive, rotated by 0).
    rounded = np.where(np.abs(n) < 1e-15, 0.0, n)
    return point, rounded / np.linalg.norm(rounded)


def reflector_kinds(scene):
    """(object, kind) of every object whose material reflects: "planar" (flat: the scene
    mirrored in its plane), "cube" (a cube map) or "environment" (no other object)."""
    from . import transform
    from .effects import reflects
    from .mesh_file import object_shape
    out = []
    for obj in scene.objects:
        if not reflects(scene.materials[obj.material]):
            continue
        if len(scene.objects) == 1:
            out.append((obj, "environment"))
            continue
        shape = object_shape(obj)
        m = transform.world_from_object(obj.translate, obj.rotate_degrees, obj.scale)
        world = transform.apply_points(m, np.asarray(shape[0], dtype=np.float64))
        flat = plane_of(world, np.asarray(shape[1], dtype=np.int64)) is not None
        out.append((obj, "planar" if flat else "cube"))
    return out


def _mirror_points(p, point, normal):
    return p - 2.0 * ((p - point) @ normal)[:, None] * normal


def _mirror_vectors(v, normal):
    return v - 2.0 * (v @ normal)[:, None] * normal


def clip_half_space(positions, normals, tangents, faces, keep_material, keep_mode, h):
    """The triangles `faces` cut to the side h >= 0 (h: each vertex's signed distance): the
    triangles wholly there as they are, those across it cut at h = 0 (new corners on their
    edges, position and normal and tangent interpolated from the edge's inside corner, the
    normal made unit again), those wholly on the other side left out. Returns the new
    positions, normals, tangents, faces, their materials and modes."""
    inside = h >= 0.0
    corner_in = inside[faces]
    whole = corner_in.all(axis=1)
    across = np.flatnonzero(corner_in.any(axis=1) & ~whole)
    has_tangents = len(tangents) == len(positions)
    new_p, new_n, new_t = [], [], []
    new_faces, new_material, new_mode = [], [], []
    count = len(positions)

    def cut(a, b):
        nonlocal count
        t = h[a] / (h[a] - h[b])
        new_p.append(positions[a] + t * (positions[b] - positions[a]))
        nv = normals[a].astype(np.float64) + t * (normals[b].astype(np.float64)
                                                  - normals[a].astype(np.float64))
        length = np.linalg.norm(nv)
        new_n.append(nv / length if length > 0 else nv)
        if has_tangents:
            new_t.append(tangents[a] + t * (tangents[b] - tangents[a]))
        count += 1
        return count - 1
    for k in across:
        polygon = []
        tri = faces[k]
        for i in range(3):
            a, b = int(tri[i]), int(tri[(i + 1) % 3])
            if inside[a]:
                polygon.append(a)
                if not inside[b]:
                    polygon.append(cut(a, b))
            elif inside[b]:
                polygon.append(cut(b, a))
        for i in range(1, len(polygon) - 1):
            new_faces.append((polygon[0], polygon[i], polygon[i + 1]))
            new_material.append(keep_material[k])
            new_mode.append(keep_mode[k])
    positions = np.concatenate([positions, np.array(new_p).reshape(-1, 3)])
    normals = np.concatenate([normals, np.array(new_n).reshape(-1, 3).astype(np.float32)])
    if has_tangents:
        tangents = np.concatenate([tangents, np.array(new_t).reshape(-1, 3).astype(np.float32)])
    faces = np.concatenate([faces[whole], np.array(new_faces, dtype=np.int32).reshape(-1, 3)])
    material = np.concatenate([keep_material[whole], np.array(new_material, dtype=np.int32)])
    mode = np.concatenate([keep_mode[whole], np.array(new_mode, dtype=np.int8)])
    return positions, normals, tangents, faces, material, mode


def _mirror_light(light, point, normal):
    """A light mirrored in the plane: its position, direction, edges (swapped, so that
    edge1 x edge2 is the mirrored normal and the emitting side stays the mirrored one) and
    profile frame (pipeline negates the packed side: front x up changes hand)."""
    def p(v):
        return None if v is None else tuple(_mirror_points(np.array([v], float), point,
                                                           normal)[0])

    def d(v):
        return None if v is None else tuple(_mirror_vectors(np.array([v], float), normal)[0])
    edge1, edge2 = (d(light.edge2), d(light.edge1)) if light.type == "area" else (None, None)
    return dataclasses.replace(light, position=p(light.position), direction=d(light.direction),
                               edge1=edge1, edge2=edge2, profile_up=d(light.profile_up),
                               profile_front=d(light.profile_front))


def _one_bounce(scene, others, **render):
    """The scene the reflection maps are rendered from: the other objects, nothing
    reflective, no fog, no environment, a black background, exposure 0."""
    materials = {name: dataclasses.replace(m, reflectivity=0.0)
                 for name, m in scene.materials.items()}
    return dataclasses.replace(
        scene, objects=tuple(others), materials=materials, fog=None, environment=None,
        render=dataclasses.replace(scene.render, background=(0.0, 0.0, 0.0), exposure=0.0,
                                   **render))


def _subset(geometry, keep_faces, positions=None, normals=None, tangents=None, faces=None,
            material=None, mode=None):
    from .pack import PackedGeometry
    return PackedGeometry(
        positions_world=np.ascontiguousarray(geometry.positions_world if positions is None
                                             else positions, dtype=np.float64),
        positions32=np.ascontiguousarray((geometry.positions_world if positions is None
                                          else positions).astype(np.float32)),
        normals_world=np.ascontiguousarray(geometry.normals_world if normals is None
                                           else normals, dtype=np.float32),
        faces=np.ascontiguousarray(geometry.faces[keep_faces] if faces is None else faces,
                                   dtype=np.int32),
        face_material=np.ascontiguousarray(geometry.face_material[keep_faces] if material is None
                                           else material, dtype=np.int32),
        face_mode=np.ascontiguousarray(geometry.face_mode[keep_faces] if mode is None else mode,
                                       dtype=np.int8),
        material_names=geometry.material_names,
        tangents_world=np.ascontiguousarray(geometry.tangents_world if tangents is None
                                            else tangents, dtype=np.float32),
        object_faces=None)


def planar_map(scene, geometry, index, plane, render_fn):
    """(rgba (H, W, 4), camera clip_from_world) of object `index`'s mirror image, or None
    when there is nothing to see in it (the camera in its plane, no other object there)."""
    from .pack import clip_from_world
    point, normal = plane
    eye = np.asarray(scene.camera.position, dtype=np.float64)
    side = float((eye - point) @ normal)
    extent = float(np.ptp(geometry.positions_world, axis=0).max()) if len(
        geometry.positions_world) else 0.0
    if abs(side) <= FLAT_TOLERANCE * max(extent, abs(float(eye @ eye)) ** 0.5, 1e-300):
        return None
    ranges = object_face_ranges(geometry)
    own = geometry.faces[ranges[index][0]:ranges[index][1]]
    if scene.render.cull_backfaces:
        # Seen from behind every face, the mirror is culled: nothing of it shows.
        p = geometry.positions_world
        fronts = np.cross(p[own[:, 1]] - p[own[:, 0]], p[own[:, 2]] - p[own[:, 0]])
        if not ((eye - p[own[:, 0]]) * fronts).sum(axis=1).max() > 0.0:
            return None
    others = np.ones(len(geometry.faces), dtype=bool)
    others[ranges[index][0]:ranges[index][1]] = False
    # The other objects' geometry on the camera's side of the plane, mirrored.
    h = ((geometry.positions_world - point) @ normal) * np.sign(side)
    tangents = geometry.tangents_world
    p, n, t, f, mat, mode = clip_half_space(
        geometry.positions_world, geometry.normals_world, tangents, geometry.faces[others],
        geometry.face_material[others], geometry.face_mode[others], h)
    if not len(f):
        return None
    p = _mirror_points(p, point, normal)
    n = _mirror_vectors(n.astype(np.float64), normal).astype(np.float32)
    if len(t) == len(p):
        t = _mirror_vectors(t.astype(np.float64), normal).astype(np.float32)
    mirrored = _subset(geometry, None, p, n, t, np.ascontiguousarray(f[:, ::-1]), mat, mode)
    sub = _one_bounce(scene, [o for o in scene.objects if o.index != scene.objects[index].index])
    sub = dataclasses.replace(sub, lights=tuple(_mirror_light(light, point, normal)
                                                for light in sub.lights))
    rgba = render_fn(sub, mirrored, mirrored_lights=True)
    return rgba, clip_from_world(scene)


def cube_map(scene, geometry, index, render_fn):
    """[(rgba (N, N, 4), clip_from_world)] of the six faces of object `index`'s cube map,
    or None when no other object is there."""
    from .pack import clip_from_world
    from .shadows import CUBE_FACES
    ranges = object_face_ranges(geometry)
    own = np.zeros(len(geometry.faces), dtype=bool)
    own[ranges[index][0]:ranges[index][1]] = True
    if own.all():
        return None
    corners = geometry.positions_world[geometry.faces[own].ravel()]
    centre = (corners.min(axis=0) + corners.max(axis=0)) / 2
    seen = geometry.positions_world[geometry.faces[~own].ravel()]
    far = float(np.linalg.norm(seen - centre, axis=1).max()) * 1.01 + 1e-9
    near = max(far * 1e-5, 1e-9)
    size = scene.materials[scene.objects[index].material].reflection_map_size
    others = _subset(geometry, ~own)
    sub = _one_bounce(scene, [o for o in scene.objects if o.index != scene.objects[index].index],
                      width=size, height=size, samples=1)
    faces = []
    shared = {}
    for axis, up in CUBE_FACES:
        face = dataclasses.replace(sub, camera=Camera(
            position=tuple(centre), look_at=tuple(centre + np.asarray(axis, float)), up=up,
            fov_y_degrees=90.0, near=near, far=far))
        faces.append((render_fn(face, others, shared=shared), clip_from_world(face)))
    return faces


def attach(scene, geometry, effects, shadow_maps, shadow_info, materials, face_material,
           render_fn):
    """The environment's row and texels, and every reflective object's map, appended to the
    kernels' texel array and map table; the material table with M_ENV_ROW set and a row per
    object with a map, the face materials pointing to those rows, resolve.py's background,
    and how many maps of each kind ("planar", "cube") were made. `render_fn(scene, packed_geometry, ...)` renders a map (pipeline)."""
    from .effects import reflects
    texels = [np.asarray(shadow_maps, dtype=np.float32)]
    rows = [np.asarray(shadow_info, dtype=np.float64)]
    used = sum(len(t) for t in texels)

    def place(row, data):
        nonlocal used
        row = np.array(row, dtype=np.float64)
        index = sum(len(r) for r in rows)
        rows.append(row.reshape(1, S_COLUMNS))
        texels.append(np.asarray(data, dtype=np.float32).ravel())
        used += len(texels[-1])
        return index
    env_table, env_texels = environment_row(scene)
    env_table[env.E_OFFSET] = used
    env_index = place(env_table, env_texels)
    materials = np.array(materials, dtype=np.float32)
    materials[:, M_ENV_ROW] = env_index
    face_material = np.array(face_material, dtype=np.int32)
    counts = {"planar": 0, "cube": 0}
    if "reflection" in effects:
        for i, obj in enumerate(scene.objects):
            m = scene.materials[obj.material]
            if not reflects(m):
                continue
            first, end = object_face_ranges(geometry)[i]
            if end == first:
                continue
            plane = plane_of(geometry.positions_world, geometry.faces[first:end])
            if plane is not None:
                made = planar_map(scene, geometry, i, plane, render_fn)
                views = None if made is None else [made]
                kind = env.R_PLANAR
            else:
                views = cube_map(scene, geometry, i, render_fn)
                kind = env.R_CUBE
            if views is None:
                continue
            counts["planar" if kind == env.R_PLANAR else "cube"] += 1
            map_first = None
            for rgba, clip_from_world in views:
                row = np.zeros(S_COLUMNS)
                row[env.R_KIND], row[env.R_OFFSET] = kind, used
                row[env.R_HEIGHT], row[env.R_WIDTH] = rgba.shape[:2]
                row[env.R_CLIP_FROM_WORLD:env.R_CLIP_FROM_WORLD + 16] = clip_from_world.ravel()
                index = place(row, rgba)
                map_first = index if map_first is None else map_first
            own = materials[face_material[first]].copy()
            own[M_REFLECT_ROW] = map_first
            materials = np.concatenate([materials, own[None, :]])
            face_material[first:end] = len(materials) - 1
    background = to_float32(scene.render.background)
    if scene.environment is not None and scene.environment.background:
        background = backdrop(scene, env_index)
    assert materials[:, M_KR].dtype == np.float32
    return (np.concatenate(texels).astype(np.float32), np.concatenate(rows),
            np.ascontiguousarray(materials), face_material, background, counts)
