"""The illumination formula (SCENE_FORMAT.md, "Illumination"); knows nothing of pixels.

    I_c = emission_c + k_a Ia_c color_c
        + sum over lights  A S V Il_c ( k_d color_c max(N.L, 0)
                                      + [N.L > 0] W(theta) specular_color_c max(R.V, 0)^n )

with R = 2 (N.L) N - L, (N.H) for Blinn's variant, (N.H)^e for the anisotropic one (the
Ashikhmin-Shirley exponent e from n_u, n_v and the tangent frame: `anisotropic_power`),
W = k_s F(theta) (theta between N and L),
A = 1 / (c + l d + q d^2), S the spot factor (times a light profile's candela table:
`profile_factor`) and V the shadow-map visibility; then fog. All
float32; powers and exponentials come from vmath.py, so the loops vectorize.

Spectral rendering (the SPECTRAL flag, `[render] wavelengths` > 3: spectral.py): the formula
per band is linear in each band's colours, and the image is linear in the band values (to
linear sRGB by the spectra table's 3 x B matrix), so the per-light and per-material
products are integrated once per light and material run — D = to_rgb (Il(l) color(l)),
S = to_rgb (Il(l) specular_color(l)) — and the point loop is the RGB one with D and S in
place of Il_c color_c and Il_c specular_color_c. Emission, fog and background need no bands:
a colour's spectrum integrates back to exactly that colour. A tabulated ior makes F differ
per band: the highlight is then added band by band (with RGB, per channel at the primaries'
dominant wavelengths), k_s F(l) times the band's coefficients. The anisotropic highlight's
(N.H)^e and a light profile's factor (in A S) are the same in every band: each path takes
them as the RGB one does.

The formula runs over a *chunk* of shading points held as columns (position, normal, vector
to the eye, ...: pack.Points), the lights in the outer loop and the points in the inner one,
so each inner loop is the same arithmetic on many points and the vector units do several at
once. Where the points come from (the samples of the image, Gouraud's vertices, flat faces'
centroids) is resolve.py's business; it calls `shade_points`, a C entry point, through a
pointer, so the image's kernels are compiled once while this module is compiled per variant.

This module is the template of the per-scene kernel variants (`variants.py`): the flags below
are replaced by the effects a scene turns on, so the code of the others is not compiled.
(Transparency has no flag: it is compositing, which resolve.py does for every variant, and
only where a band holds transparent fragments.)
Imports here are absolute, so a generated copy imports the same modules.
"""
import math

import numpy as np

from renderer import jit
from renderer.jit import carray, inline_kernel, shading_entry
from renderer.pack import (
    ATT, CB, CG, CHUNK, COS, CR, FOG_COLOR, FOG_COLUMNS, FOG_DENSITY, FOG_END, FOG_MODE,
    FOG_START, L_ATTENUATION, L_COLUMNS, L_COS_CUTOFF, L_DIRECTION, L_EXPONENT, L_POSITION,
    L_RADIANCE, L_SHADOW_COUNT, L_SPECTRUM, L_TYPE, LIGHT_AREA_SAMPLE, LIGHT_DIRECTIONAL,
    LIGHT_SPOT, LX, LY, LZ, M_ANISOTROPIC, M_BAND_IOR, M_BLINN, M_COLOR, M_COLUMNS, M_EMISSION,
    M_ENV_ROW, M_FRESNEL, M_IOR, M_K, M_KA, M_KD, M_KR, M_KS, M_SHININESS, M_SHININESS_U,
    M_SHININESS_V, M_SPEC_COLOR, M_SPECTRUM, NDL, NX, NY, NZ, POINT_COLUMNS, PX, PY, PZ,
    S_COLUMNS, SP_BANDS, SP_TO_RGB, TX, TY, TZ, VX, VY, VZ, WEIGHT)
from renderer.pack import (
    L_PROFILE_FRONT, L_PROFILE_HORIZONTAL, L_PROFILE_OFFSET, L_PROFILE_SIDE, L_PROFILE_UP,
    L_PROFILE_VERTICAL)
from renderer.shade_once import (  # noqa: F401  (fresnel, _rgb_spectra: also shade's own names)
    _reflect_points, _rgb_spectra, band_highlights, fresnel, shadow_points)
