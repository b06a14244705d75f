"""What a scene file may hold: the validators (a value in, the converted value out, or
`_Invalid`), the schema of every table (key -> validator, SCENE_FORMAT.md), and how values
and key paths are shown in messages. scene_file.py reads tables against it; a track's key
is looked up in it (`_key_validator`)."""
import difflib
import math
import re
from datetime import date, datetime, time

from .scene import (FOG_MODES, FRESNEL_MODELS, HIGHLIGHTS, IOR_TABLES, LIGHT_TYPES,
                    NORMAL_MODES, PRIMITIVE_PARAMS, PRIMITIVES, SHADING_MODES, TANGENT_MODES)


class _Invalid(Exception):
    """A value that breaks the contract; `at` extends the key path (e.g. "[1]")."""

    def __init__(self, message, at=""):
        super().__init__(message)
        self.message = message
        self.at = at



# ---------------------------------------------------------------------------------------
# Showing values in messages
# ---------------------------------------------------------------------------------------

def _show(value, depth=0):
    """A value as TOML would write it, short (for messages)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return _quote(value if len(value) <= 40 else value[:37] + "...")
    if isinstance(value, int):
        return str(value) if abs(value) < 10 ** 30 else "a very large integer"
    if isinstance(value, float):
        return repr(value)
    if isinstance(value, (datetime, date, time)):
        return value.isoformat()
    if isinstance(value, dict):
        return "a table"
    if isinstance(value, list):
        if depth > 2:
            return "[...]"
        items = [_show(v, depth + 1) for v in value[:6]] + (["..."] if len(value) > 6 else [])
        return "[" + ", ".join(items) + "]"
    return repr(value)


def _quote(text):
    """A string as TOML would write it, with control and line-breaking characters escaped
    so that a message stays on one line."""
    return '"' + "".join(_escape(c) for c in text) + '"'


def _escape(c):
    if c in '"\\':
        return "\\" + c
    if c.isprintable() and c not in "\u2028\u2029":
        return c
    return {"\n": "\\n", "\r": "\\r", "\t": "\\t"}.get(c, f"\\u{ord(c):04x}")


def _choices(options):
    return ", ".join(f'"{o}"' for o in options)


def _did_you_mean(word, known):
    close = difflib.get_close_matches(str(word), list(known), n=1)
    return f"did you mean '{close[0]}'?" if close else None


def _table_key(name):
    """A table name as it appears in a key path: bare when TOML allows, else quoted."""
    return name if re.fullmatch(r"[A-Za-z0-9_-]+", name) else _quote(name)


# ---------------------------------------------------------------------------------------
# Validators: value in, converted value out, or _Invalid
# ---------------------------------------------------------------------------------------

def _finite(value):
    """Any finite number (ints become floats; bools are not numbers)."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise _Invalid(f"expected a number, got {_show(value)}")
    try:
        x = float(value)
    except OverflowError:
        x = math.inf
    if not math.isfinite(x):
        raise _Invalid(f"expected a finite number, got {_show(value)}")
    return x


# What a validator's key holds, for [[animation.tracks]]: only numbers and vectors animate.
_finite.holds = "number"


def _real(condition, test):
    """A finite number for which `test` holds; `condition` says so in words."""
    def check(value):
        x = _finite(value)
        if not test(x):
            raise _Invalid(f"expected a number {condition}, got {_show(value)}")
        return x
    check.holds = "number"
    return check


def _integer(condition, test):
    """An integer (not a float, not a bool) for which `test` holds."""
    def check(value):
        if isinstance(value, bool) or not isinstance(value, int) or not test(value):
            raise _Invalid(f"expected an integer {condition}, got {_show(value)}")
        return value
    return check


def _choice(options):
    """One of the strings `options`, with a suggestion for a near miss."""
    def check(value):
        if not isinstance(value, str) or value not in options:
            hint = _did_you_mean(value, options) if isinstance(value, str) else None
            raise _Invalid(f"expected one of {_choices(options)}, got {_show(value)}"
                           + (f" ({hint})" if hint else ""))
        return value
    return check


def _boolean(value):
    if not isinstance(value, bool):
        raise _Invalid(f"expected true or false, got {_show(value)}")
    return value


def _string(value):
    if not isinstance(value, str):
        raise _Invalid(f"expected a string, got {_show(value)}")
    return value


