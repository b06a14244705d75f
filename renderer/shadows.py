"""Shadow maps, rendered by the same clipper and rasterizer as the image.

Directional lights get an orthographic map over the scene's bounding sphere; spot lights a
perspective map over their cone (a cube map beyond 60 degrees); point lights and every sample
of an area light a cube map (six 90-degree perspective faces). A map holds, per texel, the
distance along its view axis to the nearest surface (+inf where nothing is). Lookups
(`shade_once.shadow_points`, per chunk of points) compare with a slope-scaled bias and
percentage-closer filtering.
Every object casts shadows, transparent ones included.
"""
import math

import numpy as np

from . import raster, transform
from .pack import (L_POSITION, L_SHADOW_COUNT, L_SHADOW_FIRST, L_SOURCE, L_TYPE,
                   LIGHT_DIRECTIONAL, LIGHT_SPOT, S_BIAS, S_CLIP_FROM_WORLD,
                   S_COLUMNS, S_FAR, S_FILTER, S_NEAR, S_OFFSET, S_ORTHOGRAPHIC, S_RESOLUTION,
                   S_SCALE)
from .scene import DEFAULT_AREA_SHADOW_MAP_SIZE as DEFAULT_AREA_SIZE  # noqa: F401
from .scene import DEFAULT_SHADOW_MAP_SIZE as DEFAULT_SIZE  # noqa: F401

CUBE_FACES = (((1, 0, 0), (0, -1, 0)), ((-1, 0, 0), (0, -1, 0)), ((0, 1, 0), (0, 0, 1)),
              ((0, -1, 0), (0, 0, -1)), ((0, 0, 1), (0, -1, 0)), ((0, 0, -1), (0, -1, 0)))
NO_MAPS = (np.zeros(1, dtype=np.float32), np.zeros((1, S_COLUMNS), dtype=np.float64))


def _bounds(positions):
    lo, hi = positions.min(axis=0), positions.max(axis=0)
    centre = (lo + hi) / 2
    return centre, max(float(np.linalg.norm(hi - lo)) / 2, 1e-9)


def _any_up(direction):
    return (0.0, 0.0, 1.0) if abs(direction[1]) > 0.9 else (0.0, 1.0, 0.0)


def _views(kind, row, light, centre, radius):
    """(clip_from_world, orthographic, near, far, x scale of the projection) of each map the
    light row needs."""
    position = np.asarray(row[L_POSITION:L_POSITION + 3], dtype=np.float64)
    if kind == LIGHT_DIRECTIONAL:
        d = np.asarray(light.direction, dtype=np.float64)
        eye = centre - d * 2 * radius
        near, far = 0.5 * radius, 3.5 * radius
        clip_from_world = (transform.clip_from_camera_orthographic(radius, radius, near, far)
                           @ transform.camera_from_world(eye, centre, _any_up(d)))
        return [(clip_from_world, True, near, far, 1.0 / radius)]
    # Perspective maps reach from near the light to the farthest point of the scene.
    far = (float(np.linalg.norm(position - centre)) + radius) * 1.01
    near = max(far * 1e-5, 1e-9)
    if kind == LIGHT_SPOT and light.cutoff_degrees <= 60.0:
        d = np.asarray(light.direction, dtype=np.float64)
        fov = 2 * light.cutoff_degrees + 2
        clip_from_world = (transform.clip_from_camera(fov, 1.0, near, far)
                           @ transform.camera_from_world(position, position + d, _any_up(d)))
        return [(clip_from_world, False, near, far, 1.0 / math.tan(math.radians(fov / 2)))]
    views = []
    for axis, up in CUBE_FACES:
        clip_from_world = (transform.clip_from_camera(90.0, 1.0, near, far)
                           @ transform.camera_from_world(position, position + np.asarray(axis),
                                                         up))
        views.append((clip_from_world, False, near, far, 1.0))
    return views


def _render_map(positions_world, faces, clip_from_world, orthographic, near, far, res):
    """Distance along the view axis to the nearest surface, per texel (+inf for none)."""
    q = raster.render_depth(positions_world, faces, clip_from_world, res,
                            orthographic).astype(np.float64)
    empty = q == 0.0
    if orthographic:
        depth = near + (1.0 - q + 1.0) * 0.5 * (far - near)   # key = 1 - z_ndc
    else:
        depth = 1.0 / np.where(empty, 1.0, q)
    return np.where(empty, np.inf, depth).astype(np.float32)


def build(scene, packed, reuse=None):
    """Render the shadow maps of every light with shadows = true; mark the light rows.

    Returns (maps (texels,) float32, info (n_maps, S_COLUMNS) float64); packed.lights gets
    L_SHADOW_FIRST / L_SHADOW_COUNT for each row. `reuse`, a dict kept by the caller for one
    geometry (the same positions and faces), keeps every map rendered for it by its view and
    size: a map whose light did not move is not rendered again.
    """
    if not len(packed.faces):
        return NO_MAPS
    centre, radius = _bounds(packed.positions_world)
    maps, infos, offset = [], [], 0
    for row in packed.lights:
        light = scene.lights[int(row[L_SOURCE])]
        if not light.shadows:
            continue
        kind = int(row[L_TYPE])
        res = light.map_size
        row[L_SHADOW_FIRST] = len(infos)
        for clip_from_world, ortho, near, far, scale in _views(kind, row, light, centre,
                                                               radius):
            key = (clip_from_world.tobytes(), ortho, near, far, res)
            depth = None if reuse is None else reuse.get(key)
            if depth is None:
                depth = _render_map(packed.positions_world, packed.faces, clip_from_world,
                                    ortho, near, far, res)
                if reuse is not None:
                    reuse[key] = depth
            info = np.zeros(S_COLUMNS)
            info[S_CLIP_FROM_WORLD:S_CLIP_FROM_WORLD + 16] = clip_from_world.ravel()
            info[S_RESOLUTION], info[S_OFFSET] = res, offset
            info[S_ORTHOGRAPHIC] = 1.0 if ortho else 0.0
            info[S_NEAR], info[S_FAR], info[S_SCALE] = near, far, scale
            info[S_FILTER], info[S_BIAS] = light.shadow_filter, light.shadow_bias
            maps.append(depth)
            infos.append(info)
            offset += depth.size
        row[L_SHADOW_COUNT] = len(infos) - row[L_SHADOW_FIRST]
    if not maps:
        return NO_MAPS
    return np.concatenate(maps), np.array(infos)
