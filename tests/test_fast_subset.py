"""`make test-fast` skips what is marked `slow`: every large hypothesis sweep (300 examples or
more) and every test of a real cluster carries the mark, and the fast subset still covers
every test file."""
import re
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SWEEP = 300


def _sweeps():
    """(file, line, examples, marked) for every @settings(max_examples=N) of the suite."""
    out = []
    for path in sorted((ROOT / "tests").glob("test_*.py")):
        lines = path.read_text().split("\n")
        for i, line in enumerate(lines):
            m = re.match(r"@settings\(.*max_examples=(\d+)", line)
            if not m:
                continue
            j = i
            while j > 0 and lines[j - 1].startswith("@"):
                j -= 1
            above = lines[j:i]
            out.append((path.name, i + 1, int(m.group(1)), "@pytest.mark.slow" in above))
    return out


def test_the_scan_finds_the_sweeps():
    sweeps = _sweeps()
    assert len(sweeps) >= 20 and any(n >= SWEEP for _, _, n, _ in sweeps)


def test_every_large_sweep_is_marked_slow():
    unmarked = [(f, line, n) for f, line, n, marked in _sweeps() if n >= SWEEP and not marked]
    assert unmarked == []


def test_the_fast_subset_skips_the_slow_tests_and_keeps_every_file():
    def collected(*extra):
        done = subprocess.run([sys.executable, "-m", "pytest", "tests", "--collect-only", "-q",
                               "-p", "no:cacheprovider", *extra], cwd=ROOT,
                              capture_output=True, text=True)
        assert done.returncode == 0, done.stdout[-2000:] + done.stderr[-2000:]
        return {line for line in done.stdout.splitlines() if "::" in line}
    every, fast = collected(), collected("-m", "not slow")
    slow = every - fast
    assert fast < every
    assert any(node.startswith("tests/test_dask.py::") for node in slow)
    assert not any(node.startswith("tests/test_dask.py::") for node in fast)
    assert {node.split("::")[0] for node in fast} >= \
        {node.split("::")[0] for node in every} - {"tests/test_dask.py"}
