"""Which terms of the illumination formula a scene turns on.

An effect whose parameters make it a no-op is not an effect: ambient light of intensity 0,
attenuation [1, 0, 0], a specular coefficient of 0 on every material in use, and so on.
The names are the contract's (CLI.md, `--stats`).
"""

import math

EFFECT_NAMES = ("ambient", "diffuse", "specular", "fresnel", "attenuation", "spot", "area",
                "shadows", "transparency", "emission", "fog")


def used_materials(scene):
    names = {obj.material for obj in scene.objects}
    return [scene.materials[n] for n in sorted(names)]


def scene_effects(scene):
    """The sorted list of effects `scene` turns on."""
    mats = used_materials(scene)
    lit = [light for light in scene.lights if light.intensity > 0 and max(light.color) > 0]
    on = set()
    if (scene.ambient.intensity > 0 and max(scene.ambient.color) > 0
            and any(m.ambient > 0 and max(m.color) > 0 for m in mats)):
        on.add("ambient")
    if lit and any(m.diffuse > 0 and max(m.color) > 0 for m in mats):
        on.add("diffuse")
    specular = [m for m in mats if m.specular > 0 and max(m.specular_color) > 0]
    if lit and specular:
        on.add("specular")
        if any(m.fresnel != "none" for m in specular):
            on.add("fresnel")
    if any(tuple(light.attenuation) != (1.0, 0.0, 0.0) and light.type != "directional"
           for light in lit):
        on.add("attenuation")
    if any(light.type == "spot" for light in lit):
        on.add("spot")
    if any(light.type == "area" for light in lit):
        on.add("area")
    if any(light.shadows for light in lit) and on & {"diffuse", "specular"}:
        on.add("shadows")
    if any(m.opacity < 1 for m in mats):
        on.add("transparency")
    if any(max(m.emission) > 0 for m in mats):
        on.add("emission")
    if scene.fog is not None and _fog_visible(scene.fog, scene.camera, scene.render):
        on.add("fog")
    return sorted(on)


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
