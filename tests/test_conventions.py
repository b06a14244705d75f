"""SCENE_FORMAT.md's geometric conventions, pinned against values derived by hand.

The renderer (transform.py, pack.py, the kernels) and both twins (tests/reference/reference_renderer.py,
renderer/reference.py) each implement the object transform and the camera on their own; if
all three made the same mistake, comparing them would not show it. So here an asymmetric
object under a three-axis rotation, a mirroring scale and an off-axis, rolled camera is
placed by hand, from the contract's text alone, and every implementation must put it there:

- the object transform M = T . Rz . Ry . Rx . S (scale first, then X, Y, Z, then translate),
  right-handed: the world positions of the object's corners;
- a transform with det M < 0 keeps outward faces front-facing: which faces are drawn with
  back faces culled, and the normal each is drawn with;
- the camera looks down its -Z at look_at, OpenGL's look-at and perspective, row 0 at the
  top: the pixel where each corner lands, and the depth there.

THE HAND DERIVATION (every number below is computed in the module constants from the closed
forms written next to it; the decimals are for the reader)

Object: the corner tetrahedron O = (0,0,0), A = (1,0,0), B = (0,1,0), C = (0,0,1), faces wound
counter-clockwise seen from outside: x=0 (O,C,B), y=0 (O,A,C), z=0 (O,B,A), slanted (A,B,C).
translate T = (0.5, -1.5, 2.5), rotate = [30, 50, 70], scale S = [1, -2, 0.5] (det S = -1).

Rotations as the contract defines them (right-handed, angles in degrees):
    Rx(t): (x, y, z) -> (x,                y cos t - z sin t, y sin t + z cos t)
    Ry(t): (x, y, z) -> (x cos t + z sin t, y,                -x sin t + z cos t)
    Rz(t): (x, y, z) -> (x cos t - y sin t, x sin t + y cos t, z)
Write cK, sK for cos, sin of K degrees; r3 = sqrt(3) (c30 = r3/2, s30 = 1/2).

    A: S -> (1, 0, 0);  Rx -> (1, 0, 0);  Ry(50) -> (c50, 0, -s50);
       Rz(70) -> a = (c50 c70, c50 s70, -s50)                    = ( 0.219846,  0.604023, -0.766044)
    B: S -> (0, -2, 0); Rx(30) -> (0, -2 c30, -2 s30) = (0, -r3, -1);  Ry(50) -> (-s50, -r3, -c50);
       Rz(70) -> b = (r3 s70 - s50 c70, -s50 s70 - r3 c70, -c50) = ( 1.365593, -1.312243, -0.642788)
    C: S -> (0, 0, 1/2); Rx(30) -> (0, -1/4, r3/4);  Ry(50) -> (r3/4 s50, -1/4, r3/4 c50);
       Rz(70) -> c = (r3/4 s50 c70 + s70/4, r3/4 s50 s70 - c70/4, r3/4 c50)
                                                                 = ( 0.348374,  0.226198,  0.278335)
World: O = T, A = T + a, B = T + b, C = T + c.

Normals go through the inverse transpose of R S, which is R S^-1 (S^-1 = diag(1, -1/2, 2)):
the outward object normals -x, -y, -z, (1,1,1) become -R e_x, +R e_y (the mirror turns it
round), -R e_z and R (1, -1/2, 2), with the rotated axes
    R e_x = a                                                     = ( 0.219846,  0.604023, -0.766044)
    R e_y = (s30 s50 c70 - c30 s70, s30 s50 s70 + c30 c70, s30 c50) = (-0.682796,  0.656121,  0.321394)
    R e_z = (c30 s50 c70 + s30 s70, c30 s50 s70 - s30 c70, c30 c50) = ( 0.696747,  0.452395,  0.556670)
(so b = -2 R e_y and c = R e_z / 2, as they must be).

Camera: position E = (-1.5, -0.5, 0.5), look_at L = T = (0.5, -1.5, 2.5), up = (-1, 1, 0), fov 60,
160 x 120 pixels (aspect 4/3).
    E - L = (-2, 1, -2), |E - L| = 3: the camera's backward axis (its +Z) is bk = (-2, 1, -2)/3;
    up . bk = 1, so the true up is normalize(up - bk) = normalize(-1/3, 2/3, 2/3) = (-1, 2, 2)/3;
    right = true up x bk = (-1, 2, 2) x (-2, 1, -2) / 9 = (-6, -6, 3)/9 = (-2, -2, 1)/3
    (right x true up = bk: right-handed). A point P has camera coordinates
    x = (P - E) . right, y = (P - E) . up, z = (P - E) . bk, depth d = -z; with f = cot 30 = r3,
    pixel column = (1 + f / aspect . x / d) . 80, row = (1 - f . y / d) . 60 (row 0 at the top).
    Since P - E = (P - T) + (2, -1, 2) = (P - T) - 3 bk:
    x = (P - T) . right, y = (P - T) . up, d = 3 - (P - T) . bk.
    O = L: (x, y, d) = (0, 0, 3) -> pixel (80, 60), the image centre.
    A: x = a . right = (-2 (0.219846) - 2 (0.604023) - 0.766044)/3 = -0.804594,
       y = a . up = (-0.219846 + 2 (0.604023) - 2 (0.766044))/3   = -0.181297,
       d = 3 - a . bk = 3 - (-2 (0.219846) + 0.604023 + 2 (0.766044))/3 = 2.434527
       -> column (1 + r3 (3/4) (-0.804594)/2.434527) 80 = 45.654,
          row (1 - r3 (-0.181297)/2.434527) 60 = 67.739.
    B: (x, y, d) = (-0.249829, -1.758551, 3.919284) -> (73.376, 106.629)
    C: (x, y, d) = (-0.290269,  0.220231, 3.342407) -> (70.975,  53.153)

Which faces the eye sees (outward normal . (E - a point of the face)):
    x=0: -a . (E - O) = -a . (-2, 1, -2)   = -1.696419   back
    y=0: R e_y . (-2, 1, -2)               = +1.378926   front
    z=0: -R e_z . (-2, 1, -2)              = +2.054440   front
    slanted: R (1, -1/2, 2) . (E - A)      = -4.101924   back
Without the mirror rule (faces kept wound as in the file) the two back faces would be drawn
instead, and these two culled.

The plane primitive (the 2 x 2 square in XZ facing +Y) under the same transform is the
rectangle T +- a +- c, and its front normal is R S^-1 e_y ~ -R e_y: from the eye,
-R e_y . (-2, 1, -2) = -1.378926 < 0, so it is seen from behind: with back faces culled nothing
is drawn; two-sided, it is lit with +R e_y. (The unmirrored scale [1, 2, 0.5] would face the
eye.)

Lighting: a directional light travelling along (2, -1, 2) (so L = bk, towards the eye), a
white material with k_d = 1, no ambient, no highlight: a flat face of unit normal n is
max(n . bk, 0): y=0 face 1.378926/3 = 0.459642, z=0 face 2.054440/3 = 0.684813; the
two-sided plane 0.459642 too.
"""
import math

