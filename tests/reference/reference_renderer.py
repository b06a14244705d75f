"""A brute-force reference renderer written from SCENE_FORMAT.md alone, in numpy float64.

It shares no code with the kernels (clip.py, raster.py, shade.py, pack.py): it takes a Scene
from `parse_scene` and its object-space meshes from `pipeline.load_meshes` (so the mesh and
its vertex normals are the same), and draws them the slow, obvious way:

- world positions through M = T . Rz . Ry . Rx . S, normals through the inverse transpose
  (R . S^-1), the face winding reversed when det M < 0; written here from the contract's
  text, coordinate by coordinate, sharing no code with renderer/transform.py;
- OpenGL look-at (its own camera frame, below) and perspective projection (aspect = width / height), every triangle
  asserted to lie entirely between the near and far planes (no clipping here);
- per triangle, the samples of its bounding box at the regular sqrt(n) x sqrt(n) grid inside
  each pixel (the pixel centre for n = 1): screen-space barycentrics in float64, *not*
  snapped, covered when all three are > 0 (exact-edge ties are not modelled: the comparison
  excludes samples near edges); front faces run counter-clockwise on screen (y up); back
  faces are culled, or lit with the normal flipped when cull_backfaces = false;
- depth test on the camera-space depth d (1/d is exactly linear on screen), nearest wins,
  the earlier triangle at equal depth;
- attributes interpolated perspective-correctly (weights l_k / d_k, renormalized) or affinely
  in screen space (weights l_k);
- flat: the formula once per triangle at its centroid with the geometric face normal;
  Gouraud: at the three vertices with their vertex normals, colours interpolated; Phong:
  normal and world position interpolated, the normal renormalized, the formula per sample;
- resolve: box filter of the samples, background under the uncovered share, alpha = covered
  share, all times 2^exposure.

Besides the image it reports, per pixel, what a fair comparison must leave out:
- `edge_distance`: over the pixel's samples, the smallest distance (in pixels) to an edge of
  any triangle (culled or not) that is not clearly hidden there; within a few 1/256 px of an
  edge, shadeline's snapped vertices may legitimately decide coverage the other way;
- `fragile`: some sample's illumination was evaluated near a discontinuity of the formula
  (the spot cone's border, or N.L = 0 where the [N.L > 0] gate cuts a non-zero highlight),
  where float32 and float64 may fall on different sides: within `KNIFE` (float32 rounding)
  plus twice what snapping may shift the evaluation point (Phong shading only; Gouraud and
  flat evaluate at the unsnapped vertices and centroid);
- `ambiguous`: two covering fragments whose depths are closer than float32 rounding plus
  what snapping may change (interpenetrating surfaces, near-coincident ones).
"""
from dataclasses import dataclass
import math

import numpy as np

#: half-width of the band (in cosines) around a discontinuity of the illumination formula
#: that float32 rounding alone may cross
KNIFE = 2e-5
#: relative depth error of float32 (the rest of the depth slack is what snapping may do)
DEPTH_TIE = 1e-5
#: edge distances are exact below this many pixels (larger ones are reported as inf or larger)
EDGE_PAD_PX = 0.25
#: forward-difference step (in sample widths) of the slopes behind the snapping bounds
SLOPE_STEP = 1e-3
#: how far shadeline may move a corner on each axis, in sample widths (snapped to 1/256)
SNAP = 1.0 / 512.0


@dataclass
class ReferenceImage:
    rgba: np.ndarray            # (H, W, 4) float64, exposure applied, background under it
    depth: np.ndarray           # (H, W) camera depth of the pixel's nearest sample (inf: none)
    normal: np.ndarray          # (H, W, 3) the shading normal of that sample (0: none)
    position: np.ndarray        # (H, W, 3) its interpolated world position (0: none)
    fragments: np.ndarray       # (H, W) int: triangles (not culled) covering the pixel centre
    edge_distance: np.ndarray   # (H, W) px, see the module docstring
    centre_edge_distance: np.ndarray  # (H, W) px: pixel centre to the nearest edge of any
    #                                   triangle, hidden or not (for `fragments`)
    fragile: np.ndarray         # (H, W) bool
    ambiguous: np.ndarray       # (H, W) bool
    flat: np.ndarray            # (H, W) bool: every covered sample's triangle is flat-shaded
    covered_samples: np.ndarray  # (H, W) int: samples covered in the pixel
    samples: int
    # First-order bounds on what snapping the corners to 1/256 sample may change (the
    # rasterizer does; the reference does not): slope x 1/512 sample per axis.
    color_bound: np.ndarray     # (H, W) on each channel of rgba, exposure included
    normal_bound: np.ndarray    # (H, W) on each component of `normal`
    depth_bound: np.ndarray     # (H, W) on `depth`

    def uncertain(self, margin_px):
        """Pixels to leave out of an exact comparison."""
        return (self.edge_distance < margin_px) | self.fragile | self.ambiguous


