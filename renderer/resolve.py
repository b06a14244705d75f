"""From the raster pass's samples to pixels: the image's kernels, compiled once for every
kernel variant; knows nothing of the illumination formula but its entry point.

`render_bands` makes the image band by band: it rasterizes a band into a buffer of its own
(raster.raster_band: the opaque surfaces, then the transparent fragments in front of them,
listed per sample), resolves each covered sample's triangle and barycentrics into a shading
point — its position, normal and vector to the eye for Phong shading; its interpolated
Gouraud or flat colour otherwise — gathers the points in chunks, has the variant's formula
shade each chunk (`shade_fn`: shade.shade_points, a C entry point called through a pointer),
composites the fragments over the surface from the farthest to the nearest and box-filters
each group of samples into its pixel. Only the samples that stay visible are shaded.
`shade_vertices` and `shade_faces` light Gouraud's vertices and flat faces' centroids the
same way, before the image.

Bands are independent: several workers run `render_bands` at once on threads of their own,
each taking every n-th band, and the image is the same for any number of them. (Bundles are
unpacked into their arrays once per function, never inside a loop over samples: taking an
array out of a tuple costs a reference count each time.)
"""
import math

import numpy as np

from .lookup import environment_at
from .jit import (
    borrowed, called_kernel, entry_at, inline_kernel, inner_kernel, inner_linked_kernel, kernel,
    linked_inline_kernel)
from .pack import (
    B1, B2, CB, CG, CHUNK, CR, FLAT, M_OPACITY, NX, NY, NZ, PHONG, POINT_COLUMNS, PX, PY, PZ,
    TX, TY, TZ, VX, VY, VZ)
from .raster import COUNT_LAYERS, EMPTY, FILL_LAYERS, OPAQUE, Layers, Samples, raster_band
from .vmath import normalize

_ZERO = np.float32(0.0)
_ONE = np.float32(1.0)
_MAX = np.float32(np.finfo(np.float32).max)
MAX_LAYERS = 256          # transparent fragments composited per sample (the first ones drawn)

# How _shade_chunk delivers its points to their samples.
SET = 0               # as the sample's colour
SET_WITH_NORMAL = 1   # as its colour and normal (for the AOVs)
OVER = 2              # composited over it (transparent fragments, each sample's far to near)
PIXEL = 3             # as its pixel's final value (one sample a pixel, nothing over it)
PIXEL_WITH_NORMAL = 4  # and its normal too


#: the background with an environment (pipeline.backdrop): colour, the environment's row of
#: the map table, then the camera ray through the corner of sample (0, 0) and its steps per
#: sample across and down (world space, not unit)
BACKDROP_ROW = 3
BACKDROP_CORNER = 4
BACKDROP_ACROSS = 7
BACKDROP_DOWN = 10
BACKDROP_LENGTH = 13


@inner_linked_kernel
def _environment_backdrop(background, lighting, sx, sy):
    """The environment along the camera ray through the centre of sample (sx, sy)."""
    sxc = np.float64(sx) + 0.5
    syc = np.float64(sy) + 0.5
    dx = (background[BACKDROP_CORNER] + sxc * background[BACKDROP_ACROSS]
          + syc * background[BACKDROP_DOWN])
    dy = (background[BACKDROP_CORNER + 1] + sxc * background[BACKDROP_ACROSS + 1]
          + syc * background[BACKDROP_DOWN + 1])
    dz = (background[BACKDROP_CORNER + 2] + sxc * background[BACKDROP_ACROSS + 2]
          + syc * background[BACKDROP_DOWN + 2])
    return environment_at(lighting.shadow_info[np.int64(background[BACKDROP_ROW])],
                          lighting.shadow_maps, dx, dy, dz)


@inline_kernel
def _view_dir(eye, px, py, pz):
    return normalize(np.float32(eye[0] - px), np.float32(eye[1] - py), np.float32(eye[2] - pz))


@linked_inline_kernel
def _face_normal(positions, faces, f):
    """Unit geometric normal of face f (counter-clockwise = towards its front), float64 maths."""
    a, b, c = faces[f, 0], faces[f, 1], faces[f, 2]
    e1x = positions[b, 0] - positions[a, 0]
    e1y = positions[b, 1] - positions[a, 1]
    e1z = positions[b, 2] - positions[a, 2]
    e2x = positions[c, 0] - positions[a, 0]
    e2y = positions[c, 1] - positions[a, 1]
    e2z = positions[c, 2] - positions[a, 2]
    nx = e1y * e2z - e1z * e2y
    ny = e1z * e2x - e1x * e2z
    nz = e1x * e2y - e1y * e2x
    length = math.sqrt(nx * nx + ny * ny + nz * nz)
    if not length > 0.0:
        return _ZERO, _ZERO, _ZERO
    return np.float32(nx / length), np.float32(ny / length), np.float32(nz / length)


