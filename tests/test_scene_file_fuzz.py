"""The scene front end: TOML -> --set overrides -> validated scene objects (SCENE_FORMAT.md).
The files are test_scene_file.py (good scenes: values and defaults, and the helpers the others
share) / _validation / _overrides / _fuzz.

Fuzz: any TOML document gives a Scene or a SceneError, never another exception.
"""
import math
from datetime import date

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from renderer.errors import SceneError
from renderer.scene import (FOG_MODES, FRESNEL_MODELS, HIGHLIGHTS, LIGHT_TYPES, NORMAL_MODES,
                            PRIMITIVE_PARAMS, PRIMITIVES, SHADING_MODES, Scene)
from renderer.scene_file import apply_override, check_scene, override_shading, parse_scene
from tests.test_scene_file import parse


# ---------------------------------------------------------------------------------------
# Fuzz: any TOML document gives a Scene or a SceneError, never another exception
# ---------------------------------------------------------------------------------------

def emit(value):
    """A value as inline TOML."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if math.isnan(value):
            return "nan"
        if math.isinf(value):
            return "inf" if value > 0 else "-inf"
        return repr(value)
    if isinstance(value, str):
        return '"' + "".join(emit_char(c) for c in value) + '"'
    if isinstance(value, date):
        return value.isoformat()
    if isinstance(value, list):
        return "[" + ", ".join(emit(v) for v in value) + "]"
    return "{" + ", ".join(f"{emit(str(k))} = {emit(v)}" for k, v in value.items()) + "}"


def emit_char(c):
    """One character of a TOML basic string: control characters, quote and backslash escaped."""
    if c in '"\\':
        return "\\" + c
    return f"\\u{ord(c):04x}" if ord(c) < 0x20 or c == "\x7f" else c


def emit_document(doc):
    return "".join(f"{emit(str(k))} = {emit(v)}\n" for k, v in doc.items())


def test_emitter_round_trips():
    import tomllib
    doc = {"render": {"width": 3, "x": [1.5, "a\"b\\c\n\x7f\U0001f600é", True, date(2020, 1, 2)]},
           "lights": [{"type": "point", "k y": {}}], "": -0.0}
    assert tomllib.loads(emit_document(doc)) == doc


KNOWN_KEYS = sorted({"width", "height", "shading", "samples", "perspective_correct", "background",
                     "cull_backfaces", "exposure", "position", "look_at", "up", "fov", "near",
                     "far", "color", "intensity", "ambient", "diffuse", "specular",
                     "specular_color", "shininess", "highlight", "fresnel", "ior", "k", "emission",
                     "opacity", "type", "shadows", "direction", "attenuation", "cutoff",
                     "exponent", "edge1", "edge2", "name", "primitive", "mesh", "material",
                     "translate", "rotate", "scale", "normals", "crease_angle", "mode", "start",
                     "end", "density"} | {k for p in PRIMITIVE_PARAMS.values() for k in p})
TOP = ["render", "camera", "ambient", "materials", "lights", "objects", "fog"]
WORDS = sorted(set(SHADING_MODES + HIGHLIGHTS + FRESNEL_MODELS + LIGHT_TYPES + PRIMITIVES
                   + NORMAL_MODES + FOG_MODES + ("default", "plastic", "missing.obj", "", ".")))

names = st.one_of(st.text("abcxyz_-. \"'[]=\\", max_size=8),
                  st.text(st.characters(blacklist_categories=("Cs",)), max_size=8))
keys = st.one_of(st.sampled_from(KNOWN_KEYS), names)
numbers = st.one_of(st.integers(-10, 10), st.integers(), st.floats(), st.sampled_from(
    [0, 1, 0.0, -0.0, 1e-320, 1e308, -1e308, math.nan, math.inf, -math.inf]))
scalars = st.one_of(numbers, st.booleans(), st.sampled_from(WORDS), names, st.dates())
vec3s = st.lists(numbers, min_size=3, max_size=3)
values = st.recursive(
    st.one_of(scalars, vec3s),
    lambda inner: st.one_of(st.lists(inner, max_size=4), st.dictionaries(keys, inner, max_size=4)),
    max_leaves=12)
tables = st.dictionaries(keys, values, max_size=8)
# Lights and objects with a good type or primitive, so that the checks beyond it run too.
lights = st.builds(lambda kind, rest: {"type": kind, **rest}, st.sampled_from(LIGHT_TYPES), tables)
objects = st.builds(lambda prim, rest: {"primitive": prim, **rest}, st.sampled_from(PRIMITIVES), tables)
top_values = st.one_of(
    tables,
    st.lists(st.one_of(tables, lights, objects), max_size=3),
    st.dictionaries(st.one_of(st.sampled_from(["plastic", "default"]), names), tables, max_size=3),
    values)
random_documents = st.dictionaries(st.one_of(st.sampled_from(TOP), names), top_values, max_size=8)

# Documents of the contract's own keys with mostly sensible values, to reach the deeper checks.
CONTRACT_KEYS = {
    "render": ["width", "height", "shading", "samples", "perspective_correct", "background",
               "cull_backfaces", "exposure"],
    "camera": ["position", "look_at", "up", "fov", "near", "far"],
    "ambient": ["color", "intensity"],
    "material": ["color", "ambient", "diffuse", "specular", "specular_color", "shininess",
                 "highlight", "fresnel", "ior", "k", "emission", "opacity"],
    "light": ["color", "intensity", "shadows", "position", "direction", "attenuation", "cutoff",
              "exponent", "edge1", "edge2", "samples"],
    "object": ["name", "mesh", "material", "translate", "rotate", "scale", "shading", "normals",
               "crease_angle"] + sorted({k for p in PRIMITIVE_PARAMS.values() for k in p}),
    "fog": ["mode", "color", "start", "end", "density"],
}
sensible = st.one_of(st.integers(0, 5), st.sampled_from([1, 4, 9, 16, 640]),
                     st.floats(0.01, 2.0), st.lists(st.floats(-2, 2), min_size=3, max_size=3),
                     st.sampled_from(WORDS), st.booleans(), values)


def contract_table(kind, max_size=4):
    return st.dictionaries(st.sampled_from(CONTRACT_KEYS[kind]), sensible, max_size=max_size)


contract_documents = st.fixed_dictionaries({}, optional={
    "render": contract_table("render"),
    "camera": contract_table("camera"),
    "ambient": contract_table("ambient"),
    "materials": st.dictionaries(st.sampled_from(["plastic", "default", "m"]),
                                 contract_table("material"), max_size=2),
    "lights": st.lists(st.builds(lambda kind, rest: {"type": kind, **rest},
                                 st.sampled_from(LIGHT_TYPES), contract_table("light", 6)),
                       max_size=2),
    "objects": st.lists(st.builds(lambda prim, rest: {"primitive": prim, **rest},
                                  st.sampled_from(PRIMITIVES), contract_table("object", 3)),
                        max_size=2),
    "fog": contract_table("fog"),
})
documents = st.one_of(random_documents, contract_documents)
override_keys = st.one_of(
    st.sampled_from(["render.width", "camera.fov", "lights[0].color", "lights[2].type",
                     "materials.red.shininess", "objects[0].material", "render.width.x",
                     "fog.mode", "objects[1].translate[0]", "render", "x.y"]),
    st.text(max_size=12))
overrides = st.one_of(st.just([]), st.lists(st.one_of(
    st.builds(lambda k, v: f"{k}={emit(v)}", override_keys, values),
    st.builds(lambda k, v: f"{k}={v}", override_keys, names),
    st.text(max_size=16)), max_size=3))


@pytest.fixture(scope="module")
def fuzz_dir(tmp_path_factory):
    folder = tmp_path_factory.mktemp("fuzz")
    (folder / "plastic").write_text("")         # a mesh name the fuzzer may use
    return folder


@pytest.mark.slow
@settings(max_examples=400, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(doc=documents, sets=overrides)
def test_fuzz_gives_a_scene_or_a_scene_error(fuzz_dir, doc, sets):
    text = emit_document(doc)
    path = fuzz_dir / "fuzz.toml"
    try:
        scene = parse_scene(text, path, sets)
    except SceneError as e:
        assert str(e).startswith(str(path))
        scene = None
    # the file path agrees with the text path, and the shading and refusal steps never crash
    path.write_text(text)
    problems = check_scene(path, sets)
    assert all(isinstance(e, SceneError) for e in problems)
    assert (scene is None) == bool(problems)
    if scene is not None:
        assert isinstance(scene, Scene)
        assert override_shading(scene, "flat").render.shading == "flat"


@settings(max_examples=200, deadline=None)
@given(text=st.text(max_size=80))
def test_fuzz_any_text(text):
    try:
        assert isinstance(parse(text), Scene)
    except SceneError as e:
        assert e.file == "scene.toml"


@settings(max_examples=200, deadline=None)
@given(assignment=st.text(max_size=30))
def test_fuzz_any_assignment(assignment):
    tables = {"render": {"width": 3}, "lights": [{"type": "point"}], "materials": {}}
    try:
        apply_override(tables, assignment, "scene.toml")
    except SceneError as e:
        assert "--set" in e.message
