"""The one place Numba's flags are set. Every kernel module imports its decorators from here.

- cache=True: compiled kernels are stored on disk (the CLI picks the folder before numba is
  imported: $NUMBA_CACHE_DIR, else a per-user cache folder), so a second run compiles nothing.
- fastmath off: it would turn NaN checks into no-ops and reorder the incremental sums.
- error_model="numpy": 0/0 gives NaN inside a kernel instead of raising; kernels guard it.
- nogil: kernels release the GIL, so the progress display keeps ticking.
"""
import contextlib
import importlib
import os
import pickle
import sys
import types
from pathlib import Path

# OpenMP threads that spin at every barrier stall each parallel region for a whole time
# slice (7.5 ms measured) when another process holds a core; passive ones cost nothing
# measurable on an idle machine. The user's setting wins.
os.environ.setdefault("OMP_WAIT_POLICY", "passive")

from .cache import quick_start, resume_collection, store  # noqa: E402
from .cache import (CORRUPT_CACHE_ERRORS, cache_folders, purge_corrupt_cache,  # noqa: E402,F401
                    retry_on_corrupt_cache)
from .workers import MIN_ITEMS_PER_WORKER, run_workers, stop_workers  # noqa: E402,F401

#: whether this is the replaying process's renderer.jit (renderer/jit_replayed.py): never here
REPLAYING = False


class _ImportedWhenUsed(types.ModuleType):
    """A stand-in for a module not imported yet: the first use of one of its attributes
    imports the module, and every use goes to it."""

    def __getattr__(self, attribute):
        if attribute.startswith("__"):
            raise AttributeError(attribute)
        if sys.modules.get(self.__name__) is self:
            del sys.modules[self.__name__]
        return getattr(importlib.import_module(self.__name__), attribute)


@contextlib.contextmanager
def _refusing(names, why):
    """Within the block, importing one of the modules `names` not imported yet (or one of
    its submodules) raises ImportError ("... not while `why`"); a later import works as
    ever."""
    names = tuple(name for name in names if name not in sys.modules)

    class Refuse:
        @staticmethod
        def find_spec(name, path=None, target=None):
            if any(name == n or name.startswith(n + ".") for n in names):
                raise ImportError(f"{name}: not while {why}")
            return None

    if not names:
        yield
        return
    sys.meta_path.insert(0, Refuse)
    try:
        yield
    finally:
        sys.meta_path.remove(Refuse)


@contextlib.contextmanager
def _numba_import_without_extras():
    """Within the block, importing numba leaves out three modules it does not need to load
    with (with _extensions_looked_up_once, some 20 ms of a warm render process):

    - scipy, which numba imports only to check its version (a later `import scipy` works);
    - yaml, for a `.numba_config.yaml` in the working folder: refused only where there is
      none, and numba's config gets a stand-in that imports it when a later compile finds
      one (where yaml is installed: numba's own check);
    - importlib.metadata, for the entry points of Numba's extensions: a stand-in while numba
      loads, which imports it at its first use (see _extensions_looked_up_once).

    Nothing is left out where numba is imported already, or with the quick start off
    (renderer.cache.quick_start)."""
    if "numba" in sys.modules or not quick_start():
        yield
        return
    refused = [name for name in ("scipy", "yaml") if name not in sys.modules]
    if "yaml" in refused and os.path.exists(".numba_config.yaml"):
        refused.remove("yaml")
    stand_in = None
    if "importlib.metadata" not in sys.modules:
        stand_in = sys.modules["importlib.metadata"] = _ImportedWhenUsed("importlib.metadata")
    try:
        with _refusing(refused, "numba loads"):
            yield
    finally:
        if stand_in is not None and sys.modules.get("importlib.metadata") is stand_in:
            del sys.modules["importlib.metadata"]
    config = sys.modules.get("numba.core.config")
    if "yaml" in refused and config is not None and getattr(config, "_HAVE_YAML", True) is False:
        import importlib.util
        if importlib.util.find_spec("yaml") is not None:
            config.yaml, config._HAVE_YAML = _ImportedWhenUsed("yaml"), True


with _numba_import_without_extras():
    import numba  # noqa: E402  (after the OpenMP policy is set)
from .pack import SHADE_ARGUMENTS  # noqa: E402
from . import replay as _replay  # noqa: E402

#: whether Numba's code libraries keep their object code, for export_for_replay (in a process
#: that will export: replay.want_exports)
KEEPS_OBJECT_CODE = _replay.exporting() and _replay.keep_object_code()


