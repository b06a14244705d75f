"""A warm `shadeline render` without Numba: the machine code of the kernels a render called,
kept beside Numba's cache, loaded and called through llvmlite and Numba's own C modules.

A warm render process spent some 110 ms of its 300-450 ms importing Numba's Python modules
to load kernels that were all in the cache already, and nothing in it compiled. A render
that compiles or loads through Numba (`numba` mode) afterwards `export`s what it called:

- for each kernel called from Python, per argument types: the symbol of Numba's Python
  wrapper of it, the constants of its environment, and the object code it needs (its own
  library's, those of the kernels it calls by name, Numba's runtime's: found through the
  symbols each object defines and leaves undefined);
- for each C entry point (a shading variant's cfunc): its symbol and object code.

The next such render (`engage`: one image of a scene file, the CLI's plain `render`) installs
renderer/jit_replayed.py as renderer.jit, whose kernels look their arguments' types up here
and call the wrapper (Numba's own `_dynfunc.make_function`, as Numba calls a loaded one).
Nothing of Numba's Python is imported; its C modules (_helperlib, _dynfunc, _nrt_python) are
loaded from their files under their own names, and the symbols Numba would register for
the object code are registered alike (the exporting process checks each one: an object
that needs a symbol resolved otherwise is not exported).

A scene whose shading variant is not stored (`predicted_variant`, told from the scene before
anything is rendered) is rendered with Numba from the start. A call it cannot serve
(argument types never exported, a kernel attribute only Numba has) raises `Miss`; the CLI
then runs the same command again with Numba (`rerun_with_numba`: it has written nothing
yet), which exports what was missing. Everything is keyed by `stamp()`:
Python's, Numba's, llvmlite's and NumPy's installs, the renderer's sources, Numba's
settings, the CPU: any change and nothing stored is used (Numba's own cache, not this,
then serves, and the next export starts the store afresh). SHADELINE_REPLAY=0 turns it off.
"""
import contextlib
import hashlib
import importlib.util
import io
import os
import pickle
import struct
import sys
import threading
from pathlib import Path

#: the environment variable that turns replay off (SHADELINE_REPLAY=0)
SWITCH = "SHADELINE_REPLAY"
#: the environment variable that tells the process a replaying one ran again with Numba why
#: (what it missed): it exports, and does not replay
MISSED = "SHADELINE_REPLAY_MISSED"
#: the store's layout; a store of another is not read
FORMAT = 4

_engaged = False
_exporting = False
#: held while the JIT is made or loads code (a kernel's first call may come from several
#: worker threads at once)
_lock = threading.RLock()


class Miss(BaseException):
    """What a replaying process cannot do without Numba. (Not an Exception: no handler of
    a render's failures takes it for one; the CLI reruns the command with Numba.)"""


def enabled():
    from .cache import quick_start
    return os.environ.get(SWITCH, "1") != "0" and quick_start()


def engaged():
    """Whether this process replays (renderer.jit is renderer/jit_replayed.py)."""
    return _engaged


# --------------------------------------------------------------------------------------------
# What the stored code depends on

def _installed(package):
    spec = importlib.util.find_spec(package)
    if spec is None or not spec.origin:
        return None
    st = os.stat(spec.origin)
    return package, spec.origin, st.st_mtime_ns, st.st_size


def stamp():
    """A hash of everything the stored machine code and its use depend on."""
    here = Path(__file__).resolve().parent
    sources = []
    for name in sorted(os.listdir(here)):
        if name.endswith(".py"):
            st = os.stat(here / name)
            sources.append((name, st.st_mtime_ns, st.st_size))
    settings = sorted((k, v) for k, v in os.environ.items() if k.startswith("NUMBA_")
                      and k != "NUMBA_CACHE_DIR")
    key = (FORMAT, sys.version, sys.executable, [_installed(p) for p in
                                                  ("numba", "llvmlite", "numpy")],
           sources, settings)
    return hashlib.sha1(repr(key).encode()).hexdigest()[:20]


def store_path(key=None):
    from .cache import cache_dir
    return cache_dir() / "replay" / f"{key or stamp()}.pickle"


