"""What makes a warm process start fast, each piece against what it replaces: the garbage
collector paused while a command loads (renderer/cache.py), Numba's type of an array without
numpy.ma, environments of Numba's own code without their module, Numba's runtime from the
cache, a loaded kernel's IR parsed only when a caller links it, a kernel's cache folder
checked once (renderer/jit.py), and the disk cache of render meshes (renderer/mesh.py).
tests/test_startup.py checks the whole of it in a real second process."""
import gc
import json
import os
import pickle
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from renderer import cache, jit, mesh, primitives
from renderer.scene_file import parse_scene

REPO = Path(__file__).resolve().parents[1]


# -------------------------------------------------------------------------------------------
# The garbage collector

@pytest.fixture
def collector():
    """The collector on as a test starts, and as it was afterwards, nothing left frozen."""
    was = gc.isenabled()
    gc.enable()
    yield
    cache._collection_paused = False
    gc.unfreeze()
    (gc.enable if was else gc.disable)()


def test_a_paused_collector_comes_back_once(collector):
    cache.pause_collection()
    assert not gc.isenabled()
    cache.resume_collection()
    assert gc.isenabled() and gc.get_freeze_count() > 0
    gc.disable()
    cache.resume_collection()          # resumed already: left as it is now
    assert not gc.isenabled()


def test_a_collector_that_was_off_stays_off(collector):
    gc.disable()
    cache.pause_collection()
    cache.resume_collection()
    assert not gc.isenabled()


def test_a_render_turns_a_paused_collector_back_on(collector):
    from renderer import pipeline
    scene = parse_scene(textwrap.dedent("""
        [render]
        width = 16
        height = 12
        [[lights]]
        type = "directional"
        direction = [0.0, 0.0, -1.0]
        [[objects]]
        primitive = "cube"
    """), "<test>")
    cache.pause_collection()
    rgba = pipeline.render(scene, reuse=None).rgba
    assert gc.isenabled() and rgba.shape == (12, 16, 4)


def test_a_compile_turns_a_paused_collector_back_on(tmp_path):
    # In a process of its own: the first compile of this process is the one that resumes.
    probe = textwrap.dedent("""
        import gc, json
        from renderer import cache, jit
        cache.pause_collection()
        before = gc.isenabled()
        value = jit.numba.njit(lambda x: x * 3)(2)
        print(json.dumps([before, gc.isenabled(), value]))
    """)
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_DISABLE_JIT"}
    env.update(NUMBA_CACHE_DIR=str(tmp_path / "numba"), PYTHONPATH=str(REPO))
    result = subprocess.run([sys.executable, "-c", probe], env=env, cwd=tmp_path,
                            capture_output=True, text=True, timeout=600)
    assert result.returncode == 0, result.stderr
    assert result.stdout.split() == ["[false,", "true,", "6]"]


# -------------------------------------------------------------------------------------------
# Numba: the type of an array, environments, the runtime

def _array(draw_dtype, shape, layout, writeable):
    a = np.arange(int(np.prod(shape)) * 4).astype(draw_dtype).reshape(
        shape[:-1] + (shape[-1] * 4,))
    a = {"C": a[..., :shape[-1]].copy(), "F": np.asfortranarray(a[..., :shape[-1]]),
         "A": a[..., ::4]}[layout]
    a.flags.writeable = writeable
    return a


@given(dtype=st.sampled_from([np.float32, np.float64, np.int32, np.int64, np.uint8, np.bool_]),
       shape=st.lists(st.integers(1, 4), min_size=1, max_size=3).map(tuple),
       layout=st.sampled_from("CFA"), writeable=st.booleans())
def test_the_type_of_an_array_is_numbas_own(dtype, shape, layout, writeable):
    from numba.core.typing import typeof as module
    assert jit.QUICK_START["typeof"]
    ours = module.typeof_impl.dispatch(np.ndarray)
    a = _array(dtype, shape, layout, writeable)
    saved = sys.modules.pop("numpy.ma", None)        # as in a process that never imported it
    try:
        assert ours(a, None) == module._typeof_ndarray(a, None)
    finally:
        if saved is not None:
            sys.modules["numpy.ma"] = saved


