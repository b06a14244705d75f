"""Properties of particular scenes against the independent renderer
(tests/reference/reference_renderer.py), and a check that the comparison of
test_reference_renderer.py detects small changes to the reference's scene.
"""

import numpy as np
import pytest

from renderer import pipeline
from renderer.scene_file import parse_scene

from tests.reference import reference_renderer as ref_renderer
from tests.test_reference_renderer import (
    BOUND_SLACK, COINCIDENT, COLOUR_MARGIN, COMMON, COVERAGE_MARGIN, FLAT_REL, FLOAT_TOL,
    SCENES, _enough, both, colour_excess, covered_samples)


# Properties of particular scenes ----------------------------------------------------------------
def _certain_both(*refs):
    return ~np.logical_or.reduce([r.uncertain(COLOUR_MARGIN) for r in refs])


@pytest.mark.parametrize("shading", ["phong", "gouraud"])
def test_perspective_correction_changes_the_grazing_plane(shading):
    """The two interpolations differ visibly, and each render matches only the reference that
    interpolates the same way (so the comparison can tell them apart)."""
    _, got_p, ref_p = both(f"plane-{shading}-perspective")
    _, got_a, ref_a = both(f"plane-{shading}-affine")
    ok = _certain_both(ref_p, ref_a) & (ref_p.covered_samples > 0)
    assert np.abs(ref_p.rgba - ref_a.rgba)[ok].max() > 0.02
    assert np.abs(got_p.rgba - got_a.rgba)[ok].max() > 0.02
    crossed = np.abs(got_a.rgba[..., :3] - ref_p.rgba[..., :3]).max(axis=-1) \
        - (FLOAT_TOL + BOUND_SLACK * ref_p.color_bound)
    assert (crossed[ok] > 0).sum() > 100


def test_open_box_shows_its_inside_only_when_two_sided():
    """Through the open side, the inner walls are back faces: culled, the background shows;
    two-sided, they are lit with the normal flipped (towards the viewer and the inner light)."""
    _, got_c, ref_c = both("open-box-culled")
    _, got_t, ref_t = both("open-box-two-sided-phong")
    ok = _certain_both(ref_c, ref_t)
    inside = ok & (ref_c.covered_samples == 0) & (ref_t.covered_samples > 0)
    assert inside.sum() > 500
    assert (got_c.rgba[..., 3][inside] == 0).all()
    assert (got_t.rgba[..., 3][inside] == 1).all()
    # Flipped normals face the eye there: the normal AOV points towards the camera.
    to_eye = np.array([0.6, 1.6, 3.6]) - ref_t.position[inside]
    assert (np.sum(ref_t.normal[inside] * to_eye, axis=1) > 0).all()
    assert (np.sum(got_t.aovs["normal"][inside] * to_eye, axis=1) > 0).all()
    # ... and they are the inward normals: the box is the cube [-1, 1]^3, so the point lies
    # on the wall p . n = -1 (the outward normal would give +1).
    assert np.allclose(np.sum(got_t.aovs["normal"][inside] * ref_t.position[inside], axis=1),
                       -1.0, atol=1e-5)


def test_mirrored_objects_keep_outward_faces_front_facing():
    """A mirroring scale reverses the winding, so outward faces stay front-facing: culling
    back faces then hides nothing that two-sided rendering shows (closed meshes)."""
    _, got_c, ref_c = both("mirrored")
    _, got_t, ref_t = both("mirrored-two-sided")
    ok = _certain_both(ref_c, ref_t)
    assert (ref_c.covered_samples > 0).sum() > 1500
    assert np.array_equal(ref_c.rgba[ok], ref_t.rgba[ok])
    assert np.array_equal(got_c.rgba[ok], got_t.rgba[ok])


def test_antialiasing_resolves_partial_coverage():
    """samples = 4: silhouette pixels have alpha in quarters and the background under the
    uncovered share, all times 2^exposure (checked in full by the colour test)."""
    _, got, ref = both("antialiased")
    ok = ~ref.uncertain(COVERAGE_MARGIN)
    partial = ok & (ref.covered_samples > 0) & (ref.covered_samples < 4)
    assert partial.sum() > 20
    assert set(np.unique(got.rgba[..., 3][partial])) <= {0.25, 0.5, 0.75}
    empty = ok & (ref.covered_samples == 0)
    assert np.allclose(got.rgba[empty], [0.2 * 2 ** 0.7, 0.1 * 2 ** 0.7, 0.3 * 2 ** 0.7, 0.0],
                       rtol=1e-6, atol=0)

HUGE_PLANE = COMMON + """
[render]
width = 96
height = 72
shading = "phong"
[camera]
position = [0.0, 0.0, 0.0]
look_at = [0.0, -0.3, -1.0]
fov = 50.0
near = 0.5
far = 3000.0
[[lights]]
type = "point"
position = [0.0, 1.0, -5.0]
attenuation = [1.0, 0.0, 0.05]
[[objects]]
primitive = "plane"
size = 1000.0
translate = [0.0, -1.0, -500.6]
material = "plastic"
"""


# The sample buffer stores barycentrics as float32 (half an ulp: 3e-8 near 0.5); across a
# 1000-unit triangle that is 3e-5 world units of position, which moves the Phong colour next
# to this close light by up to ~3e-5 beyond the snapping bound (measured: 2.2e-5).
F32_BARYCENTRICS_ON_HUGE_TRIANGLES = 3e-5