# Illumination ---------------------------------------------------------------------------------
def _unit(v):
    length = np.linalg.norm(v, axis=-1, keepdims=True)
    return v / np.where(length > 0, length, 1.0)


def illuminate(N, P, V, material, lights, ambient):
    """The contract's formula, vectorized: N, P, V (k, 3) float64 (N and V unit). Returns the
    colours (k, 3) and `knife` (k,): how far (in cosines) each point is from the nearest
    discontinuity of the formula (inf where there is none)."""
    m = material
    N, P, V = (np.atleast_2d(np.asarray(a, dtype=np.float64)) for a in (N, P, V))
    k = len(N)
    color = np.asarray(m.color, dtype=np.float64)
    spec_color = np.asarray(m.specular_color, dtype=np.float64)
    out = np.tile(np.asarray(m.emission, dtype=np.float64)
                  + m.ambient * np.asarray(ambient, dtype=np.float64) * color, (k, 1))
    knife = np.full(k, np.inf)
    for light in lights:
        radiance = np.asarray(light.radiance, dtype=np.float64)
        if light.type == "directional":
            L = np.tile(-np.asarray(light.direction, dtype=np.float64), (k, 1))
            A = np.ones(k)
        elif light.type in ("point", "spot"):
            to = np.asarray(light.position, dtype=np.float64) - P
            d = np.linalg.norm(to, axis=1)
            assert (d > 0).all(), "a light exactly at a shaded point"
            L = to / d[:, None]
            c, lin, q = light.attenuation
            A = 1.0 / (c + lin * d + q * d * d)
            if light.type == "spot":
                cos_axis = -(L @ np.asarray(light.direction, dtype=np.float64))
                cos_cut = math.cos(math.radians(light.cutoff_degrees))
                S = np.where(cos_axis >= cos_cut,
                             np.maximum(cos_axis, 0.0) ** light.exponent, 0.0)
                knife = np.minimum(knife, np.abs(cos_axis - cos_cut))
                A = A * S
        else:
            raise NotImplementedError(f"{light.type} lights are not in the reference")
        n_dot_l = np.sum(N * L, axis=1)
        diffuse = m.diffuse * np.maximum(n_dot_l, 0.0)
        highlight = np.zeros(k)
        if m.specular > 0:
            if m.highlight == "blinn":
                cos_spec = np.sum(N * _unit(L + V), axis=1)
            else:
                R = 2.0 * n_dot_l[:, None] * N - L
                cos_spec = np.sum(R * V, axis=1)
            raw = m.specular * np.maximum(cos_spec, 0.0) ** m.shininess    # 0^0 = 1
            highlight = np.where(n_dot_l > 0, raw, 0.0)
            # The [N.L > 0] gate is a jump where the highlight it cuts is not zero.
            knife = np.minimum(knife, np.where(A * raw > 1e-6, np.abs(n_dot_l), np.inf))
        out += (A[:, None] * radiance) * (diffuse[:, None] * color
                                          + highlight[:, None] * spec_color)
    return out, knife


# Geometry -------------------------------------------------------------------------------------
def rotate_xyz(v, rotate_degrees):
    """Rows v (k, 3) rotated as the contract says: about X, then Y, then Z (M = ... Rz Ry Rx),
    each right-handed: a positive angle about X turns +Y towards +Z, about Y +Z towards +X,
    about Z +X towards +Y."""
    v = np.asarray(v, dtype=np.float64)
    x, y, z = v[:, 0], v[:, 1], v[:, 2]
    ax, ay, az = (math.radians(a) for a in rotate_degrees)
    y, z = math.cos(ax) * y - math.sin(ax) * z, math.sin(ax) * y + math.cos(ax) * z
    z, x = math.cos(ay) * z - math.sin(ay) * x, math.sin(ay) * z + math.cos(ay) * x
    x, y = math.cos(az) * x - math.sin(az) * y, math.sin(az) * x + math.cos(az) * y
    return np.stack([x, y, z], axis=1)


