"""Anisotropic highlights: the tangent frame of the render mesh, the kernel against Blinn's
highlight and the closed form of the highlight's shape, the scene's analysis, the analytic
reference, and the errors of the `tangent` key."""
import dataclasses
import math

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, example, given, settings, strategies as st

from renderer import pipeline
from renderer.effects import analyse, scene_effects, without
from renderer.errors import MeshError, SceneError
from renderer.mesh import object_mesh, tangent_frame
from renderer.mesh_file import object_shape
from renderer.pack import pack_lights, pack_materials, positive_exponent
from renderer.reference import render_analytic
from renderer.scene import Light, Material, SceneObject
from renderer.scene_file import parse_scene
from renderer.shade import illuminate, illuminate_tangent
from renderer.shadows import NO_MAPS
from tests.reference import naive
from tests.test_spectral import _shade_bands, _twin_bands, spectral_cases

U = 2.0 ** -24


@pytest.fixture(autouse=True)
def private_cache(tmp_path, monkeypatch):
    monkeypatch.setenv("SHADELINE_CACHE_DIR", str(tmp_path / "cache"))


def unit(v):
    v = np.asarray(v, dtype=np.float64)
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


unit_vectors = st.tuples(*[st.floats(-1, 1)] * 3).filter(
    lambda v: math.sqrt(sum(x * x for x in v)) > 1e-3).map(lambda v: tuple(unit(v)))


# --- the tangents of the render mesh --------------------------------------------------------

@settings(max_examples=60, deadline=None)
@given(st.lists(unit_vectors, min_size=1, max_size=30),
       st.one_of(st.just("radial"), unit_vectors, st.sampled_from([(0.0, 0.0, 1.0),
                                                                  (0.0, 1.0, 0.0)])))
# An axis 1.5e-5 rad from N: one Gram-Schmidt step left the tangent normal to N to 7e-12 only.
@example(normals=[tuple(unit((0.0, 1.5252672553109571e-05, 1.0)))], mode=(0.0, 0.0, 1.0))
def test_axis_and_radial_tangents_are_the_twins(normals, mode):
    # Normals along the axis (and along Y for "radial") are drawn too: the fallbacks.
    normals = np.array(normals + [(0.0, 0.0, 1.0), (0.0, 1.0, 0.0), (0.0, -1.0, 0.0)])
    got = tangent_frame(mode, normals)
    want = np.array(naive.mesh_tangents(mode, normals))
    np.testing.assert_allclose(got, want, atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(got, axis=1), 1.0, atol=1e-12)
    assert np.abs(np.einsum("ij,ij->i", got, normals)).max() < 1e-12


def test_the_contract_fallbacks():
    z, x = (0.0, 0.0, 1.0), (1.0, 0.0, 0.0)
    # An axis along N: Z projected; Z along N too: X.
    np.testing.assert_allclose(tangent_frame((0.0, 1.0, 0.0), np.array([[0.0, 1.0, 0.0]])),
                               [z])
    np.testing.assert_allclose(tangent_frame(z, np.array([[0.0, 0.0, -1.0]])), [x])
    # Radial: Y x N around the axis, Z where N is along Y.
    got = tangent_frame("radial", np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, 1.0, 0.0]]))
    np.testing.assert_allclose(got, [[0.0, 0.0, -1.0], [1.0, 0.0, 0.0], z], atol=1e-15)


def write_obj(path, positions, uv, faces):
    """An OBJ whose corner i has texture coordinate i (faces are 0-based here)."""
    lines = [f"v {float(x)!r} {float(y)!r} {float(z)!r}" for x, y, z in positions]
    lines += [f"vt {float(u)!r} {float(v)!r}" for u, v in uv]
    lines += ["f " + " ".join(f"{i + 1}/{i + 1}" for i in face) for face in faces]
    path.write_text("\n".join(lines) + "\n")


