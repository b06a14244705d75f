"""renderer.jit's names in a process that replays (renderer/replay.py): no Numba.

A kernel is the plain function wrapped: called from Python, it looks its arguments' types up
in the store and calls the machine code stored for them; a C entry point's `address` is the
stored one's. Anything else (argument types never stored, a dispatcher's attributes, a
compile) is a replay.Miss. Inside kernels (never run here) the names only have to exist.
"""
import contextlib
import os

from . import replay
from .cache import cache_folders, purge_corrupt_cache, retry_on_corrupt_cache  # noqa: F401
from .cache import CORRUPT_CACHE_ERRORS  # noqa: F401
from .workers import MIN_ITEMS_PER_WORKER, run_workers, stop_workers  # noqa: F401

REPLAYING = True
PLAIN_PYTHON = False


class _Kernel:
    """A kernel, called through the store."""

    def __init__(self, function):
        self._function = function
        self._module, self._qualname = function.__module__, function.__qualname__
        self._calls = {}
        self.__doc__, self.__name__ = function.__doc__, function.__name__

    def __call__(self, *args, **kwargs):
        if kwargs:
            raise replay.Miss(f"{self._qualname}: keyword arguments")
        key = tuple(replay.value_key(a) for a in args)
        call = self._calls.get(key)
        if call is None:
            call = replay.runtime().function(self._module, self._qualname, key)
            self._calls[key] = call
        return call(*args)

    def __getattr__(self, name):
        if name.startswith("__"):
            raise AttributeError(name)
        raise replay.Miss(f"{self._qualname}.{name}")


class _Entry:
    """A C entry point (a shading variant's), its address from the store."""

    def __init__(self, function):
        self._module, self._qualname = function.__module__, function.__qualname__
        self.__name__ = function.__name__
        self._address = None

    @property
    def address(self):
        if self._address is None:
            self._address = replay.runtime().cfunc_address(self._module, self._qualname)
        return self._address

    def __getattr__(self, name):
        if name.startswith("__"):
            raise AttributeError(name)
        raise replay.Miss(f"{self._qualname}.{name}")


kernel = inner_kernel = inline_kernel = linked_inline_kernel = inner_linked_kernel = _Kernel
called_kernel = parallel_kernel = _Kernel
shading_entry = _Entry


class _Unavailable:
    """A name of Numba's (a type, an intrinsic) that only compiled code uses."""

    def __init__(self, name):
        self._name = name

    def __call__(self, *args, **kwargs):
        raise replay.Miss(self._name)

    def __getattr__(self, name):
        if name.startswith("__"):
            raise AttributeError(name)
        raise replay.Miss(f"{self._name}.{name}")


shading_entry_type = _Unavailable("shading_entry_type")
carray = _Unavailable("carray")
entry_at = _Unavailable("entry_at")
float64_bits = _Unavailable("float64_bits")
bits_float64 = _Unavailable("bits_float64")
thread_id = _Unavailable("thread_id")
share = _Unavailable("share")
prange = range


def borrowed(array):
    return array


@contextlib.contextmanager
def watching_compiles(on_start, on_end):
    """Nothing compiles in a replaying process."""
    yield


def _default_threads():
    # Numba's default: NUMBA_NUM_THREADS, else the CPUs this process may run on
    value = os.environ.get("NUMBA_NUM_THREADS")
    if value:
        return max(1, int(value))
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:
        return max(1, os.cpu_count() or 1)


_MAX_THREADS = _default_threads()
_threads = _MAX_THREADS


def set_threads(n):
    """Use `n` worker threads (at most Numba's default); returns the number in use."""
    global _threads
    _threads = max(1, min(int(n), _MAX_THREADS))
    return _threads


def get_threads():
    return _threads
