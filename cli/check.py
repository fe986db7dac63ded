"""``chipload check FILE``: import through build123d and cadquery and compare."""
from __future__ import annotations

import click


@click.command("check")
@click.argument("file", type=click.Path(dir_okay=True, path_type=str))
@click.option("--json", "as_json", is_flag=True,
              help="Print one JSON object (the info keys plus agree, disagreements and libraries) "
                   "instead of a table.")
def command(file, as_json):
    """Import a CAD file through build123d and cadquery and compare the two.

    FILE is a .step/.stp, .iges/.igs or .brep file. Each library imports it independently
    (OCCT's global unit and message settings are reset between the two) and both results
    are measured the same exact way; counts, volume and area (1e-6 relative), box (1e-6 mm),
    validity and surface types are compared field by field. The figures shown are those of
    the build123d import; on a machine with an idle CPU the cadquery import of a large
    file runs in a forked process alongside, otherwise what both imports produced
    identically (same OCCT content) is measured once. Set CHIPLOAD_CHECK_SERIAL=1 to never
    fork. Exit 0 when both agree and the shape is valid, 1 when they disagree, the shape is
    invalid or the file cannot be read, 2 on usage errors.
    """
    from cli.common import emit_json
    from exchange.crosscheck import crosscheck, report

    rep = report(crosscheck(file))
    if as_json:
        emit_json(rep)
    else:
        from cli._exchange_view import check_table, echo_lines

        echo_lines(check_table(rep))
    click.get_current_context().exit(0 if rep["agree"] and rep["valid"] else 1)
