"""Issue 3: the hard cases stay numerically stable, each promise proved by its own test;
docs/ROBUSTNESS.md lists every promise, the test that proves it and the figure measured.
The files are test_robustness_coverage / _clip / _interpolation / _shading / _determinism.

Promise 3: interpolation: 16384-sample spans within 1e-5, depth ordering at 1e-4 of
the depth range.
"""
import math

import numpy as np
import pytest

from renderer.raster import SUBPIXEL
from tests.test_raster import raster_many
from tests.test_robustness_coverage import FH, FW, mesh_scene, render_meshes


# ---------------------------------------------------------------------------------------
# Promise 3: interpolation
# ---------------------------------------------------------------------------------------

SPAN_BOUND = 1e-5


def test_perspective_correct_span_of_16384_samples_does_not_drift():
    # One 16384-sample row whose w runs from 1 to 100: 1/w and the perspective-correct
    # barycentrics, advanced incrementally in float32, against the exact values.
    width, height = 16384, 2
    tri = [(0.0, 0.0), (16384.0, 0.0), (0.0, 1e6)]
    buf, frag = raster_many([tri], width, height, cull=False, perspective=True,
                            w=[(1.0, 100.0, 1.0)])
    covered = frag[0] > 0
    assert covered.sum() > 16000
    px = np.arange(width) + 0.5
    b1_screen, b2_screen = px / 16384.0, 0.5 / 1e6          # affine barycentrics on row 0
    q_exact = (1 - b1_screen - b2_screen) + b1_screen / 100.0 + b2_screen
    b1_exact = (b1_screen / 100.0) / q_exact
    q_err = np.abs(buf.depth_q[:width] - q_exact)[covered] / q_exact[covered]
    b1_err = np.abs(buf.b1[:width] - b1_exact)[covered]
    assert q_err.max() < SPAN_BOUND, q_err.max()
    assert b1_err.max() < SPAN_BOUND, b1_err.max()


@pytest.mark.parametrize("along", ["row", "column"])
def test_affine_16384_sample_span_and_column_do_not_drift(along):
    # test_raster's drift test steps by 1/16384, which float32 adds exactly; here the step is
    # 1/16383.30078125 (the corner snapped to 1/256), rounded at every sample. Along a row the
    # value is advanced incrementally; down a column every row starts from the plane equation.
    n, length = 16384, 16383.3
    snapped = math.floor(length * SUBPIXEL + 0.5) / SUBPIXEL
    if along == "row":
        tri, width, height = [(0.0, 0.0), (length, 0.0), (0.0, 1e6)], n, 2
    else:
        tri, width, height = [(0.0, 0.0), (0.0, length), (1e6, 0.0)], 2, n
    buf, frag = raster_many([tri], width, height, cull=False, perspective=False)
    got, covered = (buf.b1[:n], frag[0] > 0) if along == "row" else (buf.b1[::2], frag[:, 0] > 0)
    assert covered.sum() >= n - 1
    err = np.abs(got - (np.arange(n) + 0.5) / snapped)[covered]
    assert err.max() < SPAN_BOUND, err.max()


COLOURS = """
[materials.red]
color = [1.0, 0.0, 0.0]
diffuse = 1.0
[materials.green]
color = [0.0, 1.0, 0.0]
diffuse = 1.0
"""


def depth_plane(d0, tilt, reach=0.6, n=6):
    """The plane depth = d0 + tilt * y (y up in camera space) as a grid of triangles over the
    view slopes |x/depth|, |y/depth| <= reach, wound towards the eye."""
    positions, faces = [], []
    for j in range(n + 1):
        for i in range(n + 1):
            sx, sy = -reach + 2 * reach * i / n, -reach + 2 * reach * j / n
            d = d0 / (1.0 - tilt * sy)
            positions.append((sx * d, sy * d, -d))
    for j in range(n):
        for i in range(n):
            a = j * (n + 1) + i
            faces += [(a, a + 1, a + n + 2), (a, a + n + 2, a + n + 1)]
    return positions, faces


@pytest.mark.parametrize("near, far", [(0.1, 1000.0), (1e-3, 1e6), (1.0, 2.0)])
@pytest.mark.parametrize("where", [0.0, 0.5, 0.9999])
@pytest.mark.parametrize("tilt", [0.0, 1.0])
def test_surfaces_1e4_of_the_depth_range_apart_keep_their_order(near, far, where, tilt):
    # Two planes at least delta = 1e-4 (far - near) apart along every view ray, anywhere in
    # [near, far]; drawn in both orders, the nearer one (red) wins wherever both are drawn.
    delta = 1e-4 * (far - near)
    shift = delta * (1.0 + tilt * 0.6)          # the depth gap on a ray is shift / (1 - tilt sy)
    d0 = min(max(near + where * (far - near), near * 1.001), far - 2 * shift)
    nearer, farther = depth_plane(d0, tilt), depth_plane(d0 + shift, tilt)
    for order in ((nearer, farther, "red", "green"), (farther, nearer, "green", "red")):
        text = mesh_scene(2, cull=False, near=near, far=far, materials=order[2:]) + COLOURS
        res = render_meshes(text, order[:2])
        both = res.aovs["fragments"][..., 0] == 2
        assert both.sum() > FW * FH // 8
        # red (k_d = 1, colour (1, 0, 0), normal +z, L = +z): exactly 1; green 0.
        assert (np.abs(res.rgba[..., 0][both] - 1.0) <= 1e-6).all()
        assert (res.rgba[..., 1:3][both] == 0).all()
