"""Spectral rendering (SCENE_FORMAT.md, "Spectral rendering"): closed forms and exact
equivalences of spectral.py's colorimetry, the spectral kernel against its twin
(naive.illuminate_bands: the formula once per band, then integrated), and renders."""
import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from renderer import pipeline, spectral
from renderer.pack import pack_lights, pack_materials, pack_spectra
from renderer.scene import Ambient, Light, Material, RenderSettings, Scene
from renderer.scene_file import parse_scene
from renderer.shade import fresnel, illuminate_tangent_with
from renderer.shadows import NO_MAPS
from tests.reference import naive

F32 = np.float32
#: one variant for every spectral render here (k_d, k_s or k_a 0 where a test needs a term
#: alone), and its RGB counterpart
SPECTRAL = ["ambient", "diffuse", "emission", "fresnel", "spectral", "specular"]
RGB = ["ambient", "diffuse", "emission", "fresnel", "specular"]


# --- the colorimetry -------------------------------------------------------------------------

@pytest.mark.parametrize("n", [4, 7, 16, 64, 256])
def test_a_flat_spectrum_integrates_to_d65s_white(n):
    c = spectral.colorimetry(n)
    # Band by band the 1 nm integral of D65 x CMF: their sum is the whole integral.
    assert np.allclose(c["to_xyz"] @ np.ones(n), spectral.d65_white_xyz(), rtol=1e-12)
    assert np.allclose(c["to_rgb"] @ np.ones(n), 1.0, rtol=1e-12)


def test_d65s_white_is_the_published_one():
    # CIE 15:2004: D65 (2 degrees) x = 0.31272, y = 0.32903, from the same tables.
    xyz = spectral.d65_white_xyz()
    assert xyz[1] == 1.0
    assert np.allclose(xyz[:2] / xyz.sum(), (0.31272, 0.32903), atol=2e-5)


@settings(max_examples=200, deadline=None)
@given(st.lists(st.floats(0.0, 20.0), min_size=3, max_size=3),
       st.sampled_from([4, 5, 8, 16, 31, 64, 256]))
def test_every_colours_spectrum_integrates_back_to_that_colour(rgb, n):
    assert np.allclose(spectral.colorimetry(n)["to_rgb"] @ spectral.spectrum(rgb, n), rgb,
                       rtol=1e-10, atol=1e-12)


@pytest.mark.parametrize("n", [4, 16, 256])
def test_grey_is_flat(n):
    # The basis sums to 1 in every band: grey g is the flat spectrum g.
    assert np.allclose(spectral.spectrum([0.3, 0.3, 0.3], n), 0.3, rtol=1e-6)


def test_the_upsamplings_own_round_trip_and_its_correction_shrink_with_bands():
    # Mallett 2019 through the 1 nm integration: about 1e-3 off the primaries; sampled at
    # band centres, the correction it needs falls as bands are added.
    assert spectral.round_trip_error() < 2e-3
    sizes = [spectral.correction_size(n) for n in (4, 16, 64, 256)]
    assert sizes == sorted(sizes, reverse=True) and sizes[-1] < 2e-3


# CIE 15:2004: Illuminant A, the Planckian radiator at 2856 K; the others, the Planckian
# locus as published to four decimals (Wyszecki and Stiles, Color Science, 2nd ed., 1982).
PLANCKIAN = {1000: (0.6528, 0.3444), 1500: (0.5857, 0.3931), 2000: (0.5267, 0.4133),
             2500: (0.4770, 0.4137), 2856: (0.44757, 0.40745), 3000: (0.4369, 0.4041),
             4000: (0.3805, 0.3768), 5000: (0.3451, 0.3516), 6000: (0.3221, 0.3318),
             10000: (0.2807, 0.2884)}


@pytest.mark.parametrize("temperature", sorted(PLANCKIAN))
@pytest.mark.parametrize("n, bound", [(3, 1e-3), (16, 2e-3), (64, 1e-3), (256, 1e-3)])
def test_blackbody_chromaticities_are_the_published_ones(temperature, n, bound):
    # n = 3: the 1 nm integral a light's RGB comes from; 16 bands, taken as constant over
    # each 22 nm, are within 2e-3 (1000 K, whose spectrum is steepest, is the worst).
    if n == 3:
        xyz = spectral.blackbody_xyz(temperature)             # the 1 nm integral (RGB)
    else:
        xyz = spectral.colorimetry(n)["to_xyz"] @ spectral.blackbody_bands(temperature, n)
    assert xyz[1] == pytest.approx(1.0, rel=1e-12)            # luminance 1
    assert np.allclose(xyz[:2] / xyz.sum(), PLANCKIAN[temperature], atol=bound)


