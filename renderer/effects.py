"""Which terms of the illumination formula a scene turns on, and why.

An effect whose parameters make it a no-op is not an effect: ambient light of intensity 0,
attenuation [1, 0, 0], a specular coefficient of 0 on every material in use, fog of density
0, a light of intensity 0 casting shadows, and so on. The names are the contract's (CLI.md,
`--stats`). `analyse` says for each effect whether it is on, which lights and materials turn
it on, and otherwise why it is off; `without` gives the scene with one effect removed.

A light that reaches nothing is not a light either, and a shadow that can fall on nothing
is not an effect: `light_reach` tests each light against the objects' world-space bounding
boxes (`object_bounds`), conservatively — a light is dropped only when it provably lights
nothing (an area light whose emitting side holds no box, a spot cone that misses every
box's bounding sphere), its shadows only when nothing can stand between it and a receiver
(one convex object, or no box in the way of another). `as_rendered` is the scene the
kernels get: dropped lights are not packed, so they cost no shadow map and no light loop.
"""
import dataclasses
import itertools
import math
from dataclasses import dataclass

import numpy as np

from . import profile

EFFECT_NAMES = ("ambient", "diffuse", "specular", "fresnel", "anisotropy", "attenuation",
                "spot", "area", "profile", "shadows", "transparency", "emission", "fog",
                "reflection", "environment", "spectral")


@dataclass(frozen=True)
class Finding:
    on: bool
    sources: tuple = ()        # "lights[0]", "materials.plastic", "ambient", "fog"
    why: str = ""              # for an effect that is off


def used_materials(scene):
    """(name, Material) of every material some object uses, by name."""
    names = sorted({obj.material for obj in scene.objects})
    return [(n, scene.materials[n]) for n in names]


def _lit(light):
    return light.intensity > 0 and max(light.color) > 0


