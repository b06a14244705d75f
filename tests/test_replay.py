"""A warm `shadeline render` without Numba (renderer/replay.py): the argument types it keys
on against Numba's own, the symbols it registers against Numba's, and real processes that
export, replay, miss and rerun with Numba, each image against Numba's pixel for pixel."""
import collections
import json
import os
import pickle
import re
import struct
import subprocess
import sys
from pathlib import Path

import numba
import numpy as np
import OpenImageIO as oiio
import pytest
from hypothesis import given
from hypothesis import strategies as st

from renderer import jit, jit_replayed, replay
from renderer.cache import cache_dir

REPO = Path(__file__).resolve().parents[1]


# -------------------------------------------------------------------------------------------
# Argument types

Pair = collections.namedtuple("Pair", "a b")

DTYPES = [np.float32, np.float64, np.int8, np.int32, np.int64, np.uint8, np.uint16, np.bool_]


@st.composite
def arrays(draw):
    dtype = draw(st.sampled_from(DTYPES))
    shape = tuple(draw(st.lists(st.integers(1, 4), min_size=0, max_size=3)))
    a = np.zeros(shape, dtype)
    view = draw(st.sampled_from(["as is", "transposed", "strided"]))
    if view == "transposed":
        a = a.T
    elif view == "strided" and a.ndim:
        a = a[::2]
    if draw(st.booleans()):
        a.flags.writeable = False
    return a


scalars = st.one_of(st.booleans(), st.integers(-2 ** 63, 2 ** 63 - 1),
                    st.floats(allow_nan=True), st.sampled_from(
                        [np.float32(1.5), np.int32(3), np.uint8(7), np.bool_(True),
                         np.int64(-2)]))
values = st.recursive(st.one_of(arrays(), scalars, st.none()),
                      lambda inner: st.one_of(
                          st.lists(inner, max_size=3).map(tuple),
                          st.tuples(inner, inner).map(lambda t: Pair(*t))),
                      max_leaves=6)


@given(values)
def test_the_key_of_a_value_is_the_key_of_numbas_type_of_it(value):
    assert replay.value_key(value) == replay.type_key(numba.typeof(value))


@pytest.mark.parametrize("value", [
    np.zeros(3, [("x", np.float32), ("y", np.int32)]),          # a record array
    np.frombuffer(b"\0" * 17, np.uint8)[1:].view(np.float64),   # unaligned
    2 ** 63, "text", [1, 2], np.zeros(2).view(np.ndarray).view(np.matrix)])
def test_a_value_of_another_kind_is_a_miss(value):
    with pytest.raises(replay.Miss):
        replay.value_key(value)


def test_types_the_store_does_not_hold_have_no_key():
    assert replay.type_key(numba.types.unicode_type) is None
    assert replay.type_key(numba.types.UniTuple(numba.types.unicode_type, 2)) is None
    assert replay.type_key(jit.shading_entry_type) is None


# -------------------------------------------------------------------------------------------
# What the replaying process registers, and what it may not load

def test_the_symbols_replay_registers_are_the_ones_numba_registered():
    import llvmlite.binding as ll
    from numba import _dynfunc, _helperlib
    from numba.core.runtime import _nrt_python
    from numba.core.registry import cpu_target
    from numba.core.runtime import nrt
    nrt.rtsys.initialize(cpu_target.target_context)      # Numba's registrations all made
    math = replay.registered_math(_helperlib)
    assert "atan2" in math and "frexp" not in math       # (frexp is the C library's)
    table = replay.symbol_table(_helperlib, _dynfunc, _nrt_python, math)
    for name in ("numba_do_raise", "numba_gil_ensure", "numba_unpickle", "NRT_MemInfo_alloc_aligned",
                 "NRT_adapt_ndarray_from_python", "PyExc_TypeError", "_Py_NoneStruct", "atan2"):
        assert name in table
    differ = [n for n, address in table.items() if ll.address_of_symbol(n) != address]
    assert differ == []
    assert table["PyExc_ValueError"] == id(ValueError) and table["_Py_NoneStruct"] == id(None)


