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


#: OpenImageIO writers that take an image in parts, rows in order, without holding it:
#: writing an 8192 x 8192 image in parts of 256 rows grew each of these writers' memory by
#: at most ~80 MB (a 256-1024 MB image). dpx and gif allocate the whole image when opened,
#: jpeg2000, jpegxl and webp keep it until closed, iff takes tiles only; none of those is here.
STREAMING_FORMATS = ("openexr", "tiff", "png", "jpeg", "hdr", "bmp", "fits", "pnm", "rla",
                     "sgi", "targa")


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


def check_streamable(path, why=""):
    """Raise OutputError unless path's format can be written in parts (STREAMING_FORMATS);
    `why` says why the image must be (run before rendering)."""
    path = os.fspath(path)
    fmt = _format_name(path)
    if fmt not in STREAMING_FORMATS:
        ext = os.path.splitext(path)[1]
        names = ", ".join("." + e for e in _writable_extensions()
                          if _writer_of_extension("." + e) in STREAMING_FORMATS)
        raise OutputError(path, f"format '{ext}' cannot be written in parts, as this image "
                                f"must be{' (' + why + ')' if why else ''}; formats that can: "
                                f"{names}")


def _spec(pixels_shape, channels, formats, metadata, attributes, exr, window):
    """The ImageSpec of a file of (h, w, c) pixels: channels, their formats, alpha, depth,
    writer settings, metadata; an EXR's data window at `window`'s (x, y) inside a display
    window of its full width and height."""
    import OpenImageIO as oiio

    h, w, c = pixels_shape
    spec = oiio.ImageSpec(w, h, c, formats[0])
    spec.channelnames = tuple(channels)
    if len(set(formats)) > 1:
        spec.channelformats = tuple(oiio.TypeDesc(f) for f in formats)
    spec.alpha_channel = channels.index("A") if "A" in channels else -1
    spec.z_channel = channels.index("Z") if "Z" in channels else -1
    if exr and window is not None:
        x, y, full_width, full_height = window
        spec.x, spec.y = x, y
        spec.full_x, spec.full_y = 0, 0
        spec.full_width, spec.full_height = full_width, full_height
    for key, value in attributes:
        spec.attribute(key, value)
    for key, value in (metadata or {}).items():
        # Only EXR keeps typed values; elsewhere strings are what survive (PNG text chunks).
        spec.attribute(key, value if exr or isinstance(value, str) else str(value))
    return spec


class _File:
    """One file being written to its temporary: opened with its spec, its rows written in
    order (write_scanlines), closed."""

    def __init__(self, final, temp, shape, channels, formats, metadata, attributes=(),
                 window=None):
        import OpenImageIO as oiio

        self.final, self.temp = final, temp
        self.out = oiio.ImageOutput.create(temp)
        if self.out is None:
            raise OutputError(final, oiio.geterror() or "no writer for this format")
        exr = self.out.format_name() == "openexr"
        spec = _spec(shape, channels, formats, metadata, attributes, exr, window)
        self.y = spec.y                  # the next row (OpenImageIO counts from the data window)
        self.end = spec.y + spec.height
        if not self.out.open(temp, spec):
            self.out = None
            raise OutputError(final, _about(final, temp, oiio.geterror()))

    def write(self, pixels):
        """The next rows (h, w, c) of the file."""
        import OpenImageIO as oiio

        pixels = np.ascontiguousarray(pixels)
        if not self.out.write_scanlines(self.y, self.y + len(pixels), 0, pixels):
            raise OutputError(self.final, _about(self.final, self.temp, self.out.geterror()
                                                 or oiio.geterror() or "write failed"))
        self.y += len(pixels)

    def close(self):
        import OpenImageIO as oiio

        out, self.out = self.out, None
        if out is not None and not out.close():
            raise OutputError(self.final, _about(self.final, self.temp, out.geterror()
                                                 or oiio.geterror() or "write failed"))


def _write_one(final, temp, pixels, channels, formats, metadata, attributes=(), window=None):
    """Write pixels (H, W, C) to temp with the given channel names and per-channel formats."""
    f = _File(final, temp, pixels.shape, channels, formats, metadata, attributes, window)
    try:
        f.write(pixels)
    finally:
        f.close()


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
    # (All finite iff the least and the greatest are: a NaN anywhere makes both NaN. Two
    # reductions instead of a mask of the whole image: 30 ms of a fresh 1080p process.)
    if a.size and not (np.isfinite(a.min()) and np.isfinite(a.max())):
        raise ValueError(f"{name} holds NaN or infinite values")
    return a


