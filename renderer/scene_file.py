"""The scene front end: TOML text -> `--set` overrides -> validated, frozen scene objects.

Three layers, in the manner of pbrt-v4's parser:
  1. syntax: `tomllib` turns the text into plain dicts (its line and column kept on error);
  2. overrides: each `--set KEY=VALUE` edits those dicts, in order (`apply_override`);
  3. validation: a small schema per table (key -> validator, in scene_schema.py) turns the
     dicts into the dataclasses of `scene.py`, every default filled in.
Validation happens here and only here. It never stops at the first problem: every problem
goes into a `_Problems` list, so `check_scene` (for `shadeline validate`) reports them all
and `load_scene` raises the first. The contract is SCENE_FORMAT.md; `--set` is CLI.md (its
key paths and values: scene_keys.py).

An `[animation]` makes the file a sequence of frames (`SceneSource`): the table is read from
the tables with the overrides applied; the scene of frame f is then the file's tables with
every track's value at f assigned as a `--set` would (renderer/animation.py computes the
values), then the overrides, then validated. A problem that only some frame has names it.
"""
import copy
import dataclasses
import math
import os
import tomllib
from pathlib import Path
from types import MappingProxyType

from .errors import SceneError
from .scene import (INTERPOLATIONS, LIGHT_TYPES, PRIMITIVE_PARAMS, PRIMITIVES, SHADING_MODES,
                    Ambient, Animation, Camera, Environment, Fog, Light, Material, RenderSettings, Scene,
                    SceneObject, Track)
from .scene_keys import _assign, _parse_key, parse_key, parse_value  # noqa: F401 (the API)
from .scene_schema import (AMBIENT_KEYS, CAMERA_KEYS, ENVIRONMENT_KEYS, FIELD_NAMES, FOG_KEYS,
                           LIGHT_COMMON_KEYS, LIGHT_REQUIRED, LIGHT_TYPE_KEYS, MATERIAL_KEYS,
                           OBJECT_KEYS, PARAM_KEYS, RENDER_KEYS, TOP_LEVEL, _choice, _choices,
                           _did_you_mean, _Invalid, _key_validator, _owners, _params_of,
                           _path_text, _POSITIVE, _show, _string, _table_key, _unit)

# Below this sine of the angle between two vectors they count as parallel.
PARALLEL_SINE = 1e-6


# ---------------------------------------------------------------------------------------
# Public API
# ---------------------------------------------------------------------------------------

def load_scene(path, overrides=(), frame=None):
    """Read, override and validate a scene file (the scene of animation frame `frame`; by
    default the animation's first, frame 1 without one); raise the first problem as a
    SceneError."""
    return read_scene(path, overrides).scene(frame)


def check_scene(path, overrides=(), frames=None):
    """Every problem of a scene file (a list of SceneError, empty when the scene is valid), in
    every frame of `frames` (by default the animation's start to end)."""
    return read_scene(path, overrides).check(frames)


def parse_scene(text, path="<string>", overrides=(), frame=None):
    """A scene from TOML text; `path` names it in messages and anchors its mesh paths."""
    return SceneSource.from_text(text, path, overrides).scene(frame)


def read_scene(path, overrides=()):
    """The scene file at `path` read once (a SceneSource), its overrides applied to it."""
    # Read the bytes ourselves, so an unreadable file and non-UTF-8 text get their own message.
    try:
        data = Path(path).read_bytes()
    except (OSError, ValueError) as e:
        reason = getattr(e, "strerror", None) or str(e)
        return SceneSource.broken(path, SceneError(path, None,
                                                   f"cannot read scene file: {reason}"))
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as e:
        return SceneSource.broken(path, SceneError(
            path, None, f"invalid TOML: not UTF-8 text (byte {e.start})"))
    return SceneSource.from_text(text, path, overrides)


def scene_of_frame(scene, frame):
    """The scene of animation frame `frame` of the file `scene` was read from (the same file
    tables and overrides), validated; raises its first problem (naming the frame)."""
    source = SceneSource(copy.deepcopy(dict(scene.source)), scene.path, scene.overrides)
    return source.scene(frame)