def test_the_store_is_read_without_anything_of_numbas(tmp_path):
    path = tmp_path / "s.pickle"
    path.write_bytes(pickle.dumps(dict(format=replay.FORMAT, kernels={numba.int64: 1})))
    assert replay._read(path) is None
    path.write_bytes(pickle.dumps(dict(format=replay.FORMAT, kernels={}, cfuncs={})))
    assert replay._read(path)["kernels"] == {}
    path.write_bytes(b"\x80\x04truncated")
    assert replay._read(path) is None
    assert replay._consts_plain([np.dtype(np.float32), "x", 1.5])
    assert not replay._consts_plain([numba.float32])


def test_the_stamp_follows_numbas_settings(monkeypatch):
    before = replay.stamp()
    monkeypatch.setenv("NUMBA_OPT", "1")
    assert replay.stamp() != before
    monkeypatch.delenv("NUMBA_OPT")
    assert replay.stamp() == before


def test_a_process_with_numba_never_engages():
    assert replay.engage() is False and not replay.engaged()


def test_the_replaying_jit_has_every_name_the_renderer_takes_from_jit():
    taken = set()
    sources = list((REPO / "renderer").glob("*.py")) + list((REPO / "cli").glob("*.py"))
    for path in sources:
        text = path.read_text()
        for block in re.findall(r"from (?:\.|renderer\.)jit import (\([^)]*\)|[^\n]*)", text):
            taken |= {n for n in re.findall(r"[A-Za-z_]\w*", block.split("#")[0])
                      if n != "noqa"}
        taken |= set(re.findall(r"\bjit\.([A-Za-z_]\w*)\b", text)) - {"py"}
    taken -= {"export_for_replay"}              # numba's side only (guarded by REPLAYING)
    assert taken and [n for n in sorted(taken) if not hasattr(jit_replayed, n)] == []


# -------------------------------------------------------------------------------------------
# Real processes

PROBE = r"""
import json, os, sys
args, report = json.loads(sys.argv[1]), sys.argv[2]
import cli.main
status = None
try:
    cli.main.main(args)
except SystemExit as e:
    status = e.code
from renderer import replay
with open(report, "w") as f:
    json.dump({"status": status, "numba": "numba" in sys.modules,
               "replayed": replay.engaged(),
               "linker": type(replay._runtime.linker).__name__ if replay._runtime else None,
               "missed": os.environ.get("SHADELINE_REPLAY_MISSED")}, f)
"""


@pytest.fixture(scope="module")
def place(tmp_path_factory):
    """A cache folder of its own (the replay store, meshes, variants) over the user's
    Numba cache (warm: the suite's other tests filled it)."""
    root = tmp_path_factory.mktemp("replay")
    env = {k: v for k, v in os.environ.items() if k not in ("NUMBA_DISABLE_JIT",)}
    env["NUMBA_CACHE_DIR"] = os.environ.get("NUMBA_CACHE_DIR") or str(cache_dir() / "numba")
    env["SHADELINE_CACHE_DIR"] = str(root / "cache")
    env.pop(replay.SWITCH, None)
    return root, env


def shadeline(place, *args, switch=None, linker=None):
    root, env = place
    env = dict(env)
    if switch is not None:
        env[replay.SWITCH] = switch
    if linker is not None:
        env[replay.LINKER] = linker
    report = root / "report.json"
    report.unlink(missing_ok=True)
    r = subprocess.run([sys.executable, "-c", PROBE, json.dumps([str(a) for a in args]),
                        str(report)], cwd=root, env=env, capture_output=True, text=True,
                       timeout=600)
    assert r.returncode == 0 and report.exists(), r.stderr
    out = json.loads(report.read_text())
    assert out["status"] == 0, r.stderr
    out["stdout"] = r.stdout
    return out