from renderer.vmath import exp_neg, normalize, power

# --- effect flags (variants.py replaces this block) ---
AMBIENT = True
DIFFUSE = True
SPECULAR = True
FRESNEL = True
ANISOTROPY = True
ATTENUATION = True
SPOT = True
AREA = True
PROFILE = True
SHADOWS = True
EMISSION = True
FOG = True
REFLECTION = True
SPECTRAL = True
# --- end of effect flags ---

# A generated variant's kernels are called from its entry point alone; the template's (this
# module, all flags on) from Python too: the tests', and the accuracy study's `illuminate`.
kernel = jit.kernel if __name__ == "renderer.shade" else jit.inner_kernel

_ZERO = np.float32(0.0)
_ONE = np.float32(1.0)
_TWO = np.float32(2.0)
_HALF = np.float32(0.5)
_TINY = np.float32(1e-30)
_MAX = np.float32(np.finfo(np.float32).max)
#: below this length relative to its own, a tangent's part normal to N has no direction
_TANGENT_PARALLEL = np.float32(1e-4)


@inline_kernel
def fog_factor(fog, distance):
    """OpenGL's fog factor f at eye distance d, clamped to [0, 1]."""
    mode = fog[FOG_MODE]
    if mode == 0:
        span = fog[FOG_END] - fog[FOG_START]
        f = (fog[FOG_END] - distance) / span if span != _ZERO else _ONE
    elif mode == 1:
        f = exp_neg(fog[FOG_DENSITY] * distance)
    else:
        x = fog[FOG_DENSITY] * distance
        f = exp_neg(x * x)
    return min(max(f, _ZERO), _ONE)


# --------------------------------------------------------------------------------------------
# Light profiles (renderer/profile.py)

_DEGREES = np.float32(180.0 / math.pi)
_F90 = np.float32(90.0)
_F180 = np.float32(180.0)
_F270 = np.float32(270.0)
_F360 = np.float32(360.0)
_F540 = np.float32(540.0)


@inline_kernel
def _profile_cell(texels, first, count, x):
    """The cell [a_i, a_i+1] of the ascending angles texels[first:first + count] that holds
    x (clamped into their range) and x's fraction across it: (i, t); (0, 0) for one angle."""
    if count == 1:
        return 0, _ZERO
    lo = 0
    hi = count - 1
    x = min(max(x, texels[first]), texels[first + hi])
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if texels[first + mid] <= x:
            lo = mid
        else:
            hi = mid
    a = texels[first + lo]
    t = (x - a) / (texels[first + lo + 1] - a)
    return lo, min(max(t, _ZERO), _ONE)


@inline_kernel
def profile_factor(light, dx, dy, dz, texels):
    """The light's candela table (normalized to a maximum of 1) in the unit direction d from
    the light: vertical angle acos(d.up) (as atan2(|d x up|, d.up)), horizontal angle
    atan2(d.side, d.front) folded by
    the table's symmetry, bilinear in the angles (a + t (b - a): a constant table gives
    exactly its value), 0 beyond the vertical angles."""
    base = np.int64(light[L_PROFILE_OFFSET])
    n_v = np.int64(light[L_PROFILE_VERTICAL])
    n_h = np.int64(light[L_PROFILE_HORIZONTAL])
    # The angles from d's coordinates in the frame (atan2: accurate at the poles too).
    cos_gamma = dx * light[L_PROFILE_UP] + dy * light[L_PROFILE_UP + 1] \
        + dz * light[L_PROFILE_UP + 2]
    along = dx * light[L_PROFILE_FRONT] + dy * light[L_PROFILE_FRONT + 1] \
        + dz * light[L_PROFILE_FRONT + 2]
    across = dx * light[L_PROFILE_SIDE] + dy * light[L_PROFILE_SIDE + 1] \
        + dz * light[L_PROFILE_SIDE + 2]
    sin_gamma = np.float32(math.sqrt(along * along + across * across))
    gamma = np.float32(math.atan2(sin_gamma, cos_gamma)) * _DEGREES
    gamma = min(max(gamma, _ZERO), _F180)
    if gamma < texels[base] or gamma > texels[base + n_v - 1]:
        return _ZERO
    h0 = base + n_v
    phi = _ZERO
    if n_h > 1:
        phi = np.float32(math.atan2(across, along)) * _DEGREES
        if phi < _ZERO:
            phi += _F360
        # Fold by the symmetry the horizontal angles' range gives.
        first, last = texels[h0], texels[h0 + n_h - 1]
        if last == _F90:
            phi = _F360 - phi if phi > _F180 else phi
            phi = _F180 - phi if phi > _F90 else phi
        elif last == _F180:
            phi = _F360 - phi if phi > _F180 else phi
        elif first == _F90:
            phi = _F180 - phi if phi < _F90 else (_F540 - phi if phi > _F270 else phi)
    vi, vt = _profile_cell(texels, base, n_v, gamma)
    hi, ht = _profile_cell(texels, h0, n_h, phi)
    table = h0 + n_h
    v1 = min(vi + 1, n_v - 1)
    h1 = min(hi + 1, n_h - 1)
    c00 = texels[table + hi * n_v + vi]
    c01 = texels[table + hi * n_v + v1]
    c10 = texels[table + h1 * n_v + vi]
    c11 = texels[table + h1 * n_v + v1]
    low = c00 + vt * (c01 - c00)
    high = c10 + vt * (c11 - c10)
    return low + ht * (high - low)


