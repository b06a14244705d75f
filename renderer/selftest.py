"""`shadeline selftest`: a fast subset of the hard cases, run on the user's own machine.

Each case is a function returning (passed, figure): the figure is what it measured, in words
("0 gaps, 0 double hits", "3.1e-07 (bound 1e-05)"). The cases use only the renderer's public
pieces (raster.rasterize, clip.clip_triangles, pipeline.render, scene_file.parse_scene) and
small references of their own; the full proofs are the test suite's (docs/ROBUSTNESS.md).
Seconds, not minutes, once the kernels are compiled.
"""
import json
import math
import os
import platform
import tempfile
import time
from dataclasses import dataclass
from fractions import Fraction

import numpy as np

from .clip import GUARD_BAND_SAMPLES as GUARD      # the promise the clipper keeps
from .raster import SUBPIXEL as SUB               # the rasterizer's grid: 1/256 of a sample

SPAN_BOUND = 1e-5          # promise 3: a 16384-sample span stays this close to exact
#: promise 4: the largest difference of any channel of any pixel of the scaled scene
#: (measured: ~4e-6); the test suite holds the same bound
SCALE_BOUND = 2e-5


@dataclass
class Result:
    name: str
    passed: bool
    figure: str
    seconds: float


# ---------------------------------------------------------------------------------------
# Small pieces
# ---------------------------------------------------------------------------------------

def _to_clip(points, width, height, w=(1.0, 1.0, 1.0)):
    """Raster-space points (sample units, y down) -> clip-space corners with these w."""
    return np.array([((2.0 * x / width - 1.0) * wk, (1.0 - 2.0 * y / height) * wk, 0.0, wk)
                     for (x, y), wk in zip(points, w)], dtype=np.float64)


def _raster(triangles_clip, width, height, cull=False, perspective=True):
    """Rasterize clip-space triangles as they are (no clipping): (buffer, fragments (h, w))."""
    from .raster import rasterize
    corners = np.asarray(triangles_clip, dtype=np.float64).reshape(-1, 3, 4)
    bary = np.repeat(np.array([[[0, 0], [1, 0], [0, 1]]], dtype=np.float32), len(corners), 0)
    source = np.arange(len(corners), dtype=np.int32)
    buf, _ = rasterize(corners, bary, source, width, height, cull_backfaces=cull,
                       perspective_correct=perspective, count_fragments=True)
    return buf, buf.fragments.reshape(height, width)


def _clip_raster(triangles_clip, width, height):
    from .clip import clip_triangles
    positions = np.asarray(triangles_clip, dtype=np.float64).reshape(-1, 4)
    faces = np.arange(len(positions), dtype=np.int32).reshape(-1, 3)
    pieces, bary, source = clip_triangles(positions, faces, width, height)
    from .raster import rasterize
    buf, _ = rasterize(pieces, bary, source, width, height, cull_backfaces=False,
                       count_fragments=True)
    return pieces, buf.fragments.reshape(height, width)


def _snapped(points, width, height):
    """The kernel's projection and snapping of w = 1 raster points, in Python integers."""
    out = []
    for x, y, _, w in _to_clip(points, width, height):
        out.append((math.floor((x / w + 1.0) * 0.5 * width * SUB + 0.5),
                    math.floor((1.0 - y / w) * 0.5 * height * SUB + 0.5)))
    return out


def _exact_cover(pts, width, height):
    """The samples the snapped integer triangle covers, top-left rule (numpy int64: the
    coordinates here are small, so the edge functions are exact)."""
    p = np.array(pts, dtype=np.int64)
    area = (p[1, 0] - p[0, 0]) * (p[2, 1] - p[0, 1]) - (p[1, 1] - p[0, 1]) * (p[2, 0] - p[0, 0])
    if area == 0:
        return set()
    if area < 0:
        p = p[[0, 2, 1]]
    ys, xs = np.mgrid[0:height, 0:width].astype(np.int64) * SUB + SUB // 2
    inside = np.ones((height, width), dtype=bool)
    for k in range(3):
        (ax, ay), (bx, by) = p[k], p[(k + 1) % 3]
        dx, dy = bx - ax, by - ay
        e = dx * (ys - ay) - dy * (xs - ax)
        top_left = dy < 0 or (dy == 0 and dx > 0)
        inside &= (e > 0) | ((e == 0) & top_left)
    return _cover_set(inside)


