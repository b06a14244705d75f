"""`shadeline render SCENE...`: every option of CLI.md, for one image or many.

Thin: the library plans the images (renderer.batch.plan: every frame validated, every name
checked), renders and writes them (renderer.batch.run, renderer.render_file); this module
parses the options, prints the statistics and maps a run's failures to its exit status.
"""
import json

import click

from renderer.frames import default_output  # noqa: F401  (the default name, for scripts)
from renderer.progress import Progress  # noqa: F401  (the display, where tests find it)

from . import options


def _replay():
    from renderer import replay
    return replay


def _export_for_replay(variants):
    """Store what this process's kernels compiled or loaded for the next one, and which
    variant the prediction rendered with (a cache: a failure to store loses nothing)."""
    import sys
    jit = sys.modules.get("renderer.jit")
    if jit is not None and not jit.REPLAYING:
        try:
            jit.export_for_replay(variants)
        except Exception:
            pass


@click.command()
@click.argument("scenes", nargs=-1, required=True, type=click.Path(dir_okay=False),
                metavar="SCENE...")
@click.option("-o", "--output", metavar="PATH|PATTERN",
              help="Image to write; the extension picks the format. With several images a "
                   "pattern: # runs are the zero-padded frame, {scene} the scene's name, "
                   "{frame} the frame. Default: {scene}.png, {scene}_####.png for frames.")
@options.bits()
@options.half()
@options.size_and_samples()
@options.shading()
@options.overrides()
@options.aovs()
@options.frames()
@click.option("--resume", is_flag=True,
              help="Skip every image whose files exist; remove what an interrupted run left.")
@click.option("--jobs", type=click.IntRange(min=1), default=1, show_default=True,
              help="Local worker processes, each with its share of the cores.")
@click.option("--scheduler", metavar="ADDRESS",
              help="Render on a running Dask cluster: tcp://host:port or a scheduler file.")
@click.option("--retries", type=click.IntRange(min=0),
              help="Times a failed image is tried again (default 0; 2 with --scheduler).")
@click.option("--stats", is_flag=True, help="Print a JSON object per image (JSON Lines).")
@options.threads("Worker threads (default: all cores; with --jobs, each worker's share).")
@options.quiet()
@options.region()
@options.max_memory()
@click.pass_context
def render(ctx, scenes, output, bits, half, width, height, shading, samples, overrides, aovs,
           frames, resume, jobs, scheduler, retries, stats, threads, quiet, region,
           max_memory):
    """Render SCENE files to images: one each, or the frames of their [animation]."""
    from renderer import batch
    from renderer.render_file import ImageOptions, scene_overrides

    # Plan: every frame of every scene validated, every output checked, before any render.
    image_options = ImageOptions(bits=int(bits), half=half, aovs=aovs, region=region,
                                 max_memory=max_memory)
    plan = batch.plan(list(scenes), image_options,
                      overrides=scene_overrides(overrides, width, height, samples),
                      shading=shading, frames=frames, pattern=output, resume=resume,
                      workers=1 if scheduler else jobs)
    debug = (ctx.find_root().obj or {}).get("debug", False)
    # One image of a scene file: its kernels may come from the replay store, without Numba.
    single = len(plan.jobs) == 1 and jobs == 1 and not scheduler and "-" not in scenes
    predicted = _replay().predicted_variant(plan.jobs[0].scene) if single else None
    replaying = single and _replay().engage(predicted)
    if single and not replaying:
        _replay().want_exports()

    rendered_with = []
    with Progress(enabled=not quiet, images=len(plan.jobs)) as progress:
        def on_image(image_stats):
            rendered_with.append(image_stats.get("variant"))
            if stats:
                click.echo(json.dumps(image_stats))

        def on_failure(failure):
            progress.clear()
            if debug and failure.traceback:
                click.echo(failure.traceback.rstrip(), err=True)
            click.echo(f"error: {failure.job.label}: {failure.message}", err=True)

        try:
            failures = batch.run(plan.jobs, plan.options, workers=jobs, threads=threads,
                                 scheduler=scheduler, retries=retries,
                                 events=batch.Events(on_image, on_failure, progress))
        except _replay().Miss as miss:
            # Nothing written yet: the same command again, with Numba.
            progress.clear()
            _replay().rerun_with_numba(miss)
    if single and not replaying and not failures:
        _export_for_replay({predicted: rendered_with[0]} if rendered_with else None)
    if failures:
        raise batch.failed_summary(failures, plan.images)
