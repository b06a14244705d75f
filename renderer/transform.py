"""4x4 transforms, each named for what it maps: `camera_from_world` takes world points to camera
space. Compose right to left: clip_from_object = clip_from_camera @ camera_from_world @
world_from_object. Points are columns; all matrices are float64.
"""
import math

import numpy as np


def translate(t):
    m = np.eye(4)
    m[:3, 3] = t
    return m


def scale(s):
    return np.diag([s[0], s[1], s[2], 1.0])


def rotate_x(degrees):
    c, s = math.cos(math.radians(degrees)), math.sin(math.radians(degrees))
    return np.array([[1, 0, 0, 0], [0, c, -s, 0], [0, s, c, 0], [0, 0, 0, 1.0]])


def rotate_y(degrees):
    c, s = math.cos(math.radians(degrees)), math.sin(math.radians(degrees))
    return np.array([[c, 0, s, 0], [0, 1, 0, 0], [-s, 0, c, 0], [0, 0, 0, 1.0]])


def rotate_z(degrees):
    c, s = math.cos(math.radians(degrees)), math.sin(math.radians(degrees))
    return np.array([[c, -s, 0, 0], [s, c, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1.0]])


def world_from_object(translation, rotation_degrees, scaling):
    """The contract's object transform: M = T . Rz . Ry . Rx . S (scale first)."""
    rx, ry, rz = rotation_degrees
    return (translate(translation) @ rotate_z(rz) @ rotate_y(ry) @ rotate_x(rx)
            @ scale(scaling))


def normal_from_object(world_from_object_m):
    """The 3x3 that maps object normals to world normals: the inverse transpose."""
    return np.linalg.inv(world_from_object_m[:3, :3]).T


def camera_from_world(eye, look_at, up):
    """OpenGL's look-at: the camera sits at the origin looking down -Z, +Y up."""
    eye = np.asarray(eye, dtype=np.float64)
    forward = np.asarray(look_at, dtype=np.float64) - eye
    forward /= np.linalg.norm(forward)
    side = np.cross(forward, np.asarray(up, dtype=np.float64))
    side /= np.linalg.norm(side)
    true_up = np.cross(side, forward)
    m = np.eye(4)
    m[0, :3], m[1, :3], m[2, :3] = side, true_up, -forward
    m[:3, 3] = -m[:3, :3] @ eye
    return m


def clip_from_camera(fov_y_degrees, aspect, near, far):
    """OpenGL's perspective projection: camera depth d = -z becomes clip w; near -> z = -w."""
    f = 1.0 / math.tan(math.radians(fov_y_degrees) / 2.0)
    m = np.zeros((4, 4))
    m[0, 0] = f / aspect
    m[1, 1] = f
    m[2, 2] = (far + near) / (near - far)
    m[2, 3] = 2.0 * far * near / (near - far)
    m[3, 2] = -1.0
    return m


def raster_from_ndc(width, height):
    """NDC [-1, 1]^2 (y up) to raster pixels (row 0 at the top, pixel centres at +0.5)."""
    m = np.eye(4)
    m[0, 0], m[0, 3] = width / 2.0, width / 2.0
    m[1, 1], m[1, 3] = -height / 2.0, height / 2.0
    return m


def apply_points(m, points):
    """(n, 3) points through a 4x4 affine matrix -> (n, 3) float64."""
    points = np.asarray(points, dtype=np.float64)
    return points @ m[:3, :3].T + m[:3, 3]


def apply_homogeneous(m, points):
    """(n, 3) points through a 4x4 matrix -> (n, 4) homogeneous float64 (no divide)."""
    points = np.asarray(points, dtype=np.float64)
    return points @ m[:, :3].T + m[:, 3]


def clip_from_camera_orthographic(half_width, half_height, near, far):
    """OpenGL's orthographic projection of the box |x| <= hw, |y| <= hh, near <= -z <= far."""
    m = np.eye(4)
    m[0, 0] = 1.0 / half_width
    m[1, 1] = 1.0 / half_height
    m[2, 2] = -2.0 / (far - near)
    m[2, 3] = -(far + near) / (far - near)
    return m