def test_a_masked_array_is_still_refused():
    from numba.core import errors
    from numba.core.typing import typeof as module
    ours = module.typeof_impl.dispatch(np.ndarray)
    with pytest.raises(errors.NumbaTypeError, match="MaskedArray"):
        ours(np.ma.masked_array([1.0, 2.0], mask=[False, True]), None)


def test_an_environment_of_numbas_own_code_needs_no_import_and_pickles_as_numbas():
    from numba.core import environment
    assert jit.QUICK_START["environments"]
    name = "numba.no_such_module_for_shadeline"        # Numba's own would import it: fails
    env = environment._rebuild_env(name, [1.5, "x"], "_ZN08NumbaEnvTestShadeline")
    assert list(env.consts) == [1.5, "x"] and env.globals == {"__name__": name}
    assert name not in sys.modules
    data = pickle.dumps(env)
    assert b"numba.core.environment" in data and b"_rebuild_env" in data
    assert pickle.loads(data) is env                 # the same one, by its name
    with pytest.raises(ImportError):                  # the control: a module of ours is imported
        environment._rebuild_env("renderer.no_such_module", [], "_ZN08NumbaEnvTestOther")


RUNTIME_PROBE = textwrap.dedent("""
    import json, sys
    import numpy as np
    from renderer import jit

    @jit.numba.njit
    def doubled(n):
        return np.arange(n) * 2          # allocates: calls into the runtime

    print(json.dumps(doubled(4).tolist()))
""")


def test_the_runtime_loads_from_the_cache_and_a_bad_entry_is_made_again(tmp_path):
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_DISABLE_JIT"}
    env.update(NUMBA_CACHE_DIR=str(tmp_path / "numba"), PYTHONPATH=str(REPO))

    def run():
        result = subprocess.run([sys.executable, "-c", RUNTIME_PROBE], env=env, cwd=tmp_path,
                                capture_output=True, text=True, timeout=600)
        assert result.returncode == 0, result.stderr
        return result.stdout.strip()

    assert run() == "[0, 2, 4, 6]"
    (entry,) = (tmp_path / "numba").glob("nrt-*.pickle")
    stored = entry.read_bytes()
    assert run() == "[0, 2, 4, 6]"                   # read from the entry
    assert entry.read_bytes() == stored
    entry.write_bytes(b"not a pickle")
    assert run() == "[0, 2, 4, 6]"                   # compiled again, and stored again
    assert pickle.loads(entry.read_bytes())[1] == "object"


def _library(dispatcher):
    return dispatcher.overloads[dispatcher.signatures[0]].library


def test_the_names_read_from_machine_code_are_those_numba_reads_from_the_ir():
    import llvmlite.binding as ll

    @jit.numba.njit(parallel=True)
    def total(a):
        s = 0.0
        for i in jit.numba.prange(len(a)):
            s += a[i] * 2.0
        return s

    assert total(np.ones(8)) == 16.0
    _, kind, (object_code, bitcode) = _library(total).serialize_using_object_code()
    module = ll.parse_bitcode(bitcode)
    # Numba's engine.is_symbol_defined asks of these: what others can link to
    linkable = {g.name for values in (module.functions, module.global_variables) for g in values
                if not g.is_declaration
                and g.linkage not in (ll.Linkage.internal, ll.Linkage.private)}
    assert kind == "object" and len(linkable) > 5
    assert jit._object_symbols(object_code) == linkable
    assert jit._object_symbols(b"not an object") is None
    assert jit._object_symbols(bytes(object_code)[:200]) is None      # cut short


