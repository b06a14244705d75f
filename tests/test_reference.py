"""The analytic reference against values computed by hand from the contract's formula, and
the polygonal renderer converging to it."""
import math

import numpy as np
import pytest

from renderer import pipeline
from renderer.errors import SceneError, ShadelineError
from renderer.reference import (AnalyticUnsupported, read_reference_image, render_analytic,
                                srgb_decode)
from renderer.scene_file import parse_scene

SPHERE = """
[render]
width = {w}
height = {h}
samples = {s}
background = [0.1, 0.2, 0.3]
cull_backfaces = {cull}
exposure = {exposure}
[camera]
position = [0.0, 0.0, 4.0]
fov = {fov}
near = {near}
[ambient]
intensity = 0.2
[materials.m]
color = [0.9, 0.5, 0.25]
ambient = 0.5
diffuse = 0.7
specular = 0.4
shininess = 20.0
highlight = "{highlight}"
[[lights]]
type = "{light}"
{light_keys}
[[objects]]
primitive = "{primitive}"
{params}
material = "m"
"""


def sphere_scene(w=7, h=5, s=1, cull="true", exposure=0.0, fov=40.0, near=0.1,
                 highlight="phong", light="directional", light_keys="direction = [0, 0, -1]",
                 primitive="icosphere", params="radius = 1.0", overrides=()):
    return parse_scene(SPHERE.format(w=w, h=h, s=s, cull=cull, exposure=exposure, fov=fov,
                                     near=near, highlight=highlight, light=light,
                                     light_keys=light_keys, primitive=primitive, params=params),
                       overrides=overrides)


# ---- by hand --------------------------------------------------------------------------------

def hand_ray(px, py, w, h, fov, eye_z=4.0):
    """The ray of pixel centre (px + 0.5, py + 0.5) from a camera at (0, 0, eye_z) looking
    down -Z: written out from the perspective projection, not from transform.py."""
    t = math.tan(math.radians(fov) / 2)
    x = (2 * (px + 0.5) / w - 1) * t * w / h
    y = (1 - 2 * (py + 0.5) / h) * t
    return (0.0, 0.0, eye_z), (x, y, -1.0)


def hand_sphere_hit(eye, d, radius=1.0):
    ex, ey, ez = eye
    a = sum(c * c for c in d)
    b = 2 * (d[0] * ex + d[1] * ey + d[2] * ez)
    c = ex * ex + ey * ey + ez * ez - radius * radius
    t = (-b - math.sqrt(b * b - 4 * a * c)) / (2 * a)
    return tuple(e + t * k for e, k in zip(eye, d))


def unit(v):
    n = math.sqrt(sum(c * c for c in v))
    return tuple(c / n for c in v)


def dot(a, b):
    return sum(x * y for x, y in zip(a, b))


COLOR, KA, KD, KS, N_EXP, IA = (0.9, 0.5, 0.25), 0.5, 0.7, 0.4, 20.0, 0.2


def test_centre_pixel_by_hand():
    # A 7x5 image: pixel (3, 2) looks straight down -Z at the sphere's nearest point (0, 0, 1),
    # where N = L = V = R = +Z: I = k_a Ia c + k_d c + k_s.
    img = render_analytic(sphere_scene())
    expected = [KA * IA * c + KD * c + KS for c in COLOR]
    assert img[2, 3, :3] == pytest.approx(expected, abs=1e-12)
    assert img[2, 3, 3] == 1.0


@pytest.mark.parametrize("highlight", ["phong", "blinn"])
def test_off_centre_pixel_by_hand(highlight):
    # Pixel (4, 1) of a 7x5 image, fov 30 (so the ray still meets the sphere), directional
    # light travelling along (-1, -1, -2): every vector worked out in plain floats.
    w, h, fov = 7, 5, 30.0
    scene = sphere_scene(fov=fov, highlight=highlight, light_keys="direction = [-1, -1, -2]")
    img = render_analytic(scene)
    eye, d = hand_ray(4, 1, w, h, fov)
    p = hand_sphere_hit(eye, d)
    n = unit(p)
    light = unit((1.0, 1.0, 2.0))
    v = unit(tuple(e - q for e, q in zip(eye, p)))
    ndl = dot(n, light)
    assert ndl > 0
    if highlight == "phong":
        r = tuple(2 * ndl * a - b for a, b in zip(n, light))
        cos_spec = dot(r, v)
    else:
        cos_spec = dot(n, unit(tuple(a + b for a, b in zip(light, v))))
    spec = KS * max(cos_spec, 0.0) ** N_EXP
    expected = [KA * IA * c + KD * c * ndl + spec for c in COLOR]
    assert img[1, 4, :3] == pytest.approx(expected, abs=1e-12)


