"""The illumination formula (SCENE_FORMAT.md, "Illumination") and the three polygon-shading
modes; knows nothing of pixels.

    I_c = emission_c + k_a Ia_c color_c
        + sum over lights  A S V Il_c ( k_d color_c max(N.L, 0)
                                      + [N.L > 0] W(theta) specular_color_c max(R.V, 0)^n )

with R = 2 (N.L) N - L, (N.H) for Blinn's variant, W = k_s F(theta) (theta between N and L),
A = 1 / (c + l d + q d^2), S the spot factor and V the shadow-map visibility; then fog. All
float32.

- flat: evaluated once per triangle, at its centroid, with the geometric face normal;
- Gouraud: at the vertices (normals averaged from the adjacent faces), colours interpolated;
- Phong: per sample, with the interpolated normal renormalized.
`shade_samples` turns what the rasterizer left per sample into colours (compositing any
transparent fragments in depth order) and box-filters each group of samples.

This module is also the template of the per-scene kernel variants (`variants.py`): the flags
below are replaced by the effects a scene turns on, so the code of the others is not compiled.
Imports here are absolute, so a generated copy imports the same modules.
"""
import math

import numpy as np

from renderer.jit import inline_kernel, kernel, parallel_kernel, prange
from renderer.pack import (
    FLAT, FOG_COLOR, FOG_DENSITY, FOG_END, FOG_MODE, FOG_START, GOURAUD, L_ATTENUATION,
    L_COS_CUTOFF, L_DIRECTION, L_EXPONENT, L_POSITION, L_RADIANCE, L_SHADOW_COUNT,
    L_SHADOW_FIRST, L_TYPE, LIGHT_AREA_SAMPLE, LIGHT_DIRECTIONAL, LIGHT_SPOT, M_BLINN, M_COLOR,
    M_EMISSION, M_FRESNEL, M_IOR, M_K, M_KA, M_KD, M_KS, M_OPACITY, M_SHININESS, M_SPEC_COLOR,
    S_BIAS, S_CLIP_FROM_WORLD, S_FAR, S_FILTER, S_NEAR, S_OFFSET, S_ORTHOGRAPHIC,
    S_RESOLUTION, S_SCALE)

# --- effect flags (variants.py replaces this block) ---
AMBIENT = True
DIFFUSE = True
SPECULAR = True
FRESNEL = True
ATTENUATION = True
SPOT = True
AREA = True
SHADOWS = True
TRANSPARENCY = True
EMISSION = True
FOG = True
# --- end of effect flags ---

_ZERO = np.float32(0.0)
_ONE = np.float32(1.0)
_TWO = np.float32(2.0)
_HALF = np.float32(0.5)
_TINY = np.float32(1e-30)
_MAX = np.float32(np.finfo(np.float32).max)
MAX_LAYERS = 256          # transparent fragments composited per sample (the first ones drawn)


@kernel
def _normalize(x, y, z):
    """Unit vector, or (0, 0, 0) for a zero (or non-finite) one."""
    length = math.sqrt(x * x + y * y + z * z)
    if not (length > _TINY and length < np.float32(np.inf)):
        return _ZERO, _ZERO, _ZERO
    inv = _ONE / np.float32(length)
    return x * inv, y * inv, z * inv


