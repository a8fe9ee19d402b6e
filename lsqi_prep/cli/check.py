"""``check``: the CI gate over mode-set files, model sets and tables."""

from __future__ import annotations

import sys

import click

from ..atomic import atomic_path, atomic_text
from ..check import run_checks
from ..manifest import load_manifest
from ..plotting import png_path
from ._common import guarded, refuse_overwriting_inputs, set_progress


@click.command()
@click.argument("files", nargs=-1, type=click.Path(dir_okay=False))
@click.option(
    "--manifest",
    type=click.Path(dir_okay=False),
    default=None,
    help="Check the manifest's models as a model set (and their sources as files).",
)
@click.option(
    "--config",
    type=click.Path(dir_okay=False),
    default=None,
    help="Thresholds (YAML; default: the documented defaults).",
)
@click.option("--json", "as_json", is_flag=True, help="One JSON document on stdout.")
@click.option(
    "--junit",
    type=click.Path(dir_okay=False),
    default=None,
    help="Also write JUnit XML (one test case per file and check) to this file (- for stdout).",
)
@click.option(
    "--plot",
    type=click.Path(dir_okay=False),
    default=None,
    metavar="PNG",
    help="Dispersed manifest: a PNG (the name must end in .png) of frequency against flight "
    "time per mode, numbered as the report numbers them, with the dispersion band, the mode "
    "swaps and the events (needs matplotlib).",
)
@click.option(
    "--progress/--no-progress",
    default=None,
    help="Dispersed manifest: progress on stderr as its dispersions are read (default: a bar "
    "when stderr is a terminal, else none; --progress: plain periodic lines otherwise).",
)
@click.option(
    "--jobs",
    "-j",
    type=click.IntRange(min=1),
    default=None,
    help="Dispersed manifest: worker processes that read and compare the dispersions "
    "(default 1: this process; each worker first reads the nominal, so more pay off on "
    "large sets).",
)
@click.option(
    "--scheduler",
    default=None,
    metavar="ADDRESS",
    help="Dispersed manifest: read and compare the dispersions on this Dask cluster.",
)
@click.option("--strict", is_flag=True, help="Warnings fail the check too.")
@click.option("--quiet", "-q", is_flag=True, help="Leave info findings out of the text report.")
@guarded
def check(files, manifest, config, as_json, junit, plot, progress, jobs, scheduler, strict, quiet):
    """Check mode-set files, tables and model sets; never changes them.

    Exit status: 0 no errors, 1 errors found (or warnings, with --strict), 2 bad usage or
    unreadable input.  Finding codes: schemas/check-codes.md.
    """
    if plot is not None:
        png_path(plot)  # before any work: the plot is a PNG
    man = None if manifest is None else load_manifest(manifest)
    inputs = list(files) + ([] if config is None else [config])
    refuse_overwriting_inputs(junit, inputs + list(man.inputs() if man else ()), "--junit")
    refuse_overwriting_inputs(plot, inputs + list(man.inputs() if man else ()), "--plot")
    if plot is not None and (man is None or man.dispersions is None):
        raise click.UsageError("--plot: only with a dispersed --manifest")
    dispersed = man is not None and man.dispersions is not None
    if not dispersed and (jobs is not None or scheduler is not None):
        raise click.UsageError("--jobs, --scheduler: only with a dispersed --manifest")
    terminal = sys.stderr.isatty()
    show = dispersed and progress is not False and (progress or terminal)
    engine = None
    if dispersed:
        from ..dispersions.engines import make_engine

        engine = make_engine(1 if jobs is None and scheduler is None else jobs, scheduler)
    shown = set_progress(terminal) if show else None
    try:
        report = run_checks(files, manifest=man, config=config, progress=shown, engine=engine)
    finally:
        if shown is not None:
            shown.close()
        if engine is not None:
            engine.close()
    if plot is not None:
        from ..check.dispersion_plot import plot_dispersions  # imports matplotlib

        with atomic_path(plot, suffix=".png") as tmp:
            plot_dispersions(report.dispersions, tmp)
    if junit == "-":
        click.echo(report.junit(strict=strict))
    elif junit is not None:
        with atomic_text(junit) as f:
            f.write(report.junit(strict=strict))
    if as_json:
        click.echo(report.json(strict=strict))
    else:
        click.echo(report.text(strict=strict, show_info=not quiet))
    sys.exit(report.exit_code(strict=strict))
