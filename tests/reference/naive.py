"""Slow, obviously correct twins of the kernels, in plain Python (ints and floats).

The kernels are tested against these on random cases. Nothing here imports numba.
"""
import math

SUB = 256


# Projection and snapping --------------------------------------------------------------------
def snap_corner(clip, width, height):
    """Clip-space (x, y, z, w) -> snapped raster integers (X, Y) and 1/w, as the kernel does."""
    x, y, _, w = (float(c) for c in clip)
    xr = (x / w + 1.0) * 0.5 * width
    yr = (1.0 - y / w) * 0.5 * height
    return math.floor(xr * SUB + 0.5), math.floor(yr * SUB + 0.5), 1.0 / w


# Coverage: brute force over every sample centre, with exact integer edge functions ---------------
def edge(ax, ay, bx, by, px, py):
    return (bx - ax) * (py - ay) - (by - ay) * (px - ax)


def covered_samples(pts, width, height, cull_backfaces=True):
    """The set of (x, y) sample centres a triangle with snapped corners `pts` covers.

    The top-left rule: a centre exactly on an edge counts when that edge is a top edge
    (horizontal, the triangle below it) or a left edge (the triangle to its right).
    """
    (x0, y0), (x1, y1), (x2, y2) = pts
    area2 = edge(x0, y0, x1, y1, x2, y2)
    if area2 == 0:
        return set()
    if area2 > 0 and cull_backfaces:        # clockwise on the y-down grid is the front
        return set()
    if area2 < 0:
        (x1, y1), (x2, y2) = (x2, y2), (x1, y1)
    corners = [(x0, y0), (x1, y1), (x2, y2)]
    edges = [(corners[i], corners[(i + 1) % 3]) for i in range(3)]
    xs, ys = [p[0] for p in corners], [p[1] for p in corners]
    out = set()
    for sy in range(max(0, (min(ys) - 128) // SUB), min(height - 1, (max(ys) - 128) // SUB) + 1):
        for sx in range(max(0, (min(xs) - 128) // SUB), min(width - 1, (max(xs) - 128) // SUB) + 1):
            px, py = sx * SUB + 128, sy * SUB + 128
            inside = True
            for (ax, ay), (bx, by) in edges:
                e = edge(ax, ay, bx, by, px, py)
                dx, dy = bx - ax, by - ay
                top_left = dy < 0 or (dy == 0 and dx > 0)
                if not (e > 0 or (e == 0 and top_left)):
                    inside = False
                    break
            if inside:
                out.add((sx, sy))
    return out


# Interpolation: the seed's formulas, along the edges, then along the scanline ------------------
def seed_interpolate(pts, values, px, py):
    """The seed's Gouraud interpolation at the point (px, py) (floats, pixel units):
    I4 and I5 on the two edges the scanline y = py crosses, linearly in y
    (I4 = (y4 - y2)/(y1 - y2) I1 + (y1 - y4)/(y1 - y2) I2), then I_p between them in x."""
    hits = []
    for i in range(3):
        (xa, ya), (xb, yb) = pts[i], pts[(i + 1) % 3]
        va, vb = values[i], values[(i + 1) % 3]
        if ya == yb or not (min(ya, yb) <= py <= max(ya, yb)):
            continue
        fa = (py - yb) / (ya - yb)
        hits.append((fa * xa + (1 - fa) * xb, fa * va + (1 - fa) * vb))
    if not hits:
        raise ValueError("the scanline misses the triangle")
    (x4, i4), (x5, i5) = min(hits), max(hits)
    if x5 == x4:
        return i4
    return (x5 - px) / (x5 - x4) * i4 + (px - x4) / (x5 - x4) * i5


# Clipping: one plane at a time, on lists ------------------------------------------------------
def clip_polygon(poly, distance):
    """Sutherland-Hodgman against one plane; `poly` is a list of tuples (x, y, z, w, *attrs)."""
    out = []
    for i, a in enumerate(poly):
        b = poly[(i + 1) % len(poly)]
        da, db = distance(a), distance(b)
        if da >= 0:
            out.append(a)
        if (da >= 0) != (db >= 0):
            p_out, p_in, d_out, d_in = (b, a, db, da) if da >= 0 else (a, b, da, db)
            s = d_in / (d_in - d_out)
            out.append(tuple(i_ + s * (o - i_) for o, i_ in zip(p_out, p_in)))
    return out


def clip_triangle(corners, gx, gy):
    """Clip a triangle (three (x, y, z, w)) against near, far and the guard band; returns
    the polygon of (x, y, z, w, b1, b2) after all six planes (fewer than 3 vertices: gone)."""
    poly = [tuple(corners[0]) + (0.0, 0.0), tuple(corners[1]) + (1.0, 0.0),
            tuple(corners[2]) + (0.0, 1.0)]
    planes = [lambda p: p[2] + p[3], lambda p: p[3] - p[2],
              lambda p: gx * p[3] + p[0], lambda p: gx * p[3] - p[0],
              lambda p: gy * p[3] + p[1], lambda p: gy * p[3] - p[1]]
    for d in planes:
        poly = clip_polygon(poly, d)
        if len(poly) < 3:
            return []
    return poly


# Illumination: the contract's formula in float64 -----------------------------------------------
def _dot(a, b):
    return sum(x * y for x, y in zip(a, b))


def _unit(a):
    n = math.sqrt(_dot(a, a))
    return tuple(x / n for x in a) if n > 0 else (0.0, 0.0, 0.0)


def _cross(a, b):
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def tangent_frame(n, t):
    """The kernel's unit tangent normal to N from an interpolated t: normalize(t - (t.N) N);
    where that is below 1e-4 of |t| (or t is zero), Z's projection, then X's."""
    for a in (tuple(t), (0.0, 0.0, 1.0), (1.0, 0.0, 0.0)):
        d = _dot(a, n)
        proj = tuple(x - d * y for x, y in zip(a, n))
        if _dot(proj, proj) > 1e-8 * _dot(a, a):
            return _unit(proj)
    return (1.0, 0.0, 0.0)


def anisotropic_exponent(n, t, h, n_u, n_v):
    """e = (n_u (H.T)^2 + n_v (H.B)^2) / ((H.T)^2 + (H.B)^2), B = N x T: the contract's
    Ashikhmin-Shirley exponent, whose denominator 1 - (N.H)^2 equals this one in an
    orthonormal frame; (n_u + n_v) / 2 where H is along N."""
    b = _cross(n, t)
    a2, b2 = _dot(h, t) ** 2, _dot(h, b) ** 2
    return (n_u * a2 + n_v * b2) / (a2 + b2) if a2 + b2 > 1e-30 else 0.5 * (n_u + n_v)


def illuminate(n, p, v, material, lights, ambient, t=None):
    """I_c = emission + k_a Ia color + sum A S Il (k_d color max(N.L,0)
    + [N.L>0] k_s specular_color max(R.V,0)^n). `material` is a renderer.scene.Material,
    `lights` renderer.scene.Light records, `ambient` the (r, g, b) of Ia; `t` the tangent
    of an anisotropic highlight (made unit and normal to N as the kernel does)."""
    m = material
    anisotropic = m.anisotropic
    if anisotropic:
        t = tangent_frame(n, t)
    out = [m.emission[c] + m.ambient * ambient[c] * m.color[c] for c in range(3)]
    for light in lights:
        if light.type == "directional":
            L = tuple(-d for d in light.direction)
            a_s = 1.0
        else:
            to = tuple(lp - pp for lp, pp in zip(light.position, p))
            d = math.sqrt(_dot(to, to))
            L = _unit(to) if d > 0 else tuple(n)
            c, l_, q = light.attenuation
            a_s = 1.0 / (c + l_ * d + q * d * d)
            if light.type == "spot":
                cos_axis = -_dot(L, light.direction)
                cutoff = math.cos(math.radians(light.cutoff_degrees))
                a_s *= max(cos_axis, 0.0) ** light.exponent if cos_axis >= cutoff else 0.0
        ndotl = _dot(n, L)
        if ndotl <= 0:
            continue
        exponent = m.shininess
        if m.highlight == "anisotropic" and not anisotropic:
            exponent = m.exponents[0]                        # n_u = n_v: Blinn's
        if m.highlight in ("blinn", "anisotropic"):
            h = _unit(tuple(a + b for a, b in zip(L, v)))
            cos_spec = _dot(n, h)
            if anisotropic:
                exponent = anisotropic_exponent(n, t, h, *m.exponents)
        else:
            R = tuple(2 * ndotl * nn - ll for nn, ll in zip(n, L))
            cos_spec = _dot(R, v)
        spec = m.specular * max(cos_spec, 0.0) ** exponent if m.specular > 0 else 0.0
        for ch in range(3):
            out[ch] += a_s * light.radiance[ch] * (m.diffuse * m.color[ch] * ndotl
                                                   + spec * m.specular_color[ch])
    return tuple(out)


# Tangents of the render mesh (mesh.tangent_frame's kernels) --------------------------------
def towards(a, n):
    """normalize(a - (a.N) N), twice (the second step from the first's unit result: an axis
    close to N loses most digits to cancellation in the first); where a is parallel to N
    (length <= 1e-6), Z's, then X's."""
    for axis in (tuple(a), (0.0, 0.0, 1.0), (1.0, 0.0, 0.0)):
        d = _dot(axis, n)
        t = tuple(x - d * y for x, y in zip(axis, n))
        if math.sqrt(_dot(t, t)) > 1e-6:
            u = _unit(t)
            d = _dot(u, n)
            return _unit(tuple(x - d * y for x, y in zip(u, n)))
    return (1.0, 0.0, 0.0)


def mesh_tangents(mode, normals, positions=None, faces=None, uv=None, out_faces=None):
    """Per render-mesh vertex: an axis projected onto its tangent plane; "radial" Y x N;
    "uv" the sign-aligned sum of its faces' unit dP/du, projected and normalized (each with
    the fallbacks of `towards`)."""
    normals = [tuple(float(c) for c in n) for n in normals]
    if mode == "radial":
        out = []
        for n in normals:
            t = _cross((0.0, 1.0, 0.0), n)
            out.append(_unit(t) if math.sqrt(_dot(t, t)) > 1e-6 else towards((0, 0, 1), n))
        return out
    if mode != "uv":
        a = _unit(tuple(float(c) for c in mode))
        return [towards(a, n) for n in normals]
    sums = [[0.0, 0.0, 0.0] for _ in normals]
    seen = [False] * len(normals)
    for f, (ia, ib, ic) in enumerate(faces):
        pa, pb, pc = (tuple(float(c) for c in positions[i]) for i in (ia, ib, ic))
        du1, dv1 = float(uv[ib][0] - uv[ia][0]), float(uv[ib][1] - uv[ia][1])
        du2, dv2 = float(uv[ic][0] - uv[ia][0]), float(uv[ic][1] - uv[ia][1])
        det = du1 * dv2 - du2 * dv1
        if det == 0.0:
            continue
        t = tuple(((b - a) * dv2 - (c - a) * dv1) / det for a, b, c in zip(pa, pb, pc))
        if not _dot(t, t) > 0.0:
            continue
        t = _unit(t)
        for v in out_faces[f]:
            sign = -1.0 if seen[v] and _dot(sums[v], t) < 0.0 else 1.0
            seen[v] = True
            for k in range(3):
                sums[v][k] += sign * t[k]
    out = []
    for s, n in zip(sums, normals):
        d = _dot(s, n)
        t = tuple(x - d * y for x, y in zip(s, n))
        out.append(_unit(t) if math.sqrt(_dot(t, t)) > 1e-6 else towards((0, 0, 1), n))
    return out


# A light profile's candela table (shade.profile_factor, profile.Profile.factor) -----------
def profile_factor(vertical, horizontal, candela, gamma, phi):
    """The table candela[h][v] (normalized) at vertical angle gamma and horizontal angle phi
    (degrees): phi folded by LM-63's type C symmetry of the horizontal range, then bilinear
    (a + t (b - a)) between the neighbouring angles; 0 beyond the vertical angles."""
    if gamma < vertical[0] or gamma > vertical[-1]:
        return 0.0
    phi = phi % 360.0
    first, last = horizontal[0], horizontal[-1]
    if len(horizontal) == 1:
        phi = first
    elif (first, last) == (0.0, 90.0):
        phi = 360.0 - phi if phi > 180.0 else phi
        phi = 180.0 - phi if phi > 90.0 else phi
    elif (first, last) == (0.0, 180.0):
        phi = 360.0 - phi if phi > 180.0 else phi
    elif (first, last) == (90.0, 270.0):
        phi = 180.0 - phi if phi < 90.0 else 540.0 - phi if phi > 270.0 else phi

    def cell(angles, x):
        x = min(max(x, angles[0]), angles[-1])
        for i in range(len(angles) - 1):
            if angles[i] <= x <= angles[i + 1]:
                return i, i + 1, (x - angles[i]) / (angles[i + 1] - angles[i])
        return 0, 0, 0.0

    v0, v1, vt = cell(list(vertical), gamma)
    h0, h1, ht = cell(list(horizontal), phi)

    def along(h):
        a, b = float(candela[h][v0]), float(candela[h][v1])
        return a + vt * (b - a)

    low, high = along(h0), along(h1)
    return low + ht * (high - low)


def fresnel(model, cos_i, n, k):
    """F(theta) from complex arithmetic: none 1; schlick from n; dielectric and conductor the
    unpolarized Fresnel equations for light from air onto index n + ik (k = 0: dielectric)."""
    import cmath
    c = min(max(cos_i, 0.0), 1.0)
    if model == "none":
        return 1.0
    if model == "schlick":
        f0 = ((n - 1) / (n + 1)) ** 2
        return f0 + (1 - f0) * (1 - c) ** 5
    index = complex(n, k if model == "conductor" else 0.0)
    sin2 = 1.0 - c * c
    cos_t = cmath.sqrt(1.0 - sin2 / (index * index))
    if model == "dielectric" and sin2 / (n * n) >= 1.0:
        return 1.0
    rs = (c - index * cos_t) / (c + index * cos_t)
    rp = (index * c - cos_t) / (index * c + cos_t)
    return 0.5 * (abs(rs) ** 2 + abs(rp) ** 2)


def illuminate_bands(n, p, v, material, lights, bands, t=None):
    """The contract's spectral formula: `illuminate` evaluated once per band with every
    colour's band value (and, for a tabulated ior, F at the band's n and k), then integrated
    to linear sRGB. `bands` is a dict: to_rgb (3, B), color, specular_color, emission,
    ambient (B,), radiance (a (B,) per light), n, k (B,) or None (ior a number: material.ior,
    material.k); `t` the tangent of an anisotropic highlight."""
    import dataclasses
    from renderer.scene import Light, Material
    count = len(bands["color"])
    out = []
    for b in range(count):
        m = Material(color=(bands["color"][b],) * 3, ambient=material.ambient,
                     diffuse=material.diffuse, specular=material.specular,
                     specular_color=(bands["specular_color"][b],) * 3,
                     shininess=material.shininess, highlight=material.highlight,
                     shininess_u=material.shininess_u, shininess_v=material.shininess_v,
                     emission=(bands["emission"][b],) * 3)
        grey = [dataclasses.replace(light, color=(bands["radiance"][i][b],) * 3, intensity=1.0,
                                    temperature=None)
                for i, light in enumerate(lights)]
        value = illuminate(n, p, v, m, [], (bands["ambient"][b],) * 3, t)[0]
        m = dataclasses.replace(m, emission=(0.0, 0.0, 0.0), ambient=0.0)
        for light in grey:
            # The highlight weighted by F at this band (naive.illuminate has k_s only).
            ior = material.ior if bands["n"] is None else bands["n"][b]
            k = material.k if bands["k"] is None else bands["k"][b]
            lit = illuminate(n, p, v, dataclasses.replace(m, specular=0.0), [light],
                             (0.0,) * 3, t)[0]
            highlight = illuminate(n, p, v, dataclasses.replace(m, diffuse=0.0), [light],
                                   (0.0,) * 3, t)[0]
            if light.type == "directional":
                L = tuple(-d for d in light.direction)
            else:
                L = _unit(tuple(lp - pp for lp, pp in zip(light.position, p)))
            value += lit + highlight * fresnel(material.fresnel, _dot(n, L), ior, k)
        out.append(value)
    return tuple(sum(bands["to_rgb"][c][b] * out[b] for b in range(count)) for c in range(3))