def analyse(scene, meshes=None, reach=None):
    """effect name -> Finding, for every effect of EFFECT_NAMES. `reach` is `light_reach`'s
    answer (computed from `meshes`, loaded when not given, when it is None)."""
    if reach is None:
        reach = light_reach(scene, object_bounds(scene, meshes))
    mats = used_materials(scene)
    shining = [(light, reach[i]) for i, light in enumerate(scene.lights) if _lit(light)]
    lights = [light for light, r in shining if r.lights]
    dropped = [(light, r.why) for light, r in shining if not r.lights]
    light_paths = tuple(light.key_path for light in lights)
    found = {}

    def reasons(pairs):
        return "; ".join(f"{light.key_path}: {why}" for light, why in pairs)

    def material_paths(test):
        return tuple(f"materials.{name}" for name, m in mats if test(m))

    # Ambient: I_a > 0 and some material in use reflects it.
    ambient_mats = material_paths(lambda m: m.ambient > 0 and max(m.color) > 0)
    if not (scene.ambient.intensity > 0 and max(scene.ambient.color) > 0):
        found["ambient"] = Finding(False, why="[ambient] intensity is 0")
    elif not ambient_mats:
        found["ambient"] = Finding(False, why="no material in use has k_a > 0")
    else:
        found["ambient"] = Finding(True, ("ambient",) + ambient_mats)
    # Diffuse and specular need a light that shines.
    diffuse_mats = material_paths(lambda m: m.diffuse > 0 and max(m.color) > 0)
    specular_mats = material_paths(lambda m: m.specular > 0 and max(m.specular_color) > 0)
    for name, mats_on in (("diffuse", diffuse_mats), ("specular", specular_mats)):
        if not lights and dropped:
            found[name] = Finding(False, why=f"no light reaches an object: {reasons(dropped)}")
        elif not lights:
            found[name] = Finding(False, why="no light of intensity > 0")
        elif not mats_on:
            coefficient = "k_d" if name == "diffuse" else "k_s"
            found[name] = Finding(False, why=f"no material in use has {coefficient} > 0")
        else:
            found[name] = Finding(True, light_paths + mats_on)
    # Fresnel weights the highlight only.
    fresnel_mats = material_paths(lambda m: m.fresnel != "none" and m.specular > 0
                                  and max(m.specular_color) > 0)
    if not found["specular"].on:
        found["fresnel"] = Finding(False, why="no highlight to weight (specular is off)")
    elif not fresnel_mats:
        found["fresnel"] = Finding(False, why='every material with a highlight has '
                                              'fresnel = "none"')
    else:
        found["fresnel"] = Finding(True, fresnel_mats)
    # Anisotropy shapes the highlight only, and only where n_u != n_v (else it is Blinn's).
    anisotropic = material_paths(lambda m: m.anisotropic and m.specular > 0
                                 and max(m.specular_color) > 0)
    equal = material_paths(lambda m: m.highlight == "anisotropic" and not m.anisotropic
                           and m.specular > 0)
    if not found["specular"].on:
        found["anisotropy"] = Finding(False, why="no highlight to shape (specular is off)")
    elif anisotropic:
        found["anisotropy"] = Finding(True, anisotropic)
    elif equal:
        found["anisotropy"] = Finding(False, why="every anisotropic material has shininess_u "
                                                 "= shininess_v (the blinn highlight)")
    else:
        found["anisotropy"] = Finding(False, why='no material with a highlight has highlight '
                                                 '= "anisotropic"')
    # Attenuation, spot cones and area sampling come from the lights.
    attenuated = tuple(light.key_path for light in lights if light.type != "directional"
                       and tuple(light.attenuation) != (1.0, 0.0, 0.0))
    found["attenuation"] = (Finding(True, attenuated) if attenuated else
                            Finding(False, why="every light has attenuation [1, 0, 0]"))
    for name in ("spot", "area"):
        paths = tuple(light.key_path for light in lights if light.type == name)
        gone = [(light, why) for light, why in dropped if light.type == name]
        found[name] = (Finding(True, paths) if paths else
                       Finding(False, why=reasons(gone)) if gone else
                       Finding(False, why=f"no {name} light of intensity > 0"))
    # Light profiles: a point or spot light's candela table, unless it is 1 everywhere.
    profiled = [light for light in lights if light.profile is not None]
    shaped = tuple(light.key_path for light in profiled if not profile.load(light.profile).constant)
    found["profile"] = (Finding(True, shaped) if shaped else
                        Finding(False, why="every profile is constant over the whole sphere "
                                           "(the same as none)") if profiled else
                        Finding(False, why="no light of intensity > 0 has a profile"))
    # Shadows: only lights that do light something, and only where a shadow can fall.
    with_shadows = [(light, r) for light, r in shining if r.lights and light.shadows]
    casting = tuple(light.key_path for light, r in with_shadows if r.shadows)
    if not with_shadows:
        found["shadows"] = Finding(False, why="no light of intensity > 0 has shadows = true")
    elif not (found["diffuse"].on or found["specular"].on):
        found["shadows"] = Finding(False, why="no diffuse or specular light to block")
    elif not casting:
        found["shadows"] = Finding(False, why=reasons((light, r.why)
                                                      for light, r in with_shadows))
    else:
        found["shadows"] = Finding(True, casting)
    transparent = material_paths(lambda m: m.opacity < 1)
    found["transparency"] = (Finding(True, transparent) if transparent else
                             Finding(False, why="every material in use has opacity 1"))
    emitting = material_paths(lambda m: max(m.emission) > 0)
    found["emission"] = (Finding(True, emitting) if emitting else
                         Finding(False, why="no material in use emits"))
    if scene.fog is None:
        found["fog"] = Finding(False, why="no [fog] table")
    elif not _fog_visible(scene.fog, scene.camera, scene.render):
        found["fog"] = Finding(False, why="its factor is 1 at every visible distance")
    else:
        found["fog"] = Finding(True, ("fog",))
    # Reflection: k_r F E specular_color, on wherever a material in use reflects.
    reflective = material_paths(reflects)
    found["reflection"] = (Finding(True, reflective) if reflective else
                           Finding(False, why="no material in use has reflectivity > 0 "
                                              "(with a specular_color)"))
    # The environment: the background where no surface is, and what reflections see.
    env = scene.environment
    if env is None:
        found["environment"] = Finding(False, why="no [environment] table")
    elif not env.background and not reflective:
        found["environment"] = Finding(False, why="[render] background is set and no material "
                                                  "in use reflects")
    else:
        found["environment"] = Finding(True, ("environment",) + reflective)
    found["spectral"] = _spectral(scene, mats, lights)
    return found


def reflects(material):
    """Whether a material adds a reflection: k_r > 0 and a specular_color that is not black."""
    return material.reflectivity > 0 and max(material.specular_color) > 0


def _grey(colour):
    return colour[0] == colour[1] == colour[2]