def test_uv_tangents_follow_the_u_direction(tmp_path):
    # A square in XZ facing +Y, its texture turned by 30 degrees about Y: T is the direction
    # in which u grows, (cos 30, 0, -sin 30)... as the coordinates say, on every vertex.
    angle = math.radians(30)
    positions = [(-1.0, 0.0, 1.0), (1.0, 0.0, 1.0), (1.0, 0.0, -1.0), (-1.0, 0.0, -1.0)]
    u_dir = np.array([math.cos(angle), 0.0, -math.sin(angle)])
    v_dir = np.array([math.sin(angle), 0.0, math.cos(angle)])
    uv = [(float(np.dot(p, u_dir)), float(np.dot(p, v_dir))) for p in map(np.array, positions)]
    path = tmp_path / "square.obj"
    write_obj(path, positions, uv, [(0, 1, 2), (0, 2, 3)])
    obj = SceneObject(index=0, name="s", key_path="objects[0]", mesh=path, tangent="uv")
    mesh = object_mesh(obj, tangents=True)
    np.testing.assert_allclose(mesh.tangents, np.tile(u_dir, (len(mesh.tangents), 1)),
                               atol=1e-6)
    # The same from a GLB (trimesh keeps TEXCOORD_0).
    import trimesh
    shape = object_shape(obj)
    glb = tmp_path / "square.glb"
    trimesh.Trimesh(shape.positions, shape.faces, process=False,
                    visual=trimesh.visual.TextureVisuals(uv=shape.uv)).export(glb)
    again = object_mesh(SceneObject(index=0, name="s", key_path="objects[0]", mesh=glb,
                                    tangent="uv"), tangents=True)
    np.testing.assert_allclose(again.tangents, np.tile(u_dir, (len(again.tangents), 1)),
                               atol=1e-6)


def test_uv_tangents_are_the_twins_and_respect_the_crease(tmp_path):
    # A cube, each face with its own texture coordinates (u along a different edge on each
    # face): smooth normals with the default 60-degree crease keep its faces apart, and each
    # corner gets its own face's u direction (not an average across the edge).
    import trimesh
    box = trimesh.creation.box()
    faces = np.asarray(box.faces)
    corners = np.asarray(box.vertices)[faces].reshape(-1, 3)     # own vertices per face
    normal = np.repeat(np.asarray(box.face_normals), 3, axis=0)
    # u along an in-plane axis of each face: the first of X, Y, Z normal to it.
    axis = np.where(np.abs(normal[:, :1]) > 0.5, [[0.0, 1.0, 0.0]], [[1.0, 0.0, 0.0]])
    other = np.cross(normal, axis)
    uv = np.stack([np.einsum("ij,ij->i", corners, axis),
                   np.einsum("ij,ij->i", corners, other)], axis=1)
    path = tmp_path / "box.obj"
    write_obj(path, corners, uv, np.arange(len(corners)).reshape(-1, 3))
    obj = SceneObject(index=0, name="b", key_path="objects[0]", mesh=path, tangent="uv")
    mesh = object_mesh(obj, tangents=True)
    positions, out_faces, normals = mesh
    shape = object_shape(obj)
    want = naive.mesh_tangents("uv", normals, shape.positions, shape.faces, shape.uv,
                               out_faces)
    np.testing.assert_allclose(mesh.tangents, want, atol=1e-6)
    # Every corner of a face carries that face's axis, up to its sign.
    face_axis = axis.reshape(-1, 3, 3)[:, 0]
    dots = np.abs(np.einsum("fkj,fj->fk", mesh.tangents[out_faces], face_axis))
    np.testing.assert_allclose(dots, 1.0, atol=1e-6)
    # With crease_angle = 180 the cube's corners are shared: the tangent is an average.
    smooth = object_mesh(SceneObject(index=0, name="b", key_path="objects[0]", mesh=path,
                                     tangent="uv", crease_angle_degrees=180.0),
                         tangents=True)
    assert len(smooth[0]) == 8
    assert np.abs(np.einsum("fkj,fj->fk", smooth.tangents[smooth[1]], face_axis)).min() < 0.99


