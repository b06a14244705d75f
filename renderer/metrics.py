"""Error metrics between a render and its reference, both linear RGBA (H, W, 4).

Colour metrics use the three colour channels, as the images are (background under them,
exposure applied), in linear units where 1.0 is white:

- `rmse`: the root of the mean squared difference over every pixel and channel;
- `rmse_interior`: the same over the pixels both images cover fully (alpha 1 in both), so
  that shading error can be told from silhouette error;
- `max_abs`: the largest absolute difference of any channel of any pixel;
- `psnr`: 10 log10(peak^2 / MSE) in dB with peak 1.0 (infinite for identical images).

Colour difference (spectral studies; colour-science, imported only here):

- `delta_e2000`: CIEDE2000 between the two images' colours (linear sRGB -> XYZ -> CIELAB,
  D65 white of Y = 1) over the pixels either image covers: its mean, 95th percentile and
  largest value. 1 is about the smallest difference a viewer sees side by side.

Silhouette metrics come from alpha (the covered share of each pixel's samples):

- `silhouette_pixels`: pixels covered (alpha > 0) in one image and not in the other;
- `coverage_error`: the sum over pixels of |alpha - alpha_ref|, in pixels of area.
"""
import math

import numpy as np

METRICS = ("rmse", "rmse_interior", "max_abs", "psnr", "silhouette_pixels", "coverage_error",
           "delta_e2000", "delta_e2000_p95", "delta_e2000_max")


def _rgb(a):
    return np.asarray(a, dtype=np.float64)[..., :3]


def _check(a, b):
    a, b = np.asarray(a), np.asarray(b)
    if a.shape[:2] != b.shape[:2]:
        raise ValueError(f"images differ in size: {a.shape[:2]} and {b.shape[:2]}")
    return a, b


def mse(a, b):
    a, b = _check(a, b)
    d = _rgb(a) - _rgb(b)
    return float(np.mean(d * d))


def rmse(a, b):
    return math.sqrt(mse(a, b))


def rmse_interior(a, b):
    """RMSE over the pixels that both images cover fully; None when there are none."""
    a, b = _check(a, b)
    inside = (np.asarray(a)[..., 3] >= 1.0) & (np.asarray(b)[..., 3] >= 1.0)
    if not inside.any():
        return None
    d = _rgb(a)[inside] - _rgb(b)[inside]
    return math.sqrt(float(np.mean(d * d)))


def max_abs(a, b):
    a, b = _check(a, b)
    return float(np.max(np.abs(_rgb(a) - _rgb(b)), initial=0.0))


def psnr(a, b, peak=1.0):
    """Peak signal-to-noise ratio in dB (math.inf for identical images)."""
    m = mse(a, b)
    return math.inf if m == 0.0 else 10.0 * math.log10(peak * peak / m)


def silhouette_pixels(a, b):
    """Pixels covered in exactly one of the two images (alpha > 0 in one, 0 in the other)."""
    a, b = _check(a, b)
    return int(np.count_nonzero((np.asarray(a)[..., 3] > 0) != (np.asarray(b)[..., 3] > 0)))


def coverage_error(a, b):
    """Sum over pixels of |alpha_a - alpha_b|: the silhouette's area error in pixels."""
    a, b = _check(a, b)
    return float(np.sum(np.abs(np.asarray(a, dtype=np.float64)[..., 3]
                               - np.asarray(b, dtype=np.float64)[..., 3])))


def delta_e2000(a, b):
    """CIEDE2000 of image a against image b: dict(mean, p95, max) over the pixels either
    covers (alpha > 0), all pixels when neither covers any."""
    from .spectral import _colour
    a, b = _check(a, b)
    colour = _colour()
    covered = (np.asarray(a)[..., 3] > 0) | (np.asarray(b)[..., 3] > 0)
    if not covered.any():
        covered = np.ones(covered.shape, dtype=bool)
    white = colour.CCS_ILLUMINANTS["CIE 1931 2 Degree Standard Observer"]["D65"]

    def lab(image):
        xyz = colour.RGB_to_XYZ(_rgb(image)[covered], "sRGB", apply_cctf_decoding=False)
        return colour.XYZ_to_Lab(xyz, white)
    d = np.asarray(colour.delta_E(lab(a), lab(b), method="CIE 2000"), dtype=np.float64)
    return {"mean": float(d.mean()), "p95": float(np.percentile(d, 95)), "max": float(d.max())}


def error_map(a, b):
    """Per-pixel error (H, W): the largest absolute difference of the colour channels."""
    a, b = _check(a, b)
    return np.max(np.abs(_rgb(a) - _rgb(b)), axis=2)


def compare(image, reference, has_alpha=True, colour_difference=False):
    """Every metric of `image` against `reference`, as a dict keyed by METRICS. Without
    alpha in the reference (an image file without it) the silhouette metrics are None; the
    CIEDE2000 ones are None unless `colour_difference` (they import colour-science)."""
    out = {
        "rmse": rmse(image, reference),
        "rmse_interior": rmse_interior(image, reference) if has_alpha else None,
        "max_abs": max_abs(image, reference),
        "psnr": psnr(image, reference),
        "silhouette_pixels": silhouette_pixels(image, reference) if has_alpha else None,
        "coverage_error": coverage_error(image, reference) if has_alpha else None,
        "delta_e2000": None, "delta_e2000_p95": None, "delta_e2000_max": None,
    }
    if colour_difference:
        d = delta_e2000(image, reference)
        out.update(delta_e2000=d["mean"], delta_e2000_p95=d["p95"], delta_e2000_max=d["max"])
    return out


def luminance(image):
    """Rec. 709 luminance of linear RGB (H, W)."""
    rgb = _rgb(image)
    return rgb @ np.array([0.2126, 0.7152, 0.0722])


def peak(image, mask=None):
    """(value, (x, y)) of the brightest pixel by luminance, its centre in pixel units
    (x + 0.5, y + 0.5); `mask` restricts the search."""
    lum = luminance(image)
    if mask is not None:
        lum = np.where(mask, lum, -np.inf)
    y, x = np.unravel_index(int(np.argmax(lum)), lum.shape)
    return float(lum[y, x]), (x + 0.5, y + 0.5)
