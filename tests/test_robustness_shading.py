"""Issue 3: the hard cases stay numerically stable, each promise proved by its own test;
docs/ROBUSTNESS.md lists every promise, the test that proves it and the figure measured.
The files are test_robustness_coverage / _clip / _interpolation / _shading / _determinism.

Promise 4: shading: the exact value (or a derived bound) for every hard case, not only
a finite one; scale 1e-4 / 1e5 gives the same image.
"""
import itertools
import math

import numpy as np
import pytest

from renderer import pipeline
from renderer.scene_file import parse_scene
from renderer.selftest import SCALE_BOUND, scaled_scene   # the selftest's own scene and bound
from tests.test_robustness_coverage import FH, FW, TAN, mesh_scene


# ---------------------------------------------------------------------------------------
# Promise 4: shading
# ---------------------------------------------------------------------------------------

HARD_OBJ = """\
# a good triangle, and the same triangle reversed: faces that cancel
v 0 0 0
v 1 0 0
v 0 1 0
f 1 2 3
f 1 3 2
# zero area: collinear corners, and a repeated corner
v 2 0 0
v 3 0 0
v 4 0 0
f 4 5 6
f 1 1 2
# a sliver, 1e-9 thick
v -1 -1 0
v 1 -1 1e-9
v 3 -1.000000001 0
f 7 8 9
# duplicated vertices at the positions of 1, 2, 3
v 0 0 0
v 1 0 0
v 0 1 0
f 10 11 12
# a fold of 179.99 degrees: normals that almost cancel
v 0 2 0
v 1 2 0
v 0.5 2.5 0
v 0.5 2.5 -0.0001
f 13 14 15
f 14 13 16
"""

HARD_SCENE = """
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
# a point light exactly at vertex 1 (distance 0), a spot exactly at vertex 2 with a 1e6
# exponent, a light behind the surface (N.L < 0) and one grazing it (R.V < 0 at the eye)
[[lights]]
type = "point"
position = [0.0, 0.0, 0.0]
attenuation = {attenuation}
[[lights]]
type = "spot"
position = [1.0, 0.0, 0.0]
direction = [0.0, 0.0, -1.0]
attenuation = {attenuation}
exponent = 1e6
[[lights]]
type = "directional"
direction = [0.0, 0.0, 1.0]
[[lights]]
type = "point"
position = [0.5, 0.5, -5.0]
[[lights]]
type = "point"
position = [-30.0, 0.5, 0.001]
[[objects]]
mesh = "hard.obj"
material = "m"
normals = "{normals}"
crease_angle = 180.0
"""


def assert_finite(res):
    assert np.isfinite(res.rgba).all()
    for name, aov in res.aovs.items():
        assert np.isfinite(aov).all(), name
    covered = res.rgba[..., 3] > 0
    if "normal" in res.aovs and covered.any():
        lengths = np.linalg.norm(res.aovs["normal"][covered], axis=1)
        assert np.abs(lengths - 1).max() < 1e-5           # renormalized, never zero


