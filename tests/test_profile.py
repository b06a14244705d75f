"""Light profiles: the LM-63 parser (real-world-shaped files and broken ones, each error
naming its line), the kernel's table lookup against its twin, a constant profile against
none, the lit footprint on a plane against the table's angles, shadows, the analysis and
the analytic reference."""
import math

import numpy as np
import pytest
from click.testing import CliRunner
from hypothesis import given, settings, strategies as st

from cli.main import cli
from renderer import pipeline
from renderer.effects import analyse, scene_effects, without
from renderer.errors import SceneError
from renderer.pack import pack_lights, pack_materials, pack_profiles, with_profiles
from renderer.profile import Profile, ProfileError, load, parse
from renderer.reference import render_analytic
from renderer.scene import Light, Material
from renderer.scene_file import parse_scene
from renderer.shade import illuminate
from renderer.shadows import NO_MAPS
from tests.reference import naive


@pytest.fixture(autouse=True)
def private_cache(tmp_path, monkeypatch):
    monkeypatch.setenv("SHADELINE_CACHE_DIR", str(tmp_path / "cache"))


def ies_text(vertical, horizontal, candela, multiplier=1.0, header=True, per_line=10):
    """An LM-63-2002 file as luminaire makers write them: the IESNA line, keywords,
    TILT=NONE, the two lines of numbers, then the angles and candela values wrapped
    `per_line` to a line, one block per horizontal angle."""
    def wrapped(values):
        values = [f"{v:g}" for v in values]
        return [" ".join(values[i:i + per_line]) for i in range(0, len(values), per_line)]
    lines = (["IESNA:LM-63-2002", "[TEST] shadeline test file", "[MANUFAC] none",
              "[LUMCAT] T-1", "[LUMINAIRE] a test luminaire", "[_EXTRA] ünïcode, latin-1"]
             if header else [])
    lines += ["TILT=NONE",
              f"1 -1 {multiplier:g} {len(vertical)} {len(horizontal)} 1 2 0.3 0.6 0.1",
              "1.0 1.0 42.5"]
    lines += wrapped(vertical) + wrapped(horizontal)
    for row in candela:
        lines += wrapped(row)
    return "\n".join(lines) + "\n"


def write_ies(path, *args, **kwargs):
    path.write_bytes(ies_text(*args, **kwargs).encode("latin-1"))
    return path


# --- the parser -------------------------------------------------------------------------------

def test_a_real_world_shaped_file():
    # Quadrant symmetric (0-90), 19 vertical angles 0-90 wrapped over lines, a multiplier.
    vertical = [5.0 * i for i in range(19)]
    horizontal = [0.0, 22.5, 45.0, 67.5, 90.0]
    candela = [[round(2000 * math.cos(math.radians(v)) ** (1 + h / 45), 1) for v in vertical]
               for h in horizontal]
    p = parse(ies_text(vertical, horizontal, candela, multiplier=2.5), "lum.ies")
    np.testing.assert_array_equal(p.vertical, vertical)
    np.testing.assert_array_equal(p.horizontal, horizontal)
    # The maximum maps to 1 (the multiplier and the lumens do not matter).
    np.testing.assert_allclose(p.candela, np.array(candela) / 2000.0, rtol=1e-15)
    assert p.candela.max() == 1.0 and not p.constant
    # LM-63-1986: no IESNA line, the keywords (or nothing) straight before TILT.
    again = parse(ies_text(vertical, horizontal, candela, multiplier=2.5, header=False,
                           per_line=7))
    np.testing.assert_array_equal(again.candela, p.candela)


def test_comma_separated_and_one_value_per_line():
    text = ies_text([0.0, 90.0, 180.0], [0.0], [[10.0, 5.0, 0.0]], per_line=1)
    assert parse(text.replace("10\n", "10,\n")).candela.tolist() == [[1.0, 0.5, 0.0]]


GOOD = ies_text([0.0, 45.0, 90.0], [0.0, 90.0], [[100.0, 50.0, 0.0], [100.0, 40.0, 0.0]])


def broken(old, new, count=1):
    assert old in GOOD
    return GOOD.replace(old, new, count)


