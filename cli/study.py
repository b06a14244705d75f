"""`shadeline study SCENE --vary KEY=V1,V2,... -o DIR`: what accuracy costs in time.

A thin command over `renderer.study`: every combination of the varied keys is rendered,
timed (median of --repeat warm runs, the warm-up reported apart) and measured against a
reference; DIR gets study.csv, study.json, pareto.png and sheet.png, and the table is
printed on standard output. DIR is checked before anything renders; a varied key that
changes nothing rendered is a `warning:` line on stderr (even with -q).
"""
import sys
import time

import click

from . import options

METRIC_CHOICES = ["rmse", "rmse_interior", "max_abs", "silhouette_pixels", "coverage_error",
                  "delta_e2000", "delta_e2000_p95", "delta_e2000_max"]


@click.command()
@click.argument("scene", type=click.Path(dir_okay=False))
@click.option("--vary", "varies", multiple=True, required=True, metavar="KEY=V1,V2,...",
              help="A scene key (the dotted path --set takes) and the values to try, comma "
                   "separated (repeatable; every combination is rendered).")
@click.option("--reference", default="auto", show_default=True,
              metavar="analytic|converged|spectral|PATH",
              help="The exact image to measure against: the analytic ray cast (spheres and "
                   "planes), the converged render, the same scene in 256 wavelengths, or an "
                   "EXR/PNG file. auto = spectral when the study varies render.wavelengths, "
                   "else analytic when the scene allows it, else converged.")
@click.option("--repeat", type=click.IntRange(min=1), default=3, show_default=True,
              help="Timed warm runs per combination (after one warm-up run).")
@click.option("--reference-samples", type=click.IntRange(min=1),
              help="Samples per pixel of the reference (default: each render's own, or many "
                   "more when the study varies render.samples).")
@options.overrides("Override a scene key for every combination (repeatable, before --vary).")
@click.option("--metric", type=click.Choice(METRIC_CHOICES), default="rmse", show_default=True,
              help="The error pareto.png plots against time.")
@click.option("--time", "timing", type=click.Choice(["total", "frame"]), default="total",
              show_default=True, help="The time pareto.png plots: the whole render, or the "
                                      "frame without building the meshes.")
@click.option("--images", is_flag=True, help="Also write every image as an EXR in DIR/images.")
@click.option("--no-plots", is_flag=True, help="Write the tables only.")
@options.threads()
@click.option("-o", "--output", "folder", required=True, type=click.Path(file_okay=False),
              help="Folder for the tables and plots (created when missing).")
@options.quiet("Nothing on stderr but errors and warnings.")
def study(scene, varies, reference, repeat, reference_samples, overrides, metric, timing,
          images, no_plots, threads, folder, quiet):
    """Render every combination of the --vary keys of SCENE, time each and measure its error
    against a reference."""
    from renderer import jit
    from renderer import study as lib, study_report as report

    started = time.perf_counter()

    def progress(message):
        if not quiet:
            click.echo(f"study: {time.perf_counter() - started:7.1f} s  {message}", err=True)

    parsed = lib.parse_varies(varies)
    report.check_output_folder(folder)
    if threads:
        jit.set_threads(threads)
    result = lib.run_study(scene, parsed, reference=reference, repeat=repeat,
                           overrides=overrides, reference_samples=reference_samples,
                           progress=progress,
                           warn=lambda message: click.echo(f"warning: {message}", err=True))
    progress("writing tables" + ("" if no_plots else " and plots"))
    paths = report.write_all(result, folder, metric=metric, plots=not no_plots, images=images,
                          timing=timing)
    click.echo(report.format_table(result))
    progress("wrote " + ", ".join(paths))
    sys.stdout.flush()