def test_the_rgb_of_a_blackbody_has_luminance_one():
    rgb = np.array(spectral.blackbody_rgb(3000))
    y = (spectral._tables()[5] @ np.eye(3))[1]                 # sRGB -> Y: the matrix's inverse
    luminance = np.linalg.inv(spectral.rgb_from_xyz())[1] @ rgb
    assert luminance == pytest.approx(1.0, rel=1e-12) and y.shape == (3,)
    assert rgb[0] > rgb[1] > rgb[2] > 0                        # warm


def test_dominant_wavelengths_of_the_primaries():
    # sRGB's red, green and blue against D65: about 611, 549 and 464 nm (colour-science).
    r, g, b = spectral.dominant_wavelengths()
    assert (609 <= r <= 613) and (547 <= g <= 551) and (462 <= b <= 466)
    assert np.allclose(spectral.band_wavelengths(3), (r, g, b))


def test_a_table_is_linear_in_wavelength_and_constant_beyond_it():
    rows = ((400.0, 1.5, 0.0), (500.0, 1.3, 1.0))
    n, k = spectral.ior_at(rows, [300.0, 400.0, 425.0, 500.0, 800.0])
    assert np.allclose(n, [1.5, 1.5, 1.45, 1.3, 1.3]) and np.allclose(k, [0, 0, 0.25, 1, 1])


@pytest.mark.parametrize("name", ["gold", "silver", "copper", "aluminium", "chromium",
                                  "glass-bk7"])
def test_every_named_table_covers_the_bands_and_cites_its_source(name):
    rows = spectral.named_table(name)
    assert rows[0, 0] <= 380 and rows[-1, 0] >= 730 and np.all(np.diff(rows[:, 0]) > 0)
    assert np.all(rows[:, 1] > 0) and np.all(rows[:, 2] >= 0)
    head = (spectral.DATA / f"{name}.csv").read_text().split("\n", 3)
    assert head[1].startswith("# source: ")


def test_bk7_is_schotts_at_the_d_line():
    # N-BK7's catalogue n_d = 1.5168 at 587.56 nm.
    assert spectral.ior_at("glass-bk7", [587.56])[0][0] == pytest.approx(1.5168, abs=1e-4)


# --- the kernel: Fresnel per band, against complex arithmetic ------------------------------

@pytest.mark.parametrize("degrees", [0.0, 45.0, 89.0])
@pytest.mark.parametrize("n_bands", [3, 16])
def test_per_band_conductor_fresnel_is_the_complex_one(degrees, n_bands):
    cos_i = math.cos(math.radians(degrees))
    n, k = spectral.ior_at("gold", spectral.band_wavelengths(n_bands))
    for nb, kb in zip(n, k):
        got = fresnel(3, F32(cos_i), F32(nb), F32(kb))
        want = naive.fresnel("conductor", float(F32(cos_i)), float(F32(nb)), float(F32(kb)))
        assert got == pytest.approx(want, rel=2e-5)


# --- the kernel against its twin ------------------------------------------------------------

def _scene(material, lights, n_bands, ambient=(0.0, (1.0, 1.0, 1.0))):
    return Scene(path="<test>", render=RenderSettings(wavelengths=n_bands),
                 ambient=Ambient(color=ambient[1], intensity=ambient[0]),
                 materials={"m": material}, lights=tuple(lights))


def _shade_bands(n, p, v, material, lights, n_bands, ambient, t=(0.0, 0.0, 0.0)):
    """The spectral kernel (the template: every flag on) at one point, with the tables
    pack.py makes for `n_bands` bands; `t` the tangent of an anisotropic highlight."""
    scene = _scene(material, lights, n_bands, ambient)
    mats, names = pack_materials(scene.materials)
    rows = pack_lights(scene.lights)
    spectra = pack_spectra(scene, n_bands, mats, names, rows, full=True)
    ia = np.array([ambient[0] * c for c in ambient[1]], F32)
    return np.array(illuminate_tangent_with(
        tuple(F32(x) for x in n), tuple(F32(x) for x in t), tuple(F32(x) for x in p),
        tuple(F32(x) for x in v), mats[0], rows, ia, *NO_MAPS, spectra)), spectra