def _copy_inlined_scopes_once():
    """Make Numba's inlining (inline="always") copy a callee's variable scope once per
    inlined call rather than once per basic block of the callee. Its copy_ir deep-copies each
    block with a memo of its own, and every block holds the whole scope, so a callee of B
    blocks and V variables cost B x V copies at each call site: 2 s of the 13 s a new machine
    spent compiling scenes/default.toml. The copies are the same ones (its own check wants a
    single scope, and the per-block copies compared equal); only their number changes.
    Applied as the first compile starts (a run that loads every kernel from the cache never
    imports the inliner); left alone where Numba's inliner is not the one this was written
    against."""
    import copy
    from numba.core import inline_closurecall, ir
    worker = getattr(inline_closurecall, "InlineWorker", None)
    if (getattr(inline_closurecall, "copy", None) is not copy or worker is None
            or not hasattr(worker, "inline_ir")):
        return False
    memos = []

    class SharedScopeCopy:
        def __getattr__(self, name):
            return getattr(copy, name)

        @staticmethod
        def deepcopy(x, memo=None):
            # The blocks of one callee, copied for one inlined call, share one memo.
            if memo is None and memos and isinstance(x, ir.Block):
                memo = memos[-1].setdefault(id(x.scope), {})
            return copy.deepcopy(x, memo)

    inline_ir = worker.inline_ir

    def inline_ir_sharing_scopes(self, *args, **kwargs):
        memos.append({})
        try:
            return inline_ir(self, *args, **kwargs)
        finally:
            memos.pop()

    worker.inline_ir = inline_ir_sharing_scopes
    inline_closurecall.copy = SharedScopeCopy()
    return True


class _BeforeFirstCompile(numba.core.event.Listener):
    patched = None

    def on_start(self, _event):
        if self.patched is None:
            type(self).patched = _copy_inlined_scopes_once()
            resume_collection()

    def on_end(self, _event):
        pass


numba.core.event.register("numba:compile", _BeforeFirstCompile())


@contextlib.contextmanager
def _without_scipy():
    """Within the block, `import scipy.linalg` fails. Numba's array functions look for a
    BLAS through scipy.linalg when they load (60 ms of every process: it imports much of
    scipy), for np.dot and np.linalg inside kernels, which no kernel of ours calls; a later
    `import scipy.linalg` works as ever."""
    with _refusing(["scipy.linalg"], "numba loads its array functions"):
        yield


def _load_cached_kernels_without_refresh():
    """Make a kernel's load from Numba's on-disk cache skip the refresh of Numba's compile
    contexts. Before each load Numba refreshes them, which imports and registers every
    typing and lowering module it has (the whole numpy and CPython support: some 40-70 ms
    of a warm render process, all of it at the first load) although loading a compiled
    kernel types and lowers nothing. What a load does need is kept: Numba's runtime (NRT: its symbols
    are linked into the loaded code) is set up first, and the typing of a C entry point
    (the shading variants' cfuncs, an argument of the band kernel) is imported here. A kernel
    not in the cache is compiled as ever: Numba's compiler refreshes both contexts as it
    starts. Left alone where Numba's cache is not the one this was written against."""
    from numba.core import caching
    from numba.core.runtime import nrt
    cache = getattr(caching, "Cache", None)
    if (cache is None or not hasattr(cache, "_load_overload")
            or not hasattr(cache, "_guard_against_spurious_io_errors")
            or not hasattr(getattr(nrt, "rtsys", None), "initialize")):
        return False
    import numba.experimental.function_type  # noqa: F401  (typeof a cfunc: FunctionType)

    def load_overload(self, sig, target_context):
        nrt.rtsys.initialize(target_context)
        with self._guard_against_spurious_io_errors():
            return self._load_overload(sig, target_context)

    cache.load_overload = load_overload
    return True


#: whether a cached kernel's load skips the refresh (False: Numba's own load_overload)
QUICK_LOADS = quick_start() and _load_cached_kernels_without_refresh()


