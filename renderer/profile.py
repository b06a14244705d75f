"""Light profiles: IES LM-63 photometric files (SCENE_FORMAT.md, "Light profiles").

- `load(path)`: a file's candela table as a `Profile` (cached by path, size and modification
  time), or a `ProfileError` naming the file and the line.
- `Profile.factor(gamma, phi)`: the table interpolated bilinearly at vertical angle gamma
  and horizontal angle phi (degrees), its maximum mapping to 1 (the plain twin of the
  kernel's `shade.profile_factor`, in float64; reference.py uses it).
- `texels(profile)`: the flat float32 layout the kernel reads (vertical angles, horizontal
  angles, the normalized candela table by horizontal angle), appended to the shading
  kernels' texel array ahead of the shadow maps (`attach`).

Photometry type C only (the type of every interior and road luminaire file): vertical angle
0 along the luminaire's nadir (`profile_up`), horizontal angle 0 along `profile_front`, and
horizontal angles counterclockwise seen from above the luminaire (from front towards
front x up). The symmetries LM-63 gives by the horizontal angles' range: one angle (the same
in every plane), 0-90 (each quadrant mirrored), 0-180 (mirrored about the 0-180 plane),
90-270 (mirrored about the 90-270 plane), 0-360 (none). Beyond the vertical angles'
range the luminaire emits nothing. TILT=NONE only: a file with lamp tilt data is refused.
No kernels here (validate reads profiles without loading the compiler).
"""
import math
import os
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from .errors import ShadelineError

#: the horizontal ranges LM-63 allows for type C, (first, last) degrees
HORIZONTAL_RANGES = ((0.0, 0.0), (0.0, 90.0), (0.0, 180.0), (90.0, 270.0), (0.0, 360.0))
#: the vertical ranges, (first, last) degrees
VERTICAL_RANGES = ((0.0, 90.0), (90.0, 180.0), (0.0, 180.0))
#: values a table may hold at most (the kernel indexes float32 texels exactly below 2^24)
MAX_VALUES = 1 << 20


class ProfileError(ShadelineError):
    """A file that is not valid LM-63: names the file and the line."""

    def __init__(self, file, line, message):
        self.file = str(file)
        self.line = line
        self.message = message
        where = f"{self.file}: line {line}" if line else self.file
        super().__init__(f"{where}: {message}")


@dataclass(frozen=True)
class Profile:
    """A type C candela table: vertical angles (V,), horizontal angles (H,), candela (H, V)
    divided by its maximum (so the maximum is 1), all float64, angles in degrees."""
    vertical: np.ndarray
    horizontal: np.ndarray
    candela: np.ndarray

    @property
    def constant(self):
        """Whether the table is 1 in every direction (the same as no profile)."""
        return (self.vertical[0] == 0.0 and self.vertical[-1] == 180.0
                and bool((self.candela == 1.0).all()))

    def fold(self, phi):
        """A horizontal angle in [0, 360) folded into the table's range by its symmetry."""
        first, last = self.horizontal[0], self.horizontal[-1]
        phi = np.asarray(phi, dtype=np.float64) % 360.0
        if len(self.horizontal) == 1:
            return np.zeros_like(phi)
        if (first, last) == (0.0, 90.0):
            phi = np.where(phi > 180.0, 360.0 - phi, phi)
            return np.where(phi > 90.0, 180.0 - phi, phi)
        if (first, last) == (0.0, 180.0):
            return np.where(phi > 180.0, 360.0 - phi, phi)
        if (first, last) == (90.0, 270.0):
            return np.where(phi < 90.0, 180.0 - phi, np.where(phi > 270.0, 540.0 - phi, phi))
        return phi

    def factor(self, gamma, phi):
        """The table at vertical angles gamma and horizontal angles phi (degrees, arrays),
        bilinear in the angles; 0 outside the vertical range."""
        gamma = np.asarray(gamma, dtype=np.float64)
        phi = self.fold(phi)
        vi, vt = _cell(self.vertical, gamma)
        hi, ht = _cell(self.horizontal, phi)
        table = self.candela
        h1 = np.minimum(hi + 1, len(self.horizontal) - 1)
        v1 = np.minimum(vi + 1, len(self.vertical) - 1)
        low = table[hi, vi] + vt * (table[hi, v1] - table[hi, vi])
        high = table[h1, vi] + vt * (table[h1, v1] - table[h1, vi])
        value = low + ht * (high - low)
        inside = (gamma >= self.vertical[0]) & (gamma <= self.vertical[-1])
        return np.where(inside, value, 0.0)