import numpy as np
import pytest

from renderer import pipeline, transform
from renderer.pack import pack_scene
from renderer.reference import render_analytic
from renderer.scene_file import parse_scene
from tests.reference import reference_renderer as ref_renderer


# ---------------------------------------------------------------------------------------
# The hand derivation (closed forms from the module docstring)
# ---------------------------------------------------------------------------------------

def _cs(degrees):
    return math.cos(math.radians(degrees)), math.sin(math.radians(degrees))


C30, S30 = math.sqrt(3.0) / 2.0, 0.5
C50, S50 = _cs(50.0)
C70, S70 = _cs(70.0)
R3 = math.sqrt(3.0)

T = np.array([0.5, -1.5, 2.5])
ROTATE = (30.0, 50.0, 70.0)
SCALE = (1.0, -2.0, 0.5)
REL_A = np.array([C50 * C70, C50 * S70, -S50])
REL_B = np.array([R3 * S70 - S50 * C70, -S50 * S70 - R3 * C70, -C50])
REL_C = np.array([R3 / 4 * S50 * C70 + S70 / 4, R3 / 4 * S50 * S70 - C70 / 4, R3 / 4 * C50])
#: world positions of O, A, B, C
WORLD = {"O": T, "A": T + REL_A, "B": T + REL_B, "C": T + REL_C}