def _typeof_arrays_without_numpy_ma():
    """Make Numba's type of an ndarray argument skip asking whether it is a
    numpy.ma.MaskedArray while numpy.ma is not imported. The question imports numpy.ma
    (NumPy loads it lazily: some 10 ms of a warm render process, at its first kernel call),
    and until it is imported no array can be one. Otherwise Numba's own function, unchanged.
    Left alone where Numba's typeof is not the one this was written against."""
    import numpy as np
    from numba.core.typing import typeof as module
    own = getattr(module, "_typeof_ndarray", None)
    if own is None or module.typeof_impl.dispatch(np.ndarray) is not own \
            or not all(hasattr(module, name) for name in ("numpy_support", "errors", "types")):
        return False
    numpy_support, errors, types = module.numpy_support, module.errors, module.types

    def typeof_ndarray(val, c):
        if "numpy.ma" in sys.modules:
            return own(val, c)
        # Numba's _typeof_ndarray after its MaskedArray check
        try:
            dtype = numpy_support.from_dtype(val.dtype)
        except errors.NumbaNotImplementedError:
            raise errors.NumbaValueError(f"Unsupported array dtype: {val.dtype}")
        layout = numpy_support.map_layout(val)
        readonly = not val.flags.writeable
        return types.Array(dtype, val.ndim, layout, readonly=readonly)

    module.typeof_impl.register(np.ndarray)(typeof_ndarray)
    return True


def _numba_environments_without_import():
    """Make a cached kernel's load give an environment of Numba's own code (the one of the
    `carray` a shading variant calls, in numba.np.arrayobj) its globals without importing
    that module: nopython code reads only an environment's constants (its globals serve
    object mode), and the import (numba.np.arrayobj, with Numba's string support under it)
    is some 10 ms of a warm render process that uses nothing else of it. The environment
    keeps the module's name, so a kernel compiled later that refers to it is cached as
    before. Left alone where Numba's environments are not the ones this was written
    against."""
    from numba.core import environment
    rebuild = getattr(environment, "_rebuild_env", None)
    env_class = getattr(environment, "Environment", None)
    if rebuild is None or env_class is None or not hasattr(env_class, "_memo") \
            or not hasattr(environment, "lookup_environment"):
        return False

    def _rebuild_env(modname, consts, env_name):
        if (isinstance(modname, str) and modname.startswith("numba.")
                and modname not in sys.modules
                and environment.lookup_environment(env_name) is None):
            env = env_class({"__name__": modname})
            env.consts[:] = consts
            env.env_name = env_name
            env_class._memo[env_name] = env
            return env
        return rebuild(modname, consts, env_name)

    # (Pickled by the name of the function it replaces, so cache entries stay Numba's.)
    _rebuild_env.__module__, _rebuild_env.__qualname__ = rebuild.__module__, rebuild.__qualname__
    environment._rebuild_env = _rebuild_env
    return True


def _runtime_from_cache():
    """Make Numba's runtime (NRT) load its small module of reference counting from the
    kernel cache instead of compiling it through LLVM in every process (some 15 ms of a
    warm render process). The entry is keyed by Numba's and llvmlite's versions and the
    machine code's target (as Numba keys its own entries); one that does not load is
    compiled again and rewritten. Left alone where Numba's runtime is not the one this was
    written against."""
    import hashlib

    import llvmlite
    from numba.core.runtime import nrtdynmod
    if not all(hasattr(nrtdynmod, name) for name in ("create_nrt_module",
                                                     "compile_nrt_functions")):
        return False

    def path_for(codegen_):
        key = repr((numba.__version__, llvmlite.__version__, codegen_.magic_tuple()))
        digest = hashlib.sha1(key.encode()).hexdigest()[:16]
        return Path(cache_folders()[0]) / f"nrt-{digest}.pickle"

    def compile_nrt_functions(ctx):
        codegen_ = ctx.codegen()
        path = path_for(codegen_)
        try:
            with open(path, "rb") as f:
                return codegen_.unserialize_library(pickle.load(f))
        except Exception:            # missing, truncated, another format: compiled below
            pass
        # nrtdynmod.compile_nrt_functions, keeping the machine code to store
        ir_mod, library = nrtdynmod.create_nrt_module(ctx)
        library.enable_object_caching()
        library.add_ir_module(ir_mod)
        library.finalize()
        state = library.serialize_using_object_code()
        store(path, lambda f: pickle.dump(state, f, protocol=4))
        return library

    nrtdynmod.compile_nrt_functions = compile_nrt_functions
    return True


def _object_symbols(object_code):
    """The names an ELF64 little-endian relocatable object defines for others (its global
    and weak symbols not undefined), or None where it is not such an object."""
    import struct
    data = bytes(object_code)
    if data[:4] != b"\x7fELF" or data[4:6] != b"\x02\x01":
        return None
    try:
        return _replay._symbols(data)[0]
    except (struct.error, ValueError, IndexError, UnicodeDecodeError):   # truncated, damaged
        return None


_SHARED_BITCODE = "_shadeline_shared_bitcode"