def _plan(path, fmt, aov_names, bits, half):
    """The files an image goes to: (final path, channel names, per-channel formats, extra
    attributes, pixels(rgba, aovs) -> that file's pixels of those rows)."""
    import OpenImageIO as oiio

    plan = []
    names_in_order = [n for n in AOV_CHANNELS if n in aov_names]
    if fmt == "openexr":
        colour = oiio.HALF if half else oiio.FLOAT
        names = ["R", "G", "B", "A"] + [c for n in names_in_order for c in AOV_CHANNELS[n]]
        formats = [colour] * 4 + [oiio.FLOAT] * (len(names) - 4)

        def pixels(rgba, aovs):
            if not names_in_order:
                return rgba
            return np.concatenate([rgba] + [aovs[n] for n in names_in_order], axis=2)
        plan.append((path, names, formats, [("compression", "zip")], pixels))
        return plan
    if fmt == "hdr":
        plan.append((path, ["R", "G", "B"], [oiio.FLOAT] * 3, [],
                     lambda rgba, aovs: rgba[..., :3]))
    else:
        # Encode colour to sRGB, keep alpha linear, quantize with rounding to nearest
        # (compiled: renderer/srgb.py; the same integers as srgb_encode in numpy).
        from . import srgb
        kind = oiio.UINT16 if bits == 16 else oiio.UINT8
        has_alpha = bool(oiio.ImageOutput.create(path).supports("alpha"))
        names = ["R", "G", "B", "A"] if has_alpha else ["R", "G", "B"]
        # Store the values as they are; stop OpenImageIO dividing colour by alpha.
        keep = [("oiio:UnassociatedAlpha", 1)] if has_alpha and fmt in STRAIGHT_ALPHA_FORMATS else []
        plan.append((path, names, [kind] * len(names), keep + list(WRITE_SETTINGS.get(fmt, ())),
                     lambda rgba, aovs: srgb.quantize(rgba, bits, len(names))))
    # Each AOV goes beside the image as its own float EXR: out.png -> out.depth.exr.
    stem = os.path.splitext(path)[0]
    for name in names_in_order:
        chans = list(AOV_CHANNELS[name])
        plan.append((f"{stem}.{name}.exr", chans, [oiio.FLOAT] * len(chans),
                     [("compression", "zip")], lambda rgba, aovs, name=name: aovs[name]))
    return plan


def _refuse_folders(plan):
    """Refuse a final name a folder holds (an AOV's too) before writing: renaming onto it
    would fail only after the files renamed before it had replaced theirs."""
    for final, *_ in plan:
        if os.path.isdir(final):
            raise OutputError(final, "is a directory")


def _os_error(exc, plan, temps, path):
    """An OSError about a temporary or a final name as an OutputError about the final one."""
    final = next((f for (f, *_), t in zip(plan, temps) if exc.filename in (t, f)), path)
    return OutputError(final, exc.strerror or str(exc).replace(exc.filename or "", final))


def _remove(temps):
    for temp in temps:
        try:
            os.remove(temp)
        except OSError:          # never created (or already gone): nothing to remove
            pass


def _window(window, hw):
    """(x, y, full width, full height) of a part of an image, checked against its size."""
    if window is None:
        return None
    x, y, full_width, full_height = (int(v) for v in window)
    h, w = hw
    if not (0 <= x and x + w <= full_width and 0 <= y and y + h <= full_height):
        raise ValueError(f"a {w}x{h} part at ({x}, {y}) is not inside {full_width}x{full_height}")
    return x, y, full_width, full_height


