"""The effects the contract adds, each against its closed form. The effect analysis and the
per-scene kernel variants: test_effects_analysis.py."""
import cmath
import math

import numpy as np
import pytest

from renderer import pipeline
from renderer.effects import scene_effects
from renderer.pack import pack_fog, pack_lights, pack_materials
from renderer.scene import Fog, Light, Material
from renderer.scene_file import parse_scene
from renderer.shade import fog_factor, fresnel, illuminate
from renderer.shadows import NO_MAPS

F32 = np.float32


# Fresnel -------------------------------------------------------------------------------------
def exact_fresnel(n, k, theta_degrees):
    """Unpolarized reflectance from air into a medium of complex index n + ik (complex maths)."""
    eta = complex(n, k)
    ci = math.cos(math.radians(theta_degrees))
    si2 = 1 - ci * ci
    ct = cmath.sqrt(eta * eta - si2)               # eta cos(theta_t)
    rs = (ci - ct) / (ci + ct)
    rp = (eta * eta * ci - ct) / (eta * eta * ci + ct)
    return (abs(rs) ** 2 + abs(rp) ** 2) / 2


@pytest.mark.parametrize("theta", [0.0, 45.0, 60.0, 89.0])
@pytest.mark.parametrize("n", [1.33, 1.5, 2.4])
def test_dielectric_fresnel_is_exact(theta, n):
    got = fresnel(2, F32(math.cos(math.radians(theta))), F32(n), F32(0.0))
    assert got == pytest.approx(exact_fresnel(n, 0.0, theta), rel=2e-5, abs=1e-6)


@pytest.mark.parametrize("theta", [0.0, 45.0, 60.0, 89.0])
@pytest.mark.parametrize("n, k", [(0.18, 3.42), (1.1, 6.9), (2.8, 3.1)])   # gold, silver-ish
def test_conductor_fresnel_is_exact(theta, n, k):
    got = fresnel(3, F32(math.cos(math.radians(theta))), F32(n), F32(k))
    assert got == pytest.approx(exact_fresnel(n, k, theta), rel=1e-4, abs=1e-5)


def test_fresnel_closed_forms_at_normal_and_grazing_incidence():
    n, k = 1.5, 0.0
    assert fresnel(2, F32(1), F32(n), F32(k)) == pytest.approx(((n - 1) / (n + 1)) ** 2, rel=1e-6)
    assert fresnel(1, F32(1), F32(n), F32(k)) == pytest.approx(((n - 1) / (n + 1)) ** 2, rel=1e-6)
    n, k = 0.27, 2.78
    assert fresnel(3, F32(1), F32(n), F32(k)) == pytest.approx(
        ((n - 1) ** 2 + k ** 2) / ((n + 1) ** 2 + k ** 2), rel=1e-5)
    for model in (1, 2, 3):
        assert fresnel(model, F32(0), F32(1.5), F32(2.0)) == pytest.approx(1.0, abs=1e-6)
    assert fresnel(0, F32(0.3), F32(1.5), F32(0.0)) == 1.0


@pytest.mark.parametrize("theta", [0.0, 45.0, 60.0, 89.0])
def test_schlick_approximation(theta):
    c = math.cos(math.radians(theta))
    f0 = (0.5 / 2.5) ** 2
    assert fresnel(1, F32(c), F32(1.5), F32(0)) == pytest.approx(f0 + (1 - f0) * (1 - c) ** 5,
                                                               rel=1e-5)


def test_fresnel_weights_the_highlight():
    # W(theta) = k_s F(theta), theta between N and L: here 60 degrees, dielectric n = 1.5.
    m = Material(color=(0, 0, 0), diffuse=0.0, specular=0.8, shininess=10.0,
                 fresnel="dielectric", ior=1.5)
    theta = math.radians(60)
    light = Light(type="directional", key_path="l",
                  direction=(-math.sin(theta), -math.cos(theta), 0.0))
    r = (-math.sin(theta), math.cos(theta), 0.0)          # the mirror direction: R.V = 1
    mats, _ = pack_materials({"m": m})
    out = illuminate(tuple(F32(x) for x in (0, 1, 0)), (F32(0),) * 3,
                     tuple(F32(x) for x in r), mats[0], pack_lights([light]),
                     np.zeros(3, F32), *NO_MAPS)
    assert out[0] == pytest.approx(0.8 * exact_fresnel(1.5, 0, 60.0), rel=1e-4)