# What the hard scene must show, derived from its text. The camera at E = (0.5, 0.5, 3) looks
# straight down -z (fov 45, 24 x 20): the plane z = 0 is parallel to the image, every point
# of it at depth 3, and a sample at raster (sx, sy) (pixel units) sees
#     x = 0.5 + 3 tan(22.5) (2 sx / 24 - 1) 1.2,   y = 0.5 + 3 tan(22.5) (1 - 2 sy / 20).
# Only the triangle O = (0,0,0), X = (1,0,0), Y = (0,1,0) is in view (the sliver, the fold
# and the zero-area faces lie outside it or cover nothing), three times: faces 1 2 3 and
# 10 11 12 (front) and 1 3 2 (back). So at a pixel centre inside it: 2 fragments culled, 3
# two-sided; depth 3; normal +z (the front copy, drawn first, keeps the tie; the back one
# flipped is +z too).
# Its colour at a point P = (x, y, 0), N = +z, k_a = 1, Ia = 0.1, colour 0.8, k_d = 0.8,
# k_s = 1: lights 1 to 4 give nothing anywhere but at a vertex: the point light at O and the
# spot at X lie in the plane (N.L = 0, the spot's cosine 0 < cos 30), the directional light
# and the point at z = -5 are behind it (N.L < 0). Light 5, at Q = (-30, 0.5, 0.001), grazes
# it: N.L = 0.001 / |Q - P| ~ 3.3e-5, and R.V <= 0.17, N.H <= 0.71 (so ^1e4 and ^1e6 are 0)
# while ^0 = 1. So C(P) = 0.08 + 0.64 (0.001 / |Q - P|) + [n = 0].
# At the vertices the lights at distance 0 are head-on (L = N, R = N, the spot's cosine 1):
#     C(O) = C(O) + A (0.64 + s(O)),  C(X) = C(X) + A (0.64 + s(X)),  C(Y) as it is,
# s = (N.V)^n or (N.H)^n (V towards the eye), A = 1/c: 1 for attenuation [1, 0, 0], and for
# [0, 0, 1] the formula's 1 / 0 (the kernel's finite stand-in is 1 / 1e-30).
# flat: C(centroid); phong: C at each sample; gouraud: the vertex colours weighted by the
# barycentrics of P, which on this triangle are (1 - x - y, x, y) (perspective-correct =
# affine here: the depth is constant).
HARD_EYE = np.array([0.5, 0.5, 3.0])
HARD_Q = np.array([-30.0, 0.5, 0.001])
HARD_TAN = math.tan(math.radians(22.5))
#: px from an edge of the triangle, in the image, below which a pixel is not checked
HARD_MARGIN = 0.01


def hard_plane_point(sx, sy):
    """Where the ray through raster (sx, sy) (pixel units, 24 x 20) meets z = 0."""
    return (0.5 + 3 * HARD_TAN * (2 * sx / 24 - 1) * 1.2, 0.5 + 3 * HARD_TAN * (1 - 2 * sy / 20))


def hard_colour(x, y, shininess):
    """C(P) of the comment above, away from the vertices."""
    d = np.sqrt((HARD_Q[0] - x) ** 2 + (HARD_Q[1] - y) ** 2 + HARD_Q[2] ** 2)
    return 0.08 + 0.64 * HARD_Q[2] / d + (1.0 if shininess == 0 else 0.0)


def hard_vertex_colours(shininess, highlight, a):
    """C(O), C(X), C(Y) for Gouraud, with A = a for the two lights at distance 0."""
    out = []
    for p, at_light in (((0.0, 0.0), True), ((1.0, 0.0), True), ((0.0, 1.0), False)):
        c = hard_colour(*p, shininess)
        if at_light:
            v = HARD_EYE - (*p, 0.0)
            v /= np.linalg.norm(v)
            cos = v[2] if highlight == "phong" else (v + (0, 0, 1))[2] / np.linalg.norm(
                v + (0, 0, 1))
            c += a * (0.64 + cos ** shininess)
        out.append(c)
    return out


def hard_expectations(samples, shading, highlight, shininess, a):
    """Per pixel (20, 24): whether every sample lies inside the triangle (farther than
    HARD_MARGIN px from its edges), outside it, and the expected colour and its tolerance
    (float32 plus, for Gouraud, what snapping the corners by 1/512 sample may move it)."""
    k = math.isqrt(samples)
    offsets = (np.arange(k) + 0.5) / k
    sy, sx = np.mgrid[0:20, 0:24]
    inside = np.ones((20, 24), dtype=bool)
    outside = np.ones((20, 24), dtype=bool)
    colour = np.zeros((20, 24))
    # Pixels per world unit, and the edges' distances in pixels.
    per_x, per_y = 24 / (2 * 3 * HARD_TAN * 1.2), 20 / (2 * 3 * HARD_TAN)
    c_o, c_x, c_y = hard_vertex_colours(shininess, highlight, a)
    for oy in offsets:
        for ox in offsets:
            x, y = hard_plane_point(sx + ox, sy + oy)
            dist = np.minimum.reduce([x * per_x, y * per_y,
                                      (1 - x - y) / math.hypot(1 / per_x, 1 / per_y)])
            inside &= dist > HARD_MARGIN
            outside &= dist < -HARD_MARGIN
            if shading == "flat":
                colour += hard_colour(1 / 3, 1 / 3, shininess)
            elif shading == "phong":
                colour += hard_colour(x, y, shininess)
            else:
                colour += (1 - x - y) * c_o + x * c_x + y * c_y
    colour /= samples
    tolerance = 2e-6 * np.abs(colour)
    if shading == "gouraud":
        slope = abs(c_x - c_o) / per_x + abs(c_y - c_o) / per_y     # per pixel, screen-affine
        tolerance += 2 * slope / (512 * k)
    return inside, outside, colour, tolerance