def _shared_modules_when_linked():
    """Make a kernel's load from the cache parse its LLVM IR (the bitcode Numba keeps
    beside the machine code, for inlining it into a caller compiled later) only when a
    caller is compiled, not at every load: a warm process runs the machine code and
    compiles nothing (parsing every kernel's IR, and reading its names from it: some 20 ms of
    a warm render process).
    The names the code defines, which Numba read from that IR, are read from the machine
    code's own symbol table. Left alone where Numba's code libraries are not the ones this
    was written against."""
    from numba.core import codegen
    library = getattr(codegen, "CPUCodeLibrary", None)
    if library is None or not all(hasattr(library, name) for name in (
            "_unserialize", "_get_module_for_linking", "_finalize_final_module",
            "enable_object_caching", "_set_compiled_object")):
        return False
    unserialize = library._unserialize.__func__
    get_module_for_linking = library._get_module_for_linking

    def _unserialize(cls, codegen_, state):
        name, kind, data = state
        engine = getattr(codegen_, "_engine", None)
        symbols = None
        if kind == "object" and isinstance(data, tuple) and len(data) == 2 \
                and isinstance(getattr(engine, "_defined_symbols", None), set):
            symbols = _object_symbols(data[0])
        if symbols is None:
            return unserialize(cls, codegen_, state)
        # CPUCodeLibrary._unserialize of machine code, the IR kept as it came
        object_code, shared_bitcode = data
        self = codegen_.create_library(name)
        self.enable_object_caching()
        self._set_compiled_object(object_code)
        self.__dict__[_SHARED_BITCODE] = shared_bitcode
        self._finalize_final_module()
        engine._defined_symbols |= symbols
        return self

    def _get_module_for_linking(self):
        shared_bitcode = self.__dict__.pop(_SHARED_BITCODE, None)
        if shared_bitcode is not None:
            self._shared_module = codegen.ll.parse_bitcode(shared_bitcode)
        return get_module_for_linking(self)

    library._unserialize = classmethod(_unserialize)
    library._get_module_for_linking = _get_module_for_linking
    return True


def _cache_folders_checked_once():
    """Make Numba check a kernel's cache folder in full once per folder in a process, not
    for every kernel as it is defined: the full check makes the folder and writes and
    removes a temporary file in it (for each of the 90 kernels a render defines: some 4 ms
    of a warm render process); a folder checked already is asked only whether it can still be
    written (one system call), and gets the full check again where it cannot. A save still
    checks its folder first, as ever. Left alone where Numba's cache is not the one this
    was written against."""
    from numba.core import caching
    mixin = getattr(caching, "_SourceFileBackedLocatorMixin", None)
    if mixin is None or not isinstance(mixin.__dict__.get("from_function"), classmethod):
        return False
    checked = set()

    def from_function(cls, py_func, py_file):
        # _SourceFileBackedLocatorMixin.from_function, the check once per folder
        if not os.path.exists(py_file):
            return None
        self = cls(py_func, py_file)
        path = self.get_cache_path()
        if path not in checked or not os.access(path, os.W_OK):
            try:
                self.ensure_cache_path()
            except OSError:
                return None
            checked.add(path)
        return self

    mixin.from_function = classmethod(from_function)
    return True


def _extensions_looked_up_once():
    """Make Numba's search for its extensions (the `numba_extensions` entry points of every
    installed package, which it runs before a process's first kernel call: importing
    importlib.metadata and reading every package's metadata) run once per set of installed
    packages: whether it found any is remembered with the sys.path it searched and the
    time stamps of its packages (cache_dir()/numba-extensions.txt); a process with the same
    ones skips the search where there were none, and leaves it to Numba's own (which loads
    them) where there were. Installing or removing a package changes a time stamp: the
    search runs again. Left alone where Numba's extensions are not the ones this was
    written against."""
    from numba.core import entrypoints
    own = getattr(entrypoints, "init_all", None)
    if own is None or not isinstance(getattr(entrypoints, "_already_initialized", None), bool):
        return False

    def installed():
        # Each sys.path folder's packages (their metadata folders) and those folders' time
        # stamps, which a package's install, removal or reinstall changes
        import hashlib
        stamps = []
        for entry in sys.path:
            folder = entry or "."
            try:
                names = sorted(n for n in os.listdir(folder)
                               if n.endswith((".dist-info", ".egg-info")))
                stamps.append((entry, [(n, os.stat(os.path.join(folder, n)).st_mtime_ns)
                                       for n in names]))
            except OSError:
                stamps.append((entry, None))
        return hashlib.sha1(repr((sys.version, stamps)).encode()).hexdigest()

    def init_all():
        if entrypoints._already_initialized:
            return
        from .cache import cache_dir
        path, key = cache_dir() / "numba-extensions.txt", installed()
        try:
            known = path.read_text()
        except (OSError, UnicodeDecodeError):
            known = None
        if known not in (f"{key} none", f"{key} some"):
            # Searched here, once: Numba's own searches again only where it finds some
            import importlib.metadata
            found = "some" if list(importlib.metadata.entry_points().select(
                group="numba_extensions", name="init")) else "none"
            known = f"{key} {found}"
            store(path, lambda f: f.write(known.encode()))
        if known == f"{key} none":
            entrypoints._already_initialized = True      # what Numba's does, finding none
            return
        own()

    entrypoints.init_all = init_all
    return True