def write_image(path, rgba, *, bits=8, half=False, aovs=None, metadata=None, window=None):
    """Write rgba (H, W, 4 linear float) and any AOVs atomically; return the files written.
    `window=(x, y, full_width, full_height)`: the pixels are that part of a larger image,
    which an EXR keeps as its data window inside its display window (other formats hold the
    part alone)."""
    path = os.fspath(path)
    check_output_path(path, bits, half)
    fmt = _format_name(path)
    # Validate the inputs: a bad array is a bug upstream, so ValueError, not OutputError.
    rgba = _check_array("rgba", rgba, None, 4)
    hw = rgba.shape[:2]
    window = _window(window, hw)
    aovs = dict(aovs or {})
    for name in aovs:
        if name not in AOV_CHANNELS:
            raise ValueError(f"unknown AOV {name!r}; expected one of {sorted(AOV_CHANNELS)}")
        aovs[name] = _check_array(f"AOV {name!r}", aovs[name], hw, len(AOV_CHANNELS[name]))
    plan = _plan(path, fmt, set(aovs), bits, half)
    _refuse_folders(plan)

    # Write every file to its temporary; on any failure remove them all and leave finals alone.
    temps = []
    try:
        for final, names, formats, attributes, pixels in plan:
            temp = _temp_name(final)
            temps.append(temp)
            _write_one(final, temp, pixels(rgba, aovs), names, formats, metadata, attributes,
                       window)
        # Only now rename, each temporary over its final name.
        for (final, *_), temp in zip(plan, temps):
            os.replace(temp, final)
    except BaseException as exc:
        _remove(temps)
        if isinstance(exc, OSError):
            raise _os_error(exc, plan, temps, path) from exc
        raise
    return [final for final, *_ in plan]


class ImageStream:
    """An image written in parts: `write(rgba, aovs)` takes its next rows, in order, into
    every file it goes to (the AOVs in an EXR's own channels, else in files beside it, as
    `write_image`), each a temporary beside its final name; `finish()` renames them all
    into place once every row is written, and `abort()` (or leaving a `with` block by an
    exception) removes them. The files are those `write_image` writes of the whole image.

    `size=(width, height)` is the image's (the part's, with `window`); the metadata goes in
    each header, written when the stream opens."""

    def __init__(self, path, size, *, bits=8, half=False, aovs=(), metadata=None,
                 window=None):
        path = os.fspath(path)
        check_output_path(path, bits, half)
        fmt = _format_name(path)
        width, height = (int(v) for v in size)
        unknown = set(aovs) - set(AOV_CHANNELS)
        if unknown:
            raise ValueError(f"unknown AOV {sorted(unknown)}; expected one of "
                             f"{sorted(AOV_CHANNELS)}")
        self.path, self.width, self.height = path, width, height
        self.window = _window(window, (height, width))
        self.aovs = tuple(n for n in AOV_CHANNELS if n in aovs)
        self.plan = _plan(path, fmt, set(self.aovs), bits, half)
        _refuse_folders(self.plan)
        self.rows = 0
        self.files, self.temps = [], []
        try:
            for final, names, formats, attributes, _ in self.plan:
                temp = _temp_name(final)
                self.temps.append(temp)
                self.files.append(_File(final, temp, (height, width, len(names)), names,
                                        formats, metadata, attributes, self.window))
        except BaseException as exc:
            self.abort()
            if isinstance(exc, OSError):
                raise _os_error(exc, self.plan, self.temps, path) from exc
            raise

    def write(self, rgba, aovs=None):
        """The image's next rows: rgba (h, W, 4) and each AOV (h, W, C)."""
        try:
            rgba = _check_array("rgba", rgba, None, 4)
            hw = rgba.shape[:2]
            if hw[1] != self.width or self.rows + hw[0] > self.height:
                raise ValueError(f"rows {self.rows}..{self.rows + hw[0]} of width {hw[1]} "
                                 f"are not rows of a {self.width}x{self.height} image")
            aovs = {n: _check_array(f"AOV {n!r}", (aovs or {})[n], hw, len(AOV_CHANNELS[n]))
                    for n in self.aovs}
            for f, (*_, pixels) in zip(self.files, self.plan):
                f.write(pixels(rgba, aovs))
            self.rows += hw[0]
        except BaseException as exc:
            self.abort()
            if isinstance(exc, OSError):
                raise _os_error(exc, self.plan, self.temps, self.path) from exc
            raise

    def finish(self):
        """Close every file and rename each over its final name; return the files written."""
        try:
            if self.rows != self.height:
                raise ValueError(f"{self.rows} of the image's {self.height} rows written")
            for f in self.files:
                f.close()
            for (final, *_), temp in zip(self.plan, self.temps):
                os.replace(temp, final)
        except BaseException as exc:
            self.abort()
            if isinstance(exc, OSError):
                raise _os_error(exc, self.plan, self.temps, self.path) from exc
            raise
        self.temps = []
        return [final for final, *_ in self.plan]

    def abort(self):
        """Stop: close the files and remove every temporary; the final names are untouched."""
        for f in self.files:
            try:
                f.close()
            except OutputError:
                pass
        self.files = []
        _remove(self.temps)
        self.temps = []

    def __enter__(self):
        return self

    def __exit__(self, kind, exc, tb):
        if kind is not None:
            self.abort()
        return False
