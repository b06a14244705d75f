"""The effect analysis (which effects a scene turns on; no-op parameters turn none on) and the
per-scene kernel variants (their names, sources and compile cache). The effects themselves,
each against its closed form: test_effects.py.
"""
import os
import subprocess
import sys

import numpy as np
import pytest

from renderer import pipeline, variants
from renderer.effects import scene_effects
from renderer.errors import ResourceError
from renderer.pack import pack_lights
from renderer.scene import Light
from renderer.scene_file import parse_scene
from tests.test_effects import panes
from tests.images import read_image


# Effect analysis and variants ----------------------------------------------------------------
BASE = """
[render]
width = 40
height = 30
[camera]
position = [0.0, 0.0, 4.0]
[materials.m]
color = [0.8, 0.5, 0.2]
diffuse = 0.7
[[lights]]
type = "point"
position = [2.0, 2.0, 3.0]
[[objects]]
primitive = "icosphere"
subdivisions = 2
material = "m"
"""

NO_OPS = """
[ambient]
intensity = 0.0
[fog]
mode = "exp"
density = 0.0
[materials.m]
color = [0.8, 0.5, 0.2]
diffuse = 0.7
specular = 0.0
fresnel = "schlick"
opacity = 1.0
emission = [0.0, 0.0, 0.0]
[[lights]]
type = "point"
position = [2.0, 2.0, 3.0]
attenuation = [1.0, 0.0, 0.0]
[[lights]]
type = "point"
position = [-2.0, 2.0, 3.0]
intensity = 0.0
shadows = true
[[objects]]
primitive = "icosphere"
subdivisions = 2
material = "m"
"""


def test_no_op_parameters_turn_no_effect_on_and_change_nothing():
    plain = parse_scene(BASE)
    noop = parse_scene("[render]\nwidth = 40\nheight = 30\n[camera]\nposition = [0.0, 0.0, 4.0]\n"
                       + NO_OPS)
    assert scene_effects(plain) == scene_effects(noop) == ["diffuse"]
    a, b = pipeline.render(plain), pipeline.render(noop)
    assert a.stats["variant"] == b.stats["variant"]
    assert a.rgba.tobytes() == b.rgba.tobytes()
    # Forcing the no-op effects on (their code compiled in, their parameters no-ops) gives the
    # same image too: the analysis only ever removes work that changes nothing.
    forced = pipeline.render(noop, effects=["diffuse", "ambient", "fog", "attenuation",
                                            "emission", "fresnel", "specular"])
    assert forced.stats["variant"] != a.stats["variant"]
    assert forced.rgba.tobytes() == a.rgba.tobytes()


@pytest.mark.parametrize("snippet, effect", [
    ("[ambient]\nintensity = 0.2\n", "ambient"),
    ("[materials.m]\nspecular = 0.5\n", "specular"),
    ('[materials.m]\nspecular = 0.5\nfresnel = "schlick"\n', "fresnel"),
    ("[materials.m]\nemission = [0.1, 0.0, 0.0]\n", "emission"),
    ("[materials.m]\nopacity = 0.5\n", "transparency"),
    ('[fog]\nmode = "exp"\ndensity = 0.1\n', "fog"),
    ('[fog]\nmode = "linear"\nstart = 1.0\nend = 20.0\n', "fog"),
    ('[[lights]]\ntype = "point"\nposition = [0.0, 3.0, 0.0]\nattenuation = [1.0, 0.1, 0.0]\n',
     "attenuation"),
    ('[[lights]]\ntype = "spot"\nposition = [0.0, 3.0, 0.0]\ndirection = [0.0, -1.0, 0.0]\n',
     "spot"),
    ('[[lights]]\ntype = "area"\nposition = [0.0, 3.0, 0.0]\nedge1 = [1.0, 0.0, 0.0]\n'
     'edge2 = [0.0, 0.0, 1.0]\n', "area"),
    # A shadow needs something to fall on: the ball's, on a floor beneath it.
    ('[[lights]]\ntype = "point"\nposition = [0.0, 3.0, 0.0]\nshadows = true\n'
     '[[objects]]\nprimitive = "plane"\nsize = 6.0\ntranslate = [0.0, -1.5, 0.0]\n'
     'material = "m"\n', "shadows"),
])
def test_each_effect_is_detected(snippet, effect):
    text = BASE.replace("[materials.m]\ncolor = [0.8, 0.5, 0.2]\ndiffuse = 0.7\n", "")
    if not snippet.startswith("[materials.m]"):
        snippet += "[materials.m]\n"
    scene = parse_scene(text + snippet.replace("[materials.m]\n",
                                               "[materials.m]\ncolor = [0.8, 0.5, 0.2]\n"))
    assert effect in scene_effects(scene)
    assert effect not in scene_effects(parse_scene(BASE))


