"""The progress display on stderr: one line, shown only on a terminal, never with -q, and only
for work longer than about a second.

One image shows its stage (`progress("raster")`); a run of many images counts the images
done out of all, with the time left (`progress.image_done()`). While Numba compiles kernels
(a cold first run) the line says so instead. `clock` (seconds) may be replaced, for tests.
"""
import contextlib
import sys
import threading
import time


class Progress:
    """The display. `images` > 1 makes it count images; call it with a stage name as each
    stage starts, and `image_done()` as each image is written."""

    DELAY = 1.0
    COMPILING = "compiling kernels (first run)…"

    def __init__(self, enabled, clock=time.perf_counter, images=1):
        self.enabled = enabled and sys.stderr.isatty()
        self.clock = clock
        self.stage = "starting"
        self.started = clock()
        self.shown = False
        self.compiling = 0               # kernels being compiled now (nested)
        self.images = images
        self.done = 0
        self._width = 0                  # the longest line shown
        self._done = threading.Event()
        self._lock = threading.Lock()
        self._thread = None
        self._watch = contextlib.ExitStack()

    def __call__(self, stage):
        self.stage = stage

    def image_done(self):
        with self._lock:
            self.done += 1

    def line(self, elapsed):
        """The text of the display `elapsed` seconds in."""
        if self.images > 1:
            what = f"{self.done}/{self.images} images"
            if self.compiling:
                what += ", " + self.COMPILING
            elif self.done:
                left = elapsed / self.done * (self.images - self.done)
                what += f", {left:.0f} s left"
            return f"shadeline: {what:<28} {elapsed:6.1f} s"
        what = self.COMPILING if self.compiling else self.stage
        return f"shadeline: {what:<10} {elapsed:6.1f} s"

    def __enter__(self):
        if self.enabled:
            from .jit import watching_compiles
            self._watch.enter_context(watching_compiles(self._compile_started,
                                                        self._compile_ended))
            self._thread = threading.Thread(target=self._run, daemon=True)
            self._thread.start()
        return self

    def _compile_started(self):
        self.compiling += 1

    def _compile_ended(self):
        self.compiling = max(self.compiling - 1, 0)

    def _run(self):
        while not self._done.wait(0.2):
            self.tick()

    def tick(self):
        """Show the stage or the count (or that kernels compile) and the time so far, once
        DELAY has passed (the thread's step)."""
        elapsed = self.clock() - self.started
        if self.enabled and elapsed >= self.DELAY:
            text = self.line(elapsed)
            with self._lock:
                sys.stderr.write("\r" + text.ljust(self._width))   # over a longer line
                sys.stderr.flush()
                self._width = max(self._width, len(text))
                self.shown = True

    def clear(self):
        """Wipe the line (before another message goes to stderr); it comes back at the next
        tick."""
        with self._lock:
            if self.shown:
                sys.stderr.write("\r" + " " * self._width + "\r")
                sys.stderr.flush()

    def __exit__(self, *exc):
        self._done.set()
        if self._thread is not None:
            self._thread.join()
        self._watch.close()
        self.clear()
        return False