LINK_PROBE = textwrap.dedent("""
    import json, sys
    import llvmlite.binding as ll
    from renderer import jit
    sys.path.insert(0, sys.argv[1])
    import callee_module
    parsed = []
    parse = ll.parse_bitcode
    ll.parse_bitcode = lambda data: (parsed.append(1), parse(data))[1]

    value = callee_module.callee(3.0)
    library = callee_module.callee.overloads[callee_module.callee.signatures[0]].library
    from numba.core.runtime import nrt
    pending = [jit._SHARED_BITCODE in lib.__dict__ for lib in (library, nrt.rtsys.library)]
    loaded = len(parsed)

    @jit.numba.njit
    def caller(x):
        return callee_module.callee(x) + 1.0      # links the loaded kernel's IR in

    print(json.dumps([value, pending, loaded, caller(3.0), len(parsed),
                      jit._SHARED_BITCODE in library.__dict__]))
""")


def test_a_loaded_kernels_ir_is_parsed_when_a_caller_links_it(tmp_path):
    (tmp_path / "callee_module.py").write_text(textwrap.dedent("""
        import numba

        @numba.njit(cache=True)
        def callee(x):
            return x * x - 2.0
    """))
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_DISABLE_JIT"}
    env.update(NUMBA_CACHE_DIR=str(tmp_path / "numba"), PYTHONPATH=str(REPO))

    def run():
        result = subprocess.run([sys.executable, "-c", LINK_PROBE, str(tmp_path)], env=env,
                                cwd=tmp_path, capture_output=True, text=True, timeout=600)
        assert result.returncode == 0, result.stderr
        return json.loads(result.stdout)

    # Compiled here (the kernel and Numba's runtime: nothing pending), then loaded from the
    # cache: the IR of each kept unparsed until the caller's compile links both in, then
    # parsed once each.
    assert run() == [7.0, [False, False], 0, 8.0, 0, False]
    assert run() == [7.0, [True, True], 0, 8.0, 2, False]


def test_a_kernels_cache_folder_is_checked_in_full_once_unless_it_went(tmp_path, monkeypatch):
    from numba.core import caching, config
    assert jit.QUICK_START["cache_folders"]
    monkeypatch.setattr(config, "CACHE_DIR", str(tmp_path / "numba"))
    checks = []
    ensure = caching._CacheLocator.ensure_cache_path
    monkeypatch.setattr(caching._CacheLocator, "ensure_cache_path",
                        lambda self: (checks.append(self.get_cache_path()), ensure(self))[1])
    source = tmp_path / "kernels_here.py"
    source.write_text("def one(x):\n    return x + 1\n\ndef two(x):\n    return x * 2\n")
    namespace = {}
    exec(compile(source.read_text(), str(source), "exec"), namespace)

    def define(name):
        dispatcher = jit.numba.njit(cache=True)(namespace[name])
        return dispatcher._cache.cache_path

    first = define("one")
    assert first.startswith(str(tmp_path / "numba")) and checks == [first]
    assert define("two") == first and len(checks) == 1        # checked already
    import shutil
    shutil.rmtree(first)                                        # gone: checked in full again
    assert define("one") == first and len(checks) == 2 and os.path.isdir(first)
    two = jit.numba.njit(cache=True)(namespace["two"])
    assert two(4) == 8 and [p.name.split(".")[0] for p in Path(first).glob("*.nbi")] \
        == ["kernels_here"]                                     # and saved there


IMPORT_PROBE = textwrap.dedent("""
    import json, os, sys
    from renderer import jit
    from numba.core import config
    left_out = [m for m in ("scipy", "yaml", "importlib.metadata") if m in sys.modules]
    opt_at_import = config.OPT
    os.chdir(sys.argv[1])                # a folder with a .numba_config.yaml: read at a reload
    config.reload_config()
    import importlib.metadata, scipy
    print(json.dumps([left_out, jit.QUICK_START["extensions"], opt_at_import, config.OPT,
                      callable(importlib.metadata.entry_points), hasattr(scipy, "__version__")]))
""")