def _cell(angles, x):
    """Index i of the cell [angles[i], angles[i + 1]] holding x (clamped into the range)
    and x's fraction t across it (0 for a table of one angle)."""
    if len(angles) == 1:
        return np.zeros(np.shape(x), dtype=np.int64), np.zeros(np.shape(x))
    x = np.clip(x, angles[0], angles[-1])
    i = np.clip(np.searchsorted(angles, x, side="right") - 1, 0, len(angles) - 2)
    return i, (x - angles[i]) / (angles[i + 1] - angles[i])


def parse(text, file="<profile>"):
    """The Profile of LM-63 `text`; a ProfileError naming `file` and the line otherwise."""
    lines = text.splitlines()
    tilt = None
    for number, line in enumerate(lines, 1):
        stripped = line.strip()
        if stripped.upper().startswith("TILT"):
            key, _, value = stripped.partition("=")
            if key.strip().upper() != "TILT" or not value.strip():
                raise ProfileError(file, number, f"expected TILT=NONE, got {stripped!r}")
            if value.strip().upper() != "NONE":
                raise ProfileError(file, number, f"TILT={value.strip()}: lamp tilt data is not "
                                                 "supported (only TILT=NONE)")
            tilt = number
            break
    if tilt is None:
        first = lines[0].strip() if lines else ""
        if not first.upper().startswith("IESNA") and not first.startswith("["):
            raise ProfileError(file, 1, "not an IES LM-63 file (no IESNA header and no "
                                        "TILT= line)")
        raise ProfileError(file, len(lines), "no TILT= line (LM-63 needs one before the data)")
    tokens = _tokens(lines[tilt:], tilt + 1)
    reader = _Reader(tokens, file, len(lines))
    reader.number("the number of lamps", lambda x: x >= 1 and x == int(x), "an integer >= 1")
    reader.number("the lumens per lamp", lambda x: x > 0 or x == -1, "> 0, or -1")
    multiplier = reader.number("the candela multiplier", lambda x: x > 0, "> 0")
    n_vertical = int(reader.number("the number of vertical angles",
                                   lambda x: x >= 1 and x == int(x), "an integer >= 1"))
    n_horizontal = int(reader.number("the number of horizontal angles",
                                     lambda x: x >= 1 and x == int(x), "an integer >= 1"))
    kind, line = reader.number("the photometric type", lambda x: x in (1, 2, 3),
                               "1 (C), 2 (B) or 3 (A)", with_line=True)
    if kind != 1:
        raise ProfileError(file, line, f"photometric type {'B' if kind == 2 else 'A'} is not "
                                       "supported (only type C, 1)")
    reader.number("the units type", lambda x: x in (1, 2), "1 (feet) or 2 (metres)")
    for what in ("the width", "the length", "the height"):
        reader.number(what, lambda x: True, "a number")
    reader.number("the ballast factor", lambda x: x > 0, "> 0")
    reader.number("the future-use / ballast-lamp factor", lambda x: True, "a number")
    reader.number("the input watts", lambda x: x >= 0, ">= 0")
    if n_vertical * n_horizontal > MAX_VALUES:
        raise ProfileError(file, reader.line, f"{n_vertical} x {n_horizontal} candela values: "
                                              f"more than {MAX_VALUES}")
    vertical = reader.angles(n_vertical, "vertical", VERTICAL_RANGES)
    horizontal = reader.angles(n_horizontal, "horizontal", HORIZONTAL_RANGES)
    candela = np.array([[reader.number(f"candela value {v + 1} of horizontal angle "
                                       f"{horizontal[h]:g}", lambda x: x >= 0, ">= 0")
                         for v in range(n_vertical)] for h in range(n_horizontal)])
    reader.end()
    candela = candela * multiplier
    peak = candela.max()
    if not peak > 0 or not math.isfinite(peak):
        raise ProfileError(file, reader.line, "every candela value is 0 (the luminaire emits "
                                              "nothing)")
    return Profile(vertical, horizontal, candela / peak)