def apply_override(tables, assignment, file):
    """Apply one `--set KEY=VALUE` to the raw tables, in place (CLI.md)."""
    key, sep, text = assignment.partition("=")
    key = key.strip()
    if not sep or not key:
        raise SceneError(file, None, f"--set {assignment}: expected KEY=VALUE")
    try:
        parts = _parse_key(key)
        _assign(tables, parts, parse_value(text))
    except _Invalid as e:
        raise SceneError(file, key, f"--set {assignment}: {e.message}") from None


def override_shading(scene, mode):
    """The scene with [render].shading = mode and no per-object shading (CLI `--shading`)."""
    if mode not in SHADING_MODES:
        raise SceneError(scene.path, "render.shading",
                         f"--shading: expected one of {_choices(SHADING_MODES)}, got {_show(mode)}")
    raw = copy.deepcopy(dict(scene.raw))
    if isinstance(raw.get("render"), dict):
        raw["render"]["shading"] = mode
    else:
        raw["render"] = {"shading": mode}
    for table in raw.get("objects") or ():
        if isinstance(table, dict):
            table.pop("shading", None)
    return dataclasses.replace(
        scene,
        render=dataclasses.replace(scene.render, shading=mode),
        objects=tuple(dataclasses.replace(o, shading=None) for o in scene.objects),
        raw=MappingProxyType(raw))


# ---------------------------------------------------------------------------------------
# The three layers, sharing one path for load and check
# ---------------------------------------------------------------------------------------

class _Problems(list):
    """The SceneErrors found so far, in the order found."""

    def __init__(self, file):
        super().__init__()
        self.file = str(file)

    def add(self, key_path, message):
        self.append(SceneError(self.file, key_path, message))


class SceneSource:
    """A scene file read once: its tables as read, the overrides, its [animation], and the
    problems of the file itself (syntax, a bad override, a bad [animation]); `scene(f)` and
    `frame_problems(f)` make and check the scene of frame f."""

    def __init__(self, tables, path, overrides, problems=None):
        self.path = path
        self.tables = tables                     # the file's tables, never changed
        self.overrides = tuple(overrides)
        self.problems = _Problems(path)
        if problems is not None:                 # unreadable: no tables at all
            self.problems.extend(problems)
            self.animation, self.overridden = None, None
            return
        # The tables with the overrides, in order; a bad one is reported and skipped.
        self.overridden = copy.deepcopy(tables)
        for assignment in self.overrides:
            try:
                apply_override(self.overridden, assignment, path)
            except SceneError as e:
                self.problems.append(e)
        # The animation as the overrides leave it; its tracks apply to the file's tables.
        self.animation = _animation(self.overridden, self.problems, tables)
        self._static = None

    @classmethod
    def broken(cls, path, error):
        return cls(None, path, (), problems=[error])

    @classmethod
    def from_text(cls, text, path, overrides):
        try:
            tables = tomllib.loads(text)
        except tomllib.TOMLDecodeError as e:
            return cls.broken(path, SceneError(path, None, f"invalid TOML: {e}"))
        except (ValueError, RecursionError) as e:   # a 5000-digit integer, arrays nested too deep
            return cls.broken(path, SceneError(path, None,
                                               f"invalid TOML: {type(e).__name__}: {e}"))
        return cls(tables, path, overrides)

    @property
    def frames(self):
        """The frames a render without --frames covers: start..end, or frame 1."""
        return self.animation.frames if self.animation is not None else range(1, 2)

    @property
    def animated(self):
        return self.animation is not None and bool(self.animation.tracks)

    def _validate_static(self):
        """(scene, problems) of the tables with the overrides and no track applied."""
        if self._static is None:
            problems = _Problems(self.path)
            scene = _validate(self.overridden, Path(str(self.path)), problems)
            self._static = (scene, list(problems))
        return self._static

    def frame_problems(self, frame):
        """(scene or None, problems) of frame `frame`; a problem that the scene without its
        tracks does not have too names the frame."""
        if self.problems:
            if self.overridden is None:
                return None, list(self.problems)
            return None, list(self.problems) + self._validate_static()[1]
        frame = self.frames[0] if frame is None else int(frame)
        if not self.animated:
            scene, problems = self._validate_static()
        else:
            tables = copy.deepcopy(self.tables)
            problems = _Problems(self.path)
            from .animation import track_values
            # Tracks first, then the overrides (so an override of a tracked key wins).
            for i, (parts, value) in enumerate(track_values(self.animation, frame)):
                try:
                    _assign(tables, parts, _as_toml(value))
                except _Invalid as e:
                    problems.add(f"animation.tracks[{i}].path", e.message)
            for assignment in self.overrides:
                apply_override(tables, assignment, self.path)
            scene = _validate(tables, Path(str(self.path)), problems)
            static = {(p.key_path, p.message) for p in self._validate_static()[1]}
            problems = [p if (p.key_path, p.message) in static else p.at_frame(frame)
                        for p in problems]
        if problems:
            return None, list(problems)
        return dataclasses.replace(scene, animation=self.animation, frame=frame,
                                   source=MappingProxyType(self.tables),
                                   overrides=self.overrides), []

    def scene(self, frame=None):
        """The validated scene of frame `frame` (default: the first); raises its first problem."""
        scene, problems = self.frame_problems(frame)
        if problems:
            raise problems[0]
        return scene

    def check(self, frames=None):
        """Every problem of the frames `frames` (default: start..end): the file's own once, a
        frame's own at the first frame that has it, with how many more frames have it."""
        if self.problems:
            return self.frame_problems(None)[1]
        found, later = {}, {}
        for frame in (self.frames if frames is None else frames):
            for p in self.frame_problems(frame)[1]:
                key = (p.key_path, p.message) if p.frame is None else (p.key_path, "frame")
                if key not in found:
                    found[key] = p
                elif p.frame is not None:
                    later[key] = later.get(key, 0) + 1
            if not self.animated:
                break                            # every frame is the same scene
        out = []
        for key, p in found.items():
            if later.get(key):
                n = later[key]
                p = SceneError(p.file, p.key_path, f"{p.message} (and in {n} more "
                                                   f"frame{'s' if n > 1 else ''})", p.frame)
            out.append(p)
        return out