def _source_stamp(module):
    """(path, mtime, size) of a module's source file outside the renderer's folder (a
    generated variant's), else None (stamp() covers the renderer's own)."""
    mod = sys.modules.get(module)
    path = getattr(mod, "__file__", None)
    if not path:
        return None
    path = os.path.abspath(path)
    if os.path.dirname(path) == os.path.dirname(os.path.abspath(__file__)):
        return None
    try:
        st = os.stat(path)
    except OSError:
        return None
    return path, st.st_mtime_ns, st.st_size


class _NoNumba(pickle.Unpickler):
    """An unpickler that refuses anything of Numba's or llvmlite's (which would import it)."""

    def find_class(self, module, name):
        if module.split(".")[0] in ("numba", "llvmlite"):
            raise pickle.UnpicklingError(f"{module}.{name}")
        return super().find_class(module, name)


def _read(path):
    try:
        with open(path, "rb") as f:
            data = _NoNumba(f).load()
    except Exception:           # missing, truncated, another format
        return None
    return data if isinstance(data, dict) and data.get("format") == FORMAT else None


# --------------------------------------------------------------------------------------------
# Argument types, as Numba's dispatcher types them

def value_key(value):
    """The key of a kernel argument's Numba type, computed without Numba (Miss where it
    is of a kind the store does not hold)."""
    import numpy as np
    kind = type(value)
    if kind is np.ndarray:
        flags = value.flags
        if not flags.aligned or value.dtype.fields is not None:
            raise Miss("array")
        layout = "C" if flags.c_contiguous else "F" if flags.f_contiguous else "A"
        return ("a", value.dtype.str, value.ndim, layout, not flags.writeable)
    if kind is bool:
        return ("s", "|b1")
    if kind is int:
        if -2 ** 63 <= value < 2 ** 63:
            return ("s", "<i8")
        raise Miss("int")
    if kind is float:
        return ("s", "<f8")
    if isinstance(value, np.generic) and value.dtype.kind in "biuf":
        return ("s", value.dtype.str)
    if kind is tuple:
        return ("t", tuple(value_key(v) for v in value))
    if isinstance(value, tuple) and hasattr(kind, "_fields"):
        return ("n", kind.__module__, kind.__qualname__, tuple(value_key(v) for v in value))
    if value is None:
        return ("0",)
    raise Miss(kind.__name__)


def type_key(nbtype):
    """value_key of the values Numba types as `nbtype` (None: a type it does not cover)."""
    from numba.core import types
    from numba.np import numpy_support
    try:
        if isinstance(nbtype, types.Array):
            dtype = numpy_support.as_dtype(nbtype.dtype)
            if not nbtype.aligned or dtype.fields is not None:
                return None
            return ("a", dtype.str, nbtype.ndim, nbtype.layout, not nbtype.mutable)
        if isinstance(nbtype, (types.Integer, types.Float, types.Boolean)):
            return ("s", numpy_support.as_dtype(nbtype).str)
        if isinstance(nbtype, types.BaseNamedTuple):
            cls = nbtype.instance_class
            items = tuple(type_key(t) for t in nbtype.types)
            return None if None in items else ("n", cls.__module__, cls.__qualname__, items)
        if isinstance(nbtype, types.BaseTuple):
            items = tuple(type_key(t) for t in nbtype.types)
            return None if None in items else ("t", items)
        if nbtype == types.none:
            return ("0",)
    except Exception:
        return None
    return None


# --------------------------------------------------------------------------------------------
# Object code

def _symbols(data):
    """(defined, undefined) global names of an ELF64 little-endian relocatable object (read
    as ElfLinker reads its symbol table)."""
    defined, undefined = set(), set()
    for name, info, shndx, _, _ in ElfLinker._symbol_table(data, ElfLinker._sections(data)):
        if name and info >> 4 in (1, 2):                   # STB_GLOBAL, STB_WEAK
            (defined if shndx else undefined).add(name)
    return defined, undefined


def _numba_file(relative):
    """A file of the installed numba package, found without importing it."""
    import glob
    spec = importlib.util.find_spec("numba")
    folder = os.path.dirname(spec.origin)
    found = glob.glob(os.path.join(folder, relative + ".*.so")) + \
        glob.glob(os.path.join(folder, relative + ".*.pyd"))
    if not found:
        raise Miss(f"numba/{relative}")
    return found[0]


