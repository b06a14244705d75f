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


def illuminate(n, p, v, material, lights, ambient):
    """I_c = emission + k_a Ia color + sum A S Il (k_d color max(N.L,0)
    + [N.L>0] k_s specular_color max(R.V,0)^n). `material` is a renderer.scene.Material,
    `lights` renderer.scene.Light records, `ambient` the (r, g, b) of Ia."""
    m = material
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
        if m.highlight == "blinn":
            cos_spec = _dot(n, _unit(tuple(a + b for a, b in zip(L, v))))
        else:
            R = tuple(2 * ndotl * nn - ll for nn, ll in zip(n, L))
            cos_spec = _dot(R, v)
        spec = m.specular * max(cos_spec, 0.0) ** m.shininess if m.specular > 0 else 0.0
        for ch in range(3):
            out[ch] += a_s * light.radiance[ch] * (m.diffuse * m.color[ch] * ndotl
                                                   + spec * m.specular_color[ch])
    return tuple(out)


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


def illuminate_bands(n, p, v, material, lights, bands):
    """The contract's spectral formula: `illuminate` evaluated once per band with every
    colour's band value (and, for a tabulated ior, F at the band's n and k), then integrated
    to linear sRGB. `bands` is a dict: to_rgb (3, B), color, specular_color, emission,
    ambient (B,), radiance (a (B,) per light), n, k (B,) or None (ior a number: material.ior,
    material.k)."""
    import dataclasses
    from renderer.scene import Light, Material
    count = len(bands["color"])
    out = []
    for b in range(count):
        m = Material(color=(bands["color"][b],) * 3, ambient=material.ambient,
                     diffuse=material.diffuse, specular=material.specular,
                     specular_color=(bands["specular_color"][b],) * 3,
                     shininess=material.shininess, highlight=material.highlight,
                     emission=(bands["emission"][b],) * 3)
        grey = [dataclasses.replace(light, color=(bands["radiance"][i][b],) * 3, intensity=1.0,
                                    temperature=None)
                for i, light in enumerate(lights)]
        value = illuminate(n, p, v, m, [], (bands["ambient"][b],) * 3)[0]
        m = dataclasses.replace(m, emission=(0.0, 0.0, 0.0), ambient=0.0)
        for light in grey:
            # The highlight weighted by F at this band (naive.illuminate has k_s only).
            ior = material.ior if bands["n"] is None else bands["n"][b]
            k = material.k if bands["k"] is None else bands["k"][b]
            lit = illuminate(n, p, v, dataclasses.replace(m, specular=0.0), [light],
                             (0.0,) * 3)[0]
            highlight = illuminate(n, p, v, dataclasses.replace(m, diffuse=0.0), [light],
                                   (0.0,) * 3)[0]
            if light.type == "directional":
                L = tuple(-d for d in light.direction)
            else:
                L = _unit(tuple(lp - pp for lp, pp in zip(light.position, p)))
            value += lit + highlight * fresnel(material.fresnel, _dot(n, L), ior, k)
        out.append(value)
    return tuple(sum(bands["to_rgb"][c][b] * out[b] for b in range(count)) for c in range(3))