def _tokens(lines, first_number):
    """(value text, line number) of every number after TILT=, split at blanks and commas."""
    out = []
    for number, line in enumerate(lines, first_number):
        for token in line.replace(",", " ").split():
            out.append((token, number))
    return out


class _Reader:
    def __init__(self, tokens, file, n_lines):
        self.tokens, self.file, self.at, self.n_lines = tokens, file, 0, n_lines
        self.line = tokens[0][1] if tokens else n_lines

    def number(self, what, test, expected, with_line=False):
        if self.at >= len(self.tokens):
            raise ProfileError(self.file, self.n_lines, f"the file ends before {what}")
        text, self.line = self.tokens[self.at]
        self.at += 1
        try:
            value = float(text)
        except ValueError:
            raise ProfileError(self.file, self.line, f"{what}: expected a number, got "
                                                     f"{text!r}") from None
        if not math.isfinite(value) or not test(value):
            raise ProfileError(self.file, self.line, f"{what}: expected {expected}, got {text}")
        return (value, self.line) if with_line else value

    def angles(self, count, kind, ranges):
        start = self.tokens[self.at][1] if self.at < len(self.tokens) else self.n_lines
        values = np.array([self.number(f"{kind} angle {i + 1} of {count}",
                                       lambda x: -360 <= x <= 360, "degrees in [-360, 360]")
                           for i in range(count)])
        if count > 1 and not (np.diff(values) > 0).all():
            raise ProfileError(self.file, self.line, f"the {kind} angles (from line {start}) "
                                                     "are not strictly increasing")
        span = (values[0], values[-1])
        allowed = [r for r in ranges if r == span or (count == 1 and r[0] == r[1] == span[0])]
        if not allowed:
            shown = ", ".join(f"{a:g}-{b:g}" for a, b in ranges if a != b)
            extra = " (or the single angle 0)" if kind == "horizontal" else ""
            raise ProfileError(self.file, self.line,
                               f"the {kind} angles run {span[0]:g}-{span[1]:g}; type C "
                               f"needs one of {shown}{extra}")
        return values

    def end(self):
        if self.at < len(self.tokens):
            text, line = self.tokens[self.at]
            raise ProfileError(self.file, line, f"unexpected {text!r} after the candela table")


def load(path):
    """The Profile of the LM-63 file at `path` (cached while its size and modification time
    stay the same); ProfileError for a file that is not valid LM-63 or cannot be read."""
    path = os.path.abspath(path)
    try:
        stat = os.stat(path)
    except OSError as e:
        raise ProfileError(path, None, f"cannot read file ({e.strerror})") from None
    return _load(path, stat.st_size, stat.st_mtime_ns)


@lru_cache(maxsize=32)
def _load(path, size, mtime):
    try:
        with open(path, "rb") as f:
            data = f.read()
    except OSError as e:
        raise ProfileError(path, None, f"cannot read file ({e.strerror})") from None
    # LM-63 files are ASCII; older ones use Latin-1 in their keyword lines.
    return parse(data.decode("latin-1"), file=path)


def texels(profile):
    """The kernel's layout: vertical angles, horizontal angles, then the candela table
    horizontal angle by horizontal angle (float32)."""
    return np.concatenate([profile.vertical, profile.horizontal,
                           profile.candela.ravel()]).astype(np.float32)
