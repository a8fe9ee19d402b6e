"""``inspect`` and ``convert``: mode-set files as read, without building anything."""

from __future__ import annotations

import sys

import click
import numpy as np

from ..atomic import atomic_text
from ..errors import BucklingError
from ..readers import describe, f06, formats, pick_subcase, read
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
    except BucklingError as e:
        # Written as read, but said plainly: the eigenvalue column holds load factors.
        ms = pick_subcase(f06.read(input, buckling=True), subcase, input)
        click.echo(
            f"lsqi-prep: warning: {e}; writing them with the load factors in the eigenvalue column",
            err=True,
        )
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


def _num(x) -> float | None:
    """A JSON number: None for NaN (not printed, or printed as 0.0 next to a vector)."""
    x = float(x)
    return x if np.isfinite(x) else None


def inspect_doc(found) -> dict:
    """The JSON document of ``inspect``: what the file holds (``kind``), per subcase the counts
    and the mode table, and every eigenvalue table as printed."""
    out = {"file": found.path, "format": found.format, "sha256": found.sha256}
    out["kind"] = found.kind
    if found.note:
        out["note"] = found.note
    if found.geometry is not None:
        out["geometry"] = {
            "grids": int(found.geometry.point_ids.size),
            "frames": len(found.geometry.frames) - 1,
        }
    out["subcases"] = []
    for ms in found.sets:
        comps = sorted({int(c) for c in ms.dofs[:, 1]})
        gm = ms.generalized_mass
        if found.kind == "buckling":
            table = [
                {
                    "mode": int(ms.mode_ids[j]),
                    "load_factor": float(ms.eigenvalues[j]),
                    "generalized_mass": None if gm is None else _num(gm[j]),
                }
                for j in range(ms.n_modes)
            ]
        else:
            table = [
                {
                    "mode": int(ms.mode_ids[j]),
                    "eigenvalue": float(ms.eigenvalues[j]),
                    "frequency_hz": float(ms.frequencies_hz[j]),
                    "generalized_mass": None if gm is None else _num(gm[j]),
                }
                for j in range(ms.n_modes)
            ]
        out["subcases"].append(
            {
                "subcase": ms.subcase,
                "modes": ms.n_modes,
                "points": int(ms.point_ids.size),
                "point_types": {t: int(np.sum(ms.point_types == t)) for t in ("G", "S", "E")},
                "dofs": ms.n_dof,
                "components": comps,
                "normalization": ms.normalization,
                "mode_table": table,
            }
        )
    out["eigenvalue_tables"] = [_table_doc(t) for t in found.tables]
    return out


def _table_doc(t) -> dict:
    columns = {
        "eigenvalue": t.eigenvalues,
        "radians": getattr(t, "radians", None),
        "cycles": getattr(t, "cycles", None),
        "generalized_mass": t.generalized_mass,
        "generalized_stiffness": t.generalized_stiffness,
    }
    order = getattr(t, "extraction_order", None)
    rows = []
    for i, m in enumerate(t.mode_ids.tolist()):
        row = {"mode": m, "order": None if order is None else int(order[i])}
        row.update({k: None if v is None else _num(v[i]) for k, v in columns.items()})
        rows.append(row)
    doc = {"subcase": t.subcase, "line": getattr(t, "line", None)}
    if getattr(t, "subtitle", None):
        doc["subtitle"] = t.subtitle
    if getattr(t, "buckling", False):
        doc["buckling"] = True
    doc["rows"] = rows
    return doc


def _g(x) -> str:
    return "-" if x is None else f"{x:.6g}"


def inspect_text(doc: dict) -> str:
    lines = [f"{doc['file']}  ({doc.get('format')}, sha256 {doc.get('sha256', '')[:12]})"]
    if doc.get("note"):
        lines.append(doc["note"])
    buckling = doc["kind"] == "buckling"
    for sc in doc["subcases"]:
        label = "none" if sc["subcase"] is None else sc["subcase"]
        types = ", ".join(f"{n} {t}" for t, n in sc["point_types"].items() if n)
        lines.append(
            f"subcase {label}: {sc['modes']} modes, {sc['points']} points ({types}), "
            f"{sc['dofs']} DOFs, components {sc['components']}, normalization "
            f"{sc['normalization']}"
        )
        if buckling:
            lines.append(f"  {'mode':>6} {'load factor':>14} {'gen. mass':>12}")
            for row in sc["mode_table"]:
                gm = _g(row["generalized_mass"])
                lines.append(f"  {row['mode']:>6} {row['load_factor']:>14.6e} {gm:>12}")
            continue
        lines.append(f"  {'mode':>6} {'eigenvalue':>14} {'freq [Hz]':>12} {'gen. mass':>12}")
        for row in sc["mode_table"]:
            gm = _g(row["generalized_mass"])
            lines.append(
                f"  {row['mode']:>6} {row['eigenvalue']:>14.6e} {row['frequency_hz']:>12.5g} "
                f"{gm:>12}"
            )
    if doc["kind"] == "eigenvalues":
        for k, t in enumerate(doc["eigenvalue_tables"], start=1):
            label = "none" if t["subcase"] is None else t["subcase"]
            sub = f", {t['subtitle']}" if t.get("subtitle") else ""
            lines.append(
                f"eigenvalue table {k} (line {t['line']}, subcase {label}{sub}): "
                f"{len(t['rows'])} rows"
            )
            lines.append(f"  {'mode':>6} {'eigenvalue':>14} {'freq [Hz]':>12} {'gen. mass':>12}")
            for row in t["rows"]:
                ev = "-" if row["eigenvalue"] is None else f"{row['eigenvalue']:.6e}"
                lines.append(
                    f"  {row['mode']:>6} {ev:>14} {_g(row['cycles']):>12} "
                    f"{_g(row['generalized_mass']):>12}"
                )
    elif doc["eigenvalue_tables"]:
        at = ", ".join(str(t["line"]) for t in doc["eigenvalue_tables"])
        lines.append(f"eigenvalue tables: {len(doc['eigenvalue_tables'])} (line {at})")
    return "\n".join(lines)


@click.command()
@click.argument("input", type=click.Path(dir_okay=False))
@click.option("--json", "as_json", is_flag=True, help="One JSON document on stdout.")
@click.option(
    "--format", "fmt", type=FORMAT, default=None, help="Input format (default: detected)."
)
@guarded
def inspect(input, as_json, fmt):
    """Summarize a file: what it holds (mode sets, buckling vectors, eigenvalue tables only,
    bulk data), modes, frequencies, generalized masses, points, subcases, eigenvalue tables."""
    doc = inspect_doc(describe(input, format=fmt))
    click.echo(dumps(doc, indent=True) if as_json else inspect_text(doc))
