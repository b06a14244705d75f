"""The lookups of the environment and of the reflection maps (kernels): the rows and
texels environment.py and reflection.py pack, read by the image's background (resolve.py)
and by the reflection term (shade.py)."""
import math

import numpy as np

from .environment import (E_COLOR, E_HEIGHT, E_INTENSITY, E_KIND, E_OFFSET, E_TOP, E_WIDTH,
                          ENV_COLOR, ENV_GRADIENT, R_CLIP_FROM_WORLD, R_KIND, R_OFFSET,
                          R_PLANAR, R_WIDTH, R_HEIGHT)
from .jit import inline_kernel, linked_inline_kernel

_F0 = np.float32(0.0)
_F1 = np.float32(1.0)
_INV_TWO_PI = 1.0 / (2.0 * math.pi)
_INV_PI = 1.0 / math.pi
_MAX32 = float(np.finfo(np.float32).max)


@inline_kernel
def _bilinear(a, b, p, q, wx, wy):
    """Between the texels a (top left), b (top right), p, q (bottom left and right)."""
    top = a + wx * (b - a)
    bottom = p + wx * (q - p)
    return top + wy * (bottom - top)


@linked_inline_kernel
def environment_at(row, texels, dx, dy, dz):
    """E(d) of the environment `row` (a map-table row) for the direction d (any length; a
    zero d reads as +Y), as three float32."""
    kind = row[E_KIND]
    if kind == ENV_COLOR:
        return np.float32(row[E_COLOR]), np.float32(row[E_COLOR + 1]), \
            np.float32(row[E_COLOR + 2])
    x = np.float64(dx)
    y = np.float64(dy)
    z = np.float64(dz)
    length = math.sqrt(x * x + y * y + z * z)
    if not length > 0.0:
        x, y, z, length = 0.0, 1.0, 0.0, 1.0
    if kind == ENV_GRADIENT:
        t = min(max(0.5 * (y / length + 1.0), 0.0), 1.0)
        r = row[E_COLOR] + t * (row[E_TOP] - row[E_COLOR])
        g = row[E_COLOR + 1] + t * (row[E_TOP + 1] - row[E_COLOR + 1])
        b = row[E_COLOR + 2] + t * (row[E_TOP + 2] - row[E_COLOR + 2])
        return np.float32(r), np.float32(g), np.float32(b)
    # The image: u from the azimuth (0 at -Z, towards +X), v from the polar angle (0 at +Y).
    width = np.int64(row[E_WIDTH])
    height = np.int64(row[E_HEIGHT])
    offset = np.int64(row[E_OFFSET])
    u = math.atan2(x, -z) * _INV_TWO_PI
    if u < 0.0:
        u += 1.0
    v = math.atan2(math.sqrt(x * x + z * z), y) * _INV_PI
    # Bilinear between texel centres: wrap in u, clamp in v.
    fx = u * width - 0.5
    fy = v * height - 0.5
    i0 = np.int64(math.floor(fx))
    j0 = np.int64(math.floor(fy))
    wx = fx - i0
    wy = fy - j0
    i0 = i0 % width
    if i0 < 0:
        i0 += width
    i1 = (i0 + 1) % width
    j1 = min(max(j0 + 1, 0), height - 1)
    j0 = min(max(j0, 0), height - 1)
    scale = row[E_INTENSITY]
    out_r = 0.0
    out_g = 0.0
    out_b = 0.0
    for c in range(3):
        value = min(_bilinear(np.float64(texels[offset + (j0 * width + i0) * 3 + c]),
                              np.float64(texels[offset + (j0 * width + i1) * 3 + c]),
                              np.float64(texels[offset + (j1 * width + i0) * 3 + c]),
                              np.float64(texels[offset + (j1 * width + i1) * 3 + c]),
                              wx, wy) * scale, _MAX32)
        if c == 0:
            out_r = value
        elif c == 1:
            out_g = value
        else:
            out_b = value
    return np.float32(out_r), np.float32(out_g), np.float32(out_b)


# --------------------------------------------------------------------------------------------
# Reflection maps (reflection.py makes them)

@inline_kernel
def _texel(texels, at):
    return (np.float64(texels[at]), np.float64(texels[at + 1]), np.float64(texels[at + 2]),
            np.float64(texels[at + 3]))


