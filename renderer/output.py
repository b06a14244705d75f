"""Image output through OpenImageIO: EXR/HDR linear, 8/16-bit formats sRGB-encoded, atomic writes.

`check_output_path` runs before rendering so a bad path fails fast; `write_image` writes every
file to a hidden temporary beside its final name and renames them all only once all are written.
OpenImageIO is imported inside the functions to keep start-up fast.
"""
import functools
import os
import re
import secrets

import numpy as np

from .errors import OutputError

AOV_CHANNELS = {"depth": ("Z",), "normal": ("N.X", "N.Y", "N.Z"), "fragments": ("fragments",)}

# OpenImageIO format names (not extensions) with a 16-bit integer form we offer.
SIXTEEN_BIT_FORMATS = ("png", "tiff")
# Writers OpenImageIO lists that produce no image file.
NOT_FILES = ("null", "term")
COMMON_EXTENSIONS = ("exr", "png", "tif", "hdr", "jpg")
# Formats whose alpha OpenImageIO treats as straight: unless told, its writer divides colour by A.
STRAIGHT_ALPHA_FORMATS = ("png", "targa", "webp")
# Writer settings per format, measured by bench/bench_write.py (docs/BENCHMARKS.md, "Writing
# PNG"): libpng's filter "none" (8) at the default level 6 wrote rendered 1080p frames in half
# the time of its adaptive filter, into files 20-25 % smaller.
WRITE_SETTINGS = {"png": (("png:filter", 8),)}


def srgb_encode(linear):
    """The sRGB transfer function applied to linear values in [0, 1] (no clamping here)."""
    x = np.asarray(linear, dtype=np.float64)
    return np.where(x <= 0.0031308, 12.92 * x, 1.055 * np.power(np.maximum(x, 0.0031308), 1 / 2.4) - 0.055)


def _writable_extensions():
    """One extension per format OpenImageIO can write, common ones first."""
    import OpenImageIO as oiio

    writers = set(oiio.get_string_attribute("output_format_list").split(",")) - set(NOT_FILES)
    firsts = []
    for entry in oiio.get_string_attribute("extension_list").split(";"):
        name, _, exts = entry.partition(":")
        if name in writers and exts:
            firsts.append(exts.split(",")[0])
    rest = sorted(e for e in firsts if e not in COMMON_EXTENSIONS)
    return [e for e in COMMON_EXTENSIONS if e in firsts] + rest


def _format_name(path):
    """The OpenImageIO writer name for path's extension, or OutputError when there is none."""
    ext = os.path.splitext(path)[1]
    if not ext or ext == ".":
        raise OutputError(path, "no file extension to choose the format from "
                                f"(OpenImageIO writes: {', '.join(_writable_extensions())})")
    name = _writer_of_extension(ext)
    if name is None:
        raise OutputError(path, f"unknown output format '{ext}' "
                                f"(OpenImageIO writes: {', '.join(_writable_extensions())})")
    return name


@functools.lru_cache(maxsize=64)
def _writer_of_extension(ext):
    """OpenImageIO's writer for files ending in `ext` (None when none writes files): asked
    once per extension, not once per image of a sequence."""
    import OpenImageIO as oiio

    out = oiio.ImageOutput.create("image" + ext)
    oiio.geterror()  # clear the "could not find a format writer" message
    if out is None or out.format_name() in NOT_FILES:
        return None
    return out.format_name()


def check_output_path(path, bits=8, half=False):
    """Raise OutputError unless path can take an image of this depth; run before rendering."""
    path = os.fspath(path)
    # Check the depth, the format and the depth the format can hold.
    if bits not in (8, 16):
        raise OutputError(path, f"--bits must be 8 or 16, not {bits}")
    # A depth option the format has no use for is refused, never ignored.
    fmt = _format_name(path)
    ext = os.path.splitext(path)[1]
    if bits == 16 and fmt not in SIXTEEN_BIT_FORMATS:
        hint = " (--half gives 16-bit half floats in an EXR)" if fmt == "openexr" else ""
        raise OutputError(path, f"format '{ext}' has no 16-bit integer form: --bits 16 is for "
                                f"png and tif{hint}")
    if half and fmt != "openexr":
        raise OutputError(path, f"format '{ext}' has no half floats: --half is for exr")
    # Check the place: not a directory, in an existing, writable folder.
    if os.path.isdir(path):
        raise OutputError(path, "is a directory")
    folder = os.path.dirname(path) or "."
    if not os.path.isdir(folder):
        raise OutputError(path, f"folder does not exist: {folder}")
    if not os.access(folder, os.W_OK | os.X_OK):
        raise OutputError(path, f"folder is not writable: {folder}")


