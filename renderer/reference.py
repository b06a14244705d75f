"""Exact reference images: the analytic ray caster, and reading a user's reference image.

`render_analytic(scene)` is the image every polygonal render of a scene of spheres and planes
converges to. It intersects one ray per sample with the exact surfaces and evaluates the
contract's illumination formula in float64 with the exact normal, under the renderer's own
conventions, so that the two images can be compared pixel for pixel:

- camera: OpenGL's look-at and perspective (the vertical field of view, aspect = width /
  height); a sample (x, y) of the sqrt(n) x sqrt(n) grid has
  its centre at (x + 0.5, y + 0.5) in sample units, row 0 at the top;
- clipping: a surface point counts when its depth along the view axis lies in [near, far];
- faces: a point is front-facing when its outward normal (the inverse transpose of the object
  transform applied to the object normal, as `pack` does) points against the ray. With
  `cull_backfaces` a back-facing point is skipped (the ray goes on); without it, it is lit
  with its normal flipped towards the viewer;
- depth: the nearest point wins; at equal depth the earlier object keeps the sample;
- resolve: each pixel is the box-filtered mean of its samples, the background under the
  uncovered share, times 2^exposure; alpha is the covered share (not exposed).

The object transform (M = T . Rz . Ry . Rx . S) and the look-at frame are written here from
SCENE_FORMAT.md's text, sharing no code with `transform.py` (which the renderer uses): a bug
in one is a disagreement between the two, not an agreement.

Shapes: `sphere` and `icosphere` primitives (a sphere of `radius`, translated, rotated and
scaled by the same factor on every axis; a mirroring scale of equal magnitude is the same
sphere) and `plane` primitives (the size x size square in XZ facing +Y, under any object
transform: scale first, so it stays a flat rectangle). Anything else is refused with an
`AnalyticUnsupported` error naming the object's key path. The shading mode, tessellation and
`perspective_correct` do not matter here: this is what every mode converges to.

Environment and reflection: the background where no surface is is the [environment] along
the sample's ray (`environment_radiance`, unless [render] background is set); a material's
reflectivity adds k_r F(theta_v) E(R_v) specular_color with E traced exactly — a ray along
R_v against the other objects (one bounce: what it meets is lit, not fogged, and does not
reflect), the environment (else the background colour) where it meets none.

Effects: Fresnel weights (written from the textbook equations, complex arithmetic for
conductors), spot lights, area lights (the contract's grid of point samples), anisotropic
highlights (the contract's exponent, the tangent from the exact normal), light profiles (the
candela table at the exact angles, profile.Profile.factor), fog, and
transparent surfaces (composited far to near over the nearest opaque point, alpha
accumulated the same way) are evaluated exactly. Shadows are exact hard shadows: a ray from
the point to each light (sample) that meets any object, from either side, removes that
light's diffuse and specular terms; the renderer's shadow maps approximate this.
"""
import math

import numpy as np

from .errors import SceneError, ShadelineError

ANALYTIC_PRIMITIVES = ("sphere", "icosphere", "plane")
#: samples per chunk of the vectorized ray cast (bounds the memory: ~1 KiB per sample)
CHUNK_SAMPLES = 1 << 18
_TINY = 1e-30
_UNIFORM = 1e-9            # relative tolerance for "the same scale on every axis"


class AnalyticUnsupported(SceneError):
    """A scene the analytic reference cannot draw exactly (names the object's key path)."""


class ReferenceImageError(ShadelineError):
    """A reference image that cannot be read or does not match the render."""


# -------------------------------------------------------------------------------------------
# Which scenes the analytic reference can draw

def analytic_problem(scene):
    """None when the analytic reference can draw `scene`, else the AnalyticUnsupported error
    saying why (the first object it cannot draw)."""
    for obj in scene.objects:
        if obj.primitive not in ANALYTIC_PRIMITIVES:
            what = f"primitive {obj.primitive!r}" if obj.primitive else "a mesh file"
            key = f"{obj.key_path}.primitive" if obj.primitive else f"{obj.key_path}.mesh"
            return AnalyticUnsupported(
                scene.path, key, f"the analytic reference draws only spheres, icospheres and "
                f"planes, not {what} (use --reference converged)")
        if obj.primitive != "plane":
            mags = [abs(s) for s in obj.scale]
            if max(mags) - min(mags) > _UNIFORM * max(mags):
                return AnalyticUnsupported(
                    scene.path, f"{obj.key_path}.scale", "the analytic reference needs a "
                    f"uniform scale on a sphere (an ellipsoid is not a sphere), got "
                    f"{list(obj.scale)} (use --reference converged)")
    return None