@pytest.mark.parametrize("shading", ["flat", "gouraud", "phong"])
@pytest.mark.parametrize("highlight", ["phong", "blinn"])
def test_shading_of_the_hard_cases_stays_finite(tmp_path, shading, highlight):
    (tmp_path / "hard.obj").write_text(HARD_OBJ)
    meshes = {}
    runs = itertools.product(["0.0", "1e4", "1e6"], ["[1.0, 0.0, 0.0]", "[0.0, 0.0, 1.0]"],
                             [("true", 1, "smooth"), ("false", 4, "faceted")])
    for shininess, attenuation, (cull, samples, normals) in runs:
        text = HARD_SCENE.format(samples=samples, shading=shading, cull=cull,
                                 shininess=shininess, highlight=highlight,
                                 attenuation=attenuation, normals=normals)
        scene = parse_scene(text, tmp_path / "hard.toml")
        if normals not in meshes:
            meshes[normals] = pipeline.load_meshes(scene)
        res = pipeline.render(scene, aovs=("depth", "normal", "fragments"),
                              meshes=meshes[normals])
        assert res.stats["pixels_shaded"] > 0
        assert_finite(res)
        # Coverage, fragments, depth and normal, exactly as the comment above derives them.
        inside, outside, colour, tolerance = hard_expectations(
            samples, shading, highlight, float(shininess), 1.0)
        frag = res.aovs["fragments"][..., 0]
        assert inside.sum() >= 20
        assert (frag[inside] == (2 if cull == "true" else 3)).all() and (frag[outside] == 0).all()
        alpha = res.rgba[..., 3]
        assert (alpha[inside] == 1).all() and (alpha[outside] == 0).all()
        assert np.abs(res.aovs["depth"][..., 0][inside] - 3.0).max() < 3e-6
        assert (res.aovs["normal"][inside] == (0.0, 0.0, 1.0)).all()
        # The colour: exact but where a light at distance 0 makes A = 1 / 0 (Gouraud with
        # attenuation [0, 0, 1]): there it is finite, and huge where those vertices weigh in.
        rgb = res.rgba[..., :3][inside]
        if shading == "gouraud" and attenuation == "[0.0, 0.0, 1.0]":
            assert (rgb > 1e20).all()
            continue
        err = np.abs(rgb - colour[inside][:, None])
        assert (err <= tolerance[inside][:, None]).all(), (err.max(), shading, shininess)


def _quad_view(margin=0.01):
    """For the 4 x 4 quad at z = -5 seen by mesh_scene's camera (the origin, looking down
    -z, fov 40, 48 x 40): the world (x, y) at each pixel centre, which pixels lie inside it
    and outside it (farther than `margin` px from its edges), and px per world unit."""
    sy, sx = np.mgrid[0:FH, 0:FW] + 0.5
    x = 5 * TAN * (2 * sx / FW - 1) * FW / FH
    y = 5 * TAN * (1 - 2 * sy / FH)
    per_x, per_y = FW / (2 * 5 * TAN * FW / FH), FH / (2 * 5 * TAN)
    edge = np.minimum((2 - np.abs(x)) * per_x, (2 - np.abs(y)) * per_y)
    return x, y, edge > margin, edge < -margin, (per_x, per_y)