class _OneThread:
    """Many tiny kernel calls run on one thread: waking the pool costs more than the work
    (tens of milliseconds a call on a loaded machine). The image is the same for any thread
    count, which the determinism case checks."""

    def __enter__(self):
        from . import jit
        self.before = jit.get_threads()
        jit.set_threads(1)

    def __exit__(self, *exc):
        from . import jit
        jit.set_threads(self.before)
        return False


def _one_thread(case):
    def run():
        with _OneThread():
            return case()
    run.__name__, run.__doc__ = case.__name__, case.__doc__
    return run


def _cover_set(frag):
    ys, xs = np.nonzero(frag)
    return set(zip(xs.tolist(), ys.tolist()))


# ---------------------------------------------------------------------------------------
# The cases
# ---------------------------------------------------------------------------------------

@_one_thread
def shared_edges():
    """A square at 72 rotations about an off-grid centre, split in two."""
    width, height = 48, 40
    gaps = doubles = strays = 0
    for angle in np.linspace(0.0, 355.0, 72):
        cx, cy, r = 20.3, 17.9, 13.7
        q = [(cx + r * math.cos(math.radians(angle + 90 * k)),
              cy - r * math.sin(math.radians(angle + 90 * k))) for k in range(4)]
        tris = [_to_clip([q[0], q[1], q[2]], width, height),
                _to_clip([q[0], q[2], q[3]], width, height)]
        _, frag = _raster(tris, width, height, cull=True)
        doubles += int((frag > 1).sum())
        # Samples well inside the square must be covered, well outside must not: in the
        # square's own frame (y up, turned by angle + 45 degrees) it is |u|, |v| < r / sqrt 2.
        ys, xs = np.mgrid[0:height, 0:width] + 0.5
        phi = math.radians(angle + 45.0)
        dx, dy = xs - cx, cy - ys
        u = dx * math.cos(phi) + dy * math.sin(phi)
        v = -dx * math.sin(phi) + dy * math.cos(phi)
        inside = np.maximum(np.abs(u), np.abs(v))
        half = r / math.sqrt(2)
        gaps += int(((inside < half - 1e-3) & (frag == 0)).sum())
        strays += int(((inside > half + 1e-3) & (frag > 0)).sum())
    return gaps == doubles == strays == 0, f"{gaps} gaps, {doubles} double hits, {strays} strays"


@_one_thread
def fans():
    """Fans of 3 to 40 triangles around random points, reaching past the screen."""
    width, height = 48, 40
    rng = np.random.default_rng(1)
    bad = 0
    for spokes in (3, 7, 16, 40):
        c = rng.uniform([-5, -5], [width + 5, height + 5])
        start = rng.uniform(0, 2 * math.pi)
        ring = [(c[0] + 300 * math.cos(start + 2 * math.pi * k / spokes),
                 c[1] - 300 * math.sin(start + 2 * math.pi * k / spokes)) for k in range(spokes)]
        tris = [_to_clip([tuple(c), ring[k], ring[(k + 1) % spokes]], width, height)
                for k in range(spokes)]
        _, frag = _raster(tris, width, height, cull=True)
        bad += int((frag != 1).sum())
    return bad == 0, f"4 fans: {bad} samples not hit exactly once"


@_one_thread
def top_left_rule():
    """The Direct3D example: a 5x5 square split on a diagonal through five centres."""
    s = [(1.0, 1.0), (6.0, 1.0), (6.0, 6.0), (1.0, 6.0)]
    counts = sorted(int(_raster([_to_clip(t, 8, 8)], 8, 8)[1].sum())
                    for t in ([s[0], s[2], s[1]], [s[0], s[3], s[2]]))
    _, both = _raster([_to_clip([s[0], s[2], s[1]], 8, 8), _to_clip([s[0], s[3], s[2]], 8, 8)],
                      8, 8)
    ok = counts == [10, 15] and both.sum() == 25 and both.max() == 1
    return ok, f"{counts[1]} + {counts[0]} samples, {int((both > 1).sum())} twice (want 15 + 10, 0)"