def test_a_render_mesh_pickles_with_its_tangents():
    # Meshes travel to worker processes and Dask workers pickled.
    import pickle
    mesh = object_mesh(scene_of().objects[0], tangents=True)
    again = pickle.loads(pickle.dumps(mesh))
    assert len(again) == 3 and again.tangents is not None
    for a, b in zip((*mesh, mesh.tangents), (*again, again.tangents)):
        np.testing.assert_array_equal(a, b)
    plain = pickle.loads(pickle.dumps(object_mesh(scene_of().objects[0])))
    assert plain.tangents is None


def test_world_tangents_stay_normal_to_the_normals():
    # A non-uniform scale and a rotation: tangents go by M, normals by its inverse transpose;
    # packed, they are unit and normal to each other again.
    scene = scene_of(tangent="[1.0, 1.0, 0.0]",
                     shape='primitive = "sphere"\nscale = [1.0, 0.5, 2.0]\n'
                           'rotate = [20.0, 30.0, 40.0]')
    from renderer.pack import pack_geometry
    packed = pack_geometry(scene, pipeline.load_meshes(scene))
    t, n = packed.tangents_world.astype(np.float64), packed.normals_world.astype(np.float64)
    np.testing.assert_allclose(np.linalg.norm(t, axis=1), 1.0, atol=1e-6)
    assert np.abs(np.einsum("ij,ij->i", t, n)).max() < 1e-6


# --- the kernel -------------------------------------------------------------------------------

def rows(material, lights):
    materials, _ = pack_materials({"m": material})
    return materials[0], pack_lights(lights), np.zeros(3, np.float32), *NO_MAPS


def f32(v):
    return tuple(np.float32(x) for x in v)


def forced(material):
    """The material's row with the anisotropic path on even for n_u = n_v (the analysis and
    the packing would make it Blinn's)."""
    from renderer.pack import M_ANISOTROPIC
    row, *rest = rows(material, [])
    row = row.copy()
    row[M_ANISOTROPIC] = 1.0
    return row


@settings(max_examples=200, deadline=None)
@given(n=unit_vectors, t=unit_vectors, v=unit_vectors, to_light=unit_vectors,
       shininess=st.one_of(st.floats(0.0, 1e4), st.sampled_from([0.0, 1.0, 40.0])))
def test_equal_exponents_equal_blinn_to_float32_rounding(n, t, v, to_light, shininess):
    # The anisotropic path with n_u = n_v = n: e is n to a few roundings (a weighted mean of
    # n with itself), and the same N.H goes into the power, so (N.H)^e and Blinn's (N.H)^n
    # differ by |x^n (x^(n delta) - 1)| <= |delta| y |ln y| <= 4U / e (y = x^n), plus an ulp
    # of each power and of the sums they enter.
    t = tuple(np.asarray(t) - np.dot(t, n) * np.asarray(n))
    if np.linalg.norm(t) < 1e-3 or np.dot(n, to_light) <= 1e-3:
        return
    light = Light(type="directional", key_path="l", direction=tuple(-np.asarray(to_light)))
    blinn = Material(color=(0.5, 0.5, 0.5), specular=1.0, shininess=shininess,
                     highlight="blinn")
    aniso = Material(color=(0.5, 0.5, 0.5), specular=1.0, shininess=shininess,
                     highlight="anisotropic", shininess_u=shininess, shininess_v=shininess)
    want = np.array(illuminate(f32(n), (0, 0, 0), f32(v), *rows(blinn, [light])))
    _, lights, ambient, maps, info = rows(aniso, [light])
    got = np.array(illuminate_tangent(f32(n), f32(t), (0, 0, 0), f32(v), forced(aniso), lights,
                                      ambient, maps, info))
    assert np.all(np.abs(got - want) <= 4 * U / math.e + 4 * U * np.abs(want) + 1e-30), \
        (got, want)


def highlight_of(material_row, n, t, h):
    """The kernel's highlight at N with tangent T seen so that the half vector is H: the
    eye at V = N and the light at L = 2 (H.V) H - V (a directional light), diffuse off."""
    n, h = np.asarray(n), np.asarray(h)
    to_light = 2 * np.dot(h, n) * h - n
    light = Light(type="directional", key_path="l", direction=tuple(-to_light))
    _, packed_lights, ambient, maps, info = rows(Material(), [light])
    return illuminate_tangent(f32(n), f32(t), (0, 0, 0), f32(n), material_row, packed_lights,
                              ambient, maps, info)[0]