@inline_kernel
def _clamp_barycentrics(b1, b2):
    """Keep interpolation inside the triangle: rounding can step a hair outside it."""
    b1 = max(b1, _ZERO)
    b2 = max(b2, _ZERO)
    total = b1 + b2
    if total > _ONE:
        b1 /= total
        b2 /= total
    return _ONE - b1 - b2, b1, b2


@inline_kernel
def _shade(shade_fn, f, material_of, n, lighting, finish):
    """The variant's formula (shade.shade_points, through its pointer) over points 0..n-1 of
    the chunk columns `f` with materials `material_of`."""
    materials, lights, ambient, eye, shadow_maps, shadow_info, fog, spectra = lighting
    shade_fn(f.ctypes, material_of.ctypes, n, materials.ctypes, materials.shape[0],
             lights.ctypes, lights.shape[0], ambient.ctypes, eye.ctypes, shadow_maps.ctypes,
             shadow_maps.shape[0], shadow_info.ctypes, shadow_info.shape[0], fog.ctypes,
             spectra.ctypes, spectra.shape[0], finish)


# --------------------------------------------------------------------------------------------
# Gouraud vertices and flat faces

@inner_kernel
def _light_both_sides(shade_fn, f, slot, material_of, k, lighting, two_sided, out):
    """Light the k gathered points (slot: their rows of `out`), and again with their normals
    flipped when two-sided: out[row, 0] front, out[row, 1] back."""
    for side in range(2 if two_sided else 1):
        if side == 1:
            for i in range(k):
                f[NX + i] = -f[NX + i]
                f[NY + i] = -f[NY + i]
                f[NZ + i] = -f[NZ + i]
        _shade(shade_fn, f, material_of, k, lighting, 0)
        for i in range(k):
            row = slot[i]
            out[row, side, 0] = f[CR + i]
            out[row, side, 1] = f[CG + i]
            out[row, side, 2] = f[CB + i]


@linked_inline_kernel
def _aligned(tangents, a, b):
    """Tangent row b of `tangents`, its sign turned to agree with row a's (the highlight
    reads only a tangent's line: corners of opposite sign would cancel when interpolated)."""
    tx, ty, tz = tangents[b, 0], tangents[b, 1], tangents[b, 2]
    if tangents[a, 0] * tx + tangents[a, 1] * ty + tangents[a, 2] * tz < _ZERO:
        return -tx, -ty, -tz
    return tx, ty, tz


@kernel
def shade_vertices(shade_address, positions, normals, tangents, vertex_material, needed,
                   lighting, two_sided, out):
    """Gouraud: the illumination at each needed vertex; out[v, 0] front, out[v, 1] back.
    `tangents`: (V, 3), or one row when no vertex needs one. `shade_address`: the variant's
    entry point's (jit.entry_at), as for every kernel called from Python."""
    shade_fn = entry_at(shade_address)
    has_tangents = tangents.shape[0] == positions.shape[0]
    eye = lighting.eye
    f = np.zeros(POINT_COLUMNS * CHUNK, np.float32)
    slot = np.zeros(CHUNK, np.int64)
    material_of = np.zeros(CHUNK, np.int32)
    n = positions.shape[0]
    k = 0
    for v in range(n + 1):
        if k == CHUNK or (v == n and k > 0):
            _light_both_sides(shade_fn, f, slot, material_of, k, lighting, two_sided, out)
            k = 0
        if v < n and needed[v]:
            f[PX + k] = np.float32(positions[v, 0])
            f[PY + k] = np.float32(positions[v, 1])
            f[PZ + k] = np.float32(positions[v, 2])
            f[VX + k], f[VY + k], f[VZ + k] = _view_dir(eye, positions[v, 0], positions[v, 1],
                                                        positions[v, 2])
            f[NX + k], f[NY + k], f[NZ + k] = normals[v, 0], normals[v, 1], normals[v, 2]
            if has_tangents:
                f[TX + k], f[TY + k], f[TZ + k] = tangents[v, 0], tangents[v, 1], tangents[v, 2]
            slot[k] = v
            material_of[k] = vertex_material[v]
            k += 1