@_one_thread
def exact_coverage():
    """Random, tiny, sliver and on-centre triangles against a brute-force integer reference."""
    width, height = 24, 20
    rng = np.random.default_rng(2)
    differ = total = 0
    for i in range(150):
        kind = i % 4
        a = rng.uniform(-4, 28, 2)
        if kind == 0:
            tri = [tuple(a), tuple(rng.uniform(-4, 28, 2)), tuple(rng.uniform(-4, 28, 2))]
        elif kind == 1:
            tri = [tuple(a), tuple(a + rng.uniform(-0.03, 0.03, 2)),
                   tuple(a + rng.uniform(-0.03, 0.03, 2))]
        elif kind == 2:
            b = rng.uniform(-4, 28, 2)
            t = rng.uniform()
            tri = [tuple(a), tuple(b), tuple(a + t * (b - a) + rng.uniform(-0.01, 0.01, 2))]
        else:
            tri = [tuple(rng.integers(-2, 26, 2) + 0.5 + rng.choice([-1, 0, 1], 2) / SUB)
                   for _ in range(3)]
        want = _exact_cover(_snapped(tri, width, height), width, height)
        got = _cover_set(_raster([_to_clip(tri, width, height)], width, height)[1])
        differ += len(want ^ got)
        total += len(want)
    return differ == 0, f"150 triangles: {differ} of {total} samples differ"


@_one_thread
def huge_triangles():
    """Triangles reaching 1e9 samples off screen, through clip + raster, against the exact
    rational coverage of the unclipped triangle outside the snap band of each edge."""
    width, height = 16, 12
    rng = np.random.default_rng(3)
    off = band_total = 0
    for i in range(24):
        pts = [tuple(rng.uniform(-1e9, 1e9, 2)) for _ in range(3)]
        if i % 2:
            pts[0] = tuple(rng.uniform([0, 0], [width, height]))
        corners = _to_clip(pts, width, height)
        pieces, frag = _clip_raster(corners, width, height)
        for c in pieces.reshape(-1, 4):
            x, y = (c[0] / c[3] + 1) * 0.5 * width, (1 - c[1] / c[3]) * 0.5 * height
            if max(abs(x), abs(y)) > GUARD * (1 + 1e-12):
                off += 1
        exact = [(Fraction((x / w + 1.0) * 0.5 * width), Fraction((1.0 - y / w) * 0.5 * height))
                 for x, y, _, w in corners]
        state, band = _classify_exact(exact, width, height)
        band_total += band
        drawn = frag.astype(np.int64)
        off += int(((state == 1) & (drawn != 1)).sum() + ((state == -1) & (drawn != 0)).sum())
    return off == 0, f"24 triangles: {off} samples wrong outside the snap band ({band_total} in it)"


def _classify_exact(exact, width, height):
    """Per sample: 1 inside, -1 outside, 0 within the snap band ((|dx| + |dy|) / 512 sample,
    2 % more) of an edge of the exact triangle. float64 decides where it is far from the
    band; fractions decide the rest."""
    area = ((exact[1][0] - exact[0][0]) * (exact[2][1] - exact[0][1])
            - (exact[1][1] - exact[0][1]) * (exact[2][0] - exact[0][0]))
    if area < 0:
        exact = [exact[0], exact[2], exact[1]]
    state = np.ones((height, width), dtype=np.int64) * (1 if area != 0 else 0)
    ys, xs = np.mgrid[0:height, 0:width] + 0.5
    for k in range(3):
        (ax, ay), (bx, by) = exact[k], exact[(k + 1) % 3]
        dx, dy = bx - ax, by - ay
        m = (abs(dx) + abs(dy)) * Fraction(102, 100 * 2 * SUB)
        e = float(dx) * (ys - float(ay)) - float(dy) * (xs - float(ax))
        mf = float(m)
        state[e < -2 * mf] = -1
        near = (e >= -2 * mf) & (e <= 2 * mf)
        for sy, sx in zip(*np.nonzero(near)):
            px, py = Fraction(2 * int(sx) + 1, 2), Fraction(2 * int(sy) + 1, 2)
            ee = dx * (py - ay) - dy * (px - ax)
            if ee < -m:
                state[sy, sx] = -1
            elif ee <= m and state[sy, sx] != -1:
                state[sy, sx] = 0
    band = int((state == 0).sum())
    return state, band


