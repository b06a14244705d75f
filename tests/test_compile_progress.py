"""The progress display says when kernels are compiling (a cold first run), and only then."""
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numba

from renderer import progress as progress_module
from renderer.jit import watching_compiles

ROOT = Path(__file__).resolve().parent.parent


class _Terminal:
    text = ""

    def isatty(self):
        return True

    def write(self, s):
        self.text += s

    def flush(self):
        pass


def test_a_compile_is_seen_and_a_kernel_from_the_disk_cache_is_not(tmp_path):
    # The same cached kernel in two fresh processes: the first compiles, the second loads.
    (tmp_path / "tiny_kernel.py").write_text(textwrap.dedent("""
        from renderer.jit import kernel

        @kernel
        def twice(x):
            return 2.0 * x
    """))
    script = textwrap.dedent(f"""
        import sys
        sys.path[:0] = [{str(ROOT)!r}, {str(tmp_path)!r}]
        from renderer.jit import watching_compiles
        import tiny_kernel
        started = []
        with watching_compiles(lambda: started.append(1), lambda: None):
            assert tiny_kernel.twice(3.0) == 6.0
        print(len(started))
    """)
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / "numba"))
    runs = [subprocess.run([sys.executable, "-c", script], env=env, capture_output=True,
                           text=True, check=True).stdout.split() for _ in range(2)]
    assert int(runs[0][-1]) >= 1 and int(runs[1][-1]) == 0, runs


def test_the_progress_line_says_compiling_while_a_kernel_compiles(monkeypatch):
    monkeypatch.setattr(progress_module.sys, "stderr", _Terminal())
    seen = []

    @numba.njit
    def fresh(x):                      # never compiled before: calling it compiles
        return x + 1.0

    with progress_module.Progress(enabled=True) as progress:
        progress("load")
        before = progress.line(2.0)
        # A listener installed after the display's sees the line as it is mid-compile.
        with watching_compiles(lambda: seen.append(progress.line(2.0)), lambda: None):
            assert fresh(1.0) == 2.0
        after = progress.line(2.0)
    assert "load" in before and "compiling" not in before
    assert seen and "compiling kernels (first run)" in seen[0]
    assert "load" in after and "compiling" not in after
    assert progress.compiling == 0


def test_a_quiet_render_watches_nothing():
    with progress_module.Progress(enabled=False) as progress:
        numba.njit(lambda x: x * 3.0)(1.0)
    assert progress.compiling == 0 and not progress.shown