#: each of a warm process's further savings, applied (True) or left alone (False; all of
#: them with the quick start off)
QUICK_START = {name: quick_start() and save() for name, save in dict(
    typeof=_typeof_arrays_without_numpy_ma,
    environments=_numba_environments_without_import,
    runtime=_runtime_from_cache,
    shared_modules=_shared_modules_when_linked,
    cache_folders=_cache_folders_checked_once,
    extensions=_extensions_looked_up_once).items()}


def _refresh_without_scipy():
    """Run the CPU context's part of every refresh without scipy.linalg (see
    _without_scipy): the first refresh, whichever compile makes it (a kernel's, or a
    shading variant's cfunc), imports Numba's array functions."""
    from numba.core.cpu import CPUContext
    load = CPUContext.load_additional_registries

    def load_additional_registries(self):
        with _without_scipy():
            load(self)

    CPUContext.load_additional_registries = load_additional_registries


_refresh_without_scipy()


class StaleCall(Exception):
    """A cached kernel calls a kernel by a name the cache no longer defines (see
    _calls_by_name): the caller is compiled again."""


def _calls_by_name():
    """Let a kernel's callers call it by its symbol instead of linking its code into theirs
    (called_kernel). Numba links every callee's LLVM module into each caller, where LLVM
    optimizes and generates its machine code again: a kernel under three callers went
    through LLVM four times. A called kernel's library is tagged with its module, name,
    argument types and symbol as Numba adds its compiled (or loaded) overload; a caller that
    would link it only notes the call (and inherits the notes of what it links). The notes
    go into the caller's cache entry, and loading that entry first loads (or compiles) each
    kernel it calls, so that its symbol is defined before the caller's machine code is.
    A called kernel's symbol is the same in every process that compiles it from the same
    code (Numba numbers each function it compiles in a process, and the number is part of
    the symbol; a called kernel's is a hash of its code instead), so a callee compiled in
    another process (the warm-up's, a worker's) serves a caller compiled here; one whose
    code changed since has another symbol and makes the caller's entry stale (StaleCall:
    compiled again against it). Left alone (callees linked, as Numba does) where Numba's
    code library is not the one this was written against."""
    import importlib

    from numba.core import bytecode, caching, codegen
    library = codegen.CPUCodeLibrary
    cache = getattr(caching, "Cache", None)
    identity = getattr(bytecode, "FunctionIdentity", None)
    if not all(hasattr(library, name) for name in (
            "add_linking_library", "serialize_using_object_code", "_unserialize")) \
            or cache is None or not hasattr(cache, "load_overload") \
            or not hasattr(identity, "from_function"):
        return False
    from_function = identity.from_function.__func__

    def stable_identity(cls, pyfunc):
        self = from_function(cls, pyfunc)
        number = getattr(self.func, _STABLE, None)
        if number is not None:
            self.unique_id = number
            self.unique_name = f"{self.func_qualname}${number}"
        return self
    link, serialize = library.add_linking_library, library.serialize_using_object_code
    unserialize = library._unserialize.__func__
    load_overload = cache.load_overload

    def add_linking_library(self, callee):
        calls = self.__dict__.setdefault(_CALLS, [])
        called = getattr(callee, _CALLED, None)
        for call in ([called] if called else getattr(callee, _CALLS, ())):
            if call not in calls:
                calls.append(call)
        if called:
            callee._ensure_finalized()
        else:
            link(self, callee)

    def serialize_using_object_code(self):
        name, kind, data = serialize(self)
        calls = getattr(self, _CALLS, None)
        return (name, kind, data + (tuple(calls),)) if calls else (name, kind, data)

    def _unserialize(cls, codegen_, state):
        name, kind, data = state
        calls = data[2] if kind == "object" and len(data) == 3 else ()
        for module, qualname, argtypes, symbol in calls:
            try:
                callee = importlib.import_module(module)
                for part in qualname.split("."):
                    callee = getattr(callee, part)
                callee.compile(argtypes)
                defined = callee.overloads[argtypes].fndesc.mangled_name
            except (ImportError, AttributeError, KeyError) as error:
                raise StaleCall(f"{module}.{qualname}") from error
            if defined != symbol:
                raise StaleCall(f"{module}.{qualname}")
        lib = unserialize(cls, codegen_, (name, kind, data[:2]) if calls else state)
        if calls:
            setattr(lib, _CALLS, list(calls))
        return lib

    def load_overload_or_stale(self, sig, target_context):
        try:
            return load_overload(self, sig, target_context)
        except StaleCall:
            return None

    library.add_linking_library = add_linking_library
    library.serialize_using_object_code = serialize_using_object_code
    library._unserialize = classmethod(_unserialize)
    cache.load_overload = load_overload_or_stale
    identity.from_function = classmethod(stable_identity)
    return True