@pytest.mark.parametrize("shading", ["flat", "gouraud", "phong"])
def test_zero_and_cancelling_vertex_normals_stay_finite(shading):
    # Normals handed to the kernels as they are: zero, non-finite, and opposite at the ends of
    # an edge (so the interpolated normal passes through zero). The light shines along -z
    # (L = +z), the material is k_d = 0.8, colour 0.8, nothing else: a normal n gives
    # 0.64 max(n_z, 0). pack.py makes a NaN normal a zero one. Then, exactly:
    # - flat: the face normal, +z: 0.64 everywhere;
    # - zero (or NaN) normals: Gouraud evaluates with n = 0: 0; Phong, finding the
    #   interpolated normal zero, uses the face normal: 0.64;
    # - +z, -z, -z, +z at the corners (-2,-2), (2,-2), (-2,2), (2,2): Gouraud weights the
    #   corner colours 0.64 and 0 by the barycentrics, 0.64 |x + y| / 4 on both halves;
    #   Phong's interpolated normal is (|x + y| / 2 - 1) (+-z): lit (0.64) where |x + y| > 2,
    #   0 where |x + y| < 2 (where it is zero: the face normal).
    positions = np.array([[-2.0, -2.0, -5.0], [2.0, -2.0, -5.0], [-2.0, 2.0, -5.0],
                          [2.0, 2.0, -5.0]])
    faces = np.array([[0, 1, 2], [1, 3, 2]], dtype=np.int32)
    text = mesh_scene(cull=False).replace("[render]", f'[render]\nshading = "{shading}"')
    x, y, inside, outside, (per_x, per_y) = _quad_view()
    s = np.abs(x + y)
    knife = np.abs(s - 2) / math.hypot(1 / per_x, 1 / per_y) < 0.01     # px from |x+y| = 2
    for kind, normals in (("zero", [[0, 0, 0]] * 4), ("nan", [[np.nan, 0, 0]] * 4),
                          ("cancelling", [[0, 0, 1], [0, 0, -1], [0, 0, -1], [0, 0, 1]])):
        normals = np.asarray(normals, dtype=np.float32)
        res = pipeline.render(parse_scene(text), aovs=("depth", "normal"),
                              meshes=[(positions, faces, normals)])
        assert np.isfinite(res.rgba).all() and np.isfinite(res.aovs["normal"]).all()
        alpha = res.rgba[..., 3]
        assert (alpha[inside] == 1).all() and (alpha[outside] == 0).all()
        assert inside.sum() > FW * FH * 3 // 4 and outside.sum() > 0
        tolerance = 2e-6
        if shading == "flat":
            want, check = np.full(x.shape, 0.64), inside
        elif kind != "cancelling":
            want, check = np.full(x.shape, 0.0 if shading == "gouraud" else 0.64), inside
        elif shading == "gouraud":
            # + what snapping the corners by 1/512 px may move a colour of this slope
            want, check = 0.64 * s / 4, inside
            tolerance += 2 * 0.16 * (1 / per_x + 1 / per_y) / 512
        else:
            want, check = np.where(s > 2, 0.64, 0.0), inside & ~knife
            assert (check & (s > 2)).sum() > 100 and (check & (s < 2)).sum() > 100
        err = np.abs(res.rgba[..., :3][check] - want[check][:, None])
        assert err.max() <= tolerance, (kind, err.max())




@pytest.mark.parametrize("s", [1e-4, 1e5])
def test_the_same_scene_scaled_gives_the_same_image(s):
    aovs = ("depth", "fragments")
    base = pipeline.render(parse_scene(scaled_scene(1.0)), aovs=aovs)
    scaled = pipeline.render(parse_scene(scaled_scene(s)), aovs=aovs)
    diff = np.abs(scaled.rgba - base.rgba)
    assert diff.max() <= SCALE_BOUND, diff.max()
    # Coverage does not move at all: the same alpha and fragments at every pixel.
    assert (scaled.rgba[..., 3] == base.rgba[..., 3]).all()
    assert (scaled.aovs["fragments"] == base.aovs["fragments"]).all()
    depth, depth_s = base.aovs["depth"], scaled.aovs["depth"] / s
    covered = depth > 0
    assert np.abs(depth_s[covered] / depth[covered] - 1).max() < 1e-5


EXPOSURE_SCENE = """
[render]
width = 16
height = 12
exposure = {exposure}
[[lights]]
type = "directional"
direction = [0.0, 0.0, -1.0]
[[objects]]
primitive = "icosphere"
subdivisions = 1
"""