R_EX = REL_A
R_EY = np.array([S30 * S50 * C70 - C30 * S70, S30 * S50 * S70 + C30 * C70, S30 * C50])
R_EZ = np.array([C30 * S50 * C70 + S30 * S70, C30 * S50 * S70 - S30 * C70, C30 * C50])

#: object-space corners and faces (counter-clockwise seen from outside)
OBJECT = {"O": (0.0, 0.0, 0.0), "A": (1.0, 0.0, 0.0), "B": (0.0, 1.0, 0.0), "C": (0.0, 0.0, 1.0)}
FACES = {"x=0": "OCB", "y=0": "OAC", "z=0": "OBA", "slanted": "ABC"}
#: the outward world normal of each face (R S^-1 of the outward object normal), unit
OUTWARD = {name: n / np.linalg.norm(n) for name, n in {
    "x=0": -R_EX, "y=0": R_EY, "z=0": -R_EZ, "slanted": R_EX - 0.5 * R_EY + 2.0 * R_EZ}.items()}
FRONT = {"y=0", "z=0"}

EYE = np.array([-1.5, -0.5, 0.5])
UP_GIVEN = (-1.0, 1.0, 0.0)
BACKWARD = np.array([-2.0, 1.0, -2.0]) / 3.0
TRUE_UP = np.array([-1.0, 2.0, 2.0]) / 3.0
RIGHT = np.array([-2.0, -2.0, 1.0]) / 3.0
WIDTH, HEIGHT, FOV = 160, 120, 60.0
FOCAL = R3                                           # cot(fov / 2)
ASPECT = WIDTH / HEIGHT


def hand_pixel(p):
    """(column, row, depth) of a world point, by the hand formulas."""
    rel = np.asarray(p, dtype=np.float64) - EYE
    x, y, d = rel @ RIGHT, rel @ TRUE_UP, -(rel @ BACKWARD)
    return (1.0 + FOCAL / ASPECT * x / d) * WIDTH / 2, (1.0 - FOCAL * y / d) * HEIGHT / 2, d


PIXEL = {k: hand_pixel(p) for k, p in WORLD.items()}
#: the decimals of the docstring, to catch a slip in the closed forms above
PIXEL_DECIMALS = {"O": (80.0, 60.0, 3.0), "A": (45.654, 67.739, 2.434527),
                  "B": (73.376, 106.629, 3.919284), "C": (70.975, 53.153, 3.342407)}
LIGHT_DIRECTION = (2.0, -1.0, 2.0)                   # travels along -BACKWARD: L = BACKWARD
FACE_VALUE = {name: OUTWARD[name] @ BACKWARD for name in FRONT}

SCENE = f"""
[render]
width = {WIDTH}
height = {HEIGHT}
shading = "flat"
cull_backfaces = {{cull}}
[camera]
position = {EYE.tolist()}
look_at = {T.tolist()}
up = {list(UP_GIVEN)}
fov = {FOV}
[materials.white]
color = [1.0, 1.0, 1.0]
diffuse = 1.0
specular = 0.0
[[lights]]
type = "directional"
direction = {list(LIGHT_DIRECTION)}
[[objects]]
primitive = "{{primitive}}"
material = "white"
translate = {T.tolist()}
rotate = {list(ROTATE)}
scale = {{scale}}
"""


def scene(primitive="cube", cull=True, scale=SCALE):
    return parse_scene(SCENE.format(primitive=primitive, cull=str(cull).lower(),
                                    scale=list(scale)))


def tetrahedron():
    """The object, faceted: three corners of its own per face, with the face's normal."""
    positions, faces, normals = [], [], []
    for name, corners in FACES.items():
        p = np.array([OBJECT[k] for k in corners])
        n = np.cross(p[1] - p[0], p[2] - p[0])
        faces.append([len(positions), len(positions) + 1, len(positions) + 2])
        positions += list(p)
        normals += [n / np.linalg.norm(n)] * 3
    return (np.array(positions), np.array(faces, dtype=np.int32),
            np.array(normals, dtype=np.float32))


