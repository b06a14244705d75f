"""Reading images back in the tests: the one place that opens a written file with OpenImageIO."""
import numpy as np
import OpenImageIO as oiio


def read_image(path, format="float", raw=False):
    """The pixels (H, W, C) and the spec of the image at `path`. format: "float", "uint8", ...,
    or "native" (the file's own type); raw: colour as stored, not multiplied by alpha
    (OpenImageIO's PNG/TGA reader otherwise premultiplies on read)."""
    config = oiio.ImageSpec()
    if raw:
        config.attribute("oiio:UnassociatedAlpha", 1)
    inp = oiio.ImageInput.open(str(path), config)
    assert inp is not None, oiio.geterror()
    try:
        spec = inp.spec()
        pixels = np.asarray(inp.read_image(spec.format if format == "native" else format))
    finally:
        inp.close()
    return pixels, spec


def read_spec(path):
    """The spec (size, channels, format, header attributes) of the image at `path`."""
    inp = oiio.ImageInput.open(str(path))
    assert inp is not None, oiio.geterror()
    try:
        return inp.spec()
    finally:
        inp.close()


def pixel_bytes(path):
    """The pixels of the image at `path` in the file's own type, as bytes (to compare files)."""
    buf = oiio.ImageBuf(str(path))
    assert not buf.has_error, buf.geterror()
    return buf.get_pixels(buf.spec().format).tobytes()