def object_to_world(obj, points, normals):
    """World positions (scale, rotate, translate), unit world normals (the inverse transpose
    of R . S is R . S^-1), and whether the transform mirrors (an odd number of negative
    scale factors: det M < 0)."""
    s = np.asarray(obj.scale, dtype=np.float64)
    world = rotate_xyz(np.asarray(points, dtype=np.float64) * s, obj.rotate_degrees)
    world += np.asarray(obj.translate, dtype=np.float64)
    n = _unit(rotate_xyz(np.asarray(normals, dtype=np.float64) / s, obj.rotate_degrees))
    return world, n, bool(np.prod(np.sign(s)) < 0)


def camera_frame(cam):
    """The camera's right, up and backward unit axes in world space: the camera looks down
    its -Z, so backward runs from look_at to the eye; right = up x backward; the true up =
    backward x right."""
    back = _unit(np.asarray(cam.position, dtype=np.float64)
                 - np.asarray(cam.look_at, dtype=np.float64))
    right = _unit(np.cross(np.asarray(cam.up, dtype=np.float64), back))
    return right, np.cross(back, right), back


def to_camera(cam, positions):
    """World points (k, 3) in camera coordinates (right, up, backward: depth = -z)."""
    right, up, back = camera_frame(cam)
    rel = np.asarray(positions, dtype=np.float64) - np.asarray(cam.position, dtype=np.float64)
    return np.stack([rel @ right, rel @ up, rel @ back], axis=1)


def world_geometry(scene, meshes):
    """World positions (V, 3), unit world vertex normals (V, 3), faces (F, 3) wound
    counter-clockwise seen from the front, per-face material names and shading modes."""
    positions, normals, faces, materials, modes = [], [], [], [], []
    offset = 0
    for obj, (p, f, n) in zip(scene.objects, meshes):
        world, world_normals, mirrored = object_to_world(obj, p, n)
        positions.append(world)
        normals.append(world_normals)
        f = np.asarray(f, dtype=np.int64)
        if mirrored:
            f = f[:, [0, 2, 1]]             # a mirror turns the winding inside out: undo it
        faces.append(f + offset)
        materials += [obj.material] * len(f)
        modes += [scene.shading_of(obj)] * len(f)
        offset += len(p)
    return (np.concatenate(positions), np.concatenate(normals), np.concatenate(faces),
            materials, modes)


def project(scene, positions):
    """World points -> (pixel x, pixel y with row 0 at the top, camera depth d = -z_camera)."""
    cam = scene.camera
    r = scene.render
    pc = to_camera(cam, positions)
    depth = -pc[:, 2]
    f = 1.0 / math.tan(math.radians(cam.fov_y_degrees) / 2.0)
    aspect = r.width / r.height
    x_ndc = f / aspect * pc[:, 0] / depth
    y_ndc = f * pc[:, 1] / depth
    return (x_ndc + 1.0) * 0.5 * r.width, (1.0 - y_ndc) * 0.5 * r.height, depth


def _grid(X, Y, nx, ny, pad):
    """Index ranges and centres (i + 0.5, j + 0.5) of the grid points in the triangle's
    bounding box grown by `pad`, clamped to the nx x ny grid; None when empty."""
    i0 = max(math.floor(X.min() - pad - 0.5), 0)
    i1 = min(math.ceil(X.max() + pad - 0.5), nx - 1)
    j0 = max(math.floor(Y.min() - pad - 0.5), 0)
    j1 = min(math.ceil(Y.max() + pad - 0.5), ny - 1)
    if i0 > i1 or j0 > j1:
        return None
    cx = np.arange(i0, i1 + 1, dtype=np.float64)[None, :] + 0.5
    cy = np.arange(j0, j1 + 1, dtype=np.float64)[:, None] + 0.5
    return (slice(j0, j1 + 1), slice(i0, i1 + 1)), cx, cy


def _barycentrics(X, Y, cx, cy):
    """Screen-space barycentrics (3, h, w) of the points, and twice the signed area (y down)."""
    area2 = (X[1] - X[0]) * (Y[2] - Y[0]) - (Y[1] - Y[0]) * (X[2] - X[0])
    ls = []
    for a, b in ((1, 2), (2, 0), (0, 1)):
        ls.append(((X[a] - cx) * (Y[b] - cy) - (Y[a] - cy) * (X[b] - cx)) / area2)
    return np.stack(ls), area2


