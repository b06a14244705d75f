"""shadeline's images against an independent renderer (tests/reference/reference_renderer.py)
given the same mesh, camera, light and formula (properties of particular scenes, and that the
comparison detects small changes: test_reference_renderer_scenes.py).

The reference samples at exact pixel centres (or the regular sub-pixel grid) with unsnapped
float64 barycentrics; shadeline snaps corners to 1/256 sample and shades in float32. So:
- coverage (alpha, and the fragments AOV) must agree exactly at every pixel whose samples lie
  farther than COVERAGE_MARGIN from any edge that could be visible there;
- colour must agree, away from edges (COLOUR_MARGIN), knife edges of the formula and depth ties,
  to FLOAT_TOL plus the first-order effect of snapping: each corner moves by at most 1/512
  sample per axis, which changes an interpolated value by at most (|d/dx| + |d/dy|) / 512
  (`ReferenceImage.color_bound`, slopes measured by the reference itself). Flat faces have
  no slope: their colours must match to float32 precision (FLAT_REL).
Measured on these scenes: the raw differences of smooth shading reach 1.9e-3 (the torus; 7e-4
on the icosphere) where colours change fast, but never exceed the snapping bound by more than
5e-8; flat colours differ by at most 1.9e-6. Snapping the reference's corners to the same grid
(a diagnostic, not done here) brings the smooth differences down to ~4e-6, so the bound is what
accounts for them. Tolerances, margins and masks are all computed per pixel by the reference
(`ReferenceImage.uncertain`), and `test_comparison_detects_small_changes` shows that they still
catch a 0.3% change of a light, a 0.1 change of a spot exponent or 0.3 degree of its cone.
"""
import functools

import numpy as np
import pytest

from renderer import pipeline
from renderer.scene_file import parse_scene

from tests.reference import reference_renderer as ref_renderer

COVERAGE_MARGIN = 1.0 / 128.0   # px: snapping moves an edge by < 1/256 px
COLOUR_MARGIN = 0.01            # px
FLOAT_TOL = 2e-5                # float32 kernels against float64 (measured <= ~5e-6)
FLAT_REL = 1e-5                 # flat colours: float32 precision, relative to max(1, |value|)
BOUND_SLACK = 1.25              # the snapping bound is first order

COMMON = """
[ambient]
intensity = 0.1
color = [1.0, 0.9, 0.8]
[materials.plastic]
color = [0.9, 0.3, 0.2]
diffuse = 0.7
specular = 0.5
shininess = 40.0
[materials.blue]
color = [0.2, 0.4, 0.9]
diffuse = 0.8
specular = 0.4
shininess = 15.0
highlight = "blinn"
specular_color = [1.0, 0.9, 0.7]
[materials.matte]
color = [0.6, 0.7, 0.5]
ambient = 0.5
diffuse = 0.9
emission = [0.02, 0.01, 0.0]
[materials.chalk]
color = [0.7, 0.7, 0.75]
diffuse = 0.5
specular = 0.3
shininess = 0.0
"""

ICOSPHERE = COMMON + """
[render]
width = 96
height = 72
shading = "{shading}"
[camera]
position = [0.0, 0.3, 3.5]
fov = 40.0
[[lights]]
type = "point"
position = [3.0, 3.0, 4.0]
[[objects]]
primitive = "icosphere"
subdivisions = 2
material = "plastic"
rotate = [10.0, 20.0, 0.0]
"""

SPOT = COMMON + """
[render]
width = 112
height = 70
shading = "{shading}"
[camera]
position = [0.0, 1.5, 5.0]
fov = 35.0
[[lights]]
type = "spot"
position = [-0.5, 2.5, 3.0]
direction = [0.5, -2.5, -3.0]
cutoff = 18.0
exponent = 4.0
attenuation = [1.0, 0.05, 0.02]
intensity = 1.5
[[objects]]
primitive = "sphere"
segments = 24
rings = 12
radius = 0.8
translate = [-0.7, 0.0, 0.0]
material = "blue"
[[objects]]
primitive = "cube"
size = 1.0
translate = [0.9, 0.0, 0.0]
rotate = [15.0, 30.0, 0.0]
material = "blue"
shading = "flat"
"""

