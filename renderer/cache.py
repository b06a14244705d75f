"""The per-user cache folder (kernels, kernel variants, primitive and render meshes), and how a
process that loads from it starts.

$SHADELINE_CACHE_DIR, else $XDG_CACHE_HOME/shadeline, else ~/.cache/shadeline. Numba's own
cache goes to $NUMBA_CACHE_DIR, which the CLI sets to `cache_dir() / "numba"` unless it is
set already. Nothing here imports numba.
"""
import contextlib
import os
import pickle
import tempfile
from pathlib import Path


def cache_dir() -> Path:
    if os.environ.get("SHADELINE_CACHE_DIR"):
        return Path(os.environ["SHADELINE_CACHE_DIR"])
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base) / "shadeline"


def choose_numba_cache():
    """Point Numba's cache at our folder unless the user chose one; call before numba loads."""
    os.environ.setdefault("NUMBA_CACHE_DIR", str(cache_dir() / "numba"))


#: a temporary of `store` this many seconds old was left by a process killed as it wrote
STALE_TEMPORARY_SECONDS = 3600


def store(path, write):
    """Make the file `path` (a Path) by `write(file)` into a temporary beside it, then a
    rename: a reader sees the whole file or none. Gives up quietly where the folder cannot
    be written (a cache is an optimisation, never a requirement); returns whether it
    stored. Once stored, the temporaries of the same file that earlier processes killed
    while writing left behind go (those older than STALE_TEMPORARY_SECONDS: not one another
    process is writing now)."""
    temp = None
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, temp = tempfile.mkstemp(dir=path.parent, prefix=path.name + ".", suffix=".tmp")
        with os.fdopen(fd, "wb") as file:
            write(file)
        os.replace(temp, path)
        temp = None
        _remove_stale_temporaries(path)
        return True
    except OSError:
        return False
    finally:
        if temp is not None:
            with contextlib.suppress(OSError):
                os.unlink(temp)


def _remove_stale_temporaries(path):
    import glob
    import time
    stale = time.time() - STALE_TEMPORARY_SECONDS
    for other in path.parent.glob(glob.escape(path.name) + ".*.tmp"):
        with contextlib.suppress(OSError):
            if other.stat().st_mtime < stale:
                other.unlink()


# --------------------------------------------------------------------------------------------
# A process that loads everything from the cache

#: the environment variable that turns a warm process's short ways to start off
#: (SHADELINE_QUICK_START=0)
QUICK_START_SWITCH = "SHADELINE_QUICK_START"


def quick_start():
    """Whether a process takes the short ways to start (the default): the collector paused
    here, Numba's loads and lookups in renderer/jit.py (QUICK_LOADS, QUICK_START and what
    numba loads without), render meshes from the disk cache. SHADELINE_QUICK_START=0
    turns them all off: Numba loads as it does by itself, the collector runs throughout,
    every render mesh is made (`make bench` times a process both ways; a way out should
    one of them ever misbehave with a Numba it was not written against)."""
    return os.environ.get(QUICK_START_SWITCH, "1") != "0"


_collection_paused = False


def pause_collection():
    """Turn Python's garbage collector off until `resume_collection` (the CLI calls this as
    it starts). Importing numba and loading cached kernels makes about a million objects and
    next to no garbage, and the collections they trigger walk all of them: some 10 % of a warm
    render process. Nothing changes where the collector was off already."""
    import gc
    global _collection_paused
    if gc.isenabled() and quick_start():
        gc.disable()
        _collection_paused = True


def resume_collection():
    """Turn the collector back on if `pause_collection` turned it off: called once a frame is
    rendered, as a compile starts (compiling makes garbage in cycles) and as the command
    ends. What was made meanwhile is frozen first (`gc.freeze`): all of it is young, and
    the next collection would walk it all (some 30 ms); frozen, no collection does. A
    process that ends through the interpreter's teardown unfreezes it there (`gc.unfreeze`),
    so the teardown collects it as ever."""
    import gc
    global _collection_paused
    if _collection_paused:
        _collection_paused = False
        gc.freeze()
        gc.enable()


# --------------------------------------------------------------------------------------------
# Numba's on-disk cache of our kernels

# A corrupt on-disk cache entry (a truncated or emptied file) makes Numba raise while loading
# it, and so does a stale one that names a class a newer shadeline no longer has (its index is
# unpickled before its time stamp is compared); the remedy is to drop the unreadable files and
# compile those kernels again.
CORRUPT_CACHE_ERRORS = (EOFError, pickle.UnpicklingError, AttributeError, ImportError)


def cache_folders():
    """Where Numba keeps our compiled kernels: $NUMBA_CACHE_DIR, or __pycache__ beside the
    sources (the renderer's and the generated variants')."""
    if os.environ.get("NUMBA_CACHE_DIR"):
        return [Path(os.environ["NUMBA_CACHE_DIR"])]
    return [Path(__file__).resolve().parent / "__pycache__",
            cache_dir() / "variants" / "__pycache__"]


def purge_corrupt_cache():
    """Delete every cache file that does not unpickle; returns how many were deleted."""
    removed = 0
    for folder in cache_folders():
        for path in folder.rglob("*.nb[ic]") if folder.is_dir() else ():
            try:
                with open(path, "rb") as f:
                    if path.suffix == ".nbi":
                        pickle.load(f)
                    pickle.loads(f.read())
            except Exception:
                try:
                    path.unlink()
                    removed += 1
                except OSError:
                    pass
    return removed


def retry_on_corrupt_cache(call):
    """Run `call()`; if a corrupt cache entry stops it, purge the bad files and run it again."""
    try:
        return call()
    except CORRUPT_CACHE_ERRORS:
        if not purge_corrupt_cache():
            raise
        return call()