# --------------------------------------------------------------------------------------------
# Bands

@inline_kernel
def _band_product(spectra, a, b, scale):
    """to_rgb (x_a x_b) scale: the linear sRGB of the product of the band values at offsets
    a and b of the spectra table (float64 sums), as three float32."""
    bands = np.int64(spectra[SP_BANDS])
    r = 0.0
    g = 0.0
    bl = 0.0
    for i in range(bands):
        p = np.float64(spectra[a + i]) * np.float64(spectra[b + i])
        r += np.float64(spectra[SP_TO_RGB + i]) * p
        g += np.float64(spectra[SP_TO_RGB + bands + i]) * p
        bl += np.float64(spectra[SP_TO_RGB + 2 * bands + i]) * p
    return np.float32(r * scale), np.float32(g * scale), np.float32(bl * scale)


# --------------------------------------------------------------------------------------------
# The formula over a chunk of points

@inline_kernel
def tangent_frame(nx, ny, nz, tx, ty, tz):
    """The unit tangent T normal to the unit N from an interpolated tangent t:
    normalize(t - (t.N) N); where t is (nearly) parallel to N or zero, Z's projection
    instead, then X's (the contract's fallbacks)."""
    for attempt in range(3):
        if attempt == 1:
            tx, ty, tz = _ZERO, _ZERO, _ONE
        elif attempt == 2:
            tx, ty, tz = _ONE, _ZERO, _ZERO
        d = tx * nx + ty * ny + tz * nz
        px, py, pz = tx - d * nx, ty - d * ny, tz - d * nz
        length2 = px * px + py * py + pz * pz
        if length2 > _TANGENT_PARALLEL * _TANGENT_PARALLEL * (tx * tx + ty * ty + tz * tz):
            return normalize(px, py, pz)
    return _ONE, _ZERO, _ZERO


@inline_kernel
def anisotropic_power(nx, ny, nz, tx, ty, tz, sx, sy, sz, n_u, n_v):
    """(N.H)^e with the Ashikhmin-Shirley exponent e = (n_u (H.T)^2 + n_v (H.B)^2) /
    (1 - (N.H)^2), B = N x T, for unit N, T (normal to N) and H = normalize(s), s = L + V
    (normalized as Blinn's H is); 0 where N.H <= 0. The
    denominator is taken as (H.T)^2 + (H.B)^2, which it equals for an orthonormal frame and
    a unit H, so that e is a weighted mean of n_u and n_v (exactly n for n_u = n_v: Blinn's
    highlight), with no cancellation where N.H nears 1; there, e = (n_u + n_v) / 2."""
    hx, hy, hz = normalize(sx, sy, sz)
    nh = nx * hx + ny * hy + nz * hz
    bx = ny * tz - nz * ty
    by = nz * tx - nx * tz
    bz = nx * ty - ny * tx
    ht = hx * tx + hy * ty + hz * tz
    hb = hx * bx + hy * by + hz * bz
    a = ht * ht
    b = hb * hb
    total = a + b
    e = (n_u * a + n_v * b) / total if total > _TINY else _HALF * (n_u + n_v)
    # A weighted mean is at least the smaller weight: so it stays > 0 where both exponents
    # are (their products with a, b can round to 0 for exponents near float32's smallest).
    return power(max(nh, _ZERO), max(e, min(n_u, n_v)))


