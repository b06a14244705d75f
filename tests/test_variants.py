"""The kernel variants' cache key: it covers every module the kernels are built from."""
import shutil
from pathlib import Path

import pytest

from renderer import variants

PACKAGE = Path(variants.__file__).resolve().parent


def test_the_key_covers_the_template_and_every_module_it_imports():
    names = {p.name for p in variants.kernel_sources()}
    # shade.py imports jit, pack and vmath; pack imports transform and scene.
    assert {"shade.py", "jit.py", "pack.py", "vmath.py", "transform.py", "scene.py"} <= names
    # Modules the kernels never import are not part of it.
    assert not names & {"pipeline.py", "output.py", "scene_file.py", "resolve.py", "mesh.py"}


@pytest.fixture
def package_copy(tmp_path, monkeypatch):
    """variants pointed at a copy of the package, its key computed afresh."""
    copy = tmp_path / "renderer"
    shutil.copytree(PACKAGE, copy, ignore=shutil.ignore_patterns("__pycache__"))
    monkeypatch.setattr(variants, "_HERE", copy)
    monkeypatch.setattr(variants, "TEMPLATE", copy / "shade.py")
    variants._fingerprint.cache_clear()
    yield copy
    variants._fingerprint.cache_clear()


def test_a_change_in_any_module_the_kernels_import_makes_a_new_variant(package_copy):
    names = [p.name for p in variants.kernel_sources()]
    assert len(names) >= 6
    seen = {variants.variant_name(["diffuse"])}
    for name in names:
        path = package_copy / name
        path.write_text(path.read_text() + "\n# changed\n")
        variants._fingerprint.cache_clear()
        key = variants.variant_name(["diffuse"])
        assert key not in seen, f"a change in {name} kept the variant's name"
        seen.add(key)


def test_an_edit_that_keeps_the_size_makes_a_new_variant_too(package_copy):
    # One character changed (its size and line count kept): the key hashes the text.
    seen = {variants.variant_name(["diffuse"])}
    for name in [p.name for p in variants.kernel_sources()]:
        path = package_copy / name
        text = path.read_text()
        path.write_text(text[:-1] + ("#" if text[-1] != "#" else "!"))
        assert path.stat().st_size == len(text.encode())
        variants._fingerprint.cache_clear()
        key = variants.variant_name(["diffuse"])
        assert key not in seen, f"an edit of {name} kept the variant's name"
        seen.add(key)


def test_a_change_elsewhere_keeps_the_variant(package_copy):
    before = variants.variant_name(["diffuse"])
    path = package_copy / "output.py"
    path.write_text(path.read_text() + "\n# changed\n")
    variants._fingerprint.cache_clear()
    assert variants.variant_name(["diffuse"]) == before


def test_effects_the_formula_does_not_read_share_its_variant():
    # Transparency is compositing (resolve.py, compiled once), not a term of the formula;
    # the environment as the background is drawn there too (what a reflection sees of it
    # is the reflection's code).
    assert "transparency" not in variants.template_flags()
    assert set(variants.template_flags()) == (set(variants.EFFECT_NAMES)
                                              - {"transparency", "environment"})
    assert (variants.variant_name(["diffuse", "environment"])
            == variants.variant_name(["diffuse"]) != variants.variant_name(["diffuse",
                                                                             "reflection"]))
    assert (variants.variant_name(["diffuse", "transparency"])
            == variants.variant_name(["diffuse"]) != variants.variant_name(["diffuse", "fog"]))
    with pytest.raises(ValueError, match="unknown effects"):
        variants.variant_name(["diffuse", "glitter"])


# A variant's compile time goes mostly into Numba's own passes, and inlining a helper
# (inline="always") runs that helper's IR through them again at every call site (a helper
# LLVM inlines, jit.linked_inline_kernel, is compiled once, but each call is still typed and
# lowered). So code
# behind a flag the variant turns off must be cut before the inlining, which only a branch on
# the flag itself does (`if FLAG and x:`): a branch on a value derived from it (`spectral =
# SPECTRAL and ...; if spectral:`) is cut only later, after every helper in it was inlined
# (about a second of the plain variant's compile).
_INLINED = r"""
import collections, importlib.util, json, sys
from numba.core import event, inline_closurecall, ir, types
from renderer import variants
inlined = collections.Counter()
original = inline_closurecall.InlineWorker.inline_function
def counting(self, caller_ir, block, i, function, arg_typs=None):
    inlined[function.__name__] += 1
    return original(self, caller_ir, block, i, function, arg_typs)
inline_closurecall.InlineWorker.inline_function = counting
compiled = []
class Compiled(event.Listener):
    def on_start(self, _event):
        pass
    def on_end(self, ev):
        compiled.append(ev.data["dispatcher"])
event.register("numba:compile", Compiled())
path = sys.argv[1]
open(path, "w").write(variants.variant_source(sys.argv[2].split(",")))
spec = importlib.util.spec_from_file_location("variant_under_test", path)
module = importlib.util.module_from_spec(spec)
sys.modules[spec.name] = module
spec.loader.exec_module(module)       # compiles shade_points (a C entry point) and its callees
# The calls left after inlining, to helpers LLVM inlines (jit.linked_inline_kernel), count
# as their sites too: each is one more call the variant's code makes.
for dispatcher in set(compiled):
    for result in dispatcher.overloads.values():
        typed = result.type_annotation
        for block in typed.blocks.values():
            for statement in block.body:
                value = getattr(statement, "value", None)
                if isinstance(value, ir.Expr) and value.op == "call":
                    callee = typed.typemap.get(value.func.name)
                    if isinstance(callee, types.Dispatcher):
                        inlined[callee.dispatcher.py_func.__name__] += 1
print(json.dumps(inlined))
"""


