"""``build`` and ``validate``: write a lookup table from a manifest, and check one."""

from __future__ import annotations

import sys

import click

from ..build import build_table
from ..manifest import load_manifest
from ..validate import validate_file
from ._common import (
    EXIT_FINDINGS,
    EXIT_OK,
    dumps,
    guarded,
    refuse_overwriting_inputs,
    refuse_stdout,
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
    for t in summary.transitions:
        lines.append(f"  transition {t[0]} -> {t[1]}  energy retention V {t[2]:g}, T {t[3]:g}")
    lines.extend(f"  warning: {w}" for w in summary.warnings)
    return "\n".join(lines)


def progress_printer():
    """``report(i, n, what)`` printing ``[i/n] what`` on one refreshed stderr line."""

    def report(i, n, what):
        click.echo(f"\r[{i}/{n}] {what}\033[K", err=True, nl=(i == n))

    return report


@click.command()
@click.argument("manifest", type=click.Path(dir_okay=False))
@click.option(
    "-o",
    "--output",
    required=True,
    type=click.Path(dir_okay=False),
    help="The HDF5 table to write (atomically).",
)
@click.option(
    "--progress/--no-progress",
    default=None,
    help="Progress on stderr (default: only when stderr is a terminal).",
)
@guarded
def build(manifest, output, progress):
    """Build the HDF5 lookup table from a YAML manifest."""
    if progress is None:
        progress = sys.stderr.isatty()
    refuse_stdout(output, "-o", "the table")
    man = load_manifest(manifest)
    refuse_overwriting_inputs(output, man.inputs(), "-o")
    summary = build_table(man, output, progress=progress_printer() if progress else None)
    click.echo(build_text(summary))


@click.command()
@click.argument("table", type=click.Path(dir_okay=False))
@click.option("--json", "as_json", is_flag=True, help="Findings as one JSON document.")
@guarded
def validate(table, as_json):
    """Check a table: schema, checksums, factor identities (exit 1 on findings)."""
    findings = validate_file(table)
    errors = [f for f in findings if f.severity == "error"]
    if as_json:
        doc = {"file": table, "valid": not errors, "findings": [f.as_dict() for f in findings]}
        click.echo(dumps(doc, indent=2))
    else:
        for f in findings:
            click.echo(f"{table}: {f.severity}: {f.code}: {f.message}")
        click.echo(
            f"{table}: {'valid' if not errors else 'INVALID'} "
            f"({len(errors)} error(s), {len(findings) - len(errors)} other finding(s))"
        )
    sys.exit(EXIT_FINDINGS if errors else EXIT_OK)