def _barycentric_gradient(X, Y, area2):
    """d(lambda_k)/dx and d(lambda_k)/dy (per grid step), constant over the triangle."""
    return (np.array([Y[1] - Y[2], Y[2] - Y[0], Y[0] - Y[1]]) / area2,
            np.array([X[2] - X[1], X[0] - X[2], X[1] - X[0]]) / area2)


def _depth_slack(X, Y, d, area2, dd):
    """How far shadeline's depth may be from the depths dd: float32 (DEPTH_TIE), and
    snapping: 1/d is linear on screen, so moving the corners by SNAP per axis moves it by at
    most |d(1/d)/dx| + |d(1/d)/dy| times SNAP (exactly, to first order), times d^2 for d;
    twice that, for slack."""
    gx, gy = _barycentric_gradient(X, Y, area2)
    inv_slope = abs((1.0 / d) @ gx) + abs((1.0 / d) @ gy)
    return DEPTH_TIE * dd + 2.0 * SNAP * inv_slope * dd * dd


def _segment_distance(ax, ay, bx, by, cx, cy):
    dx, dy = bx - ax, by - ay
    length2 = dx * dx + dy * dy
    t = np.clip(((cx - ax) * dx + (cy - ay) * dy) / length2, 0.0, 1.0) if length2 > 0 else 0.0
    return np.hypot(cx - (ax + t * dx), cy - (ay + t * dy))


