"""`chipload demo` (placeholder until its issue lands)."""
import click


@click.command("demo", context_settings={"ignore_unknown_options": True})
@click.argument("args", nargs=-1, type=click.UNPROCESSED)
def command(args):
    """Not built yet."""
    raise click.ClickException("'chipload demo' is not built yet")