@kernel
def fresnel(model, cos_i, ior, k):
    """F(theta) for light arriving from air: 1 (none), Schlick's approximation, the exact
    unpolarized equations for a dielectric of index ior, or for a conductor of index ior + ik."""
    c = min(max(cos_i, _ZERO), _ONE)
    if model == 1:
        f0 = ((ior - _ONE) / (ior + _ONE)) ** 2
        return f0 + (_ONE - f0) * (_ONE - c) ** 5
    if model == 2:
        sin_t2 = (_ONE - c * c) / (ior * ior)
        if sin_t2 >= _ONE:
            return _ONE                          # total internal reflection (ior < 1)
        cos_t = np.float32(math.sqrt(_ONE - sin_t2))
        rs = (c - ior * cos_t) / (c + ior * cos_t)
        rp = (ior * c - cos_t) / (ior * c + cos_t)
        return _HALF * (rs * rs + rp * rp)
    if model == 3:
        cos2 = c * c
        sin2 = _ONE - cos2
        t0 = ior * ior - k * k - sin2
        a2b2 = np.float32(math.sqrt(t0 * t0 + np.float32(4.0) * ior * ior * k * k))
        t1 = a2b2 + cos2
        a = np.float32(math.sqrt(max(_HALF * (a2b2 + t0), _ZERO)))
        t2 = _TWO * a * c
        rs = (t1 - t2) / (t1 + t2)
        t3 = cos2 * a2b2 + sin2 * sin2
        t4 = t2 * sin2
        rp = rs * (t3 - t4) / (t3 + t4)
        return _HALF * (rp + rs)
    return _ONE


@kernel
def fog_factor(fog, distance):
    """OpenGL's fog factor f at eye distance d, clamped to [0, 1]."""
    mode = fog[FOG_MODE]
    if mode == 0:
        span = fog[FOG_END] - fog[FOG_START]
        f = (fog[FOG_END] - distance) / span if span != _ZERO else _ONE
    elif mode == 1:
        f = np.float32(math.exp(-fog[FOG_DENSITY] * distance))
    else:
        x = fog[FOG_DENSITY] * distance
        f = np.float32(math.exp(-x * x))
    return min(max(f, _ZERO), _ONE)


@kernel
def _cube_face(light, p):
    """The face of a light's cube map that looks towards p: +X, -X, +Y, -Y, +Z, -Z
    (shadows.CUBE_FACES' order), by the dominant axis of p - light."""
    dx = p[0] - light[L_POSITION]
    dy = p[1] - light[L_POSITION + 1]
    dz = p[2] - light[L_POSITION + 2]
    if abs(dx) >= abs(dy) and abs(dx) >= abs(dz):
        return 0 if dx > 0 else 1
    if abs(dy) >= abs(dz):
        return 2 if dy > 0 else 3
    return 4 if dz > 0 else 5


@kernel
def _map_visibility(info, p, n_dot_l, shadow_maps):
    """Visibility of p in one shadow map; -1 when p lies outside the map's frustum."""
    px, py, pz = np.float64(p[0]), np.float64(p[1]), np.float64(p[2])
    o = S_CLIP_FROM_WORLD
    cx = info[o] * px + info[o + 1] * py + info[o + 2] * pz + info[o + 3]
    cy = info[o + 4] * px + info[o + 5] * py + info[o + 6] * pz + info[o + 7]
    cz = info[o + 8] * px + info[o + 9] * py + info[o + 10] * pz + info[o + 11]
    cw = info[o + 12] * px + info[o + 13] * py + info[o + 14] * pz + info[o + 15]
    if not cw > 0.0:
        return np.float32(-1.0)
    x = cx / cw
    y = cy / cw
    if not (abs(x) <= 1.0 and abs(y) <= 1.0):
        return np.float32(-1.0)
    ortho = info[S_ORTHOGRAPHIC] > 0.0
    near = info[S_NEAR]
    far = info[S_FAR]
    depth = near + (cz / cw + 1.0) * 0.5 * (far - near) if ortho else cw
    res = np.int64(info[S_RESOLUTION])
    # Slope-scaled bias: a texel's footprint, tilted by the angle of incidence.
    texel = 2.0 * (1.0 if ortho else depth) / (res * info[S_SCALE])
    cos_t = max(np.float64(n_dot_l), 1e-3)
    tan_t = min(math.sqrt(max(1.0 - cos_t * cos_t, 0.0)) / cos_t, 10.0)
    radius = np.int64(info[S_FILTER])
    bias = texel * info[S_BIAS] * (1.0 + tan_t) * (radius + 1)
    tx = np.int64(math.floor((x + 1.0) * 0.5 * res))
    ty = np.int64(math.floor((1.0 - y) * 0.5 * res))
    offset = np.int64(info[S_OFFSET])
    lit = 0
    total = 0
    # Percentage-closer filtering over (2 radius + 1)^2 texels.
    for dy in range(-radius, radius + 1):
        for dx in range(-radius, radius + 1):
            ix = min(max(tx + dx, 0), res - 1)
            iy = min(max(ty + dy, 0), res - 1)
            total += 1
            if depth <= shadow_maps[offset + iy * res + ix] + bias:
                lit += 1
    return np.float32(lit / total)