# The renderer ---------------------------------------------------------------------------------
def render(scene, meshes):
    r = scene.render
    cam = scene.camera
    assert not any(l.shadows or l.type == "area" for l in scene.lights)
    assert all(m.opacity == 1.0 and m.fresnel == "none" for m in scene.materials.values())
    assert scene.fog is None
    s = int(round(math.sqrt(r.samples)))
    assert s * s == r.samples
    W, H = r.width, r.height
    ws, hs = W * s, H * s
    eye = np.asarray(cam.position, dtype=np.float64)
    ambient = np.asarray(scene.ambient.color, dtype=np.float64) * scene.ambient.intensity
    two_sided = not r.cull_backfaces

    P, N, F, face_material, face_mode = world_geometry(scene, meshes)
    px, py, depth = project(scene, P)
    used = np.unique(F)
    assert (depth[used] > cam.near).all() and (depth[used] < cam.far).all(), \
        "the reference draws only triangles entirely between the near and far planes"

    # Gouraud: the formula at each vertex, for the front (and the flipped back) normal.
    vertex_color = {}
    vertex_knife = {}
    vmat = {}
    for f, name, mode in zip(F, face_material, face_mode):
        if mode == "gouraud":
            for v in f:
                vmat.setdefault(int(v), name)
    for side, sign in ((0, 1.0), (1, -1.0)):
        vc = np.zeros_like(P)
        vf = np.full(len(P), np.inf)
        for name in set(vmat.values()):
            idx = np.array([v for v, nm in vmat.items() if nm == name], dtype=np.int64)
            c, fr = illuminate(sign * N[idx], P[idx], _unit(eye - P[idx]),
                               scene.materials[name], scene.lights, ambient)
            vc[idx], vf[idx] = c, fr
        vertex_color[side], vertex_knife[side] = vc, vf

    zbuf = np.full((hs, ws), np.inf)
    zslack = np.zeros((hs, ws))            # how far the nearest depth may move
    zreach = np.full((hs, ws), np.inf)     # min over the other fragments of depth - slack
    color = np.zeros((hs, ws, 3))
    normal = np.zeros((hs, ws, 3))
    position = np.zeros((hs, ws, 3))
    fragile = np.zeros((hs, ws), dtype=bool)
    flat = np.zeros((hs, ws), dtype=bool)
    fragments = np.zeros((H, W), dtype=np.int64)
    color_slope = np.zeros((hs, ws))
    normal_slope = np.zeros((hs, ws))
    depth_slope = np.zeros((hs, ws))

    for f, name, mode in zip(F, face_material, face_mode):
        material = scene.materials[name]
        X, Y, d = px[f] * s, py[f] * s, depth[f]
        area2 = (X[1] - X[0]) * (Y[2] - Y[0]) - (Y[1] - Y[0]) * (X[2] - X[0])
        if area2 == 0:
            continue
        back = area2 > 0                    # clockwise on the y-down screen: seen from behind
        # The same from the 3D geometry: the right-hand normal points away from the eye.
        n3 = np.cross(P[f[1]] - P[f[0]], P[f[2]] - P[f[0]])
        facing = n3 @ (eye - P[f[0]])
        if abs(facing) > 1e-9 * np.linalg.norm(n3) * np.linalg.norm(eye - P[f[0]]):
            assert back == (facing < 0), "screen winding disagrees with the 3D orientation"
        if back and not two_sided:
            continue
        sign = -1.0 if back else 1.0
        # Fragments at the pixel centres (whatever the sample count).
        g = _grid(px[f], py[f], W, H, 0.0)
        if g is not None:
            region, cx, cy = g
            lam, _ = _barycentrics(px[f], py[f], cx, cy)
            fragments[region] += (lam > 0).all(axis=0)
        g = _grid(X, Y, ws, hs, 0.0)
        if g is None:
            continue
        region, cx, cy = g
        lam, _ = _barycentrics(X, Y, cx, cy)
        cov = (lam > 0).all(axis=0)
        if not cov.any():
            continue
        inv_d = np.tensordot(1.0 / d, lam, axes=1)      # 1/d is linear on screen
        dd = 1.0 / np.where(cov, inv_d, 1.0)
        dlam_dx, dlam_dy = _barycentric_gradient(X, Y, area2)
        slack = _depth_slack(X, Y, d, area2, dd)
        zb, zs, z2 = zbuf[region], zslack[region], zreach[region]
        win = cov & (dd < zb)
        z2[:] = np.where(win, np.minimum(z2, zb - zs),
                         np.where(cov, np.minimum(z2, dd - slack), z2))
        zb[:] = np.where(win, dd, zb)
        zs[:] = np.where(win, slack, zs)
        if not win.any():
            continue
        lw = lam[:, win].T                                # (k, 3) screen weights

        def weights(lw):
            """Attribute weights: perspective-correct through 1/d, or the screen weights."""
            if not r.perspective_correct:
                return lw
            b = lw / d
            return b / b.sum(axis=1, keepdims=True)

        def evaluate(lw):
            """Colour, knife distance, shading normal and depth at screen weights lw."""
            inv = lw @ (1.0 / d)
            b = weights(lw)
            if mode == "flat":
                centroid = P[f].mean(axis=0)
                n_face = sign * _unit(n3)
                c, fr = illuminate(n_face[None], centroid[None], _unit(eye - centroid)[None],
                                   material, scene.lights, ambient)
                k = len(b)
                return (np.repeat(c, k, axis=0), np.repeat(fr, k),
                        np.repeat(n_face[None], k, axis=0), 1.0 / inv)
            nrm = sign * _unit(b @ N[f])
            if mode == "gouraud":
                side = 1 if back else 0
                return (b @ vertex_color[side][f], np.repeat(vertex_knife[side][f].min(), len(b)),
                        nrm, 1.0 / inv)
            pos = b @ P[f]
            col, fr = illuminate(nrm, pos, _unit(eye - pos), material, scene.lights, ambient)
            return col, fr, nrm, 1.0 / inv

        col, knife, nrm, dd_win = evaluate(lw)
        # Slopes per sample width, |d/dx| + |d/dy| by forward differences: snapping each corner
        # by up to 1/512 sample per axis changes a value by at most slope / 512 (first order).
        col_slope = np.zeros(len(lw))
        nrm_slope = np.zeros(len(lw))
        dep_slope = np.zeros(len(lw))
        knife_slope = np.zeros(len(lw))
        for step in (dlam_dx, dlam_dy):
            c2, k2, n2, d2 = evaluate(lw + SLOPE_STEP * step)
            with np.errstate(invalid="ignore"):
                knife_slope += np.nan_to_num(np.abs(k2 - knife), posinf=0.0) / SLOPE_STEP
            col_slope += np.abs(c2 - col).max(axis=1) / SLOPE_STEP
            nrm_slope += np.abs(n2 - nrm).max(axis=1) / SLOPE_STEP
            dep_slope += np.abs(d2 - dd_win) / SLOPE_STEP
        color[region][win] = col
        position[region][win] = weights(lw) @ P[f]
        normal[region][win] = nrm
        fragile[region][win] = knife < KNIFE + 2.0 * knife_slope * SNAP
        flat[region][win] = mode == "flat"
        color_slope[region][win] = col_slope
        normal_slope[region][win] = nrm_slope
        depth_slope[region][win] = dep_slope

    # Distances to the edges of every triangle not clearly hidden behind the visible surface.
    edge = np.full((hs, ws), np.inf)
    centre_edge = np.full((H, W), np.inf)
    for f in F:
        X, Y, d = px[f] * s, py[f] * s, depth[f]
        g = _grid(X, Y, ws, hs, EDGE_PAD_PX * s)
        if g is None:
            continue
        region, cx, cy = g
        dist = np.minimum.reduce([_segment_distance(X[a], Y[a], X[b], Y[b], cx, cy)
                                  for a, b in ((0, 1), (1, 2), (2, 0))]) / s
        lam, area2 = _barycentrics(X, Y, cx, cy)
        if area2 != 0:
            # Hidden: farther than the visible surface even after both move by their slack.
            inv_d = np.tensordot(1.0 / d, lam, axes=1)     # extrapolated beyond the edges
            with np.errstate(divide="ignore"):
                dd = np.where(inv_d > 0, 1.0 / inv_d, 0.0)
            hidden = dd - _depth_slack(X, Y, d, area2, dd) > zbuf[region] + zslack[region]
            dist = np.where(hidden, np.inf, dist)
        edge[region] = np.minimum(edge[region], dist)
        # At the pixel centres, hidden or not: every triangle counts in `fragments`.
        g = _grid(px[f], py[f], W, H, EDGE_PAD_PX)
        if g is not None:
            region, cx, cy = g
            dist = np.minimum.reduce([_segment_distance(px[f][a], py[f][a], px[f][b], py[f][b],
                                                        cx, cy)
                                      for a, b in ((0, 1), (1, 2), (2, 0))])
            centre_edge[region] = np.minimum(centre_edge[region], dist)

    # Resolve.
    def per_pixel(a):
        return a.reshape(H, s, W, s, *a.shape[2:])

    covered = np.isfinite(zbuf)
    count = per_pixel(covered).sum(axis=(1, 3))
    n = float(s * s)
    gain = 2.0 ** r.exposure
    background = np.asarray(r.background, dtype=np.float64)
    rgb = (per_pixel(np.where(covered[..., None], color, 0.0)).sum(axis=(1, 3))
           + (n - count)[..., None] * background) / n * gain
    rgba = np.concatenate([rgb, (count / n)[..., None]], axis=-1)
    # Depth and normal of each pixel's nearest sample (the first in row order at a tie).
    zs = per_pixel(zbuf).transpose(0, 2, 1, 3).reshape(H, W, s * s)
    ns = per_pixel(normal).transpose(0, 2, 1, 3, 4).reshape(H, W, s * s, 3)
    best = np.argmin(zs, axis=2)
    px_depth = np.take_along_axis(zs, best[..., None], axis=2)[..., 0]
    px_normal = np.take_along_axis(ns, best[..., None, None], axis=2)[:, :, 0]
    ps = per_pixel(position).transpose(0, 2, 1, 3, 4).reshape(H, W, s * s, 3)
    px_position = np.take_along_axis(ps, best[..., None, None], axis=2)[:, :, 0]

    def nearest(a):
        return np.take_along_axis(per_pixel(a).transpose(0, 2, 1, 3).reshape(H, W, s * s),
                                  best[..., None], axis=2)[..., 0]
    ambiguous = covered & (zreach <= zbuf + zslack)
    flat_px = per_pixel(flat | ~covered).all(axis=(1, 3))
    return ReferenceImage(
        rgba=rgba, depth=px_depth, normal=px_normal, position=px_position, fragments=fragments,
        edge_distance=per_pixel(edge).min(axis=(1, 3)), centre_edge_distance=centre_edge,
        fragile=per_pixel(fragile & covered).any(axis=(1, 3)),
        ambiguous=per_pixel(ambiguous).any(axis=(1, 3)),
        flat=flat_px, covered_samples=count, samples=s * s,
        color_bound=per_pixel(color_slope).sum(axis=(1, 3)) * SNAP / n * gain,
        normal_bound=nearest(normal_slope) * SNAP,
        depth_bound=nearest(depth_slope) * SNAP)