# Fog -----------------------------------------------------------------------------------------
@pytest.mark.parametrize("fog, distance, want", [
    (Fog(mode="linear", start=2.0, end=10.0), 2.0, 1.0),
    (Fog(mode="linear", start=2.0, end=10.0), 6.0, 0.5),
    (Fog(mode="linear", start=2.0, end=10.0), 10.0, 0.0),
    (Fog(mode="linear", start=2.0, end=10.0), 30.0, 0.0),
    (Fog(mode="linear", start=2.0, end=10.0), 0.5, 1.0),
    (Fog(mode="exp", density=0.1), 5.0, math.exp(-0.5)),
    (Fog(mode="exp2", density=0.1), 5.0, math.exp(-0.25)),
    (Fog(mode="exp", density=0.0), 1e6, 1.0),
])
def test_fog_factor(fog, distance, want):
    assert fog_factor(pack_fog(fog), F32(distance)) == pytest.approx(want, rel=1e-6, abs=1e-7)


WALL = """
[render]
width = 32
height = 24
shading = "{shading}"
background = [0.0, 0.0, 0.0]
[camera]
position = [0.0, 0.0, 0.0]
look_at = [0.0, 0.0, -1.0]
fov = 30.0
[materials.glow]
color = [0.0, 0.0, 0.0]
ambient = 0.0
diffuse = 0.0
emission = [0.9, 0.6, 0.3]
[[objects]]
primitive = "plane"
size = 40.0
rotate = [90.0, 0.0, 0.0]
translate = [0.0, 0.0, -{distance}]
material = "glow"
"""


@pytest.mark.parametrize("shading", ["flat", "gouraud", "phong"])
def test_fog_on_a_wall_follows_the_eye_distance(shading):
    # Each pixel sees the wall at Euclidean distance d = D / cos(angle off axis).
    distance = 6.0
    fog = '[fog]\nmode = "exp"\ndensity = 0.15\ncolor = [0.2, 0.3, 0.4]\n'
    scene = parse_scene(WALL.format(shading=shading, distance=distance) + fog)
    img = pipeline.render(scene).rgba
    h, w = img.shape[:2]
    f = 1 / math.tan(math.radians(15))
    ys, xs = np.mgrid[0:h, 0:w]
    x_cam = ((xs + 0.5) / w * 2 - 1) * (w / h) / f
    y_cam = (1 - (ys + 0.5) / h * 2) / f
    d = distance * np.sqrt(1 + x_cam ** 2 + y_cam ** 2)
    k = np.exp(-0.15 * d)[..., None]
    want = k * np.array([0.9, 0.6, 0.3]) + (1 - k) * np.array([0.2, 0.3, 0.4])
    assert np.abs(img[..., :3] - want).max() < 1e-4
    assert "fog" in pipeline.render(scene).stats["effects"]


# Transparency --------------------------------------------------------------------------------
PANES = """
[render]
width = 24
height = 24
shading = "flat"
background = [0.1, 0.2, 0.3]
[camera]
position = [0.0, 0.0, 5.0]
fov = 40.0
[materials.red]
color = [0.0, 0.0, 0.0]
ambient = 0.0
diffuse = 0.0
emission = [1.0, 0.0, 0.0]
opacity = 0.5
[materials.blue]
color = [0.0, 0.0, 0.0]
ambient = 0.0
diffuse = 0.0
emission = [0.0, 0.0, 1.0]
opacity = 0.25
[materials.grey]
color = [0.0, 0.0, 0.0]
ambient = 0.0
diffuse = 0.0
emission = [0.5, 0.5, 0.5]
"""
PANE = """
[[objects]]
name = "{name}"
primitive = "plane"
size = {size}
rotate = [90.0, 0.0, 0.0]
translate = [0.0, 0.0, {z}]
material = "{name}"
"""


def panes(order, opaque_back=False):
    parts = {"red": PANE.format(name="red", size=1.5, z=0.5),
             "blue": PANE.format(name="blue", size=1.5, z=-0.5)}
    text = PANES + "".join(parts[n] for n in order)
    if opaque_back:
        text += PANE.format(name="grey", size=1.0, z=-1.5)
    return parse_scene(text)