def _spectral(scene, mats, lights):
    """Spectral rendering is on with wavelengths > 3, unless nothing in the scene depends on
    the wavelength: every colour that multiplies another grey (material color and
    specular_color, lights, the ambient light: their spectra flat, so every product of them
    too) and no tabulated ior weighting a highlight. Emission, fog and the background are
    added or blended, never multiplied: a spectrum integrates back to exactly its colour, so
    they are the same in any band count and turn nothing on."""
    if scene.render.wavelengths <= 3:
        return Finding(False, why="render.wavelengths is 3 (RGB)")
    coloured = [f"materials.{name}" for name, m in mats
                if not (_grey(m.color) and _grey(m.specular_color))
                or (m.tabulated and m.fresnel != "none" and m.specular > 0)]
    coloured += [light.key_path for light in lights
                 if light.temperature is not None or not _grey(light.color)]
    coloured += ["ambient"] if not _grey(scene.ambient.color) else []
    if not coloured:
        return Finding(False, why=f"render.wavelengths is {scene.render.wavelengths}, but every "
                                  "colour that multiplies another is grey and no ior is "
                                  "tabulated: the bands give the RGB image")
    return Finding(True, ("render.wavelengths",) + tuple(coloured))


def scene_effects(scene, meshes=None, reach=None):
    """The sorted list of effects `scene` turns on (see `analyse`)."""
    return sorted(name for name, f in analyse(scene, meshes, reach).items() if f.on)


def _fog_visible(fog, camera, render):
    """Whether the fog factor is below 1 anywhere a surface can be seen."""
    if fog.mode != "linear":
        return fog.density > 0
    # Visible points lie between `near` and the far plane's corners, in eye distance.
    half_h = math.tan(math.radians(camera.fov_y_degrees) / 2)
    half_w = half_h * render.width / render.height
    farthest = camera.far * math.sqrt(1 + half_h ** 2 + half_w ** 2)
    if fog.end > fog.start:                  # f = 1 up to `start`, then falls
        return farthest > fog.start
    if fog.end < fog.start:                  # f = 1 from `start` on, below it nearer
        return camera.near < fog.start
    return False                             # end == start is refused by the loader


def without(scene, effect):
    """`scene` with one effect removed (what `shadeline cost` compares against): its
    coefficients set to their no-op values, spot and area lights made point lights (an area
    light becomes one point at its centre carrying all of its light), anisotropic highlights
    made Blinn's of the mean exponent, light profiles dropped, reflectivity 0, the
    [environment] removed (the background and what reflects are then [render]
    background's)."""
    replace = dataclasses.replace

    def materials(**changes):
        return {name: replace(m, **changes) for name, m in scene.materials.items()}

    def lights(change):
        return tuple(change(light) for light in scene.lights)

    if effect == "ambient":
        return replace(scene, ambient=replace(scene.ambient, intensity=0.0))
    if effect == "anisotropy":
        # Blinn's highlight of the mean exponent: what the anisotropic one is at N.H = 1.
        def blinn(m):
            if m.highlight != "anisotropic":
                return m
            n = sum(m.exponents) / 2
            return replace(m, highlight="blinn", shininess=n, shininess_u=n, shininess_v=n)
        return replace(scene, materials={name: blinn(m) for name, m in scene.materials.items()})
    if effect in ("diffuse", "specular", "fresnel", "transparency", "emission"):
        change = {"diffuse": dict(diffuse=0.0), "specular": dict(specular=0.0),
                  "fresnel": dict(fresnel="none"), "transparency": dict(opacity=1.0),
                  "emission": dict(emission=(0.0, 0.0, 0.0))}[effect]
        return replace(scene, materials=materials(**change))
    if effect == "attenuation":
        return replace(scene, lights=lights(lambda light: replace(light,
                                                                  attenuation=(1.0, 0.0, 0.0))))
    if effect == "spot":
        return replace(scene, lights=lights(lambda light: replace(light, type="point")
                                            if light.type == "spot" else light))
    if effect == "area":
        def centre(light):
            if light.type != "area":
                return light
            c = tuple(p + (a + b) / 2 for p, a, b in zip(light.position, light.edge1,
                                                          light.edge2))
            return replace(light, type="point", position=c, edge1=None, edge2=None)
        return replace(scene, lights=lights(centre))
    if effect == "profile":
        return replace(scene, lights=lights(lambda light: replace(light, profile=None)))
    if effect == "shadows":
        return replace(scene, lights=lights(lambda light: replace(light, shadows=False)))
    if effect == "fog":
        return replace(scene, fog=None)
    if effect == "spectral":
        return replace(scene, render=replace(scene.render, wavelengths=3))
    if effect == "reflection":
        return replace(scene, materials=materials(reflectivity=0.0))
    if effect == "environment":
        return replace(scene, environment=None)
    raise ValueError(f"unknown effect {effect!r}")