@kernel
def shadow_visibility(light, p, n_dot_l, shadow_maps, shadow_info):
    """The share of the filter's texels from which the light sees p (1 outside its maps)."""
    first = np.int64(light[L_SHADOW_FIRST])
    count = np.int64(light[L_SHADOW_COUNT])
    if count == 6:
        # A cube map: the face towards p holds it (its neighbours, at an edge, by rounding).
        v = _map_visibility(shadow_info[first + _cube_face(light, p)], p, n_dot_l,
                            shadow_maps)
        if v >= _ZERO:
            return v
    for m in range(first, first + count):
        v = _map_visibility(shadow_info[m], p, n_dot_l, shadow_maps)
        if v >= _ZERO:
            return v
    return _ONE


@kernel
def illuminate(n, p, v, material, lights, ambient, shadow_maps, shadow_info):
    """The illumination formula at one point: unit normal n, position p, unit vector v to the
    eye (tuples of float32); material is a row of the material table. Returns (r, g, b)."""
    nx, ny, nz = n
    r = _ZERO
    g = _ZERO
    b = _ZERO
    if EMISSION:
        r += material[M_EMISSION]
        g += material[M_EMISSION + 1]
        b += material[M_EMISSION + 2]
    if AMBIENT:
        r += material[M_KA] * ambient[0] * material[M_COLOR]
        g += material[M_KA] * ambient[1] * material[M_COLOR + 1]
        b += material[M_KA] * ambient[2] * material[M_COLOR + 2]
    if not (DIFFUSE or SPECULAR):
        return r, g, b
    kd = material[M_KD]
    ks = material[M_KS]
    shininess = material[M_SHININESS]
    blinn = material[M_BLINN] > _ZERO
    for i in range(lights.shape[0]):
        light = lights[i]
        kind = light[L_TYPE]
        # Direction L to the light, attenuation A, spot factor S (a_s holds their product).
        if kind == LIGHT_DIRECTIONAL:
            lx, ly, lz = -light[L_DIRECTION], -light[L_DIRECTION + 1], -light[L_DIRECTION + 2]
            a_s = _ONE
        else:
            dx = light[L_POSITION] - p[0]
            dy = light[L_POSITION + 1] - p[1]
            dz = light[L_POSITION + 2] - p[2]
            d = np.float32(math.sqrt(dx * dx + dy * dy + dz * dz))
            lx, ly, lz = _normalize(dx, dy, dz)
            if d == _ZERO:
                lx, ly, lz = nx, ny, nz         # a light at the point itself: head-on
            a_s = _ONE
            if ATTENUATION:
                denom = (light[L_ATTENUATION] + light[L_ATTENUATION + 1] * d
                         + light[L_ATTENUATION + 2] * d * d)
                a_s = _ONE / max(denom, _TINY)
            if SPOT and kind == LIGHT_SPOT:
                cos_axis = -(lx * light[L_DIRECTION] + ly * light[L_DIRECTION + 1]
                             + lz * light[L_DIRECTION + 2])
                if cos_axis >= light[L_COS_CUTOFF]:
                    a_s *= max(cos_axis, _ZERO) ** light[L_EXPONENT]
                else:
                    a_s = _ZERO
            if AREA and kind == LIGHT_AREA_SAMPLE:
                # The emitter's cosine towards the surface (one-sided).
                cos_e = -(lx * light[L_DIRECTION] + ly * light[L_DIRECTION + 1]
                          + lz * light[L_DIRECTION + 2])
                a_s *= max(cos_e, _ZERO)
        if a_s == _ZERO:
            continue
        n_dot_l = nx * lx + ny * ly + nz * lz
        if n_dot_l <= _ZERO:
            continue                            # no diffuse, and [N.L > 0] gates the highlight
        if SHADOWS and light[L_SHADOW_COUNT] > _ZERO:
            a_s *= shadow_visibility(light, p, n_dot_l, shadow_maps, shadow_info)
            if a_s == _ZERO:
                continue
        diffuse = kd * n_dot_l if DIFFUSE else _ZERO
        highlight = _ZERO
        if SPECULAR and ks > _ZERO:
            if blinn:
                hx, hy, hz = _normalize(lx + v[0], ly + v[1], lz + v[2])
                cos_spec = nx * hx + ny * hy + nz * hz
            else:
                rx = _TWO * n_dot_l * nx - lx
                ry = _TWO * n_dot_l * ny - ly
                rz = _TWO * n_dot_l * nz - lz
                cos_spec = rx * v[0] + ry * v[1] + rz * v[2]
            weight = ks
            if FRESNEL:
                weight *= fresnel(material[M_FRESNEL], n_dot_l, material[M_IOR],
                                  material[M_K])
            highlight = weight * max(cos_spec, _ZERO) ** shininess   # 0^0 = 1
        r += a_s * light[L_RADIANCE] * (diffuse * material[M_COLOR]
                                        + highlight * material[M_SPEC_COLOR])
        g += a_s * light[L_RADIANCE + 1] * (diffuse * material[M_COLOR + 1]
                                            + highlight * material[M_SPEC_COLOR + 1])
        b += a_s * light[L_RADIANCE + 2] * (diffuse * material[M_COLOR + 2]
                                            + highlight * material[M_SPEC_COLOR + 2])
    return r, g, b


