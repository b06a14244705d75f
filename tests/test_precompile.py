"""Variants compiled in processes of their own (variants.Precompiling, used by `cost`): the
caller then loads them from Numba's cache without compiling, and what no worker began it
compiles itself."""
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent

# In a process of its own: Numba reads its cache folder once, at import.
SCRIPT = r"""
import json, sys
from renderer import jit, variants
sets = [["ambient", "diffuse"], ["diffuse", "fog"], ["diffuse", "emission"]]
before = [variants.is_cached(s) for s in sets]
compiles = []
with variants.Precompiling(sets[:2], workers=int(sys.argv[1])) as pre:
    submitted = pre.submitted
    # (Only once a worker holds a variant does the caller wait for it rather than compile
    # it itself; they are handed out one at a time: wait for both to be in the cache here,
    # so the counts below do not depend on the race.)
    import time
    deadline = time.monotonic() + 300
    while pre.submitted and not all(variants.is_cached(s) for s in sets[:2]):
        assert time.monotonic() < deadline
        time.sleep(0.05)
    loaded = {}
    for s in sets:
        count = []
        with jit.watching_compiles(lambda: count.append(1), lambda: None):
            module = pre.load(s)
        loaded[module.VARIANT] = len(count)
print(json.dumps(dict(before=before, after=[variants.is_cached(s) for s in sets],
                      submitted=submitted, compiles=loaded,
                      names=[variants.variant_name(s) for s in sets])))
"""


def _run(tmp_path, workers):
    env = dict(os.environ, SHADELINE_CACHE_DIR=str(tmp_path / "cache"),
               NUMBA_CACHE_DIR=str(tmp_path / "cache" / "numba"))
    done = subprocess.run([sys.executable, "-c", SCRIPT, str(workers)], env=env, cwd=REPO,
                          capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr
    return json.loads(done.stdout.splitlines()[-1])


@pytest.mark.slow
def test_variants_compiled_by_workers_load_without_compiling(tmp_path):
    out = _run(tmp_path, workers=1)
    a, b, c = out["names"]
    assert out["before"] == [False, False, False]
    assert out["submitted"] == sorted([a, b])
    # Both workers' variants came from the cache; the third, given to no worker, compiled
    # here; all three are cached afterwards.
    assert out["compiles"][a] == 0 and out["compiles"][b] == 0, out
    assert out["compiles"][c] > 0, out
    assert out["after"] == [True, True, True]
    # Asked again, nothing is left to hand out.
    again = _run(tmp_path, workers=1)
    assert again["submitted"] == [] and again["before"] == [True, True, True]
    assert set(again["compiles"].values()) == {0}


def test_no_workers_compiles_everything_here(tmp_path):
    out = _run(tmp_path, workers=0)
    assert out["submitted"] == []
    assert all(n > 0 for n in out["compiles"].values()), out


def test_no_workers_where_the_cache_is_not_shared(tmp_path, monkeypatch):
    # A variant folder this process cannot write: each process would compile into a private
    # folder of its own, so a worker's variant could never reach the caller.
    from renderer import variants
    monkeypatch.setenv("SHADELINE_CACHE_DIR", str(tmp_path / "cache"))
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path / "cache" / "numba"))
    (tmp_path / "cache" / "variants").mkdir(parents=True)
    real_access = os.access
    refused = str(tmp_path / "cache" / "variants")

    def access(path, mode, **kw):
        if str(path) == refused and mode & os.W_OK:
            return False
        return real_access(path, mode, **kw)

    monkeypatch.setattr(os, "access", access)
    with variants.Precompiling([["diffuse", "fog"]], workers=1) as pre:
        assert pre.submitted == []
    monkeypatch.setattr(os, "access", real_access)
    assert variants._shared_cache()