def test_numba_loads_without_scipy_yaml_or_metadata_and_each_comes_when_asked(tmp_path):
    (tmp_path / "config").mkdir()
    (tmp_path / "config" / ".numba_config.yaml").write_text("opt: '1'\n")
    env = {k: v for k, v in os.environ.items() if not k.startswith("NUMBA_OPT")}
    env.update(PYTHONPATH=str(REPO), SHADELINE_CACHE_DIR=str(tmp_path / "cache"))

    def run(cwd):
        result = subprocess.run([sys.executable, "-c", IMPORT_PROBE, str(tmp_path / "config")],
                                env=env, cwd=cwd, capture_output=True, text=True, timeout=600)
        assert result.returncode == 0, result.stderr
        return json.loads(result.stdout)

    # None of the three loads with numba; yaml, through its stand-in, reads the file found
    # later; importlib.metadata and scipy import as ever when asked for.
    assert run(tmp_path) == [[], True, 3, 1, True, True]
    # The control: started in the folder with the file, numba imports yaml and reads it as
    # it loads.
    assert run(tmp_path / "config") == [["yaml"], True, 1, 1, True, True]


EXTENSION_PROBE = textwrap.dedent("""
    import json, sys
    from renderer import jit
    value = jit.numba.njit(lambda x: x + 1)(1)       # a first kernel call: extensions first
    print(json.dumps([value, "importlib.metadata" in sys.modules]))
""")


def test_numbas_extensions_are_searched_once_per_set_of_installed_packages(tmp_path):
    packages = tmp_path / "packages"
    packages.mkdir()
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_DISABLE_JIT"}
    env.update(PYTHONPATH=os.pathsep.join([str(REPO), str(packages)]),
               SHADELINE_CACHE_DIR=str(tmp_path / "cache"),
               NUMBA_CACHE_DIR=str(tmp_path / "numba"))

    def run():
        result = subprocess.run([sys.executable, "-c", EXTENSION_PROBE], env=env, cwd=tmp_path,
                                capture_output=True, text=True, timeout=600)
        assert result.returncode == 0, result.stderr
        return json.loads(result.stdout), result.stderr

    assert run()[0] == [2, True]                       # searched: none found, remembered
    remembered = tmp_path / "cache" / "numba-extensions.txt"
    assert remembered.read_text().endswith(" none")
    assert run()[0] == [2, False]                      # the same packages: not searched
    # A Numba extension installed: searched again, and its init runs
    (packages / "fake_extension.py").write_text(
        "import sys\ndef init():\n    print('extension initialised', file=sys.stderr)\n")
    info = packages / "fake_extension-1.0.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: fake-extension\nVersion: 1.0\n")
    (info / "entry_points.txt").write_text("[numba_extensions]\ninit = fake_extension:init\n")
    for _ in range(2):                                 # and every time while it is there
        (value, metadata), stderr = run()
        assert value == 2 and metadata and "extension initialised" in stderr
        assert remembered.read_text().endswith(" some")


SWITCH_PROBE = textwrap.dedent("""
    import gc, json, sys
    from renderer import cache, jit, mesh, primitives
    from renderer.scene_file import parse_scene
    loaded_with = [m for m in ("scipy", "yaml", "importlib.metadata") if m in sys.modules]
    cache.pause_collection()
    paused = not gc.isenabled()
    cache.resume_collection()
    scene = parse_scene('[[objects]]\\nprimitive = "icosphere"\\nsubdivisions = 1\\n', "<t>")
    mesh.object_mesh(scene.objects[0])
    print(json.dumps([jit.QUICK_LOADS, jit.QUICK_START, loaded_with, paused,
                      len(list(mesh.mesh_cache_dir().glob("*.npz")))]))
""")