def test_point_light_attenuation_on_a_plane_by_hand():
    # Looking straight down at a plane y = -1 from (0, 3, 0); a point light at (0, 1, 0)
    # with attenuation [1, 0, 0.25] is 2 above the centre: A = 1 / (1 + 0.25 * 4) = 0.5.
    text = """
[render]
width = 5
height = 5
[camera]
position = [0.0, 3.0, 0.0]
look_at = [0.0, 0.0, 0.0]
up = [0.0, 0.0, -1.0]
[materials.m]
color = [1.0, 0.5, 0.5]
diffuse = 0.6
specular = 0.5
shininess = 8.0
[[lights]]
type = "point"
position = [0.0, 1.0, 0.0]
attenuation = [1.0, 0.0, 0.25]
[[objects]]
primitive = "plane"
size = 4.0
translate = [0.0, -1.0, 0.0]
material = "m"
"""
    img = render_analytic(parse_scene(text))
    # N = L = V = R = +Y at the centre: A (k_d c + k_s).
    assert img[2, 2, :3] == pytest.approx([0.5 * (0.6 * c + 0.5) for c in (1.0, 0.5, 0.5)],
                                          abs=1e-12)
    # Pixel (3, 2): the ray reaches the plane (4 below the eye) at x = 4 tan(22.5) * 0.4.
    x = 4 * math.tan(math.radians(22.5)) * (2 * 3.5 / 5 - 1)
    p = (x, -1.0, 0.0)
    to_light = (-x, 2.0, 0.0)
    dist = math.sqrt(dot(to_light, to_light))
    light = unit(to_light)
    v = unit((-x, 4.0, 0.0))
    n = (0.0, 1.0, 0.0)
    ndl = dot(n, light)
    r = tuple(2 * ndl * a - b for a, b in zip(n, light))
    a_s = 1.0 / (1.0 + 0.25 * dist * dist)
    expected = [a_s * (0.6 * c * ndl + 0.5 * max(dot(r, v), 0) ** 8.0) for c in (1, .5, .5)]
    assert img[2, 3, :3] == pytest.approx(expected, abs=1e-12)
    assert p[1] == -1.0


def test_background_exposure_and_alpha():
    img = render_analytic(sphere_scene(exposure=1.0))
    # Corner pixel misses the sphere: the background, exposed, alpha 0.
    assert img[0, 0, :3] == pytest.approx([0.2, 0.4, 0.6], abs=1e-12)
    assert img[0, 0, 3] == 0.0
    expected = [2 * (KA * IA * c + KD * c + KS) for c in COLOR]
    assert img[2, 3, :3] == pytest.approx(expected, abs=1e-12)


def test_supersampling_is_the_mean_of_the_sample_grid():
    # 4 samples per pixel of a 7x5 image = the 14x10 image at one sample, box-filtered.
    fine = render_analytic(sphere_scene(w=14, h=10))
    coarse = render_analytic(sphere_scene(s=4))
    assert coarse == pytest.approx(fine.reshape(5, 2, 7, 2, 4).mean(axis=(1, 3)), abs=1e-12)
    assert set(np.unique(coarse[..., 3])) <= {0.0, 0.25, 0.5, 0.75, 1.0}


def test_sphere_is_the_same_under_rotation_and_mirroring_scale():
    base = render_analytic(sphere_scene(w=24, h=16))
    moved = sphere_scene(w=24, h=16, params="radius = 0.5\nscale = [-2.0, 2.0, 2.0]\n"
                                            "rotate = [10.0, 20.0, 30.0]")
    assert render_analytic(moved) == pytest.approx(base, abs=1e-12)


def test_back_faces_culled_or_lit_from_the_inside():
    # The near plane at 3.5 cuts away the sphere's front (depth 3): only its back remains.
    culled = render_analytic(sphere_scene(near=3.5))
    assert culled[2, 3, 3] == 0.0
    lit = render_analytic(sphere_scene(near=3.5, cull="false"))
    # Inside, at (0, 0, -1), the flipped normal is +Z, towards the viewer; V = +Z, L = +Z.
    expected = [KA * IA * c + KD * c + KS for c in COLOR]
    assert lit[2, 3, :3] == pytest.approx(expected, abs=1e-12)


