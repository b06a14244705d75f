"""Exact rational coverage of the *unsnapped* geometry, for comparisons that tests/reference/naive.py
cannot make: naive.covered_samples decides coverage of already snapped integer corners,
this decides it for the triangle the float inputs describe, clipped against the near and far
planes only (no guard band), in fractions.

The rasterizer snaps every projected corner to 1/256 of a sample, i.e. it moves each corner
coordinate by at most 1/512 sample; the edge between two snapped corners therefore lies within
(|nx| + |ny|) / 512 sample of the exact edge, n its unit normal (at most sqrt(2)/512 =
1/362 sample), all along the segment. So every sample centre farther than that from every edge
has an exact answer the renderer must give; the ones closer (the *snap band*) may go either
way. `classify` returns both sets; nothing here imports numba.
"""
import math
from fractions import Fraction

SNAP = Fraction(1, 512)            # the largest snapping move of one corner coordinate
SLACK = Fraction(102, 100)         # 2 % on top, for the float error of clipping/projecting


def _f(x):
    return Fraction(float(x))


def clip_exact(corners):
    """Sutherland-Hodgman against near (z + w >= 0) and far (w - z >= 0) in fractions; returns
    the polygon [(x, y, z, w)] (fewer than 3 vertices: nothing left)."""
    poly = [tuple(_f(c) for c in v) for v in corners]
    for dist in (lambda p: p[2] + p[3], lambda p: p[3] - p[2]):
        out = []
        for i, a in enumerate(poly):
            b = poly[(i + 1) % len(poly)]
            da, db = dist(a), dist(b)
            if da >= 0:
                out.append(a)
            if (da >= 0) != (db >= 0):
                t = da / (da - db)
                out.append(tuple(pa + t * (pb - pa) for pa, pb in zip(a, b)))
        poly = out
        if len(poly) < 3:
            return []
    return poly


def project(poly, width, height):
    """Clip-space polygon -> exact raster points (sample units, y down) as the kernel's
    formula says: ((x / w + 1) / 2 * width, (1 - y / w) / 2 * height)."""
    return [((x / w + 1) / 2 * width, (1 - y / w) / 2 * height) for x, y, _, w in poly]


def _signed_area2(pts):
    return sum(pts[i][0] * pts[(i + 1) % len(pts)][1] - pts[(i + 1) % len(pts)][0] * pts[i][1]
               for i in range(len(pts)))


def classify(pts, width, height, snap=SNAP * SLACK):
    """(inside, band) for the convex polygon `pts` (exact raster points): `inside` the sample
    centres farther than the snap band inside every edge, `band` those within the snap band of
    an edge and not decidedly outside. Row by row, with exact floor/ceil of fractions."""
    inside, band = set(), set()
    area2 = _signed_area2(pts)
    if area2 == 0 or len(pts) < 3:
        # No interior; only the snap band around the degenerate shape may be drawn.
        inside_possible = False
    else:
        inside_possible = True
    if area2 < 0:
        pts = pts[::-1]
    # With area2 > 0 the interior lies where e(P) = dx (py - ay) - dy (px - ax) > 0 for every
    # edge a -> b (naive.edge's sign convention). e = c + k px with c = dx (py - ay) + dy ax,
    # k = -dy; the margin of an edge is m = (|dx| + |dy|) * snap.
    edges = []
    for i in range(len(pts)):
        (ax, ay), (bx, by) = pts[i], pts[(i + 1) % len(pts)]
        dx, dy = bx - ax, by - ay
        if dx == 0 and dy == 0:
            continue
        edges.append((ax, ay, dx, dy, (abs(dx) + abs(dy)) * snap))
    if not edges:
        return inside, band
    for sy in range(height):
        py = Fraction(2 * sy + 1, 2)
        lo_in, hi_in = 0, width - 1          # e > m on every edge (decided inside)
        lo_pos, hi_pos = 0, width - 1        # e >= -m on every edge (not decided outside)
        for ax, ay, dx, dy, m in edges:
            c = dx * (py - ay) + dy * ax
            k = -dy
            for lim, strict in ((m, True), (-m, False)):
                # k px > lim - c (strict) or >= lim - c, with px = sx + 1/2
                rhs = lim - c
                if k == 0:
                    ok = (0 > rhs) if strict else (0 >= rhs)
                    lo, hi = (0, width - 1) if ok else (1, 0)
                elif k > 0:
                    bound = rhs / k - Fraction(1, 2)        # sx > bound (or >=)
                    lo = math.floor(bound) + 1 if strict else math.ceil(bound)
                    hi = width - 1
                else:
                    bound = rhs / k - Fraction(1, 2)        # sx < bound (or <=)
                    hi = math.ceil(bound) - 1 if strict else math.floor(bound)
                    lo = 0
                if strict:
                    lo_in, hi_in = max(lo_in, lo), min(hi_in, hi)
                else:
                    lo_pos, hi_pos = max(lo_pos, lo), min(hi_pos, hi)
        if not inside_possible:
            lo_in, hi_in = 1, 0
        for sx in range(max(lo_pos, 0), min(hi_pos, width - 1) + 1):
            if lo_in <= sx <= hi_in:
                inside.add((sx, sy))
            else:
                band.add((sx, sy))
    return inside, band


def exact_coverage(corners_clip, width, height):
    """(inside, band) of one clip-space triangle, clipped exactly against near and far."""
    poly = clip_exact(corners_clip)
    if not poly:
        return set(), set()
    return classify(project(poly, width, height), width, height)


def distance_to_edges(pts, sx, sy):
    """The exact raster-space distance (float) from sample centre (sx, sy) to the nearest edge
    line of the polygon `pts` (for reporting how far into the band a disagreement lies)."""
    px, py = Fraction(2 * int(sx) + 1, 2), Fraction(2 * int(sy) + 1, 2)
    best = math.inf
    for i in range(len(pts)):
        (ax, ay), (bx, by) = pts[i], pts[(i + 1) % len(pts)]
        dx, dy = bx - ax, by - ay
        if dx == 0 and dy == 0:
            continue
        e = dx * (py - ay) - dy * (px - ax)
        best = min(best, abs(float(e)) / math.hypot(float(dx), float(dy)))
    return best