@pytest.mark.parametrize("switch", ["1", "0"])
def test_the_quick_start_turns_off_whole(tmp_path, switch):
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_DISABLE_JIT"}
    env.update(PYTHONPATH=str(REPO), SHADELINE_CACHE_DIR=str(tmp_path / "cache"),
               NUMBA_CACHE_DIR=str(tmp_path / "numba"), SHADELINE_QUICK_START=switch)
    result = subprocess.run([sys.executable, "-c", SWITCH_PROBE], env=env, cwd=tmp_path,
                            capture_output=True, text=True, timeout=600)
    assert result.returncode == 0, result.stderr
    quick_loads, quick_start, loaded_with, paused, meshes_stored = json.loads(result.stdout)
    on = switch == "1"
    assert quick_loads is on and paused is on and meshes_stored == (1 if on else 0)
    assert set(quick_start) == {"typeof", "environments", "runtime", "shared_modules",
                                "cache_folders", "extensions"}
    assert all(v is on for v in quick_start.values())
    # Off, numba imports what it imports by itself (those of the three installed here)
    import importlib.util
    installed = [m for m in ("scipy", "yaml", "importlib.metadata")
                 if importlib.util.find_spec(m) is not None]
    assert loaded_with == ([] if on else installed)


# -------------------------------------------------------------------------------------------
# The disk cache of render meshes

@pytest.fixture
def meshes(tmp_path, monkeypatch):
    monkeypatch.setenv("SHADELINE_CACHE_DIR", str(tmp_path / "cache"))
    return tmp_path / "cache" / "meshes"


def _object(text):
    return parse_scene(textwrap.dedent("""
        [[objects]]
    """) + textwrap.dedent(text), "<test>").objects[0]


def _same(a, b):
    for x, y in zip(a, b):
        assert x.dtype == y.dtype and x.shape == y.shape and x.tobytes() == y.tobytes()


@pytest.mark.parametrize("text", [
    'primitive = "icosphere"\nsubdivisions = 2',
    'primitive = "cylinder"\nnormals = "faceted"',
    'primitive = "torus"\ncrease_angle = 20.0',
])
def test_a_cached_render_mesh_is_the_one_made(meshes, monkeypatch, text):
    obj = _object(text)
    made = mesh.object_mesh(obj)
    assert len(list(meshes.glob("*.npz"))) == 1

    def refuse(*args, **kwargs):
        raise AssertionError("normals made again")

    monkeypatch.setattr(mesh, "vertex_normals", refuse)
    _same(mesh.object_mesh(obj), made)


def test_anything_a_render_mesh_is_made_of_changes_its_key():
    positions, faces = primitives.primitive("icosphere", {"subdivisions": 1})
    key = mesh._mesh_key(positions, faces, "smooth", 60.0)
    nudged = positions.copy()
    nudged[7, 1] = np.nextafter(nudged[7, 1], 2.0)
    turned = faces.copy()
    turned[3] = turned[3, [1, 2, 0]]
    others = {mesh._mesh_key(nudged, faces, "smooth", 60.0),
              mesh._mesh_key(positions, turned, "smooth", 60.0),
              mesh._mesh_key(positions, faces, "faceted", 60.0),
              mesh._mesh_key(positions, faces, "smooth", 59.0),
              mesh._mesh_key(positions[:-1], faces[:-1], "smooth", 60.0)}
    assert key not in others and len(others) == 5
    # The same values in other arrays (a copy, a strided view) are the same mesh; a faceted
    # one has no crease angle.
    strided = np.repeat(faces, 2, axis=0)[::2]
    assert mesh._mesh_key(positions.copy(), strided, "smooth", 60) == key
    assert mesh._mesh_key(positions, faces, "faceted", 10.0) == \
        mesh._mesh_key(positions, faces, "faceted", 60.0)


def test_a_damaged_entry_is_made_again(meshes):
    obj = _object('primitive = "sphere"')
    made = mesh.object_mesh(obj)
    (entry,) = meshes.glob("*.npz")
    entry.write_bytes(entry.read_bytes()[:100])
    _same(mesh.object_mesh(obj), made)
    _same(mesh._read_mesh(entry.stem), made)        # and stored whole again