@pytest.mark.parametrize("opaque_back", [False, True])
def test_transparency_is_composited_in_depth_order_in_either_file_order(opaque_back):
    a = pipeline.render(panes(["red", "blue"], opaque_back))
    b = pipeline.render(panes(["blue", "red"], opaque_back))
    assert a.rgba.tobytes() == b.rgba.tobytes()
    assert "transparency" in a.stats["effects"]
    centre = a.rgba[12, 12]
    back, a_back = (np.array([0.5, 0.5, 0.5]), 1.0) if opaque_back else (
        np.array([0.1, 0.2, 0.3]), 0.0)
    # Far to near: blue (z = -0.5, opacity 0.25), then red (z = 0.5, opacity 0.5).
    c = 0.25 * np.array([0, 0, 1.0]) + 0.75 * back
    c = 0.5 * np.array([1.0, 0, 0]) + 0.5 * c
    alpha = 1 - (1 - 0.5) * (1 - 0.25) * (1 - a_back)
    assert np.allclose(centre[:3], c, atol=1e-6) and centre[3] == pytest.approx(alpha)


def test_opaque_surface_in_front_hides_transparent_ones():
    text = PANES + PANE.format(name="red", size=1.5, z=-0.5) + PANE.format(name="grey",
                                                                            size=1.0, z=0.5)
    img = pipeline.render(parse_scene(text)).rgba
    assert np.allclose(img[12, 12], [0.5, 0.5, 0.5, 1.0])


@pytest.mark.parametrize("first, second", [("red", "blue"), ("blue", "red")])
def test_coincident_transparent_surfaces_keep_the_first_drawn_in_front(first, second):
    # The depth test's tie rule (SCENE_FORMAT.md: at equal depth the one drawn first keeps
    # the pixel) for transparent surfaces: of two panes at the same depth, the one drawn first
    # lies in front, composited last.
    text = PANES + PANE.format(name=first, size=1.5, z=0.0) + PANE.format(name=second,
                                                                           size=1.5, z=0.0)
    centre = pipeline.render(parse_scene(text)).rgba[12, 12]
    pane = {"red": (0.5, np.array([1.0, 0.0, 0.0])), "blue": (0.25, np.array([0.0, 0.0, 1.0]))}
    c = np.array([0.1, 0.2, 0.3])
    for name in (second, first):                        # far to near
        opacity, colour = pane[name]
        c = opacity * colour + (1 - opacity) * c
    assert np.allclose(centre[:3], c, atol=1e-6), (centre, c)
    assert centre[3] == pytest.approx(1 - 0.5 * 0.75)


def test_opaque_surface_under_glass_keeps_its_depth_and_only_glass_is_layered():
    # CLI.md: the depth AOV is the nearest opaque surface's depth along the view axis, so a
    # glass pane in front does not change it; and the opaque surfaces of a scene with glass
    # are depth-tested, never composited as layers: the transparent fragments are the glass's
    # samples, as many as the same pane covers when it is opaque.
    glass = PANE.format(name="red", size=1.5, z=0.5)
    wall = PANE.format(name="grey", size=1.0, z=-1.5)
    res = pipeline.render(parse_scene(PANES + glass + wall), aovs=("depth", "normal"))
    assert res.aovs["depth"][12, 12, 0] == pytest.approx(5.0 + 1.5, rel=1e-6)
    assert np.allclose(res.aovs["normal"][12, 12], [0.0, 0.0, 1.0], atol=1e-6)
    alone = pipeline.render(parse_scene(PANES.replace("opacity = 0.5", "opacity = 1.0") + glass))
    assert res.stats["transparent_fragments"] == alone.stats["pixels_shaded"] > 50


# Area lights ---------------------------------------------------------------------------------
def rectangle_form_factor(a, b):
    """Point to a parallel a x b rectangle whose corner lies straight above it, at height 1."""
    return (a / math.sqrt(1 + a * a) * math.atan(b / math.sqrt(1 + a * a))
            + b / math.sqrt(1 + b * b) * math.atan(a / math.sqrt(1 + b * b))) / (2 * math.pi)


def test_area_light_converges_to_the_analytic_irradiance():
    # A 2 x 1 rectangle at height 1 facing down, its corner above the point; A = 1/d^2.
    # Each sample carries Il/n cos(theta_e) cos(theta)/d^2: the sum tends to
    # Il / area * integral = Il / area * pi * F.
    exact = math.pi * rectangle_form_factor(2.0, 1.0) / 2.0
    m = Material(color=(1.0, 1.0, 1.0), ambient=0.0, diffuse=1.0)
    mats, _ = pack_materials({"m": m})
    errors = []
    for n in (1, 4, 16, 64, 256, 1024, 4096):
        light = Light(type="area", key_path="l", position=(0.0, 1.0, 0.0), edge1=(2.0, 0.0, 0.0),
                      edge2=(0.0, 0.0, 1.0), samples=n, attenuation=(0.0, 0.0, 1.0))
        out = illuminate((F32(0), F32(1), F32(0)), (F32(0),) * 3, (F32(0), F32(1), F32(0)),
                         mats[0], pack_lights([light]), np.zeros(3, F32), *NO_MAPS)
        errors.append(abs(out[0] - exact) / exact)
    assert errors[-1] < 1e-4
    assert all(later < earlier for earlier, later in zip(errors[2:], errors[3:]))