def _as_toml(value):
    """A track's value as the tables hold it (vectors as lists, as TOML reads them)."""
    return list(value) if isinstance(value, tuple) else value


# ---------------------------------------------------------------------------------------
# Reading one table
# ---------------------------------------------------------------------------------------

def _join(where, key):
    return f"{where}.{_table_key(key)}" if where else _table_key(key)


def _read_table(table, schema, where, problems, what="", elsewhere=None):
    """Validate each key of `table` by `schema`: the good values by key; problems recorded.

    `what` names the kind of table for unknown keys ("a point light"); `elsewhere` maps a
    key this kind lacks to the kinds that have it.
    """
    values = {}
    for key, value in table.items():
        path = _join(where, key)
        check = schema.get(key)
        if check is None:
            problems.add(path, _unknown_key(key, schema, what, elsewhere or {}))
            continue
        try:
            values[key] = check(value)
        except _Invalid as e:
            problems.add(path + e.at, e.message)
    return values


def _unknown_key(key, schema, what, elsewhere):
    if key in elsewhere:
        hint = f"only {elsewhere[key]} have it"
    else:
        hint = _did_you_mean(key, schema) or "expected one of: " + ", ".join(schema)
    return f"unknown key{' for ' + what if what else ''} ({hint})"


def _fields(values):
    """Validated TOML keys -> dataclass keyword arguments."""
    return {FIELD_NAMES.get(k, k): v for k, v in values.items()}


def _table(tables, name, problems):
    """The top-level table `name` ({} when absent), or {} with a problem when not a table."""
    table = tables.get(name, {})
    if not isinstance(table, dict):
        problems.add(name, f"expected a table, got {_show(table)}")
        return {}
    return table


def _array_of_tables(tables, name, problems, where=None):
    """(index, table) of each entry of the array of tables `name` (at key path `where`,
    default `name`); bad entries reported."""
    where = where or name
    array = tables.get(name, [])
    if not isinstance(array, list):
        problems.add(where, f"expected an array of tables ([[{where}]]), got {_show(array)}")
        return []
    good = []
    for i, table in enumerate(array):
        if isinstance(table, dict):
            good.append((i, table))
        else:
            problems.add(f"{where}[{i}]", f"expected a table, got {_show(table)}")
    return good