@inline_kernel
def _planar_at(row, texels, px, py, pz):
    """The mirror image's texel at the pixel the point p projects to through the camera
    (the same pixel the image shows p at); alpha 0 (nothing there) off the image."""
    o = R_CLIP_FROM_WORLD
    x = np.float64(px)
    y = np.float64(py)
    z = np.float64(pz)
    cx = row[o] * x + row[o + 1] * y + row[o + 2] * z + row[o + 3]
    cy = row[o + 4] * x + row[o + 5] * y + row[o + 6] * z + row[o + 7]
    cw = row[o + 12] * x + row[o + 13] * y + row[o + 14] * z + row[o + 15]
    if not cw > 0.0:
        return 0.0, 0.0, 0.0, 0.0
    width = np.int64(row[R_WIDTH])
    height = np.int64(row[R_HEIGHT])
    fx = (cx / cw + 1.0) * 0.5 * width
    fy = (1.0 - cy / cw) * 0.5 * height
    if not (fx >= 0.0 and fy >= 0.0 and fx < width and fy < height):
        return 0.0, 0.0, 0.0, 0.0
    i = min(np.int64(math.floor(fx)), width - 1)
    j = min(np.int64(math.floor(fy)), height - 1)
    return _texel(texels, np.int64(row[R_OFFSET]) + (j * width + i) * 4)


@inline_kernel
def _cube_at(maps, first, texels, dx, dy, dz):
    """A cube map's radiance and alpha in the direction d: the face of d's dominant axis,
    d projected through that face's camera, bilinear between texel centres (clamped to the
    face)."""
    x = np.float64(dx)
    y = np.float64(dy)
    z = np.float64(dz)
    if abs(x) >= abs(y) and abs(x) >= abs(z):
        face = 0 if x > 0.0 else 1
    elif abs(y) >= abs(z):
        face = 2 if y > 0.0 else 3
    else:
        face = 4 if z > 0.0 else 5
    row = maps[first + face]
    o = R_CLIP_FROM_WORLD
    # A direction: the camera's own position drops out of x, y and w.
    cx = row[o] * x + row[o + 1] * y + row[o + 2] * z
    cy = row[o + 4] * x + row[o + 5] * y + row[o + 6] * z
    cw = row[o + 12] * x + row[o + 13] * y + row[o + 14] * z
    if not cw > 0.0:
        return 0.0, 0.0, 0.0, 0.0
    size = np.int64(row[R_WIDTH])
    fx = min(max((cx / cw + 1.0) * 0.5 * size - 0.5, 0.0), size - 1.0)
    fy = min(max((1.0 - cy / cw) * 0.5 * size - 0.5, 0.0), size - 1.0)
    i0 = min(np.int64(math.floor(fx)), size - 1)
    j0 = min(np.int64(math.floor(fy)), size - 1)
    wx = fx - i0
    wy = fy - j0
    i1 = min(i0 + 1, size - 1)
    j1 = min(j0 + 1, size - 1)
    base = np.int64(row[R_OFFSET])
    a = _texel(texels, base + (j0 * size + i0) * 4)
    b = _texel(texels, base + (j0 * size + i1) * 4)
    p = _texel(texels, base + (j1 * size + i0) * 4)
    q = _texel(texels, base + (j1 * size + i1) * 4)
    return (_bilinear(a[0], b[0], p[0], q[0], wx, wy), _bilinear(a[1], b[1], p[1], q[1], wx, wy),
            _bilinear(a[2], b[2], p[2], q[2], wx, wy), _bilinear(a[3], b[3], p[3], q[3], wx, wy))


@inline_kernel
def reflected_at(maps, first, env, texels, px, py, pz, dx, dy, dz):
    """E along the unit direction d from the point p: the reflection map whose first row is
    `first` (the other objects, rendered over black with their coverage as alpha) over the
    environment `env` (a map-table row) in d; the environment alone when first < 0."""
    er, eg, eb = environment_at(env, texels, dx, dy, dz)
    if first < 0:
        return er, eg, eb
    if maps[first][R_KIND] == R_PLANAR:
        r, g, b, a = _planar_at(maps[first], texels, px, py, pz)
    else:
        r, g, b, a = _cube_at(maps, first, texels, dx, dy, dz)
    keep = 1.0 - min(max(a, 0.0), 1.0)
    return (np.float32(min(r + keep * er, _MAX32)), np.float32(min(g + keep * eg, _MAX32)),
            np.float32(min(b + keep * eb, _MAX32)))
