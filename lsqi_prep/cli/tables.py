"""``build`` and ``validate``: write a lookup table from a manifest, and check one.

The build's modules (numpy, h5py) are imported when a command runs: a dispersed build starts
its workers first, before this process parses the manifest, so that they import them while
this process does.
"""

from __future__ import annotations

import re
import sys
import time
from pathlib import Path

import click

from ..atomic import output_lock
from ..errors import ManifestError
from ..textio import read_text
from ._common import (
    EXIT_FINDINGS,
    EXIT_OK,
    dumps,
    guarded,
    progress_printer,
    refuse_overwriting_inputs,
    refuse_stdout,
    set_progress,
)


def build_text(summary) -> str:
    """What ``build`` prints: the table written, one line per model and transition."""
    lines = [
        f"wrote {summary.output}: {len(summary.models)} models, "
        f"{len(summary.transitions)} transitions in {summary.seconds:.2f} s",
        f"  {'model':<12} {'time':>7} {'modes':>5} {'DOFs':>5} "
        f"{'cond(A)':>10} {'f1 [Hz]':>8} {'fk [Hz]':>8}",
    ]
    for m in summary.models:
        lines.append(
            f"  {m['name']:<12} {m['time']:>7.1f} {m['modes']:>5} {m['dofs']:>5} "
            f"{m['cond_A']:>10.3g} {m['f_first']:>8.3f} {m['f_last']:>8.3f}"
        )
    if len(summary.segments) > 1:
        for seg in summary.segments:
            span = f"{seg['models'][0]}..{seg['models'][-1]}"
            where = "" if seg["name"] == span else f" ({span})"
            event = f", after {seg['event']}" if seg["event"] else ""
            lines.append(f"  segment {seg['name']}{where}{event}")
    for m in summary.models:
        if m["left_out"]:
            shown = ", ".join(
                f"{x['mode']} ({x['frequency_hz']:.3g} Hz, share {x['share']:.2f})"
                for x in m["left_out"]
            )
            lines.append(
                f"  model {m['name']}: left out mode(s) the fit components do not observe: {shown}"
            )
    for t in summary.transitions:
        lines.append(f"  transition {t[0]} -> {t[1]}  energy retention V {t[2]:g}, T {t[3]:g}")
    lines.extend(f"  warning: {w}" for w in summary.warnings)
    return "\n".join(lines)


def set_text(summary) -> str:
    """What ``build`` prints for a dispersed set: the counts, the gridpoints, each failure."""
    res = summary.results
    ok = sum(r.status == "ok" for r in res)
    lines = [
        f"wrote {summary.index} for {len(res)} dispersion{'s' * (len(res) != 1)} in "
        f"{summary.seconds:.2f} s "
        f"({summary.engine}, {summary.workers} worker{'s' * (summary.workers != 1)}): "
        f"{ok} ok ({summary.skipped} kept from an earlier build), {len(summary.failed)} failed"
    ]
    g = summary.gridpoints
    if g["selection"] == "joint":
        if summary.gridpoints_kept:
            lines.append(
                "  gridpoints: the earlier build's joint choice, kept: its sample's inputs are "
                "unchanged"
            )
        for group in g["groups"]:
            where = "" if len(g["groups"]) == 1 else f" for {group['name']}"
            lines.append(
                f"  gridpoints{where}: chosen jointly over {len(g['over'])} dispersion(s): "
                f"{len(group['ids'])} points, worst condition number {group['worst_cond']:.4g}"
            )
    else:
        how = (
            "the manifest's, the same in every dispersion"
            if g["selection"] == "explicit"
            else f"{g['method']}, chosen per dispersion"
        )
        lines.append(f"  gridpoints: {how}")
    warned = sum(r.findings for r in res)
    if warned:
        lines.append(f"  {warned} warning(s) in the tables (index.json: findings)")
    lines.extend(f"  failed: dispersion {r.dispersion}: {r.message}" for r in summary.failed)
    lines.extend(f"  note: {n}" for n in summary.notes)
    return "\n".join(lines)


