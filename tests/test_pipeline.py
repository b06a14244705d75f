"""Whole renders through the library: determinism across thread counts, watertight meshes,
shading modes, culling, clipping at the near plane, AOVs, and the memory guard."""
import numpy as np
import pytest

from renderer import jit, pipeline
from renderer.errors import ResourceError
from renderer.scene_file import parse_scene

SPHERE = """
[render]
width = 96
height = 64
shading = "{shading}"
samples = {samples}
[camera]
position = [0.0, 0.0, 4.0]
fov = 40.0
[ambient]
intensity = 0.1
[materials.plastic]
color = [0.9, 0.3, 0.2]
diffuse = 0.7
specular = 0.5
shininess = 40.0
[[lights]]
type = "point"
position = [3.0, 3.0, 4.0]
[[objects]]
primitive = "icosphere"
subdivisions = 3
material = "plastic"
"""


def render(text, **kw):
    return pipeline.render(parse_scene(text), **kw)


def sphere(shading="phong", samples=1):
    return SPHERE.format(shading=shading, samples=samples)


@pytest.mark.parametrize("shading", ["flat", "gouraud", "phong"])
def test_image_is_identical_for_any_thread_count(shading, monkeypatch):
    text = sphere(shading, samples=4)
    # Every kernel split between the workers, however few its vertices and faces.
    monkeypatch.setattr(jit, "MIN_ITEMS_PER_WORKER", 1)
    before = jit.get_threads()
    try:
        images = []
        for n in (1, 2, 1):
            jit.set_threads(n)
            images.append(render(text, aovs=("depth", "normal")))
    finally:
        jit.set_threads(before)
    for other in images[1:]:
        assert other.rgba.tobytes() == images[0].rgba.tobytes()
        for name in ("depth", "normal"):
            assert other.aovs[name].tobytes() == images[0].aovs[name].tobytes()


def test_shading_modes_differ_and_are_finite():
    imgs = {m: render(sphere(m)).rgba for m in ("flat", "gouraud", "phong")}
    for img in imgs.values():
        assert np.isfinite(img).all()
    assert np.abs(imgs["flat"] - imgs["gouraud"]).max() > 0.01
    assert np.abs(imgs["gouraud"] - imgs["phong"]).max() > 0.01
    # Same silhouette in all three: the shading mode does not change coverage.
    assert (imgs["flat"][..., 3] == imgs["phong"][..., 3]).all()


def test_closed_sphere_has_one_fragment_per_covered_pixel_when_culled():
    res = render(sphere(), aovs=("fragments",))
    frag = res.aovs["fragments"][..., 0]
    covered = res.rgba[..., 3] > 0
    assert frag.max() == 1
    assert ((frag == 1) == covered).all()
    # Without culling the back half is rasterized too: two fragments inside the disc.
    text = sphere().replace('shading = "phong"', 'shading = "phong"\ncull_backfaces = false')
    frag2 = render(text, aovs=("fragments",)).aovs["fragments"][..., 0]
    assert frag2.max() == 2 and (frag2[covered] >= 1).all()


def test_plane_is_watertight_through_the_near_plane():
    # A large floor runs under and behind the camera: clipped at the near plane, no holes,
    # nothing from behind the eye wraps onto the sky.
    text = """
[render]
width = 120
height = 90
shading = "gouraud"
cull_backfaces = false
[camera]
position = [0.0, 0.5, 0.0]
look_at = [0.0, 0.3, -5.0]
near = 0.05
[[lights]]
type = "directional"
direction = [0.0, -1.0, 0.0]
[[objects]]
primitive = "plane"
size = 400.0
divisions = 41
"""
    res = render(text, aovs=("fragments",))
    frag = res.aovs["fragments"][..., 0]
    assert frag.max() == 1
    below = frag[60:, :]
    assert (below == 1).all()                   # the floor fills the lower part
    assert (frag[:30, :] == 0).all()            # the sky stays empty
    assert np.isfinite(res.rgba).all()