@pytest.mark.parametrize("text, line, message", [
    ("", 1, "not an IES LM-63 file"),
    ("hello\nworld\n", 1, "not an IES LM-63 file"),
    ("IESNA:LM-63-2002\n[TEST] x\n", 2, "no TILT= line"),
    (broken("TILT=NONE", "TILT=INCLUDE"), 7, "TILT=INCLUDE: lamp tilt data is not supported"),
    (broken("TILT=NONE", "TILT"), 7, "expected TILT=NONE"),
    (broken("1 -1 1 3 2 1 2", "1 -1 1 3 2 2 2"), 8, "photometric type B is not supported"),
    (broken("1 -1 1 3 2 1 2", "1 -1 1 3 2 3 2"), 8, "photometric type A is not supported"),
    (broken("1 -1 1 3 2 1 2", "1 -1 1 3 2 7 2"), 8, "the photometric type: expected 1 (C)"),
    (broken("1 -1 1 3 2", "1 -1 x 3 2"), 8, "the candela multiplier: expected a number, got 'x'"),
    (broken("1 -1 1 3 2", "1 -1 1 3.5 2"), 8, "the number of vertical angles: expected an "
                                             "integer >= 1"),
    (broken("1.0 1.0 42.5", "1.0 1.0 -3"), 9, "the input watts: expected >= 0, got -3"),
    (broken("0 45 90\n", "0 90 45\n"), 10, "the vertical angles (from line 10) are not "
                                          "strictly increasing"),
    (broken("0 45 90\n", "0 45 60\n"), 10, "the vertical angles run 0-60; type C needs one of "
                                          "0-90, 90-180, 0-180"),
    (broken("\n0 90\n", "\n0 120\n"), 11, "the horizontal angles run 0-120"),
    (broken("100 50 0\n", "100 -50 0\n"), 12, "candela value 2 of horizontal angle 0: "
                                              "expected >= 0, got -50"),
    (broken("100 40 0\n", "100 40\n"), 13, "the file ends before candela value 3 of "
                                           "horizontal angle 90"),
    (GOOD + "7\n", 14, "unexpected '7' after the candela table"),
    (broken("100 50 0\n100 40 0", "0 0 0\n0 0 0"), 13, "every candela value is 0"),
    (broken("1 -1 1", "1 -1 nan"), 8, "the candela multiplier: expected > 0, got nan"),
])
def test_broken_files_name_the_line(text, line, message):
    with pytest.raises(ProfileError) as caught:
        parse(text, "bad.ies")
    assert caught.value.line == line and message in str(caught.value), str(caught.value)
    assert str(caught.value).startswith(f"bad.ies: line {line}: ")


def test_a_broken_profile_in_a_scene_is_exit_2_naming_the_key_and_the_line(tmp_path):
    (tmp_path / "bad.ies").write_text(broken("100 50 0\n", "100 -50 0\n"))
    scene = tmp_path / "s.toml"
    scene.write_text('[[lights]]\ntype = "point"\nposition = [0.0, 2.0, 0.0]\n'
                     'profile = "bad.ies"\n[[objects]]\nprimitive = "plane"\n')
    out = tmp_path / "out.png"
    for command in (["validate", str(scene)], ["render", str(scene), "-o", str(out)]):
        r = CliRunner().invoke(cli, command)
        assert r.exit_code == 2, r.output
        assert ("s.toml: lights[0].profile: bad.ies: line 12: candela value 2 of horizontal "
                "angle 0: expected >= 0, got -50") in r.output
        assert "Traceback" not in r.output
    assert not out.exists()


@pytest.mark.parametrize("table, key, message", [
    ('type = "point"\nposition = [0.0, 1.0, 0.0]\nprofile = "missing.ies"\n',
     "lights[0].profile", "file not found: missing.ies"),
    ('type = "directional"\ndirection = [0.0, -1.0, 0.0]\nprofile = "x.ies"\n',
     "lights[0].profile", "only point and spot lights have it"),
    ('type = "point"\nposition = [0.0, 1.0, 0.0]\nprofile_up = [0.0, 0.0, 0.0]\n',
     "lights[0].profile_up", "nonzero direction"),
    ('type = "point"\nposition = [0.0, 1.0, 0.0]\nprofile_front = [0.0, 2.0, 0.0]\n',
     "lights[0].profile_front", "not parallel to profile_up"),
    ('type = "spot"\nposition = [0.0, 1.0, 0.0]\ndirection = [0.0, -1.0, 0.0]\n'
     'profile_fornt = [1.0, 0.0, 0.0]\n', "lights[0].profile_fornt",
     "did you mean 'profile_front'"),
])
def test_bad_profile_keys_are_refused(tmp_path, table, key, message):
    with pytest.raises(SceneError) as caught:
        parse_scene("[[lights]]\n" + table, path=str(tmp_path / "s.toml"))
    assert caught.value.key_path == key and message in str(caught.value), str(caught.value)