@click.command()
@click.argument("manifest", type=click.Path(dir_okay=False))
@click.option(
    "-o",
    "--output",
    required=True,
    type=click.Path(),
    help="The HDF5 table to write (atomically); for a dispersed manifest, the folder of "
    "the tables and index.json.",
)
@click.option(
    "--progress/--no-progress",
    default=None,
    help="Progress on stderr (default: a bar when stderr is a terminal; for a dispersed set "
    "plain periodic lines otherwise).",
)
@click.option("--quiet", "-q", is_flag=True, help="No progress at all.")
@click.option(
    "--jobs",
    "-j",
    type=click.IntRange(min=1),
    default=None,
    help="Dispersed set: worker processes (default: the cores available).",
)
@click.option(
    "--scheduler",
    default=None,
    metavar="ADDRESS",
    help="Dispersed set: run on the Dask cluster of this scheduler (e.g. tcp://host:8786; "
    "needs pip install 'lsqi-prep[dask]').",
)
@click.option(
    "--resume",
    is_flag=True,
    help="Dispersed set: keep the tables of an earlier build that validate and whose "
    "inputs and manifest are unchanged (by digest).",
)
@guarded
def build(manifest, output, progress, quiet, jobs, scheduler, resume):
    """Build the HDF5 lookup table from a YAML manifest (one per dispersion of a dispersed
    manifest, with OUTPUT/index.json; exit 1 when a dispersion failed)."""
    refuse_stdout(output, "-o", "the table")
    text = read_text(manifest, "manifest", ManifestError)
    engine = None
    if _DISPERSED.search(text):
        from ..dispersions.engines import make_engine

        # The engine first: its workers start (and import the build's modules) while this
        # process parses the manifest and imports them too.  A manifest that turns out not
        # to be dispersed, or not valid, closes it again.
        engine = make_engine(jobs, scheduler)
    try:
        _build(text, manifest, output, progress, quiet, jobs, scheduler, resume, engine)
    finally:
        if engine is not None:
            engine.close()


#: A top-level ``dispersions:`` key in block style, the way manifests write it: a quick look
#: at the text, before it is parsed, to start a dispersed build's workers early (a manifest
#: that spells it otherwise starts them after parsing).
_DISPERSED = re.compile(r"""^(dispersions|'dispersions'|"dispersions")[ \t]*:""", re.M)


def _build(text, manifest, output, progress, quiet, jobs, scheduler, resume, engine):
    from ..manifest import load_manifest

    man = load_manifest(manifest, text=text)
    terminal = sys.stderr.isatty()
    if man.dispersions is None:
        given = [o for o, v in (("--jobs", jobs), ("--scheduler", scheduler)) if v is not None]
        if given or resume:
            raise click.UsageError(
                f"{', '.join(given + ['--resume'] * resume)}: only for a manifest with "
                f"'dispersions' ({manifest} builds one table)"
            )
        refuse_overwriting_inputs(output, man.inputs(), "-o")
        from ..build import build_table

        show = terminal if progress is None else progress
        with output_lock(output):  # a second build of this output is refused, not raced
            summary = build_table(
                man, output, progress=progress_printer() if show and not quiet else None
            )
        click.echo(build_text(summary))
        return
    if Path(output).exists() and not Path(output).is_dir():
        raise click.UsageError(
            f"-o: a dispersed manifest writes a folder (its tables and index.json); "
            f"{output} is a file"
        )
    own = engine is None  # else the caller started it early, and closes it
    if own:
        from ..dispersions.engines import make_engine

        engine = make_engine(jobs, scheduler)
    started = time.time()
    show = not quiet and (progress is None or progress)
    shown = set_progress(terminal and progress is not False) if show else None
    try:
        from ..dispersions.batch import build_set

        summary = build_set(man, output, engine, resume=resume, progress=shown)
    except KeyboardInterrupt:
        index = Path(output) / "index.json"
        if index.is_file() and index.stat().st_mtime >= started - 1.0:
            click.echo(
                f"build: interrupted; {index} records what was built (--resume builds the rest)",
                err=True,
            )
        raise
    finally:
        if shown is not None:
            shown.close()
        if own:
            engine.close()
    click.echo(set_text(summary))
    sys.exit(EXIT_FINDINGS if summary.failed else EXIT_OK)


@click.command()
@click.argument("table", type=click.Path(dir_okay=False))
@click.option("--json", "as_json", is_flag=True, help="Findings as one JSON document.")
@guarded
def validate(table, as_json):
    """Check a table: schema, checksums, factor identities (exit 1 on findings)."""
    from ..table import validate_table

    findings = validate_table(table)
    errors = [f for f in findings if f.severity == "error"]
    if as_json:
        doc = {"file": table, "valid": not errors, "findings": [f.as_dict() for f in findings]}
        click.echo(dumps(doc, indent=True))
    else:
        for f in findings:
            click.echo(f"{table}: {f.severity}: {f.code}: {f.path}: {f.message}")
        click.echo(
            f"{table}: {'valid' if not errors else 'INVALID'} "
            f"({len(errors)} error(s), {len(findings) - len(errors)} other finding(s))"
        )
    sys.exit(EXIT_FINDINGS if errors else EXIT_OK)
