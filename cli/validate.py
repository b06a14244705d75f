"""`shadeline validate SCENE...`: check scene files against the contract without rendering."""
import click

from renderer.errors import ShadelineError


@click.command()
@click.argument("scenes", nargs=-1, required=True, type=click.Path(dir_okay=False))
@click.option("--set", "overrides", multiple=True, metavar="KEY=VALUE",
              help="Override a scene key by its dotted path before validating (repeatable).")
def validate(scenes, overrides):
    """Check SCENES (and the meshes they name); exit 0 when all are valid, else 2."""
    from renderer.scene_file import check_scene, load_scene
    from renderer.pipeline import load_meshes

    from .main import one_line

    problems = 0
    for path in scenes:
        errors = check_scene(path, overrides)
        if not errors:
            # The meshes are part of the scene: load them to find bad files.
            try:
                load_meshes(load_scene(path, overrides))
            except ShadelineError as e:
                errors = [e]
        for e in errors:
            click.echo(f"error: {one_line(str(e))}", err=True)
        problems += len(errors)
    if problems:
        raise click.exceptions.Exit(2)
    if len(scenes) > 1:
        click.echo(f"{len(scenes)} scenes valid", err=True)