PLANE = COMMON + """
[render]
width = 96
height = 72
shading = "{shading}"
perspective_correct = {pc}
[camera]
position = [0.0, 1.5, 3.0]
look_at = [0.0, 0.0, -4.0]
fov = 50.0
[[lights]]
type = "point"
position = [0.5, 0.6, -1.0]
attenuation = [1.0, 0.0, 0.3]
[[lights]]
type = "directional"
direction = [0.3, -1.0, -0.2]
intensity = 0.3
[[objects]]
primitive = "plane"
size = 8.0
divisions = 2
translate = [0.0, 0.0, -4.0]
material = "plastic"
"""

OPEN_BOX = COMMON + """
[render]
width = 96
height = 72
shading = "{shading}"
cull_backfaces = {cull}
background = [0.05, 0.05, 0.1]
[camera]
position = [0.6, 1.6, 3.6]
fov = 45.0
[[lights]]
type = "point"
position = [0.2, 0.3, 0.2]
attenuation = [1.0, 0.2, 0.0]
[[lights]]
type = "directional"
direction = [-0.3, -1.0, -0.5]
intensity = 0.5
[[objects]]
primitive = "cube"
material = "matte"
"""

OVERLAP = COMMON + """
[render]
width = 96
height = 72
shading = "phong"
[camera]
position = [0.5, 1.0, 4.0]
fov = 45.0
[[lights]]
type = "point"
position = [2.0, 3.0, 3.0]
[[lights]]
type = "directional"
direction = [1.0, -0.5, -1.0]
color = [0.5, 0.6, 1.0]
intensity = 0.4
[[objects]]
primitive = "icosphere"
subdivisions = 2
radius = 0.9
translate = [-0.3, 0.0, 0.0]
material = "plastic"
[[objects]]
primitive = "cube"
size = 1.4
translate = [0.5, 0.1, 0.2]
rotate = [20.0, 35.0, 10.0]
material = "blue"
shading = "gouraud"
"""

MIRRORED = COMMON + """
[render]
width = 112
height = 84
shading = "phong"
cull_backfaces = {cull}
[camera]
position = [0.0, 0.8, 4.5]
look_at = [0.1, 0.0, 0.0]
up = [0.3, 1.0, 0.0]
fov = 40.0
[[lights]]
type = "point"
position = [-2.0, 3.0, 3.0]
[[objects]]
primitive = "cube"
size = 1.2
translate = [-0.9, 0.0, 0.0]
rotate = [25.0, 40.0, 0.0]
scale = [-1.0, 1.0, 1.0]
material = "blue"
shading = "flat"
[[objects]]
primitive = "sphere"
segments = 20
rings = 10
translate = [0.9, 0.0, 0.0]
rotate = [0.0, 0.0, 30.0]
scale = [-0.8, 0.6, 0.8]
material = "plastic"
"""

ANTIALIASED = COMMON + """
[render]
width = 80
height = 60
shading = "{shading}"
samples = {samples}
exposure = 0.7
background = [0.2, 0.1, 0.3]
[camera]
position = [0.0, 0.5, 4.0]
fov = 40.0
[[lights]]
type = "point"
position = [3.0, 3.0, 4.0]
[[objects]]
primitive = "icosphere"
subdivisions = 2
radius = 0.8
translate = [-0.6, 0.0, 0.0]
material = "plastic"
[[objects]]
primitive = "cube"
size = 1.0
translate = [0.8, 0.0, -0.3]
rotate = [30.0, 20.0, 0.0]
material = "matte"
shading = "flat"
"""


SHININESS_ZERO = COMMON + """
[render]
width = 80
height = 60
shading = "{shading}"
[camera]
position = [0.0, 0.0, 3.5]
fov = 40.0
[[lights]]
type = "directional"
direction = [-1.0, -0.3, -0.4]
[[objects]]
primitive = "icosphere"
subdivisions = 2
material = "chalk"
"""

