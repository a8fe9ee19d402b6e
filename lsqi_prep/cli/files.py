"""``inspect`` and ``convert``: mode-set files as read, without building anything."""

from __future__ import annotations

import sys

import click
import numpy as np

from ..atomic import atomic_text
from ..readers import formats, read, read_all
from ..readers.csv import write
from ..readers.f06 import PointSetError, read_as_printed
from ._common import dumps, guarded, refuse_overwriting_inputs

#: ``--format``: the registered readers (detected from the extension or content by default).
FORMAT = click.Choice(sorted(formats()))


@click.command()
@click.argument("input", type=click.Path(dir_okay=False))
@click.option("-o", "--output", required=True, help="Output CSV file, or - for stdout.")
@click.option("--subcase", type=int, default=None, help="Subcase, where the file holds several.")
@click.option(
    "--format", "fmt", type=FORMAT, default=None, help="Input format (default: detected)."
)
@guarded
def convert(input, output, subcase, fmt):
    """Write any readable mode set as lsqi-prep CSV, values as read (no normalization)."""
    refuse_overwriting_inputs(output, [input], "-o")
    try:
        ms = read(input, format=fmt, subcase=subcase)
    except PointSetError as e:
        # Nothing joins these modes into one mode set, but each vector can be written as
        # printed (one CSV block per mode, its own points): nothing lost, nothing invented.
        ms = [v for v in read_as_printed(input) if subcase is None or v.subcase == subcase]
        if not ms:
            raise
        click.echo(
            f"lsqi-prep: warning: {e}; writing each vector as printed, with its own points and "
            "no generalized masses (a build refuses this file)",
            err=True,
        )
    if output == "-":
        write(ms, sys.stdout)
        sys.stdout.flush()
    else:
        with atomic_text(output) as f:
            write(ms, f)


def inspect_doc(sets) -> dict:
    """The JSON document of ``inspect``: per subcase, the counts and the mode table."""
    out = {"file": sets[0].provenance.path if sets[0].provenance else None, "subcases": []}
    if sets[0].provenance:
        out["format"] = sets[0].provenance.format
        out["sha256"] = sets[0].provenance.sha256
    for ms in sets:
        comps = sorted({int(c) for c in ms.dofs[:, 1]})
        gm = ms.generalized_mass
        out["subcases"].append(
            {
                "subcase": ms.subcase,
                "modes": ms.n_modes,
                "points": int(ms.point_ids.size),
                "point_types": {t: int(np.sum(ms.point_types == t)) for t in ("G", "S", "E")},
                "dofs": ms.n_dof,
                "components": comps,
                "normalization": ms.normalization,
                "mode_table": [
                    {
                        "mode": int(ms.mode_ids[j]),
                        "eigenvalue": float(ms.eigenvalues[j]),
                        "frequency_hz": float(ms.frequencies_hz[j]),
                        "generalized_mass": None if gm is None else float(gm[j]),
                    }
                    for j in range(ms.n_modes)
                ],
            }
        )
    return out


def inspect_text(doc: dict) -> str:
    lines = [f"{doc['file']}  ({doc.get('format')}, sha256 {doc.get('sha256', '')[:12]})"]
    for sc in doc["subcases"]:
        label = "none" if sc["subcase"] is None else sc["subcase"]
        types = ", ".join(f"{n} {t}" for t, n in sc["point_types"].items() if n)
        lines.append(
            f"subcase {label}: {sc['modes']} modes, {sc['points']} points ({types}), "
            f"{sc['dofs']} DOFs, components {sc['components']}, normalization "
            f"{sc['normalization']}"
        )
        lines.append(f"  {'mode':>6} {'eigenvalue':>14} {'freq [Hz]':>12} {'gen. mass':>12}")
        for row in sc["mode_table"]:
            gm = "-" if row["generalized_mass"] is None else f"{row['generalized_mass']:.6g}"
            lines.append(
                f"  {row['mode']:>6} {row['eigenvalue']:>14.6e} {row['frequency_hz']:>12.5g} "
                f"{gm:>12}"
            )
    return "\n".join(lines)


@click.command()
@click.argument("input", type=click.Path(dir_okay=False))
@click.option("--json", "as_json", is_flag=True, help="One JSON document on stdout.")
@click.option(
    "--format", "fmt", type=FORMAT, default=None, help="Input format (default: detected)."
)
@guarded
def inspect(input, as_json, fmt):
    """Summarize a mode-set file: modes, frequencies, generalized masses, points, subcases."""
    doc = inspect_doc(read_all(input, format=fmt))
    click.echo(dumps(doc, indent=2) if as_json else inspect_text(doc))
