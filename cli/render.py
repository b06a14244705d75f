"""`shadeline render SCENE`: load, render, write; every option of CLI.md."""
import contextlib
import json
import os
import sys
import threading
import time

import click

SHADING = click.Choice(["flat", "gouraud", "phong"])
AOVS = click.Choice(["depth", "normal", "fragments"])


class Progress:
    """A one-line progress display on stderr, shown only for renders longer than ~1 s, only
    on a terminal, and never with -q. While Numba compiles kernels (a cold first run) the
    line says so instead of the stage. `clock` (seconds) may be replaced, for tests."""

    DELAY = 1.0
    COMPILING = "compiling kernels (first run)…"

    def __init__(self, enabled, clock=time.perf_counter):
        self.enabled = enabled and sys.stderr.isatty()
        self.clock = clock
        self.stage = "starting"
        self.started = clock()
        self.shown = False
        self.compiling = 0               # kernels being compiled now (nested)
        self.parts = None                # (bands written, bands, when) of a banded image
        self._width = 0                  # the longest line shown
        self._done = threading.Event()
        self._thread = None
        self._watch = contextlib.ExitStack()

    def __call__(self, stage):
        self.stage = stage

    def bands(self, done, total):
        """A banded image's count: `done` of `total` bands written (bands.stream's
        on_band); the line then counts bands, with the time left at the pace so far."""
        self.parts = (done, total, self.clock() - self.started)

    def line(self, elapsed):
        """The text of the display `elapsed` seconds in."""
        what = self.COMPILING if self.compiling else self.stage
        if self.parts is not None and not self.compiling:
            from renderer.bands import time_left
            done, total, at = self.parts
            left = time_left(done, total, at, elapsed - at)
            what = f"band {done}/{total}" + ("" if left is None else f", {left:.0f} s left")
        return f"shadeline: {what:<10} {elapsed:6.1f} s"

    def __enter__(self):
        if self.enabled:
            from renderer.jit import watching_compiles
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
        """Show the stage (or that kernels compile) and the time so far, once DELAY has
        passed (the thread's step)."""
        elapsed = self.clock() - self.started
        if self.enabled and elapsed >= self.DELAY:
            text = self.line(elapsed)
            sys.stderr.write("\r" + text.ljust(self._width))   # over a longer line
            sys.stderr.flush()
            self._width = max(self._width, len(text))
            self.shown = True

    def __exit__(self, *exc):
        self._done.set()
        if self._thread is not None:
            self._thread.join()
        self._watch.close()
        if self.shown:
            sys.stderr.write("\r" + " " * self._width + "\r")
            sys.stderr.flush()
        return False


def region_option(value):
    """--region's X0,Y0,X1,Y1 as four integers (None when not given)."""
    from renderer.bands import parse_region
    try:
        return None if value is None else parse_region(value)
    except ValueError as e:
        raise click.BadParameter(str(e), param_hint="'--region'") from None


def size_option(value):
    """--max-memory's SIZE in bytes (None when not given)."""
    from renderer.bands import parse_size
    try:
        return None if value is None else parse_size(value)
    except ValueError as e:
        raise click.BadParameter(str(e), param_hint="'--max-memory'") from None


def default_output(scene_path):
    """The scene file's name with .png in place of .toml, in the current folder."""
    stem = os.path.basename(scene_path)
    if stem.endswith(".toml"):
        stem = stem[:-5]
    return stem + ".png"


@click.command()
@click.argument("scene", type=click.Path(dir_okay=False))
@click.option("-o", "--output", type=click.Path(dir_okay=False),
              help="Image to write; the extension picks the format. Default: SCENE's name .png.")
@click.option("--bits", type=click.Choice(["8", "16"]), default="8", show_default=True,
              help="Integer depth for PNG and TIFF.")
@click.option("--half", is_flag=True, help="16-bit half floats in an EXR (default 32-bit).")
@click.option("--width", type=click.IntRange(min=1), help="Override [render] width.")
@click.option("--height", type=click.IntRange(min=1), help="Override [render] height.")
@click.option("--shading", type=SHADING, help="Override the shading of every object.")
@click.option("--samples", type=click.IntRange(min=1), help="Override [render] samples.")
@click.option("--set", "overrides", multiple=True, metavar="KEY=VALUE",
              help="Override any scene key by its dotted path (repeatable, in order).")
@click.option("--aov", "aovs", multiple=True, type=AOVS,
              help="Also write an extra channel set (repeatable).")
@click.option("--stats", is_flag=True, help="Print a JSON object of statistics when done.")
@click.option("--threads", type=click.IntRange(min=1), help="Worker threads (default: all).")
@click.option("-q", "--quiet", is_flag=True, help="Nothing on stderr but errors.")
@click.option("--region", callback=lambda c, p, v: region_option(v), metavar="X0,Y0,X1,Y1",
              help="Render only the pixels x0 <= x < x1, y0 <= y < y1 of the full image.")
@click.option("--max-memory", callback=lambda c, p, v: size_option(v), metavar="SIZE",
              help="The frame buffers' budget (512M, 2G; default half the available memory): "
                   "a larger image is rendered in bands, streamed to the file.")
def render(scene, output, bits, half, width, height, shading, samples, overrides, aovs, stats,
           threads, quiet, region, max_memory):
    """Render one SCENE file to an image."""
    import renderer
    from renderer import bands, jit, pipeline
    from renderer.scene import effective_settings
    from renderer.scene_file import override_shading

    started = time.perf_counter()
    # Load: the scene with the command-line overrides applied before validation.
    options = [f"render.{k}={v}" for k, v in
               (("width", width), ("height", height), ("samples", samples)) if v is not None]
    loaded = renderer.load_scene(scene, list(overrides) + options)
    if shading:
        loaded = override_shading(loaded, shading)
    output = output or default_output(scene)
    aovs = tuple(dict.fromkeys(aovs))
    plan = pipeline.preflight(loaded, aovs, output, bits=int(bits), half=half, region=region,
                              max_memory=max_memory)
    if threads:
        jit.set_threads(threads)
    parse_seconds = time.perf_counter() - started

    # Render (in one piece, or in bands streamed to the file), written atomically with the
    # settings in the header.
    with Progress(enabled=not quiet) as progress:
        metadata = {
            "Software": f"shadeline {renderer.__version__}",
            "shadeline:scene": os.path.abspath(scene),
            "shadeline:settings": json.dumps(effective_settings(loaded), sort_keys=True),
        }
        result_stats, _ = bands.render_to_file(loaded, output, plan, aovs=aovs, bits=int(bits),
                                               half=half, metadata=metadata, progress=progress,
                                               on_band=progress.bands, started=started)

    if stats:
        s = dict(result_stats)
        seconds = dict(s["seconds"])
        seconds["load"] = seconds.get("load", 0.0) + parse_seconds
        seconds["total"] = time.perf_counter() - started
        s["seconds"] = {k: round(v, 6) for k, v in seconds.items()}
        s["threads"] = jit.get_threads()
        s["output"] = output
        click.echo(json.dumps(s, indent=2))
