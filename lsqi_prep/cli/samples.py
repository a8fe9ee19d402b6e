"""``samples``: regenerate the bundled sample model set."""

from __future__ import annotations

import click

from ..samples.generate import generate
from ._common import guarded


@click.command()
@click.argument("directory", type=click.Path(file_okay=False))
@guarded
def samples(directory):
    """Regenerate the bundled sample model set into DIRECTORY."""
    paths = generate(directory)
    click.echo(f"wrote {len(paths)} files to {directory}")
