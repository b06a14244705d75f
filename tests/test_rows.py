"""Part of an image (`pipeline.render(rows=..., columns=...)`): its pixels are the same pixels
of the whole, byte for byte: the bands that hold the rows are rasterized whole, and only the
columns are shaded (in chunks of shading points that start elsewhere in the row)."""
import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from renderer import pipeline
from renderer.scene_file import parse_scene

SCENE = """
[render]
width = 40
height = 70
samples = {samples}
cull_backfaces = false
[camera]
position = [0.0, 0.5, 4.0]
[ambient]
intensity = 0.2
[materials.glass]
color = [0.2, 0.5, 0.9]
opacity = 0.5
specular = 0.3
[[lights]]
type = "point"
position = [2.0, 3.0, 3.0]
[[objects]]
primitive = "torus"
rotate = [60.0, 0.0, 10.0]
[[objects]]
primitive = "plane"
material = "glass"
rotate = [90.0, 0.0, 0.0]
translate = [0.0, 0.0, 0.8]
"""
AOVS = ("depth", "normal", "fragments")
_whole = {}


def whole(samples):
    if samples not in _whole:
        _whole[samples] = pipeline.render(parse_scene(SCENE.format(samples=samples)), aovs=AOVS,
                                          reuse=None)
    return _whole[samples]


@settings(max_examples=25, deadline=None)
@given(st.sampled_from([1, 4]), st.integers(0, 69), st.integers(1, 70))
def test_the_rows_of_a_part_are_the_rows_of_the_whole(samples, y0, count):
    y1 = min(70, y0 + count)
    part = pipeline.render(parse_scene(SCENE.format(samples=samples)), aovs=AOVS, rows=(y0, y1))
    full = whole(samples)
    assert part.rgba.shape == (y1 - y0, 40, 4)
    assert part.rgba.tobytes() == full.rgba[y0:y1].tobytes()
    for name in AOVS:
        assert part.aovs[name].tobytes() == full.aovs[name][y0:y1].tobytes()
    assert part.stats["rows"] == [y0, y1]
    assert part.stats["pixels_shaded"] == int(np.count_nonzero(full.rgba[y0:y1, :, 3]))


@settings(max_examples=60, deadline=None)
@given(st.sampled_from([1, 4]), st.integers(0, 69), st.integers(1, 70), st.integers(0, 39),
       st.integers(1, 40), st.sampled_from(["phong", "gouraud", "flat"]), st.booleans())
def test_the_pixels_of_a_region_are_the_pixels_of_the_whole(samples, y0, count, x0, columns,
                                                            shading, glass):
    # Without the glass pane and with one sample a pixel, each pixel comes straight from its
    # sample (resolve._shade_pixel_row_direct); else through the row's sample buffers.
    y1, x1 = min(70, y0 + count), min(40, x0 + columns)
    text = SCENE.format(samples=samples).replace("[camera]",
                                                 f'shading = "{shading}"\n[camera]')
    if not glass:
        text = text[:text.rindex("[[objects]]")]
    key = (samples, shading, glass)
    if key not in _whole:
        _whole[key] = pipeline.render(parse_scene(text), aovs=AOVS, reuse=None)
    full = _whole[key]
    part = pipeline.render(parse_scene(text), aovs=AOVS, rows=(y0, y1), columns=(x0, x1))
    assert part.rgba.shape == (y1 - y0, x1 - x0, 4)
    assert part.rgba.tobytes() == full.rgba[y0:y1, x0:x1].tobytes()
    for name in AOVS:
        assert part.aovs[name].tobytes() == full.aovs[name][y0:y1, x0:x1].tobytes()
    assert part.stats["columns"] == [x0, x1]
    assert part.stats["pixels_shaded"] == int(np.count_nonzero(full.rgba[y0:y1, x0:x1, 3]))


@pytest.mark.parametrize("rows", [(0, 0), (5, 3), (-1, 4), (0, 71)])
def test_rows_outside_the_image_are_refused(rows):
    with pytest.raises(ValueError, match="rows"):
        pipeline.render(parse_scene(SCENE.format(samples=1)), rows=rows)


@pytest.mark.parametrize("columns", [(0, 0), (5, 3), (-1, 4), (0, 41)])
def test_columns_outside_the_image_are_refused(columns):
    with pytest.raises(ValueError, match="columns"):
        pipeline.render(parse_scene(SCENE.format(samples=1)), columns=columns)
