"""The environment (SCENE_FORMAT.md, "Environment and reflection"): radiance by direction.

`[environment]` is one of
- `color`: E(d) = intensity · color, the same in every direction;
- `top` and `bottom`: a sky gradient by the direction's Y, E(d) = intensity · (bottom +
  t · (top − bottom)) with t = (d_y + 1) / 2 for the unit direction d (so straight up is
  top, straight down bottom, the horizon their mean);
- `image`: an equirectangular (latitude–longitude) image OpenImageIO reads, +Y up: the column
  u = atan2(d_x, −d_z) / 2π (0 at −Z, turning towards +X: +X is u = 1/4), the row
  v = acos(d_y) / π (0 at +Y, the image's top row); texel (i, j) has its centre at
  ((i + 0.5) / W, (j + 0.5) / H); looked up bilinearly, wrapping in u and clamped in v;
  E(d) = intensity · that.
A float image (EXR, HDR, float TIFF) is linear; an integer one (PNG, JPEG, 8/16-bit TIFF) is
sRGB-encoded and decoded to linear. One channel is grey; a fourth (alpha) is ignored. A texel
that is NaN or infinite refuses the file (exit 2, naming the key, the file and the texel);
a negative one is read as 0 (light is not negative).

The packed environment is one row of the map table (pack.S_COLUMNS float64: `pack_row`)
and, for an image, its texels (float32 R, G, B per texel, row-major from the top row) in
the kernels' texel array; lookup.py reads them (the image's background in resolve.py,
reflections in shade.py). Nothing here imports Numba: `shadeline validate` reads the image.
"""
import functools
import os

import numpy as np

# Columns of an environment's row of the map table.
E_KIND = 0             # ENV_COLOR, ENV_GRADIENT, ENV_IMAGE
E_OFFSET = 1           # an image's first texel in the texel array
E_WIDTH = 2            # an image's size
E_HEIGHT = 3
E_COLOR = 4            # 3 columns: intensity x color (or x bottom)
E_TOP = 7              # 3 columns: intensity x top
E_INTENSITY = 10       # an image's intensity
ENV_COLOR, ENV_GRADIENT, ENV_IMAGE = 0, 1, 2
KIND_CODE = {"color": ENV_COLOR, "gradient": ENV_GRADIENT, "image": ENV_IMAGE}


class EnvironmentImageError(Exception):
    """An environment image that cannot be used (the message names the file)."""


def _srgb_decode(x):
    return np.where(x <= 0.04045, x / 12.92, ((np.maximum(x, 0.04045) + 0.055) / 1.055) ** 2.4)


@functools.lru_cache(maxsize=4)
def _load(path, stamp):
    import OpenImageIO as oiio
    inp = oiio.ImageInput.open(path)
    if inp is None:
        raise EnvironmentImageError(f"cannot read the image ({oiio.geterror() or 'unknown format'})")
    try:
        spec = inp.spec()
        pixels = inp.read_image(format="float")
        if pixels is None:
            raise EnvironmentImageError(f"cannot read the image ({inp.geterror()})")
        is_float = spec.format.basetype in (oiio.FLOAT, oiio.HALF, oiio.DOUBLE)
    finally:
        inp.close()
    pixels = np.asarray(pixels, dtype=np.float64).reshape(spec.height, spec.width, -1)
    rgb = pixels[..., :3] if pixels.shape[2] >= 3 else np.repeat(pixels[..., :1], 3, axis=2)
    bad = ~np.isfinite(rgb)
    if bad.any():
        j, i, _ = np.argwhere(bad)[0]
        raise EnvironmentImageError(f"texel ({i}, {j}) is {rgb[j, i][bad[j, i]][0]!r}: every "
                                    "texel must be finite")
    if not is_float:
        rgb = _srgb_decode(rgb)
    rgb = np.maximum(rgb, 0.0)
    out = np.ascontiguousarray(rgb.astype(np.float32))
    out.setflags(write=False)
    return out


def load_image(path):
    """The environment image at `path` as linear float32 (H, W, 3), read once per version of
    the file; EnvironmentImageError when it cannot be read or holds a texel that is not
    finite."""
    path = str(path)
    try:
        st = os.stat(path)
    except OSError as e:
        raise EnvironmentImageError(f"cannot read the image ({e.strerror})") from None
    return _load(path, (st.st_size, st.st_mtime_ns, st.st_ino))


def uniform(colour):
    """The row of a uniform environment of `colour` (what reflects where a scene has no
    [environment]: its background)."""
    row = np.zeros(24, dtype=np.float64)
    row[E_KIND] = ENV_COLOR
    row[E_COLOR:E_COLOR + 3] = colour
    return row


def pack_row(environment, offset=0):
    """(row, texels) of `environment` (a scene.Environment): the map-table row (24 float64)
    and the image's texels (float32, (0,) for a colour or a gradient), placed at `offset`
    in the texel array."""
    from .pack import FLOAT32_MAX, S_COLUMNS
    row = np.zeros(S_COLUMNS, dtype=np.float64)
    i = environment.intensity
    row[E_KIND] = KIND_CODE[environment.kind]
    texels = np.zeros(0, np.float32)
    if environment.kind == "color":
        row[E_COLOR:E_COLOR + 3] = [i * c for c in environment.color]
    elif environment.kind == "gradient":
        row[E_COLOR:E_COLOR + 3] = [i * c for c in environment.bottom]
        row[E_TOP:E_TOP + 3] = [i * c for c in environment.top]
    else:
        image = load_image(environment.image)
        texels = image.ravel()
        row[E_OFFSET] = offset
        row[E_HEIGHT], row[E_WIDTH] = image.shape[:2]
        row[E_INTENSITY] = i
    row[E_COLOR:E_TOP + 3] = np.clip(row[E_COLOR:E_TOP + 3], 0.0, FLOAT32_MAX)
    return row, texels


# Columns of a reflection map's row (a planar mirror's image: one row; a cube map: six, the
# faces +X, -X, +Y, -Y, +Z, -Z in order).
R_KIND = 0             # R_PLANAR or R_CUBE
R_OFFSET = 1           # its first texel (R, G, B, A float32 per texel, row-major from the top)
R_WIDTH = 2
R_HEIGHT = 3
R_CLIP_FROM_WORLD = 4  # 16 columns, row-major: the camera it was rendered through
R_PLANAR, R_CUBE = 1, 2