# --- the table lookup -------------------------------------------------------------------------

SYMMETRIES = [(0.0,), (0.0, 30.0, 90.0), (0.0, 45.0, 100.0, 180.0), (90.0, 180.0, 270.0),
              (0.0, 90.0, 200.0, 300.0, 360.0)]


@st.composite
def profiles(draw):
    """A normalized table over one of type C's vertical ranges and horizontal symmetries,
    unevenly spaced, a few values equal or 0."""
    lo, hi = draw(st.sampled_from([(0.0, 90.0), (90.0, 180.0), (0.0, 180.0)]))
    # Angles of two decimals, as files give them (ies_text writes 6 digits: two floats that
    # differ further down would be written as one angle twice).
    inner = draw(st.lists(st.floats(lo + 0.5, hi - 0.5).map(lambda a: round(a, 2)),
                          max_size=6, unique=True))
    vertical = np.array(sorted({lo, hi, *inner}))
    if draw(st.booleans()):
        vertical = vertical[:1] if lo == 0.0 and draw(st.booleans()) else vertical
    if len(vertical) == 1:
        vertical = np.array([lo, hi])
    horizontal = np.array(draw(st.sampled_from(SYMMETRIES)))
    values = st.one_of(st.just(0.0), st.just(1.0), st.floats(0.0, 1.0))
    candela = np.array([[draw(values) for _ in vertical] for _ in horizontal])
    if candela.max() == 0:
        candela[0, 0] = 1.0
    if horizontal[-1] == 360.0:
        candela[-1] = candela[0]             # one plane: LM-63 repeats it at 360
    candela /= candela.max()
    return Profile(vertical, horizontal, candela)


unit_vectors = st.tuples(*[st.floats(-1, 1)] * 3).filter(
    lambda v: math.sqrt(sum(x * x for x in v)) > 1e-3).map(
    lambda v: tuple(np.asarray(v) / np.linalg.norm(v)))


def packed_light(profile_path, position=(0.0, 0.0, 0.0), up=(0.0, -1.0, 0.0),
                 front=(0.0, 0.0, 1.0), kind="point"):
    """The light table and texels of one light with a profile, as the kernel gets them."""
    light = Light(type=kind, key_path="lights[0]", position=position, profile=profile_path,
                  profile_up=up, profile_front=front,
                  direction=(0.0, -1.0, 0.0) if kind == "spot" else None)
    table = pack_lights([light])
    texels = pack_profiles([light], table)
    maps, info = with_profiles(texels, *NO_MAPS)
    return table, maps, info


def factor_at(table, maps, info, d):
    """The kernel's light at a point in direction d from the light at the origin, at unit
    distance, facing it, diffuse 1 and white: A S P = its profile factor."""
    d = np.asarray(d, dtype=np.float32)
    materials, _ = pack_materials({"m": Material(color=(1.0, 1.0, 1.0), diffuse=1.0,
                                                 ambient=0.0)})
    n = tuple(-d)
    return illuminate(n, tuple(d), n, materials[0], table, np.zeros(3, np.float32), maps,
                      info)[0]


def frame_angles(d, up, front):
    """Vertical and horizontal angles of d (degrees) in the frame (up, front normal to it,
    side = front x up), float64."""
    up, front = np.asarray(up, float), np.asarray(front, float)
    front = front - np.dot(front, up) * up
    front /= np.linalg.norm(front)
    side = np.cross(front, up)
    d = np.asarray(d, float) / np.linalg.norm(d)
    gamma = math.degrees(math.atan2(float(np.linalg.norm(np.cross(d, up))), float(np.dot(d, up))))
    phi = math.degrees(math.atan2(float(np.dot(d, side)), float(np.dot(d, front)))) % 360.0
    return gamma, phi