def _c_module(name, relative):
    """Numba's C extension module `name` (numba.<...>), loaded from its file alone where
    numba is not imported."""
    if name in sys.modules:
        return sys.modules[name]
    spec = importlib.util.spec_from_file_location(name, _numba_file(relative))
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    sys.modules[name] = module
    return module


def registered_math(helperlib):
    """The C math functions Numba bound to its helper library's (numba.core.externals:
    numba.core.intrinsics.INTR_MATH) in this process, which has Numba."""
    import llvmlite.binding as ll
    return sorted(name for name, address in helperlib.c_helpers.items()
                  if ll.address_of_symbol(name) == address)


def symbol_table(helperlib, dynfunc, nrt, math):
    """The symbols Numba registers with LLVM for the code it runs (numba.core.base's global
    helpers, its runtime's, and the C math functions `math`: registered_math's, stored):
    name -> address."""
    import builtins
    table = {"_Py_NoneStruct": id(None)}
    for helpers in (helperlib.c_helpers, dynfunc.c_helpers):
        for name, address in helpers.items():
            table["numba_" + name] = address
    for value in builtins.__dict__.values():
        if isinstance(value, type) and issubclass(value, BaseException):
            table["PyExc_" + value.__name__] = id(value)
    for name, address in nrt.c_helpers.items():
        table[name if name.startswith("_") else "NRT_" + name] = address
    for name in math:
        table[name] = helperlib.c_helpers[name]
    return table


def cpu_key():
    """The CPU this process runs on, without LLVM: a hash of /proc/cpuinfo's model name and
    flags (the machine code is specialized for them); None where there is no such file."""
    try:
        with open("/proc/cpuinfo", "rb") as f:
            text = f.read(65536)
    except OSError:
        return None
    lines = [line for line in text.split(b"\n\n")[0].splitlines()
             if line.startswith((b"model name", b"flags", b"vendor_id"))]
    return hashlib.sha1(b"\n".join(lines)).hexdigest() if lines else None


#: the environment variable that picks how stored objects are linked: "elf" (ElfLinker,
#: where it can) or "llvm" (llvmlite's MCJIT, as Numba links them)
LINKER = "SHADELINE_REPLAY_LINKER"