@kernel
def shade_faces(shade_address, positions, faces, tangents, face_material, face_mode, lighting,
                two_sided, out):
    """Flat: the illumination once per triangle at its centroid with its face normal (and
    the mean of its corners' tangents, signs aligned: `tangents` (V, 3), or one row when no
    face needs one)."""
    shade_fn = entry_at(shade_address)
    has_tangents = tangents.shape[0] == positions.shape[0]
    eye = lighting.eye
    f = np.zeros(POINT_COLUMNS * CHUNK, np.float32)
    slot = np.zeros(CHUNK, np.int64)
    material_of = np.zeros(CHUNK, np.int32)
    third = 1.0 / 3.0
    n = faces.shape[0]
    k = 0
    for t in range(n + 1):
        if k == CHUNK or (t == n and k > 0):
            _light_both_sides(shade_fn, f, slot, material_of, k, lighting, two_sided, out)
            k = 0
        if t < n and face_mode[t] == FLAT:
            a, b, c = faces[t, 0], faces[t, 1], faces[t, 2]
            cx = (positions[a, 0] + positions[b, 0] + positions[c, 0]) * third
            cy = (positions[a, 1] + positions[b, 1] + positions[c, 1]) * third
            cz = (positions[a, 2] + positions[b, 2] + positions[c, 2]) * third
            f[PX + k], f[PY + k], f[PZ + k] = np.float32(cx), np.float32(cy), np.float32(cz)
            f[VX + k], f[VY + k], f[VZ + k] = _view_dir(eye, cx, cy, cz)
            f[NX + k], f[NY + k], f[NZ + k] = _face_normal(positions, faces, t)
            if has_tangents:
                t1x, t1y, t1z = _aligned(tangents, a, b)
                t2x, t2y, t2z = _aligned(tangents, a, c)
                f[TX + k] = tangents[a, 0] + t1x + t2x
                f[TY + k] = tangents[a, 1] + t1y + t2y
                f[TZ + k] = tangents[a, 2] + t1z + t2z
            slot[k] = t
            material_of[k] = face_material[t]
            k += 1


# --------------------------------------------------------------------------------------------
# Samples into pixels

RUN = 4        # Phong points of one triangle in a row, at least: resolved in one vector loop


@inner_kernel
def _resolve_phong_run(g, count, corners, flip, eye):
    """Points 0..count-1 of the columns `g` (a view of a chunk's, from the run's first
    point), all of one Phong-shaded triangle whose corner positions and normals are
    `corners` (18 float32: P0 P1 P2 N0 N1 N2): the same arithmetic as _resolve's, a loop the
    compiler vectorizes. The normal is flipped when `flip`; a zero normal is left zero."""
    (p0x, p0y, p0z, p1x, p1y, p1z, p2x, p2y, p2z,
     n0x, n0y, n0z, n1x, n1y, n1z, n2x, n2y, n2z) = corners
    ex, ey, ez = eye[0], eye[1], eye[2]
    for j in range(count):
        b1 = max(g[B1 + j], _ZERO)
        b2 = max(g[B2 + j], _ZERO)
        total = b1 + b2
        over = total > _ONE
        b1 = b1 / total if over else b1
        b2 = b2 / total if over else b2
        w0 = _ONE - b1 - b2
        px = w0 * p0x + b1 * p1x + b2 * p2x
        py = w0 * p0y + b1 * p1y + b2 * p2y
        pz = w0 * p0z + b1 * p1z + b2 * p2z
        g[PX + j], g[PY + j], g[PZ + j] = px, py, pz
        nx, ny, nz = normalize(w0 * n0x + b1 * n1x + b2 * n2x,
                               w0 * n0y + b1 * n1y + b2 * n2y,
                               w0 * n0z + b1 * n1z + b2 * n2z)
        g[NX + j] = -nx if flip else nx
        g[NY + j] = -ny if flip else ny
        g[NZ + j] = -nz if flip else nz
        g[VX + j], g[VY + j], g[VZ + j] = normalize(np.float32(ex - px), np.float32(ey - py),
                                                    np.float32(ez - pz))


@inner_kernel
def _resolve_tangent_run(g, count, tangent_corners):
    """The tangents of points 0..count-1 of `g` (a run of _resolve_phong_run's, with the
    same clamped barycentrics) interpolated from the corners' `tangent_corners` (9 float32,
    signs aligned), not normalized: the formula makes them unit and normal to N."""
    t0x, t0y, t0z, t1x, t1y, t1z, t2x, t2y, t2z = tangent_corners
    for j in range(count):
        b1 = max(g[B1 + j], _ZERO)
        b2 = max(g[B2 + j], _ZERO)
        total = b1 + b2
        over = total > _ONE
        b1 = b1 / total if over else b1
        b2 = b2 / total if over else b2
        w0 = _ONE - b1 - b2
        g[TX + j] = w0 * t0x + b1 * t1x + b2 * t2x
        g[TY + j] = w0 * t0y + b1 * t1y + b2 * t2y
        g[TZ + j] = w0 * t0z + b1 * t1z + b2 * t2z