@settings(max_examples=150, deadline=None)
@given(profiles(), st.lists(unit_vectors, min_size=1, max_size=8), unit_vectors)
def test_kernel_and_table_match_the_twin(tmp_path_factory, p, directions, up):
    # The kernel (float32 angles) against the plain twin at the float64 angles: within what
    # the float32 angles move the value (the table's steepest slope times their error), and
    # profile.Profile.factor (the reference's lookup) to float64 rounding.
    path = write_ies(tmp_path_factory.mktemp("p") / "p.ies", p.vertical, p.horizontal,
                     p.candela)
    loaded = load(path)
    front = np.cross(up, (1.0, 0.0, 0.0) if abs(up[0]) < 0.9 else (0.0, 1.0, 0.0))
    table, maps, info = packed_light(path, up=up, front=tuple(front))
    slope_v = np.abs(np.diff(loaded.candela, axis=1) / np.diff(loaded.vertical)).max()
    slope_h = (np.abs(np.diff(loaded.candela, axis=0) / np.diff(loaded.horizontal)[:, None]).max()
               if len(loaded.horizontal) > 1 else 0.0)
    for d in directions + [up, tuple(-np.asarray(up))]:
        d32 = np.asarray(d, dtype=np.float32).astype(np.float64)
        gamma, phi = frame_angles(d32, up, front)
        want = naive.profile_factor(loaded.vertical, loaded.horizontal, loaded.candela,
                                    gamma, phi)
        assert abs(float(loaded.factor(np.array([gamma]), np.array([phi]))[0]) - want) <= 1e-12
        # The kernel's float32 angles are off by a few ulps of their sines and cosines:
        # delta in gamma, delta / sin(gamma) in phi (ill-conditioned at the poles); beside a
        # vertical range's end the kernel's gamma may fall on the other side.
        delta = 2e-4
        near_edge = min(abs(gamma - loaded.vertical[0]), abs(gamma - loaded.vertical[-1])) < delta
        sin_gamma = max(math.sin(math.radians(gamma)), 1e-12)
        got = factor_at(table, maps, info, d)
        bound = slope_v * delta + slope_h * delta / sin_gamma + 1e-6
        assert near_edge or abs(got - want) <= bound, (d, got, want, bound)


def test_the_folded_symmetries_equal_the_whole_table(tmp_path):
    # A quadrant-symmetric file and the same light written out over 0-360 agree everywhere.
    vertical = [0.0, 30.0, 60.0, 90.0, 180.0]
    quarter = [0.0, 40.0, 90.0]
    rows = {0.0: [1.0, 0.9, 0.5, 0.1, 0.0], 40.0: [1.0, 0.7, 0.3, 0.05, 0.0],
            90.0: [1.0, 0.4, 0.2, 0.0, 0.0]}
    whole = [0.0, 40.0, 90.0, 140.0, 180.0, 220.0, 270.0, 320.0, 360.0]
    mirrored = {h: rows[min(h % 180, 180 - h % 180)] for h in whole}
    a = load(write_ies(tmp_path / "a.ies", vertical, quarter, [rows[h] for h in quarter]))
    b = load(write_ies(tmp_path / "b.ies", vertical, whole, [mirrored[h] for h in whole]))
    gamma, phi = np.meshgrid(np.linspace(0, 180, 37), np.linspace(0, 359.9, 73))
    np.testing.assert_allclose(a.factor(gamma, phi), b.factor(gamma, phi), atol=1e-15)


def test_a_constant_profile_equals_no_profile(tmp_path):
    path = write_ies(tmp_path / "c.ies", [0.0, 45.0, 90.0, 135.0, 180.0], [0.0, 90.0, 180.0],
                     [[700.0] * 5] * 3)
    assert load(path).constant
    # The kernel's lookup of a constant table is exactly 1 (a + t (b - a) with b = a) in
    # every direction, so the light is exactly the plain one.
    table, maps, info = packed_light(path, up=(0.3, -1.0, 0.2), front=(1.0, 0.0, 0.0))
    plain = pack_lights([Light(type="point", key_path="lights[0]", position=(0.0, 0.0, 0.0))])
    rng = np.random.default_rng(3)
    for d in rng.normal(size=(200, 3)):
        d /= np.linalg.norm(d)
        assert factor_at(table, maps, info, d) == factor_at(plain, *NO_MAPS, d)
    # In a scene it is no effect: the same variant, the same image.
    with_profile = footprint_scene(tmp_path, path.name)
    assert "profile" not in scene_effects(with_profile)
    assert "constant" in analyse(with_profile)["profile"].why
    a = pipeline.render(with_profile, reuse=None)
    b = pipeline.render(without(with_profile, "profile"), reuse=None)
    assert a.stats["variant"] == b.stats["variant"] and np.array_equal(a.rgba, b.rgba)


