"""`shadeline explain SCENE`: the illumination equation the scene evaluates."""
import click


@click.command()
@click.argument("scene", type=click.Path(dir_okay=False))
@click.option("--set", "overrides", multiple=True, metavar="KEY=VALUE",
              help="Override a scene key by its dotted path (repeatable).")
def explain(scene, overrides):
    """Print the equation with every default filled in and only the terms that are on, and
    which lights and materials turn each on."""
    from renderer import load_scene
    from renderer.explain import explain as report
    click.echo(report(load_scene(scene, overrides)))
