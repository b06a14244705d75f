"""`shadeline explain SCENE`: the illumination equation the scene evaluates."""
import click

from . import options


@click.command()
@click.argument("scene", type=click.Path(dir_okay=False))
@options.overrides("Override a scene key by its dotted path (repeatable).")
@click.option("--frame", type=int, metavar="N",
              help="Explain the scene of animation frame N (default: the animation's first).")
def explain(scene, overrides, frame):
    """Print the equation with every default filled in and only the terms that are on, and
    which lights and materials turn each on; with [animation], each track's value at the
    frame."""
    from renderer import load_scene
    from renderer.explain import explain as report
    click.echo(report(load_scene(scene, overrides, frame)))
