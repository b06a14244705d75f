"""What the README and docs/ say agrees with the code."""
import re
from pathlib import Path

from renderer import clip

ROOT = Path(__file__).resolve().parent.parent
README = (ROOT / "README.md").read_text()


def words(text):
    return re.sub(r"\s+", " ", text)


def test_the_readme_clips_as_clip_py_does():
    # clip.py: a new vertex is computed from the edge's inside vertex towards its outside one.
    assert "computed from the edge's inside vertex towards its outside one" in words(clip.__doc__)
    assert "computed from the edge's inside vertex towards its outside one" in words(README)
    assert "from the outside vertex towards the inside" not in words(README)


def test_the_readme_states_the_depth_rule_the_cli_applies():
    # Refused, never ignored: --bits 16 outside png/tif, --half outside exr (test_output.py).
    rows = [line for line in README.splitlines() if line.startswith("| `--")]
    for option in ("`--bits 8", "`--half`"):
        row, = [line for line in rows if line.startswith(f"| {option}")]
        assert "refused, exit 2" in row, row
