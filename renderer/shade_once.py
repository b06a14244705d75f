"""The parts of the illumination formula that no effect flag changes, compiled once for every
variant: Fresnel's W(theta), the highlight of a material with a tabulated ior band by band,
the shadow maps' visibility, the reflection term k_r F E(R_v), the RGB spectra table.
shade.py, the template of the variants, imports them, so a variant's compile loads these
compiled kernels (from Numba's cache) instead of compiling its own copies; `shadow_points`
(the shadow maps' lookups for a chunk of points and one light), `_reflect_points` and
`band_highlights` are calls there, once per chunk, by their symbol (`called_kernel`: their
machine code is not compiled again into each variant's). Knows nothing of pixels.
"""
import math

import numpy as np

from renderer.jit import called_kernel, inline_kernel, kernel
from renderer.lookup import reflected_at
from renderer.pack import (
    ATT, CB, CG, CR, L_POSITION, L_RADIANCE, L_SHADOW_COUNT, L_SHADOW_FIRST, L_SPECTRUM,
    M_BAND_IOR, M_ENV_ROW, M_FRESNEL, M_IOR, M_K, M_KR, M_REFLECT_ROW, M_SPEC_COLOR,
    M_SPECTRUM, NDL, NX, NY, NZ, PX, PY, PZ, S_BIAS, S_CLIP_FROM_WORLD, S_FAR, S_FILTER,
    S_NEAR, S_OFFSET, S_ORTHOGRAPHIC, S_RESOLUTION, S_SCALE, SP_BANDS, SP_TO_RGB, VX, VY, VZ,
    WEIGHT)

_ZERO = np.float32(0.0)
_ONE = np.float32(1.0)
_TWO = np.float32(2.0)
_HALF = np.float32(0.5)


# --------------------------------------------------------------------------------------------
# Fresnel

@inline_kernel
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


# --------------------------------------------------------------------------------------------
# Shadow maps (renderer/shadows.py makes them)

@inline_kernel
def _cube_face(light, px, py, pz):
    """The face of a light's cube map that looks towards p: +X, -X, +Y, -Y, +Z, -Z
    (shadows.CUBE_FACES' order), by the dominant axis of p - light."""
    dx = px - light[L_POSITION]
    dy = py - light[L_POSITION + 1]
    dz = pz - light[L_POSITION + 2]
    if abs(dx) >= abs(dy) and abs(dx) >= abs(dz):
        return 0 if dx > 0 else 1
    if abs(dy) >= abs(dz):
        return 2 if dy > 0 else 3
    return 4 if dz > 0 else 5


@inline_kernel
def _map_visibility(info, p_x, p_y, p_z, n_dot_l, shadow_maps):
    """Visibility of p in one shadow map; -1 when p lies outside the map's frustum."""
    px, py, pz = np.float64(p_x), np.float64(p_y), np.float64(p_z)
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


@inline_kernel
def shadow_visibility(light, px, py, pz, n_dot_l, shadow_maps, shadow_info):
    """The share of the filter's texels from which the light sees p (1 outside its maps)."""
    first = np.int64(light[L_SHADOW_FIRST])
    count = np.int64(light[L_SHADOW_COUNT])
    if count == 6:
        # A cube map: the face towards p holds it (its neighbours, at an edge, by rounding).
        v = _map_visibility(shadow_info[first + _cube_face(light, px, py, pz)], px, py, pz,
                            n_dot_l, shadow_maps)
        if v >= _ZERO:
            return v
    for m in range(first, first + count):
        v = _map_visibility(shadow_info[m], px, py, pz, n_dot_l, shadow_maps)
        if v >= _ZERO:
            return v
    return _ONE


@called_kernel
def shadow_points(f, n, light, shadow_maps, shadow_info):
    """f[ATT + i] times the light's shadow_visibility at each point 0..n-1 of the chunk
    columns `f` the light would add to (A S not 0 and N.L > 0; NDL holds N.L): one call per
    chunk and light, the lookups inlined into its loop (a call per point cost more than its
    lookups' arithmetic)."""
    for i in range(n):
        if f[ATT + i] != _ZERO and f[NDL + i] > _ZERO:
            f[ATT + i] *= shadow_visibility(light, f[PX + i], f[PY + i], f[PZ + i],
                                            f[NDL + i], shadow_maps, shadow_info)


# --------------------------------------------------------------------------------------------
# Reflection (renderer/reflection.py makes the maps, environment.py reads them)