# ---------------------------------------------------------------------------------------------
# Which lights reach something, from the objects' bounding boxes (every test conservative)

#: primitives that are convex solids or flat: one cannot stand between a light and itself
CONVEX_PRIMITIVES = ("sphere", "icosphere", "cube", "plane", "cylinder")
#: slack of the plane and sphere tests, relative to the scene's extent (the kernels shade
#: float32 positions: 1e-4 is hundreds of their rounding errors)
RELATIVE_SLACK = 1e-4
#: slack of the cone tests, in radians
ANGLE_SLACK = 1e-3


@dataclass(frozen=True)
class Reach:
    """What one light can do to the scene's objects."""
    lights: bool = True           # it can light some object
    shadows: bool = True          # with shadows = true: a shadow of it can fall on an object
    why: str = ""                 # why it lights nothing, or why no shadow of it can fall
    #                               (to follow "lights[N]: ")


def object_bounds(scene, meshes=None):
    """Each object's world-space box (lo, hi), float64 (3,) arrays: the 8 corners of its
    object-space box taken through world_from_object. `meshes` as pipeline.load_meshes
    gives them; when None, the objects' shapes are read without their normals."""
    from . import transform
    if meshes is None:
        from .mesh_file import object_shape
        meshes = [object_shape(obj) for obj in scene.objects]
    boxes = []
    for obj, mesh in zip(scene.objects, meshes):
        box = getattr(mesh, "box", None)             # a mesh.RenderMesh keeps its own
        if box is None:
            positions = np.asarray(mesh[0], dtype=np.float64).reshape(-1, 3)
            box = positions.min(axis=0), positions.max(axis=0)
        corners = np.array(list(itertools.product(*zip(*box))))
        world = transform.apply_points(transform.world_from_object(
            obj.translate, obj.rotate_degrees, obj.scale), corners)
        boxes.append((world.min(axis=0), world.max(axis=0)))
    return boxes


def light_reach(scene, bounds):
    """light index -> Reach, for every light that shines; `bounds` from `object_bounds`
    (None: nothing is known, every light reaches everything and may shadow it)."""
    return {i: (Reach() if bounds is None else _reach(scene, light, bounds))
            for i, light in enumerate(scene.lights) if _lit(light)}


def as_rendered(scene, reach):
    """The scene the kernels get: a light that reaches nothing made dark (so it is not
    packed: no light row, no shadow map) and shadows off where none can fall."""
    replace = dataclasses.replace

    def fate(i, light):
        r = reach.get(i)
        if r is None:
            return light
        if not r.lights:
            return replace(light, intensity=0.0, shadows=False)
        if light.shadows and not r.shadows:
            return replace(light, shadows=False)
        return light
    return replace(scene, lights=tuple(fate(i, light) for i, light in enumerate(scene.lights)))


def _unit(v):
    v = np.asarray(v, dtype=np.float64)
    return v / np.linalg.norm(v)


def _reach(scene, light, bounds):
    if not bounds:
        return Reach(False, False, "there is no object to light")
    lo = np.array([b[0] for b in bounds])
    hi = np.array([b[1] for b in bounds])
    extent = max(float(np.abs(lo).max()), float(np.abs(hi).max()),
                 *(float(np.abs(v).max()) for v in (light.position, light.edge1, light.edge2)
                   if v is not None))
    slack = RELATIVE_SLACK * max(extent, 1e-30)
    if light.type == "area":
        # Its samples emit on the side of edge1 x edge2 only: some box corner must be there.
        normal = _unit(np.cross(light.edge1, light.edge2))
        corners = np.stack([np.where(np.array(bits, dtype=bool), hi, lo)
                            for bits in itertools.product((0, 1), repeat=3)], axis=1)
        if ((corners - np.asarray(light.position)) @ normal).max() <= -slack:
            return Reach(False, False, "it emits away from every object (no bounding box is "
                                       "on the side of edge1 × edge2)")
    centres, radii = (lo + hi) / 2, np.linalg.norm(hi - lo, axis=1) / 2 + slack
    if light.type == "spot":
        # The cone against each box's bounding sphere.
        hit = _in_cone(centres, radii, np.asarray(light.position), np.asarray(light.direction),
                       math.radians(light.cutoff_degrees))
        if not hit.any():
            return Reach(False, False, f"its {light.cutoff_degrees:g}° cone misses every "
                                       "object's bounding box")
    if not light.shadows:
        return Reach()
    why = _nothing_to_shadow(scene, light, centres, radii)
    return Reach(True, why is None, "" if why is None else f"nothing to shadow: {why}")


