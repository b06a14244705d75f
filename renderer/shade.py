"""The illumination formula (SCENE_FORMAT.md, "Illumination"), and the three polygon-shading
modes; knows nothing of pixels.

    I_c = emission_c + k_a Ia_c color_c
        + sum over lights  A S Il_c ( k_d color_c max(N.L, 0)
                                    + [N.L > 0] W specular_color_c max(R.V, 0)^n )

with R = 2 (N.L) N - L, (N.H) for Blinn's variant, W = k_s (Fresnel F = 1 until the
effects issue), A = 1 / (c + l d + q d^2) and S the spot factor. All float32.

- flat: evaluated once per triangle, at its centroid, with the geometric face normal;
- Gouraud: at the vertices (normals averaged from the adjacent faces), colours interpolated;
- Phong: per sample, with the interpolated normal renormalized.
`shade_samples` turns what the rasterizer left per sample into colours, and box-filters each
group of sqrt(n) x sqrt(n) samples; it reads sample records, not pixels.
"""
import math

import numpy as np

from .jit import kernel, parallel_kernel, prange
from .pack import (FLAT, GOURAUD, PHONG, L_ATTENUATION, L_COS_CUTOFF, L_DIRECTION, L_EXPONENT,
                   L_POSITION, L_RADIANCE, L_TYPE, LIGHT_DIRECTIONAL, LIGHT_SPOT, M_BLINN,
                   M_COLOR, M_EMISSION, M_KA, M_KD, M_KS, M_SHININESS, M_SPEC_COLOR)

_ZERO = np.float32(0.0)
_ONE = np.float32(1.0)
_TWO = np.float32(2.0)
_TINY = np.float32(1e-30)


@kernel
def _normalize(x, y, z):
    """Unit vector, or (0, 0, 0) for a zero (or non-finite) one."""
    length = math.sqrt(x * x + y * y + z * z)
    if not (length > _TINY and length < np.float32(np.inf)):
        return _ZERO, _ZERO, _ZERO
    inv = _ONE / np.float32(length)
    return x * inv, y * inv, z * inv


@kernel
def illuminate(n, p, v, material, lights, ambient):
    """The illumination formula at one point: unit normal n, position p, unit vector v to the
    eye (tuples of float32); material is a row of the material table. Returns (r, g, b)."""
    nx, ny, nz = n
    r = material[M_EMISSION] + material[M_KA] * ambient[0] * material[M_COLOR]
    g = material[M_EMISSION + 1] + material[M_KA] * ambient[1] * material[M_COLOR + 1]
    b = material[M_EMISSION + 2] + material[M_KA] * ambient[2] * material[M_COLOR + 2]
    kd = material[M_KD]
    ks = material[M_KS]
    shininess = material[M_SHININESS]
    blinn = material[M_BLINN] > _ZERO
    for i in range(lights.shape[0]):
        light = lights[i]
        # Direction L to the light, attenuation A and spot factor S.
        if light[L_TYPE] == LIGHT_DIRECTIONAL:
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
            denom = (light[L_ATTENUATION] + light[L_ATTENUATION + 1] * d
                     + light[L_ATTENUATION + 2] * d * d)
            a_s = _ONE / max(denom, _TINY)
            if light[L_TYPE] == LIGHT_SPOT:
                cos_axis = -(lx * light[L_DIRECTION] + ly * light[L_DIRECTION + 1]
                             + lz * light[L_DIRECTION + 2])
                if cos_axis >= light[L_COS_CUTOFF]:
                    a_s *= max(cos_axis, _ZERO) ** light[L_EXPONENT]
                else:
                    a_s = _ZERO
        if a_s == _ZERO:
            continue
        n_dot_l = nx * lx + ny * ly + nz * lz
        if n_dot_l <= _ZERO:
            continue                            # no diffuse, and [N.L > 0] gates the highlight
        diffuse = kd * n_dot_l
        highlight = _ZERO
        if ks > _ZERO:
            if blinn:
                hx, hy, hz = _normalize(lx + v[0], ly + v[1], lz + v[2])
                cos_spec = nx * hx + ny * hy + nz * hz
            else:
                rx = _TWO * n_dot_l * nx - lx
                ry = _TWO * n_dot_l * ny - ly
                rz = _TWO * n_dot_l * nz - lz
                cos_spec = rx * v[0] + ry * v[1] + rz * v[2]
            highlight = ks * max(cos_spec, _ZERO) ** shininess   # 0^0 = 1
        w = a_s
        r += w * light[L_RADIANCE] * (diffuse * material[M_COLOR]
                                      + highlight * material[M_SPEC_COLOR])
        g += w * light[L_RADIANCE + 1] * (diffuse * material[M_COLOR + 1]
                                          + highlight * material[M_SPEC_COLOR + 1])
        b += w * light[L_RADIANCE + 2] * (diffuse * material[M_COLOR + 2]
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
                   eye, two_sided, out):
    """Gouraud: the illumination at each needed vertex; out[v, 0] front, out[v, 1] back."""
    for v in prange(positions.shape[0]):
        if not needed[v]:
            continue
        p = (np.float32(positions[v, 0]), np.float32(positions[v, 1]),
             np.float32(positions[v, 2]))
        view = _view_dir(eye, positions[v, 0], positions[v, 1], positions[v, 2])
        n = (normals[v, 0], normals[v, 1], normals[v, 2])
        mat = materials[vertex_material[v]]
        out[v, 0, 0], out[v, 0, 1], out[v, 0, 2] = illuminate(n, p, view, mat, lights, ambient)
        if two_sided:
            nb = (-n[0], -n[1], -n[2])
            out[v, 1, 0], out[v, 1, 1], out[v, 1, 2] = illuminate(nb, p, view, mat, lights,
                                                                  ambient)


