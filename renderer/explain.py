"""`shadeline explain`: the illumination equation a scene actually evaluates.

Every default filled in, only the terms that are on, and which lights and materials turn
each on (and why the others are off).
"""
from .effects import EFFECT_NAMES, analyse, light_reach, object_bounds, used_materials
from .variants import variant_name


def _vec(v):
    return "[" + ", ".join(f"{x:g}" for x in v) + "]"


def equation(found, scene):
    """The formula with only the terms that are on, as lines of text."""
    on = {name for name, f in found.items() if f.on}
    terms = []
    if "emission" in on:
        terms.append("emission_c")
    if "ambient" in on:
        terms.append("k_a · Ia_c · color_c")
    inner = []
    if "diffuse" in on:
        inner.append("k_d · color_c · max(N·L, 0)")
    if "specular" in on:
        highlights = {("anisotropic" if m.anisotropic and "anisotropy" in on else
                       "blinn" if m.highlight == "anisotropic" else m.highlight)
                      for _, m in used_materials(scene) if m.specular > 0}
        power = " or ".join({"phong": "max(R·V, 0)^n", "blinn": "max(N·H, 0)^n",
                             "anisotropic": "max(N·H, 0)^e"}[h] for h in sorted(highlights))
        weight = "k_s · F(θ)" if "fresnel" in on else "k_s"
        inner.append(f"[N·L > 0] · {weight} · specular_color_c · {power}")
    if "reflection" in on:
        terms.append("k_r · F(θ_v) · E(R_v) · specular_color_c")
    if inner:
        factors = "".join(f + " · " for f, e in (("A", "attenuation"), ("S", "spot"),
                                                   ("P", "profile"), ("V", "shadows"))
                          if e in on)
        over = "Σ lights (area lights: Σ their samples)" if "area" in on else "Σ lights"
        body = ("\n" + " " * (len(over) + len(factors) + 14) + "+ ").join(inner)
        terms.append(f"{over} {factors}Il_c · ( {body} )")
    lines = ["I_c = " + ("\n    + ".join(terms) if terms else "0")]
    if "anisotropy" in on:
        lines.append("      e = (n_u (H·T)² + n_v (H·B)²) / (1 − (N·H)²), T the object's "
                     "tangent, B = N × T")
    if "profile" in on:
        lines.append("      P = the light's candela table at (vertical angle from profile_up, "
                     "horizontal from profile_front), bilinear, its maximum 1")
    if "reflection" in on:
        lines.append("      R_v = 2 (N·V) N − V, θ_v between N and V, F the material's Fresnel "
                     "(1 for none); E(R_v): " + _reflected(scene))
    if "environment" in on:
        lines.append("      the environment E(d) = " + _environment_text(scene.environment)
                     + (", the background along each camera ray" if
                        scene.environment.background else ""))
    if "area" in on:
        lines.append("      an area sample carries Il / samples · max(cos θ_e, 0)")
    if "fog" in on:
        fog = scene.fog
        f = {"linear": f"({fog.end:g} − d) / ({fog.end:g} − {fog.start:g})",
             "exp": f"exp(−{fog.density:g} · d)",
             "exp2": f"exp(−({fog.density:g} · d)²)"}[fog.mode]
        lines.append(f"then fog: I_c ← f · I_c + (1 − f) · {_vec(fog.color)}_c,  f = {f} "
                     "clamped to [0, 1], d the distance from the eye")
    if "transparency" in on:
        lines.append("then transparency: C ← α · I + (1 − α) · C, far to near over the "
                     "opaque surface (α = opacity)")
    if "spectral" in on:
        n = scene.render.wavelengths
        lines.append(f"per band: c runs over {n} bands of 380–730 nm, each at its centre λ "
                     "(every colour's spectrum there; lights relative to D65), then "
                     "RGB = to_rgb · I (CIE 1931 2° → XYZ → linear sRGB)")
    return lines


def _environment_text(environment):
    i = f"{environment.intensity:g} · "
    if environment.kind == "color":
        return i + _vec(environment.color)
    if environment.kind == "gradient":
        return (i + f"({_vec(environment.bottom)} + t · ({_vec(environment.top)} − "
                f"{_vec(environment.bottom)})), t = (d_y + 1) / 2")
    return i + f"the image {environment.image.name} (equirectangular, bilinear)"


def _reflected(scene):
    """What a reflective surface sees, in words, and per reflective object how."""
    from .reflection import reflector_kinds
    behind = ("the environment" if scene.environment is not None else
              f"[render] background {_vec(scene.render.background)}")
    lines = []
    for obj, kind in reflector_kinds(scene):
        how = {"planar": "flat: the scene mirrored in its plane (the other objects on the "
                         "camera's side, at the image's size)",
               "cube": f"a cube map of the other objects from its box's centre, "
                       f"{scene.materials[obj.material].reflection_map_size}² texels a face",
               "environment": "no other object: " + behind}[kind]
        lines.append(f"\n        {obj.key_path} ({obj.name}): {how}")
    others = "the other objects, one bounce, over " if len(scene.objects) > 1 else ""
    return others + behind + "".join(lines)


