"""Scene objects -> contiguous arrays with fixed dtypes: the only hand-off to the kernels.

Kernels never see a scene object. Materials and lights become rows of float32 tables whose
columns are named by the constants below; the shading kernels index them by these names.
"""
from dataclasses import dataclass
import math

import numpy as np

from . import transform
from .scene import SHADING_MODES

# Shading modes as kernel integers.
FLAT, GOURAUD, PHONG = 0, 1, 2
MODE_CODE = {"flat": FLAT, "gouraud": GOURAUD, "phong": PHONG}
assert tuple(MODE_CODE) == SHADING_MODES

# Material table columns.
M_COLOR = 0            # 3 columns: color
M_KA = 3
M_KD = 4
M_KS = 5
M_SPEC_COLOR = 6       # 3 columns
M_SHININESS = 9
M_BLINN = 10           # 1.0 for highlight = "blinn"
M_EMISSION = 11        # 3 columns
M_OPACITY = 14
M_IOR = 15
M_K = 16
M_FRESNEL = 17         # 0 none, 1 schlick, 2 dielectric, 3 conductor
M_COLUMNS = 18
FRESNEL_CODE = {"none": 0, "schlick": 1, "dielectric": 2, "conductor": 3}

# Light table columns.
L_TYPE = 0             # LIGHT_DIRECTIONAL, LIGHT_POINT, LIGHT_SPOT
L_RADIANCE = 1         # 3 columns: Il = intensity x color
L_POSITION = 4         # 3 columns
L_DIRECTION = 7        # 3 columns, unit: the direction the light travels
L_ATTENUATION = 10     # 3 columns: c, l, q
L_COS_CUTOFF = 13
L_EXPONENT = 14
L_COLUMNS = 15
LIGHT_DIRECTIONAL, LIGHT_POINT, LIGHT_SPOT = 0, 1, 2
LIGHT_CODE = {"directional": LIGHT_DIRECTIONAL, "point": LIGHT_POINT, "spot": LIGHT_SPOT}


@dataclass
class PackedScene:
    """Whole-scene arrays. Vertices of all objects are concatenated; faces index them."""
    positions_world: np.ndarray      # (V, 3) float64
    normals_world: np.ndarray        # (V, 3) float32, unit
    faces: np.ndarray                # (F, 3) int32, counter-clockwise seen from the front
    face_material: np.ndarray        # (F,) int32, row of `materials`
    face_mode: np.ndarray            # (F,) int8, FLAT / GOURAUD / PHONG
    vertex_mode_mask: np.ndarray     # (3,) bool: which modes occur (for skipping stages)
    materials: np.ndarray            # (M, M_COLUMNS) float32
    material_names: tuple
    lights: np.ndarray               # (L, L_COLUMNS) float32
    ambient: np.ndarray              # (3,) float32: Ia = intensity x color
    eye: np.ndarray                  # (3,) float64
    clip_from_world: np.ndarray      # (4, 4) float64
    camera_from_world: np.ndarray    # (4, 4) float64


def pack_materials(materials):
    names = tuple(materials)
    table = np.zeros((len(names), M_COLUMNS), dtype=np.float32)
    for row, name in enumerate(names):
        m = materials[name]
        table[row, M_COLOR:M_COLOR + 3] = m.color
        table[row, M_KA], table[row, M_KD], table[row, M_KS] = m.ambient, m.diffuse, m.specular
        table[row, M_SPEC_COLOR:M_SPEC_COLOR + 3] = m.specular_color
        table[row, M_SHININESS] = m.shininess
        table[row, M_BLINN] = 1.0 if m.highlight == "blinn" else 0.0
        table[row, M_EMISSION:M_EMISSION + 3] = m.emission
        table[row, M_OPACITY] = m.opacity
        table[row, M_IOR], table[row, M_K] = m.ior, m.k
        table[row, M_FRESNEL] = FRESNEL_CODE[m.fresnel]
    return table, names


def pack_lights(lights):
    table = np.zeros((len(lights), L_COLUMNS), dtype=np.float32)
    for row, light in enumerate(lights):
        table[row, L_TYPE] = LIGHT_CODE[light.type]
        table[row, L_RADIANCE:L_RADIANCE + 3] = light.radiance
        if light.position is not None:
            table[row, L_POSITION:L_POSITION + 3] = light.position
        if light.direction is not None:
            table[row, L_DIRECTION:L_DIRECTION + 3] = light.direction
        table[row, L_ATTENUATION:L_ATTENUATION + 3] = light.attenuation
        table[row, L_COS_CUTOFF] = math.cos(math.radians(light.cutoff_degrees))
        table[row, L_EXPONENT] = light.exponent
    return table


def _unit_rows(v):
    length = np.linalg.norm(v, axis=1, keepdims=True)
    return np.divide(v, length, out=np.zeros_like(v), where=length > 0)


def pack_scene(scene, meshes):
    """`meshes[i]` is (positions, faces, normals) in object space for scene.objects[i]."""
    materials, names = pack_materials(scene.materials)
    row_of = {name: i for i, name in enumerate(names)}
    positions, normals, faces, face_material, face_mode = [], [], [], [], []
    offset = 0
    for obj, (p, f, n) in zip(scene.objects, meshes):
        # Object to world; a mirroring transform reverses the winding to keep outward faces front.
        m = transform.world_from_object(obj.translate, obj.rotate_degrees, obj.scale)
        f = np.asarray(f, dtype=np.int64)
        if np.linalg.det(m[:3, :3]) < 0:
            f = f[:, ::-1]
        positions.append(transform.apply_points(m, p))
        normals.append(_unit_rows(np.asarray(n, dtype=np.float64)
                                  @ transform.normal_from_object(m).T))
        faces.append(f + offset)
        face_material.append(np.full(len(f), row_of[obj.material], dtype=np.int32))
        face_mode.append(np.full(len(f), MODE_CODE[scene.shading_of(obj)], dtype=np.int8))
        offset += len(p)

    def cat(parts, shape, dtype):
        return np.concatenate(parts).astype(dtype) if parts else np.zeros(shape, dtype)

    face_mode_all = cat(face_mode, (0,), np.int8)
    cam = scene.camera
    camera_from_world = transform.camera_from_world(cam.position, cam.look_at, cam.up)
    aspect = scene.render.width / scene.render.height
    clip_from_world = (transform.clip_from_camera(cam.fov_y_degrees, aspect, cam.near, cam.far)
                       @ camera_from_world)
    return PackedScene(
        positions_world=np.ascontiguousarray(cat(positions, (0, 3), np.float64)),
        normals_world=np.ascontiguousarray(cat(normals, (0, 3), np.float32)),
        faces=np.ascontiguousarray(cat(faces, (0, 3), np.int32)),
        face_material=cat(face_material, (0,), np.int32),
        face_mode=face_mode_all,
        vertex_mode_mask=np.array([(face_mode_all == k).any() for k in (FLAT, GOURAUD, PHONG)]),
        materials=materials,
        material_names=names,
        lights=pack_lights(scene.lights),
        ambient=np.array([scene.ambient.intensity * c for c in scene.ambient.color],
                         dtype=np.float32),
        eye=np.array(cam.position, dtype=np.float64),
        clip_from_world=clip_from_world,
        camera_from_world=camera_from_world,
    )