@inner_kernel
def _resolve(n, f, tri, material_of, surfaces, eye, want_normal):
    """Points 0..n-1 of a chunk from their sample records (tri, the barycentric columns):
    position, and for Phong shading normal (facing the viewer) and vector to the eye, to be
    lit (material_of = its material row); for flat and Gouraud the interpolated colour,
    unlit (material_of = -1). A run of RUN or more Phong points of one triangle goes
    through _resolve_phong_run (the same values, several points at once)."""
    positions, positions32, normals, faces, face_material, face_mode, vertex_colors, \
        face_colors, tangents = surfaces
    has_tangents = tangents.shape[0] == positions.shape[0]
    k = 0
    while k < n:
        sid = tri[k]
        t = sid >> 1
        end = k + 1
        while end < n and tri[end] == sid:
            end += 1
        if end - k >= RUN and face_mode[t] == PHONG:
            a, b, c = faces[t, 0], faces[t, 1], faces[t, 2]
            corners = (positions32[a, 0], positions32[a, 1], positions32[a, 2],
                       positions32[b, 0], positions32[b, 1], positions32[b, 2],
                       positions32[c, 0], positions32[c, 1], positions32[c, 2],
                       normals[a, 0], normals[a, 1], normals[a, 2],
                       normals[b, 0], normals[b, 1], normals[b, 2],
                       normals[c, 0], normals[c, 1], normals[c, 2])
            if has_tangents:
                # The tangents (corner signs aligned), with the run's weights.
                t1x, t1y, t1z = _aligned(tangents, a, b)
                t2x, t2y, t2z = _aligned(tangents, a, c)
                _resolve_tangent_run(f[k:], end - k, (tangents[a, 0], tangents[a, 1],
                                                      tangents[a, 2], t1x, t1y, t1z,
                                                      t2x, t2y, t2z))
            _resolve_phong_run(f[k:], end - k, corners, (sid & 1) == 1, eye)
            m = face_material[t]
            for j in range(k, end):
                material_of[j] = m
                if f[NX + j] == _ZERO and f[NY + j] == _ZERO and f[NZ + j] == _ZERO:
                    # The corner normals cancel here: the face's own normal.
                    nx, ny, nz = _face_normal(positions, faces, t)
                    if sid & 1:
                        nx, ny, nz = -nx, -ny, -nz
                    f[NX + j], f[NY + j], f[NZ + j] = nx, ny, nz
            k = end
            continue
        # Points one at a time.
        for j in range(k, end):
            t = sid >> 1
            back = sid & 1
            w0, w1, w2 = _clamp_barycentrics(f[B1 + j], f[B2 + j])
            a, b, c = faces[t, 0], faces[t, 1], faces[t, 2]
            mode = face_mode[t]
            px = w0 * positions32[a, 0] + w1 * positions32[b, 0] + w2 * positions32[c, 0]
            py = w0 * positions32[a, 1] + w1 * positions32[b, 1] + w2 * positions32[c, 1]
            pz = w0 * positions32[a, 2] + w1 * positions32[b, 2] + w2 * positions32[c, 2]
            f[PX + j], f[PY + j], f[PZ + j] = px, py, pz
            nx, ny, nz = _ZERO, _ZERO, _ZERO
            if mode == PHONG:
                nx, ny, nz = normalize(
                    w0 * normals[a, 0] + w1 * normals[b, 0] + w2 * normals[c, 0],
                    w0 * normals[a, 1] + w1 * normals[b, 1] + w2 * normals[c, 1],
                    w0 * normals[a, 2] + w1 * normals[b, 2] + w2 * normals[c, 2])
                if nx == _ZERO and ny == _ZERO and nz == _ZERO:
                    nx, ny, nz = _face_normal(positions, faces, t)    # the normals cancel
                if back:
                    nx, ny, nz = -nx, -ny, -nz
                f[VX + j], f[VY + j], f[VZ + j] = _view_dir(eye, px, py, pz)
                material_of[j] = face_material[t]
                if has_tangents:
                    t1x, t1y, t1z = _aligned(tangents, a, b)
                    t2x, t2y, t2z = _aligned(tangents, a, c)
                    f[TX + j] = w0 * tangents[a, 0] + w1 * t1x + w2 * t2x
                    f[TY + j] = w0 * tangents[a, 1] + w1 * t1y + w2 * t2y
                    f[TZ + j] = w0 * tangents[a, 2] + w1 * t1z + w2 * t2z
            else:
                if mode == FLAT:
                    f[CR + j] = face_colors[t, back, 0]
                    f[CG + j] = face_colors[t, back, 1]
                    f[CB + j] = face_colors[t, back, 2]
                    if want_normal:
                        nx, ny, nz = _face_normal(positions, faces, t)
                else:
                    f[CR + j] = (w0 * vertex_colors[a, back, 0] + w1 * vertex_colors[b, back, 0]
                                 + w2 * vertex_colors[c, back, 0])
                    f[CG + j] = (w0 * vertex_colors[a, back, 1] + w1 * vertex_colors[b, back, 1]
                                 + w2 * vertex_colors[c, back, 1])
                    f[CB + j] = (w0 * vertex_colors[a, back, 2] + w1 * vertex_colors[b, back, 2]
                                 + w2 * vertex_colors[c, back, 2])
                    if want_normal:
                        nx, ny, nz = normalize(
                            w0 * normals[a, 0] + w1 * normals[b, 0] + w2 * normals[c, 0],
                            w0 * normals[a, 1] + w1 * normals[b, 1] + w2 * normals[c, 1],
                            w0 * normals[a, 2] + w1 * normals[b, 2] + w2 * normals[c, 2])
                if back:
                    nx, ny, nz = -nx, -ny, -nz
                material_of[j] = -1
            f[NX + j], f[NY + j], f[NZ + j] = nx, ny, nz
        k = end