# ---------------------------------------------------------------------------------------
# Validation, table by table
# ---------------------------------------------------------------------------------------

def _validate(tables, path, problems):
    """The Scene the tables describe; every problem found goes into `problems`."""
    # Refuse unknown top-level keys first: they are often a misspelt table.
    for key in tables:
        if key not in TOP_LEVEL:
            problems.add(_table_key(key), _unknown_key(key, TOP_LEVEL, "", {}))
    # Then each table, in the order of the contract.
    render = _read_table(_table(tables, "render", problems), RENDER_KEYS, "render", problems)
    camera = _camera(_table(tables, "camera", problems), problems)
    ambient = _read_table(_table(tables, "ambient", problems), AMBIENT_KEYS, "ambient", problems)
    materials = _materials(tables, problems)
    lights = [_light(i, t, path, problems)
              for i, t in _array_of_tables(tables, "lights", problems)]
    objects = [_object(i, t, path, materials, problems)
               for i, t in _array_of_tables(tables, "objects", problems)]
    environment = _environment(tables, path, problems)
    _check_reflection_bands(render, materials, objects, environment, problems)
    return Scene(
        path=path,
        render=RenderSettings(**render),
        camera=camera,
        ambient=Ambient(**ambient),
        materials=MappingProxyType(materials),
        lights=tuple(light for light in lights if light is not None),
        objects=tuple(objects),
        fog=_fog(tables, problems),
        environment=environment,
        raw=MappingProxyType(tables),
    )


def _camera(table, problems):
    before = len(problems)
    values = _read_table(table, CAMERA_KEYS, "camera", problems)
    camera = Camera(**_fields(values))
    # Check how the keys fit together only when each one is fine on its own.
    if len(problems) == before:
        _check_camera(camera, table, problems)
    return camera


def _check_camera(camera, table, problems):
    if not camera.near < camera.far:
        problems.add("camera.far" if "far" in table else "camera.near",
                     f"expected near < far, got near = {camera.near!r}, far = {camera.far!r}")
    # Halves cannot overflow, and give the view direction as well as the difference does.
    view = _unit(tuple(a / 2 - p / 2 for a, p in zip(camera.look_at, camera.position)))
    if camera.look_at == camera.position or view is None:
        problems.add("camera.look_at" if "look_at" in table else "camera.position",
                     "must differ from the camera position, both are "
                     + _show(list(camera.position)))
    elif _parallel(camera.up, view):
        which = "" if "up" in table else f"the default up {_show(list(camera.up))} "
        problems.add("camera.up", f"{which}must not be parallel to the view direction "
                                  "(from position to look_at)")


def _parallel(a, b):
    """Whether a and b (nonzero) point along one line."""
    a, b = _unit(a), _unit(b)
    cross = (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])
    return math.hypot(*cross) <= PARALLEL_SINE


def _materials(tables, problems):
    """name -> Material, "default" included unless the scene redefines it."""
    materials = {"default": Material()}
    for name, table in _table(tables, "materials", problems).items():
        where = f"materials.{_table_key(name)}"
        if not isinstance(table, dict):
            problems.add(where, f"expected a table ([{where}]), got {_show(table)}")
            table = {}
        values = _read_table(table, MATERIAL_KEYS, where, problems)
        # The anisotropic exponents default to shininess (filled in, for the settings).
        for key in ("shininess_u", "shininess_v"):
            values.setdefault(key, values.get("shininess", Material.shininess))
        materials[name] = Material(name=name, **values)
        if materials[name].tabulated and "k" in table:
            problems.add(f"{where}.k", "a tabulated ior gives k too: remove k, or give ior as a "
                                       "number")
    return materials