@kernel
def _view_dir(eye, px, py, pz):
    return _normalize(np.float32(eye[0] - px), np.float32(eye[1] - py), np.float32(eye[2] - pz))


@kernel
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


@parallel_kernel
def shade_vertices(positions, normals, vertex_material, needed, materials, lights, ambient,
                   eye, two_sided, shadow_maps, shadow_info, out):
    """Gouraud: the illumination at each needed vertex; out[v, 0] front, out[v, 1] back."""
    for v in prange(positions.shape[0]):
        if not needed[v]:
            continue
        p = (np.float32(positions[v, 0]), np.float32(positions[v, 1]),
             np.float32(positions[v, 2]))
        view = _view_dir(eye, positions[v, 0], positions[v, 1], positions[v, 2])
        n = (normals[v, 0], normals[v, 1], normals[v, 2])
        mat = materials[vertex_material[v]]
        out[v, 0, 0], out[v, 0, 1], out[v, 0, 2] = illuminate(
            n, p, view, mat, lights, ambient, shadow_maps, shadow_info)
        if two_sided:
            nb = (-n[0], -n[1], -n[2])
            out[v, 1, 0], out[v, 1, 1], out[v, 1, 2] = illuminate(
                nb, p, view, mat, lights, ambient, shadow_maps, shadow_info)


@parallel_kernel
def shade_faces(positions, faces, face_material, face_mode, materials, lights, ambient, eye,
                two_sided, shadow_maps, shadow_info, out):
    """Flat: the illumination once per triangle at its centroid with its face normal."""
    third = 1.0 / 3.0
    for f in prange(faces.shape[0]):
        if face_mode[f] != FLAT:
            continue
        a, b, c = faces[f, 0], faces[f, 1], faces[f, 2]
        cx = (positions[a, 0] + positions[b, 0] + positions[c, 0]) * third
        cy = (positions[a, 1] + positions[b, 1] + positions[c, 1]) * third
        cz = (positions[a, 2] + positions[b, 2] + positions[c, 2]) * third
        p = (np.float32(cx), np.float32(cy), np.float32(cz))
        view = _view_dir(eye, cx, cy, cz)
        n = _face_normal(positions, faces, f)
        mat = materials[face_material[f]]
        out[f, 0, 0], out[f, 0, 1], out[f, 0, 2] = illuminate(
            n, p, view, mat, lights, ambient, shadow_maps, shadow_info)
        if two_sided:
            nb = (-n[0], -n[1], -n[2])
            out[f, 1, 0], out[f, 1, 1], out[f, 1, 2] = illuminate(
                nb, p, view, mat, lights, ambient, shadow_maps, shadow_info)