def _twin_bands(n, p, v, material, lights, n_bands, ambient, t=None):
    """The tables of naive.illuminate_bands: spectral.py's band values, float32 as packed;
    `t` the tangent of an anisotropic highlight."""
    def f32(x):
        return np.asarray(x, F32).astype(np.float64)
    if n_bands == 3:
        to_rgb = np.eye(3)

        def shape(rgb):
            return np.asarray(rgb, np.float64)
    else:
        to_rgb = spectral.colorimetry(n_bands)["to_rgb"]

        def shape(rgb):
            return spectral.spectrum(rgb, n_bands)
    radiance = []
    for light in lights:
        if light.temperature is None:
            radiance.append(f32(light.intensity * shape(light.color)))
        elif n_bands == 3:
            radiance.append(f32(light.intensity * np.array(spectral.blackbody_rgb(
                light.temperature))))
        else:
            radiance.append(f32(light.intensity * spectral.blackbody_bands(light.temperature,
                                                                            n_bands)))
    nk = (spectral.ior_at(material.ior, spectral.band_wavelengths(n_bands))
          if material.tabulated else (None, None))
    bands = dict(to_rgb=f32(to_rgb), color=f32(shape(material.color)),
                 specular_color=f32(shape(material.specular_color)),
                 emission=shape(material.emission),
                 ambient=f32(ambient[0] * shape(ambient[1])), radiance=radiance,
                 n=None if nk[0] is None else f32(nk[0]), k=None if nk[1] is None else f32(nk[1]))
    twin_material = material if material.tabulated else material
    return np.array(naive.illuminate_bands(n, p, v, twin_material, lights, bands, t))


colour = st.lists(st.floats(0.0, 1.0), min_size=3, max_size=3).map(tuple)


@st.composite
def spectral_cases(draw):
    n_bands = draw(st.sampled_from([3, 4, 8, 16, 33]))
    tabulated = draw(st.booleans())
    fresnel_model = draw(st.sampled_from(["none", "schlick", "dielectric", "conductor"]))
    ior = (draw(st.sampled_from(["gold", "copper", "glass-bk7", ((400.0, 1.2, 2.0),
                                                                   (700.0, 0.3, 4.0))]))
           if tabulated else draw(st.floats(1.1, 3.0)))
    material = Material(color=draw(colour), ambient=draw(st.floats(0, 1)),
                        diffuse=draw(st.floats(0, 1)), specular=draw(st.floats(0, 1)),
                        specular_color=draw(colour), shininess=draw(st.floats(0, 100)),
                        highlight=draw(st.sampled_from(["phong", "blinn"])),
                        fresnel=fresnel_model, ior=ior,
                        k=0.0 if tabulated else draw(st.floats(0, 4)),
                        emission=draw(colour))
    # Lights well above the surface (no knife edge at N.L = 0).
    lights = []
    for i in range(draw(st.integers(1, 3))):
        theta = math.radians(draw(st.floats(0, 75)))
        phi = math.radians(draw(st.floats(0, 360)))
        d = (-math.sin(theta) * math.cos(phi), -math.cos(theta), -math.sin(theta) * math.sin(phi))
        warm = draw(st.booleans())
        lights.append(Light(type="directional", key_path=f"lights[{i}]", direction=d,
                            intensity=draw(st.floats(0.1, 2.0)),
                            color=(1.0, 1.0, 1.0) if warm else draw(colour),
                            temperature=draw(st.floats(1000, 40000)) if warm else None))
    view = math.radians(draw(st.floats(0, 80)))
    v = (math.sin(view), math.cos(view), 0.0)
    ambient = (draw(st.floats(0, 0.5)), draw(colour))
    return (0.0, 1.0, 0.0), (0.0, 0.0, 0.0), v, material, lights, n_bands, ambient


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(spectral_cases())
def test_spectral_kernel_matches_its_twin(case):
    got, _ = _shade_bands(*case)
    want = _twin_bands(*case)
    # float32 arithmetic over up to 33 bands and three lights: a relative bound on the sum
    # of the terms' sizes (the twin is float64).
    scale = 1.0 + np.abs(want).max()
    assert np.all(np.abs(got - want) <= 2e-5 * scale), (got, want)