@pytest.mark.parametrize("n_u, n_v", [(10.0, 400.0), (400.0, 10.0), (64.0, 1000.0)])
def test_the_highlight_stretches_along_the_smaller_exponent_by_the_closed_form(n_u, n_v):
    # With H at angle theta from N and azimuth phi from T, (H.T)^2 = sin^2 theta cos^2 phi,
    # (H.B)^2 = sin^2 theta sin^2 phi, so the highlight is cos^e theta with
    # e = n_u cos^2 phi + n_v sin^2 phi: it falls to half at theta = acos(2^(-1/e)), which is
    # wider along T (phi = 0) than along B (phi = 90) exactly when n_u < n_v.
    material = Material(color=(0.0, 0.0, 0.0), diffuse=0.0, specular=1.0,
                        highlight="anisotropic", shininess_u=n_u, shininess_v=n_v)
    row, *_ = rows(material, [])
    n, t = np.array([0.0, 1.0, 0.0]), np.array([1.0, 0.0, 0.0])
    b = np.cross(n, t)
    for phi in (0.0, 30.0, 60.0, 90.0):
        c, s = math.cos(math.radians(phi)), math.sin(math.radians(phi))
        e = n_u * c * c + n_v * s * s
        closed = math.acos(2.0 ** (-1.0 / e))
        # The half-maximum angle of the kernel's highlight, by bisection.
        lo, hi = 0.0, math.pi / 4
        for _ in range(50):
            mid = (lo + hi) / 2
            h = math.cos(mid) * n + math.sin(mid) * (c * t + s * b)
            lo, hi = (mid, hi) if highlight_of(row, n, t, h) > 0.5 else (lo, mid)
        assert abs(lo - closed) <= 1e-4 * closed, (phi, lo, closed)
    wide_along_t = math.acos(2.0 ** (-1.0 / n_u)) > math.acos(2.0 ** (-1.0 / n_v))
    assert wide_along_t == (n_u < n_v)


SCENE = """
[render]
width = {width}
height = {width}
shading = "{shading}"
[camera]
position = [0.0, 0.5, 4.0]
look_at = [0.0, 0.0, 0.0]
fov = 35.0
[materials.m]
color = [0.4, 0.4, 0.45]
diffuse = 0.5
specular = 0.8
shininess = 80.0
highlight = {highlight}
shininess_u = {n_u}
shininess_v = {n_v}
[[lights]]
type = "point"
position = [3.0, 3.0, 4.0]
{extra}
[[objects]]
{shape}
material = "m"
tangent = {tangent}
"""


def scene_of(width=64, highlight='"anisotropic"', n_u=10.0, n_v=300.0, tangent='"radial"',
             shape='primitive = "icosphere"\nsubdivisions = 4', shading="phong", extra=""):
    return parse_scene(SCENE.format(width=width, highlight=highlight, n_u=n_u, n_v=n_v,
                                    tangent=tangent, shape=shape, shading=shading,
                                    extra=extra), path="aniso.toml")


