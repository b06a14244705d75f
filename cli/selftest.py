"""`shadeline selftest`: run a fast subset of the hard cases on this machine (renderer.selftest)."""
import click


@click.command()
def selftest():
    """Check coverage, clipping, interpolation, shading and determinism on this machine:
    a table of case, result and the figure measured; exit 0 when all pass, 1 otherwise."""
    from renderer import selftest as cases

    results = cases.run()
    click.echo(cases.format_table(results))
    if not all(r.passed for r in results):
        raise click.exceptions.Exit(1)