def test_plane_seen_from_below():
    text = """
[render]
width = 3
height = 3
cull_backfaces = {cull}
[camera]
position = [0.0, -3.0, 0.0]
look_at = [0.0, 0.0, 0.0]
up = [0.0, 0.0, -1.0]
[materials.m]
diffuse = 1.0
color = [1.0, 1.0, 1.0]
[[lights]]
type = "directional"
direction = [0.0, 1.0, 0.0]
[[objects]]
primitive = "plane"
material = "m"
"""
    assert render_analytic(parse_scene(text.format(cull="true")))[1, 1, 3] == 0.0
    lit = render_analytic(parse_scene(text.format(cull="false")))
    assert lit[1, 1, :3] == pytest.approx([1.0, 1.0, 1.0], abs=1e-12)   # N flipped to -Y


def test_refuses_other_shapes_and_non_uniform_scale():
    with pytest.raises(AnalyticUnsupported) as e:
        render_analytic(sphere_scene(primitive="cube", params="size = 1.0"))
    assert isinstance(e.value, SceneError) and e.value.key_path == "objects[0].primitive"
    with pytest.raises(AnalyticUnsupported) as e:
        render_analytic(sphere_scene(params="scale = [1.0, 2.0, 1.0]"))
    assert e.value.key_path == "objects[0].scale"
    # A stretched plane is still an exact rectangle.
    render_analytic(sphere_scene(primitive="plane", params="scale = [1.0, 2.0, 3.0]"))


def test_fresnel_fog_and_transparency_by_hand():
    # Schlick with ior 1.5 at normal incidence: F = ((1.5 - 1) / 2.5)^2 = 0.04; linear fog
    # from 0 to 10 at the centre point (distance 3): f = 0.7; a plane of opacity 0.25 at
    # z = 2 (depth 2), in front of the sphere, facing the camera.
    scene = sphere_scene(overrides=[
        'materials.m.fresnel="schlick"', "fog.start=0.0", "fog.end=10.0",
        "fog.color=[0.5, 0.5, 0.5]"])
    img = render_analytic(scene)
    f = 0.7
    surface = [KA * IA * c + KD * c + KS * 0.04 for c in COLOR]
    assert img[2, 3, :3] == pytest.approx([f * s + (1 - f) * 0.5 for s in surface], abs=1e-12)
    text = SPHERE.format(w=7, h=5, s=1, cull="true", exposure=0.0, fov=40.0, near=0.1,
                         highlight="phong", light="directional",
                         light_keys="direction = [0, 0, -1]", primitive="icosphere",
                         params="radius = 1.0") + """
[materials.glass]
color = [0.0, 1.0, 0.0]
ambient = 0.0
diffuse = 1.0
opacity = 0.25
[[objects]]
primitive = "plane"
rotate = [90.0, 0.0, 0.0]
translate = [0.0, 0.0, 2.0]
material = "glass"
"""
    img = render_analytic(parse_scene(text))
    behind = [KA * IA * c + KD * c + KS for c in COLOR]
    glass = [0.0, 1.0, 0.0]
    assert img[2, 3, :3] == pytest.approx([0.25 * g + 0.75 * b for g, b in zip(glass, behind)],
                                          abs=1e-12)
    assert img[2, 3, 3] == 1.0
    # In the corner only the glass: over the background, alpha 0.25.
    assert img[0, 0, :3] == pytest.approx([0.25 * g + 0.75 * b
                                           for g, b in zip(glass, (0.1, 0.2, 0.3))], abs=1e-12)
    assert img[0, 0, 3] == pytest.approx(0.25)


