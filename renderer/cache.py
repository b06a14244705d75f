"""The per-user cache folder (kernels, kernel variants, primitive meshes).

$SHADELINE_CACHE_DIR, else $XDG_CACHE_HOME/shadeline, else ~/.cache/shadeline. Numba's own
cache goes to $NUMBA_CACHE_DIR, which the CLI sets to `cache_dir() / "numba"` unless it is
set already. Nothing here imports numba.
"""
import os
from pathlib import Path


def cache_dir() -> Path:
    if os.environ.get("SHADELINE_CACHE_DIR"):
        return Path(os.environ["SHADELINE_CACHE_DIR"])
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base) / "shadeline"


def choose_numba_cache():
    """Point Numba's cache at our folder unless the user chose one; call before numba loads."""
    os.environ.setdefault("NUMBA_CACHE_DIR", str(cache_dir() / "numba"))