@_one_thread
def behind_the_eye():
    """Corners behind the eye whose x/w, y/w fall on screen: nothing may be drawn."""
    rng = np.random.default_rng(4)
    drawn = 0
    for _ in range(50):
        w = -rng.uniform(1e-6, 1e3, 3)
        ndc = rng.uniform(-1, 1, (3, 3))
        corners = np.column_stack([ndc * w[:, None], w])
        _, frag = _clip_raster(corners, 16, 12)
        drawn += int(frag.sum())
    return drawn == 0, f"50 triangles behind the eye: {drawn} samples drawn"


_VIEW = """
[render]
width = {width}
height = {height}
cull_backfaces = {cull}
[camera]
position = [0.0, 0.0, 0.0]
look_at = [0.0, 0.0, -1.0]
fov = 40.0
near = {near!r}
far = {far!r}
[[lights]]
type = "directional"
direction = [0.0, 0.0, -1.0]
[materials.red]
color = [1.0, 0.0, 0.0]
diffuse = 1.0
[materials.green]
color = [0.0, 1.0, 0.0]
diffuse = 1.0
"""


def _render_meshes(meshes, materials, width=48, height=40, cull=True, near=0.1, far=1000.0,
                   aovs=("fragments",)):
    from .pipeline import render
    from .scene_file import parse_scene
    text = _VIEW.format(width=width, height=height, cull=str(cull).lower(), near=near, far=far)
    text += "".join(f'[[objects]]\nprimitive = "plane"\nmaterial = "{m}"\n' for m in materials)
    full = [(np.asarray(p, dtype=np.float64), np.asarray(f, dtype=np.int32),
             np.tile(np.float32([0.0, 0.0, 1.0]), (len(p), 1))) for p, f in meshes]
    return render(parse_scene(text, "<selftest>"), aovs=aovs, meshes=full)


def _fan(centre, e1, e2, through, spokes, radius):
    centre, e1, e2 = (np.asarray(v, dtype=np.float64) for v in (centre, e1, e2))
    d = np.asarray(through, dtype=np.float64) - centre
    start = math.atan2(d @ e2, d @ e1)
    ring = [centre + radius * (math.cos(a) * e1 + math.sin(a) * e2)
            for a in start + 2 * math.pi * np.arange(spokes) / spokes]
    return np.array([centre] + ring), [(0, 1 + k, 1 + (k + 1) % spokes) for k in range(spokes)]


def clipped_fans():
    """Fans centred off screen: behind the eye (near plane) and 1e8 away (guard band),
    through the whole pipeline: the fragments AOV must be 1 at every pixel."""
    tilted = (0.0, 1 / math.sqrt(2), -1 / math.sqrt(2))
    cases = [
        ("near", _fan((0.7, -25.0, 20.0), (1, 0, 0), tilted, (0.45, -0.45, -4.55), 11, 200.0)),
        ("guard band", _fan((6e7, 8e7, -5.0), (1, 0, 0), (0, 1, 0), (0.2, 0.1, -5.0), 9, 4e8)),
        ("both", _fan((3e6, -5.0 - 4e6, 4e6), (1, 0, 0), tilted, (-0.5, 0.4, -5.4), 17, 4e7)),
    ]
    bad = []
    for name, mesh in cases:
        frag = _render_meshes([mesh], ["red"]).aovs["fragments"][..., 0]
        n = int((frag != 1).sum())
        if n:
            bad.append(f"{name}: {n}")
    return not bad, ("near / guard band / both: every pixel exactly once" if not bad
                     else "pixels not hit once: " + ", ".join(bad))