# --- in a scene ------------------------------------------------------------------------------

FOOTPRINT = """
[render]
width = {width}
height = {width}
[camera]
position = [0.0, {eye}, 0.0]
look_at = [0.0, 0.0, 0.0]
up = [0.0, 0.0, -1.0]
fov = {fov}
[materials.m]
color = [1.0, 1.0, 1.0]
diffuse = 1.0
[[lights]]
type = "{kind}"
position = [0.0, {height}, 0.0]
profile = "{profile}"
{extra}
[[objects]]
primitive = "plane"
size = 40.0
material = "m"
{objects}
"""


def footprint_scene(folder, profile, width=81, eye=6.0, fov=90.0, height=2.0, kind="point",
                    extra="", objects=""):
    text = FOOTPRINT.format(width=width, eye=eye, fov=fov, height=height, kind=kind,
                            profile=profile, extra=extra, objects=objects)
    return parse_scene(text, path=str(folder / "footprint.toml"))


def pixel_points(scene):
    """The plane's point (x, 0, z) under each pixel centre of the camera looking straight
    down (image x = world +X, image down = world +Z), float64."""
    r, cam = scene.render, scene.camera
    half = math.tan(math.radians(cam.fov_y_degrees) / 2) * cam.position[1]
    centres = (np.arange(r.width) + 0.5) / r.width * 2 - 1
    x, z = np.meshgrid(centres * half, centres * half)
    return x, z


def test_the_lit_footprint_on_a_plane_matches_the_table(tmp_path):
    # A luminaire 2 above a plane, its table a cone whose edge differs by plane: full to 20
    # degrees and off at 30 along horizontal angle 0 (profile_front, +Z), full to 40 and off
    # at 50 along 90 (+X, front x up). The plane's diffuse light, divided by the light
    # without the profile, is the table at each pixel's angles; the footprint's edge (the
    # value 1/2) lies at height tan(25) and tan(45) along the two axes.
    vertical = [0.0, 20.0, 30.0, 40.0, 50.0, 90.0]
    horizontal = [0.0, 90.0]
    candela = [[500.0, 500.0, 0.0, 0.0, 0.0, 0.0], [500.0, 500.0, 500.0, 500.0, 0.0, 0.0]]
    write_ies(tmp_path / "cone.ies", vertical, horizontal, candela)
    scene = footprint_scene(tmp_path, "cone.ies")
    assert "profile" in scene_effects(scene)
    lit = pipeline.render(scene, reuse=None).rgba[..., 0].astype(np.float64)
    plain = pipeline.render(without(scene, "profile"), reuse=None).rgba[..., 0]
    ratio = lit / plain
    x, z = pixel_points(scene)
    p = load(tmp_path / "cone.ies")
    d = np.stack([x, np.full_like(x, -2.0), z], -1)
    d /= np.linalg.norm(d, axis=-1, keepdims=True)
    gamma = np.degrees(np.arccos(-d[..., 1]))
    phi = np.degrees(np.arctan2(d[..., 0], d[..., 2])) % 360.0
    want = np.vectorize(lambda g, f: naive.profile_factor(p.vertical, p.horizontal, p.candela,
                                                          g, f))(gamma, phi)
    assert np.abs(ratio - want).max() < 1e-3
    # The edge along each axis, from the image alone.
    centre = scene.render.width // 2
    pixel = 2 * 6.0 / scene.render.width

    def edge(profile_line):
        k = np.flatnonzero(profile_line < 0.5)[0]
        return (k - 1 + (profile_line[k - 1] - 0.5) / (profile_line[k - 1] - profile_line[k])
                ) * pixel

    along_front = edge(ratio[centre:, centre])       # image down: +Z
    along_side = edge(ratio[centre, centre:])        # image right: +X
    # Linear in the angle between the table's angles, so the half value is at 25 / 45
    # degrees; the pixel grid resolves it to the chord error of a linear fit in x.
    assert abs(along_front - 2.0 * math.tan(math.radians(25.0))) < 0.3 * pixel
    assert abs(along_side - 2.0 * math.tan(math.radians(45.0))) < 0.3 * pixel
    # Turning profile_front to +X turns the footprint by 90 degrees.
    turned = footprint_scene(tmp_path, "cone.ies", extra="profile_front = [1.0, 0.0, 0.0]")
    rotated = pipeline.render(turned, reuse=None).rgba[..., 0] / plain
    assert abs(edge(rotated[centre, centre:]) - along_front) < 0.3 * pixel
    assert abs(edge(rotated[centre:, centre]) - along_side) < 0.3 * pixel