#: a code library's attributes: the call of a called kernel (module, qualname, argument
#: types, symbol), and the calls a caller's machine code makes by name; a called kernel's
#: Python function's: the number its symbols carry
_CALLED, _CALLS, _STABLE = "_shadeline_called", "_shadeline_calls", "_shadeline_number"


def _code_number(code):
    """A number for `code` that is the same in every process: a hash of its bytecode, names
    and constants (nested functions' alike) and where it starts."""
    import hashlib
    digest = hashlib.sha1()

    def add(code):
        digest.update(code.co_code)
        digest.update(repr((code.co_names, code.co_varnames, code.co_freevars,
                            code.co_firstlineno, code.co_filename)).encode())
        for constant in code.co_consts:
            if hasattr(constant, "co_code"):
                add(constant)
            else:
                digest.update(repr(constant).encode())
    add(code)
    return int(digest.hexdigest()[:12], 16)


#: whether callers call a called_kernel by name (False: they link it in, as Numba does)
CALLS_BY_NAME = _calls_by_name()


def _called(dispatcher):
    """`dispatcher` with each overload's library tagged as a called kernel's (the plain
    function as it is, under NUMBA_DISABLE_JIT)."""
    add_overload = getattr(dispatcher, "add_overload", None)
    if add_overload is None:
        return dispatcher
    if CALLS_BY_NAME:
        setattr(dispatcher.py_func, _STABLE, _code_number(dispatcher.py_func.__code__))

    def tagged(cres):
        if CALLS_BY_NAME:
            setattr(cres.library, _CALLED, (cres.fndesc.modname, cres.fndesc.qualname,
                                            tuple(cres.signature.args),
                                            cres.fndesc.mangled_name))
        return add_overload(cres)
    dispatcher.add_overload = tagged
    return dispatcher

# no_cfunc_wrapper: Numba compiles a C wrapper of every kernel besides, for passing it as a
# first-class function; ours are called directly (the one C entry point, a variant's, is a
# cfunc of its own), so none is compiled (a cold single-process render compiled ~8 % less).
_FLAGS = dict(cache=True, fastmath=False, error_model="numpy", nogil=True, no_cfunc_wrapper=True)

#: every dispatcher and C entry point made here, for replay.export
_DISPATCHERS, _CFUNCS = [], []


def _exported(decorator, made=_DISPATCHERS):
    """`decorator`, each kernel it makes listed in `made` (for replay.export)."""
    def make(function):
        compiled = decorator(function)
        made.append(compiled)
        return compiled
    return make


def export_for_replay(variants=None):
    """Store the machine code this process's kernels compiled or loaded, for a later process
    that replays it (renderer/replay.py), and `variants` (replay.predicted_variant's name ->
    the variant rendered with); returns how many entries it added."""
    from . import replay
    if not KEEPS_OBJECT_CODE:
        return 0
    return replay.export([d for d in _DISPATCHERS if getattr(d, "overloads", None)],
                         [c for c in _CFUNCS if getattr(c, "_library", None) is not None],
                         variants)


#: a serial kernel or helper (inlined into its callers by LLVM where it pays)
kernel = _exported(numba.njit(**_FLAGS))
#: a kernel that only other kernels call, never Python (a generated variant's, the band
#: kernel's callees): no Python wrapper compiled for it, which for a kernel taking bundles
#: unboxes every array of every one
inner_kernel = _exported(numba.njit(no_cpython_wrapper=True, **_FLAGS))
#: a helper of a hot loop, inlined into its callers at Numba's level (a plain call would pass
#: every array it takes by value, per sample)
inline_kernel = numba.njit(inline="always", **_FLAGS)
#: a helper of several callers, inlined into each by LLVM: compiled once (and cached), so a
#: caller's compile links its code in instead of typing and lowering a copy at every call
linked_inline_kernel = _exported(numba.njit(forceinline=True, **_FLAGS))
#: a linked_inline_kernel that only other kernels call (no Python wrapper: see inner_kernel)
inner_linked_kernel = _exported(numba.njit(forceinline=True, no_cpython_wrapper=True,
                                                **_FLAGS))