@kernel
def _light_directions(f, n, light):
    """Unit vector L to one light and its A S (attenuation, spot and emitter factors) at
    points 0..n-1 of the columns `f` (pack.Points.f, or a view of it from a later point),
    into the LX, LY, LZ and ATT columns."""
    kind = light[L_TYPE]
    if kind == LIGHT_DIRECTIONAL:
        lx, ly, lz = -light[L_DIRECTION], -light[L_DIRECTION + 1], -light[L_DIRECTION + 2]
        for i in range(n):
            f[LX + i] = lx
            f[LY + i] = ly
            f[LZ + i] = lz
            f[ATT + i] = _ONE
        return
    spot = SPOT and kind == LIGHT_SPOT
    area = AREA and kind == LIGHT_AREA_SAMPLE
    c0, c1, c2 = light[L_ATTENUATION], light[L_ATTENUATION + 1], light[L_ATTENUATION + 2]
    ax, ay, az = light[L_DIRECTION], light[L_DIRECTION + 1], light[L_DIRECTION + 2]
    cos_cutoff = light[L_COS_CUTOFF]
    exponent = light[L_EXPONENT]
    for i in range(n):
        dx = light[L_POSITION] - f[PX + i]
        dy = light[L_POSITION + 1] - f[PY + i]
        dz = light[L_POSITION + 2] - f[PZ + i]
        d = np.float32(math.sqrt(dx * dx + dy * dy + dz * dz))
        lx, ly, lz = normalize(dx, dy, dz)
        if d == _ZERO:
            lx, ly, lz = f[NX + i], f[NY + i], f[NZ + i]   # at the point: head-on
        a_s = _ONE
        if ATTENUATION:
            a_s = _ONE / max(c0 + c1 * d + c2 * d * d, _TINY)
        if SPOT and spot:
            cos_axis = -(lx * ax + ly * ay + lz * az)
            a_s = a_s * power(max(cos_axis, _ZERO), exponent) if cos_axis >= cos_cutoff \
                else _ZERO
        if AREA and area:
            # The emitter's cosine towards the surface (one-sided).
            cos_e = -(lx * ax + ly * ay + lz * az)
            a_s *= max(cos_e, _ZERO)
        f[LX + i] = lx
        f[LY + i] = ly
        f[LZ + i] = lz
        f[ATT + i] = a_s