def span_drift():
    """One 16384-sample span whose w runs 1 -> 100: incremental float32 against exact."""
    width = 16384
    corners = _to_clip([(0.0, 0.0), (16384.0, 0.0), (0.0, 1e6)], width, 2, (1.0, 100.0, 1.0))
    buf, frag = _raster([corners], width, 2, cull=False, perspective=True)
    covered = frag[0] > 0
    b1s = (np.arange(width) + 0.5) / 16384.0
    q = (1 - b1s - 0.5e-6) + b1s / 100.0 + 0.5e-6
    b1 = (b1s / 100.0) / q
    err = max(float((np.abs(buf.depth_q[:width] - q) / q)[covered].max()),
              float(np.abs(buf.b1[:width] - b1)[covered].max()))
    return err < SPAN_BOUND and covered.sum() > 16000, f"{err:.1e} (bound {SPAN_BOUND:.0e})"


def _depth_plane(depth, reach=0.6):
    p = [(-reach * depth, -reach * depth, -depth), (reach * depth, -reach * depth, -depth),
         (reach * depth, reach * depth, -depth), (-reach * depth, reach * depth, -depth)]
    return p, [(0, 1, 2), (0, 2, 3)]


def depth_order():
    """Two surfaces 1e-4 of the depth range apart, near the far plane, in both orders."""
    near, far = 0.1, 1000.0
    delta = 1e-4 * (far - near)
    wrong = checked = 0
    for depth in (near * 1.01, 10.0, far - 3 * delta):
        a, b = _depth_plane(depth), _depth_plane(depth + delta)
        for meshes, mats in (([a, b], ["red", "green"]), ([b, a], ["green", "red"])):
            res = _render_meshes(meshes, mats, cull=False, near=near, far=far)
            both = res.aovs["fragments"][..., 0] == 2
            checked += int(both.sum())
            wrong += int((res.rgba[..., 1][both] > 0).sum())
    return wrong == 0 and checked > 0, f"{wrong} of {checked} pixels in the wrong order"


_HARD = """
[render]
width = 24
height = 20
samples = {samples}
shading = "{shading}"
cull_backfaces = {cull}
[camera]
position = [0.5, 0.5, 3.0]
look_at = [0.5, 0.5, 0.0]
near = 0.01
[ambient]
intensity = 0.1
[materials.m]
specular = 1.0
shininess = {shininess}
highlight = "{highlight}"
[[lights]]
type = "point"
position = [0.0, 0.0, 0.0]
attenuation = [0.0, 0.0, 1.0]
[[lights]]
type = "spot"
position = [1.0, 0.0, 0.0]
direction = [0.0, 0.0, -1.0]
attenuation = [0.0, 0.0, 1.0]
exponent = 1e6
[[lights]]
type = "directional"
direction = [0.0, 0.0, 1.0]
[[lights]]
type = "point"
position = [-30.0, 0.5, 0.001]
[[objects]]
primitive = "plane"
material = "m"
"""


def shading_finite():
    """Lights at a vertex (distance 0), N.L < 0, R.V < 0, shininess 0 / 1e4 / 1e6, zero-area,
    sliver and duplicated triangles, zero and cancelling normals: every value finite."""
    from .pipeline import render
    from .scene_file import parse_scene
    positions = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0],          # a good triangle
                          [2, 0, 0], [3, 0, 0], [4, 0, 0],          # collinear
                          [-1, -1, 0], [1, -1, 1e-9], [3, -1.000000001, 0],   # a sliver
                          [0, 0, 0], [1, 0, 0], [0, 1, 0]], dtype=np.float64)  # duplicates
    faces = np.array([[0, 1, 2], [0, 2, 1], [3, 4, 5], [0, 0, 1], [6, 7, 8], [9, 10, 11]],
                     dtype=np.int32)
    normals = np.zeros((len(positions), 3), dtype=np.float32)      # the cancelled average
    normals[9:] = [[0, 0, 1], [0, 0, -1], [0, 0, 1]]                # opposite on one edge
    bad = renders = 0
    for shading in ("flat", "gouraud", "phong"):
        for shininess, highlight, cull, samples in (("0.0", "phong", "true", 1),
                                                    ("1e4", "blinn", "false", 4),
                                                    ("1e6", "phong", "false", 1)):
            text = _HARD.format(samples=samples, shading=shading, cull=cull,
                                shininess=shininess, highlight=highlight)
            res = render(parse_scene(text, "<selftest>"), aovs=("depth", "normal"),
                         meshes=[(positions, faces, normals)])
            renders += 1
            bad += int((~np.isfinite(res.rgba)).sum())
            bad += sum(int((~np.isfinite(a)).sum()) for a in res.aovs.values())
    return bad == 0, f"{renders} renders: {bad} NaN or infinite values"