def analytic_supported(scene):
    return analytic_problem(scene) is None


# -------------------------------------------------------------------------------------------
# The contract's transforms, written independently of transform.py

def _turn(v, axis, degrees):
    """Rows v (k, 3) turned by `degrees` about the unit `axis`, right-handed (Rodrigues:
    v cos t + (a x v) sin t + a (a . v)(1 - cos t))."""
    a = np.asarray(axis, dtype=np.float64)
    t = math.radians(degrees)
    return (v * math.cos(t) + np.cross(a, v) * math.sin(t)
            + np.outer(v @ a, a) * (1.0 - math.cos(t)))


def _rotate(obj, v):
    """The contract's rotation: about the world X axis first, then Y, then Z (Rz . Ry . Rx)."""
    v = np.atleast_2d(np.asarray(v, dtype=np.float64))
    for axis, degrees in zip(np.eye(3), obj.rotate_degrees):
        v = _turn(v, axis, degrees)
    return v


def _world_vector(obj, v):
    """An object-space direction through R . S (no translation)."""
    return _rotate(obj, np.asarray(v, dtype=np.float64) * np.asarray(obj.scale, dtype=np.float64))


def _world_normal(obj, n):
    """An object-space normal through the inverse transpose of R . S, which is R . S^-1."""
    return _rotate(obj, np.asarray(n, dtype=np.float64) / np.asarray(obj.scale, dtype=np.float64))


def _object_normal(obj, n):
    """A world normal back in object space: the inverse of R . S^-1 is S . R^-1 (the
    rotations undone in reverse order), made unit."""
    v = np.atleast_2d(np.asarray(n, dtype=np.float64))
    for axis, degrees in reversed(list(zip(np.eye(3), obj.rotate_degrees))):
        v = _turn(v, axis, -degrees)
    v = v * np.asarray(obj.scale, dtype=np.float64)
    return v / np.linalg.norm(v, axis=1, keepdims=True)