@kernel
def _illuminate_points(f, n, material, lights, ambient, shadow_maps, shadow_info, spectra):
    """The illumination formula at points 0..n-1 of the columns `f` (position, unit normal,
    unit vector to the eye; pack.Points.f or a view of it from a later point: loops from 0
    are loops the compiler can vectorize), all of one material row; the colour goes to the
    CR, CG, CB columns (linear sRGB: with bands, integrated)."""
    # Bands when the tables have them (the template, with every flag on, takes RGB rows too).
    spectral = SPECTRAL and material[M_SPECTRUM] >= _ZERO
    # Emission and ambient: the same at every point of the material.
    r0 = _ZERO
    g0 = _ZERO
    b0 = _ZERO
    if EMISSION:
        r0 += material[M_EMISSION]
        g0 += material[M_EMISSION + 1]
        b0 += material[M_EMISSION + 2]
    if AMBIENT:
        if SPECTRAL and spectral:
            # pack.sp_ambient: the ambient light's band values follow to_rgb.
            ar, ag, ab = _band_product(spectra, SP_TO_RGB + 3 * np.int64(spectra[SP_BANDS]),
                                       np.int64(material[M_SPECTRUM]),
                                       np.float64(material[M_KA]))
            r0 += ar
            g0 += ag
            b0 += ab
        else:
            r0 += material[M_KA] * ambient[0] * material[M_COLOR]
            g0 += material[M_KA] * ambient[1] * material[M_COLOR + 1]
            b0 += material[M_KA] * ambient[2] * material[M_COLOR + 2]
    for i in range(n):
        f[CR + i] = r0
        f[CG + i] = g0
        f[CB + i] = b0
    # Reflection: what the surface mirrors, before the lights.
    if REFLECTION and material[M_KR] > _ZERO and material[M_ENV_ROW] >= _ZERO:
        _reflect_points(f, n, material, shadow_maps, shadow_info, spectra)
    if not (DIFFUSE or SPECULAR):
        return
    kd = material[M_KD]
    ks = material[M_KS]
    shininess = material[M_SHININESS]
    blinn = material[M_BLINN] > _ZERO
    model = material[M_FRESNEL]
    ior = material[M_IOR]
    k_ext = material[M_K]
    specular = SPECULAR and ks > _ZERO
    anisotropic = ANISOTROPY and specular and material[M_ANISOTROPIC] > _ZERO
    n_u = material[M_SHININESS_U]
    n_v = material[M_SHININESS_V]
    if ANISOTROPY and anisotropic:
        # The tangent frame: T unit and normal to N at every point (B = N x T follows).
        for i in range(n):
            f[TX + i], f[TY + i], f[TZ + i] = tangent_frame(f[NX + i], f[NY + i], f[NZ + i],
                                                           f[TX + i], f[TY + i], f[TZ + i])
    # A tabulated ior: F per band, the highlight added band by band after the point loop.
    by_band = FRESNEL and specular and model > _ZERO and material[M_BAND_IOR] >= _ZERO
    joint = specular and not by_band
    cr, cg, cb = material[M_COLOR], material[M_COLOR + 1], material[M_COLOR + 2]
    sr, sg, sb = material[M_SPEC_COLOR], material[M_SPEC_COLOR + 1], material[M_SPEC_COLOR + 2]
    spectrum_at = np.int64(material[M_SPECTRUM])
    bands = np.int64(spectra[SP_BANDS])
    for li in range(lights.shape[0]):
        light = lights[li]
        _light_directions(f, n, light)
        for i in range(n):
            f[NDL + i] = f[NX + i] * f[LX + i] + f[NY + i] * f[LY + i] \
                + f[NZ + i] * f[LZ + i]
        # A light profile: its candela table in the direction from the light to the point.
        if PROFILE and light[L_PROFILE_VERTICAL] > _ZERO:
            for i in range(n):
                if f[ATT + i] != _ZERO:
                    f[ATT + i] *= profile_factor(light, -f[LX + i], -f[LY + i], -f[LZ + i],
                                                 shadow_maps)
        # Shadows: looked up only where the light would add something.
        if SHADOWS and light[L_SHADOW_COUNT] > _ZERO:
            shadow_points(f, n, light, shadow_maps, shadow_info)
        if SPECULAR and specular:
            # cos of the highlight's angle: R.V, or N.H for Blinn's variant; for the
            # anisotropic one the highlight's power itself, (N.H)^e.
            if ANISOTROPY and anisotropic:
                for i in range(n):
                    f[COS + i] = anisotropic_power(f[NX + i], f[NY + i], f[NZ + i], f[TX + i],
                                                   f[TY + i], f[TZ + i], f[LX + i] + f[VX + i],
                                                   f[LY + i] + f[VY + i], f[LZ + i] + f[VZ + i],
                                                   n_u, n_v)
            elif blinn:
                for i in range(n):
                    hx, hy, hz = normalize(f[LX + i] + f[VX + i], f[LY + i] + f[VY + i],
                                            f[LZ + i] + f[VZ + i])
                    f[COS + i] = f[NX + i] * hx + f[NY + i] * hy + f[NZ + i] * hz
            else:
                for i in range(n):
                    ndl = f[NDL + i]
                    rx = _TWO * ndl * f[NX + i] - f[LX + i]
                    ry = _TWO * ndl * f[NY + i] - f[LY + i]
                    rz = _TWO * ndl * f[NZ + i] - f[LZ + i]
                    f[COS + i] = rx * f[VX + i] + ry * f[VY + i] + rz * f[VZ + i]
            if FRESNEL and model > _ZERO and not by_band:
                for i in range(n):
                    f[WEIGHT + i] = ks * fresnel(model, f[NDL + i], ior, k_ext)
            else:
                for i in range(n):
                    f[WEIGHT + i] = ks
        if SPECTRAL and spectral:
            # The products of the light's and the material's spectra, integrated.
            light_at = np.int64(light[L_SPECTRUM])
            lr, lg, lb = _band_product(spectra, light_at, spectrum_at, 1.0)
            qr, qg, qb = _band_product(spectra, light_at, spectrum_at + bands, 1.0)
            for i in range(n):
                ndl = f[NDL + i]
                a_s = f[ATT + i]
                diffuse = kd * ndl if DIFFUSE else _ZERO
                highlight = _ZERO
                if ANISOTROPY and joint and anisotropic:
                    highlight = f[WEIGHT + i] * f[COS + i]
                elif joint:
                    highlight = f[WEIGHT + i] * power(max(f[COS + i], _ZERO), shininess)
                lit = a_s != _ZERO and ndl > _ZERO
                dr = a_s * (diffuse * lr + highlight * qr)
                dg = a_s * (diffuse * lg + highlight * qg)
                db = a_s * (diffuse * lb + highlight * qb)
                f[CR + i] += dr if lit else _ZERO
                f[CG + i] += dg if lit else _ZERO
                f[CB + i] += db if lit else _ZERO
        else:
            lr, lg, lb = light[L_RADIANCE], light[L_RADIANCE + 1], light[L_RADIANCE + 2]
            for i in range(n):
                ndl = f[NDL + i]
                a_s = f[ATT + i]
                diffuse = kd * ndl if DIFFUSE else _ZERO
                highlight = _ZERO
                if ANISOTROPY and joint and anisotropic:
                    highlight = f[WEIGHT + i] * f[COS + i]
                elif joint:
                    highlight = f[WEIGHT + i] * power(max(f[COS + i], _ZERO), shininess)
                # No light from behind the surface: [N.L > 0] gates the highlight too.
                lit = a_s != _ZERO and ndl > _ZERO
                dr = a_s * lr * (diffuse * cr + highlight * sr)
                dg = a_s * lg * (diffuse * cg + highlight * sg)
                db = a_s * lb * (diffuse * cb + highlight * sb)
                f[CR + i] += dr if lit else _ZERO
                f[CG + i] += dg if lit else _ZERO
                f[CB + i] += db if lit else _ZERO
        if FRESNEL and by_band:
            # A S V k_s max(cos, 0)^n where the light adds to the point, then F band by band.
            for i in range(n):
                a_s = f[ATT + i]
                lit = a_s != _ZERO and f[NDL + i] > _ZERO
                if ANISOTROPY and anisotropic:
                    h = a_s * ks * f[COS + i]
                else:
                    h = a_s * ks * power(max(f[COS + i], _ZERO), shininess)
                f[WEIGHT + i] = h if lit else _ZERO
            band_highlights(f, n, material, light, spectra, model, spectral)