def test_background_and_alpha():
    text = sphere().replace('samples = 1', 'samples = 4\nbackground = [0.2, 0.4, 0.6]')
    res = render(text)
    corner = res.rgba[0, 0]
    assert np.allclose(corner, [0.2, 0.4, 0.6, 0.0])
    alpha = res.rgba[..., 3]
    assert set(np.unique(alpha)) <= {0.0, 0.25, 0.5, 0.75, 1.0}
    assert (alpha == 0.5).any()                 # partly covered edge pixels


def test_exposure_doubles_per_stop():
    base = render(sphere()).rgba
    brighter = render(sphere().replace('samples = 1', 'samples = 1\nexposure = 1.0')).rgba
    assert np.allclose(brighter[..., :3], 2 * base[..., :3], rtol=1e-6)
    assert (brighter[..., 3] == base[..., 3]).all()


@pytest.mark.parametrize("samples", [1, 4])
def test_exposure_scales_the_background_too(samples):
    # 2^exposure multiplies the whole image, the background where nothing is drawn too (one
    # sample a pixel takes a path of its own): an empty corner is background x 2^1.5, alpha 0.
    settings = "background = [0.2, 0.4, 0.6]\nexposure = 1.5"
    text = sphere(samples=samples).replace(f"samples = {samples}",
                                           f"samples = {samples}\n{settings}")
    corner = render(text).rgba[0, 0]
    want = np.float32([0.2, 0.4, 0.6]).astype(np.float64) * 2 ** 1.5
    # Within the float32 roundings of the box filter's sum and mean and of the product.
    assert np.allclose(corner[:3], want, rtol=2 ** -21, atol=0) and corner[3] == 0.0


def test_depth_and_normal_aovs_on_a_sphere():
    res = render(sphere(), aovs=("depth", "normal"))
    depth = res.aovs["depth"][..., 0]
    normal = res.aovs["normal"]
    # The nearest point of the unit sphere seen from z = 4 is at depth ~3.
    assert abs(depth[32, 48] - 3.0) < 0.02
    assert depth[0, 0] == 0.0 and (normal[0, 0] == 0).all()
    lengths = np.linalg.norm(normal[depth > 0], axis=1)
    assert np.allclose(lengths, 1.0, atol=1e-5)
    assert normal[32, 48, 2] > 0.99             # facing the camera


def test_memory_guard_refuses_before_allocating():
    text = sphere().replace("width = 96", "width = 400000").replace("height = 64",
                                                                     "height = 300000")
    with pytest.raises(ResourceError, match="render.width"):
        render(text)


def test_triangles_count_those_that_reach_rasterization_covered_or_not():
    # A 1280-face sphere on 8 x 6 pixels: at most 48 triangles can own a pixel centre, but
    # every front face that keeps a nonzero area once snapped reaches rasterization.
    text = sphere().replace("width = 96", "width = 8").replace("height = 64", "height = 6")
    res = render(text)
    culled = res.stats["triangles"]
    assert res.stats["pixels_shaded"] <= 48 and 400 < culled <= 640
    both = render(text.replace('samples = 1', 'samples = 1\ncull_backfaces = false'))
    assert 2 * culled - 20 <= both.stats["triangles"] <= 1280


def test_the_available_memory_is_read_again_only_once_its_reading_is_old(monkeypatch):
    import builtins
    import os
    import time

    from renderer import pipeline
    reads, real_open = [], builtins.open

    def counting_open(path, *args, **kwargs):
        if path == "/proc/meminfo":
            reads.append(path)
        return real_open(path, *args, **kwargs)
    clock = [1000.0]
    monkeypatch.setattr(builtins, "open", counting_open)
    monkeypatch.setattr(time, "monotonic", lambda: clock[0])
    monkeypatch.setattr(pipeline, "_available", (None, 0.0))
    first = pipeline.available_bytes()
    clock[0] += pipeline.AVAILABLE_BYTES_SECONDS / 2
    assert pipeline.available_bytes() == first and first > 0
    clock[0] += pipeline.AVAILABLE_BYTES_SECONDS
    assert pipeline.available_bytes() > 0
    assert len(reads) == (2 if os.path.exists("/proc/meminfo") else 0)