SCALED_SCENE = """
[render]
width = 64
height = 48
samples = 4
cull_backfaces = false
[camera]
position = [{a}, {b}, {c}]
look_at = [0.0, 0.0, 0.0]
near = {near}
far = {far}
fov = 40.0
[ambient]
intensity = 0.05
[materials.shiny]
color = [0.9, 0.3, 0.2]
specular = 0.6
shininess = 50.0
[materials.blinn]
color = [0.2, 0.6, 0.9]
specular = 0.5
shininess = 20.0
highlight = "blinn"
[[lights]]
type = "point"
position = [{l1}, {l1}, {l2}]
attenuation = [1.0, {lin}, {quad}]
[[lights]]
type = "spot"
position = [{s1}, {s2}, {s3}]
direction = [0.5, -1.0, -0.5]
cutoff = 35.0
exponent = 4.0
[[lights]]
type = "directional"
direction = [-1.0, -1.0, 0.0]
intensity = 0.3
[[objects]]
primitive = "icosphere"
subdivisions = 3
material = "shiny"
scale = {r1}
translate = [{t1}, 0.0, 0.0]
shading = "phong"
[[objects]]
primitive = "torus"
material = "blinn"
scale = {r2}
translate = [{t2}, {t3}, 0.0]
rotate = [60.0, 0.0, 20.0]
shading = "gouraud"
[[objects]]
primitive = "plane"
size = {p1}
divisions = 4
translate = [0.0, {p2}, 0.0]
shading = "flat"
"""


def scaled_scene(s):
    """One scene with every length times s: camera, clip planes, lights (attenuation
    coefficients by 1/s and 1/s^2, so that A is unchanged), objects."""
    v = {"a": 0.5, "b": 1.0, "c": 4.0, "near": 0.1, "far": 100.0, "l1": 3.0, "l2": 4.0,
         "s1": -2.0, "s2": 4.0, "s3": 2.0, "r1": 0.8, "t1": -0.6, "r2": 0.7, "t2": 0.9,
         "t3": 0.2, "p1": 8.0, "p2": -1.0}
    v = {k: repr(x * s) for k, x in v.items()}
    return SCALED_SCENE.format(lin=repr(0.1 / s), quad=repr(0.01 / (s * s)), **v)


def scale_invariance():
    """The same scene with every length times 1e-4 and 1e5 (camera, lights, clip planes)."""
    from .pipeline import render
    from .scene_file import parse_scene
    base = render(parse_scene(scaled_scene(1.0), "<selftest>"))
    worst, moved = 0.0, 0
    for s in (1e-4, 1e5):
        img = render(parse_scene(scaled_scene(s), "<selftest>")).rgba
        worst = max(worst, float(np.abs(img - base.rgba).max()))
        moved += int((img[..., 3] != base.rgba[..., 3]).sum())
    return (worst <= SCALE_BOUND and moved == 0,
            f"scale 1e-4 / 1e5: max diff {worst:.1e} (bound {SCALE_BOUND:.0e}), "
            f"{moved} pixels of coverage changed")


def thread_counts():
    """The same render with 1 and 2 threads (and 1 again): identical bytes."""
    from . import jit
    from .pipeline import render
    from .scene_file import parse_scene
    before = jit.get_threads()
    counts = [1, 2, 1]
    images = []
    try:
        for n in counts:
            used = jit.set_threads(n)
            res = render(parse_scene(scaled_scene(1.0), "<selftest>"), aovs=("depth", "normal"))
            images.append((used, res.rgba.tobytes() + res.aovs["depth"].tobytes()
                           + res.aovs["normal"].tobytes()))
    finally:
        jit.set_threads(before)
    same = all(img == images[0][1] for _, img in images[1:])
    used = "/".join(str(u) for u, _ in images)
    return same, f"thread counts {used}: " + ("identical" if same else "DIFFERENT")


