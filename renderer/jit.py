"""The one place Numba's flags are set. Every kernel module imports its decorators from here.

- cache=True: compiled kernels are stored on disk (the CLI picks the folder before numba is
  imported: $NUMBA_CACHE_DIR, else a per-user cache folder), so a second run compiles nothing.
- fastmath off: it would turn NaN checks into no-ops and reorder the incremental sums.
- error_model="numpy": 0/0 gives NaN inside a kernel instead of raising; kernels guard it.
- nogil: kernels release the GIL, so the progress display keeps ticking.
"""
import numba

_FLAGS = dict(cache=True, fastmath=False, error_model="numpy", nogil=True)

#: a serial kernel or helper (inlined into its callers by LLVM where it pays)
kernel = numba.njit(**_FLAGS)
#: a kernel whose outer loop is `prange`
parallel_kernel = numba.njit(parallel=True, **_FLAGS)

prange = numba.prange


def set_threads(n):
    """Use `n` worker threads (at most what numba found); returns the number in use."""
    n = max(1, min(int(n), numba.config.NUMBA_NUM_THREADS))
    numba.set_num_threads(n)
    return n


def get_threads():
    return numba.get_num_threads()