TAKE_BACK = r"""
import json, sys
from renderer import jit, variants
sets = [["ambient", "diffuse"], ["diffuse", "fog"], ["diffuse", "emission"]]
with variants.Precompiling(sets, workers=1) as pre:
    # One worker holds the first; the others are not handed out yet: the caller takes the
    # last back and compiles it here, and asking again finds it gone.
    count = []
    with jit.watching_compiles(lambda: count.append(1), lambda: None):
        took = pre.take_back(sets[2])
    again = pre.take_back(sets[2])
    first = pre.take_back(sets[0])
    loads = {}
    for s in sets:
        n = []
        with jit.watching_compiles(lambda: n.append(1), lambda: None):
            pre.load(s)
        loads[variants.variant_name(s)] = len(n)
print(json.dumps(dict(took=took, compiled=len(count), again=again, first=first,
                      cached=[variants.is_cached(s) for s in sets], loads=loads)))
"""


@pytest.mark.slow
def test_the_caller_takes_back_what_no_worker_holds(tmp_path):
    env = dict(os.environ, SHADELINE_CACHE_DIR=str(tmp_path / "cache"),
               NUMBA_CACHE_DIR=str(tmp_path / "cache" / "numba"))
    done = subprocess.run([sys.executable, "-c", TAKE_BACK], env=env, cwd=REPO,
                          capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr
    out = json.loads(done.stdout.splitlines()[-1])
    assert out["took"] is True and out["compiled"] > 0
    assert out["again"] is None            # nothing left of it to take
    assert out["first"] is False           # the worker's
    assert out["cached"] == [True, True, True]
    # The worker's first and the one taken back load without compiling (the second is the
    # worker's or the caller's, as the race goes).
    first_name, _, last_name = list(out["loads"])
    assert out["loads"][first_name] == 0 and out["loads"][last_name] == 0


FIRST_RENDER = r"""
import json, sys
from numba.core import event
import renderer
from renderer import variants, warmup
from renderer.effects import scene_effects
from renderer.scene_file import load_scene
warmup.decline()
scene = load_scene(sys.argv[1], overrides=["render.width=64", "render.height=48"])
effects = scene_effects(scene)
with variants.Precompiling([effects], workers=1) as pre:
    submitted = pre.submitted
    with event.install_recorder("numba:compile") as recorder:
        image = renderer.render(scene).rgba
    has = variants.compiling_elsewhere(effects) is not None
compiled = sorted({e.data["dispatcher"].py_func.__qualname__ for _, e in recorder.buffer})
print(json.dumps(dict(submitted=submitted, compiled=compiled, has=has,
                      image=image.tobytes().hex())))
"""


@pytest.mark.slow
def test_a_render_whose_variant_a_worker_compiles_compiles_its_band_kernel_meanwhile(tmp_path):
    # cost's first configuration: its variant goes to a worker and the render compiles the
    # band kernel and its callees (pipeline._variant), then loads the worker's variant; the
    # same pixels as a render that compiled everything itself.
    scene = str(REPO / "scenes" / "default.toml")
    outs = []
    for workers_cache in ("a", "b"):
        env = dict(os.environ, SHADELINE_CACHE_DIR=str(tmp_path / workers_cache),
                   NUMBA_CACHE_DIR=str(tmp_path / workers_cache / "numba"))
        script = FIRST_RENDER if workers_cache == "a" else FIRST_RENDER.replace(
            "workers=1", "workers=0")
        done = subprocess.run([sys.executable, "-c", script, scene], env=env, cwd=REPO,
                              capture_output=True, text=True, timeout=600)
        assert done.returncode == 0, done.stderr
        outs.append(json.loads(done.stdout.splitlines()[-1]))
    with_worker, alone = outs
    assert len(with_worker["submitted"]) == 1 and alone["submitted"] == []
    assert "_illuminate_points" not in with_worker["compiled"]
    assert {"render_bands", "_shade_chunk", "_shade_pixel_row",
            "_shade_pixel_row_direct"} <= set(with_worker["compiled"])
    assert "_illuminate_points" in alone["compiled"]
    assert with_worker["has"] is False            # loaded: no longer a worker's
    assert with_worker["image"] == alone["image"]