def test_plane_highlight_footprint_is_the_closed_form():
    # A plane facing +Y seen from straight above by a camera at height h, lit by a
    # directional light from straight above: at (x, 0, z), V = (-x, h, -z)/|.|, L = +Y and
    # H = normalize(L + V). Along the X axis (T) the highlight falls to half where
    # cos^(n_u) theta = 1/2, along Z (B) where cos^(n_v) theta = 1/2: the image's half-maximum
    # points, found between pixels, lie there (to a hundredth of a pixel).
    h, width, fov, n_u, n_v = 4.0, 241, 60.0, 60.0, 600.0
    text = f"""
[render]
width = {width}
height = {width}
[camera]
position = [0.0, {h}, 0.0]
look_at = [0.0, 0.0, 0.0]
up = [0.0, 0.0, -1.0]
fov = {fov}
[materials.m]
color = [0.0, 0.0, 0.0]
diffuse = 0.0
specular = 1.0
highlight = "anisotropic"
shininess_u = {n_u}
shininess_v = {n_v}
[[lights]]
type = "directional"
direction = [0.0, -1.0, 0.0]
[[objects]]
primitive = "plane"
size = 20.0
material = "m"
tangent = [1.0, 0.0, 0.0]
"""
    image = pipeline.render(parse_scene(text)).rgba[..., 0].astype(np.float64)
    centre = width // 2
    pixel = 2 * h * math.tan(math.radians(fov / 2)) / width     # world units per pixel

    def closed_form(n):
        # |x| where (N.H)^n = 1/2 on the axis: H = normalize(Y + normalize(-x, h, 0)).
        lo, hi = 0.0, 2 * h
        for _ in range(80):
            x = (lo + hi) / 2
            v = np.array([-x, h, 0.0]) / math.hypot(x, h)
            hv = unit(np.array([0.0, 1.0, 0.0]) + v)
            lo, hi = (x, hi) if hv[1] ** n > 0.5 else (lo, x)
        return lo

    def half_point(profile):
        # From the centre outwards (pixel k of the profile at k pixels from the axis: the
        # middle pixel of an odd image), where it crosses 1/2, linearly between pixels.
        k = np.flatnonzero(profile < 0.5)[0]
        return (k - 1 + (profile[k - 1] - 0.5) / (profile[k - 1] - profile[k])) * pixel

    along_x = half_point(image[centre, centre:])             # image x is world +X (T)
    along_z = half_point(image[centre:, centre])             # image down is world +Z (B)
    assert abs(along_x - closed_form(n_u)) < 0.01 * pixel
    assert abs(along_z - closed_form(n_v)) < 0.01 * pixel
    assert along_x > 2 * along_z


def test_equal_exponents_render_exactly_as_blinn():
    aniso = scene_of(n_u=80.0, n_v=80.0)
    blinn = scene_of(highlight='"blinn"', n_u=80.0, n_v=80.0)
    assert "anisotropy" not in scene_effects(aniso)
    assert "shininess_u = shininess_v" in analyse(aniso)["anisotropy"].why
    a = pipeline.render(aniso, reuse=None)
    b = pipeline.render(blinn, reuse=None)
    assert a.stats["variant"] == b.stats["variant"]
    assert np.array_equal(a.rgba, b.rgba)


def test_the_effect_is_on_only_where_it_shows():
    assert "anisotropy" in scene_effects(scene_of())
    assert analyse(scene_of())["anisotropy"].sources == ("materials.m",)
    # Without it: Blinn's highlight of the mean exponent, and no tangents needed.
    plain = without(scene_of(), "anisotropy")
    m = plain.materials["m"]
    assert (m.highlight, m.shininess) == ("blinn", 155.0)
    assert "anisotropy" not in scene_effects(plain)
    assert not pipeline.needs_tangents(plain, plain.objects[0])


@pytest.mark.parametrize("shading", ["flat", "gouraud", "phong"])
def test_every_shading_mode_uses_the_tangent(shading):
    # Turning the tangent by 90 degrees about Y swaps the highlight's long and short axes:
    # in each shading mode the image changes, and it differs from Blinn's of the mean.
    images = [pipeline.render(scene_of(shading=shading, tangent=t), reuse=None).rgba
              for t in ("[1.0, 0.0, 0.0]", "[0.0, 0.0, 1.0]")]
    mean = pipeline.render(without(scene_of(shading=shading), "anisotropy"), reuse=None).rgba
    assert np.abs(images[0] - images[1]).max() > 0.05
    assert np.abs(images[0] - mean).max() > 0.05