@parallel_kernel
def shade_faces(positions, faces, face_material, face_mode, materials, lights, ambient, eye,
                two_sided, out):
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
        out[f, 0, 0], out[f, 0, 1], out[f, 0, 2] = illuminate(n, p, view, mat, lights, ambient)
        if two_sided:
            nb = (-n[0], -n[1], -n[2])
            out[f, 1, 0], out[f, 1, 1], out[f, 1, 2] = illuminate(nb, p, view, mat, lights,
                                                                  ambient)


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


@kernel
def shade_sample(sample_id, sb1, sb2, positions, positions32, normals, faces, face_material,
                 face_mode, vertex_colors, face_colors, materials, lights, ambient, eye):
    """Colour and shading normal of one sample record (triangle id, barycentrics)."""
    f = sample_id >> 1
    back = sample_id & 1
    w0, w1, w2 = _clamp_barycentrics(sb1, sb2)
    a, b, c = faces[f, 0], faces[f, 1], faces[f, 2]
    mode = face_mode[f]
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
            p = (w0 * positions32[a, 0] + w1 * positions32[b, 0] + w2 * positions32[c, 0],
                 w0 * positions32[a, 1] + w1 * positions32[b, 1] + w2 * positions32[c, 1],
                 w0 * positions32[a, 2] + w1 * positions32[b, 2] + w2 * positions32[c, 2])
            view = _view_dir(eye, p[0], p[1], p[2])
            if nx == _ZERO and ny == _ZERO and nz == _ZERO:
                nx, ny, nz = _face_normal(positions, faces, f)    # the normals cancel
            if back:
                nx, ny, nz = -nx, -ny, -nz
            col = illuminate((nx, ny, nz), p, view, materials[face_material[f]], lights,
                             ambient)
            return col, (nx, ny, nz)
    if back:
        nx, ny, nz = -nx, -ny, -nz
    return col, (nx, ny, nz)


@parallel_kernel
def shade_samples(depth_q, sample_id, sample_b1, sample_b2, width, height, per_axis,
                  positions, positions32, normals, faces, face_material, face_mode,
                  vertex_colors, face_colors, materials, lights, ambient, eye, background,
                  gain, want_aovs, rgba, depth_out, normal_out, covered_out):
    """Shade every sample; box-filter each per_axis x per_axis group into one output row
    of rgba (background under the uncovered share, alpha = covered share, times gain)."""
    width_samples = width * per_axis
    n = np.float32(per_axis * per_axis)
    for gy in prange(height):
        for gx in range(width):
            r = _ZERO
            g = _ZERO
            b = _ZERO
            covered = 0
            best_q = _ZERO
            best_n = (_ZERO, _ZERO, _ZERO)
            for sy in range(per_axis):
                base = (gy * per_axis + sy) * width_samples + gx * per_axis
                for sx in range(per_axis):
                    s = base + sx
                    sid = sample_id[s]
                    if sid < 0:
                        continue
                    col, nrm = shade_sample(sid, sample_b1[s], sample_b2[s], positions,
                                            positions32, normals, faces, face_material,
                                            face_mode, vertex_colors, face_colors, materials,
                                            lights, ambient, eye)
                    r += col[0]
                    g += col[1]
                    b += col[2]
                    covered += 1
                    if depth_q[s] > best_q:
                        best_q = depth_q[s]
                        best_n = nrm
            empty = n - np.float32(covered)
            rgba[gy, gx, 0] = (r + empty * background[0]) / n * gain
            rgba[gy, gx, 1] = (g + empty * background[1]) / n * gain
            rgba[gy, gx, 2] = (b + empty * background[2]) / n * gain
            rgba[gy, gx, 3] = np.float32(covered) / n
            covered_out[gy, gx] = covered > 0
            if want_aovs:
                if covered > 0:
                    depth_out[gy, gx] = _ONE / best_q
                    normal_out[gy, gx, 0] = best_n[0]
                    normal_out[gy, gx, 1] = best_n[1]
                    normal_out[gy, gx, 2] = best_n[2]
