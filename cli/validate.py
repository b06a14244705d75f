"""`shadeline validate SCENE...`: check scene files against the contract without rendering.

Every check `render` makes before rendering is made here too, with the same options: every
frame of the scene's [animation] (or of --frames), its meshes, the frame's memory, and with
-o the output names (the pattern) and whether each image can be written."""
import click

from renderer.errors import ShadelineError

from . import options


@click.command()
@click.argument("scenes", nargs=-1, required=True, type=click.Path(dir_okay=False))
@options.overrides("Override a scene key by its dotted path before validating (repeatable).")
@options.size_and_samples("Check with this")
@options.aovs("Check the memory with this extra channel set (repeatable).")
@options.frames("Check these frames: 7, 1-48, 1-48:4 or a comma list (default: the scene's "
                "[animation] start-end).")
@click.option("-o", "--output", metavar="PATH|PATTERN",
              help="Also check that these images can be written (as render would).")
@options.bits("With -o: the integer depth to check the format for.")
@options.half("With -o: check the format takes half floats.")
def validate(scenes, overrides, width, height, samples, aovs, frames, output, bits, half):
    """Check SCENES (and the meshes they name) as render would before rendering; exit 0
    when all are valid, else 2."""
    from renderer import batch
    from renderer.frames import parse_frames
    from renderer.pipeline import check_meshes, preflight
    from renderer.render_file import ImageOptions, scene_overrides
    from renderer.scene_file import read_scene

    from .main import one_line

    overrides = scene_overrides(overrides, width, height, samples)
    wanted = None if frames is None else parse_frames(frames)
    image_options = ImageOptions(bits=int(bits), half=half, aovs=aovs)
    problems = 0
    for path in scenes:
        source = read_scene(path, overrides)
        errors = source.check(wanted)
        if not errors:
            # What render checks before rendering (each frame's memory), then the meshes.
            for frame in (source.frames if wanted is None else wanted):
                try:
                    preflight(source.scene(frame), image_options.aovs)
                except ShadelineError as e:
                    errors.append(e)
                    break
                if not source.animated:
                    break
            try:
                check_meshes(source.scene(None if wanted is None else wanted[0]))
            except ShadelineError as e:
                errors.append(e)
        for e in errors:
            click.echo(f"error: {one_line(str(e))}", err=True)
        problems += len(errors)
    if not problems and output is not None:
        # The names and the outputs, as render plans them.
        try:
            batch.plan(list(scenes), image_options, overrides=overrides, frames=frames,
                       pattern=output)
        except ShadelineError as e:
            click.echo(f"error: {one_line(str(e))}", err=True)
            problems += 1
    if problems:
        raise click.exceptions.Exit(2)
    if len(scenes) > 1:
        click.echo(f"{len(scenes)} scenes valid", err=True)