def _inlined(tmp_path, effects):
    """How often each helper was inlined while a fresh variant for `effects` compiled."""
    import json
    import os
    import subprocess
    import sys
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / "numba"))
    done = subprocess.run([sys.executable, "-c", _INLINED, str(tmp_path / "variant.py"),
                           ",".join(effects)], env=env, capture_output=True, text=True,
                          cwd=PACKAGE.parent, timeout=600)
    assert done.returncode == 0, done.stderr
    return json.loads(done.stdout.splitlines()[-1])


#: helpers of one effect each (shade.py), inlined only where that effect's code is
_HELPERS = {"spectral": "_band_product", "anisotropy": "anisotropic_power",
            "fresnel": "fresnel", "fog": "fog_factor", "profile": "profile_factor"}


def test_the_helpers_of_effects_a_variant_lacks_are_never_inlined(tmp_path):
    plain = _inlined(tmp_path, ["ambient", "diffuse", "specular"])
    assert not set(_HELPERS.values()) & set(plain), plain
    # power: the highlight's two sites (Phong's R.V and Blinn's N.H share one), nothing of
    # the spot cone, the tabulated-ior highlight or the anisotropic exponent.
    assert plain.get("power") == 1, plain
    # The same helpers are inlined when their effects are on (the count can see them).
    full = _inlined(tmp_path, ["ambient", "diffuse", "specular", *_HELPERS])
    assert set(_HELPERS.values()) <= set(full), full


def test_the_digest_is_read_from_the_memo_while_no_source_changed(package_copy, tmp_path,
                                                                  monkeypatch):
    import json
    monkeypatch.setenv("SHADELINE_CACHE_DIR", str(tmp_path / "cache"))
    variants._fingerprint.cache_clear()
    real = variants.variant_name(["diffuse"])
    memo_path = variants._memo_path()
    assert memo_path.parent == tmp_path / "cache" / "variants"
    memo = json.loads(memo_path.read_text())
    assert {Path(p).name for p, _ in memo["sources"]} == {
        p.name for p in variants.kernel_sources()}
    # A memo whose stamps still hold is believed (the digest is not recomputed) ...
    memo["digest"] = "ab" * 32
    memo_path.write_text(json.dumps(memo))
    variants._fingerprint.cache_clear()
    assert variants._fingerprint() == bytes.fromhex("ab" * 32)
    # ... and one source rewritten, its text the same, is enough to compute it afresh.
    path = package_copy / "vmath.py"
    path.write_text(path.read_text())
    variants._fingerprint.cache_clear()
    assert variants.variant_name(["diffuse"]) == real
    assert json.loads(memo_path.read_text())["digest"] != "ab" * 32


def test_an_unwritable_cache_only_costs_the_memo(package_copy, tmp_path, monkeypatch):
    # A cache "folder" that is a regular file: nothing can be made under it, root included.
    blocker = tmp_path / "a-file"
    blocker.write_text("not a folder")
    monkeypatch.setenv("SHADELINE_CACHE_DIR", str(blocker))
    variants._fingerprint.cache_clear()
    first = variants.variant_name(["diffuse"])
    variants._fingerprint.cache_clear()
    assert variants.variant_name(["diffuse"]) == first
    assert blocker.read_text() == "not a folder"


def test_each_checkout_keeps_a_memo_of_its_own(package_copy, tmp_path, monkeypatch):
    # The real package and its copy, one cache folder: two memos, each read back by its own.
    monkeypatch.setenv("SHADELINE_CACHE_DIR", str(tmp_path / "cache"))
    copy_name = variants.variant_name(["diffuse"])
    copy_memo = variants._memo_path()
    monkeypatch.setattr(variants, "_HERE", PACKAGE)
    monkeypatch.setattr(variants, "TEMPLATE", PACKAGE / "shade.py")
    variants._fingerprint.cache_clear()
    real_name = variants.variant_name(["diffuse"])
    real_memo = variants._memo_path()
    assert real_memo != copy_memo and real_memo.is_file() and copy_memo.is_file()
    assert real_name == copy_name           # the same sources: the same variant