#: (case, function) in the order shown
CASES = [
    ("shared edges, 72 rotations", shared_edges),
    ("fans around random points", fans),
    ("top-left rule", top_left_rule),
    ("coverage vs exact integers", exact_coverage),
    ("huge triangles (1e9 samples)", huge_triangles),
    ("nothing behind the eye", behind_the_eye),
    ("fans clipped off screen", clipped_fans),
    ("16384-sample span drift", span_drift),
    ("depth order at 1e-4 of range", depth_order),
    ("shading stays finite", shading_finite),
    ("scene scale invariance", scale_invariance),
    ("determinism", thread_counts),
]


def run(cases=None, on_result=None):
    """Run every case (a failing or crashing one does not stop the others); returns Results.
    `on_result(result)` is called as each case finishes."""
    results = []
    for name, case in (CASES if cases is None else cases):
        t = time.perf_counter()
        try:
            passed, figure = case()
        except Exception as e:  # a crash is a failure of that case, reported in its row
            passed, figure = False, f"raised {type(e).__name__}: {e}"
        result = Result(name, bool(passed), figure, time.perf_counter() - t)
        results.append(result)
        if on_result is not None:
            on_result(result)
    return results


def format_table(results):
    """The results as a text table: case, result (pass / FAIL), the figure measured."""
    width = max([len("case")] + [len(r.name) for r in results])
    lines = [f"{'case':<{width}}  result  measured", f"{'-' * width}  ------  {'-' * 40}"]
    for r in results:
        lines.append(f"{r.name:<{width}}  {'pass' if r.passed else 'FAIL':<6}  {r.figure}")
    failed = sum(not r.passed for r in results)
    total = sum(r.seconds for r in results)
    lines.append(f"all {len(results)} cases passed in {total:.1f} s" if not failed
                 else f"{failed} of {len(results)} cases FAILED ({total:.1f} s)")
    return "\n".join(lines)


def as_json(results, seconds=None):
    """The results as a JSON-ready dict: each case's name, result, figure and seconds, the
    bounds the cases hold, and the machine (cores, threads, versions, load average), for
    docs/ROBUSTNESS.md (bench/robustness.py) or a bug report."""
    from . import __version__, jit
    import numba
    return {"cases": [{"name": r.name, "passed": r.passed, "figure": r.figure,
                       "seconds": r.seconds} for r in results],
            "passed": all(r.passed for r in results),
            "cases_seconds": sum(r.seconds for r in results),
            "seconds": seconds,
            "bounds": {"span_drift": SPAN_BOUND, "scale_invariance": SCALE_BOUND},
            "machine": {"shadeline": __version__, "python": platform.python_version(),
                        "numpy": np.__version__, "numba": numba.__version__,
                        "platform": platform.platform(), "cpus": os.cpu_count(),
                        "threads": jit.get_threads(),
                        "load_average": (list(os.getloadavg())
                                         if hasattr(os, "getloadavg") else None)}}


def check_json_path(path):
    """Raise OutputError unless `path` can take the JSON file; run before the cases."""
    from .errors import OutputError
    path = os.fspath(path)
    if os.path.isdir(path):
        raise OutputError(path, "is a directory")
    folder = os.path.dirname(path) or "."
    if not os.path.isdir(folder):
        raise OutputError(path, f"folder does not exist: {folder}")
    if not os.access(folder, os.W_OK | os.X_OK):
        raise OutputError(path, f"folder is not writable: {folder}")


def write_json(path, data):
    """Write `data` to `path` whole or not at all (a temporary file beside it, renamed)."""
    path = os.fspath(path)
    fd, temp = tempfile.mkstemp(dir=os.path.dirname(path) or ".", prefix=".selftest.",
                                suffix=".tmp")
    try:
        with os.fdopen(fd, "w") as f:
            json.dump(data, f, indent=1)
            f.write("\n")
        os.replace(temp, path)
    except BaseException:
        if os.path.exists(temp):
            os.unlink(temp)
        raise
