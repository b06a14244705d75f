"""Spectral rendering's numbers: the bands, every colour of a scene as a spectrum, the
integration back to linear sRGB, blackbody lights and tabulated refractive indices.

SCENE_FORMAT.md, "Spectral rendering": with `[render] wavelengths = N > 3`, 380-730 nm is
split into N equal bands and the illumination formula is evaluated once per band at its
centre wavelength. The kernels (shade.py's `spectral` variant) get, through pack.py, the
band values of every colour and light and the 3 x N matrix `to_rgb` that takes band values
to linear sRGB; this module computes them, with colour-science (`colour`) doing the
colorimetry. Only `colorimetry`, `blackbody_rgb` and `dominant_wavelengths` import
`colour` (a second or so), and only a scene that needs them calls them: N > 3, a light with
a `temperature`, or a tabulated `ior` with 3 wavelengths. Plain RGB scenes never import it.

Units. A band value is radiance relative to D65: a light of colour [1, 1, 1] is D65 itself
(value 1 in every band), a reflectance multiplies it. The image's XYZ is

    XYZ = sum_i v_i W_i,    W_i = k * integral over band i of D65(l) xyz_bar(l) dl

(the CIE 1931 2-degree observer and D65 on colour-science's 1 nm grid, 360-830 nm, the
first and the last band taking the tails below 380 and above 730 nm; k makes D65's Y = 1),
so a spectrum is taken as constant over each band and D65 is integrated exactly. Then
`to_rgb` = diag(1 / w) . M_sRGB . W^T, M_sRGB colour-science's XYZ -> linear sRGB matrix
(IEC 61966-2-1) and w the sRGB of D65 through it, so that D65 is exactly [1, 1, 1] (w is
within 2e-4 of 1: the rounding of the standard's matrix).

Colours to spectra (the upsampling): Mallett and Yuksel, "Spectral Primary Decomposition
for Rendering with sRGB Reflectance" (EGSR 2019), colour-science's
MSDS_BASIS_FUNCTIONS_sRGB_MALLETT2019: three smooth non-negative basis spectra B_r, B_g, B_b
that sum to 1 at every wavelength, a colour c being c_r B_r + c_g B_g + c_b B_b. It is linear,
so every non-negative colour (light and emission above 1 too) has a non-negative spectrum,
and grey g is the flat spectrum g. Its round trip through the integration above on the
1 nm grid (`round_trip_error`) is within about 1e-3 of the identity. Sampled at N band centres
the basis no longer integrates exactly to the primaries (`correction_size`: by about 0.35 at
4 bands, 0.04 at 16, 1e-3 at 256), so the sampled basis is multiplied by the inverse of its 3 x 3 round trip:
every colour's band values then integrate back to exactly that colour at every N (to
float rounding), the sum of the basis stays 1 (grey stays flat), and what N changes is
only the products of colours and the wavelength-dependent terms. (At 4 and 8 bands the
corrected basis dips below 0 in some bands.)

Blackbody lights: Planck's law (colour-science's `planck_law`), band value
integral(B_T) / integral(D65) over the band, scaled to luminance Y = 1; with 3 wavelengths
its linear sRGB from the 1 nm integral, Y = 1.

Tabulated ior: renderer/data/ior/NAME.csv (published measurements, cited in each file and
in the README), or the scene's [wavelength_nm, n, k] rows; n and k are interpolated linearly
in wavelength, constant beyond the first and last rows. With 3 wavelengths they are read
at the dominant wavelengths of the sRGB primaries against D65 (`dominant_wavelengths`:
about 611, 549 and 464 nm).
"""
import functools
from pathlib import Path

import numpy as np

RANGE_NM = (380.0, 730.0)
#: the grid colour-science's tables are aligned to, nm (the CMFs' own)
GRID_NM = (360, 830, 1)
DATA = Path(__file__).resolve().parent / "data" / "ior"
OBSERVER = "CIE 1931 2 Degree Standard Observer"


def band_edges(n):
    """The n + 1 edges of n equal bands of 380-730 nm."""
    return np.linspace(RANGE_NM[0], RANGE_NM[1], int(n) + 1)


def band_centres(n):
    """The centre wavelength of each of n equal bands of 380-730 nm."""
    edges = band_edges(n)
    return (edges[:-1] + edges[1:]) / 2


# --------------------------------------------------------------------------------------------
# colour-science's tables

