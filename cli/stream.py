"""`chipload stream` (placeholder until its issue lands)."""
import click


@click.command("stream", context_settings={"ignore_unknown_options": True})
@click.argument("args", nargs=-1, type=click.UNPROCESSED)
def command(args):
    """Not built yet."""
    raise click.ClickException("'chipload stream' is not built yet")