def _temp_name(path):
    """A hidden name beside path that keeps its extension last, so OpenImageIO picks the format."""
    folder, name = os.path.split(path)
    ext = os.path.splitext(name)[1]
    return os.path.join(folder, f".{name}.tmp-{secrets.token_hex(6)}{ext}")


def temporaries_of(path):
    """The temporary files a write of `path` left beside it (`_temp_name`'s names), when a
    process was killed between writing them and renaming them into place."""
    folder, name = os.path.split(os.fspath(path))
    ext = os.path.splitext(name)[1]
    pattern = re.compile(rf"\.{re.escape(name)}\.tmp-[0-9a-f]{{12}}{re.escape(ext)}")
    try:
        entries = os.listdir(folder or ".")
    except OSError:
        return []
    return sorted(os.path.join(folder, e) for e in entries if pattern.fullmatch(e))


def files_for(path, aovs=()):
    """Every file `write_image(path, ..., aovs=...)` writes: the image, and beside any format
    but EXR one EXR per AOV (out.png -> out.depth.exr), in AOV_CHANNELS' order."""
    path = os.fspath(path)
    if not aovs or _format_name(path) == "openexr":
        return [path]
    stem = os.path.splitext(path)[0]
    return [path] + [f"{stem}.{name}.exr" for name in AOV_CHANNELS if name in aovs]


def _write_one(final, temp, pixels, channels, formats, metadata, attributes=()):
    """Write pixels (H, W, C) to temp with the given channel names and per-channel formats."""
    import OpenImageIO as oiio

    h, w, c = pixels.shape
    out = oiio.ImageOutput.create(temp)
    if out is None:
        raise OutputError(final, oiio.geterror() or "no writer for this format")
    # Describe the image: channels, their formats, alpha, metadata.
    spec = oiio.ImageSpec(w, h, c, formats[0])
    spec.channelnames = tuple(channels)
    if len(set(formats)) > 1:
        spec.channelformats = tuple(oiio.TypeDesc(f) for f in formats)
    spec.alpha_channel = channels.index("A") if "A" in channels else -1
    spec.z_channel = channels.index("Z") if "Z" in channels else -1
    for key, value in attributes:
        spec.attribute(key, value)
    exr = out.format_name() == "openexr"
    for key, value in (metadata or {}).items():
        # Only EXR keeps typed values; elsewhere strings are what survive (PNG text chunks).
        spec.attribute(key, value if exr or isinstance(value, str) else str(value))
    # Write and close, turning any OpenImageIO failure into an OutputError about `final`.
    if not out.open(temp, spec):
        raise OutputError(final, _about(final, temp, out.geterror() or oiio.geterror()))
    ok = out.write_image(np.ascontiguousarray(pixels))
    message = out.geterror()
    ok = out.close() and ok
    if not ok:
        raise OutputError(final, _about(final, temp, message or out.geterror()
                                        or oiio.geterror() or "write failed"))


def _about(final, temp, message):
    """A writer's message with the temporary file's name replaced by the target's."""
    return (message or "cannot be written").replace(temp, final)


def _check_array(name, array, hw, channels):
    """Return array as float32 (H, W, C) or raise ValueError for a wrong shape or a NaN/inf."""
    a = np.asarray(array, dtype=np.float32)
    if a.ndim == 2 and channels == 1:
        a = a[..., None]
    if a.ndim != 3 or a.shape[2] != channels or (hw is not None and a.shape[:2] != hw):
        raise ValueError(f"{name} must be (H, W, {channels}) matching the image, got {a.shape}")
    if not np.isfinite(a).all():
        raise ValueError(f"{name} holds NaN or infinite values")
    return a


