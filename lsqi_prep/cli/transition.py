"""``transition``: carry one elastic state across a switch, JSON in and out."""

from __future__ import annotations

import json
import sys

import click
import numpy as np

from ..errors import ReadError
from ..runtime import METHODS, load
from ..textio import read_text
from ._common import guarded


def read_state(state: str) -> tuple[np.ndarray, np.ndarray]:
    """``(eta, eta_dot)`` from a JSON object in the file ``state`` (``-``: stdin)."""
    name = "<stdin>" if state == "-" else state
    text = sys.stdin.read() if state == "-" else read_text(state, "state file")
    try:
        doc = json.loads(text)
    except json.JSONDecodeError as e:
        raise ReadError(
            f"expected JSON, found invalid text ({e.msg})", path=name, line=e.lineno
        ) from None
    if not isinstance(doc, dict) or "eta" not in doc or "eta_dot" not in doc:
        raise ReadError('expected an object with keys "eta" and "eta_dot"', path=name)
    try:
        return np.asarray(doc["eta"], dtype=float), np.asarray(doc["eta_dot"], dtype=float)
    except (TypeError, ValueError):
        raise ReadError('"eta" and "eta_dot": expected lists of numbers', path=name) from None


@click.command()
@click.argument("table", type=click.Path(dir_okay=False))
@click.option("--from", "src", required=True, help="Source model name.")
@click.option("--to", "dst", required=True, help="Target model name.")
@click.option("--method", default="lsqi", type=click.Choice(METHODS))
@click.option(
    "--energy-retention",
    type=float,
    default=None,
    help="Fraction of energy kept (default: the manifest's plan, else 1).",
)
@click.option("--state", default="-", help='JSON {"eta": [...], "eta_dot": [...]}; - for stdin.')
@guarded
def transition(table, src, dst, method, energy_retention, state):
    """Carry an elastic state from one model to another; JSON on stdout."""
    eta, eta_dot = read_state(state)
    tr = load(table).transition(src, dst, method=method, energy_retention=energy_retention)
    res = tr.apply(eta, eta_dot)
    doc = {
        "from": src,
        "to": dst,
        "method": method,
        "energy_retention": list(tr.energy_retention),
        "mode_ids": tr.target.mode_ids.tolist(),
        "eta": res.eta.tolist(),
        "eta_dot": res.eta_dot.tolist(),
        "diagnostics": {
            k: (v if not isinstance(v, float) or np.isfinite(v) else None)
            for k, v in res.diagnostics.as_dict().items()
        },
    }
    click.echo(json.dumps(doc, indent=2))