def _light(i, table, scene_path, problems):
    """The Light of [[lights]] entry i, or None when its type is missing or unknown."""
    where = f"lights[{i}]"
    if "type" not in table:
        problems.add(f"{where}.type", f"missing required key (one of {_choices(LIGHT_TYPES)})")
        return None
    try:
        kind = LIGHT_COMMON_KEYS["type"](table["type"])
    except _Invalid as e:
        problems.add(f"{where}.type", e.message)
        return None
    # Check the keys this type knows, then the ones it needs.
    before = len(problems)
    schema = {**LIGHT_COMMON_KEYS, **LIGHT_TYPE_KEYS[kind]}
    values = _read_table(table, schema, where, problems, what=f"a {kind} light",
                         elsewhere=_owners(LIGHT_TYPE_KEYS, kind, "lights"))
    for key in LIGHT_REQUIRED[kind]:
        if key not in table:
            problems.add(f"{where}.{key}", f"missing required key for a {kind} light")
    if "profile" in values:
        values["profile"] = _profile(values["profile"], scene_path, f"{where}.profile", problems)
    if "temperature" in table and "color" in table:
        problems.add(f"{where}.temperature", "give color or temperature, not both (a "
                                             "temperature is the light's colour)")
    light = Light(key_path=where, **_fields(values))
    if ("profile_front" in values or "profile_up" in values) and len(problems) == before \
            and _parallel_or_zero(light.profile_up, light.profile_front):
        problems.add(f"{where}.profile_front", "expected a direction not parallel to "
                                               "profile_up")
    if kind == "area" and len(problems) == before and _parallel_or_zero(light.edge1, light.edge2):
        problems.add(f"{where}.edge2", "expected edge1 x edge2 nonzero (edges neither zero "
                                       "nor parallel)")
    return light


def _parallel_or_zero(a, b):
    return _unit(a) is None or _unit(b) is None or _parallel(a, b)


def _object(i, table, scene_path, materials, problems):
    """The SceneObject of [[objects]] entry i."""
    where = f"objects[{i}]"
    primitive = table.get("primitive") if table.get("primitive") in PRIMITIVES else None
    # Exactly one of primitive / mesh.
    has = [k for k in ("primitive", "mesh") if k in table]
    if len(has) != 1:
        problems.add(where, "expected exactly one of the keys 'primitive' and 'mesh', got "
                     + ("both" if has else "neither"))
    # The keys of this kind of object: the common ones and its primitive's parameters.
    if primitive:
        schema, what = {**OBJECT_KEYS, **_params_of(primitive)}, f"a {primitive}"
        elsewhere = _owners(PRIMITIVE_PARAMS, primitive, "primitives")
    elif "mesh" in table and "primitive" not in table:
        schema, what = OBJECT_KEYS, "a mesh object"
        elsewhere = _owners({"built-in": PARAM_KEYS}, None, "primitives")
    else:
        # A bad primitive: its parameters cannot be judged, so let them pass unchecked.
        schema, what, elsewhere = {**OBJECT_KEYS, **{k: _any for k in PARAM_KEYS}}, "", {}
    values = _read_table(table, schema, where, problems, what, elsewhere)
    params = {k: values.pop(k) for k in list(values) if k in PARAM_KEYS}
    # Resolve the mesh and the material by name.
    if "mesh" in values:
        values["mesh"] = _mesh_path(values["mesh"], scene_path, f"{where}.mesh", problems)
    if "material" in values and values["material"] not in materials:
        name = values["material"]
        hint = _did_you_mean(name, materials) or "the scene has " + _choices(materials)
        problems.add(f"{where}.material", f"unknown material {_show(name)} ({hint})")
    if values.get("tangent") == "uv" and "primitive" in table:
        problems.add(f"{where}.tangent", 'tangent = "uv" needs a mesh file with texture '
                     'coordinates; a primitive has none (use "radial" or an axis)')
    params = {**PRIMITIVE_PARAMS[primitive], **params} if primitive else {}
    values.setdefault("name", f"object {i}")
    return SceneObject(index=i, key_path=where, params=MappingProxyType(params), **_fields(values))


def _any(value):
    return value