def test_huge_triangles_interpolate_positions_exactly():
    """Two 1000-unit triangles seen from 0.6 units, lit by a point light close by. (With the
    span sums in float32 this failed by 1.7e-4 on 369 pixels; in float64 only the float32
    storage of the barycentrics remains.)"""
    scene = parse_scene(HUGE_PLANE)
    meshes = pipeline.load_meshes(scene)
    got = pipeline.render(scene, meshes=meshes)
    ref = ref_renderer.render(scene, meshes)
    excess, diff, compared = colour_excess(got, ref)
    _enough(ref, compared)
    bad = compared & (excess > F32_BARYCENTRICS_ON_HUGE_TRIANGLES)
    assert not bad.any(), (f"{bad.sum()} pixels differ, by up to {diff[bad].max():.3g} "
                           f"({excess[bad].max():.3g} over the tolerance)")


@pytest.mark.parametrize("first, second", [("plastic", "blue"), ("blue", "plastic")])
def test_coincident_surfaces_keep_the_first_drawn(first, second):
    """Depth test: at equal depth the fragment drawn first keeps the pixel (two identical
    planes; the reference's depths tie exactly too, so only edges are left out here)."""
    scene = parse_scene(COINCIDENT.format(first=first, second=second))
    meshes = pipeline.load_meshes(scene)
    got = pipeline.render(scene, meshes=meshes)
    ref = ref_renderer.render(scene, meshes)
    alone = ref_renderer.render(parse_scene(COINCIDENT.format(first=first, second=first)),
                                meshes)
    ok = ref.edge_distance >= COLOUR_MARGIN
    covered = ok & (ref.covered_samples > 0)
    assert covered.sum() > 300
    assert np.array_equal(ref.rgba[ok], alone.rgba[ok])
    diff = np.abs(got.rgba.astype(np.float64) - ref.rgba).max(axis=-1)
    assert diff[ok].max() <= FLAT_REL


def test_shininess_zero_gives_a_constant_highlight_where_lit():
    """0^0 = 1: with n = 0 the highlight is k_s Il specular_color wherever N.L > 0, even
    where R.V <= 0 (that region must exist, or this tests nothing)."""
    name = "shininess-zero-phong"
    scene, got, ref = both(name)
    dull_text = SCENES[name][0].replace("specular = 0.3\nshininess = 0.0",
                                        "specular = 0.0\nshininess = 0.0")
    dull = ref_renderer.render(parse_scene(dull_text), pipeline.load_meshes(scene))
    light = scene.lights[0]
    L = -np.asarray(light.direction)
    n = ref.normal
    n_dot_l = n @ L
    R = 2 * n_dot_l[..., None] * n - L
    to_eye = np.asarray(scene.camera.position) - ref.position
    r_dot_v = np.sum(R * to_eye, axis=-1)
    ok = ~ref.uncertain(COLOUR_MARGIN) & (ref.covered_samples > 0)
    lit_away = ok & (n_dot_l > 0.01) & (r_dot_v < -0.01)
    assert lit_away.sum() > 100
    highlight = got.rgba[..., :3].astype(np.float64) - dull.rgba[..., :3]
    assert np.allclose(highlight[lit_away], 0.3, atol=FLOAT_TOL + 1e-3)


# The comparison can fail: small changes to the reference's scene are detected -----------------
PERTURBATIONS = [
    ("icosphere-phong", "position = [3.0, 3.0, 4.0]\n",
     "position = [3.0, 3.0, 4.0]\nintensity = 1.003\n"),
    ("icosphere-gouraud", "shininess = 40.0\n", "shininess = 40.0\nhighlight = \"blinn\"\n"),
    ("icosphere-flat", "rotate = [10.0, 20.0, 0.0]", "rotate = [10.0, 20.0, 0.05]"),
    ("spot-phong", "exponent = 4.0", "exponent = 4.1"),
    ("spot-phong", "attenuation = [1.0, 0.05, 0.02]", "attenuation = [1.0, 0.05, 0.021]"),
    ("spot-phong", "cutoff = 18.0", "cutoff = 18.3"),
    ("antialiased", "exposure = 0.7", "exposure = 0.701"),
    ("antialiased", "background = [0.2, 0.1, 0.3]", "background = [0.2, 0.1, 0.302]"),
    ("open-box-two-sided-phong", "position = [0.2, 0.3, 0.2]", "position = [0.2, 0.31, 0.2]"),
    ("mirrored", "scale = [-0.8, 0.6, 0.8]", "scale = [-0.8, 0.6, 0.81]"),
]


@pytest.mark.parametrize("name, old, new", PERTURBATIONS)
def test_comparison_detects_small_changes(name, old, new):
    scene, got, _ = both(name)
    text, edit = SCENES[name]
    assert text.count(old) == 1
    changed = parse_scene(text.replace(old, new))
    meshes = pipeline.load_meshes(changed)
    if edit is not None:
        meshes = edit(meshes)
    other = ref_renderer.render(changed, meshes)
    excess, _, compared = colour_excess(got, other)
    coverage_bad = ~other.uncertain(COVERAGE_MARGIN) & (covered_samples(got, other)
                                                        != other.covered_samples)
    assert (compared & (excess > 0)).sum() + coverage_bad.sum() > 20