@pytest.mark.parametrize("n_bands", [4, 16])
@pytest.mark.parametrize("ior, fresnel", [(1.5, "none"), ("gold", "conductor")])
def test_no_light_from_behind_the_surface_in_bands(n_bands, ior, fresnel):
    # [N.L > 0] gates the diffuse term and the highlight in every band: with n = 0 the
    # highlight is k_s wherever the light is in front (0^0 = 1), and exactly 0 from behind.
    m = Material(color=(0.3, 0.5, 0.7), ambient=0.0, diffuse=0.8, specular=0.6,
                 specular_color=(0.9, 0.6, 0.2), shininess=0.0, fresnel=fresnel, ior=ior)
    behind = Light(type="directional", key_path="lights[0]", color=(1.0, 0.5, 0.2),
                   direction=tuple(np.array([0.3, 0.9, 0.1]) / np.linalg.norm([0.3, 0.9, 0.1])))
    v = (math.sin(0.4), math.cos(0.4), 0.0)
    got, _ = _shade_bands((0.0, 1.0, 0.0), (0.0, 0.0, 0.0), v, m, [behind], n_bands,
                          (0.0, (0.0, 0.0, 0.0)))
    assert np.all(got == 0.0), got
    front = dataclasses.replace(behind, direction=tuple(-x for x in behind.direction))
    lit, _ = _shade_bands((0.0, 1.0, 0.0), (0.0, 0.0, 0.0), v, m, [front], n_bands,
                          (0.0, (0.0, 0.0, 0.0)))
    assert np.all(lit > 0.0), lit


def test_rgb_with_a_tabulated_ior_is_per_channel_fresnel_at_the_dominant_wavelengths():
    # Three wavelengths: gold's n, k read at the primaries' dominant wavelengths, F per
    # channel; white light head-on, k_s = 1, n = 0: the colour is F itself.
    gold = Material(color=(0, 0, 0), diffuse=0.0, specular=1.0, shininess=0.0,
                    fresnel="conductor", ior="gold")
    light = Light(type="directional", key_path="l", direction=(0.0, -1.0, 0.0))
    got, _ = _shade_bands((0, 1, 0), (0, 0, 0), (0, 1, 0), gold, [light], 3, (0.0, (1, 1, 1)))
    n, k = spectral.ior_at("gold", spectral.dominant_wavelengths())
    want = [naive.fresnel("conductor", 1.0, float(F32(a)), float(F32(b))) for a, b in zip(n, k)]
    assert np.allclose(got, want, rtol=1e-5)
    assert got[0] > got[1] > got[2]                            # gold: red, green, little blue


# --- renders ----------------------------------------------------------------------------------

PLANE = """
[render]
width = 8
height = 6
wavelengths = {n}
[camera]
position = [0.0, 3.0, 0.001]
look_at = [0.0, 0.0, 0.0]
fov = 10.0
{ambient}
[materials.m]
{material}
[[lights]]
type = "directional"
direction = {direction}
{light}
[[objects]]
primitive = "plane"
size = 4.0
material = "m"
"""


def plane(n, material, light="", direction="[0.0, -1.0, 0.0]", ambient=""):
    return parse_scene(PLANE.format(n=n, material=material, light=light, direction=direction,
                                    ambient=ambient))


def centre(scene, effects=SPECTRAL):
    result = pipeline.render(scene, effects=effects, reuse=None)
    return result.rgba[3, 4, :3].astype(np.float64), result


@pytest.mark.parametrize("degrees", [0.0, 45.0, 89.0])
def test_gold_renders_per_band_fresnel_integrated(degrees):
    # A gold plane, k_s = 1, n = 0 (a constant highlight where N.L > 0), white light at
    # `degrees` from the normal: every pixel is to_rgb F(theta) per band (white light and
    # white specular colour are flat spectra: 1 in every band).
    t = math.radians(degrees)
    scene = plane(16, 'color = [0.0, 0.0, 0.0]\ndiffuse = 0.0\nspecular = 1.0\nshininess = 0.0\n'
                      'fresnel = "conductor"\nior = "gold"',
                  direction=f"[{math.sin(t)!r}, {-math.cos(t)!r}, 0.0]")
    got, result = centre(scene)
    assert result.stats["wavelengths"] == 16 and "spectral" in result.stats["effects"]
    cos_i = float(F32(math.cos(t)))
    n, k = spectral.ior_at("gold", spectral.band_centres(16))
    f = np.array([naive.fresnel("conductor", cos_i, float(F32(a)), float(F32(b)))
                  for a, b in zip(n, k)])
    want = spectral.colorimetry(16)["to_rgb"] @ f
    assert np.allclose(got, want, rtol=1e-4), (got, want)
    if degrees == 0.0:
        assert got[0] > got[1] > got[2]                         # gold
    if degrees == 89.0:
        assert got.min() > 0.85 * got.max()                     # pale at grazing