def face_of_each_corner():
    """The world positions the faceted tetrahedron's 12 corners must have."""
    return np.array([WORLD[k] for corners in FACES.values() for k in corners])


# ---------------------------------------------------------------------------------------
# Image-space expectations: which pixels are inside which face, by the hand pixels
# ---------------------------------------------------------------------------------------

MARGIN = 0.01        # px: snapping moves an edge by < 1/256 px; closer centres are skipped

CENTRES_X, CENTRES_Y = np.meshgrid(np.arange(WIDTH) + 0.5, np.arange(HEIGHT) + 0.5)


def _inside(polygon):
    """Per pixel: +1 when its centre is farther than MARGIN inside the convex polygon (hand
    pixel points in order), -1 farther than MARGIN outside, 0 in between."""
    pts = np.array([p[:2] for p in polygon])
    area2 = sum(pts[i - 1][0] * pts[i][1] - pts[i][0] * pts[i - 1][1] for i in range(len(pts)))
    if area2 < 0:
        pts = pts[::-1]
    dist = np.full(CENTRES_X.shape, np.inf)
    for i in range(len(pts)):
        (ax, ay), (bx, by) = pts[i - 1], pts[i]
        # Counter-clockwise in (x, y-down): the interior is where the cross product is > 0.
        e = ((bx - ax) * (CENTRES_Y - ay) - (by - ay) * (CENTRES_X - ax)) / math.hypot(bx - ax,
                                                                                     by - ay)
        dist = np.minimum(dist, e)
    return np.where(dist > MARGIN, 1, np.where(dist < -MARGIN, -1, 0))


def _hand_depth(corners):
    """Camera depth over the face's pixels (1/d is linear on screen: screen barycentrics),
    and how far the renderer's may be from it: float32 (1e-6 relative) plus snapping, which
    moves each corner by up to 1/512 px per axis and so 1/d by up to
    (|d(1/d)/dx| + |d(1/d)/dy|) / 512 (twice that, for slack)."""
    (x0, y0, d0), (x1, y1, d1), (x2, y2, d2) = (PIXEL[k] for k in corners)
    area2 = (x1 - x0) * (y2 - y0) - (y1 - y0) * (x2 - x0)
    l1 = ((CENTRES_X - x0) * (y2 - y0) - (CENTRES_Y - y0) * (x2 - x0)) / area2
    l2 = ((x1 - x0) * (CENTRES_Y - y0) - (y1 - y0) * (CENTRES_X - x0)) / area2
    inv = (1 - l1 - l2) / d0 + l1 / d1 + l2 / d2
    dl1 = np.array([y2 - y0, -(x2 - x0)]) / area2          # d(l1)/dx, d(l1)/dy
    dl2 = np.array([-(y1 - y0), x1 - x0]) / area2
    slope = np.abs(dl1 * (1 / d1 - 1 / d0) + dl2 * (1 / d2 - 1 / d0)).sum()
    return 1.0 / inv, 1e-6 + 2.0 * slope / 512.0 / inv


def assert_tetrahedron_image(rgba, depth, normal):
    """The drawn image against the hand derivation: covered exactly inside the silhouette
    (the two front faces), each front face's pixels drawn with its outward normal, its
    depth and its colour."""
    silhouette = np.zeros(CENTRES_X.shape, dtype=int) - 1
    for name in FRONT:
        silhouette = np.maximum(silhouette, _inside([PIXEL[k] for k in FACES[name]]))
    alpha = rgba[..., 3]
    assert (alpha[silhouette == 1] == 1).all()
    assert (alpha[silhouette == -1] == 0).all()
    assert (silhouette == 1).sum() > 500
    for name in FRONT:
        mine = _inside([PIXEL[k] for k in FACES[name]]) == 1
        assert mine.sum() > 100, name
        assert np.abs(normal[mine] - OUTWARD[name]).max() < 1e-6, name
        assert np.abs(rgba[..., :3][mine] - FACE_VALUE[name]).max() < 1e-6, name
        want, rel_bound = _hand_depth(FACES[name])
        assert (np.abs(depth[mine] / want[mine] - 1) <= rel_bound[mine]).all(), name