class ElfLinker:
    """Links x86-64 ELF relocatable objects (the ones Numba's JIT makes: code and constants in
    .text/.ltext/.lrodata/.rodata, environments as common symbols) into memory of this
    process by itself, as LLVM's runtime linker does: sections copied into an anonymous
    mapping (code and constants made read-only and executable once relocated, data kept
    writable), common symbols allocated once, each relocation (absolute and PC-relative,
    the only kinds these objects hold) applied against the symbols of every object linked
    so far, then the registered ones, then the process's. Loading llvmlite's LLVM was some
    25 ms of a replaying process. Objects of another kind, or holding another relocation,
    are `supported` by none: the caller uses llvmlite's instead."""

    _ALLOC, _WRITE, _EXEC = 0x2, 0x1, 0x4
    _KINDS = {1: ("<Q", False), 24: ("<Q", True), 2: ("<i", True), 4: ("<i", True),
              10: ("<I", False), 11: ("<i", False)}

    def __init__(self, table):
        import ctypes
        self.ctypes, self.table, self.symbols, self.kept = ctypes, table, {}, []
        self.process = ctypes.CDLL(None, use_errno=True)

    @classmethod
    def supported(cls, data):
        """Whether `data` is an object this linker links."""
        try:
            return data[:4] == b"\x7fELF" and data[4:6] == b"\x02\x01" and \
                struct.unpack_from("<H", data, 0x12)[0] == 62 and all(
                    rtype in cls._KINDS for _, _, rtype, _ in cls._relocations(
                        data, cls._sections(data)))
        except (struct.error, ValueError):
            return False

    @staticmethod
    def _sections(data):
        shoff, = struct.unpack_from("<Q", data, 0x28)
        shentsize, shnum = struct.unpack_from("<HH", data, 0x3A)
        return [struct.unpack_from("<IIQQQQIIQQ", data, shoff + i * shentsize)
                for i in range(shnum)]

    @classmethod
    def _kept(cls, section):
        _, sh_type, flags, _, _, _, _, _, _, _ = section
        # allocated, not unwinding tables (SHT_X86_64_UNWIND: nothing here unwinds)
        return bool(flags & cls._ALLOC) and sh_type != 0x70000001

    @classmethod
    def _relocations(cls, data, sections):
        """(target section, offset, type, (symbol, addend)) of each relocation of a kept
        section."""
        for _, sh_type, _, _, offset, size, link, info, _, entsize in sections:
            if sh_type != 4 or not cls._kept(sections[info]):       # SHT_RELA
                continue
            for at in range(offset, offset + size, entsize):
                r_offset, r_info, addend = struct.unpack_from("<QQq", data, at)
                yield info, r_offset, r_info & 0xFFFFFFFF, (r_info >> 32, addend)

    @staticmethod
    def _symbol_table(data, sections):
        for _, sh_type, _, _, offset, size, link, _, _, entsize in sections:
            if sh_type == 2:                                           # SHT_SYMTAB
                names = sections[link][4]
                out = []
                for at in range(offset, offset + size, entsize):
                    name, info, _, shndx, value, sz = struct.unpack_from("<IBBHQQ", data, at)
                    end = data.index(b"\0", names + name)
                    out.append((data[names + name:end].decode(), info, shndx, value, sz))
                return out
        return []

    def _mapping(self, size, writable):
        import mmap
        m = mmap.mmap(-1, max(size, 1), prot=mmap.PROT_READ | mmap.PROT_WRITE)
        self.kept.append(m)
        return m, self.ctypes.addressof(self.ctypes.c_char.from_buffer(m))

    def address(self, name):
        found = self.symbols.get(name) or self.table.get(name)
        if found is None:
            try:
                found = self.ctypes.cast(getattr(self.process, name),
                                         self.ctypes.c_void_p).value
            except AttributeError:
                found = None
        return found

    def add(self, blobs):
        """Link these objects (each needing only itself, those linked before, the registered
        symbols and the process's)."""
        parsed = [(data, self._sections(data)) for data in blobs]
        # 1. Where each kept section and each new common symbol goes.
        place, sizes = {}, [0, 0]
        commons = {}
        for n, (data, sections) in enumerate(parsed):
            for i, sec in enumerate(sections):
                if self._kept(sec):
                    writable = bool(sec[2] & self._WRITE) or sec[1] == 8      # SHT_NOBITS
                    align = max(sec[8], 1)
                    at = -(-sizes[writable] // align) * align
                    place[n, i] = (writable, at)
                    sizes[writable] = at + sec[5]
            for name, info, shndx, value, size in self._symbol_table(data, sections):
                if shndx == 0xFFF2 and name not in self.symbols and name not in commons:
                    align = max(value, 1)                              # SHN_COMMON
                    at = -(-sizes[1] // align) * align
                    commons[name] = at
                    sizes[1] = at + size
        code, code_at = self._mapping(sizes[0], False)
        data_map, data_at = self._mapping(sizes[1], True)
        base = {False: code_at, True: data_at}
        # 2. The sections' bytes, the symbols they define (the first definition of a name
        # wins, as in LLVM's linker).
        for n, (data, sections) in enumerate(parsed):
            for i, sec in enumerate(sections):
                if (n, i) in place and sec[1] != 8:
                    writable, at = place[n, i]
                    (data_map if writable else code)[at:at + sec[5]] = \
                        data[sec[4]:sec[4] + sec[5]]
        for name, at in commons.items():
            self.symbols[name] = data_at + at
        local = []
        for n, (data, sections) in enumerate(parsed):
            addresses = []
            for name, info, shndx, value, size in self._symbol_table(data, sections):
                if shndx == 0xFFF2:
                    address = self.symbols.get(name)
                elif shndx == 0xFFF1:                                  # SHN_ABS
                    address = value
                elif 0 < shndx < 0xFF00 and (n, shndx) in place:
                    writable, at = place[n, shndx]
                    address = base[writable] + at + value
                else:
                    address = None
                if address is not None and name and info >> 4 in (1, 2):
                    self.symbols.setdefault(name, address)
                addresses.append((name, info, shndx, address))
            local.append(addresses)
        # 3. Relocations.
        for n, (data, sections) in enumerate(parsed):
            for target, r_offset, rtype, (index, addend) in self._relocations(data, sections):
                name, info, shndx, address = local[n][index]
                if info & 0xF == 3:                                    # STT_SECTION
                    writable, at = place[n, shndx]
                    s_value = base[writable] + at
                elif shndx == 0 or info >> 4 in (1, 2):
                    s_value = self.address(name)
                    if s_value is None:
                        raise Miss(f"symbol {name}")
                else:
                    s_value = address
                writable, at = place[n, target]
                where = at + r_offset
                fmt, relative = self._KINDS[rtype]
                value = s_value + addend - ((base[writable] + where) if relative else 0)
                if fmt == "<Q":
                    value &= 0xFFFFFFFFFFFFFFFF
                elif not (-2 ** 31 <= value < 2 ** 32 if fmt == "<I" else
                          -2 ** 31 <= value < 2 ** 31):
                    raise Miss("relocation out of range")
                struct.pack_into(fmt, data_map if writable else code, where, value)
        # 4. Code and constants: read-only and executable from now on.
        mprotect = self.process.mprotect
        mprotect.argtypes = (self.ctypes.c_void_p, self.ctypes.c_size_t, self.ctypes.c_int)
        if mprotect(code_at, max(sizes[0], 1), 0x1 | 0x4):              # PROT_READ|PROT_EXEC
            raise Miss(f"mprotect: errno {self.ctypes.get_errno()}")

    def function_address(self, name):
        return self.symbols.get(name, 0)

    global_address = function_address


class LlvmLinker:
    """The stored objects linked by llvmlite's MCJIT, as Numba links them."""

    def __init__(self, table, cpu):
        import llvmlite.binding as ll
        self.ll, self.table = ll, table
        ll.initialize_native_target()
        ll.initialize_native_asmprinter()
        if (ll.get_host_cpu_name(), ll.get_host_cpu_features().flatten()) != cpu:
            raise Miss("another CPU")
        for name, address in table.items():
            ll.add_symbol(name, address)
        target = ll.Target.from_triple(ll.get_process_triple())
        machine = target.create_target_machine(cpu=cpu[0], features=cpu[1],
                                               reloc="static", codemodel="jitdefault")
        self.engine = ll.create_mcjit_compiler(ll.parse_assembly(""), machine)

    def address(self, name):
        return self.table.get(name) or self.ll.address_of_symbol(name)

    def add(self, blobs):
        for data in blobs:
            self.engine.add_object_file(self.ll.ObjectFileRef.from_data(data))
        self.engine.finalize_object()

    def function_address(self, name):
        return self.engine.get_function_address(name)

    def global_address(self, name):
        return self.engine.get_global_value_address(name)


class _Runtime:
    """The stored objects a replaying process has called so far, linked."""

    def __init__(self, data):
        self.data = data
        helperlib = _c_module("numba._helperlib", "_helperlib")
        self.dynfunc = _c_module("numba._dynfunc", "_dynfunc")
        nrt = _c_module("numba.core.runtime._nrt_python", "core/runtime/_nrt_python")
        nrt.memsys_use_cpython_allocator()
        table = symbol_table(helperlib, self.dynfunc, nrt, data["math"])
        choice = os.environ.get(LINKER, "elf")
        if choice == "elf" and data.get("elf") and cpu_key() and cpu_key() == data["cpu_key"]:
            self.linker = ElfLinker(table)
        else:
            self.linker = LlvmLinker(table, data["cpu"])
        self.loaded, self.envs = set(), {}

    def _load(self, entry):
        """Link the objects `entry` needs that are not linked yet (its symbols from outside
        them resolved first), and set its environments."""
        new = [h for h in entry["objects"] if h not in self.loaded]
        if new:
            for name in entry["externals"]:
                # (LLVM aborts the process on a symbol it cannot resolve: checked first.)
                if not self.linker.address(name):
                    raise Miss(f"symbol {name}")
            self.linker.add([self.data["objects"][h] for h in new])
            self.loaded.update(new)
        import ctypes
        for env_name, module, consts in entry["envs"]:
            if env_name not in self.envs:
                env = self.dynfunc.Environment({"__name__": module})
                env.consts[:] = consts
                slot = self.linker.global_address(env_name)
                if not slot:
                    raise Miss(f"environment {env_name}")
                ctypes.c_void_p.from_address(slot).value = id(env)
                self.envs[env_name] = env

    def _address(self, entry, what):
        """The address of `entry`'s symbol, its objects linked (Miss where there is none)."""
        if entry is None or entry["source"] != _source_stamp(what[0]):
            raise Miss(".".join(what[:2]) + (" for these argument types" if len(what) > 2
                                              else ""))
        self._load(entry)
        address = self.linker.function_address(entry["symbol"])
        if not address:
            raise Miss(f"{what[0]}.{what[1]}: symbol")
        return address

    def function(self, module, qualname, key):
        """A callable of kernel `qualname` of `module` for arguments of types `key`."""
        with _lock, _as_miss():
            entry = self.data["kernels"].get((module, qualname), {}).get(key)
            address = self._address(entry, (module, qualname, key))
            return self.dynfunc.make_function(sys.modules[module], qualname.split(".")[-1],
                                              f"replayed {qualname}", address,
                                              self.envs[entry["envs"][0][0]], (self,))

    def cfunc_address(self, module, qualname):
        """The address of C entry point `qualname` of `module`."""
        with _lock, _as_miss():
            return self._address(self.data["cfuncs"].get((module, qualname)), (module, qualname))


_runtime = None
_data = None          # the store as engage read it


@contextlib.contextmanager
def _as_miss():
    """Within the block, any failure is a Miss (the command then runs with Numba)."""
    try:
        yield
    except Exception as e:
        raise Miss(f"{type(e).__name__}: {e}") from e


def runtime():
    """The replaying process's JIT (made at the first kernel call)."""
    global _runtime
    with _lock, _as_miss():
        if _runtime is None:
            data = _data if _data is not None else _read(store_path())
            if data is None:
                raise Miss("no store")
            _runtime = _Runtime(data)
        return _runtime


# --------------------------------------------------------------------------------------------
# Engaging, and falling back

def predicted_variant(scene):
    """The name of the shading variant `scene` is likely to render with, told from the scene
    alone (its effects with every light reaching everything: no mesh is read); None where
    it cannot be told. `export` keeps which variant each prediction did render with."""
    try:
        from .effects import light_reach, scene_effects
        from .variants import variant_name
        return variant_name(scene_effects(scene, reach=light_reach(scene, None)))
    except Exception:
        return None


def engage(variant=None):
    """Make this process replay, where renderer.jit is not imported yet, a store for this
    code exists and (given `variant`: predicted_variant's name) holds the variant that
    prediction rendered with last (a new effect set compiles: it is rendered with Numba
    from the start, not after a replaying start that misses); returns whether it does.
    Call before anything imports renderer.jit."""
    global _engaged, _data
    if _engaged:
        return True
    if not enabled() or os.environ.get(MISSED) or "renderer.jit" in sys.modules \
            or "numba" in sys.modules:
        return False
    path = store_path()
    if not path.is_file():
        return False
    if variant is not None:
        _data = _read(path)
        if _data is None:
            return False
        actual = _data.get("variants", {}).get(variant)
        if actual is None or (f"shadeline_variant_{actual}", "shade_points") not in _data["cfuncs"]:
            return False
    _engaged = True
    import renderer
    from . import jit_replayed
    sys.modules["renderer.jit"] = jit_replayed
    renderer.jit = jit_replayed
    return True


def rerun_with_numba(why):
    """Run this process's command again from its start with Numba (exec: the same process
    id, arguments and environment, and MISSED), where a replaying process met a Miss before
    writing anything; that process then exports what it compiled or loaded."""
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):
            pass
    os.environ[MISSED] = str(why)[:200] or "?"
    os.execv(sys.executable, [sys.executable] + sys.orig_argv[1:])


# --------------------------------------------------------------------------------------------
# Exporting, from a process that has Numba

def want_exports():
    """Have this process export (its renderer.jit, imported after this, keeps the object
    code Numba would drop): the CLI's one-image render, which will not replay."""
    global _exporting
    _exporting = enabled()


def exporting():
    return _exporting


def keep_object_code():
    """Make Numba keep each code library's object code beside it (it drops it once handed to
    LLVM) so that `export` can store it. Called by renderer.jit before any library is made."""
    from numba.core import codegen
    library = getattr(codegen, "CPUCodeLibrary", None)
    getbuffer = getattr(library, "_object_getbuffer_hook", None)
    compiled = getattr(library, "_object_compiled_hook", None)
    if getbuffer is None or compiled is None:
        return False
    getbuffer, compiled = getbuffer.__func__, compiled.__func__

    def keep(module, buf):
        lib = getattr(module, "_CPUCodeLibrary__library", None)
        if lib is not None and buf:
            try:
                lib.__dict__["_shadeline_object"] = bytes(buf)
            except (ReferenceError, AttributeError):
                pass

    def _object_getbuffer_hook(cls, module):
        buf = getbuffer(cls, module)
        keep(module, buf)
        return buf

    def _object_compiled_hook(cls, module, buf):
        compiled(cls, module, buf)
        keep(module, buf)

    library._object_getbuffer_hook = classmethod(_object_getbuffer_hook)
    library._object_compiled_hook = classmethod(_object_compiled_hook)
    return True


def _consts_plain(consts):
    """Whether an environment's constants pickle without anything of Numba's."""
    try:
        _NoNumba(io.BytesIO(pickle.dumps(list(consts), protocol=4))).load()
        return True
    except Exception:
        return False


#: a store of other code (another install's, or code since changed) this many seconds old is
#: removed as a store is written
STALE_STORE_SECONDS = 7 * 24 * 3600


def _new_entries(data, dispatchers, cfuncs):
    """(kind, module, qualname, key, compiled) of each overload and C entry point with
    object code that `data` does not hold for its source yet."""
    for d in dispatchers:
        if d.targetoptions.get("no_cpython_wrapper"):
            continue
        module, qualname = d.py_func.__module__, d.py_func.__qualname__
        known = data["kernels"].get((module, qualname), {})
        for sig, cres in list(d.overloads.items()):
            key = tuple(type_key(t) for t in sig)
            if None in key or cres.objectmode or \
                    "_shadeline_object" not in cres.library.__dict__:
                continue
            if key not in known or known[key]["source"] != _source_stamp(module):
                yield "kernels", module, qualname, key, cres
    for c in cfuncs:
        function = getattr(c, "_pyfunc", None)
        if function is None or "_shadeline_object" not in c._library.__dict__:
            continue
        module, qualname = function.__module__, function.__qualname__
        known = data["cfuncs"].get((module, qualname))
        if known is None or known["source"] != _source_stamp(module):
            yield "cfuncs", module, qualname, None, c


def export(dispatchers, cfuncs, variants=None):
    """Store what this process's `dispatchers` (those renderer.jit made) and `cfuncs` have
    compiled or loaded, for a replaying process, and `variants` (predicted_variant's name
    -> the variant rendered with); returns how many entries it added (nothing is written
    where nothing is new)."""
    path = store_path()
    data = _read(path) or dict(format=FORMAT, objects={}, kernels={}, cfuncs={}, cpu=None,
                               math=None)
    new = list(_new_entries(data, dispatchers, cfuncs))
    known = data.setdefault("variants", {})
    learned = {k: v for k, v in (variants or {}).items() if k and v and known.get(k) != v}
    if not new:
        if learned:
            known.update(learned)
            from .cache import store
            store(path, lambda f: pickle.dump(data, f, protocol=4))
        return 0
    import ctypes

    import llvmlite.binding as ll
    from numba import _dynfunc, _helperlib
    from numba.core.environment import Environment
    from numba.core.registry import cpu_target
    from numba.core.runtime import _nrt_python as nrt_c
    from numba.core.runtime import nrt
    cpu = (ll.get_host_cpu_name(), ll.get_host_cpu_features().flatten())
    math = registered_math(_helperlib)
    if data["cpu"] != cpu or data["math"] != math or data.get("cpu_key") != cpu_key():
        data = dict(format=FORMAT, objects={}, kernels={}, cfuncs={}, cpu=cpu, math=math,
                    cpu_key=cpu_key(), variants={})
    data["variants"].update(learned)
    engine = cpu_target.target_context.codegen()._engine

    # Every object this process holds: its hash, symbols and code.
    libraries = [getattr(nrt.rtsys, "_library", None)]
    for d in dispatchers:
        libraries += [cres.library for cres in d.overloads.values()]
    libraries += [getattr(c, "_library", None) for c in cfuncs]
    objects, defines = {}, {}
    for lib in libraries:
        code = getattr(lib, "__dict__", {}).get("_shadeline_object")
        if code is None:
            continue
        h = hashlib.sha1(code).hexdigest()
        if h not in objects:
            defined, undefined = _symbols(code)
            objects[h] = (code, defined, undefined)
            for name in defined:
                defines.setdefault(name, h)
    table = symbol_table(_helperlib, _dynfunc, nrt_c, math)
    process = ctypes.CDLL(None)

    def resolvable(name):
        # Where a replaying process resolves `name` to what this one does.
        here = ll.address_of_symbol(name)
        if name in table:
            return table[name] == here
        try:
            return ctypes.cast(getattr(process, name), ctypes.c_void_p).value == here
        except AttributeError:
            return False

    def needs(code):
        # The objects `code` needs (its own first), or None where one is not here.
        order, todo = [], [hashlib.sha1(code).hexdigest()]
        while todo:
            h = todo.pop()
            if h in order:
                continue
            if h not in objects:
                return None
            order.append(h)
            for name in sorted(objects[h][2]):
                if name in defines:
                    todo.append(defines[name])
                elif not resolvable(name):
                    return None
        return order

    set_by_numba = {id(e): e for e in list(Environment._memo.values())}

    def environments(order, own):
        # Each environment of these objects that is set here (its own first), or None where
        # one holds something of Numba's.
        out = []
        names = ([own] if own else []) + sorted(
            n for h in order for n in objects[h][1] if n.startswith("_ZN08NumbaEnv") and n != own)
        for name in names:
            slot = engine.get_global_value_address(name)
            value = ctypes.c_void_p.from_address(slot).value if slot else None
            if not value:
                if name == own:
                    return None
                continue
            # (Numba sets a kernel's environment as it makes its Python wrapper: one of its
            # live environments, or none of Numba's.)
            env = set_by_numba.get(value)
            if env is None:
                if name == own:
                    return None
                continue
            if not _consts_plain(env.consts):
                return None
            out.append((name, env.globals.get("__name__"), list(env.consts)))
        return out

    def externals(order):
        # The names these objects use and none of them defines.
        defined = set().union(*(objects[h][1] for h in order))
        return sorted(set().union(*(objects[h][2] for h in order)) - defined)

    added = 0
    for kind, module, qualname, key, compiled in new:
        library = compiled.library if kind == "kernels" else compiled._library
        order = needs(library.__dict__["_shadeline_object"])
        if order is None:
            continue
        if kind == "kernels":
            envs = environments(order, compiled.fndesc.env_name)
            if envs is None:
                continue
            data["kernels"].setdefault((module, qualname), {})[key] = dict(
                symbol=compiled.fndesc.llvm_cpython_wrapper_name, objects=order, envs=envs,
                externals=externals(order), source=_source_stamp(module))
        else:
            envs = environments(order, None)
            if envs is None:
                continue
            data["cfuncs"][(module, qualname)] = dict(
                symbol=compiled._wrapper_name, objects=order, envs=envs,
                externals=externals(order), source=_source_stamp(module))
        added += 1
    if added or learned:
        # Only the objects some entry needs are kept.
        entries = [e for per in data["kernels"].values() for e in per.values()]
        entries += list(data["cfuncs"].values())
        used = {h for e in entries for h in e["objects"]}
        data["objects"] = {h: data["objects"].get(h) or objects[h][0] for h in used}
        data["elf"] = all(ElfLinker.supported(code) for code in data["objects"].values())
        from .cache import store
        store(path, lambda f: pickle.dump(data, f, protocol=4))
        _remove_stale_stores(path)
    return added


def _remove_stale_stores(kept):
    import time
    stale = time.time() - STALE_STORE_SECONDS
    for other in kept.parent.glob("*.pickle"):
        try:
            if other != kept and other.stat().st_mtime < stale:
                other.unlink()
        except OSError:
            pass
