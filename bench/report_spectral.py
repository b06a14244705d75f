"""docs/ACCURACY.md's section on the band count, generated from its JSON.

    python bench/report_spectral.py            # rewrite the section from the committed JSON
    python bench/report_spectral.py --check    # exit 1 where the page is not what it renders

The section lies between `<!-- accuracy:spectral -->` and `<!-- /accuracy:spectral -->`
(the accuracy page's marker prefix) and is rendered by `section_spectral` from
docs/accuracy/spectral/analysis.json, which `make accuracy` (bench/accuracy.py, part
"spectral") writes; the prose around it states no measured figure. tests/test_docs_spectral.py
renders it again and compares. Standard library only.
"""
import json
import os
import re
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
DOC = os.path.join(ROOT, "docs", "ACCURACY.md")
DATA = os.path.join(ROOT, "docs", "accuracy", "spectral", "analysis.json")
KEY = "spectral"
MARKER = re.compile(r"<!-- accuracy:(?P<key>spectral) -->\n(?P<body>.*?)"
                    r"<!-- /accuracy:(?P=key) -->", re.S)


def load(path=DATA):
    with open(path) as f:
        return json.load(f)


def _g(x, digits=2):
    """A figure to `digits` significant digits, plain where that is short."""
    if x is None:
        return "–"
    if x == 0:
        return "0"
    text = f"{x:.{digits}g}"
    return text.replace("e-0", "e-").replace("e+0", "e")


def _bands(n):
    return "none of these" if n is None else f"{n} bands"


def section_spectral(data):
    """The section's markdown from analysis.json."""
    rows = data["rows"]
    lines = [f"*From `docs/accuracy/spectral/analysis.json` (`make accuracy`): `{data['command']}`"
             f"; reference: the same scene in {data['reference_bands']} bands.*", "",
             "| wavelengths | ΔE00 mean | ΔE00 p95 | ΔE00 max | RMSE | frame ms | frame / RGB |",
             "| ---: | ---: | ---: | ---: | ---: | ---: | ---: |"]
    for r in rows:
        n = r["wavelengths"]
        lines.append(f"| {n}{' (RGB)' if n == 3 else ''} | {_g(r['delta_e2000'])} | "
                     f"{_g(r['delta_e2000_p95'])} | {_g(r['delta_e2000_max'])} | "
                     f"{_g(r['rmse'])} | {r['frame_ms']:.1f} | {r['frame_ratio_to_rgb']:.2f}× |")
    below = data["below_one"]
    lines += ["", f"ΔE00 stays below 1 from {_bands(below['mean'])} on in the mean over the "
                  f"covered pixels, from {_bands(below['p95'])} in the 95th percentile and from "
                  f"{_bands(below['max'])} in the largest pixel.", ""]
    up = data["upsampling"]
    sizes = ", ".join(f"{_g(v)} at {k}" for k, v in up["correction"].items())
    lines += [f"Upsampling: {up['method']}; its round trip through the 1 nm integration is "
              f"within {_g(up['round_trip_error_1nm'])} of the primaries. The 3 × 3 correction "
              f"that makes it exact at N bands changes the sampled basis by {sizes} bands. "
              "With 3 wavelengths a tabulated ior is read at "
              + ", ".join(f"{w:g}" for w in data["dominant_wavelengths_nm"])
              + " nm (the dominant wavelengths of sRGB's red, green and blue against D65)."]
    return "\n".join(lines) + "\n"


def expected(text, data):
    """The page with its section rendered from `data` (a ValueError when the markers are not
    there exactly once)."""
    found = [m.group("key") for m in MARKER.finditer(text)]
    if found != [KEY]:
        raise ValueError(f"{DOC}: expected one pair of <!-- accuracy:{KEY} --> markers, "
                         f"found {len(found)}")
    body = section_spectral(data)
    return MARKER.sub(lambda m: f"<!-- accuracy:{KEY} -->\n{body}<!-- /accuracy:{KEY} -->", text)


def main(argv=None):
    import argparse
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--check", action="store_true")
    args = ap.parse_args(argv)
    with open(DOC, encoding="utf-8") as f:
        text = f.read()
    new = expected(text, load())
    if args.check:
        if new != text:
            print(f"{DOC}: the spectral section differs from {DATA}; run "
                  "`python bench/report_spectral.py`", file=sys.stderr)
            return 1
        return 0
    if new != text:
        with open(DOC, "w", encoding="utf-8") as f:
            f.write(new)
        print(f"rewrote the spectral section of {DOC}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