def _vec3(element=_finite):
    """Exactly 3 numbers, each checked by `element`; a bad one is reported at key[i]."""
    def check(value):
        if not isinstance(value, list) or len(value) != 3:
            raise _Invalid(f"expected 3 numbers, got {_show(value)}")
        out = []
        for i, v in enumerate(value):
            try:
                out.append(element(v))
            except _Invalid as e:
                raise _Invalid(e.message, f"[{i}]") from None
        return tuple(out)
    check.holds = "vector"
    return check


def _unit(v):
    """v scaled to unit length (robust to huge components), or None for the zero vector."""
    m = max(abs(c) for c in v)
    if m == 0.0:
        return None
    u = tuple(c / m for c in v)
    n = math.hypot(*u)
    return tuple(c / n for c in u)


def _direction(value):
    v = _vec3()(value)
    u = _unit(v)
    if u is None:
        raise _Invalid(f"expected a nonzero direction, got {_show(value)}")
    return u


_direction.holds = "vector"


def _scale(value):
    """A nonzero number s (meaning [s, s, s]) or 3 nonzero numbers; negative mirrors."""
    if isinstance(value, list):
        return _vec3(_NONZERO)(value)
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise _Invalid(f"expected a number or 3 numbers, got {_show(value)}")
    s = _NONZERO(value)
    return (s, s, s)


_scale.holds = "number or vector"


def _attenuation(value):
    """[c, l, q], each >= 0, not all zero."""
    v = _vec3(_NONNEG)(value)
    if not any(v):
        raise _Invalid(f"expected [c, l, q] not all zero, got {_show(value)}")
    return v


_attenuation.holds = "vector"


def _tangent(value):
    """An object's tangent: "radial", "uv", or a nonzero vec3 axis (made unit length)."""
    if isinstance(value, str):
        return _choice(TANGENT_MODES)(value)
    if not isinstance(value, list):
        raise _Invalid(f"expected {_choices(TANGENT_MODES)} or 3 numbers (an axis), "
                       f"got {_show(value)}")
    return _direction(value)


def _ior(value):
    """A refractive index: a number > 0, the name of a tabulated material, or rows
    [wavelength_nm, n, k] in increasing wavelength (a tuple of float triples)."""
    expected = (f"expected a number > 0, one of {_choices(IOR_TABLES)}, or an array of "
                "[wavelength_nm, n, k] rows")
    if isinstance(value, str):
        if value not in IOR_TABLES:
            hint = _did_you_mean(value, IOR_TABLES)
            raise _Invalid(f"{expected}, got {_show(value)}" + (f" ({hint})" if hint else ""))
        return value
    if isinstance(value, list):
        if not value:
            raise _Invalid(f"{expected}, got an empty array")
        rows = []
        for i, row in enumerate(value):
            if not isinstance(row, list) or len(row) != 3:
                raise _Invalid(f"expected a row [wavelength_nm, n, k], got {_show(row)}", f"[{i}]")
            checked = []
            for j, check in enumerate((_POSITIVE, _POSITIVE, _NONNEG)):
                try:
                    checked.append(check(row[j]))
                except _Invalid as e:
                    raise _Invalid(e.message, f"[{i}][{j}]") from None
            if rows and checked[0] <= rows[-1][0]:
                raise _Invalid(f"expected wavelengths in increasing order, got {checked[0]!r} "
                               f"after {rows[-1][0]!r}", f"[{i}][0]")
            rows.append(tuple(checked))
        return tuple(rows)
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise _Invalid(f"{expected}, got {_show(value)}")
    return _POSITIVE(value)


# A track may animate a numeric ior (a table or a name does not animate).
_ior.holds = "number"


def _is_square(n):
    return n >= 1 and math.isqrt(n) ** 2 == n


_NONNEG = _real(">= 0", lambda x: x >= 0)
_POSITIVE = _real("> 0", lambda x: x > 0)
_NONZERO = _real("other than 0", lambda x: x != 0)
_COEFFICIENT = _real("in [0, 1]", lambda x: 0 <= x <= 1)
_SQUARE = _integer("that is a perfect square >= 1 (1, 4, 9, 16, ...)", _is_square)
_COLOUR = _vec3(_NONNEG)


# ---------------------------------------------------------------------------------------
# The schema: per table, key -> validator (SCENE_FORMAT.md)
# ---------------------------------------------------------------------------------------