def _mesh_path(written, scene_path, where, problems):
    """The mesh file, relative to the scene's folder; a problem when it cannot be read."""
    path = Path(os.path.abspath(scene_path.parent / written)) if written else scene_path.parent
    shown = written
    try:
        if not path.exists():
            problems.add(where, f"file not found: {shown}" + _resolved(written, path))
        elif not path.is_file():
            problems.add(where, f"not a file: {shown}" + _resolved(written, path))
        elif not os.access(path, os.R_OK):
            problems.add(where, f"cannot read file: {shown} (permission denied)")
    except (OSError, ValueError) as e:
        problems.add(where, f"cannot read file: {shown} ({e})")
    return path


def _profile(written, scene_path, where, problems):
    """A light's profile file, relative to the scene's folder, read as LM-63 (renderer/
    profile.py: cached, so packing reads it again for free); a problem naming the file's line
    when it is not valid."""
    before = len(problems)
    path = _mesh_path(written, scene_path, where, problems)
    if len(problems) > before:
        return path
    from .profile import ProfileError, load
    try:
        load(path)
    except ProfileError as e:
        problems.add(where, f"{written}: " + (f"line {e.line}: " if e.line else "") + e.message)
    return path


def _resolved(written, path):
    return "" if str(path) == written else f" (looked for {path})"


def _fog(tables, problems):
    """The Fog of the [fog] table, or None when there is none."""
    if "fog" not in tables:
        return None
    before = len(problems)
    table = _table(tables, "fog", problems)
    fog = Fog(**_read_table(table, FOG_KEYS, "fog", problems))
    if len(problems) == before and fog.mode == "linear" and fog.start == fog.end:
        problems.add("fog.end" if "end" in table else "fog.start",
                     f"expected end != start for linear fog, both are {fog.start!r}")
    return fog


def _environment(tables, scene_path, problems):
    """The Environment of the [environment] table, or None when there is none: exactly one
    of color, top and bottom (both), or image (a file OpenImageIO reads, every texel finite)."""
    if "environment" not in tables:
        return None
    before = len(problems)
    table = _table(tables, "environment", problems)
    values = _read_table(table, ENVIRONMENT_KEYS, "environment", problems)
    given = [k for k in ("color", "top", "bottom", "image") if k in table]
    if "color" in given and len(given) > 1:
        other = next(k for k in given if k != "color")
        problems.add(f"environment.{other}", "give color, or top and bottom, or image, "
                                             "not color and " + other)
    elif "image" in given and len(given) > 1:
        other = next(k for k in given if k != "image")
        problems.add(f"environment.{other}", f"give top and bottom, or image, not image and "
                                             f"{other}")
    elif "top" in given and "bottom" not in given:
        problems.add("environment.bottom", "missing: top needs bottom (a sky gradient)")
    elif "bottom" in given and "top" not in given:
        problems.add("environment.top", "missing: bottom needs top (a sky gradient)")
    elif not given:
        problems.add("environment", "expected color, or top and bottom, or image")
    if "image" in values and len(problems) == before:
        written = values["image"]
        values["image"] = _mesh_path(written, scene_path, "environment.image", problems)
        if len(problems) == before:
            from .environment import EnvironmentImageError, load_image
            try:
                load_image(values["image"])
            except EnvironmentImageError as e:
                problems.add("environment.image", f"{written}: {e}")
    if len(problems) > before:
        return None
    render = tables.get("render")
    shown = not (isinstance(render, dict) and "background" in render)
    return Environment(**values, background=shown)


def _check_reflection_bands(render, materials, objects, environment, problems):
    """Reflections are RGB only: k_r F E specular_color would need the environment and the
    reflected images per band. Refused with wavelengths > 3 (an environment that is only the
    background needs no bands: its colour is added, never multiplied)."""
    if render.get("wavelengths", 3) <= 3:
        return
    used = {getattr(o, "material", None) for o in objects}
    for name in sorted(n for n in used if n in materials):
        if materials[name].reflectivity > 0:
            problems.add(f"materials.{_table_key(name)}.reflectivity",
                         f"reflections are rendered in RGB only: reflectivity > 0 cannot be "
                         f"combined with render.wavelengths = {render['wavelengths']} "
                         "(use 3, or reflectivity 0)")
            return


# ---------------------------------------------------------------------------------------
# [animation] and [[animation.tracks]]
# ---------------------------------------------------------------------------------------

def _any_integer(value):
    if isinstance(value, bool) or not isinstance(value, int):
        raise _Invalid(f"expected an integer, got {_show(value)}")
    return value