def test_area_light_is_one_sided():
    # edge1 x edge2 points up: nothing below the rectangle is lit.
    m = Material(color=(1.0, 1.0, 1.0), ambient=0.0, diffuse=1.0)
    mats, _ = pack_materials({"m": m})
    light = Light(type="area", key_path="l", position=(0.0, 1.0, 0.0), edge1=(0.0, 0.0, 1.0),
                  edge2=(2.0, 0.0, 0.0), samples=4)
    out = illuminate((F32(0), F32(1), F32(0)), (F32(0),) * 3, (F32(0), F32(1), F32(0)),
                     mats[0], pack_lights([light]), np.zeros(3, F32), *NO_MAPS)
    assert out == (0.0, 0.0, 0.0)


# Shadows -------------------------------------------------------------------------------------
SHADOW_SCENE = """
[render]
width = 96
height = 96
shading = "{shading}"
[camera]
position = [0.0, 30.0, 0.001]
look_at = [0.0, 0.0, 0.0]
fov = 11.0
[materials.white]
color = [1.0, 1.0, 1.0]
ambient = 0.0
diffuse = 1.0
[[lights]]
{light}
shadows = true
shadow_map_size = 1024
[[objects]]
name = "ball"
primitive = "icosphere"
subdivisions = 5
translate = [0.0, 1.5, 0.0]
material = "white"
[[objects]]
name = "floor"
primitive = "plane"
size = 6.0
divisions = 6
material = "white"
"""
LIGHTS = {
    "directional": 'type = "directional"\ndirection = [1.0, -2.0, 0.0]',
    "point": 'type = "point"\nposition = [-2.0, 5.0, 0.5]',
    "spot": 'type = "spot"\nposition = [-2.0, 5.0, 0.5]\ndirection = [2.0, -5.0, -0.5]\n'
            'cutoff = 50.0',
}
BALL, BALL_RADIUS = np.array([0.0, 1.5, 0.0]), 1.0


def shadow_margin(x, z, kind):
    """Exact: how far the ray from the floor point towards the light passes from the ball's
    surface (negative: through the ball, so the point is in shadow)."""
    p = np.stack([x, np.zeros_like(x), z], -1)
    if kind == "directional":
        to_light = -np.array([1.0, -2.0, 0.0]) / math.sqrt(5)
        to_light = np.broadcast_to(to_light, p.shape)
        length = np.full(x.shape, np.inf)
    else:
        offset = np.array([-2.0, 5.0, 0.5]) - p
        length = np.linalg.norm(offset, axis=-1)
        to_light = offset / length[..., None]
    t = np.clip(np.einsum("...i,...i", BALL - p, to_light), 0, length)
    closest = p + t[..., None] * to_light
    return np.linalg.norm(closest - BALL, axis=-1) - BALL_RADIUS


def floor_points(img_shape, fov=11.0, eye=(0.0, 30.0, 0.001)):
    """Where each pixel centre's ray meets the floor y = 0 (x, z)."""
    h, w = img_shape
    from renderer.transform import camera_from_world
    world_from_camera = np.linalg.inv(camera_from_world(eye, (0, 0, 0), (0, 1, 0)))
    f = 1 / math.tan(math.radians(fov / 2))
    ys, xs = np.mgrid[0:h, 0:w]
    d_cam = np.stack([((xs + 0.5) / w * 2 - 1) / f, (1 - (ys + 0.5) / h * 2) / f,
                      -np.ones_like(xs, dtype=float)], -1)
    d = d_cam @ world_from_camera[:3, :3].T
    t = -eye[1] / d[..., 1]
    return eye[0] + t * d[..., 0], eye[2] + t * d[..., 2]