@kernel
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
def shade_sample(sample_id, sb1, sb2, positions, positions32, normals, faces, face_material,
                 face_mode, vertex_colors, face_colors, materials, lights, ambient, eye,
                 shadow_maps, shadow_info, fog):
    """Colour and shading normal of one sample record (triangle id, barycentrics)."""
    f = sample_id >> 1
    back = sample_id & 1
    w0, w1, w2 = _clamp_barycentrics(sb1, sb2)
    a, b, c = faces[f, 0], faces[f, 1], faces[f, 2]
    mode = face_mode[f]
    px = w0 * positions32[a, 0] + w1 * positions32[b, 0] + w2 * positions32[c, 0]
    py = w0 * positions32[a, 1] + w1 * positions32[b, 1] + w2 * positions32[c, 1]
    pz = w0 * positions32[a, 2] + w1 * positions32[b, 2] + w2 * positions32[c, 2]
    if mode == FLAT:
        nx, ny, nz = _face_normal(positions, faces, f)
        col = (face_colors[f, back, 0], face_colors[f, back, 1], face_colors[f, back, 2])
    else:
        nx, ny, nz = _normalize(w0 * normals[a, 0] + w1 * normals[b, 0] + w2 * normals[c, 0],
                                w0 * normals[a, 1] + w1 * normals[b, 1] + w2 * normals[c, 1],
                                w0 * normals[a, 2] + w1 * normals[b, 2] + w2 * normals[c, 2])
        if mode == GOURAUD:
            col = (w0 * vertex_colors[a, back, 0] + w1 * vertex_colors[b, back, 0]
                   + w2 * vertex_colors[c, back, 0],
                   w0 * vertex_colors[a, back, 1] + w1 * vertex_colors[b, back, 1]
                   + w2 * vertex_colors[c, back, 1],
                   w0 * vertex_colors[a, back, 2] + w1 * vertex_colors[b, back, 2]
                   + w2 * vertex_colors[c, back, 2])
        else:
            if nx == _ZERO and ny == _ZERO and nz == _ZERO:
                nx, ny, nz = _face_normal(positions, faces, f)    # the normals cancel
            if back:
                nx, ny, nz = -nx, -ny, -nz
            view = _view_dir(eye, px, py, pz)
            col = illuminate((nx, ny, nz), (px, py, pz), view, materials[face_material[f]],
                             lights, ambient, shadow_maps, shadow_info)
            back = 0                                 # already facing the viewer
    return _finish(col, nx, ny, nz, back, px, py, pz, eye, fog)


@kernel
def _finish(col, nx, ny, nz, back, px, py, pz, eye, fog):
    """Flip a back face's normal, keep the colour finite, apply fog; a flat 6-tuple."""
    if back:
        nx, ny, nz = -nx, -ny, -nz
    # Sums of finite terms can pass float32's range: keep colours finite (never inf * 0).
    col = (min(col[0], _MAX), min(col[1], _MAX), min(col[2], _MAX))
    if FOG:
        ex = np.float32(eye[0] - px)
        ey = np.float32(eye[1] - py)
        ez = np.float32(eye[2] - pz)
        k = fog_factor(fog, np.float32(math.sqrt(ex * ex + ey * ey + ez * ez)))
        col = (k * col[0] + (_ONE - k) * fog[FOG_COLOR],
               k * col[1] + (_ONE - k) * fog[FOG_COLOR + 1],
               k * col[2] + (_ONE - k) * fog[FOG_COLOR + 2])
    return col[0], col[1], col[2], nx, ny, nz