def pixels(path):
    image = oiio.ImageInput.open(str(path))
    try:
        return image.read_image("uint8")
    finally:
        image.close()


def the_store(place):
    root, env = place
    stores = list((Path(env["SHADELINE_CACHE_DIR"]) / "replay").glob("*.pickle"))
    assert len(stores) == 1
    return stores[0]


SCENE = ["--width", "96", "--height", "72"]


@pytest.mark.parametrize("shading", ["phong", "gouraud", "flat"])
def test_a_replayed_render_is_numbas_pixel_for_pixel_without_numba(place, shading):
    root, _ = place
    args = ["render", REPO / "scenes" / "default.toml", *SCENE, "--shading", shading, "-q"]
    first = shadeline(place, *args, "-o", root / f"numba-{shading}.png", switch="0")
    assert first["numba"] and not first["replayed"]
    # (Exported by a render with Numba: the first, or one rerun after a miss.)
    shadeline(place, *args, "-o", root / f"export-{shading}.png")
    for threads, linker in (("1", "elf"), ("2", "elf"), ("2", "llvm")):
        out = root / f"replay-{shading}-{threads}-{linker}.png"
        second = shadeline(place, *args, "--threads", threads, "-o", out, linker=linker)
        assert second["replayed"] and not second["numba"] and second["missed"] is None
        assert second["linker"] == {"elf": "ElfLinker", "llvm": "LlvmLinker"}[linker]
        assert np.array_equal(pixels(out), pixels(root / f"numba-{shading}.png"))


def test_the_elf_linker_takes_only_what_it_can_link(place):
    root, _ = place
    shadeline(place, "render", REPO / "scenes" / "default.toml", *SCENE, "-q", "-o",
              root / "a.png")
    data = pickle.loads(the_store(place).read_bytes())
    assert data["elf"] and data["cpu_key"] == replay.cpu_key()
    code = bytearray(next(iter(data["objects"].values())))
    assert replay.ElfLinker.supported(bytes(code))
    # A relocation of another kind (R_X86_64_GOTPCREL, 9) in a kept section: not linked.
    linker = replay.ElfLinker
    sections = linker._sections(bytes(code))
    target, r_offset, rtype, _ = next(iter(linker._relocations(bytes(code), sections)))
    for _, sh_type, _, _, offset, size, link, info, _, entsize in sections:
        if sh_type == 4 and info == target:
            struct.pack_into("<I", code, offset + 8, 9)
            break
    assert not replay.ElfLinker.supported(bytes(code))
    assert not replay.ElfLinker.supported(b"\x7fELF" + b"\0" * 60)
    assert not replay.ElfLinker.supported(b"not an object")


def test_a_miss_reruns_the_command_with_numba_which_stores_what_was_missing(place):
    root, _ = place
    args = ["render", REPO / "scenes" / "default.toml", *SCENE, "-q", "--stats"]
    shadeline(place, *args, "-o", root / "a.png")            # exported, or replayed
    path = the_store(place)
    data = pickle.loads(path.read_bytes())
    gone = [k for k in data["kernels"] if k[1] == "_quantize8"]
    assert gone
    for k in gone:
        del data["kernels"][k]
    path.write_bytes(pickle.dumps(data))
    r = shadeline(place, *args, "-o", root / "b.png")
    assert r["missed"] and "_quantize8" in r["missed"] and r["numba"]
    assert len(r["stdout"].splitlines()) == 1                 # one image, its stats once
    assert np.array_equal(pixels(root / "a.png"), pixels(root / "b.png"))
    assert any(k[1] == "_quantize8" for k in pickle.loads(path.read_bytes())["kernels"])
    again = shadeline(place, *args, "-o", root / "c.png")
    assert again["replayed"] and not again["numba"] and again["missed"] is None
    assert np.array_equal(pixels(root / "a.png"), pixels(root / "c.png"))


