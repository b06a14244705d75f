"""One compiled variant of the shading kernels per effect set.

`shade.py` is the template: its flag block (AMBIENT = True, FOG = True, ...) is rewritten with
the effects a scene turns on, so Numba compiles the code of absent effects away. The result
is written once, atomically, as `<cache>/variants/shade_<hash>.py` (the hash covers the effect
set, the renderer version and the sources the kernels are built from) and imported from
there; `cache=True` then lets every later process load the compiled code from disk instead
of compiling. A variant file is never rewritten: Numba keys its cache on the file's time
stamp.

Runtime flag arguments would cost 20-25 % with the effects off; closures specialize too but
miss Numba's on-disk cache in every new process.
"""
import functools
import hashlib
import importlib.util
import os
import re
import sys
import tempfile
from pathlib import Path

from . import __version__
from .cache import cache_dir
from .effects import EFFECT_NAMES

_HERE = Path(__file__).resolve().parent
TEMPLATE = _HERE / "shade.py"
# The kernels' sources: a change in any of them makes a new variant.
_SOURCES = (TEMPLATE, _HERE / "pack.py", _HERE / "jit.py")
_FLAGS = re.compile(r"# --- effect flags.*?\n(.*?)# --- end of effect flags ---", re.S)
_loaded = {}


def _template():
    return TEMPLATE.read_text()


@functools.lru_cache(maxsize=1)
def _fingerprint():
    """The digest of the version and the kernels' sources (read once per process)."""
    h = hashlib.sha256(__version__.encode())
    for path in _SOURCES:
        h.update(path.read_bytes())
    return h.digest()


def variant_name(effects):
    """A short, stable name for the variant of this effect set: 'shade_<12 hex>'."""
    h = hashlib.sha256(_fingerprint())
    h.update(",".join(sorted(effects)).encode())
    return "shade_" + h.hexdigest()[:12]


def variant_source(effects):
    """The template with its flag block set for `effects`."""
    unknown = set(effects) - set(EFFECT_NAMES)
    if unknown:
        raise ValueError(f"unknown effects {sorted(unknown)}")
    flags = "".join(f"{name.upper()} = {name in effects}\n" for name in EFFECT_NAMES)
    source, count = _FLAGS.subn(
        lambda m: f"# --- effect flags: {', '.join(sorted(effects)) or 'none'} ---\n{flags}"
                  "# --- end of effect flags ---", _template())
    if count != 1:
        raise RuntimeError(f"{TEMPLATE}: the effect-flag block is missing")
    return source


def _variant_folder():
    folder = cache_dir() / "variants"
    try:
        folder.mkdir(parents=True, exist_ok=True)
        if os.access(folder, os.W_OK):
            return folder
    except OSError:
        pass
    # No writable cache: a private folder for this process (compiles every run).
    return Path(tempfile.mkdtemp(prefix="shadeline-variants-"))


def _write_once(path, source):
    """Write `path` atomically unless it already holds `source` (several processes may race:
    each writes its own temporary file; the rename makes one of them win whole)."""
    try:
        if path.read_text() == source:
            return
    except OSError:
        pass
    fd, temp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.stem}-", suffix=".py")
    try:
        with os.fdopen(fd, "w") as f:
            f.write(source)
        os.replace(temp, path)
    except BaseException:
        if os.path.exists(temp):
            os.unlink(temp)
        raise


def load(effects):
    """The shading module compiled for exactly `effects` (imported once per process)."""
    name = variant_name(effects)
    if name in _loaded:
        return _loaded[name]
    path = _variant_folder() / f"{name}.py"
    _write_once(path, variant_source(effects))
    spec = importlib.util.spec_from_file_location(f"shadeline_variant_{name}", path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module
    spec.loader.exec_module(module)
    module.VARIANT = name
    _loaded[name] = module
    return module


def purge(module):
    """Forget a variant whose compiled cache is corrupt: remove Numba's cache files for it,
    so the next `load` compiles it afresh."""
    name = module.VARIANT
    _loaded.pop(name, None)
    sys.modules.pop(f"shadeline_variant_{name}", None)
    roots = [Path(os.environ["NUMBA_CACHE_DIR"])] if os.environ.get("NUMBA_CACHE_DIR") else []
    roots.append(Path(module.__file__).parent / "__pycache__")
    for root in roots:
        for cached in root.rglob(f"{name}.*.nb[ic]"):
            try:
                cached.unlink()
            except OSError:
                pass