def test_a_profile_in_bands_weights_every_band_by_the_table(tmp_path):
    # The spectral variant multiplies A S by the table as the RGB one does: with a coloured
    # plane in 16 wavelengths (both effects on), each channel's light divided by the light
    # without the profile is the table at the pixel's angles.
    write_ies(tmp_path / "cone.ies", [0.0, 20.0, 30.0, 90.0], [0.0, 90.0],
              [[500.0, 500.0, 0.0, 0.0], [500.0, 250.0, 100.0, 0.0]])
    text = FOOTPRINT.format(width=41, eye=6.0, fov=90.0, height=2.0, kind="point",
                            profile="cone.ies", extra="", objects="")
    text = text.replace("[render]\n", "[render]\nwavelengths = 16\n")
    scene = parse_scene(text.replace("color = [1.0, 1.0, 1.0]", "color = [0.9, 0.5, 0.2]"),
                        path=str(tmp_path / "footprint.toml"))
    assert {"profile", "spectral"} <= set(scene_effects(scene))
    result = pipeline.render(scene, reuse=None)
    assert result.stats["wavelengths"] == 16
    lit = result.rgba[..., :3].astype(np.float64)
    plain = pipeline.render(without(scene, "profile"), reuse=None).rgba[..., :3]
    assert plain.min() > 0.01
    x, z = pixel_points(scene)
    d = np.stack([x, np.full_like(x, -2.0), z], -1)
    d /= np.linalg.norm(d, axis=-1, keepdims=True)
    gamma = np.degrees(np.arccos(-d[..., 1]))
    phi = np.degrees(np.arctan2(d[..., 0], d[..., 2])) % 360.0
    p = load(tmp_path / "cone.ies")
    want = np.vectorize(lambda g, f: naive.profile_factor(p.vertical, p.horizontal, p.candela,
                                                          g, f))(gamma, phi)
    assert np.abs(lit / plain - want[..., None]).max() < 1e-3


def test_a_profiled_light_still_casts_shadows(tmp_path):
    # A box between the light and the plane darkens the plane where the table lights it.
    write_ies(tmp_path / "wide.ies", [0.0, 60.0, 90.0], [0.0], [[100.0, 100.0, 0.0]])
    box = ('[[objects]]\nprimitive = "cube"\nsize = 0.4\ntranslate = [0.0, 1.0, 0.0]\n'
           'material = "m"\n')
    scene = footprint_scene(tmp_path, "wide.ies", extra="shadows = true", objects=box)
    assert {"profile", "shadows"} <= set(scene_effects(scene))
    image = pipeline.render(scene, reuse=None).rgba[..., 0]
    free = pipeline.render(without(scene, "shadows"), reuse=None).rgba[..., 0]
    centre = scene.render.width // 2
    x, z = pixel_points(scene)
    # The box's shadow on the plane is its top face seen from the light, |x|, |z| < 0.5;
    # the camera sees the box itself over |x|, |z| < 0.25: between the two, nothing; away
    # from the shadow, the same light as without shadows.
    ring = np.maximum(np.abs(x), np.abs(z))
    under = (ring > 0.3) & (ring < 0.45)
    assert image[under].max() == 0.0 and free[under].min() > 0.5
    away = (ring > 0.6) & (np.hypot(x, z) < 3.0)
    np.testing.assert_allclose(image[away], free[away], rtol=1e-6)
    assert image[centre, centre] > 0.5                # the lit top of the box