TORUS = COMMON + """
[render]
width = 96
height = 72
shading = "gouraud"
[camera]
position = [0.0, 0.5, 3.2]
fov = 45.0
[[lights]]
type = "point"
position = [1.0, 2.0, 2.0]
attenuation = [0.5, 0.3, 0.0]
[[lights]]
type = "directional"
direction = [0.5, 0.2, -1.0]
color = [0.3, 0.5, 1.0]
[[objects]]
primitive = "torus"
segments = 32
rings = 12
minor_radius = 0.35
rotate = [60.0, 0.0, 20.0]
material = "plastic"
"""

COINCIDENT = COMMON + """
[render]
width = 64
height = 48
shading = "flat"
[camera]
position = [0.0, 2.0, 3.0]
[[lights]]
type = "point"
position = [0.0, 2.0, 1.0]
[[objects]]
primitive = "plane"
material = "{first}"
[[objects]]
primitive = "plane"
material = "{second}"
"""


def _without_front_face(meshes):
    """The cube with its +Z face removed: an open box whose inside shows through."""
    (p, f, n), = meshes
    keep = ~np.all(np.isclose(p[f][:, :, 2], 1.0), axis=1)
    assert keep.sum() == 10
    return [(p, f[keep], n)]


SCENES = {
    "icosphere-flat": (ICOSPHERE.format(shading="flat"), None),
    "icosphere-gouraud": (ICOSPHERE.format(shading="gouraud"), None),
    "icosphere-phong": (ICOSPHERE.format(shading="phong"), None),
    "spot-phong": (SPOT.format(shading="phong"), None),
    "spot-gouraud": (SPOT.format(shading="gouraud"), None),
    "plane-phong-perspective": (PLANE.format(shading="phong", pc="true"), None),
    "plane-phong-affine": (PLANE.format(shading="phong", pc="false"), None),
    "plane-gouraud-perspective": (PLANE.format(shading="gouraud", pc="true"), None),
    "plane-gouraud-affine": (PLANE.format(shading="gouraud", pc="false"), None),
    "open-box-culled": (OPEN_BOX.format(shading="phong", cull="true"), _without_front_face),
    "open-box-two-sided-phong": (OPEN_BOX.format(shading="phong", cull="false"),
                                 _without_front_face),
    "open-box-two-sided-gouraud": (OPEN_BOX.format(shading="gouraud", cull="false"),
                                   _without_front_face),
    "open-box-two-sided-flat": (OPEN_BOX.format(shading="flat", cull="false"),
                                _without_front_face),
    "overlap": (OVERLAP, None),
    "mirrored": (MIRRORED.format(cull="true"), None),
    "mirrored-two-sided": (MIRRORED.format(cull="false"), None),
    "antialiased": (ANTIALIASED.format(shading="gouraud", samples=4), None),
    "antialiased-9-phong": (ANTIALIASED.format(shading="phong", samples=9), None),
    "shininess-zero-phong": (SHININESS_ZERO.format(shading="phong"), None),
    "shininess-zero-flat": (SHININESS_ZERO.format(shading="flat"), None),
    "torus": (TORUS, None),
}


@functools.lru_cache(maxsize=None)
def both(name):
    """(scene, shadeline's RenderResult, the reference's ReferenceImage) for a named scene."""
    text, edit = SCENES[name]
    scene = parse_scene(text)
    meshes = pipeline.load_meshes(scene)
    if edit is not None:
        meshes = edit(meshes)
    aovs = ("depth", "normal", "fragments")
    return scene, pipeline.render(scene, aovs=aovs, meshes=meshes), \
        ref_renderer.render(scene, meshes)


def covered_samples(got, ref):
    """shadeline's covered samples per pixel, from its alpha (covered / n in float32)."""
    count = got.rgba[..., 3].astype(np.float64) * ref.samples
    assert np.abs(count - np.round(count)).max() < 1e-5
    return np.round(count).astype(np.int64)


def colour_excess(got, ref):
    """Per pixel: how far |shadeline - reference| (RGB) exceeds its tolerance (> 0 fails),
    the raw difference, and the pixels compared."""
    compared = ~ref.uncertain(COLOUR_MARGIN)
    diff = np.abs(got.rgba[..., :3].astype(np.float64) - ref.rgba[..., :3]).max(axis=-1)
    scale = np.maximum(1.0, np.abs(ref.rgba[..., :3]).max(axis=-1))
    tol = np.where(ref.flat, FLAT_REL * scale, FLOAT_TOL + BOUND_SLACK * ref.color_bound)
    return diff - tol, diff, compared


