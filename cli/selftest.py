"""`shadeline selftest`: run a fast subset of the hard cases on this machine (renderer.selftest)."""
import time

import click


@click.command()
@click.option("--json", "json_path", type=click.Path(dir_okay=False),
              help="Also write the results (each case's figure and seconds, the machine) "
                   "to this JSON file.")
def selftest(json_path):
    """Check coverage, clipping, interpolation, shading and determinism on this machine:
    a table of case, result and the figure measured; exit 0 when all pass, 1 otherwise."""
    from renderer import selftest as cases

    started = time.perf_counter()
    if json_path is not None:
        cases.check_json_path(json_path)
    results = cases.run()
    click.echo(cases.format_table(results))
    if json_path is not None:
        cases.write_json(json_path, cases.as_json(results, time.perf_counter() - started))
    if not all(r.passed for r in results):
        raise click.exceptions.Exit(1)
