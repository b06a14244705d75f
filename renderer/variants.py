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
_FLAGS = re.compile(r"# --- effect flags.*?\n(.*?)# --- end of effect flags ---", re.S)
_loaded = {}


def _template():
    return TEMPLATE.read_text()


def kernel_sources(path=None):
    """The renderer's modules the kernels are built from: the template and, recursively,
    every module of the package it imports (the variant's compiled code depends on them: a
    change in any of them must make a new variant). Sorted paths."""
    import ast
    found, todo = set(), [Path(path or TEMPLATE)]
    while todo:
        module = todo.pop()
        if module in found:
            continue
        found.add(module)
        for node in ast.walk(ast.parse(module.read_text())):
            if isinstance(node, ast.ImportFrom):
                if node.level == 0 and (node.module or "").startswith("renderer."):
                    names = [node.module.split(".", 1)[1]]
                elif node.level == 1:
                    names = [node.module] if node.module else [a.name for a in node.names]
                else:
                    continue
            elif isinstance(node, ast.Import):
                names = [a.name.split(".", 1)[1] for a in node.names
                         if a.name.startswith("renderer.")]
            else:
                continue
            for name in names:
                candidate = _HERE / (name.replace(".", "/") + ".py")
                if candidate.is_file():
                    todo.append(candidate)
    return sorted(found)


@functools.lru_cache(maxsize=1)
def _fingerprint():
    """The digest of the version and the kernels' sources (once per process; from the memo
    of the last process while none of those files changed since)."""
    memo_path = _memo_path()
    digest = _read_memo(memo_path)
    if digest is not None:
        return digest
    sources = kernel_sources()
    h = hashlib.sha256(__version__.encode())
    for path in sources:
        h.update(path.name.encode())
        h.update(path.read_bytes())
    _write_memo(memo_path, sources, h.digest())
    return h.digest()


# The memo of the digest: the sources' paths with what stat() said of each as it was taken,
# the test Numba's own cache uses (a file rewritten keeps neither its time stamp nor, when
# replaced, its inode). Reading and hashing the sources, and finding them by parsing their
# imports, costs a process 30 ms; a stat of each costs 0.1 ms.

def _memo_path():
    """The memo of this checkout's template (one per checkout: two checkouts sharing a cache
    folder keep a memo each rather than overwriting one in turn)."""
    where = hashlib.sha256(str(TEMPLATE).encode()).hexdigest()[:12]
    return cache_dir() / "variants" / f"sources-{where}.json"


def _stamp(path):
    st = os.stat(path)
    return [st.st_mtime_ns, st.st_size, st.st_ino]


def _read_memo(memo_path):
    import json
    try:
        memo = json.loads(memo_path.read_text())
        if memo["version"] != __version__ or memo["template"] != str(TEMPLATE):
            return None
        for path, stamp in memo["sources"]:
            if _stamp(path) != stamp:
                return None
        return bytes.fromhex(memo["digest"])
    except (OSError, ValueError, KeyError, TypeError):
        return None


def _write_memo(memo_path, sources, digest):
    import json
    try:
        stamps = [[str(p), _stamp(p)] for p in sources]
        memo_path.parent.mkdir(parents=True, exist_ok=True)
        _write_once(memo_path, json.dumps(dict(version=__version__, template=str(TEMPLATE),
                                               sources=stamps, digest=digest.hex())))
    except OSError:
        pass                      # a read-only cache: the next process hashes again


def template_flags():
    """The effects whose flags the template's flag block sets (those the formula's code
    depends on; transparency, say, is compositing, made by resolve.py for every variant)."""
    # Read once per set of sources (every render asks; the template is 30 kB of text).
    return _template_flags(_fingerprint(), str(TEMPLATE))


@functools.lru_cache(maxsize=4)
def _template_flags(_sources, _template_path):
    block = _FLAGS.search(_template())
    if block is None:
        raise RuntimeError(f"{TEMPLATE}: the effect-flag block is missing")
    names = {line.split("=")[0].strip().lower() for line in block.group(1).splitlines()
             if "=" in line}
    return tuple(name for name in EFFECT_NAMES if name in names)


def _known(effects):
    """The effects of `effects` the variant is made for (refusing unknown names)."""
    unknown = set(effects) - set(EFFECT_NAMES)
    if unknown:
        raise ValueError(f"unknown effects {sorted(unknown)}")
    return sorted(set(effects) & set(template_flags()))


def variant_name(effects):
    """A short, stable name for the variant of this effect set: 'shade_<12 hex>' (effect sets
    that differ only in effects the formula does not read share it)."""
    h = hashlib.sha256(_fingerprint())
    h.update(",".join(_known(effects)).encode())
    return "shade_" + h.hexdigest()[:12]


