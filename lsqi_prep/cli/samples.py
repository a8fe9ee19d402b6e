"""``samples``: regenerate the bundled sample model set, or write a dispersed one."""

from __future__ import annotations

import click

from ._common import guarded


@click.command()
@click.argument("directory", type=click.Path(file_okay=False))
@click.option(
    "--dispersions",
    type=click.IntRange(min=1),
    default=None,
    metavar="N",
    help="Write the nominal vehicle and N seeded dispersions of mass (+-5 %) and stiffness "
    "(+-3 %) per element group, with a dispersed manifest, instead of the sample set.",
)
@click.option("--seed", type=click.IntRange(min=0), default=None, help="With --dispersions.")
@guarded
def samples(directory, dispersions, seed):
    """Regenerate the bundled sample model set into DIRECTORY (or a dispersed set)."""
    if dispersions is None:
        if seed is not None:
            raise click.UsageError("--seed: only with --dispersions")
        from ..samples.generate import generate

        paths = generate(directory)
    else:
        from ..samples.dispersed import SEED, generate_dispersions

        paths = generate_dispersions(directory, dispersions, SEED if seed is None else seed)
    click.echo(f"wrote {len(paths)} files to {directory}")