def _colour():
    """colour-science, imported quietly (it warns about optional packages it does not need)."""
    import warnings
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        import colour
    return colour


@functools.lru_cache(maxsize=1)
def _tables():
    """On the 1 nm grid 360-830: wavelengths (G,), the CMFs (G, 3), D65 (G,); the Mallett
    2019 basis (its wavelengths, (B, 3)); the XYZ -> linear sRGB matrix."""
    colour = _colour()
    shape = colour.SpectralShape(*GRID_NM)
    cmfs = colour.MSDS_CMFS[OBSERVER].copy().align(shape)
    d65 = colour.SDS_ILLUMINANTS["D65"].copy().align(shape)
    basis = colour.recovery.MSDS_BASIS_FUNCTIONS_sRGB_MALLETT2019
    return (np.asarray(cmfs.wavelengths, dtype=np.float64),
            np.asarray(cmfs.values, dtype=np.float64),
            np.asarray(d65.values, dtype=np.float64),
            np.asarray(basis.wavelengths, dtype=np.float64),
            np.asarray(basis.values, dtype=np.float64),
            np.asarray(colour.RGB_COLOURSPACES["sRGB"].matrix_XYZ_to_RGB, dtype=np.float64))


def _cumulative(lam, values):
    """F(x) = integral from lam[0] to x of the linear interpolant of `values` (G, ...),
    exact for any x in [lam[0], lam[-1]] (a function of x)."""
    step = np.diff(lam)
    cells = 0.5 * (values[1:] + values[:-1]) * step.reshape((-1,) + (1,) * (values.ndim - 1))
    total = np.concatenate([np.zeros((1,) + values.shape[1:]), np.cumsum(cells, axis=0)])

    def at(x):
        x = np.clip(np.asarray(x, dtype=np.float64), lam[0], lam[-1])
        j = np.clip(np.searchsorted(lam, x, side="right") - 1, 0, len(lam) - 2)
        t = (x - lam[j]).reshape(x.shape + (1,) * (values.ndim - 1))
        slope = (values[j + 1] - values[j]) / step[j].reshape(t.shape)
        return total[j] + values[j] * t + 0.5 * slope * t * t
    return at


def _band_integrals(values, n):
    """Per band of n, the integral of `values` on the 1 nm grid (G, ...) over the band, the
    first from 360 nm and the last to 830 nm (the tails)."""
    lam = _tables()[0]
    edges = band_edges(n).copy()
    edges[0], edges[-1] = lam[0], lam[-1]
    at = _cumulative(lam, values)
    return np.diff(at(edges), axis=0)


@functools.lru_cache(maxsize=1)
def _white():
    """(k, w): the factor making D65's Y = 1, and D65's linear sRGB through M_sRGB."""
    lam, cmfs, d65, _, _, m_srgb = _tables()
    xyz = _cumulative(lam, d65[:, None] * cmfs)(np.array([lam[-1]]))[0]
    k = 1.0 / xyz[1]
    return k, m_srgb @ (k * xyz)


def d65_white_xyz():
    """D65's XYZ (Y = 1) from the 1 nm tables: the flat spectrum's integral."""
    lam, cmfs, d65 = _tables()[:3]
    xyz = _cumulative(lam, d65[:, None] * cmfs)(np.array([lam[-1]]))[0]
    return xyz / xyz[1]


def rgb_from_xyz():
    """The XYZ -> linear sRGB matrix the renderer uses: M_sRGB with its rows scaled so that
    D65 (Y = 1) is exactly [1, 1, 1]."""
    _, w = _white()
    return _tables()[5] / w[:, None]


@functools.lru_cache(maxsize=16)
def colorimetry(n):
    """The N-band colorimetry, float64: to_xyz (3, n), to_rgb (3, n) and basis (n, 3), the
    corrected Mallett 2019 basis (a colour c has band values basis @ c, whose to_rgb is c)."""
    n = int(n)
    _, cmfs, d65, basis_lam, basis, _ = _tables()
    k, _ = _white()
    to_xyz = k * _band_integrals(d65[:, None] * cmfs, n).T
    to_rgb = rgb_from_xyz() @ to_xyz
    sampled = np.stack([np.interp(band_centres(n), basis_lam, basis[:, j]) for j in range(3)],
                       axis=1)
    corrected = sampled @ np.linalg.inv(to_rgb @ sampled)
    return {"to_xyz": to_xyz, "to_rgb": to_rgb, "basis": corrected, "sampled_basis": sampled}