#: a large kernel that only other kernels call, each call doing much work (a band's raster
#: pass, a row of pixels, a chunk of shading points): compiled once, its callers' machine
#: code calls it by its symbol instead of holding a copy (_calls_by_name), so a caller's
#: compile optimizes and generates only its own code
def called_kernel(function):
    return _called(_exported(numba.njit(no_cpython_wrapper=True, **_FLAGS))(function))


#: a kernel whose outer loop is `prange`
parallel_kernel = _exported(numba.njit(parallel=True, **_FLAGS))
#: a C entry point of the shading variants (pack.SHADE_ARGUMENTS: pointers and counts), called
#: through a pointer by kernels that are compiled once for all of them
_SHADING_SIGNATURE = numba.types.void(*[numba.types.voidptr if kind == "pointer"
                                         else numba.types.int64
                                         for _, kind in SHADE_ARGUMENTS])
shading_entry = _exported(numba.cfunc(_SHADING_SIGNATURE, cache=True, error_model="numpy",
                                      fastmath=False), _CFUNCS)
#: the type the kernels that call an entry point see it as: one for every variant (so they
#: can be compiled before any variant is: pipeline._variant)
shading_entry_type = numba.types.FunctionType(_SHADING_SIGNATURE)
#: an array over the memory a C entry point was handed: carray(pointer, shape, dtype)
carray = numba.carray

prange = numba.prange

#: inside a parallel loop, the index of the thread running it (for per-thread scratch)
thread_id = numba.get_thread_id


@numba.extending.intrinsic
def entry_at(typingctx, address):
    """The C entry point at `address` (an int64: a variant's `shading_entry.address`), as a
    value of shading_entry_type: a kernel called from Python takes the address, not the
    entry (whose type Numba's wrapper would work out through Numba's Python)."""
    if not isinstance(address, numba.types.Integer):
        return None

    def codegen(context, builder, signature, args):
        from numba.core import cgutils
        from llvmlite import ir
        entry = cgutils.create_struct_proxy(shading_entry_type)(context, builder)
        null = context.get_constant_null(numba.types.voidptr)
        entry.c_addr = builder.inttoptr(args[0], ir.IntType(8).as_pointer())
        entry.py_addr, entry.jit_addr = null, null
        return entry._getvalue()
    return shading_entry_type(address), codegen


@numba.extending.intrinsic
def _float64_bits(typingctx, x):
    """The IEEE 754 bits of a float64, as an int64 (a no-op bit cast)."""
    if x != numba.types.float64:
        return None

    def codegen(context, builder, signature, args):
        from llvmlite import ir
        return builder.bitcast(args[0], ir.IntType(64))
    return numba.types.int64(numba.types.float64), codegen


@numba.extending.intrinsic
def _bits_float64(typingctx, x):
    """The float64 whose IEEE 754 bits are the int64 x."""
    if x != numba.types.int64:
        return None

    def codegen(context, builder, signature, args):
        from llvmlite import ir
        return builder.bitcast(args[0], ir.DoubleType())
    return numba.types.float64(numba.types.int64), codegen


#: whether kernels run as their Python functions (NUMBA_DISABLE_JIT=1, the suite's twin runs)
PLAIN_PYTHON = bool(numba.config.DISABLE_JIT)

if PLAIN_PYTHON:
    # Plain Python: the same casts by numpy.
    def float64_bits(x):
        import numpy as np
        return np.float64(x).view(np.int64)

    def bits_float64(x):
        import numpy as np
        return np.int64(x).view(np.float64)

    def entry_at(address):          # noqa: F811  (the entry itself, in plain Python)
        return address
else:
    float64_bits, bits_float64 = _float64_bits, _bits_float64


def borrowed(array):
    """The same array (or bundle: every array of a tuple, at any depth) without its
    reference count: in a kernel, a view that Numba neither increments nor decrements as it
    is passed on, copied or dropped (each of which is otherwise an atomic add on the array's
    count: with the band kernel's bundles, 6-14 % of a 640x480 frame). Only for an array
    that outlives every use of the view (a kernel's argument: its caller holds it). In plain
    Python, the array itself.

    Write only through a borrowed array held in a variable, never as `bundle.array[i] = v`
    on a tuple made of borrowed arrays in the kernel: Numba's dead-code pass cannot tell that
    such an array is the caller's and may drop the write (it did, to the band kernel's
    per-band counts with its image bundle rebuilt so, in the test suite's process only:
    whether the pass runs there depends on what was inlined). As an overload inlined at
    Numba's level it had the pass drop such writes everywhere; it is lowered in place, with
    no function of its own."""
    return array


