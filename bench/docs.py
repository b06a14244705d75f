"""`make docs`: every generated section of docs/, rendered from the committed JSON.

    python bench/docs.py            # rewrite the sections of every page below
    python bench/docs.py --check    # exit 1 (with a diff) where a page differs from its JSON

The pages and the mechanism are bench/sections.py's (it says how to add a section or a
page). Nothing is measured here: `make bench`, `make accuracy` and `make robustness` measure
and write the JSON (each also renders its own page). Standard library only.
"""
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import report  # noqa: E402
import report_accuracy  # noqa: E402
import report_robustness  # noqa: E402
import sections  # noqa: E402

#: every page of docs/ with generated sections
PAGES = [report.PAGE, report_accuracy.PAGE, report_robustness.PAGE]

if __name__ == "__main__":
    sys.exit(sections.main(PAGES))