RENDER_KEYS = {
    "width": _integer(">= 1", lambda n: n >= 1),
    "height": _integer(">= 1", lambda n: n >= 1),
    "shading": _choice(SHADING_MODES),
    "samples": _SQUARE,
    "perspective_correct": _boolean,
    "background": _COLOUR,
    "cull_backfaces": _boolean,
    "exposure": _finite,
    "wavelengths": _integer(">= 3", lambda n: n >= 3),
}

CAMERA_KEYS = {
    "position": _vec3(),
    "look_at": _vec3(),
    "up": _direction,
    "fov": _real("in (0, 180)", lambda x: 0 < x < 180),
    "near": _POSITIVE,
    "far": _POSITIVE,
}

AMBIENT_KEYS = {"color": _COLOUR, "intensity": _NONNEG}

MATERIAL_KEYS = {
    "color": _COLOUR,
    "ambient": _COEFFICIENT,
    "diffuse": _COEFFICIENT,
    "specular": _COEFFICIENT,
    "specular_color": _COLOUR,
    "shininess": _NONNEG,
    "highlight": _choice(HIGHLIGHTS),
    "fresnel": _choice(FRESNEL_MODELS),
    "ior": _ior,
    "k": _NONNEG,
    "emission": _COLOUR,
    "opacity": _COEFFICIENT,
    "shininess_u": _NONNEG,
    "shininess_v": _NONNEG,
    "reflectivity": _COEFFICIENT,
    "reflection_map_size": _integer("in [8, 4096]", lambda n: 8 <= n <= 4096),
}

LIGHT_COMMON_KEYS = {
    "type": _choice(LIGHT_TYPES),
    "color": _COLOUR,
    "intensity": _NONNEG,
    "shadows": _boolean,
    "temperature": _real("in [1000, 40000] (kelvin)", lambda x: 1000 <= x <= 40000),
    # Extensions of the contract: shadow-map settings, for the accuracy study to vary.
    "shadow_map_size": _integer("in [16, 8192]", lambda n: 16 <= n <= 8192),
    "shadow_filter": _integer("in [0, 8]", lambda n: 0 <= n <= 8),
    "shadow_bias": _NONNEG,
}

#: a point or spot light's profile (an IES LM-63 file, read in _light) and its frame
PROFILE_KEYS = {"profile": _string, "profile_up": _direction, "profile_front": _direction}

LIGHT_TYPE_KEYS = {
    "directional": {"direction": _direction},
    "point": {"position": _vec3(), "attenuation": _attenuation, **PROFILE_KEYS},
    "spot": {"position": _vec3(), "direction": _direction,
             "cutoff": _real("in (0, 90]", lambda x: 0 < x <= 90),
             "exponent": _NONNEG, "attenuation": _attenuation, **PROFILE_KEYS},
    "area": {"position": _vec3(), "edge1": _vec3(), "edge2": _vec3(),
             "samples": _SQUARE, "attenuation": _attenuation},
}

LIGHT_REQUIRED = {
    "directional": ("direction",),
    "point": ("position",),
    "spot": ("position", "direction"),
    "area": ("position", "edge1", "edge2"),
}

OBJECT_KEYS = {
    "name": _string,
    "primitive": _choice(PRIMITIVES),
    "mesh": _string,
    "material": _string,
    "translate": _vec3(),
    "rotate": _vec3(),
    "scale": _scale,
    "shading": _choice(SHADING_MODES),
    "normals": _choice(NORMAL_MODES),
    "crease_angle": _real("in [0, 180]", lambda x: 0 <= x <= 180),
    "tangent": _tangent,
}

PARAM_KEYS = {
    "radius": _POSITIVE,
    "size": _POSITIVE,
    "height": _POSITIVE,
    "major_radius": _POSITIVE,
    "minor_radius": _POSITIVE,
    "segments": _integer(">= 3", lambda n: n >= 3),
    "rings": _integer(">= 2", lambda n: n >= 2),
    "subdivisions": _integer("in [0, 10]", lambda n: 0 <= n <= 10),
    "divisions": _integer(">= 1", lambda n: n >= 1),
}
# The torus needs three rings to enclose its tube.
TORUS_PARAM_KEYS = {**PARAM_KEYS, "rings": _integer(">= 3", lambda n: n >= 3)}