FLOAT32_MAX = float(np.finfo(np.float32).max)


@pytest.mark.parametrize("exposure", [128.0, 129.0, 200.0, -140.0])
def test_a_large_finite_exposure_gives_a_finite_image(exposure):
    # The final colour times 2^exposure, then float32's range: every channel is exactly
    # min(c 2^e, FLOAT32_MAX) of the exposure-0 image c (a power of two scales a float
    # exactly: one rounding, at float32's ends only), alpha unchanged. 2^128 and beyond are not
    # float32 numbers, but 0.3 x 2^129 = 2.0e38 is; 2^-140 is a subnormal.
    base = pipeline.render(parse_scene(EXPOSURE_SCENE.format(exposure=0.0))).rgba
    res = pipeline.render(parse_scene(EXPOSURE_SCENE.format(exposure=exposure))).rgba
    want = np.minimum(base[..., :3].astype(np.float64) * 2.0 ** exposure, FLOAT32_MAX)
    assert (res[..., :3] == want.astype(np.float32)).all()
    assert (res[..., 3] == base[..., 3]).all() and (base[..., 3] > 0).sum() > 20
    # Beyond 2^128 some channels reach float32's largest value (at 129 not all: c < 1/2).
    lit = base[..., :3] > 0
    assert (res[..., :3][lit] == FLOAT32_MAX).any() == (exposure > 128)


F20 = float(np.float32(1e20))


@pytest.mark.parametrize("overrides, unit, factor", [
    (["lights[0].intensity=1e39"], [], (FLOAT32_MAX,) * 3),
    (["materials.default.color=[1e39, 0.5, 0.5]"], ["materials.default.color=[1.0, 0.5, 0.5]"],
     (FLOAT32_MAX, 1.0, 1.0)),
    (["render.background=[1e39, 0.0, 0.0]"], [], None),
    (["lights[0].intensity=1e20", "materials.default.color=[1e20, 0.5, 0.5]"],
     ["materials.default.color=[1.0, 0.5, 0.5]"], (F20 * F20, F20, F20))])
def test_finite_values_beyond_float32_give_a_finite_image_or_a_scene_error(overrides, unit,
                                                                            factor):
    # Every number enters the kernels as its float32 (pack.to_float32: 1e39 becomes
    # FLOAT32_MAX, 1e20 its nearest float32), and each colour leaves clamped to float32's
    # range. The formula is linear in the light's intensity and in a colour, so the image is
    # the same scene with those values 1 (`unit`), times their float32 values, clamped: within
    # float32 rounding (3 roundings, 2e-7); where 1e20 x 1e20 x the unit image passes 3.4e38
    # the channel is FLOAT32_MAX. (The exact formula with 1e39 itself would be up to 2.9x
    # brighter wherever that is still below FLOAT32_MAX: the image is that of the clamped
    # scene.) A background of 1e39 is FLOAT32_MAX where nothing is drawn.
    from renderer.errors import SceneError
    try:
        scene = parse_scene(EXPOSURE_SCENE.format(exposure=0.0), overrides=overrides)
    except SceneError:
        return                                       # refusing it is a fine answer too
    got = pipeline.render(scene).rgba
    assert np.isfinite(got).all()
    base = pipeline.render(parse_scene(EXPOSURE_SCENE.format(exposure=0.0),
                                       overrides=unit)).rgba
    assert (got[..., 3] == base[..., 3]).all()
    covered = base[..., 3] == 1
    assert covered.sum() > 20 and (~covered).sum() > 20
    if factor is None:
        assert (got[covered] == base[covered]).all()
        assert (got[~covered][:, :3] == (FLOAT32_MAX, 0.0, 0.0)).all()
        return
    want = np.minimum(base[..., :3].astype(np.float64) * factor, FLOAT32_MAX)
    assert (np.abs(got[..., :3] - want) <= 2e-7 * want).all()
    if overrides[0].endswith("1e20"):
        # red passes float32's range wherever drawn (the unit image's red is >= 0.25 there)
        assert (got[..., 0][covered] == FLOAT32_MAX).all()