@numba.extending.type_callable(borrowed)
def _type_borrowed(context):
    def typer(value):
        if isinstance(value, (numba.types.Array, numba.types.BaseTuple)):
            return value
    return typer


def _borrowed_value(context, builder, kind, value):
    """`value` of Numba type `kind` with every array in it (a tuple's, at any depth) left
    without its meminfo and parent."""
    if isinstance(kind, numba.types.Array):
        a = context.make_array(kind)(context, builder, value=value)
        view = context.make_array(kind)(context, builder)
        view.meminfo = context.get_constant_null(numba.types.MemInfoPointer(kind.dtype))
        view.parent = context.get_constant_null(numba.types.pyobject)
        view.nitems, view.itemsize, view.data = a.nitems, a.itemsize, a.data
        view.shape, view.strides = a.shape, a.strides
        return view._getvalue()
    if isinstance(kind, numba.types.BaseTuple):
        out = context.get_constant_undef(kind)
        for i, item_kind in enumerate(kind):
            item = _borrowed_value(context, builder, item_kind, builder.extract_value(value, i))
            out = builder.insert_value(out, item, i)
        return out
    return value


@numba.extending.lower_builtin(borrowed, numba.types.Array)
@numba.extending.lower_builtin(borrowed, numba.types.BaseTuple)
def _lower_borrowed(context, builder, signature, args):
    # Lowered in place: no function of its own to compile for each type it is given.
    return _borrowed_value(context, builder, signature.args[0], args[0])


@contextlib.contextmanager
def watching_compiles(on_start, on_end):
    """Within the block, call on_start() as Numba begins compiling a kernel and on_end() as
    it finishes (nested for the kernels a kernel calls). A kernel loaded from the on-disk
    cache, or already compiled in this process, calls neither: only a cold run compiles."""
    from numba.core import event

    class Listener(event.Listener):
        def on_start(self, _event):
            on_start()

        def on_end(self, _event):
            on_end()

    with event.install_listener("numba:compile", Listener()):
        yield


#: the environment variable naming a folder where each process that compiles kernels writes,
#: at its exit, when it began and when each compile began and ended (bench_compile's profile
#: of a first run: the render's process and the warm-up's)
COMPILE_LOG = "SHADELINE_COMPILE_LOG"


def _log_compiles(folder):
    """Record this process's compiles (kernel, depth, start, end: seconds since this module
    was imported, at the wall-clock time `began`) and write them to `folder`/compiles-<pid>.json
    at its exit, with the pid of the warm-up process it started (if any)."""
    import atexit
    import json
    import time

    from numba.core import event
    began, start = time.time(), time.perf_counter()
    events, open_ = [], []

    class Listener(event.Listener):
        def on_start(self, ev):
            open_.append((ev.data["dispatcher"].py_func.__qualname__,
                          time.perf_counter() - start))

        def on_end(self, _ev):
            name, t = open_.pop()
            events.append([name, len(open_), round(t, 4),
                           round(time.perf_counter() - start, 4)])

    event.register("numba:compile", Listener())

    def write():
        warmup = sys.modules.get(f"{__package__}.warmup")
        started = getattr(warmup, "_started", None) if warmup else None
        record = dict(pid=os.getpid(), began=began, argv=sys.argv[:3],
                      warmup_pid=getattr(started, "pid", None), ended=round(
                          time.perf_counter() - start, 4), compiles=events)
        try:
            path = Path(folder) / f"compiles-{os.getpid()}.json"
            path.write_text(json.dumps(record))
        except OSError:
            pass
    atexit.register(write)


if os.environ.get(COMPILE_LOG):
    _log_compiles(os.environ[COMPILE_LOG])


def set_threads(n):
    """Use `n` worker threads (at most what numba found); returns the number in use."""
    n = max(1, min(int(n), numba.config.NUMBA_NUM_THREADS))
    numba.set_num_threads(n)
    return n


def get_threads():
    return numba.get_num_threads()


@inline_kernel
def share(n, worker, workers):
    """Worker `worker`'s part [first, last) of range(n), cut into `workers` equal parts."""
    per = (n + workers - 1) // workers
    return min(n, worker * per), min(n, (worker + 1) * per)