def test_phong_converges_to_the_analytic_reference():
    # The reference evaluates the contract's exponent in float64 at the exact sphere, its
    # tangent from the exact normal: the error inside the silhouette falls as the sphere is
    # refined, for an axis and for "radial".
    for tangent in ('"radial"', "[1.0, 1.0, 0.0]"):
        errors = []
        for subdivisions in (2, 4, 6):
            scene = scene_of(width=96, tangent=tangent,
                             shape=f'primitive = "icosphere"\nsubdivisions = {subdivisions}')
            got = pipeline.render(scene, reuse=None).rgba
            want = render_analytic(scene)
            inside = (got[..., 3] == 1) & (want[..., 3] == 1)
            errors.append(float(np.sqrt(np.mean((got[..., :3] - want[..., :3])[inside] ** 2))))
        assert errors[0] > 4 * errors[1] > 16 * errors[2], (tangent, errors)
        assert errors[2] < 1e-3, (tangent, errors)


def test_reference_equal_exponents_are_blinn():
    # The reference's exponent with n_u = n_v is the contract's formula, which equals n.
    a = render_analytic(scene_of(width=48, n_u=80.0, n_v=80.0))
    b = render_analytic(scene_of(width=48, highlight='"blinn"'))
    np.testing.assert_allclose(a, b, atol=1e-9)


def test_positive_exponents_stay_positive_when_packed():
    # pack.positive_exponent on n_u, n_v and their mean: below float32's smallest number a
    # positive exponent packs as that number, not 0 (0^0 = 1 would light N.H <= 0).
    from renderer.pack import M_SHININESS, M_SHININESS_U, M_SHININESS_V
    tiny = Material(specular=1.0, highlight="anisotropic", shininess_u=1e-50, shininess_v=3e-50)
    row = rows(tiny, [])[0]
    smallest = np.float32(np.finfo(np.float32).smallest_subnormal)
    assert row[M_SHININESS_U] == row[M_SHININESS_V] == row[M_SHININESS] == smallest
    zero = Material(specular=1.0, highlight="anisotropic", shininess_u=0.0, shininess_v=1e-50)
    row = rows(zero, [])[0]
    assert row[M_SHININESS_U] == 0.0 and row[M_SHININESS_V] == row[M_SHININESS] == smallest
    # The kernel: N.L > 0 but the eye below the surface, N.H < 0: the highlight is
    # 0^e = 0 for e > 0 (the weighted mean of two positive exponents stays positive).
    n = (0.0, 1.0, 0.0)
    to_light = (math.sin(math.radians(80)), math.cos(math.radians(80)), 0.0)
    v = (-0.5, -math.sqrt(0.75), 0.0)
    assert np.dot(unit(np.add(to_light, v)), n) < 0
    light = Light(type="directional", key_path="l", direction=tuple(-np.asarray(to_light)))
    black = dataclasses.replace(tiny, color=(0.0, 0.0, 0.0), ambient=0.0)
    for t in ((1.0, 0.0, 0.0), (0.0, 0.0, 1.0), (1.0, 0.0, 1.0)):
        got = illuminate_tangent(f32(n), f32(t), (0, 0, 0), f32(v), *rows(black, [light]))
        assert got == (0.0, 0.0, 0.0), (t, got)


# --- in bands (spectral rendering) ----------------------------------------------------------

