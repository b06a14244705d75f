"""Linear float RGBA -> sRGB-encoded 8- or 16-bit integers, compiled.

Each colour channel becomes rint(scale * sRGB(clamp(x, 0, 1))), the transfer function in
float64 (`output.srgb_encode`), scale 255 or 65535, rounded to nearest even; alpha stays
linear, clamped and rounded the same way; NaN gives 0. These are the integers numpy gave
(tests/test_srgb.py checks them against that code at every rounding boundary).

16-bit evaluates the formula per value (`_encoded_level`), rows shared among the workers. 8-bit looks
the levels up, 4-5x faster than a `pow` per value: the level only steps up at 255 inputs, so
`steps[k]` holds the smallest float32 (as its bit pattern) whose level is >= k, and
`starts[i]` the level of the first float32 of each run of 2^16 bit patterns, both made once
per process from `output.srgb_encode` itself. An input's level is its run's start, counted up past each step it
reaches (at most one per run). Non-negative float32 bit patterns order as the values do, so
the lookup is integer compares.
"""
import math

import numpy as np

from .jit import kernel

_ONE_BITS = 0x3F800000            # 1.0f
_INF_BITS = 0x7F800000            # +inf: above it (positive NaN) and below 0 (sign) clamp to 0
_RUN_SHIFT = 16                   # 2^16 bit patterns per run of `starts`


@kernel
def _clamped(x):
    """A float32 clamped to [0, 1] as float64; NaN -> 0 (what numpy's clip and cast gave)."""
    if not x > 0:
        return 0.0
    if x > 1:
        return 1.0
    return np.float64(x)


@kernel
def _encoded_level(v, scale):
    """rint(scale * sRGB(v)) in float64, for v in [0, 1]."""
    if v <= 0.0031308:
        e = 12.92 * v
    else:
        e = 1.055 * math.pow(v, 1 / 2.4) - 0.055
    return np.rint(e * scale)


@kernel
def _quantize8(worker, workers, bits, rgba, steps, starts, out):
    """Worker `worker`'s share of the rows of out (H, W, C) uint8 from rgba (H, W, 4) float32
    and its bit patterns `bits` (int32). One function, no prange: it compiles in a third of
    the time a parallel loop calling the helpers took (once per machine); jit.run_workers
    runs the workers at once (a fresh process's first image pays its pages' faults in it:
    shared, they cost half)."""
    h, w, c = out.shape
    per = (h + workers - 1) // workers
    for y in range(min(h, worker * per), min(h, (worker + 1) * per)):
        for x in range(w):
            for k in range(3):
                # Clamp the bit pattern to [0, 1.0f]: negative (-0 too) and NaN -> 0
                b = bits[y, x, k]
                if b < 0 or b > _INF_BITS:
                    b = 0
                elif b > _ONE_BITS:
                    b = _ONE_BITS
                # The run's first level, counted up past the steps b reaches
                level = np.int64(starts[b >> _RUN_SHIFT])
                while b >= steps[level + 1]:
                    level += 1
                out[y, x, k] = level
            if c == 4:
                a = rgba[y, x, 3]
                if not a > 0:
                    out[y, x, 3] = 0
                elif a > 1:
                    out[y, x, 3] = 255
                else:
                    out[y, x, 3] = np.uint8(np.rint(np.float64(a) * 255.0))


@kernel
def _quantize16(worker, workers, rgba, out):
    """Worker `worker`'s share of the rows of out (H, W, C) uint16 from rgba (H, W, 4)
    float32, the formula per value (jit.run_workers runs the workers at once; a serial kernel,
    so that a warm process replays it: renderer/replay.py)."""
    h, w, c = out.shape
    per = (h + workers - 1) // workers
    for y in range(min(h, worker * per), min(h, (worker + 1) * per)):
        for x in range(w):
            for k in range(3):
                out[y, x, k] = np.uint16(_encoded_level(_clamped(rgba[y, x, k]), 65535.0))
            if c == 4:
                out[y, x, 3] = np.uint16(np.rint(_clamped(rgba[y, x, 3]) * 65535.0))


_tables = None


def _levels(bit_patterns):
    """rint(255 sRGB(x)) of the float32 values with these bit patterns in [0, 1.0f], the way
    numpy wrote 8-bit images: `srgb_encode` of the float32 value as float64."""
    from .output import srgb_encode
    values = np.asarray(bit_patterns, dtype=np.int32).view(np.float32)
    return np.rint(srgb_encode(values) * 255.0)


def _eight_bit_tables():
    """(steps, starts) for `_quantize8`, made once per process (about a millisecond)."""
    global _tables
    if _tables is None:
        # The first bit pattern reaching each level 1..255: bisection over [0, 1.0f] for all
        # levels at once; steps[0] = 0 and steps[256] lies above every clamped input
        levels = np.arange(1, 256)
        lo, hi = np.zeros(255, dtype=np.int64), np.full(255, _ONE_BITS, dtype=np.int64)
        while (lo < hi).any():
            mid = (lo + hi) // 2
            reached = _levels(mid) >= levels
            lo, hi = np.where(reached, lo, mid + 1), np.where(reached, mid, hi)
        steps = np.concatenate([[0], lo, [_INF_BITS + 1]]).astype(np.int64)
        steps[1:256][_levels(_ONE_BITS) < levels] = _INF_BITS + 1
        # The level at the start of each run of 2^16 bit patterns
        starts = _levels(np.arange((_ONE_BITS >> _RUN_SHIFT) + 1) << _RUN_SHIFT).astype(np.uint8)
        _tables = steps, starts
    return _tables


def quantize(rgba, bits=8, channels=4):
    """sRGB-encoded colour and linear alpha of a float32 (H, W, 4) image as (H, W, channels)
    uint8 (bits 8) or uint16 (bits 16); channels 3 drops alpha."""
    rgba = np.ascontiguousarray(rgba, dtype=np.float32)
    if rgba.ndim != 3 or rgba.shape[2] != 4:
        raise ValueError(f"rgba must be (H, W, 4), got {rgba.shape}")
    if bits not in (8, 16) or channels not in (3, 4):
        raise ValueError(f"bits must be 8 or 16 and channels 3 or 4, got {bits} and {channels}")
    h, w, _ = rgba.shape
    out = np.empty((h, w, channels), dtype=np.uint8 if bits == 8 else np.uint16)
    from .workers import run_workers
    if bits == 8:
        run_workers(_quantize8, rgba.view(np.int32), rgba, *_eight_bit_tables(), out,
                    items=h * w)
    else:
        run_workers(_quantize16, rgba, out, items=h * w)
    return out
