"""`chipload offset` (placeholder until its issue lands)."""
import click


@click.command("offset", context_settings={"ignore_unknown_options": True})
@click.argument("args", nargs=-1, type=click.UNPROCESSED)
def command(args):
    """Not built yet."""
    raise click.ClickException("'chipload offset' is not built yet")