# ---------------------------------------------------------------------------------------
# The hand derivation is self-consistent
# ---------------------------------------------------------------------------------------

def test_the_hand_derivation_is_self_consistent():
    # The rotated axes are orthonormal and right-handed; the camera frame too.
    for u, v in ((R_EX, R_EY), (R_EY, R_EZ), (R_EZ, R_EX)):
        assert abs(u @ v) < 1e-12 and abs(u @ u - 1) < 1e-12
    assert np.allclose(np.cross(R_EX, R_EY), R_EZ, atol=1e-12)
    assert np.allclose(np.cross(RIGHT, TRUE_UP), BACKWARD, atol=1e-15)
    assert np.allclose(EYE - T, 3 * BACKWARD, atol=1e-15)
    up = np.array(UP_GIVEN) - (np.array(UP_GIVEN) @ BACKWARD) * BACKWARD
    assert np.allclose(up / np.linalg.norm(up), TRUE_UP, atol=1e-15)
    # The scaled, rotated axes: a = R e_x, b = -2 R e_y, c = R e_z / 2.
    assert np.allclose(REL_B, -2 * R_EY, atol=1e-12)
    assert np.allclose(REL_C, 0.5 * R_EZ, atol=1e-12)
    # Each outward normal is perpendicular to its face and points away from the centroid.
    centroid = np.mean(list(WORLD.values()), axis=0)
    for name, corners in FACES.items():
        p = [WORLD[k] for k in corners]
        assert abs((p[1] - p[0]) @ OUTWARD[name]) < 1e-12
        assert abs((p[2] - p[0]) @ OUTWARD[name]) < 1e-12
        assert (p[0] - centroid) @ OUTWARD[name] > 0
        assert ((EYE - p[0]) @ OUTWARD[name] > 0) == (name in FRONT)
    for k, (x, y, d) in PIXEL_DECIMALS.items():
        assert np.allclose(PIXEL[k], (x, y, d), atol=1e-3), k
    assert np.allclose([FACE_VALUE["y=0"], FACE_VALUE["z=0"]], [0.459642, 0.684813], atol=1e-6)


# ---------------------------------------------------------------------------------------
# renderer/transform.py and the pipeline
# ---------------------------------------------------------------------------------------

def test_transform_matrices_are_the_hand_derivation():
    m = transform.world_from_object(T, ROTATE, SCALE)
    for k, p in OBJECT.items():
        assert np.allclose(transform.apply_points(m, [p])[0], WORLD[k], atol=1e-12), k
    # Normals: the inverse transpose (R S^-1).
    n = transform.normal_from_object(m)
    assert np.allclose(n @ (0.0, -1.0, 0.0), 0.5 * R_EY, atol=1e-12)
    view = transform.camera_from_world(EYE, T, UP_GIVEN)
    assert np.allclose(view[:3, :3], [RIGHT, TRUE_UP, BACKWARD], atol=1e-12)
    clip = transform.clip_from_camera(FOV, ASPECT, 0.1, 1000.0) @ view
    raster = transform.raster_from_ndc(WIDTH, HEIGHT)
    for k, p in WORLD.items():
        h = clip @ np.append(p, 1.0)
        assert np.isclose(h[3], PIXEL[k][2], rtol=1e-12), k          # clip w = depth
        xy = raster @ np.array([h[0] / h[3], h[1] / h[3], 0.0, 1.0])
        assert np.allclose(xy[:2], PIXEL[k][:2], atol=1e-9), k