def _ior_text(m):
    """A material's ior as explain shows it: the number, the table's name, or its rows."""
    if isinstance(m.ior, str):
        return f"ior {m.ior} (tabulated n, k)"
    if m.tabulated:
        return f"ior tabulated, {len(m.ior)} rows {m.ior[0][0]:g}–{m.ior[-1][0]:g} nm"
    return f"ior {m.ior:g}" + (f" k {m.k:g}" if m.fresnel == "conductor" else "")


def _material_line(name, m):
    parts = [f"color {_vec(m.color)}", f"k_a {m.ambient:g}", f"k_d {m.diffuse:g}",
             f"k_s {m.specular:g}"]
    if m.specular > 0:
        n = (f"n_u {m.exponents[0]:g}, n_v {m.exponents[1]:g}"
             if m.highlight == "anisotropic" else f"n {m.shininess:g}")
        parts += [f"specular_color {_vec(m.specular_color)}", n,
                  f"highlight {m.highlight}", f"fresnel {m.fresnel}"]
        if m.fresnel != "none":
            parts.append(_ior_text(m))
    if m.reflectivity > 0:
        parts.append(f"reflectivity {m.reflectivity:g}")
        if m.specular == 0:
            parts += [f"specular_color {_vec(m.specular_color)}", f"fresnel {m.fresnel}"]
    if max(m.emission) > 0:
        parts.append(f"emission {_vec(m.emission)}")
    if m.opacity < 1:
        parts.append(f"opacity {m.opacity:g}")
    return f"  materials.{name}: " + ", ".join(parts)


def _light_line(light, reach=None):
    colour = (f"blackbody {light.temperature:g} K (luminance 1)" if light.temperature is not None
              else _vec(light.color))
    parts = [light.type, f"Il = {light.intensity:g} × {colour}"]
    if light.position is not None:
        parts.append(f"at {_vec(light.position)}")
    if light.direction is not None:
        parts.append(f"direction {_vec(light.direction)}")
    if light.type != "directional":
        c, l, q = light.attenuation
        parts.append(f"A = 1 / ({c:g} + {l:g} d + {q:g} d²)")
    if light.type == "spot":
        parts.append(f"cutoff {light.cutoff_degrees:g}°, S = cos^{light.exponent:g}")
    if light.profile is not None:
        parts.append(f"profile {light.profile.name} (up {_vec(light.profile_up)}, front "
                     f"{_vec(light.profile_front)})")
    if light.type == "area":
        parts.append(f"edges {_vec(light.edge1)} {_vec(light.edge2)}, {light.samples} samples")
    if reach is not None and not reach.lights:
        parts.append(f"dropped: {reach.why}")
    elif light.shadows:
        parts.append("shadows" if reach is None or reach.shadows else
                     f"shadows dropped: {reach.why}")
    return f"  {light.key_path}: " + ", ".join(parts)


def explain(scene):
    """The report, as a string (the scene's meshes are loaded for their bounding boxes)."""
    reach = light_reach(scene, object_bounds(scene))
    found = analyse(scene, reach=reach)
    on = sorted(name for name, f in found.items() if f.on)
    out = [f"{scene.path}", f"effects on: {', '.join(on) or 'none'}",
           f"kernel variant: {variant_name(on)}", ""]
    out += equation(found, scene)
    out += ["", "terms:"]
    for name in EFFECT_NAMES:
        f = found[name]
        detail = ", ".join(f.sources) if f.on else f.why
        out.append(f"  {name:<13}{'on ' if f.on else 'off'}  {detail}")
    out += ["", f"ambient: Ia = {scene.ambient.intensity:g} × {_vec(scene.ambient.color)}",
            "materials in use:"]
    out += [_material_line(name, m) for name, m in used_materials(scene)]
    out.append("lights:")
    out += [_light_line(light, reach.get(i)) for i, light in enumerate(scene.lights)] \
        or ["  (none)"]
    out += _animation_lines(scene)
    return "\n".join(out)


def _value(v):
    return _vec(v) if isinstance(v, tuple) else f"{v:g}"


def _animation_lines(scene):
    """The frame and each track's value at it, when the scene has an [animation]."""
    a = scene.animation
    if a is None:
        return []
    from .animation import value_at
    out = ["", f"animation: frame {scene.frame} of {a.start}-{a.end} at {a.fps:g} fps "
               f"(t = {a.time_of(scene.frame):g} s)"]
    for i, track in enumerate(a.tracks):
        keys = ", ".join(f"{f}: {_value(v)}" for f, v in zip(track.frames, track.values))
        out.append(f"  tracks[{i}] {track.path} = {_value(value_at(track, scene.frame))} "
                   f"({track.interpolation} between {keys})")
    if not a.tracks:
        out.append("  (no tracks: every frame is the same scene)")
    return out
