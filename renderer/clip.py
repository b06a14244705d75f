"""Homogeneous clipping, before the perspective divide, so nothing behind the eye wraps around.

A triangle is tested against six planes in clip space (inside when the distance is >= 0):
near z + w, far w - z, and a guard band |x| <= gx w, |y| <= gy w that keeps raster coordinates
within +-2^21 sample widths so the rasterizer's 64-bit edge functions cannot overflow (the
screen itself is far inside the band; triangles are clipped to it, never to the screen).

Triangles wholly inside are passed on untouched; those crossing a plane are clipped by
Sutherland-Hodgman and fanned. A new vertex is always computed from the edge's inside vertex
towards its outside one, whichever way the triangle walks the edge, so two triangles sharing
a clipped edge get bit-identical points and no crack opens between them. Each output corner carries its barycentric coordinates (b1, b2)
in the original triangle, so attributes are interpolated from the original vertices.
"""
import numpy as np

from .jit import inline_kernel, kernel

REJECT, ACCEPT, CLIP = 0, 1, 2
GUARD_BAND_SAMPLES = float(2 ** 21)   # raster coordinates stay within +-this
MAX_PIECES = 7                        # 6 planes: at most 9 vertices, 7 fan triangles


def guard_band(width_samples, height_samples):
    """Clip-space guard-band factors (gx, gy): |x| <= gx w keeps the raster x within the band."""
    return (2.0 * GUARD_BAND_SAMPLES / width_samples - 1.0,
            2.0 * GUARD_BAND_SAMPLES / height_samples - 1.0)


@inline_kernel
def plane_distance(x, y, z, w, plane, gx, gy):
    """Signed distance of (x, y, z, w) to one of the six planes (inside when >= 0): near,
    far, then the guard band's left, right, bottom and top."""
    if plane == 0:
        return z + w
    if plane == 1:
        return w - z
    if plane == 2:
        return gx * w + x
    if plane == 3:
        return gx * w - x
    if plane == 4:
        return gy * w + y
    return gy * w - y


@inline_kernel
def _plane_distance(p, plane, gx, gy):
    return plane_distance(p[0], p[1], p[2], p[3], plane, gx, gy)


@inline_kernel
def to_clip(m, px, py, pz):
    """A world point through the 4x4 clip_from_world m: (x, y, z, w), float64, summed left to
    right (the same bits wherever a vertex is transformed)."""
    return (m[0, 0] * px + m[0, 1] * py + m[0, 2] * pz + m[0, 3],
            m[1, 0] * px + m[1, 1] * py + m[1, 2] * pz + m[1, 3],
            m[2, 0] * px + m[2, 1] * py + m[2, 2] * pz + m[2, 3],
            m[3, 0] * px + m[3, 1] * py + m[3, 2] * pz + m[3, 3])


@kernel
def _classify(positions_clip, faces, gx, gy, status):
    for t in range(faces.shape[0]):
        inside_all = True
        rejected = False
        for plane in range(6):
            outside = 0
            for k in range(3):
                d = _plane_distance(positions_clip[faces[t, k]], plane, gx, gy)
                if not d >= 0.0:          # NaN counts as outside
                    outside += 1
            if outside == 3:
                rejected = True
            if outside > 0:
                inside_all = False
        status[t] = REJECT if rejected else (ACCEPT if inside_all else CLIP)


@kernel
def _copy_accepted(positions_clip, faces, accepted, out_clip, out_bary, out_orig):
    for i in range(accepted.shape[0]):
        t = accepted[i]
        for k in range(3):
            for c in range(4):
                out_clip[i, k, c] = positions_clip[faces[t, k], c]
        out_bary[i, 0, 0] = 0.0
        out_bary[i, 0, 1] = 0.0
        out_bary[i, 1, 0] = 1.0
        out_bary[i, 1, 1] = 0.0
        out_bary[i, 2, 0] = 0.0
        out_bary[i, 2, 1] = 1.0
        out_orig[i] = t


@kernel
def _clip_polygon(poly, n, plane, gx, gy, out):
    """Clip the n vertices in poly (rows: x y z w b1 b2) against one plane into out; count."""
    m = 0
    for i in range(n):
        a = poly[i]
        b = poly[(i + 1) % n]
        da = _plane_distance(a, plane, gx, gy)
        db = _plane_distance(b, plane, gx, gy)
        a_in = da >= 0.0
        b_in = db >= 0.0
        if a_in:
            for c in range(6):
                out[m, c] = a[c]
            m += 1
        if a_in != b_in:
            # The new vertex lies on the segment between the outside and the inside vertex,
            # computed from the inside one: p_in + s (p_out - p_in). The roles belong to the
            # vertices, not to the triangle or the direction of its edge, so both triangles
            # that share this edge get bit-identical points; anchoring at the inside vertex
            # keeps it exact when the outside one is 1e15 away (p_out + t (p_in - p_out)
            # would cancel).
            if a_in:
                p_out, p_in, d_out, d_in = b, a, db, da
            else:
                p_out, p_in, d_out, d_in = a, b, da, db
            s = d_in / (d_in - d_out)
            for c in range(6):
                out[m, c] = p_in[c] + s * (p_out[c] - p_in[c])
            m += 1
    return m