@parallel_kernel
def shade_samples(depth_q, sample_id, sample_b1, sample_b2, width, height, per_axis,
                  positions, positions32, normals, faces, face_material, face_mode,
                  vertex_colors, face_colors, materials, lights, ambient, eye, background,
                  gain, shadow_maps, shadow_info, fog, frag_start, frag_q, frag_id, frag_b1,
                  frag_b2, want_aovs, rgba, depth_out, normal_out, covered_out):
    """Shade every sample; box-filter each per_axis x per_axis group into one output pixel
    (background under what is not covered, alpha = covered share, times gain: a float64, so
    that the product, not the gain, is clamped to float32's range). Transparent
    fragments (frag_start: each sample's slice of the frag_* lists) are composited over the
    opaque colour from the farthest to the nearest."""
    width_samples = width * per_axis
    n = np.float32(per_axis * per_axis)
    has_layers = frag_start.shape[0] > 1
    for gy in prange(height):
        order = np.empty(MAX_LAYERS, dtype=np.int64)     # one per row: rows run in parallel
        for gx in range(width):
            r = _ZERO
            g = _ZERO
            b = _ZERO
            alpha = _ZERO
            covered = False
            best_q = _ZERO
            best_n = (_ZERO, _ZERO, _ZERO)
            for sy in range(per_axis):
                base = (gy * per_axis + sy) * width_samples + gx * per_axis
                for sx in range(per_axis):
                    s = base + sx
                    sid = sample_id[s]
                    if sid >= 0:
                        sr, sg, sb, nx, ny, nz = shade_sample(
                            sid, sample_b1[s], sample_b2[s], positions, positions32, normals,
                            faces, face_material, face_mode, vertex_colors, face_colors,
                            materials, lights, ambient, eye, shadow_maps, shadow_info, fog)
                        sa = _ONE
                        covered = True
                        if depth_q[s] > best_q:
                            best_q = depth_q[s]
                            best_n = (nx, ny, nz)
                    else:
                        sr, sg, sb = background[0], background[1], background[2]
                        sa = _ZERO
                    if TRANSPARENCY and has_layers:
                        lo = frag_start[s]
                        hi = frag_start[s + 1]
                        if hi > lo:
                            covered = True
                            count = min(hi - lo, MAX_LAYERS)
                            # Sort this sample's fragments far to near (small 1/w first).
                            for i in range(count):
                                j = i
                                while j > 0 and (
                                        frag_q[lo + order[j - 1]] > frag_q[lo + i] or
                                        (frag_q[lo + order[j - 1]] == frag_q[lo + i]
                                         and frag_id[lo + order[j - 1]] < frag_id[lo + i])):
                                    order[j] = order[j - 1]
                                    j -= 1
                                order[j] = i
                            for i in range(count):
                                k = lo + order[i]
                                fr, fg, fb, _, _, _ = shade_sample(
                                    frag_id[k], frag_b1[k], frag_b2[k], positions, positions32,
                                    normals, faces, face_material, face_mode, vertex_colors,
                                    face_colors, materials, lights, ambient, eye, shadow_maps,
                                    shadow_info, fog)
                                op = materials[face_material[frag_id[k] >> 1], M_OPACITY]
                                sr = op * fr + (_ONE - op) * sr
                                sg = op * fg + (_ONE - op) * sg
                                sb = op * fb + (_ONE - op) * sb
                                sa = op + (_ONE - op) * sa
                    r += sr
                    g += sg
                    b += sb
                    alpha += sa
            rgba[gy, gx, 0] = min(r / n * gain, _MAX)
            rgba[gy, gx, 1] = min(g / n * gain, _MAX)
            rgba[gy, gx, 2] = min(b / n * gain, _MAX)
            rgba[gy, gx, 3] = alpha / n
            covered_out[gy, gx] = covered
            if want_aovs and best_q > _ZERO:
                depth_out[gy, gx] = _ONE / best_q
                normal_out[gy, gx, 0] = best_n[0]
                normal_out[gy, gx, 1] = best_n[1]
                normal_out[gy, gx, 2] = best_n[2]