def measure(name):
    """The measured differences of one scene (for reports)."""
    scene, got, ref = both(name)
    excess, diff, compared = colour_excess(got, ref)
    covered = ref.covered_samples > 0
    return {
        "pixels_compared": int(compared.sum()),
        "covered_compared": int((compared & covered).sum()),
        "max_colour_diff": float(diff[compared].max()),
        "max_flat_diff": float(diff[compared & ref.flat & covered].max(initial=0.0)),
        "max_excess_over_tolerance": float(excess[compared].max()),
        "max_snap_bound": float(ref.color_bound[compared].max()),
        "alpha_mismatches": int((covered_samples(got, ref) != ref.covered_samples)
                                [~ref.uncertain(COVERAGE_MARGIN)].sum()),
    }


def _enough(ref, compared):
    """A comparison must not pass by leaving everything out."""
    covered = ref.covered_samples > 0
    assert covered.sum() >= 300, "the scene barely covers the image"
    assert (compared & covered).sum() >= 0.85 * covered.sum(), \
        f"only {(compared & covered).sum()} of {covered.sum()} covered pixels compared"


@pytest.mark.parametrize("name", SCENES)
def test_coverage_matches_reference(name):
    scene, got, ref = both(name)
    compared = ~ref.uncertain(COVERAGE_MARGIN)
    _enough(ref, compared)
    bad = compared & (covered_samples(got, ref) != ref.covered_samples)
    assert not bad.any(), (f"{bad.sum()} pixels differ in alpha, first at (x, y) = "
                           f"{tuple(np.argwhere(bad)[0][::-1])}")


@pytest.mark.parametrize("name", SCENES)
def test_fragment_counts_match_reference(name):
    """The fragments AOV counts the triangles (not culled) covering each pixel centre."""
    scene, got, ref = both(name)
    # Hidden triangles count too, so the edges of every triangle are left out.
    compared = ref.centre_edge_distance >= COVERAGE_MARGIN
    assert compared.mean() > 0.9
    bad = compared & (got.aovs["fragments"][..., 0] != ref.fragments)
    assert not bad.any(), (f"{bad.sum()} pixels differ in fragment count, first at (x, y) = "
                           f"{tuple(np.argwhere(bad)[0][::-1])}")


@pytest.mark.parametrize("name", SCENES)
def test_colour_matches_reference(name):
    scene, got, ref = both(name)
    excess, diff, compared = colour_excess(got, ref)
    _enough(ref, compared)
    bad = compared & (excess > 0)
    if bad.any():
        y, x = np.unravel_index(np.argmax(np.where(compared, excess, -np.inf)), excess.shape)
        pytest.fail(f"{bad.sum()} pixels differ; worst at (x, y) = ({x}, {y}): shadeline "
                    f"{got.rgba[y, x, :3]}, reference {ref.rgba[y, x, :3]}, allowed "
                    f"{diff[y, x] - excess[y, x]:.3g}")


@pytest.mark.parametrize("name", [n for n in SCENES if "antialiased" not in n])
def test_depth_and_normal_match_reference(name):
    """The depth AOV is the camera depth, the normal AOV the shading normal (flipped on a back
    face), at the nearest fragment."""
    scene, got, ref = both(name)
    covered = ref.covered_samples > 0
    compared = ~ref.uncertain(COLOUR_MARGIN) & covered
    depth = got.aovs["depth"][..., 0].astype(np.float64)
    depth_bad = compared & (np.abs(depth - ref.depth)
                            > 2e-6 * ref.depth + BOUND_SLACK * ref.depth_bound)
    assert not depth_bad.any(), f"{depth_bad.sum()} pixels differ in depth"
    normal_diff = np.abs(got.aovs["normal"].astype(np.float64) - ref.normal).max(axis=-1)
    normal_bad = compared & (normal_diff > 1e-5 + BOUND_SLACK * ref.normal_bound)
    assert not normal_bad.any(), f"{normal_bad.sum()} pixels differ in normal"