def _projected(a, n):
    """Rows a (k, 3) made normal to the unit rows n and unit: a - (a.n) n, normalized (zero
    rows where that has no length), and that length."""
    t = a - np.einsum("ij,ij->i", a, n)[:, None] * n
    length = np.linalg.norm(t, axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(length[:, None] > 0.0, t / length[:, None], 0.0), length


def tangents(obj, n_world):
    """The unit world tangents T at points of `obj` with outward unit world normals
    n_world (k, 3), from its `tangent` as SCENE_FORMAT.md words it, in object space: an axis
    a gives normalize(a - (a.N) N), "radial" normalize(Y x N); where that is parallel to N
    (below 1e-6), normalize(Z - (Z.N) N), then X. Taken to world space as a tangent vector
    (R . S) and made normal to the world normal again."""
    n_obj = _object_normal(obj, n_world)
    k = len(n_obj)
    if obj.tangent == "radial":
        t = np.cross(np.broadcast_to([0.0, 1.0, 0.0], (k, 3)), n_obj)
        length = np.linalg.norm(t, axis=1)
        with np.errstate(divide="ignore", invalid="ignore"):
            t = np.where(length[:, None] > 0.0, t / length[:, None], 0.0)
    elif obj.tangent == "uv":
        raise ValueError('the analytic reference has no texture coordinates (tangent = "uv")')
    else:
        a = np.asarray(obj.tangent, dtype=np.float64)
        t, length = _projected(np.broadcast_to(a / np.linalg.norm(a), (k, 3)), n_obj)
    for fallback in ((0.0, 0.0, 1.0), (1.0, 0.0, 0.0)):
        parallel = length <= 1e-6
        if not parallel.any():
            break
        t_f, length_f = _projected(np.broadcast_to(fallback, (k, 3)), n_obj)
        t = np.where(parallel[:, None], t_f, t)
        length = np.where(parallel, length_f, length)
    world, _ = _projected(_world_vector(obj, t), np.asarray(n_world, dtype=np.float64))
    return world


def _camera_axes(cam):
    """The camera's right, up and backward unit axes in world space: it looks down its -Z
    towards look_at, its up is the given up made perpendicular to the view (Gram-Schmidt),
    and right = up x backward (a right-handed frame)."""
    eye = np.asarray(cam.position, dtype=np.float64)
    back = eye - np.asarray(cam.look_at, dtype=np.float64)
    back /= np.linalg.norm(back)
    up = np.asarray(cam.up, dtype=np.float64)
    up = up - (up @ back) * back
    up /= np.linalg.norm(up)
    return np.cross(up, back), up, back


# -------------------------------------------------------------------------------------------
# The ray cast

def _camera_rays(scene, per_axis, y0, y1):
    """World-space ray directions (n, 3) of the samples of pixel rows [y0, y1), row-major,
    scaled so that their component along the view axis is 1 (t is then the depth)."""
    r, cam = scene.render, scene.camera
    ws, hs = r.width * per_axis, r.height * per_axis
    tan_half = math.tan(math.radians(cam.fov_y_degrees) / 2.0)
    aspect = r.width / r.height
    sy = np.arange(y0 * per_axis, y1 * per_axis, dtype=np.float64)
    sx = np.arange(ws, dtype=np.float64)
    ndc_x = 2.0 * (sx + 0.5) / ws - 1.0
    ndc_y = 1.0 - 2.0 * (sy + 0.5) / hs
    cx = np.broadcast_to(ndc_x[None, :] * aspect * tan_half, (len(sy), ws)).ravel()
    cy = np.broadcast_to(ndc_y[:, None] * tan_half, (len(sy), ws)).ravel()
    right, up, back = _camera_axes(cam)
    # camera-space direction (cx, cy, -1) in world space
    return cx[:, None] * right + cy[:, None] * up - back


class _Sphere:
    def __init__(self, obj):
        self.centre = np.asarray(obj.translate, dtype=np.float64)   # M applied to the origin
        self.radius = obj.params["radius"] * abs(obj.scale[0])

    def roots(self, origin, d):
        """Both ray parameters (t_near, t_far) of each ray origin + t d (inf where missed;
        a tangent ray misses)."""
        oc = origin - self.centre
        a = np.einsum("ij,ij->i", d, d)
        b = np.einsum("ij,ij->i", d, oc) if oc.ndim == 2 else d @ oc
        c = (np.einsum("ij,ij->i", oc, oc) if oc.ndim == 2 else oc @ oc) - self.radius ** 2
        disc = b * b - a * c
        hit = disc > 0.0
        root = np.sqrt(np.where(hit, disc, 0.0))
        # Numerically stable: q = -(b + sign(b) root); the roots are q / a and c / q.
        q = -(b + np.copysign(root, b))
        with np.errstate(divide="ignore", invalid="ignore"):
            t_a = q / a
            t_b = np.where(q != 0.0, c / q, t_a)
        return (np.where(hit, np.minimum(t_a, t_b), np.inf),
                np.where(hit, np.maximum(t_a, t_b), np.inf))

    def candidates(self, eye, d):
        """[(t, back)]: entering the sphere is front-facing, leaving it back-facing."""
        t_near, t_far = self.roots(eye, d)
        return [(t_near, np.zeros(len(d), dtype=bool)), (t_far, np.ones(len(d), dtype=bool))]

    def normal(self, p):
        n = (p - self.centre) / self.radius
        return n / np.linalg.norm(n, axis=1, keepdims=True)


class _Plane:
    def __init__(self, obj):
        # The square's centre, the world images of its object X and Z axes, and its normal.
        self.centre = np.asarray(obj.translate, dtype=np.float64)
        u = _world_vector(obj, (1.0, 0.0, 0.0))[0]
        w = _world_vector(obj, (0.0, 0.0, 1.0))[0]
        self.to_x, self.to_z = u / (u @ u), w / (w @ w)     # world offset -> object x, z
        n = _world_normal(obj, (0.0, 1.0, 0.0))[0]
        self.unit_normal = n / np.linalg.norm(n)
        self.half = obj.params["size"] / 2.0

    def hit(self, origin, d):
        """Ray parameter of the hit with the square, inf where missed (edge-on misses)."""
        rel = origin - self.centre
        d_n = d @ self.unit_normal
        with np.errstate(divide="ignore", invalid="ignore"):
            t = -(rel @ self.unit_normal) / d_n
            at = rel + t[:, None] * d
        px, pz = at @ self.to_x, at @ self.to_z
        inside = np.isfinite(t) & (np.abs(px) <= self.half) & (np.abs(pz) <= self.half)
        return np.where(inside & (d_n != 0.0), t, np.inf)

    def candidates(self, eye, d):
        return [(self.hit(eye, d), d @ self.unit_normal > 0.0)]

    def normal(self, p):
        return np.broadcast_to(self.unit_normal, p.shape).copy()


def _shape(obj):
    return _Plane(obj) if obj.primitive == "plane" else _Sphere(obj)


class _LightSample:
    """A point, spot or directional light, or one sample of an area light."""

    def __init__(self, light, position=None, radiance=None):
        self.type = "area" if light.type == "area" else light.type
        self.position = np.asarray(position if position is not None else
                                   (light.position or (0, 0, 0)), dtype=np.float64)
        self.radiance = np.asarray(radiance if radiance is not None else light.radiance,
                                   dtype=np.float64)
        self.attenuation = light.attenuation
        self.shadows = light.shadows
        if light.type == "area":
            e = np.cross(light.edge1, light.edge2)
            self.direction = e / np.linalg.norm(e)       # the side it emits on
        else:
            self.direction = (np.asarray(light.direction, dtype=np.float64)
                              if light.direction is not None else None)
        self.cos_cutoff = math.cos(math.radians(light.cutoff_degrees))
        self.exponent = light.exponent
        self.profile = None
        if getattr(light, "profile", None) is not None:
            # The candela table and its frame: front made normal to up, side = front x up.
            from .profile import load
            self.profile = load(light.profile)
            self.up = np.asarray(light.profile_up, dtype=np.float64)
            front = np.asarray(light.profile_front, dtype=np.float64)
            front = front - np.dot(front, self.up) * self.up
            self.front = front / np.linalg.norm(front)
            self.side = np.cross(self.front, self.up)

    def profile_factor(self, d):
        """The profile's table in the unit directions d (k, 3) from the light (1 without
        one): vertical angle acos(d.up) (as atan2(|d x up|, d.up), exact at the poles too),
        horizontal atan2(d.side, d.front), in degrees."""
        if self.profile is None:
            return np.ones(len(d))
        gamma = np.degrees(np.arctan2(np.linalg.norm(np.cross(d, self.up), axis=1),
                                      d @ self.up))
        phi = np.degrees(np.arctan2(d @ self.side, d @ self.front)) % 360.0
        return self.profile.factor(gamma, phi)


def light_samples(lights):
    """Every light as point-like samples: an area light becomes `samples` point lights at
    the centres of a sqrt(n) x sqrt(n) grid of cells, each carrying Il / samples."""
    out = []
    for light in lights:
        if light.type != "area":
            out.append(_LightSample(light))
            continue
        k = math.isqrt(light.samples)
        corner, e1, e2 = (np.asarray(v, dtype=np.float64)
                          for v in (light.position, light.edge1, light.edge2))
        radiance = np.asarray(light.radiance, dtype=np.float64) / (k * k)
        for i in range(k):
            for j in range(k):
                p = corner + (i + 0.5) / k * e1 + (j + 0.5) / k * e2
                out.append(_LightSample(light, p, radiance))
    return out


def fresnel(model, cos_i, ior, k):
    """F(theta) for light arriving from air, float64, written from the textbook forms: 1;
    Schlick's approximation; the exact unpolarized Fresnel equations for a dielectric of
    index ior (1 under total internal reflection); the same with the complex index ior + i k
    for a conductor (complex arithmetic)."""
    c = np.clip(cos_i, 0.0, 1.0)
    if model == "none":
        return np.ones_like(c)
    if model == "schlick":
        f0 = ((ior - 1.0) / (ior + 1.0)) ** 2
        return f0 + (1.0 - f0) * (1.0 - c) ** 5
    eta = complex(ior, k if model == "conductor" else 0.0)
    sin2 = 1.0 - c * c
    cos_t = np.sqrt(1.0 - sin2 / (eta * eta) + 0j)
    rs = (c - eta * cos_t) / (c + eta * cos_t)
    rp = (eta * c - cos_t) / (eta * c + cos_t)
    f = 0.5 * (np.abs(rs) ** 2 + np.abs(rp) ** 2)
    if model == "dielectric":
        f = np.where(sin2 / (ior * ior) >= 1.0, 1.0, f)
    return f


def _shadow_eps(p):
    return 1e-7 * (1.0 + np.linalg.norm(p, axis=1))


def _blocked(shapes, p, L, dist):
    """Whether the segment from each point p along unit L, up to dist, meets any surface
    (both sides of every object; a hit within a hair of p is the surface itself)."""
    eps = _shadow_eps(p)
    limit = dist - eps
    blocked = np.zeros(len(p), dtype=bool)
    for shape in shapes:
        if isinstance(shape, _Sphere):
            t_near, t_far = shape.roots(p, L)
            blocked |= ((t_near > eps) & (t_near < limit)) | ((t_far > eps) & (t_far < limit))
        else:
            t = shape.hit(p, L)
            blocked |= (t > eps) & (t < limit)
    return blocked


def anisotropic_exponent(n, t, h, n_u, n_v):
    """The Ashikhmin-Shirley exponent as SCENE_FORMAT.md writes it: e = (n_u (H.T)^2 +
    n_v (H.B)^2) / (1 - (N.H)^2), B = N x T; (n_u + n_v) / 2 where N.H = 1. Rows (k, 3)."""
    b = np.cross(n, t)
    n_h = np.einsum("ij,ij->i", n, h)
    denominator = 1.0 - n_h * n_h
    numerator = (n_u * np.einsum("ij,ij->i", h, t) ** 2
                 + n_v * np.einsum("ij,ij->i", h, b) ** 2)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(denominator > 0.0, numerator / denominator, 0.5 * (n_u + n_v))


def illuminate(n, p, v, material, lights, ambient, shapes=None, t=None):
    """The contract's illumination formula in float64, vectorized: unit normals n, points p
    and unit vectors v to the eye, all (k, 3); returns (k, 3). `lights` are Light records
    (area lights are sampled) or `light_samples`; `shapes` the occluders for lights with
    shadows = true (tested exactly, by a ray to the light); `t` the unit tangents (k, 3), for
    an anisotropic highlight. Follows the kernel's guards: a light at the point itself
    shines head-on (L = N), 0^0 = 1."""
    mat = material
    color = np.asarray(mat.color, dtype=np.float64)
    spec_color = np.asarray(mat.specular_color, dtype=np.float64)
    out = np.empty_like(n)
    out[:] = (np.asarray(mat.emission, dtype=np.float64)
              + mat.ambient * np.asarray(ambient, dtype=np.float64) * color)
    if lights and not isinstance(lights[0], _LightSample):
        lights = light_samples(lights)
    for light in lights:
        if light.type == "directional":
            L = np.broadcast_to(-light.direction, n.shape)
            a_s = np.ones(len(n))
            dist = np.full(len(n), np.inf)
        else:
            to = light.position - p
            dist = np.sqrt(np.einsum("ij,ij->i", to, to))
            with np.errstate(divide="ignore", invalid="ignore"):
                L = np.where(dist[:, None] > 0.0, to / dist[:, None], n)
            c, l_, q = light.attenuation
            a_s = 1.0 / np.maximum(c + l_ * dist + q * dist * dist, _TINY)
            if light.type == "spot":
                cos_axis = -(L @ light.direction)
                a_s = np.where(cos_axis >= light.cos_cutoff,
                               a_s * np.maximum(cos_axis, 0.0) ** light.exponent, 0.0)
            elif light.type == "area":
                a_s = a_s * np.maximum(-(L @ light.direction), 0.0)
            a_s = a_s * light.profile_factor(-L)
        n_dot_l = np.einsum("ij,ij->i", n, L)
        lit = (n_dot_l > 0.0) & (a_s != 0.0)
        if light.shadows and shapes and lit.any():
            idx = np.flatnonzero(lit)
            lit[idx[_blocked(shapes, p[idx], np.ascontiguousarray(L[idx]), dist[idx])]] = False
        diffuse = mat.diffuse * np.where(lit, n_dot_l, 0.0)
        highlight = np.zeros(len(n))
        if mat.specular > 0.0:
            exponent = mat.shininess
            if mat.highlight == "anisotropic":
                h = L + v
                length = np.sqrt(np.einsum("ij,ij->i", h, h))
                with np.errstate(divide="ignore", invalid="ignore"):
                    h = np.where(length[:, None] > _TINY, h / length[:, None], 0.0)
                cos_spec = np.einsum("ij,ij->i", n, h)
                exponent = anisotropic_exponent(n, t, h, *mat.exponents)
            elif mat.highlight == "blinn":
                h = L + v
                length = np.sqrt(np.einsum("ij,ij->i", h, h))
                with np.errstate(divide="ignore", invalid="ignore"):
                    h = np.where(length[:, None] > _TINY, h / length[:, None], 0.0)
                cos_spec = np.einsum("ij,ij->i", n, h)
            else:
                r = 2.0 * n_dot_l[:, None] * n - L
                cos_spec = np.einsum("ij,ij->i", r, v)
            weight = mat.specular * fresnel(mat.fresnel, n_dot_l, mat.ior, mat.k)
            highlight = np.where(lit, weight * np.maximum(cos_spec, 0.0) ** exponent, 0.0)
        out += (a_s * lit)[:, None] * light.radiance * (diffuse[:, None] * color
                                                        + highlight[:, None] * spec_color)
    return out


def environment_radiance(scene, d):
    """E(d) for directions d (k, 3) as SCENE_FORMAT.md words it, float64: the [environment]'s
    colour, its gradient (t = (d_y + 1) / 2 of the unit d), or its equirectangular image
    (u = atan2(d_x, -d_z) / 2 pi from -Z towards +X, v = acos(d_y) / pi from +Y; bilinear
    between texel centres, wrapping in u, clamped in v), times intensity; [render]
    background where the scene has no [environment] (what a reflection sees there)."""
    environment = scene.environment
    d = np.asarray(d, dtype=np.float64)
    if environment is None:
        return np.broadcast_to(np.asarray(scene.render.background, float), d.shape).copy()
    i = environment.intensity
    if environment.kind == "color":
        return np.broadcast_to(i * np.asarray(environment.color, float), d.shape).copy()
    length = np.linalg.norm(d, axis=1)
    zero = ~(length > 0.0)
    unit = np.where(zero[:, None], [0.0, 1.0, 0.0], d / np.where(zero, 1.0, length)[:, None])
    if environment.kind == "gradient":
        t = np.clip((unit[:, 1] + 1.0) / 2.0, 0.0, 1.0)[:, None]
        bottom = np.asarray(environment.bottom, float)
        return i * (bottom + t * (np.asarray(environment.top, float) - bottom))
    from .environment import load_image
    image = load_image(environment.image).astype(np.float64)
    h, w = image.shape[:2]
    u = (np.arctan2(unit[:, 0], -unit[:, 2]) / (2.0 * math.pi)) % 1.0
    v = np.arccos(np.clip(unit[:, 1], -1.0, 1.0)) / math.pi
    x, y = u * w - 0.5, v * h - 0.5
    x0, y0 = np.floor(x), np.floor(y)
    fx, fy = (x - x0)[:, None], (y - y0)[:, None]
    i0 = x0.astype(np.int64) % w
    i1 = (i0 + 1) % w
    j0 = np.clip(y0.astype(np.int64), 0, h - 1)
    j1 = np.clip(y0.astype(np.int64) + 1, 0, h - 1)
    top = image[j0, i0] * (1 - fx) + image[j0, i1] * fx
    low = image[j1, i0] * (1 - fx) + image[j1, i1] * fx
    return i * (top * (1 - fy) + low * fy)


def fog_factor(fog, distance):
    """OpenGL's fog factor at eye distance d, clamped to [0, 1]."""
    if fog.mode == "linear":
        f = (fog.end - distance) / (fog.end - fog.start)
    elif fog.mode == "exp":
        f = np.exp(-fog.density * distance)
    else:
        f = np.exp(-(fog.density * distance) ** 2)
    return np.clip(f, 0.0, 1.0)


def _cast(scene, shapes, materials, lights, ambient, origin, d, t_min, t_max, exclude):
    """The surfaces along rays origin + t d (t in [t_min, t_max]; `origin` one point or one
    per ray), object `exclude` left out: (colour over black (k, 3), alpha (k,)), the nearest
    opaque point shaded and the transparent ones in front of it composited far to near.
    Camera rays (exclude None) are fogged and reflect; reflected rays are one bounce: no
    fog, no further reflection, V towards the ray's origin."""
    r = scene.render
    count = len(d)
    camera = exclude is None
    ts, backs, owners = [], [], []
    for i, shape in enumerate(shapes):
        if i == exclude:
            continue
        for t, back in shape.candidates(origin, d):
            ok = (t >= t_min) & (t <= t_max)
            if r.cull_backfaces:
                ok &= ~back
            ts.append(np.where(ok, t, np.inf))
            backs.append(back)
            owners.append(i)
    opaque = [materials[i].opacity >= 1.0 for i in owners]
    colour = np.zeros((count, 3))
    alpha = np.zeros(count)

    def shade(k, sel):
        i = owners[k]
        start = origin if np.ndim(origin) == 1 else origin[sel]
        p = start + ts[k][sel, None] * d[sel]
        normal = shapes[i].normal(p)
        t = (tangents(scene.objects[i], normal)
             if materials[i].highlight == "anisotropic" else None)
        normal[backs[k][sel]] *= -1.0        # two-sided: towards the viewer
        to_eye = start - p
        dist = np.linalg.norm(to_eye, axis=1)
        v = to_eye / np.maximum(dist, _TINY)[:, None]
        c = illuminate(normal, p, v, materials[i], lights, ambient, shapes, t)
        if camera and materials[i].reflectivity > 0 and max(materials[i].specular_color) > 0:
            c = c + reflection(scene, shapes, materials, lights, ambient, i, normal, p, v)
        if camera and scene.fog is not None:
            f = fog_factor(scene.fog, dist)[:, None]
            c = f * c + (1.0 - f) * np.asarray(scene.fog.color, dtype=np.float64)
        return c

    # The nearest opaque point (strictly nearer wins: the earlier object keeps a tie).
    nearest = np.full(count, np.inf)
    which = np.full(count, -1)
    for k, t in enumerate(ts):
        if opaque[k]:
            nearer = t < nearest
            nearest = np.where(nearer, t, nearest)
            which = np.where(nearer, k, which)
    for k in range(len(ts)):
        sel = np.flatnonzero(which == k)
        if len(sel):
            colour[sel] = shade(k, sel)
            alpha[sel] = 1.0
    # Transparent points in front of it, composited from the farthest to the nearest.
    glass = [k for k in range(len(ts)) if not opaque[k]]
    if glass:
        stack = np.stack([np.where(ts[k] < nearest, ts[k], np.inf) for k in glass])
        order = np.argsort(-np.where(np.isfinite(stack), stack, -np.inf), axis=0,
                           kind="stable")
        for rank in range(len(glass)):
            pick = order[rank]
            for j, k in enumerate(glass):
                sel = np.flatnonzero((pick == j) & np.isfinite(stack[j]))
                if not len(sel):
                    continue
                op = materials[owners[k]].opacity
                colour[sel] = op * shade(k, sel) + (1.0 - op) * colour[sel]
                alpha[sel] = op + (1.0 - op) * alpha[sel]
    return colour, alpha


def reflection(scene, shapes, materials, lights, ambient, index, n, p, v):
    """k_r F(theta_v) E(R_v) specular_color at points p of object `index` (unit normals n
    towards the viewer, unit v to the eye), E traced exactly: a ray along R_v = 2 (N.V) N - V
    from p against the other objects (one bounce), the environment where it meets none."""
    mat = materials[index]
    n_dot_v = np.einsum("ij,ij->i", n, v)
    r = 2.0 * n_dot_v[:, None] * n - v
    length = np.linalg.norm(r, axis=1)
    r = np.where(length[:, None] > 0.0, r / np.where(length > 0, length, 1.0)[:, None], n)
    colour, alpha = _cast(scene, shapes, materials, lights, ambient, p, r,
                          1e-9 * (1.0 + np.abs(p).max()), np.inf, index)
    e = colour + (1.0 - alpha)[:, None] * environment_radiance(scene, r)
    if mat.fresnel != "none" and mat.tabulated:
        from .spectral import band_wavelengths, ior_at
        n_c, k_c = ior_at(mat.ior, band_wavelengths(3))
        f = np.stack([fresnel(mat.fresnel, n_dot_v, n_c[c], k_c[c]) for c in range(3)], axis=1)
    else:
        f = fresnel(mat.fresnel, n_dot_v, mat.ior, mat.k)[:, None]
    return mat.reflectivity * f * e * np.asarray(mat.specular_color, dtype=np.float64)


def render_analytic(scene, samples=None):
    """The exact image of `scene` (spheres and planes): (H, W, 4) float64 linear RGBA, with
    `samples` per pixel (a perfect square; default the scene's render.samples).

    Every effect of the contract is evaluated exactly where it is a formula: Fresnel, spot
    and area lights (the contract's sampled rectangle), fog, exact hard shadows by a ray to
    each light (sample), and transparent surfaces composited far to near over the nearest
    opaque one."""
    problem = analytic_problem(scene)
    if problem is not None:
        raise problem
    r, cam = scene.render, scene.camera
    samples = r.samples if samples is None else int(samples)
    per_axis = math.isqrt(samples)
    if per_axis * per_axis != samples or samples < 1:
        raise ValueError(f"samples must be a perfect square >= 1, got {samples}")
    eye = np.asarray(cam.position, dtype=np.float64)
    ambient = tuple(scene.ambient.intensity * c for c in scene.ambient.color)
    background = np.asarray(r.background, dtype=np.float64)
    gain = 2.0 ** r.exposure
    shapes = [_shape(obj) for obj in scene.objects]
    materials = [scene.materials[obj.material] for obj in scene.objects]
    lights = light_samples(scene.lights)
    n = per_axis * per_axis
    out = np.zeros((r.height, r.width, 4), dtype=np.float64)
    rows = max(1, CHUNK_SAMPLES // (r.width * n))
    for y0 in range(0, r.height, rows):
        y1 = min(r.height, y0 + rows)
        d = _camera_rays(scene, per_axis, y0, y1)
        colour, alpha = _cast(scene, shapes, materials, lights, ambient, eye, d,
                              cam.near, cam.far, None)
        uncovered = 1.0 - alpha
        if scene.environment is not None and scene.environment.background:
            # The environment behind: colour is over black here, the rest is E(d) under it.
            colour += uncovered[:, None] * environment_radiance(scene, d)
        else:
            colour += uncovered[:, None] * background
        # Box filter: (rows*s, W*s) samples -> (rows, W) pixels.
        rows_here = y1 - y0
        block = colour.reshape(rows_here, per_axis, r.width, per_axis, 3)
        out[y0:y1, :, :3] = block.mean(axis=(1, 3)) * gain
        out[y0:y1, :, 3] = alpha.reshape(rows_here, per_axis, r.width, per_axis).mean(axis=(1, 3))
    return out


# -------------------------------------------------------------------------------------------
# A reference image from a file

def read_reference_image(path, width=None, height=None):
    """A user's reference image as linear float RGBA (H, W, 4) and whether it had alpha.

    Float formats (EXR, HDR, float TIFF) are read as linear; integer formats (PNG, 8/16-bit
    TIFF, JPEG) are decoded from sRGB to linear, as pbrt does for PNG. Colour is read as
    stored (not divided or multiplied by alpha). A missing alpha channel reads as 1."""
    import OpenImageIO as oiio

    path = str(path)
    config = oiio.ImageSpec()
    config.attribute("oiio:UnassociatedAlpha", 1)
    inp = oiio.ImageInput.open(path, config)
    if inp is None:
        raise ReferenceImageError(f"{path}: cannot read the reference image "
                                  f"({oiio.geterror() or 'unknown format'})")
    try:
        spec = inp.spec()
        pixels = inp.read_image(format="float")
        if pixels is None:
            raise ReferenceImageError(f"{path}: cannot read the reference image "
                                      f"({inp.geterror()})")
        pixels = np.asarray(pixels, dtype=np.float64).reshape(spec.height, spec.width, -1)
        is_float = spec.format.basetype in (oiio.FLOAT, oiio.HALF, oiio.DOUBLE)
        names = list(spec.channelnames)
    finally:
        inp.close()
    if width is not None and (spec.width, spec.height) != (width, height):
        raise ReferenceImageError(f"{path}: the reference image is {spec.width}x{spec.height}, "
                                  f"the render {width}x{height}")
    channels = pixels.shape[2]
    if channels >= 3:
        rgb = pixels[..., :3]
    else:
        rgb = np.repeat(pixels[..., :1], 3, axis=2)
    alpha_index = spec.alpha_channel if spec.alpha_channel >= 0 else (
        names.index("A") if "A" in names else -1)
    has_alpha = alpha_index >= 0
    alpha = pixels[..., alpha_index] if has_alpha else np.ones(rgb.shape[:2])
    if not is_float:
        rgb = srgb_decode(rgb)
    return np.concatenate([rgb, alpha[..., None]], axis=2), has_alpha


def srgb_decode(encoded):
    """The inverse of the sRGB transfer function."""
    x = np.asarray(encoded, dtype=np.float64)
    return np.where(x <= 0.04045, x / 12.92, ((np.maximum(x, 0.04045) + 0.055) / 1.055) ** 2.4)
