"""Which terms of the illumination formula a scene turns on, and why.

An effect whose parameters make it a no-op is not an effect: ambient light of intensity 0,
attenuation [1, 0, 0], a specular coefficient of 0 on every material in use, fog of density
0, a light of intensity 0 casting shadows, and so on. The names are the contract's (CLI.md,
`--stats`). `analyse` says for each effect whether it is on, which lights and materials turn
it on, and otherwise why it is off; `without` gives the scene with one effect removed.
"""
import dataclasses
import math
from dataclasses import dataclass

EFFECT_NAMES = ("ambient", "diffuse", "specular", "fresnel", "attenuation", "spot", "area",
                "shadows", "transparency", "emission", "fog")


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


def analyse(scene):
    """effect name -> Finding, for every effect of EFFECT_NAMES."""
    mats = used_materials(scene)
    lights = [light for light in scene.lights if _lit(light)]
    light_paths = tuple(light.key_path for light in lights)
    found = {}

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
        if not lights:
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
    # Attenuation, spot cones and area sampling come from the lights.
    attenuated = tuple(light.key_path for light in lights if light.type != "directional"
                       and tuple(light.attenuation) != (1.0, 0.0, 0.0))
    found["attenuation"] = (Finding(True, attenuated) if attenuated else
                            Finding(False, why="every light has attenuation [1, 0, 0]"))
    for name in ("spot", "area"):
        paths = tuple(light.key_path for light in lights if light.type == name)
        found[name] = (Finding(True, paths) if paths else
                       Finding(False, why=f"no {name} light of intensity > 0"))
    # Shadows: only lights that do light something.
    casting = tuple(light.key_path for light in lights if light.shadows)
    if not casting:
        found["shadows"] = Finding(False, why="no light of intensity > 0 has shadows = true")
    elif not (found["diffuse"].on or found["specular"].on):
        found["shadows"] = Finding(False, why="no diffuse or specular light to block")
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
    return found


def scene_effects(scene):
    """The sorted list of effects `scene` turns on."""
    return sorted(name for name, f in analyse(scene).items() if f.on)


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
    light becomes one point at its centre carrying all of its light)."""
    replace = dataclasses.replace

    def materials(**changes):
        return {name: replace(m, **changes) for name, m in scene.materials.items()}

    def lights(change):
        return tuple(change(light) for light in scene.lights)

    if effect == "ambient":
        return replace(scene, ambient=replace(scene.ambient, intensity=0.0))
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
    if effect == "shadows":
        return replace(scene, lights=lights(lambda light: replace(light, shadows=False)))
    if effect == "fog":
        return replace(scene, fog=None)
    raise ValueError(f"unknown effect {effect!r}")