def test_exact_shadow_and_area_light_by_hand():
    # A sphere of radius 0.5 hangs 2 above the floor point (0, -1, 0), which pixel (2, 2)
    # of a camera at (0, -1 + 4 sin 30, 4 cos 30) looks at. A directional light straight
    # down is blocked by the sphere; an area light of 4 samples off to the side is not.
    text = """
[render]
width = 5
height = 5
[camera]
position = [0.0, 1.0, 3.4641016151377544]
look_at = [0.0, -1.0, 0.0]
fov = 20.0
[materials.floor]
color = [1.0, 1.0, 1.0]
ambient = 1.0
diffuse = 0.5
[ambient]
intensity = 0.1
[[lights]]
type = "directional"
direction = [0.0, -1.0, 0.0]
shadows = {shadows}
[[lights]]
type = "area"
position = [4.0, 3.0, -1.0]
edge1 = [0.0, 0.0, 2.0]
edge2 = [2.0, 0.0, 0.0]
samples = 4
[[objects]]
primitive = "sphere"
translate = [0.0, 1.0, 0.0]
radius = 0.5
material = "floor"
[[objects]]
primitive = "plane"
size = 20.0
translate = [0.0, -1.0, 0.0]
material = "floor"
"""
    # The area light's cell centres are (4.5|5.5, 3, -0.5|0.5); it emits along
    # edge1 x edge2 = (0, 0, 2) x (2, 0, 0) = (0, 4, 0), +Y, away from the floor: nothing.
    p = (0.0, -1.0, 0.0)
    area = 0.0
    for x in (4.5, 5.5):
        for z in (-0.5, 0.5):
            to = (x - p[0], 3.0 - p[1], z - p[2])
            dist = math.sqrt(dot(to, to))
            L = tuple(c / dist for c in to)
            cos_e = max(-L[1], 0.0)             # emitter normal +Y: the floor is behind it
            area += 0.25 * cos_e * 0.5 * L[1]
    assert area == 0.0
    lit = render_analytic(parse_scene(text.format(shadows="false")))
    shadowed = render_analytic(parse_scene(text.format(shadows="true")))
    assert lit[2, 2, :3] == pytest.approx([0.1 + 0.5] * 3, abs=1e-12)
    assert shadowed[2, 2, :3] == pytest.approx([0.1] * 3, abs=1e-12)
    # Turn the area light over (edge2 x edge1 = -Y): each sample adds
    # Il/4 cos_e k_d (N.L) with cos_e = N.L = L_y.
    down = text.replace("edge1 = [0.0, 0.0, 2.0]\nedge2 = [2.0, 0.0, 0.0]",
                        "edge1 = [2.0, 0.0, 0.0]\nedge2 = [0.0, 0.0, 2.0]")
    img = render_analytic(parse_scene(down.format(shadows="true")))
    area = 0.0
    for x in (4.5, 5.5):
        for z in (-0.5, 0.5):
            to = (x - p[0], 3.0 - p[1], z - p[2])
            dist = math.sqrt(dot(to, to))
            ly = to[1] / dist
            area += 0.25 * ly * 0.5 * ly
    assert img[2, 2, :3] == pytest.approx([0.1 + area] * 3, abs=1e-12)


def test_polygonal_phong_render_converges_to_it():
    errors = []
    for sub in (1, 3, 5):
        scene = sphere_scene(w=64, h=48, light="point", light_keys="position = [3, 3, 4]",
                             params=f"subdivisions = {sub}")
        ref = render_analytic(scene)
        img = pipeline.render(scene).rgba
        inside = (img[..., 3] == 1) & (ref[..., 3] == 1)
        errors.append(np.sqrt(np.mean((img[inside, :3] - ref[inside, :3]) ** 2)))
    assert errors[0] > errors[1] > errors[2]
    assert errors[2] < 2e-3


def test_reference_image_files_round_trip(tmp_path):
    from renderer.output import write_image
    rng = np.random.default_rng(1)
    rgba = rng.uniform(0, 1, (6, 8, 4)).astype(np.float32)
    write_image(tmp_path / "r.exr", rgba)
    back, has_alpha = read_reference_image(tmp_path / "r.exr", 8, 6)
    assert has_alpha and back == pytest.approx(rgba, abs=0)
    write_image(tmp_path / "r.png", rgba, bits=16)
    back, _ = read_reference_image(tmp_path / "r.png")
    # 16-bit sRGB: decoded back to linear within a quantization step.
    assert back[..., :3] == pytest.approx(rgba[..., :3], abs=2e-4)
    assert back[..., 3] == pytest.approx(rgba[..., 3], abs=2e-5)
    with pytest.raises(ShadelineError, match="8x6"):
        read_reference_image(tmp_path / "r.exr", 4, 4)


def test_srgb_decode_inverts_encode():
    from renderer.output import srgb_encode
    x = np.linspace(0, 1, 101)
    assert srgb_decode(srgb_encode(x)) == pytest.approx(x, abs=1e-12)