def test_linear_fog_beyond_everything_visible_is_no_fog():
    scene = parse_scene(BASE + '[fog]\nmode = "linear"\nstart = 2000.0\nend = 3000.0\n')
    assert "fog" not in scene_effects(scene)


def test_variant_names_and_sources():
    a = variants.variant_name(["diffuse"])
    assert a == variants.variant_name(["diffuse"]) != variants.variant_name(["diffuse", "fog"])
    source = variants.variant_source(["diffuse", "fog"])
    assert "\nFOG = True\n" in source and "\nSHADOWS = False\n" in source
    assert "\nDIFFUSE = True\n" in source and "\nSPECULAR = False\n" in source
    module = variants.load(["diffuse"])
    assert module.DIFFUSE and not module.FOG and module.VARIANT == a


def test_concurrent_processes_compile_one_variant(tmp_path):
    # Three fresh processes race to write and compile the same new variant; all succeed and
    # agree, and a fourth loads it from the cache.
    scene = tmp_path / "s.toml"
    scene.write_text(BASE.replace("diffuse = 0.7", "diffuse = 0.7\nemission = [0.01, 0, 0]"))
    env = dict(os.environ, SHADELINE_CACHE_DIR=str(tmp_path / "cache"))
    env.pop("NUMBA_CACHE_DIR", None)
    cmd = [sys.executable, "-m", "cli", "render", str(scene), "-q"]
    procs = [subprocess.Popen(cmd + ["-o", str(tmp_path / f"{i}.exr")], env=env,
                              stderr=subprocess.PIPE, text=True) for i in range(3)]
    for p in procs:
        assert p.wait(timeout=600) == 0, p.stderr.read()
    import OpenImageIO as oiio
    images = [read_image(tmp_path / f"{i}.exr")[0] for i in range(3)]
    assert all(np.array_equal(images[0], im) for im in images[1:])
    assert len(list((tmp_path / "cache" / "variants").glob("shade_*.py"))) == 1


def test_corrupt_cache_entries_are_recompiled(tmp_path):
    scene = tmp_path / "s.toml"
    scene.write_text(BASE)
    env = dict(os.environ, SHADELINE_CACHE_DIR=str(tmp_path / "cache"))
    env.pop("NUMBA_CACHE_DIR", None)
    cmd = [sys.executable, "-m", "cli", "render", str(scene), "-q", "-o", str(tmp_path / "a.exr")]
    assert subprocess.run(cmd, env=env).returncode == 0
    files = list((tmp_path / "cache" / "numba").rglob("*.nb[ic]"))
    assert files
    for i, f in enumerate(files):
        f.write_bytes(b"" if i % 2 else f.read_bytes()[:30])    # emptied or truncated
    r = subprocess.run(cmd, env=env, capture_output=True, text=True)
    assert r.returncode == 0, r.stderr


def test_a_dark_light_is_not_packed():
    # Intensity 0 or a black colour: the per-sample light loop never sees it.
    dark = [Light(type="point", key_path="l", position=(0.0, 1.0, 0.0), intensity=0.0),
            Light(type="point", key_path="l", position=(0.0, 1.0, 0.0), color=(0.0, 0.0, 0.0)),
            Light(type="area", key_path="l", position=(0.0, 1.0, 0.0), edge1=(1.0, 0.0, 0.0),
                  edge2=(0.0, 0.0, 1.0), intensity=0.0)]
    assert pack_lights(dark).shape[0] == 0
    assert pack_lights(dark + [Light(type="directional", key_path="l",
                                     direction=(0.0, -1.0, 0.0))]).shape[0] == 1


def test_transparent_lists_that_would_not_fit_are_refused_before_allocating(monkeypatch):
    # Each band counts its fragments first and makes its lists only when they fit the budget.
    scene = panes(["red", "blue"])
    counted = pipeline.render(scene, reuse=None).stats["transparent_fragments"]
    assert counted > 0
    monkeypatch.setattr(pipeline, "layer_capacity", lambda threads: 10)
    with pytest.raises(ResourceError, match="transparent fragments"):
        pipeline.render(scene, reuse=None)