@settings(max_examples=120, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(spectral_cases(), st.floats(0.0, 500.0), st.floats(0.0, 500.0), unit_vectors)
def test_the_anisotropic_highlight_in_bands_is_the_twins(case, n_u, n_v, t):
    # The spectral kernel's band loop (and, for a tabulated ior, the highlight added band by
    # band, in 3 bands as in more) with (N.H)^e in place of max(cos, 0)^n, against the
    # formula once per band (naive.illuminate_bands) with the same tangent.
    n, p, v, material, lights, n_bands, ambient = case
    # A tangent clear of N (the fallbacks' threshold is the kernel's business).
    assume(np.linalg.norm(np.asarray(t) - np.dot(t, n) * np.asarray(n)) > 0.05)
    material = dataclasses.replace(material, highlight="anisotropic", shininess_u=n_u,
                                   shininess_v=n_v)
    got, _ = _shade_bands(n, p, v, material, lights, n_bands, ambient, t)
    # The twin sees the exponents as packed (a positive one stays positive).
    packed = dataclasses.replace(material, shininess_u=positive_exponent(n_u),
                                 shininess_v=positive_exponent(n_v))
    want = _twin_bands(n, p, v, packed, lights, n_bands, ambient, t)
    scale = 1.0 + np.abs(want).max()
    assert np.all(np.abs(got - want) <= 2e-5 * scale), (got, want)


def banded_scene(colour, width=48):
    """scene_of's anisotropic sphere in 16 wavelengths, its material of `colour`."""
    text = SCENE.format(width=width, highlight='"anisotropic"', n_u=10.0, n_v=300.0,
                        tangent='"radial"', shape='primitive = "icosphere"\nsubdivisions = 3',
                        shading="phong", extra="")
    text = text.replace("[render]\n", "[render]\nwavelengths = 16\n")
    return parse_scene(text.replace("color = [0.4, 0.4, 0.45]", f"color = {colour}"),
                       path="aniso.toml")


def test_a_grey_anisotropic_scene_through_the_bands_renders_as_with_rgb():
    # The band loop takes the anisotropic highlight as the RGB loop does: a grey scene
    # forced through the spectral variant gives the RGB image to float32 rounding, and the
    # highlight there is the anisotropic one (not Blinn's of the mean exponent).
    scene = banded_scene("[0.4, 0.4, 0.4]")
    rgb = pipeline.render(scene, reuse=None)
    assert "anisotropy" in rgb.stats["effects"] and "spectral" not in rgb.stats["effects"]
    forced = pipeline.render(scene, effects=rgb.stats["effects"] + ["spectral"], reuse=None)
    assert forced.stats["wavelengths"] == 16
    assert np.allclose(forced.rgba, rgb.rgba, rtol=2e-6, atol=2e-7)
    mean = pipeline.render(without(scene, "anisotropy"), reuse=None)
    assert np.abs(forced.rgba - mean.rgba).max() > 0.05
    # Coloured, the analysis turns both on, each for its own reason.
    found = analyse(banded_scene("[0.8, 0.3, 0.1]"))
    assert found["anisotropy"].on and found["spectral"].on
    assert found["anisotropy"].sources == ("materials.m",)


# --- the scene file ---------------------------------------------------------------------------

def test_exponents_default_to_shininess():
    m = parse_scene('[materials.m]\nshininess = 12.0\nhighlight = "anisotropic"\n'
                    'shininess_v = 3.0\n').materials["m"]
    assert (m.shininess_u, m.shininess_v) == (12.0, 3.0)
    assert m.exponents == (12.0, 3.0) and m.anisotropic


@pytest.mark.parametrize("table, key, message", [
    ('[[objects]]\nprimitive = "sphere"\ntangent = "uv"\n', "objects[0].tangent",
     "needs a mesh file with texture coordinates"),
    ('[[objects]]\nprimitive = "sphere"\ntangent = "radiall"\n', "objects[0].tangent",
     "did you mean 'radial'"),
    ('[[objects]]\nprimitive = "sphere"\ntangent = [0.0, 0.0, 0.0]\n', "objects[0].tangent",
     "nonzero direction"),
    ('[[objects]]\nprimitive = "sphere"\ntangent = 1.0\n', "objects[0].tangent",
     '"radial", "uv" or 3 numbers'),
    ('[materials.m]\nshininess_u = -1.0\n', "materials.m.shininess_u", ">= 0"),
    ('[materials.m]\nhighlight = "anisotropc"\n', "materials.m.highlight",
     "did you mean 'anisotropic'"),
])
def test_bad_tangents_and_exponents_are_refused(table, key, message):
    with pytest.raises(SceneError) as caught:
        parse_scene(table)
    assert caught.value.key_path == key and message in str(caught.value)


def test_uv_tangent_on_a_file_without_texture_coordinates_names_the_key(tmp_path):
    path = tmp_path / "plain.obj"
    path.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    scene = parse_scene(f'[[objects]]\nmesh = "{path}"\ntangent = "uv"\n',
                        path=str(tmp_path / "s.toml"))
    with pytest.raises(MeshError) as caught:
        pipeline.check_meshes(scene)
    assert "objects[0].tangent" in str(caught.value) and "no texture" in str(caught.value)