def _in_cone(centres, radii, apex, axis, half_angle):
    """Whether each sphere may meet the cone (apex, unit axis, half-angle)."""
    v = centres - apex
    dist = np.linalg.norm(v, axis=1)
    inside = dist <= radii
    safe = np.where(inside, 1.0, dist)
    alpha = np.arccos(np.clip(v @ axis / safe, -1.0, 1.0))
    beta = np.arcsin(np.clip(radii / safe, 0.0, 1.0))
    return inside | (alpha <= half_angle + beta + ANGLE_SLACK)


def _nothing_to_shadow(scene, light, centres, radii):
    """Why no shadow of `light` can fall on any object, or None when one may.

    A convex object cannot shadow itself where N·L > 0 (the formula zeroes the rest), unless
    back faces are drawn (cull_backfaces = false shows a closed solid's inside); between two
    objects, the occluder's bounding sphere, grown by the shadow map's filter footprint, must
    meet the region between the light and the receiver's sphere (a cone from a point or spot
    light, a cylinder towards a directional one, a capsule to an area light's rectangle)."""
    solids_only = scene.render.cull_backfaces
    own = [obj.key_path for obj in scene.objects
           if obj.primitive not in CONVEX_PRIMITIVES or (obj.primitive != "plane"
                                                         and not solids_only)]
    if own:
        return None                       # a torus, a mesh file, an inside that shows
    if len(centres) == 1:
        return f"one convex {scene.objects[0].primitive} cannot shadow itself"
    # The filter's footprint: (filter + 1) texels beside the receiver's own, doubled.
    taps = 2.0 * (light.shadow_filter + 2) / light.map_size
    count = len(centres)
    others = ~np.eye(count, dtype=bool)
    if light.type == "directional":
        # Towards the light from the receiver: an infinite cylinder of its radius.
        scene_radius = float(np.linalg.norm((centres + radii[:, None]).max(axis=0)
                                            - (centres - radii[:, None]).min(axis=0))) / 2
        grown = radii + taps * 2.0 * scene_radius
        towards = -_unit(light.direction)
        offset = centres[:, None, :] - centres[None, :, :]       # occluder i - receiver j
        along = offset @ towards
        across = np.linalg.norm(offset - along[..., None] * towards, axis=2)
        reach = grown[:, None] + radii[None, :]
        between = (along > -reach) & (across < reach)
    elif light.type == "area":
        # From the rectangle's bounding sphere to the receiver's: a capsule.
        e1, e2 = np.asarray(light.edge1), np.asarray(light.edge2)
        centre = np.asarray(light.position) + (e1 + e2) / 2
        light_radius = max(float(np.linalg.norm(e1 + e2)), float(np.linalg.norm(e1 - e2))) / 2
        far = np.linalg.norm(centres - centre, axis=1) + radii + light_radius
        grown = radii + taps * 2.0 * far
        segment = centres - centre                                # receiver j's axis
        length2 = np.maximum((segment ** 2).sum(axis=1), 1e-300)
        rel = centres[:, None, :] - centre                         # occluder i from the light
        t = np.clip((rel * segment[None, :, :]).sum(axis=2) / length2[None, :], 0.0, 1.0)
        gap = np.linalg.norm(rel - t[..., None] * segment[None, :, :], axis=2)
        between = gap < grown[:, None] + np.maximum(radii[None, :], light_radius)
    else:
        # Point and spot lights: the cone from the light around the receiver's sphere,
        # up to its far side. Maps up to 90° per face (a spot's may be wider: 2 cutoff + 2).
        apex = np.asarray(light.position)
        narrow = light.type == "spot" and light.cutoff_degrees <= 60
        widest = max(1.0, math.tan(math.radians(light.cutoff_degrees + 1))) if narrow else 1.0
        v = centres - apex
        dist = np.linalg.norm(v, axis=1)
        grown = radii + taps * 2.0 * widest * (dist + radii)
        safe = np.maximum(dist, 1e-300)
        direction = v / safe[:, None]
        angle = np.arccos(np.clip(direction @ direction.T, -1.0, 1.0))   # [i, j]
        receiver_half = np.where(dist > radii, np.arcsin(np.clip(radii / safe, 0, 1)), math.pi)
        occluder_half = np.where(dist > grown, np.arcsin(np.clip(grown / safe, 0, 1)), math.pi)
        between = ((angle <= occluder_half[:, None] + receiver_half[None, :] + ANGLE_SLACK)
                   & ((dist - grown)[:, None] < (dist + radii)[None, :]))
    if (between & others).any():
        return None
    return "no object's bounding box lies between it and another object"
