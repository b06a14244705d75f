"""`shadeline cost SCENE`: per effect, the time it costs and how much it changes the image."""
import json

import click

from . import options


@click.command()
@click.argument("scene", type=click.Path(dir_okay=False))
@options.overrides("Override a scene key by its dotted path (repeatable).")
@click.option("--repeat", type=click.IntRange(min=1), default=3, show_default=True,
              help="Timed warm renders per configuration, interleaved across them (the "
                   "median and min – max are reported; telling a cost from noise takes 2 "
                   "or more).")
@click.option("--json", "as_json", is_flag=True, help="Print the rows as JSON instead.")
@options.quiet("No progress on stderr.")
def cost(scene, overrides, repeat, as_json, quiet):
    """Render SCENE with each of its effects removed in turn."""
    from renderer import load_scene
    from renderer.cost import measure, table

    def progress(what):
        if not quiet:
            click.echo(f"shadeline cost: rendering {what}", err=True)

    rows = measure(load_scene(scene, overrides), repeat=repeat, progress=progress)
    click.echo(json.dumps(rows, indent=2) if as_json else table(rows))