@kernel
def _clip_one(polys, count, t, gx, gy, out_clip, out_bary, out_orig):
    """Clip polys[0] (a triangle: rows x y z w b1 b2) against all six planes and fan the
    result into the outputs from row `count`; returns the new count."""
    n = 3
    src = 0
    for plane in range(6):
        n = _clip_polygon(polys[src], np.int64(n), np.int64(plane), gx, gy, polys[1 - src])
        src = 1 - src
        if n < 3:
            break
    # Fan the convex polygon from its first vertex.
    for j in range(1, n - 1):
        for k in range(3):
            v = 0 if k == 0 else j + k - 1
            for c in range(4):
                out_clip[count, k, c] = polys[src, v, c]
            out_bary[count, k, 0] = polys[src, v, 4]
            out_bary[count, k, 1] = polys[src, v, 5]
        out_orig[count] = t
        count += 1
    return count


@kernel
def _clip_triangles(positions_clip, faces, to_clip, gx, gy, out_clip, out_bary, out_orig):
    """Clip each listed triangle against all six planes; fan the result. Returns the count."""
    polys = np.empty((2, 12, 6))
    count = 0
    for i in range(to_clip.shape[0]):
        t = to_clip[i]
        # Start from the triangle with barycentric corners (0,0), (1,0), (0,1).
        for k in range(3):
            for c in range(4):
                polys[0, k, c] = positions_clip[faces[t, k], c]
            polys[0, k, 4] = 1.0 if k == 1 else 0.0
            polys[0, k, 5] = 1.0 if k == 2 else 0.0
        count = _clip_one(polys, np.int64(count), np.int64(t), gx, gy, out_clip, out_bary,
                          out_orig)
    return count


@kernel
def _clip_world_faces(positions_world, faces, listed, m, gx, gy, out_clip, out_bary, out_orig):
    """As _clip_triangles, for the listed faces of world positions taken to clip space by m."""
    polys = np.empty((2, 12, 6))
    count = 0
    for i in range(listed.shape[0]):
        t = listed[i]
        for k in range(3):
            v = faces[t, k]
            x, y, z, w = to_clip(m, positions_world[v, 0], positions_world[v, 1],
                                 positions_world[v, 2])
            polys[0, k, 0], polys[0, k, 1], polys[0, k, 2], polys[0, k, 3] = x, y, z, w
            polys[0, k, 4] = 1.0 if k == 1 else 0.0
            polys[0, k, 5] = 1.0 if k == 2 else 0.0
        count = _clip_one(polys, np.int64(count), np.int64(t), gx, gy, out_clip, out_bary,
                          out_orig)
    return count


def clip_faces(positions_world, faces, to_clip, clip_from_world, width_samples, height_samples):
    """The pieces of the listed faces (world positions, taken to clip space by
    clip_from_world) inside near, far and the guard band: (corners_clip (M, 3, 4) float64,
    corners_bary (M, 3, 2) float32, source (M,) int32)."""
    gx, gy = guard_band(width_samples, height_samples)
    capacity = MAX_PIECES * len(to_clip)
    corners_clip = np.empty((capacity, 3, 4), dtype=np.float64)
    corners_bary = np.empty((capacity, 3, 2), dtype=np.float32)
    source = np.empty(capacity, dtype=np.int32)
    n = 0
    if len(to_clip):
        n = _clip_world_faces(positions_world, faces, to_clip,
                              np.ascontiguousarray(clip_from_world, dtype=np.float64), gx, gy,
                              corners_clip, corners_bary, source)
    return corners_clip[:n], corners_bary[:n], source[:n]


def clip_triangles(positions_clip, faces, width_samples, height_samples):
    """Clip every face against near, far and the guard band.

    Returns (corners_clip (M, 3, 4) float64, corners_bary (M, 3, 2) float32, source (M,) int32):
    the triangles to rasterize, in submission order for the untouched ones, then the pieces.
    """
    gx, gy = guard_band(width_samples, height_samples)
    status = np.empty(len(faces), dtype=np.int8)
    if len(faces):
        _classify(positions_clip, faces, gx, gy, status)
    accepted = np.flatnonzero(status == ACCEPT).astype(np.int32)
    to_clip = np.flatnonzero(status == CLIP).astype(np.int32)
    capacity = len(accepted) + MAX_PIECES * len(to_clip)
    corners_clip = np.empty((capacity, 3, 4), dtype=np.float64)
    corners_bary = np.empty((capacity, 3, 2), dtype=np.float32)
    source = np.empty(capacity, dtype=np.int32)
    if len(accepted):
        _copy_accepted(positions_clip, faces, accepted, corners_clip, corners_bary, source)
    n = len(accepted)
    if len(to_clip):
        n += _clip_triangles(positions_clip, faces, to_clip, gx, gy, corners_clip[n:],
                             corners_bary[n:], source[n:])
    return corners_clip[:n], corners_bary[:n], source[:n]