ANIMATION_KEYS = {"start": _any_integer, "end": _any_integer, "fps": _POSITIVE,
                  "tracks": _any}
TRACK_KEYS = {"path": _string, "frames": _any, "values": _any,
              "interpolation": _choice(INTERPOLATIONS)}
TRACK_REQUIRED = ("path", "frames", "values")


def _animation(tables, problems, target):
    """The Animation of the [animation] table of `tables` (None when there is none), its
    tracks' paths checked in the tables `target` they apply to; problems recorded."""
    if "animation" not in tables:
        return None
    before = len(problems)
    table = _table(tables, "animation", problems)
    values = _read_table(table, ANIMATION_KEYS, "animation", problems)
    values.pop("tracks", None)
    animation = Animation(**values)
    if len(problems) == before and animation.start > animation.end:
        problems.add("animation.end" if "end" in table else "animation.start",
                     f"expected start <= end, got start = {animation.start}, "
                     f"end = {animation.end}")
    tracks, seen = [], {}
    for i, track in _array_of_tables(table, "tracks", problems, where="animation.tracks"):
        # Two tracks of one path (however it is written) are an error.
        try:
            parts = tuple(_parse_key(track["path"])) if isinstance(track.get("path"), str) \
                else None
        except _Invalid:
            parts = None
        if parts in seen:
            problems.add(f"animation.tracks[{i}].path",
                         f"{_path_text(parts)} is animated already by "
                         f"animation.tracks[{seen[parts]}] (two tracks of one path)")
            continue
        if parts is not None:
            seen[parts] = i
        made = _track(i, track, target, problems)
        if made is not None:
            tracks.append(made)
    return dataclasses.replace(animation, tracks=tuple(tracks))


def _track(i, table, target, problems):
    """The Track of [[animation.tracks]] entry i (applying to the tables `target`), or None
    when it is broken."""
    where = f"animation.tracks[{i}]"
    before = len(problems)
    values = _read_table(table, TRACK_KEYS, where, problems, what="a track")
    for key in TRACK_REQUIRED:
        if key not in table:
            problems.add(f"{where}.{key}", "missing required key for a track")
    if len(problems) > before:
        return None
    # The path: one --set takes, to a key that holds a number or a vector of numbers.
    try:
        parts = _parse_key(values["path"])
        check = _key_validator(target, parts)
        _assign(copy.deepcopy(target), parts, 0.0)     # a --set of it would be refused
    except _Invalid as e:
        problems.add(f"{where}.path", e.message)
        return None
    frames = values["frames"]
    if (not isinstance(frames, list) or not frames
            or not all(isinstance(f, int) and not isinstance(f, bool) for f in frames)):
        problems.add(f"{where}.frames", f"expected a non-empty array of integers, got "
                                        f"{_show(frames)}")
        return None
    if any(b <= a for a, b in zip(frames, frames[1:])):
        problems.add(f"{where}.frames", f"expected strictly increasing frames, got "
                                        f"{_show(frames)}")
        return None
    keyed = values["values"]
    if not isinstance(keyed, list) or len(keyed) != len(frames):
        count = f"{len(keyed)} values" if isinstance(keyed, list) else _show(keyed)
        problems.add(f"{where}.values", f"expected an array of {len(frames)} values, one per "
                                        f"key frame, got {count}")
        return None
    # Each value valid for its key, and all of one kind (numbers, or vectors).
    plain = []
    for j, value in enumerate(keyed):
        try:
            check(value)
        except _Invalid as e:
            problems.add(f"{where}.values[{j}]{e.at}", f"for {values['path']}: {e.message}")
            continue
        if isinstance(value, list) != isinstance(keyed[0], list):
            problems.add(f"{where}.values[{j}]", "expected the same kind of value at every "
                                                 f"key frame as values[0], got {_show(value)}")
            continue
        plain.append(tuple(float(v) for v in value) if isinstance(value, list)
                     else float(value))
    if len(problems) > before:
        return None
    return Track(path=values["path"], frames=tuple(frames), values=tuple(plain),
                 interpolation=values.get("interpolation", "linear"))