def test_pipeline_places_and_faces_the_mirrored_object_as_derived_by_hand():
    sc = scene()
    mesh = tetrahedron()
    packed = pack_scene(sc, [mesh])
    # World positions of every corner.
    assert np.allclose(packed.positions_world, face_of_each_corner(), atol=1e-12)
    # The mirror rule: every face the kernels get is wound counter-clockwise seen from
    # outside (its right-hand normal is the outward one), and the vertex normals are outward.
    for f, name in zip(packed.faces, FACES):
        p = packed.positions_world[f]
        n = np.cross(p[1] - p[0], p[2] - p[0])
        assert np.allclose(n / np.linalg.norm(n), OUTWARD[name], atol=1e-12), name
        assert np.allclose(packed.normals_world[f], OUTWARD[name], atol=1e-6), name
    # Where the corners land: clip space through the pipeline's own matrix.
    h = transform.apply_homogeneous(packed.clip_from_world, packed.positions_world)
    for corner, name_k in zip(h, "".join(FACES.values())):
        column = (corner[0] / corner[3] + 1) * WIDTH / 2
        row = (1 - corner[1] / corner[3]) * HEIGHT / 2
        assert np.allclose((column, row, corner[3]), PIXEL[name_k], atol=1e-9), name_k
    # The image: only the two front faces, each with its normal, depth and colour.
    res = pipeline.render(sc, aovs=("depth", "normal"), meshes=[mesh])
    assert_tetrahedron_image(res.rgba, res.aovs["depth"][..., 0], res.aovs["normal"])


def _plane_rectangle():
    """The plane's corners in order around it (T +- a +- c), as hand pixels."""
    return [hand_pixel(T + sa * REL_A + sc * REL_C)
            for sa, sc in ((1, 1), (1, -1), (-1, -1), (-1, 1))]


def assert_plane_image(rgba, drawn):
    rect = _inside(_plane_rectangle())
    assert (rect == 1).sum() > 1000
    if not drawn:
        assert (rgba == 0).all()
        return
    # Seen from behind, lit two-sided with +R e_y: max(R e_y . bk, 0) = 1.378927 / 3.
    assert (rgba[..., 3][rect == 1] == 1).all() and (rgba[..., 3][rect == -1] == 0).all()
    assert np.abs(rgba[..., :3][rect == 1] - FACE_VALUE["y=0"]).max() < 1e-6


@pytest.mark.parametrize("cull", [True, False])
def test_pipeline_draws_the_mirrored_plane_from_behind(cull):
    res = pipeline.render(scene("plane", cull))
    assert_plane_image(res.rgba, drawn=not cull)
    if cull:
        # Unmirrored, the same plane faces the eye and is drawn.
        unmirrored = pipeline.render(scene("plane", True, scale=(1.0, 2.0, 0.5))).rgba
        assert (unmirrored[..., 3] == 1).sum() > 1000


# ---------------------------------------------------------------------------------------
# The twins, against the same hand derivation
# ---------------------------------------------------------------------------------------

def test_reference_renderer_places_and_faces_the_mirrored_object_as_derived_by_hand():
    sc = scene()
    mesh = tetrahedron()
    positions, normals, faces, _, _ = ref_renderer.world_geometry(sc, [mesh])
    assert np.allclose(positions, face_of_each_corner(), atol=1e-12)
    for f, name in zip(faces, FACES):
        p = positions[f]
        n = np.cross(p[1] - p[0], p[2] - p[0])
        assert np.allclose(n / np.linalg.norm(n), OUTWARD[name], atol=1e-12), name
        assert np.allclose(normals[f], OUTWARD[name], atol=1e-12), name
    px, py, depth = ref_renderer.project(sc, positions)
    for x, y, d, k in zip(px, py, depth, "".join(FACES.values())):
        assert np.allclose((x, y, d), PIXEL[k], atol=1e-9), k
    ref = ref_renderer.render(sc, [mesh])
    assert_tetrahedron_image(ref.rgba, ref.depth, ref.normal)


@pytest.mark.parametrize("cull", [True, False])
def test_reference_renderer_draws_the_mirrored_plane_from_behind(cull):
    sc = scene("plane", cull)
    assert_plane_image(ref_renderer.render(sc, pipeline.load_meshes(sc)).rgba, drawn=not cull)


@pytest.mark.parametrize("cull", [True, False])
def test_analytic_reference_draws_the_mirrored_plane_from_behind(cull):
    assert_plane_image(render_analytic(scene("plane", cull)), drawn=not cull)
    if cull:
        unmirrored = render_analytic(scene("plane", True, scale=(1.0, 2.0, 0.5)))
        assert (unmirrored[..., 3] == 1).sum() > 1000