def test_a_cache_of_no_bytes_is_off(meshes, monkeypatch):
    obj = _object('primitive = "sphere"')
    made = mesh.object_mesh(obj)
    monkeypatch.setattr(mesh, "MESH_CACHE_BYTES", 0)
    calls = []
    vertex_normals = mesh.vertex_normals
    monkeypatch.setattr(mesh, "vertex_normals", lambda *a, **k: (calls.append(1),
                                                                  vertex_normals(*a, **k))[1])
    _same(mesh.object_mesh(_object('primitive = "sphere"\nsegments = 12')),
          mesh.object_mesh(_object('primitive = "sphere"\nsegments = 12')))
    _same(mesh.object_mesh(obj), made)
    assert len(calls) == 3 and len(list(meshes.glob("*.npz"))) == 1


def test_file_normals_are_not_cached(meshes):
    from renderer.mesh_file import Shape
    positions, faces = primitives.primitive("cube", {})
    shape = Shape(positions, faces, positions * 2.0, "<test>", "objects[0].mesh")
    made = mesh._render_mesh(shape, "file", 60.0)
    assert not meshes.exists() or not list(meshes.glob("*.npz"))
    assert np.allclose(np.linalg.norm(made[2], axis=1), 1.0, atol=1e-6)


def test_the_least_recently_used_meshes_go_first(meshes, monkeypatch):
    # Three meshes of one size (a crease angle wider than any edge's: the same normals)
    objects = [_object(f'primitive = "icosphere"\nsubdivisions = 2\ncrease_angle = {a}')
               for a in (30.0, 40.0, 50.0)]
    mesh.object_mesh(objects[0])
    (first,) = meshes.glob("*.npz")
    mesh.object_mesh(objects[1])
    (second,) = set(meshes.glob("*.npz")) - {first}
    os.utime(first, (1.1e9, 1.1e9))
    os.utime(second, (1e9, 1e9))                         # the least recently used
    monkeypatch.setattr(mesh, "MESH_CACHE_BYTES", 2 * first.stat().st_size + 1)
    mesh.object_mesh(objects[2])
    left = set(meshes.glob("*.npz"))
    assert first in left and second not in left and len(left) == 2
    assert mesh._read_mesh(first.stem) is not None       # a hit marks it used
    assert first.stat().st_mtime > 1.5e9


def test_a_store_killed_midway_leaves_nothing_for_long(tmp_path):
    # The temporaries of processes killed while storing the file: an old one goes once it
    # is stored, one as new as another process's store in progress stays, another file's
    # stays
    path = tmp_path / "entry.npz"
    old, new, other = (tmp_path / name for name in
                       ("entry.npz.k1.tmp", "entry.npz.k2.tmp", "other.npz.k3.tmp"))
    for temporary in (old, new, other):
        temporary.write_bytes(b"half an entry")
    long_ago = new.stat().st_mtime - cache.STALE_TEMPORARY_SECONDS - 60
    for temporary in (old, other):
        os.utime(temporary, (long_ago, long_ago))
    assert cache.store(path, lambda file: file.write(b"whole"))
    assert path.read_bytes() == b"whole"
    assert not old.exists() and new.exists() and other.exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["entry.npz", "entry.npz.k2.tmp",
                                                          "other.npz.k3.tmp"]


def test_a_cache_that_cannot_be_written_changes_nothing(meshes, tmp_path, monkeypatch):
    obj = _object('primitive = "sphere"')
    made = mesh.object_mesh(obj)
    blocker = tmp_path / "not-a-folder"
    blocker.write_text("")
    monkeypatch.setenv("SHADELINE_CACHE_DIR", str(blocker))      # mkdir under a file: refused
    _same(mesh.object_mesh(obj), made)
    assert blocker.is_file() and blocker.read_text() == ""