@called_kernel
def _reflect_points(f, n, material, texels, maps, spectra):
    """Add k_r F(theta_v) E(R_v) specular_color at points 0..n-1 of the columns `f`:
    R_v = 2 (N.V) N - V (made unit; where it has no length, the eye is at the point, N
    instead), F the material's Fresnel at cos theta_v = N.V (per channel for a tabulated
    ior, read at the primaries' dominant wavelengths), E the reflection map over the
    environment (environment.reflected_at)."""
    kr = material[M_KR]
    model = material[M_FRESNEL]
    ior = material[M_IOR]
    k_ext = material[M_K]
    env = maps[np.int64(material[M_ENV_ROW])]
    first = np.int64(material[M_REFLECT_ROW])
    ior_at = np.int64(material[M_BAND_IOR])
    sr = kr * material[M_SPEC_COLOR]
    sg = kr * material[M_SPEC_COLOR + 1]
    sb = kr * material[M_SPEC_COLOR + 2]
    for i in range(n):
        nx, ny, nz = f[NX + i], f[NY + i], f[NZ + i]
        n_dot_v = nx * f[VX + i] + ny * f[VY + i] + nz * f[VZ + i]
        rx = _TWO * n_dot_v * nx - f[VX + i]
        ry = _TWO * n_dot_v * ny - f[VY + i]
        rz = _TWO * n_dot_v * nz - f[VZ + i]
        length = np.float32(math.sqrt(rx * rx + ry * ry + rz * rz))
        if length > _ZERO:
            rx, ry, rz = rx / length, ry / length, rz / length
        else:
            rx, ry, rz = nx, ny, nz
        er, eg, eb = reflected_at(maps, first, env, texels, f[PX + i], f[PY + i], f[PZ + i],
                                  rx, ry, rz)
        if model > _ZERO and ior_at >= 0:
            fr = fresnel(model, n_dot_v, spectra[ior_at], spectra[ior_at + 3])
            fg = fresnel(model, n_dot_v, spectra[ior_at + 1], spectra[ior_at + 4])
            fb = fresnel(model, n_dot_v, spectra[ior_at + 2], spectra[ior_at + 5])
        else:
            fr = fresnel(model, n_dot_v, ior, k_ext)
            fg = fr
            fb = fr
        f[CR + i] += fr * er * sr
        f[CG + i] += fg * eg * sg
        f[CB + i] += fb * eb * sb


# --------------------------------------------------------------------------------------------
# The spectra table of RGB

@called_kernel
def band_highlights(f, n, material, light, spectra, model, spectral):
    """The highlight of one light, band by band, for a material whose ior is tabulated:
    f[WEIGHT] holds A S V k_s max(cos, 0)^n where the light adds to the point (0 elsewhere);
    each band adds it times F(theta) at that band's n and k times the band's coefficients
    (to_rgb's column times Il(l) specular_color(l); with RGB, the channel's Il_c
    specular_color_c)."""
    bands = np.int64(spectra[SP_BANDS])
    ior_at = np.int64(material[M_BAND_IOR])
    for band in range(bands):
        ior = spectra[ior_at + band]
        k_ext = spectra[ior_at + bands + band]
        if spectral:
            c = spectra[np.int64(light[L_SPECTRUM]) + band] \
                * spectra[np.int64(material[M_SPECTRUM]) + bands + band]
            qr = spectra[SP_TO_RGB + band] * c
            qg = spectra[SP_TO_RGB + bands + band] * c
            qb = spectra[SP_TO_RGB + 2 * bands + band] * c
        else:
            c = light[L_RADIANCE + band] * material[M_SPEC_COLOR + band]
            qr = c if band == 0 else _ZERO
            qg = c if band == 1 else _ZERO
            qb = c if band == 2 else _ZERO
        for i in range(n):
            w = f[WEIGHT + i] * fresnel(model, f[NDL + i], ior, k_ext)
            f[CR + i] += w * qr
            f[CG + i] += w * qg
            f[CB + i] += w * qb


@kernel
def _rgb_spectra():
    """The spectra table of RGB rows without a tabulated ior: its header alone."""
    spectra = np.zeros(SP_TO_RGB + 12, dtype=np.float32)
    spectra[SP_BANDS] = 3.0
    for c in range(3):
        spectra[SP_TO_RGB + 4 * c] = _ONE
    return spectra