# Inlined into the entry point at Numba's level: as a kernel of its own, its code (with the
# formula's linked in) went through LLVM once more for the entry point, in every variant.
@inline_kernel
def _shade_points(f, material_of, n, materials, lights, ambient, eye, shadow_maps, shadow_info,
                  fog, spectra, finish):
    """The formula at points 0..n-1 of a chunk, each run of points that share a material at
    once (material -1: not lit, their colour is already there); with `finish`, every colour
    kept finite and fogged."""
    i0 = 0
    while i0 < n:
        m = material_of[i0]
        i1 = i0 + 1
        while i1 < n and material_of[i1] == m:
            i1 += 1
        if m >= 0:
            _illuminate_points(f[i0:], i1 - i0, materials[m], lights, ambient, shadow_maps,
                               shadow_info, spectra)
        i0 = i1
    if not finish:
        return
    # Keep colours finite (sums of finite terms can pass float32's range), then fog.
    for k in range(n):
        f[CR + k] = min(f[CR + k], _MAX)
        f[CG + k] = min(f[CG + k], _MAX)
        f[CB + k] = min(f[CB + k], _MAX)
    if FOG:
        fog_r, fog_g, fog_b = fog[FOG_COLOR], fog[FOG_COLOR + 1], fog[FOG_COLOR + 2]
        for k in range(n):
            ex = np.float32(eye[0] - f[PX + k])
            ey = np.float32(eye[1] - f[PY + k])
            ez = np.float32(eye[2] - f[PZ + k])
            fk = fog_factor(fog, np.float32(math.sqrt(ex * ex + ey * ey + ez * ez)))
            f[CR + k] = fk * f[CR + k] + (_ONE - fk) * fog_r
            f[CG + k] = fk * f[CG + k] + (_ONE - fk) * fog_g
            f[CB + k] = fk * f[CB + k] + (_ONE - fk) * fog_b