FOG_KEYS = {
    "mode": _choice(FOG_MODES),
    "color": _COLOUR,
    "start": _finite,
    "end": _finite,
    "density": _NONNEG,
}

#: [environment]: one of color, top + bottom, or image (checked in scene_file._environment)
ENVIRONMENT_KEYS = {
    "color": _COLOUR,
    "top": _COLOUR,
    "bottom": _COLOUR,
    "image": _string,
    "intensity": _NONNEG,
}

TOP_LEVEL = ("render", "camera", "ambient", "materials", "lights", "objects", "fog",
             "environment", "animation")

# TOML keys whose dataclass field has another name (the unit goes into the name).
FIELD_NAMES = {"fov": "fov_y_degrees", "rotate": "rotate_degrees",
               "crease_angle": "crease_angle_degrees", "cutoff": "cutoff_degrees"}


def _params_of(primitive):
    """The parameter validators of one primitive."""
    keys = TORUS_PARAM_KEYS if primitive == "torus" else PARAM_KEYS
    return {k: keys[k] for k in PRIMITIVE_PARAMS[primitive]}


def _owners(groups, exclude, noun):
    """key -> words naming the groups other than `exclude` that have it ("spot and area lights")."""
    owners = {}
    for group, keys in groups.items():
        if group != exclude:
            for key in keys:
                owners.setdefault(key, []).append(group)
    return {k: _and(v) + " " + noun for k, v in owners.items()}


def _and(words):
    return words[0] if len(words) == 1 else ", ".join(words[:-1]) + " and " + words[-1]



def _path_text(parts):
    text = ""
    for p in parts:
        text += f"[{p}]" if isinstance(p, int) else ("." if text else "") + _table_key(p)
    return text



def _key_validator(tables, parts):
    """The validator of the key at `parts` when it holds a number or a vector of numbers (a
    component of a vector counts as a number), else _Invalid saying why it cannot animate."""
    shown = _path_text(parts)
    element = isinstance(parts[-1], int)
    key_parts = parts[:-1] if element else parts
    schema = _schema_at(tables, key_parts)
    key = key_parts[-1] if key_parts else None
    if schema is None or not isinstance(key, str):
        raise _Invalid(f"{shown} is not a key of the scene a track can animate (expected "
                       "a path like objects[0].rotate, camera.position, lights[1].intensity "
                       "or materials.NAME.shininess)")
    if key not in schema:
        hint = _did_you_mean(key, schema)
        raise _Invalid(f"{shown}: unknown key" + (f" ({hint})" if hint else ""))
    check = schema[key]
    holds = getattr(check, "holds", None)
    if holds is None:
        raise _Invalid(f"{shown} holds no number or vector of numbers, so no track can "
                       "animate it")
    if element:
        if holds == "number":
            raise _Invalid(f"{_path_text(key_parts)} holds a number, not a vector: "
                           f"{shown} is not a key")
        return _finite
    return check


def _schema_at(tables, parts):
    """The key -> validator table of the scene table `parts[:-1]` names, or None."""
    head = parts[:-1]
    tables_by_name = {"render": RENDER_KEYS, "camera": CAMERA_KEYS, "ambient": AMBIENT_KEYS,
                      "fog": FOG_KEYS, "environment": ENVIRONMENT_KEYS}
    if len(head) == 1 and head[0] in tables_by_name:
        return tables_by_name[head[0]]
    if len(head) == 2 and head[0] == "materials" and isinstance(head[1], str):
        return MATERIAL_KEYS
    if len(head) == 2 and head[0] in ("lights", "objects") and isinstance(head[1], int):
        entries = tables.get(head[0])
        if not isinstance(entries, list) or head[1] >= len(entries):
            n = len(entries) if isinstance(entries, list) else 0
            raise _Invalid(f"index {head[1]} is past the end of {head[0]}, which has {n} "
                           f"entr{'y' if n == 1 else 'ies'}")
        entry = entries[head[1]] if isinstance(entries[head[1]], dict) else {}
        if head[0] == "lights":
            kind = entry.get("type")
            return {**LIGHT_COMMON_KEYS, **LIGHT_TYPE_KEYS.get(
                kind, {k: v for t in LIGHT_TYPE_KEYS.values() for k, v in t.items()})}
        primitive = entry.get("primitive")
        return {**OBJECT_KEYS, **(_params_of(primitive) if primitive in PRIMITIVES
                                  else PARAM_KEYS)}
    return None