def test_a_single_band_product_is_the_product_of_the_bands():
    # A diffuse plane of colour c under a light of colour l, head-on, with ambient light of
    # colour a: to_rgb (k_d l c + k_a I_a a c) per band, the products taken band by band.
    n = 8
    c, l, a = (0.9, 0.2, 0.1), (0.2, 0.4, 1.0), (0.1, 1.0, 0.3)
    scene = plane(n, f"color = {list(c)}\ndiffuse = 0.7\nambient = 0.5",
                  light=f"color = {list(l)}\nintensity = 1.5",
                  ambient=f"[ambient]\nintensity = 0.2\ncolor = {list(a)}")
    got, _ = centre(scene)
    s = spectral.spectrum
    bands = 0.7 * 1.5 * s(l, n) * s(c, n) + 0.5 * 0.2 * s(a, n) * s(c, n)
    want = spectral.colorimetry(n)["to_rgb"] @ bands
    assert np.allclose(got, want, rtol=2e-6, atol=1e-7), (got, want)
    # ... which is not the product of the RGB colours (that is what bands change).
    rgb = 0.7 * 1.5 * np.array(l) * c + 0.5 * 0.2 * np.array(a) * c
    assert np.abs(got - rgb).max() > 1e-3


GREY = """
[render]
width = 24
height = 16
wavelengths = 16
background = [0.2, 0.2, 0.2]
[camera]
position = [0.0, 1.0, 4.0]
[ambient]
intensity = 0.2
[materials.m]
color = [0.6, 0.6, 0.6]
specular = 0.5
shininess = 20.0
fresnel = "dielectric"
emission = [0.05, 0.05, 0.05]
[[lights]]
type = "point"
position = [2.0, 3.0, 3.0]
intensity = 1.5
[[objects]]
primitive = "icosphere"
subdivisions = 2
material = "m"
"""


def test_a_grey_scene_renders_as_with_rgb():
    scene = parse_scene(GREY)
    # The analysis: with every colour grey, the bands are not an effect.
    rgb = pipeline.render(scene, reuse=None)
    assert "spectral" not in rgb.stats["effects"] and rgb.stats["wavelengths"] == 3
    # Forced through the spectral variant: the same image to float32 rounding (a flat
    # spectrum integrates to exactly its grey; the basis sums to 1 within 3e-7).
    forced = pipeline.render(scene, effects=SPECTRAL, reuse=None)
    assert forced.stats["wavelengths"] == 16
    plain = pipeline.render(scene, effects=RGB, reuse=None)
    assert np.array_equal(plain.rgba, rgb.rgba)
    assert np.allclose(forced.rgba, plain.rgba, rtol=2e-6, atol=2e-7)


def test_emission_fog_and_background_alone_are_not_spectral():
    # Added or blended, never multiplied: coloured, they leave the bands nothing to change.
    scene = parse_scene(GREY.replace("background = [0.2, 0.2, 0.2]",
                                     "background = [0.1, 0.3, 0.8]")
                        .replace("emission = [0.05, 0.05, 0.05]", "emission = [0.2, 0.05, 0.0]")
                        + '[fog]\nmode = "exp"\ndensity = 0.2\ncolor = [0.9, 0.6, 0.1]\n')
    rgb = pipeline.render(scene, reuse=None)
    assert "spectral" not in rgb.stats["effects"] and "fog" in rgb.stats["effects"]
    forced = pipeline.render(scene, effects=rgb.stats["effects"] + ["spectral"], reuse=None)
    assert forced.stats["wavelengths"] == 16
    assert np.allclose(forced.rgba, rgb.rgba, rtol=2e-6, atol=2e-7)
    # A coloured ambient light is counted: it multiplies every material's colour.
    ambient = parse_scene(GREY.replace("[ambient]\nintensity = 0.2",
                                       "[ambient]\nintensity = 0.2\ncolor = [1.0, 0.5, 0.2]"))
    from renderer.effects import analyse
    assert analyse(ambient)["spectral"].sources == ("render.wavelengths", "ambient")


def test_the_spectral_variant_with_three_bands_is_the_rgb_one():
    # With 3 "bands" that are the RGB channels (to_rgb the identity), the spectral code
    # computes what the RGB code does: one more check of its bookkeeping.
    scene = parse_scene(GREY.replace("[0.6, 0.6, 0.6]", "[0.9, 0.3, 0.1]")
                        .replace("wavelengths = 16", "wavelengths = 3"))
    forced = pipeline.render(scene, effects=SPECTRAL, reuse=None)
    plain = pipeline.render(scene, effects=RGB, reuse=None)
    assert forced.stats["wavelengths"] == 3
    assert np.allclose(forced.rgba, plain.rgba, rtol=2e-6, atol=2e-7)