@shading_entry
def shade_points(f, material, n, materials, n_materials, lights, n_lights, ambient, eye,
                 shadow_maps, n_texels, shadow_info, n_maps, fog, spectra, n_spectra, finish):
    """pack.SHADE_ARGUMENTS: the tables as arrays again, then `_shade_points`."""
    _shade_points(carray(f, (POINT_COLUMNS * CHUNK,), np.float32),
                  carray(material, (CHUNK,), np.int32), n,
                  carray(materials, (n_materials, M_COLUMNS), np.float32),
                  carray(lights, (n_lights, L_COLUMNS), np.float32),
                  carray(ambient, (3,), np.float32), carray(eye, (3,), np.float64),
                  carray(shadow_maps, (n_texels,), np.float32),
                  carray(shadow_info, (n_maps, S_COLUMNS), np.float64),
                  carray(fog, (FOG_COLUMNS,), np.float32),
                  carray(spectra, (n_spectra,), np.float32), finish != 0)


@kernel
def illuminate_with(n, p, v, material, lights, ambient, shadow_maps, shadow_info, spectra):
    """The illumination formula at one point: unit normal n, position p, unit vector v to the
    eye (tuples of float32); material is a row of the material table, `spectra` the spectra
    table its offsets point into. Returns (r, g, b). (The same chunk kernel as the image's,
    on a chunk of one point.)"""
    f = np.zeros(POINT_COLUMNS * CHUNK, dtype=np.float32)
    f[PX], f[PY], f[PZ] = p[0], p[1], p[2]
    f[NX], f[NY], f[NZ] = n[0], n[1], n[2]
    f[VX], f[VY], f[VZ] = v[0], v[1], v[2]
    _illuminate_points(f, 1, material, lights, ambient, shadow_maps, shadow_info, spectra)
    return f[CR], f[CG], f[CB]


@kernel
def illuminate_tangent_with(n, t, p, v, material, lights, ambient, shadow_maps, shadow_info,
                            spectra):
    """The illumination formula at one point: unit normal n, tangent t (for an anisotropic
    highlight), position p, unit vector v to the eye (tuples of float32); material is a row
    of the material table, `spectra` the spectra table its offsets point into. Returns
    (r, g, b). (The same chunk kernel as the image's, on a chunk of one point.)"""
    f = np.zeros(POINT_COLUMNS * CHUNK, dtype=np.float32)
    f[PX], f[PY], f[PZ] = p[0], p[1], p[2]
    f[NX], f[NY], f[NZ] = n[0], n[1], n[2]
    f[VX], f[VY], f[VZ] = v[0], v[1], v[2]
    f[TX], f[TY], f[TZ] = t[0], t[1], t[2]
    _illuminate_points(f, 1, material, lights, ambient, shadow_maps, shadow_info, spectra)
    return f[CR], f[CG], f[CB]


@kernel
def illuminate_with(n, p, v, material, lights, ambient, shadow_maps, shadow_info, spectra):
    """`illuminate_tangent_with` without a tangent (zero: the contract's fallbacks)."""
    return illuminate_tangent_with(n, (_ZERO, _ZERO, _ZERO), p, v, material, lights, ambient,
                                   shadow_maps, shadow_info, spectra)


@kernel
def illuminate_tangent(n, t, p, v, material, lights, ambient, shadow_maps, shadow_info):
    """`illuminate_tangent_with` for RGB rows without a spectra table (no tabulated ior)."""
    return illuminate_tangent_with(n, t, p, v, material, lights, ambient, shadow_maps,
                                   shadow_info, _rgb_spectra())


@kernel
def illuminate(n, p, v, material, lights, ambient, shadow_maps, shadow_info):
    """`illuminate_with` for RGB rows without a spectra table (no tabulated ior)."""
    return illuminate_with(n, p, v, material, lights, ambient, shadow_maps, shadow_info,
                           _rgb_spectra())
