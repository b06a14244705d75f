"""Regenerate the IES LM-63 files of scenes/light_profiles.toml, shaped like luminaire makers'
files (keywords, TILT=NONE, ten values a line):

- downlight.ies: rotationally symmetric (one horizontal angle), a beam of about 20 degrees
  with a soft edge, 0-90 vertical: nothing upwards;
- wallwash.ies: symmetric about its 0-180 plane, thrown forwards (horizontal angle 0) and
  sideways less, with a little light backwards and upwards (0-180 vertical).

    python scenes/profiles/make_profiles.py
"""
import math
import os

HERE = os.path.dirname(os.path.abspath(__file__))


def ies(name, keywords, vertical, horizontal, candela):
    def wrapped(values):
        values = [f"{v:g}" for v in values]
        return [" ".join(values[i:i + 10]) for i in range(0, len(values), 10)]
    lines = ["IESNA:LM-63-2002"] + [f"[{k}] {v}" for k, v in keywords.items()]
    lines += ["TILT=NONE", f"1 -1 1 {len(vertical)} {len(horizontal)} 1 2 0.1 0.1 0.05",
              "1.0 1.0 12"]
    lines += wrapped(vertical) + wrapped(horizontal)
    for row in candela:
        lines += wrapped(row)
    with open(os.path.join(HERE, name), "w") as f:
        f.write("\n".join(lines) + "\n")


def main():
    vertical = [2.5 * i for i in range(37)]                       # 0-90
    beam = [round(1200 * math.exp(-(v / 16.0) ** 4), 1) for v in vertical]
    ies("downlight.ies", {"TEST": "shadeline scene", "LUMINAIRE": "narrow downlight"},
        vertical, [0.0], [beam])
    vertical = [5.0 * i for i in range(37)]                       # 0-180
    horizontal = [15.0 * i for i in range(13)]                    # 0-180
    table = []
    for h in horizontal:
        forwards = math.cos(math.radians(h / 2)) ** 6             # 1 at 0, 0 at 180
        peak = 35.0 + 25.0 * forwards                             # the throw, degrees
        row = [round(900 * (0.08 + 0.92 * forwards) * math.exp(-((v - peak) / 18.0) ** 2)
                     + (15.0 if v > 90 else 0.0), 1) for v in vertical]
        table.append(row)
    ies("wallwash.ies", {"TEST": "shadeline scene", "LUMINAIRE": "asymmetric wall washer"},
        vertical, horizontal, table)


if __name__ == "__main__":
    main()