def variant_source(effects):
    """The template with its flag block set for `effects`."""
    effects = _known(effects)
    flags = "".join(f"{name.upper()} = {name in effects}\n" for name in template_flags())
    source, count = _FLAGS.subn(
        lambda m: f"# --- effect flags: {', '.join(effects) or 'none'} ---\n{flags}"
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


# --------------------------------------------------------------------------------------------
# Compiling several variants at once

def is_cached(effects):
    """Whether Numba's on-disk cache holds the variant of `effects` already (its entry
    point's index file exists; a stale one is recompiled on load all the same)."""
    from .jit import cache_folders
    name = variant_name(effects)
    return any(any(folder.rglob(f"{name}.*.nbi")) for folder in cache_folders()
               if folder.is_dir())


def _shared_cache():
    """Whether a variant another process compiles reaches this one: the variant folder and
    Numba's cache folder both writable (else each process compiles for itself alone)."""
    from .jit import cache_folders
    for folder in [cache_dir() / "variants", *cache_folders()]:
        try:
            folder.mkdir(parents=True, exist_ok=True)
        except OSError:
            return False
        if not os.access(folder, os.W_OK):
            return False
    return True


def _compile_in_worker(effects):
    load(effects)


def _ignore_interrupts():
    # Ctrl-C reaches the whole process group: the caller stops its workers itself.
    import signal
    signal.signal(signal.SIGINT, signal.SIG_IGN)


#: the Precompiling whose workers are compiling (pipeline._variant compiles the band kernel
#: while one compiles the variant it waits for)
_precompiling = None


def compiling_elsewhere(effects):
    """The Precompiling one of whose workers has (or is to have) the variant of `effects`,
    or None."""
    precompiling = _precompiling
    return precompiling if precompiling is not None and precompiling.has(effects) else None


class Precompiling:
    """The variants of `effect_sets` that are not cached yet, compiled by `workers` processes
    of their own (each writes Numba's cache) while the caller goes on. They are handed out in
    order, one to each worker at a time, so that those not handed out yet stay the caller's to
    take: `load(effects)` loads a variant from the cache once its worker is done (waiting for
    one at work), or compiles it here if no worker has it yet; `take_back` compiles one here
    ahead of need. A failed worker only means the caller compiles that variant itself. Use as
    a context manager; leaving it stops the workers."""

    def __init__(self, effect_sets, workers):
        import threading
        self._futures = {}                # handed to a worker: name -> future
        self._pending = []                # not yet: [(name, effects)], in order
        self._lock = threading.Lock()
        self._pool = None
        wanted = {}
        for effects in effect_sets:
            name = variant_name(effects)
            if name not in _loaded and name not in wanted and not is_cached(effects):
                wanted[name] = list(effects)
        self._names = []
        if not wanted or workers < 1 or not _shared_cache():
            return
        import multiprocessing
        from concurrent.futures import ProcessPoolExecutor
        self._names = sorted(wanted)
        self._pending = list(wanted.items())
        global _precompiling
        _precompiling = self
        self._pool = ProcessPoolExecutor(max_workers=min(workers, len(wanted)),
                                         mp_context=multiprocessing.get_context("spawn"),
                                         initializer=_ignore_interrupts)
        for _ in range(min(workers, len(wanted))):
            self._hand_out()

    def _hand_out(self, _done=None):
        """The next variant not handed out to a worker (as one finishes)."""
        with self._lock:
            if self._pool is None or not self._pending:
                return
            name, effects = self._pending.pop(0)
            try:
                future = self._pool.submit(_compile_in_worker, effects)
            except RuntimeError:          # the pool shut down or broke: compiled here
                return
            self._futures[name] = future
        future.add_done_callback(self._hand_out)

    def _not_handed_out(self, name):
        """Remove `name` from those not handed out; whether it was there."""
        with self._lock:
            for i, (pending, _) in enumerate(self._pending):
                if pending == name:
                    del self._pending[i]
                    return True
            return False

    @property
    def submitted(self):
        """The names of the variants for the workers (handed out or still to be)."""
        return list(self._names)

    def take_back(self, effects):
        """Compile the variant of `effects` here if no worker has it (True); False if a
        worker has, None if none was to (loaded already, or never for the workers). Called
        for the last variants first while the workers take the first ones: the two meet in
        the middle."""
        name = variant_name(effects)
        if self._not_handed_out(name):
            load(effects)
            return True
        return False if name in self._futures else None

    def has(self, effects):
        """Whether a worker has the variant of `effects` or is to have it."""
        name = variant_name(effects)
        with self._lock:
            return name in self._futures or any(n == name for n, _ in self._pending)

    def load(self, effects):
        name = variant_name(effects)
        self._not_handed_out(name)
        future = self._futures.pop(name, None)
        if future is not None and not future.cancel():
            try:
                future.result()
            except Exception:
                pass              # compiled here instead
        return load(effects)

    def close(self):
        global _precompiling
        if _precompiling is self:
            _precompiling = None
        if self._pool is not None:
            with self._lock:
                self._pending = []
            for future in self._futures.values():
                future.cancel()
            # Workers still compiling are stopped: what they leave half-written is a
            # temporary file of Numba's, never a cache entry.
            for process in list(getattr(self._pool, "_processes", {}).values()):
                process.terminate()
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