def test_spot_and_profile_multiply_and_phong_meets_the_reference(tmp_path):
    # A spot light with a profile over a plane: the renderer's image against the analytic
    # reference (the table at the exact angles, times the spot factor) to float32 rounding
    # of the angles.
    write_ies(tmp_path / "p.ies", [0.0, 10.0, 35.0, 90.0], [0.0, 45.0, 90.0],
              [[1.0, 0.8, 0.3, 0.0], [1.0, 0.6, 0.1, 0.0], [1.0, 0.5, 0.2, 0.0]])
    scene = footprint_scene(tmp_path, "p.ies", kind="spot", width=64,
                            extra='direction = [0.2, -1.0, 0.1]\ncutoff = 50.0\n'
                                  'exponent = 2.0\nprofile_front = [1.0, 0.0, 1.0]')
    assert {"profile", "spot"} <= set(scene_effects(scene))
    got = pipeline.render(scene, reuse=None).rgba.astype(np.float64)
    want = render_analytic(scene)
    assert np.abs(got - want).max() < 2e-3
    plain = render_analytic(without(scene, "profile"))
    assert np.abs(plain - want).max() > 0.1          # the profile does show


def test_explain_and_cost_name_the_profile(tmp_path):
    write_ies(tmp_path / "p.ies", [0.0, 45.0, 90.0], [0.0], [[1.0, 0.5, 0.0]])
    scene = footprint_scene(tmp_path, "p.ies", width=16)
    (tmp_path / "s.toml").write_text(FOOTPRINT.format(width=16, eye=6.0, fov=90.0, height=2.0,
                                                      kind="point", profile="p.ies", extra="",
                                                      objects=""))
    r = CliRunner().invoke(cli, ["explain", str(tmp_path / "s.toml")])
    assert r.exit_code == 0, r.output
    assert "P · Il_c" in r.stdout and "profile p.ies (up [0, -1, 0], front [0, 0, 1])" in r.stdout
    assert analyse(scene)["profile"].sources == ("lights[0]",)


NO_OP_SCENE = """
[render]
width = 48
height = 40
shading = "{shading}"
[camera]
position = [0.0, 1.0, 4.0]
look_at = [0.0, 0.0, 0.0]
[materials.m]
color = [0.8, 0.5, 0.2]
diffuse = 0.7
specular = 0.6
shininess = 90.0
{highlight}
[[lights]]
type = "point"
position = [1.0, 3.0, 2.0]
{profile}
[[objects]]
primitive = "icosphere"
subdivisions = 3
material = "m"
{tangent}
"""


@pytest.mark.parametrize("shading", ["gouraud", "phong"])
def test_both_no_ops_at_once_get_the_plain_scenes_variant_and_bytes(tmp_path, shading):
    # Issue 13's target, "each effect absent costs nothing (the same variant)": a highlight =
    # "anisotropic" of equal exponents (Blinn's) and a constant profile, together, against
    # the plain scene written without them (blinn, no profile, no tangent).
    write_ies(tmp_path / "c.ies", [0.0, 90.0, 180.0], [0.0], [[900.0] * 3])
    noop = parse_scene(NO_OP_SCENE.format(
        shading=shading, highlight='highlight = "anisotropic"\nshininess_u = 90.0\n'
                                   'shininess_v = 90.0',
        profile='profile = "c.ies"\nprofile_up = [0.3, -1.0, 0.2]', tangent='tangent = "radial"'),
        path=str(tmp_path / "noop.toml"))
    plain = parse_scene(NO_OP_SCENE.format(shading=shading, highlight='highlight = "blinn"',
                                           profile="", tangent=""),
                        path=str(tmp_path / "plain.toml"))
    assert scene_effects(noop) == scene_effects(plain) == ["diffuse", "specular"]
    assert not pipeline.needs_tangents(noop, noop.objects[0])
    a = pipeline.render(noop, reuse=None)
    b = pipeline.render(plain, reuse=None)
    assert a.stats["variant"] == b.stats["variant"]
    assert a.stats["effects"] == b.stats["effects"]
    assert np.array_equal(a.rgba, b.rgba)