@inner_kernel
def _shade_chunk(shade_fn, n, f, slot, tri, material_of, colour, alpha, normal, surfaces,
                 lighting, deliver, rgba_row, normal_row, gain):
    """Shade points 0..n-1 of the chunk and deliver them to their samples (slot, in the row
    buffers colour, alpha, normal) as `deliver` says; PIXEL: to their pixels of the rows of
    the image rgba_row (W, 4) and normal_row (W, 3), times `gain`."""
    want_normal = deliver == SET_WITH_NORMAL or deliver == PIXEL_WITH_NORMAL
    _resolve(n, f, tri, material_of, surfaces, lighting.eye, want_normal)
    _shade(shade_fn, f, material_of, n, lighting, 1)
    if deliver == PIXEL or deliver == PIXEL_WITH_NORMAL:
        # The box filter of one sample: c / 1 * gain, the same bits as c * gain.
        for k in range(n):
            x = slot[k]
            rgba_row[x, 0] = min(f[CR + k] * gain, _MAX)
            rgba_row[x, 1] = min(f[CG + k] * gain, _MAX)
            rgba_row[x, 2] = min(f[CB + k] * gain, _MAX)
            rgba_row[x, 3] = _ONE
            if want_normal:
                normal_row[x, 0] = f[NX + k]
                normal_row[x, 1] = f[NY + k]
                normal_row[x, 2] = f[NZ + k]
        return
    if deliver == OVER:
        materials = lighting.materials
        face_material = surfaces.face_material
        for k in range(n):
            s = slot[k]
            op = materials[face_material[tri[k] >> 1], M_OPACITY]
            colour[s, 0] = op * f[CR + k] + (_ONE - op) * colour[s, 0]
            colour[s, 1] = op * f[CG + k] + (_ONE - op) * colour[s, 1]
            colour[s, 2] = op * f[CB + k] + (_ONE - op) * colour[s, 2]
            alpha[s] = op + (_ONE - op) * alpha[s]
        return
    for k in range(n):
        s = slot[k]
        colour[s, 0] = f[CR + k]
        colour[s, 1] = f[CG + k]
        colour[s, 2] = f[CB + k]
        if want_normal:
            normal[s, 0] = f[NX + k]
            normal[s, 1] = f[NY + k]
            normal[s, 2] = f[NZ + k]


@inner_kernel
def _sort_fragments(lq, lid, lo, count, order):
    """order[0..count) = the fragments lo.. of one sample, far to near (small 1/w first; at
    equal depth the later-drawn first, so the first-drawn ends on top)."""
    for i in range(count):
        j = i
        while j > 0 and (lq[lo + order[j - 1]] > lq[lo + i] or
                         (lq[lo + order[j - 1]] == lq[lo + i]
                          and lid[lo + order[j - 1]] < lid[lo + i])):
            order[j] = order[j - 1]
            j -= 1
        order[j] = i