def spectrum(rgb, n):
    """The band values (n,) of a linear sRGB colour (its smooth spectrum at the band centres)."""
    return colorimetry(n)["basis"] @ np.asarray(rgb, dtype=np.float64)


def round_trip_error():
    """How far the Mallett 2019 basis, integrated on the 1 nm grid, is from the primaries:
    max |to_rgb . B - I| (the upsampling's own round-trip error, before any correction)."""
    lam, cmfs, d65, basis_lam, basis, _ = _tables()
    k, _ = _white()
    on_grid = np.stack([np.interp(lam, basis_lam, basis[:, j], left=0.0, right=0.0)
                        for j in range(3)], axis=1)
    rgb = rgb_from_xyz() @ (k * (d65[:, None] * cmfs).T) @ on_grid
    return float(np.abs(rgb - np.eye(3)).max())


def correction_size(n):
    """max |to_rgb . sampled basis - I| at n bands: what the 3 x 3 correction takes away."""
    c = colorimetry(n)
    return float(np.abs(c["to_rgb"] @ c["sampled_basis"] - np.eye(3)).max())


# --------------------------------------------------------------------------------------------
# Blackbody lights

def _planck(temperature):
    """Planck's spectral radiance on the 1 nm grid (G,), W sr^-1 m^-3."""
    colour = _colour()
    lam = _tables()[0]
    return np.asarray(colour.colorimetry.planck_law(lam * 1e-9, float(temperature)),
                      dtype=np.float64)


def blackbody_xyz(temperature):
    """A blackbody's XYZ from the 1 nm tables, scaled to Y = 1."""
    lam, cmfs = _tables()[:2]
    xyz = _cumulative(lam, _planck(temperature)[:, None] * cmfs)(np.array([lam[-1]]))[0]
    return xyz / xyz[1]


def blackbody_rgb(temperature):
    """A blackbody's linear sRGB at luminance Y = 1 (a light's colour with 3 wavelengths)."""
    return tuple(float(c) for c in rgb_from_xyz() @ blackbody_xyz(temperature))


def blackbody_bands(temperature, n):
    """A blackbody's band values (relative to D65, as every light's), scaled to Y = 1."""
    d65 = _tables()[2]
    ratio = _band_integrals(_planck(temperature), n) / _band_integrals(d65, n)
    return ratio / (colorimetry(n)["to_xyz"][1] @ ratio)


# --------------------------------------------------------------------------------------------
# Tabulated refractive indices

@functools.lru_cache(maxsize=None)
def named_table(name):
    """The rows (wavelength_nm, n, k) of renderer/data/ior/NAME.csv, (R, 3) float64."""
    lines = [line for line in (DATA / f"{name}.csv").read_text().splitlines()
             if line.strip() and not line.startswith("#")]
    return np.array([[float(x) for x in line.split(",")] for line in lines[1:]],
                    dtype=np.float64).reshape(-1, 3)


def table_rows(ior):
    """A material's tabulated ior (a name, or a tuple of rows) as (R, 3) float64."""
    if isinstance(ior, str):
        return named_table(ior)
    return np.asarray(ior, dtype=np.float64).reshape(-1, 3)


def ior_at(ior, wavelengths_nm):
    """(n, k) of a tabulated ior at the given wavelengths: linear in wavelength, constant
    beyond the table's first and last rows."""
    rows = table_rows(ior)
    lam = np.asarray(wavelengths_nm, dtype=np.float64)
    return np.interp(lam, rows[:, 0], rows[:, 1]), np.interp(lam, rows[:, 0], rows[:, 2])


@functools.lru_cache(maxsize=1)
def dominant_wavelengths():
    """The dominant wavelengths (nm) of the sRGB red, green and blue primaries against D65
    (colour-science's `dominant_wavelength`): where a tabulated ior is read with 3
    wavelengths."""
    colour = _colour()
    space = colour.RGB_COLOURSPACES["sRGB"]
    white = colour.CCS_ILLUMINANTS[OBSERVER]["D65"]
    return tuple(float(colour.dominant_wavelength(xy, white)[0]) for xy in space.primaries)


def band_wavelengths(n):
    """Where band values are read: the band centres, or with 3 wavelengths the primaries'
    dominant wavelengths."""
    return np.array(dominant_wavelengths()) if int(n) == 3 else band_centres(n)