def write_image(path, rgba, *, bits=8, half=False, aovs=None, metadata=None):
    """Write rgba (H, W, 4 linear float) and any AOVs atomically; return the files written."""
    import OpenImageIO as oiio

    path = os.fspath(path)
    check_output_path(path, bits, half)
    fmt = _format_name(path)
    # Validate the inputs: a bad array is a bug upstream, so ValueError, not OutputError.
    rgba = _check_array("rgba", rgba, None, 4)
    hw = rgba.shape[:2]
    aovs = dict(aovs or {})
    for name in aovs:
        if name not in AOV_CHANNELS:
            raise ValueError(f"unknown AOV {name!r}; expected one of {sorted(AOV_CHANNELS)}")
        aovs[name] = _check_array(f"AOV {name!r}", aovs[name], hw, len(AOV_CHANNELS[name]))

    # Plan the files: (final path, pixels, channel names, per-channel formats, extra attributes).
    plan = []
    aov_planes = [(AOV_CHANNELS[n], aovs[n]) for n in AOV_CHANNELS if n in aovs]
    if fmt == "openexr":
        colour = oiio.HALF if half else oiio.FLOAT
        names = ["R", "G", "B", "A"] + [c for chans, _ in aov_planes for c in chans]
        pixels = np.concatenate([rgba] + [p for _, p in aov_planes], axis=2)
        formats = [colour] * 4 + [oiio.FLOAT] * (len(names) - 4)
        plan.append((path, pixels, names, formats, [("compression", "zip")]))
    else:
        if fmt == "hdr":
            plan.append((path, rgba[..., :3], ["R", "G", "B"], [oiio.FLOAT] * 3, []))
        else:
            # Encode colour to sRGB, keep alpha linear, quantize with rounding to nearest
            # (compiled: renderer/srgb.py; the same integers as srgb_encode in numpy).
            from .srgb import quantize
            kind = oiio.UINT16 if bits == 16 else oiio.UINT8
            has_alpha = bool(oiio.ImageOutput.create(path).supports("alpha"))
            names = ["R", "G", "B", "A"] if has_alpha else ["R", "G", "B"]
            # Store the values as they are; stop OpenImageIO dividing colour by alpha.
            keep = [("oiio:UnassociatedAlpha", 1)] if has_alpha and fmt in STRAIGHT_ALPHA_FORMATS else []
            plan.append((path, quantize(rgba, bits, len(names)), names, [kind] * len(names),
                         keep + list(WRITE_SETTINGS.get(fmt, ()))))
        # Each AOV goes beside the image as its own float EXR: out.png -> out.depth.exr.
        stem = os.path.splitext(path)[0]
        for name in (n for n in AOV_CHANNELS if n in aovs):
            chans = list(AOV_CHANNELS[name])
            plan.append((f"{stem}.{name}.exr", aovs[name], chans, [oiio.FLOAT] * len(chans),
                         [("compression", "zip")]))

    # Refuse a final name a folder holds (an AOV's too) before writing: renaming onto it
    # would fail only after the files renamed before it had replaced theirs.
    for final, *_ in plan:
        if os.path.isdir(final):
            raise OutputError(final, "is a directory")

    # Write every file to its temporary; on any failure remove them all and leave finals alone.
    temps = []
    try:
        for final, pixels, names, formats, attributes in plan:
            temp = _temp_name(final)
            temps.append(temp)
            _write_one(final, temp, pixels, names, formats, metadata, attributes)
        # Only now rename, each temporary over its final name.
        for (final, *_), temp in zip(plan, temps):
            os.replace(temp, final)
    except BaseException as exc:
        for temp in temps:
            try:
                os.remove(temp)
            except OSError:          # never created (or already gone): nothing to remove
                pass
        if isinstance(exc, OSError):
            final = next((f for (f, *_), t in zip(plan, temps) if exc.filename in (t, f)), path)
            raise OutputError(final, exc.strerror or str(exc).replace(exc.filename or "", final)) from exc
        raise
    return [final for final, *_ in plan]