@called_kernel
def _shade_pixel_row(shade_fn, gy, first_row, ws, band, layers, has_layers, chunk, row, order,
                     surfaces, lighting, image, per_axis, background, gain, want_aovs):
    """Row gy of pixels (the image's columns only) from its per_axis rows of samples, rows
    first_row.. of the band's buffers (ws samples wide): shade the opaque surface of every
    sample, composite its transparent fragments over it, box-filter each group of samples
    into its pixel."""
    bq, bid, bb1, bb2, _ = band
    lstart, _, lq, lid, lb1, lb2 = layers
    f, slot, tri, material_of = chunk
    colour, alpha, normal = row
    rgba, depth_out, normal_out, _, _, first_image_row, first_column = image
    iy = gy - first_image_row                 # the row of the part of the image made here
    width = rgba.shape[1]                     # the pixels of the row made here
    cws = width * per_axis                    # their samples per row of samples
    skip = ws - cws                           # the samples of a row outside them
    total = per_axis * cws
    has_env = background.shape[0] > 3         # an environment behind, per sample
    # Phase 0: the opaque surfaces (the background where there is none); phase 1: the
    # transparent fragments. Points go to the chunk as they come; a full chunk is shaded.
    for phase in range(2 if has_layers else 1):
        deliver = (SET_WITH_NORMAL if want_aovs else SET) if phase == 0 else OVER
        cursor = 0             # the sample made here, sy * cws + cx
        cx = 0                 # its column among those made here
        bs = first_row * ws + first_column * per_axis    # its place in the band's buffers
        next_fragment = 0      # phase 1: of the cursor's fragments, the next to shade
        count = 0
        while cursor < total:
            n = 0
            while cursor < total and n < CHUNK:
                if phase == 0:
                    sid = bid[bs]
                    if sid >= 0:
                        slot[n] = cursor
                        tri[n] = sid
                        f[B1 + n] = bb1[bs]
                        f[B2 + n] = bb2[bs]
                        alpha[cursor] = _ONE
                        n += 1
                    elif has_env:
                        er, eg, eb = _environment_backdrop(
                            background, lighting, first_column * per_axis + cx,
                            gy * per_axis + cursor // cws)
                        colour[cursor, 0] = er
                        colour[cursor, 1] = eg
                        colour[cursor, 2] = eb
                        alpha[cursor] = _ZERO
                    else:
                        colour[cursor, 0] = background[0]
                        colour[cursor, 1] = background[1]
                        colour[cursor, 2] = background[2]
                        alpha[cursor] = _ZERO
                    cursor += 1
                    bs += 1
                    cx += 1
                    if cx == cws:
                        cx = 0
                        bs += skip
                    continue
                lo = lstart[bs]
                if next_fragment == 0:
                    count = min(lstart[bs + 1] - lo, MAX_LAYERS)
                    if count > 0:
                        _sort_fragments(lq, lid, lo, count, order)
                if next_fragment < count:
                    kk = lo + order[next_fragment]
                    slot[n] = cursor
                    tri[n] = lid[kk]
                    f[B1 + n] = lb1[kk]
                    f[B2 + n] = lb2[kk]
                    n += 1
                    next_fragment += 1
                if next_fragment >= count:
                    next_fragment = 0
                    cursor += 1
                    bs += 1
                    cx += 1
                    if cx == cws:
                        cx = 0
                        bs += skip
            if n > 0:
                _shade_chunk(shade_fn, np.int64(n), f, slot, tri, material_of, colour, alpha,
                             normal, surfaces, lighting, np.int64(deliver), rgba[iy],
                             normal_out[0], gain)
    # Box-filter each per_axis x per_axis group of samples into its pixel.
    samples_per_pixel = np.float32(per_axis * per_axis)
    shaded = 0
    for gx in range(width):
        r = _ZERO
        g = _ZERO
        b = _ZERO
        a = _ZERO
        covered = False
        best_q = _ZERO
        best = 0
        for sy in range(per_axis):
            brow = (first_row + sy) * ws + (first_column + gx) * per_axis
            crow = sy * cws + gx * per_axis
            for sx in range(per_axis):
                cs = crow + sx
                r += colour[cs, 0]
                g += colour[cs, 1]
                b += colour[cs, 2]
                a += alpha[cs]
                bs = brow + sx
                if bid[bs] >= 0:
                    covered = True
                    if bq[bs] > best_q:
                        best_q = bq[bs]
                        best = cs
                if has_layers and lstart[bs + 1] > lstart[bs]:
                    covered = True
        rgba[iy, gx, 0] = min(r / samples_per_pixel * gain, _MAX)
        rgba[iy, gx, 1] = min(g / samples_per_pixel * gain, _MAX)
        rgba[iy, gx, 2] = min(b / samples_per_pixel * gain, _MAX)
        rgba[iy, gx, 3] = a / samples_per_pixel
        shaded += 1 if covered else 0
        if want_aovs and best_q > _ZERO:
            depth_out[iy, gx] = _ONE / best_q
            normal_out[iy, gx, 0] = normal[best, 0]
            normal_out[iy, gx, 1] = normal[best, 1]
            normal_out[iy, gx, 2] = normal[best, 2]
    return shaded


@called_kernel
def _shade_pixel_row_direct(shade_fn, gy, first_row, ws, band, chunk, row, surfaces, lighting,
                            image, background, gain, want_aovs):
    """Row gy of pixels (the image's columns only), one sample each and no transparent
    fragments: each pixel's value straight from its sample (the background times gain where
    nothing is); returns how many a surface covers."""
    bq, bid, bb1, bb2, _ = band
    f, slot, tri, material_of = chunk
    colour, alpha, normal = row
    rgba, depth_out, normal_out, _, _, first_image_row, first_column = image
    iy = gy - first_image_row                 # the row of the part of the image made here
    rgba_row = rgba[iy]
    normal_row = normal_out[iy] if want_aovs else normal_out[0]
    deliver = np.int64(PIXEL_WITH_NORMAL if want_aovs else PIXEL)
    width = rgba.shape[1]                     # the pixels of the row made here
    bg_r = min(background[0] * gain, _MAX)
    bg_g = min(background[1] * gain, _MAX)
    bg_b = min(background[2] * gain, _MAX)
    has_env = background.shape[0] > 3         # an environment behind, per pixel
    bs = first_row * ws + first_column        # the band's sample of the first pixel
    shaded = 0
    n = 0
    for x in range(width + 1):
        if n == CHUNK or (x == width and n > 0):
            _shade_chunk(shade_fn, np.int64(n), f, slot, tri, material_of, colour, alpha, normal,
                         surfaces, lighting, deliver, rgba_row, normal_row, gain)
            n = 0
        if x == width:
            break
        sid = bid[bs + x]
        if sid >= 0:
            slot[n] = x
            tri[n] = sid
            f[B1 + n] = bb1[bs + x]
            f[B2 + n] = bb2[bs + x]
            n += 1
            shaded += 1
            if want_aovs:
                depth_out[iy, x] = _ONE / bq[bs + x]
        else:
            rgba_row[x, 0] = bg_r
            rgba_row[x, 1] = bg_g
            rgba_row[x, 2] = bg_b
            rgba_row[x, 3] = _ZERO
    # The environment behind, where nothing is: a pass of its own, so that the row's loop
    # above stays the plain one a scene without an environment runs.
    if has_env:
        for x in range(width):
            if bid[bs + x] < 0:
                er, eg, eb = _environment_backdrop(background, lighting, first_column + x, gy)
                rgba_row[x, 0] = min(er * gain, _MAX)
                rgba_row[x, 1] = min(eg * gain, _MAX)
                rgba_row[x, 2] = min(eb * gain, _MAX)
    return shaded


@called_kernel
def _layer_lists(start, fill, total):
    """Layers of `total` transparent fragments indexed by `start` and `fill` (a kernel of its
    own: its arrays' allocation compiled and cached once, not in the band kernel)."""
    return Layers(start, fill, np.empty(total, np.float32), np.empty(total, np.int32),
                  np.empty(total, np.float32), np.empty(total, np.float32))


@inline_kernel
def _render_band(shade_fn, band, setup, glass, surfaces, lighting, image, scratch, chunk,
                 per_axis, background, gain, want_aovs, layer_capacity):
    """One band of the image (`scratch`: this thread's share, `chunk` its shading points);
    returns how many transparent fragments it holds, minus that when they pass
    `layer_capacity` (and the band is left undone)."""
    sq, sid, sb1, sb2, lstart, lfill, colour, alpha, normal, order, no_count = scratch
    ws = setup.width
    band_lo = band * setup.band_rows
    band_hi = min(band_lo + setup.band_rows, setup.height)
    n_local = (band_hi - band_lo) * ws
    # The opaque surfaces, nearest first.
    for i in range(n_local):
        sq[i] = _ZERO
        sid[i] = EMPTY
    samples = Samples(sq, sid, sb1, sb2, image.fragments)
    layers = Layers(lstart, lfill, sq, sid, sb1, sb2)
    raster_band(band, band_lo, setup, np.int64(OPAQUE), samples, layers)
    # The transparent fragments in front of them, counted, then listed per sample.
    has_layers = False
    total = 0
    if glass.band_start[band + 1] > glass.band_start[band]:
        for i in range(n_local + 1):
            lstart[i] = 0
        front = Samples(sq, sid, sb1, sb2, no_count)
        total = raster_band(band, band_lo, glass, np.int64(COUNT_LAYERS), front, layers)
        if total > layer_capacity:
            return -total
        if total > 0:
            for i in range(n_local):
                lstart[i + 1] += lstart[i]
                lfill[i] = 0
            layers = _layer_lists(lstart, lfill, total)
            raster_band(band, band_lo, glass, np.int64(FILL_LAYERS), front, layers)
            has_layers = True
    # Shade and filter each row of pixels.
    row = (colour, alpha, normal)
    shaded = 0
    first_row = max(band_lo // per_axis, image.first_row)
    last_row = min(band_hi // per_axis, image.first_row + image.rgba.shape[0])
    for gy in range(first_row, last_row):
        if per_axis == 1 and not has_layers:
            shaded += _shade_pixel_row_direct(shade_fn, gy, gy - band_lo, ws, samples, chunk,
                                              row, surfaces, lighting, image, background, gain,
                                              want_aovs)
        else:
            shaded += _shade_pixel_row(shade_fn, gy, gy * per_axis - band_lo, ws, samples,
                                       layers, has_layers, chunk, row, order, surfaces,
                                       lighting, image, per_axis, background, gain, want_aovs)
    image.covered[band] = shaded
    return total


def callee_arguments(band_args):
    """Arguments like those render_bands gives the kernels it calls (worker 0's share of
    the scratch, a chunk of shading points, a row of the image), built as it builds them:
    for compiling those kernels before it, with the types it will call them with
    (warmup.compile_callee, pipeline._variant). `band_args`: render_bands' own arguments
    after the worker numbers and the entry point. Returns kernel name -> arguments; the
    entry point's place among _shade_chunk's and the row kernels' is None (its type:
    jit.shading_entry_type)."""
    (setup, _, surfaces, lighting, image, scratch, per_axis, background, gain,
     want_aovs) = band_args[:10]
    sq, sid, sb1, sb2, lstart, lfill, colour, alpha, normal, order = (a[0] for a in scratch[:10])
    chunk = (scratch.points[0], scratch.point_slot[0], scratch.point_tri[0],
             scratch.point_material[0])
    samples = Samples(sq, sid, sb1, sb2, image.fragments)
    layers = Layers(lstart, lfill, sq, sid, sb1, sb2)
    row = (colour, alpha, normal)
    zero = np.int64(0)
    return {
        "raster_band": (zero, zero, setup, np.int64(OPAQUE), samples, layers),
        "_shade_chunk": (None, zero, *chunk, colour, alpha, normal, surfaces,
                         lighting, np.int64(SET), image.rgba[0], image.normal[0], gain),
        "_shade_pixel_row": (None, zero, zero, setup.width, samples, layers, False, chunk,
                             row, order, surfaces, lighting, image, per_axis, background,
                             gain, want_aovs),
        "_shade_pixel_row_direct": (None, zero, zero, setup.width, samples, chunk, row,
                                    surfaces, lighting, image, background, gain, want_aovs),
        "_layer_lists": (lstart, lfill, zero),
        "_environment_backdrop": (background, lighting, zero, zero),
    }


@kernel
def render_bands(worker, workers, shade_address, setup, glass, surfaces, lighting, image, scratch,
                 per_axis, background, gain, want_aovs, layer_capacity, band_status):
    """The bands worker, worker + workers, ... of those that hold the rows of `image` (several
    workers run at once on threads of their own, each with its share of `scratch`): the
    opaque triangles of `setup`, the transparent ones of `glass`; band_status gets each
    band's transparent fragments (negative: too many, the band undone)."""
    shade_fn = entry_at(shade_address)
    # The bundles it reads, borrowed (jit.borrowed: its caller holds them until it returns),
    # so that handing them to the band's kernels and making their views counts no
    # references. (Not the image, which it writes: Numba's dead-code pass may drop a write
    # to an array taken out of a bundle made in the kernel.)
    setup, glass, surfaces, lighting, scratch, background = borrowed(
        (setup, glass, surfaces, lighting, scratch, background))
    (s_q, s_id, s_b1, s_b2, s_lstart, s_lfill, s_colour, s_alpha, s_normal, s_order,
     s_points, s_slot, s_tri, s_material, s_no_count) = scratch
    mine = (s_q[worker], s_id[worker], s_b1[worker], s_b2[worker], s_lstart[worker],
            s_lfill[worker], s_colour[worker], s_alpha[worker], s_normal[worker],
            s_order[worker], s_no_count[worker])
    chunk = (s_points[worker], s_slot[worker], s_tri[worker], s_material[worker])
    # The bands that hold rows of the part of the image being made.
    first_band = image.first_row * per_axis // setup.band_rows
    last_band = ((image.first_row + image.rgba.shape[0]) * per_axis - 1) // setup.band_rows
    for band in range(first_band + worker, last_band + 1, workers):
        band_status[band] = _render_band(shade_fn, band, setup, glass, surfaces, lighting,
                                         image, mine, chunk, per_axis, background, gain,
                                         want_aovs, layer_capacity)