SCENES = sorted((Path(__file__).resolve().parents[1] / "scenes").glob("*.toml"))


@pytest.mark.parametrize("path", SCENES, ids=lambda p: p.name)
def test_an_rgb_scene_keeps_the_rgb_variant_and_tables(path):
    # With 3 wavelengths the feature adds nothing to what an RGB scene is rendered with: no
    # spectral effect (its variant is compiled with SPECTRAL = False and otherwise the same
    # flags), no band offsets in its material and light rows, and a spectra table of the
    # header alone (3 bands, the identity, the ambient light). (That such a render never
    # imports colour-science is test_startup's.)
    from renderer import variants
    from renderer.effects import scene_effects
    from renderer.pack import L_SPECTRUM, M_BAND_IOR, M_IOR, M_K, M_SPECTRUM, sp_ambient
    from renderer.scene_file import load_scene
    scene = load_scene(path)
    if scene.render.wavelengths > 3:
        assert "spectral" in scene_effects(scene)
        return
    effects = scene_effects(scene)
    assert "spectral" not in effects
    flags = variants.variant_source(effects)
    assert "SPECTRAL = False\n" in flags
    for name in variants.template_flags():
        assert f"{name.upper()} = {name in effects}\n" in flags
    materials, names = pack_materials(scene.materials)
    lights = pack_lights(scene.lights)
    before = materials.copy(), lights.copy()
    spectra = pack_spectra(scene, 3, materials, names, lights)
    assert np.array_equal(materials, before[0]) and np.array_equal(lights, before[1])
    assert (materials[:, M_SPECTRUM] == -1).all() and (materials[:, M_BAND_IOR] == -1).all()
    assert (lights[:, L_SPECTRUM] == -1).all()
    for row, name in enumerate(names):
        m = scene.materials[name]
        assert not m.tabulated
        assert (materials[row, M_IOR], materials[row, M_K]) == (F32(m.ior), F32(m.k))
    ambient = [scene.ambient.intensity * c for c in scene.ambient.color]
    assert spectra.size == sp_ambient(3) + 3
    assert np.array_equal(spectra, np.concatenate([[3.0], np.eye(3).ravel(), ambient])
                          .astype(F32))


def test_emission_and_background_keep_their_colour_at_any_band_count():
    scene = plane(8, "color = [0.0, 0.0, 0.0]\ndiffuse = 0.0\nemission = [0.9, 0.2, 0.05]")
    got, _ = centre(scene)
    assert np.allclose(got, (0.9, 0.2, 0.05), rtol=1e-6)


CONVERGENCE = """
[render]
width = 40
height = 30
wavelengths = {n}
[camera]
position = [0.0, 0.6, 4.0]
look_at = [0.0, 0.0, 0.0]
[ambient]
intensity = 0.05
[materials.gold]
color = [0.0, 0.0, 0.0]
diffuse = 0.0
specular = 1.0
shininess = 10.0
fresnel = "conductor"
ior = "gold"
[materials.red]
color = [0.9, 0.05, 0.05]
[materials.cyan]
color = [0.05, 0.8, 0.9]
[[lights]]
type = "point"
position = [2.0, 3.0, 4.0]
temperature = 2700
[[lights]]
type = "directional"
direction = [0.5, -1.0, -0.5]
color = [0.2, 0.4, 1.0]
[[objects]]
primitive = "icosphere"
subdivisions = 2
material = "gold"
translate = [0.0, 0.0, 0.0]
[[objects]]
primitive = "icosphere"
subdivisions = 2
material = "red"
scale = 0.5
translate = [-1.5, -0.5, 0.0]
[[objects]]
primitive = "plane"
size = 6.0
translate = [0.0, -1.0, 0.0]
material = "cyan"
"""


def test_increasing_bands_converge():
    from renderer.metrics import delta_e2000
    images = {n: pipeline.render(parse_scene(CONVERGENCE.format(n=n)), effects=SPECTRAL,
                                 reuse=None).rgba
              for n in (4, 8, 16, 64, 256)}
    errors = [delta_e2000(images[n], images[256])["mean"] for n in (4, 8, 16, 64)]
    assert errors == sorted(errors, reverse=True), errors
    assert errors[-1] < 0.5 < errors[0], errors
