"""Generated sections of the docs: the one mechanism every page of docs/ uses.

A page is hand-written prose around generated sections, each between a pair of markers:

    <!-- PREFIX:KEY -->
    ... rendered from the committed JSON; never edited by hand ...
    <!-- /PREFIX:KEY -->

PREFIX names the page's report, KEY one of its sections. The pages (`PAGES` in bench/docs.py):

    docs/BENCHMARKS.md   prefix bench       bench/report.py            bench/*.json (make bench)
    docs/ACCURACY.md     prefix accuracy    bench/report_accuracy.py   docs/accuracy/ (make accuracy)
    docs/ROBUSTNESS.md   prefix robustness  bench/report_robustness.py docs/robustness.json
                                                                       (make robustness)

Each report module has a `SECTIONS` dict, KEY -> function(data) -> markdown, and a `PAGE`
(a `Page` below: the doc, the prefix, SECTIONS and the function that loads the data).
`python bench/docs.py` (`make docs`) rewrites every page's sections from the committed JSON;
`python bench/docs.py --check` exits 1 where a page is not what its JSON renders, and
tests/test_docs_figures.py fails the same way, and where the prose outside the sections
states a measured figure.

To add a section: write `def section_NAME(data)` in the page's report module (it gets what
the module's loader returns, and returns markdown: `table` below makes tables), add it to
that module's SECTIONS, put an empty pair of markers where it goes in the doc, and run
`make docs`. A marker without a section, a section without its markers, or a marker twice
is an error. Everything measured goes in a section; the prose says what and why.

Standard library only: the docs tests import this module.
"""
import math
import os
import re

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)


def marker(prefix):
    """The pattern of one generated section of the page whose markers use `prefix`."""
    return re.compile(rf"<!-- {prefix}:(?P<key>[\w-]+) -->\n(?P<body>.*?)"
                      rf"<!-- /{prefix}:(?P=key) -->", re.S)


def fill(text, sections, prefix, name="the page"):
    """`text` with the body between each pair of `prefix` markers replaced by its section
    (every section ends with one newline); a marker `sections` lacks, a section without its
    markers, or a marker twice is a ValueError naming `name`."""
    pattern = marker(prefix)
    found = [m.group("key") for m in pattern.finditer(text)]
    unknown = sorted(set(found) - set(sections))
    absent = sorted(set(sections) - set(found))
    repeated = sorted({k for k in found if found.count(k) > 1})
    if unknown or absent or repeated:
        raise ValueError(f"{name}: markers unknown {unknown}, missing {absent}, "
                         f"repeated {repeated}")
    return pattern.sub(lambda m: f"<!-- {prefix}:{m['key']} -->\n"
                                 f"{sections[m['key']].rstrip()}\n"
                                 f"<!-- /{prefix}:{m['key']} -->", text)


def prose(text, prefix):
    """The hand-written text of a page: without its generated sections and code blocks."""
    text = marker(prefix).sub("", text)
    return re.sub(r"```.*?```", "", text, flags=re.S)


class Page:
    """One page of docs/: the file, its marker prefix, its sections and their data."""

    def __init__(self, doc, prefix, sections, load):
        self.doc, self.prefix, self.sections, self.load = doc, prefix, sections, load

    @property
    def path(self):
        return os.path.join(ROOT, self.doc)

    def text(self):
        with open(self.path, encoding="utf-8") as f:
            return f.read()

    def render(self, data=None):
        """Every section's markdown, from `data` (default: the committed JSON)."""
        data = self.load() if data is None else data
        return {key: make(data).rstrip() + "\n" for key, make in self.sections.items()}

    def expected(self, text=None, data=None):
        """The page as its JSON renders it."""
        return fill(self.text() if text is None else text, self.render(data), self.prefix,
                    self.doc)

    def differs(self):
        """A unified diff (its first lines) of the page against what its JSON renders, or
        '' when they agree."""
        import difflib
        text = self.text()
        new = self.expected(text)
        if new == text:
            return ""
        return "".join(list(difflib.unified_diff(text.splitlines(True), new.splitlines(True),
                                                 self.doc, "rendered", n=1))[:80])

    def write(self):
        """Rewrite the page's sections; True when it changed."""
        text = self.text()
        new = self.expected(text)
        if new == text:
            return False
        with open(self.path, "w", encoding="utf-8") as f:
            f.write(new)
        return True


def main(pages, argv=None):
    """`--check`: exit 1 (with a diff) where a page is not what its JSON renders; without
    it, rewrite each page's sections. Returns the exit status."""
    import argparse
    import sys
    ap = argparse.ArgumentParser(description="Render the generated sections of "
                                 + ", ".join(p.doc for p in pages) + " from their JSON.")
    ap.add_argument("--check", action="store_true",
                    help="only check that every page is what its JSON renders")
    args = ap.parse_args(argv)
    status = 0
    for page in pages:
        if args.check:
            diff = page.differs()
            if diff:
                print(f"{page.doc} differs from its JSON: run `make docs`\n{diff}",
                      file=sys.stderr)
                status = 1
        elif page.write():
            print(f"rewrote {page.doc}'s sections from its JSON", file=sys.stderr)
    return status


# -------------------------------------------------------------------------------------------
# Formatting

def table(header, rows, right_from=1, left=()):
    """A markdown table; columns from `right_from` on are right-aligned, but those in
    `left`."""
    align = ["---" if i < right_from or i in left else "---:" for i in range(len(header))]
    lines = ["| " + " | ".join(header) + " |", "| " + " | ".join(align) + " |"]
    lines += ["| " + " | ".join(str(c) for c in row) + " |" for row in rows]
    return "\n".join(lines)


def sci(x, digits=1):
    """1.5e-5 as `1.5e-5` (no padded exponent; 0 as `0`); None as `–`."""
    if x is None:
        return "–"
    if x == 0:
        return "0"
    mantissa, exponent = f"{x:.{digits}e}".split("e")
    return f"{mantissa}e{int(exponent)}"


def sig(x, digits=2):
    """A number to `digits` significant figures, in plain notation from 1e-3 to 1e5, else as
    `sci`: 0.0028, 1.4, 26, 1225."""
    if x is None:
        return "–"
    if x == 0:
        return "0"
    if not 1e-3 <= abs(x) < 1e5:
        return sci(x, digits - 1)
    places = digits - 1 - math.floor(math.log10(abs(x)))
    # 0.998 to two figures is 1.0, not 1.00: count the places of the rounded value
    places = digits - 1 - math.floor(math.log10(abs(round(x, places))))
    return f"{round(x, places):.0f}" if places < 0 else f"{x:.{places}f}"


def count(n):
    """An integer with thousands grouped by commas: 57,024."""
    return f"{int(n):,}"


def share(part, whole):
    """`part` of `whole` as a percentage, `96 %`."""
    return f"{100.0 * part / whole:.0f} %" if whole else "–"


def spread(values, fmt=sig, sep="–"):
    """`low–high` of `values` in `fmt` (one value when they agree)."""
    lo, hi = fmt(min(values)), fmt(max(values))
    return lo if lo == hi else f"{lo}{sep}{hi}"


def load_note(start, end=None):
    """How loaded the machine was: `load average 1.95 → 2.40`."""
    if not start:
        return "load average not recorded"
    a = start[0] if isinstance(start, (list, tuple)) else start
    if end:
        b = end[0] if isinstance(end, (list, tuple)) else end
        return f"load average {a:.2f} → {b:.2f}"
    return f"load average {a:.2f}"
