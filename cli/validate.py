"""`shadeline validate SCENE...`: check scene files against the contract without rendering.

Every check `render` makes before rendering is made here too (`pipeline.preflight`: the
region lies in the image, the frame fits in memory in one piece or in bands, and with -o the
image can be written, in parts when it is banded), with the same options."""
import click

from renderer.errors import ShadelineError

from .render import AOVS, region_option, size_option


@click.command()
@click.argument("scenes", nargs=-1, required=True, type=click.Path(dir_okay=False))
@click.option("--set", "overrides", multiple=True, metavar="KEY=VALUE",
              help="Override a scene key by its dotted path before validating (repeatable).")
@click.option("--width", type=click.IntRange(min=1), help="Check with this [render] width.")
@click.option("--height", type=click.IntRange(min=1), help="Check with this [render] height.")
@click.option("--samples", type=click.IntRange(min=1), help="Check with these [render] samples.")
@click.option("--aov", "aovs", multiple=True, type=AOVS,
              help="Check the memory with this extra channel set (repeatable).")
@click.option("-o", "--output", type=click.Path(dir_okay=False),
              help="Also check that this image path can be written (as render would).")
@click.option("--bits", type=click.Choice(["8", "16"]), default="8", show_default=True,
              help="With -o: the integer depth to check the format for.")
@click.option("--half", is_flag=True, help="With -o: check the format takes half floats.")
@click.option("--region", callback=lambda c, p, v: region_option(v), metavar="X0,Y0,X1,Y1",
              help="Check this part of the image (as render --region would).")
@click.option("--max-memory", callback=lambda c, p, v: size_option(v), metavar="SIZE",
              help="Check within this budget for the frame buffers (as render would: in "
                   "bands, and with -o in a format that takes them).")
def validate(scenes, overrides, width, height, samples, aovs, output, bits, half, region,
             max_memory):
    """Check SCENES (and the meshes they name) as render would before rendering; exit 0
    when all are valid, else 2."""
    from renderer.pipeline import check_meshes, preflight
    from renderer.scene_file import check_scene, load_scene

    from .main import one_line

    overrides = list(overrides) + [f"render.{k}={v}" for k, v in
                                   (("width", width), ("height", height), ("samples", samples))
                                   if v is not None]
    problems = 0
    for path in scenes:
        errors = check_scene(path, overrides)
        if not errors:
            scene = load_scene(path, overrides)
            # What render checks before rendering, then the meshes (part of the scene).
            for check in (lambda: preflight(scene, tuple(dict.fromkeys(aovs)), output,
                                            bits=int(bits), half=half, region=region,
                                            max_memory=max_memory),
                          lambda: check_meshes(scene)):
                try:
                    check()
                except ShadelineError as e:
                    errors.append(e)
        for e in errors:
            click.echo(f"error: {one_line(str(e))}", err=True)
        problems += len(errors)
    if problems:
        raise click.exceptions.Exit(2)
    if len(scenes) > 1:
        click.echo(f"{len(scenes)} scenes valid", err=True)
