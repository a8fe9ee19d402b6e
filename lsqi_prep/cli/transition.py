"""``transition``: carry one elastic state across a switch, JSON in and out."""

from __future__ import annotations

import json
import math
import sys

import click
import numpy as np

from ..errors import ReadError
from ..runtime import METHODS, load
from ..textio import read_text
from ._common import dumps, guarded


def _reject_constant(token: str):
    raise ValueError(token)


def parse_state(text: str, name: str) -> tuple[np.ndarray, np.ndarray]:
    """``(eta, eta_dot)`` from a JSON object ``{"eta": [...], "eta_dot": [...]}``.

    Raises
    ------
    ReadError
        Naming ``name``, the key and the index of anything that is not a finite number
        (``NaN``, ``Infinity``, ``1e400``, ``true``, a string), or text that is not JSON.
    """
    try:
        doc = json.loads(text, parse_constant=_reject_constant)
    except json.JSONDecodeError as e:
        raise ReadError(
            f"expected JSON, found invalid text ({e.msg})", path=name, line=e.lineno
        ) from None
    except ValueError as e:  # NaN, Infinity, -Infinity
        raise ReadError(f"expected finite numbers, found {e}", path=name) from None
    if not isinstance(doc, dict) or "eta" not in doc or "eta_dot" not in doc:
        raise ReadError('expected an object with keys "eta" and "eta_dot"', path=name)
    return tuple(_numbers(doc[key], key, name) for key in ("eta", "eta_dot"))


def _numbers(value, key: str, name: str) -> np.ndarray:
    if not isinstance(value, list):
        raise ReadError(
            f'"{key}": expected a list of numbers, found {type(value).__name__}', path=name
        )
    for i, v in enumerate(value):
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise ReadError(f'"{key}"[{i}]: expected a number, found {json.dumps(v)}', path=name)
        if not math.isfinite(float(v)):
            raise ReadError(f'"{key}"[{i}]: expected a finite number, found {v}', path=name)
    return np.asarray(value, dtype=float)


def read_state(state: str) -> tuple[np.ndarray, np.ndarray]:
    """``(eta, eta_dot)`` from the file ``state`` (``-``: stdin), see :func:`parse_state`."""
    name = "<stdin>" if state == "-" else state
    text = sys.stdin.read() if state == "-" else read_text(state, "state file")
    return parse_state(text, name)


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
        "diagnostics": {k: v for k, v in res.diagnostics.as_dict().items()},
    }
    click.echo(dumps(doc, indent=2))