def test_a_damaged_store_is_made_again(place):
    root, _ = place
    args = ["render", REPO / "scenes" / "default.toml", *SCENE, "-q"]
    shadeline(place, *args, "-o", root / "a.png")
    path = the_store(place)
    path.write_bytes(path.read_bytes()[:1000])
    r = shadeline(place, *args, "-o", root / "b.png")
    assert r["missed"] is None and r["numba"] and not r["replayed"]     # Numba from the start
    assert np.array_equal(pixels(root / "a.png"), pixels(root / "b.png"))
    assert replay._read(path) is not None
    assert shadeline(place, *args, "-o", root / "c.png")["replayed"]


@pytest.fixture(scope="module")
def users_place(tmp_path_factory):
    """The user's own cache folder (its variants warm where the suite rendered the scenes)."""
    root = tmp_path_factory.mktemp("replay-users")
    env = {k: v for k, v in os.environ.items()
           if k not in ("NUMBA_DISABLE_JIT", replay.SWITCH, replay.MISSED)}
    env["SHADELINE_CACHE_DIR"] = str(cache_dir())
    env["NUMBA_CACHE_DIR"] = os.environ.get("NUMBA_CACHE_DIR") or str(cache_dir() / "numba")
    return root, env


@pytest.mark.slow
@pytest.mark.parametrize("scene, extra, out", [(p.name, [], "out.png") for p in sorted(
    (REPO / "scenes").glob("*.toml"))] + [
        ("default.toml", ["--bits", "16"], "out.png"),
        ("effects.toml", ["--bits", "16"], "out.png"),
        ("effects.toml", ["--aov", "depth", "--aov", "normal", "--samples", "4"], "out.png"),
        ("effects.toml", ["--aov", "depth", "--half"], "out.exr")])
def test_every_scene_replays_its_second_time(users_place, scene, extra, out):
    # Whatever a scene's render calls from Python is stored by its first (through Numba, or
    # replayed), so that no second render of it ever misses (and reruns every time).
    root, _ = users_place
    args = ["render", REPO / "scenes" / scene, "--width", "48", "--height", "36", "--frames",
            "1", "-q", *extra, "-o", root / out]
    shadeline(users_place, *args)
    again = shadeline(users_place, *args)
    assert again["missed"] is None and again["replayed"] and not again["numba"]


def test_a_new_effect_set_is_rendered_with_numba_from_the_start(place):
    # Its variant is not stored: no replaying start that would miss it and run again.
    root, _ = place
    args = ["render", REPO / "scenes" / "default.toml", *SCENE, "-q"]
    shadeline(place, *args, "-o", root / "a.png")
    assert shadeline(place, *args, "-o", root / "b.png")["replayed"]
    fog = root / "fog.toml"
    fog.write_text((REPO / "scenes" / "default.toml").read_text()
                   + '\n[fog]\nmode = "exp"\ndensity = 0.05\n')
    first = shadeline(place, "render", fog, *SCENE, "-q", "-o", root / "fog1.png")
    assert first["numba"] and not first["replayed"] and first["missed"] is None
    second = shadeline(place, "render", fog, *SCENE, "-q", "-o", root / "fog2.png")
    assert second["replayed"] and not second["numba"] and second["missed"] is None
    assert np.array_equal(pixels(root / "fog1.png"), pixels(root / "fog2.png"))
    data = pickle.loads(the_store(place).read_bytes())
    assert len(data["variants"]) >= 2


def test_several_images_are_rendered_with_numba(place):
    root, _ = place
    other = root / "other.toml"
    other.write_text((REPO / "scenes" / "default.toml").read_text())
    scenes = [REPO / "scenes" / "default.toml", other]
    r = shadeline(place, "render", *scenes, *SCENE, "-q", "-o", root / "{scene}-several.png")
    assert r["numba"] and not r["replayed"]
    assert sorted(p.name for p in root.glob("*-several.png")) == [
        "default-several.png", "other-several.png"]