@pytest.mark.parametrize("kind", ["directional", "point", "spot"])
def test_sphere_shadow_on_a_plane_matches_the_exact_outline(kind):
    scene = parse_scene(SHADOW_SCENE.format(shading="phong", light=LIGHTS[kind]))
    res = pipeline.render(scene)
    img = res.rgba[..., 0]
    x, z = floor_points(img.shape)
    margin = shadow_margin(x, z, kind)
    # The floor where the ball does not hide it from the camera, and the light reaches.
    floor = (np.hypot(x, z) > 1.2) & (np.maximum(abs(x), abs(z)) < 2.9)
    shadowed = img < 1e-6
    in_shadow = floor & (margin < -0.03)
    lit = floor & (margin > 0.03)
    assert in_shadow.sum() > 100 and lit.sum() > 1000
    assert shadowed[in_shadow].all(), "light leaks into the shadow"
    assert not shadowed[lit].any(), "shadow acne or a detached shadow"
    # Within 0.03 of the outline (2 texels): the filter's soft edge.
    assert res.stats["shadow_maps"] == {"directional": 1, "point": 6, "spot": 1}[kind]


def test_shadows_are_tested_where_gouraud_evaluates_light():
    res = pipeline.render(parse_scene(SHADOW_SCENE.format(shading="gouraud",
                                                          light=LIGHTS["directional"])))
    assert np.isfinite(res.rgba).all() and (res.rgba[..., 0] < 1e-6).any()


def test_lit_side_of_the_ball_has_no_acne():
    scene = parse_scene(SHADOW_SCENE.format(shading="phong", light=LIGHTS["directional"]))
    with_shadows = pipeline.render(scene).rgba
    without = pipeline.render(scene, effects=[e for e in scene_effects(scene)
                                              if e != "shadows"]).rgba
    x, z = floor_points(with_shadows.shape[:2])
    ball_top = np.hypot(x, z) < 0.9          # seen from above: the ball's upper half
    assert np.array_equal(with_shadows[ball_top], without[ball_top])


PLATE_SCENE = """
[render]
width = 96
height = 96
shading = "phong"
[camera]
position = [0.0, 10.0, 8.0]
look_at = [0.0, 0.0, 0.0]
fov = 12.0
[materials.white]
color = [1.0, 1.0, 1.0]
ambient = 0.0
diffuse = 1.0
[[lights]]
type = "directional"
direction = [0.0, -1.0, 0.0]
shadows = true
shadow_map_size = {size}
shadow_filter = {radius}
shadow_bias = {bias}
[[objects]]
name = "plate"
primitive = "plane"
size = 1.0
translate = [0.0, 1.0, 0.0]
material = "white"
[[objects]]
name = "floor"
primitive = "plane"
size = 6.0
material = "white"
"""


def plate_render(size, radius, bias):
    """A 1 x 1 plate 1 above a 6 x 6 floor, lit straight down (N.L = 1: a pixel's value is
    the light's visibility there), seen at an angle that shows the floor under the plate."""
    return pipeline.render(parse_scene(PLATE_SCENE.format(size=size, radius=radius,
                                                          bias=bias))).rgba


def test_shadow_bias_is_in_texels_of_the_map():
    # A directional light's map spans the scene's bounding sphere: texel = 2 R / size. Lit
    # straight down (tan = 0) with no filter, the bias is shadow_bias texels, so the floor 1
    # below the plate is in its shadow for a bias below 1 / texel texels, and lit above it.
    size = 64
    radius = math.sqrt(6.0 ** 2 + 1.0 ** 2 + 6.0 ** 2) / 2     # the floor, and the plate at 1
    threshold = 1.0 / (2 * radius / size)                      # 7.5 texels
    shadowed = plate_render(size, 0, 0.5 * threshold)
    lit = plate_render(size, 0, 2.0 * threshold)
    assert shadowed[48, 48, 0] == 0.0                # the floor under the plate's middle
    assert (shadowed[..., 0] == 0.0).sum() > 500
    assert (lit[..., 3] == 1.0).all() and np.allclose(lit[..., 0], 1.0, atol=1e-6)


@pytest.mark.parametrize("radius", [0, 1, 2])
def test_shadow_filter_averages_2r_plus_1_squared_texels(radius):
    # Percentage-closer filtering over (2 r + 1)^2 texels: every value of the light's
    # visibility is a multiple of 1 / (2 r + 1)^2, and the plate's shadow has a soft edge of
    # such values when r > 0.
    img = plate_render(128, radius, 1.0)
    assert (img[..., 3] == 1.0).all()
    values = img[..., 0].astype(np.float64)
    taps = (2 * radius + 1) ** 2
    k = np.rint(values * taps)
    assert np.abs(values - k / taps).max() < 1e-6
    assert (k == 0).sum() > 300 and (k == taps).sum() > 5000
    soft = (k > 0) & (k < taps)
    assert soft.sum() > 20 if radius else not soft.any()
    if radius:
        assert len(np.unique(k[soft])) >= radius + 1
