"""``transition``: carry one elastic state across a switch, JSON in and out."""

from __future__ import annotations

import json
import math
import sys

import click
import numpy as np
import orjson

from ..errors import LsqiError, ReadError
from ..runtime import METHODS, load
from ..textio import read_text
from ._common import EXIT_INPUT, dumps, guarded


def _reject_constant(token: str):
    raise ValueError(token)


#: One decoder, made once (``json.loads`` with an option builds a new one per call).
_DECODER = json.JSONDecoder(parse_constant=_reject_constant)


def _json(text: str, name: str, line: int | None = None):
    """JSON text as Python data, refusing ``NaN`` and ``Infinity`` (not JSON numbers)."""
    try:
        return orjson.loads(text)
    except orjson.JSONDecodeError:
        pass  # not strict JSON: the json module says why, in words (or reads 1e400 as inf)
    try:
        return _DECODER.decode(text)
    except json.JSONDecodeError as e:
        raise ReadError(
            f"expected JSON, found invalid text ({e.msg})",
            path=name,
            line=e.lineno if line is None else line,
        ) from None
    except ValueError as e:  # NaN, Infinity, -Infinity
        raise ReadError(f"expected finite numbers, found {e}", path=name, line=line) from None


def state_of(doc, name: str, line: int | None = None) -> tuple[np.ndarray, np.ndarray]:
    """``(eta, eta_dot)`` from a parsed object ``{"eta": [...], "eta_dot": [...]}``.

    Raises
    ------
    ReadError
        Naming ``name`` (and ``line``), the key and the index of anything that is not a
        finite number (``1e400``, ``true``, a string, ``null``), or a missing key.
    """
    if not isinstance(doc, dict) or "eta" not in doc or "eta_dot" not in doc:
        raise ReadError('expected an object with keys "eta" and "eta_dot"', path=name, line=line)
    return tuple(_numbers(doc[key], key, name, line) for key in ("eta", "eta_dot"))


def parse_state(text: str, name: str) -> tuple[np.ndarray, np.ndarray]:
    """``(eta, eta_dot)`` from JSON text (see :func:`state_of`)."""
    return state_of(_json(text, name), name)


def _numbers(value, key: str, name: str, line: int | None) -> np.ndarray:
    if not isinstance(value, list):
        raise ReadError(
            f'"{key}": expected a list of numbers, found {type(value).__name__}',
            path=name,
            line=line,
        )
    # JSON gives int, float, bool, str, None, list or dict: only the first two are numbers.
    if all(type(v) is float or type(v) is int for v in value):
        arr = np.asarray(value, dtype=float)
        if np.isfinite(arr).all():
            return arr
    for i, v in enumerate(value):
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise ReadError(
                f'"{key}"[{i}]: expected a number, found {json.dumps(v)}', path=name, line=line
            )
        if not math.isfinite(float(v)):
            raise ReadError(
                f'"{key}"[{i}]: expected a finite number, found {v}', path=name, line=line
            )
    raise AssertionError("unreachable: a non-finite value was found above")


def read_state(state: str) -> tuple[np.ndarray, np.ndarray]:
    """``(eta, eta_dot)`` from the file ``state`` (``-``: stdin), see :func:`parse_state`."""
    name = "<stdin>" if state == "-" else state
    text = sys.stdin.read() if state == "-" else read_text(state, "state file")
    return parse_state(text, name)


def result_doc(tr, res) -> dict:
    """The JSON object of one carried state: the new coordinates and the diagnostics."""
    return {
        "from": tr.source.name,
        "to": tr.target.name,
        "method": tr.method,
        "energy_retention": list(tr.energy_retention),
        "mode_ids": tr.target.mode_ids.tolist(),
        "eta": res.eta.tolist(),
        "eta_dot": res.eta_dot.tolist(),
        "diagnostics": res.diagnostics.as_dict(),
    }


_STREAM_KEYS = ("from", "to", "eta", "eta_dot", "method", "energy_retention")


class _Stream:
    """Transitions of a stream, each formed once and reused by every line that asks for it."""

    def __init__(self, table, src, dst, method, energy_retention):
        self.table = table
        self.defaults = {"from": src, "to": dst, "method": method}
        self.retention = energy_retention
        self.cache: dict = {}

    def line(self, text: str, n: int) -> str:
        doc = _json(text, "<stdin>", n)
        if not isinstance(doc, dict):
            raise ReadError("expected a JSON object", path="<stdin>", line=n)
        unknown = sorted(set(doc) - set(_STREAM_KEYS))
        if unknown:
            raise ReadError(
                f"unknown key(s) {unknown}; expected keys from {list(_STREAM_KEYS)}",
                path="<stdin>",
                line=n,
            )
        eta, eta_dot = state_of(doc, "<stdin>", n)
        src, dst, method = (doc.get(k, self.defaults[k]) for k in ("from", "to", "method"))
        for key, v in (("from", src), ("to", dst), ("method", method)):
            if not isinstance(v, str):
                raise ReadError(
                    f'"{key}": expected a name, found {json.dumps(v)}', path="<stdin>", line=n
                )
        rho = self._retention(doc.get("energy_retention", self.retention), n)
        key = (src, dst, method, rho)
        tr = self.cache.get(key)
        if tr is None:
            tr = self.cache[key] = self.table.transition(src, dst, method, rho)
        return dumps({"line": n, **result_doc(tr, tr.apply(eta, eta_dot))})

    @staticmethod
    def _retention(value, n):
        if value is None:
            return None
        pair = value if isinstance(value, list) else [value]
        if len(pair) not in (1, 2) or any(
            isinstance(v, bool) or not isinstance(v, (int, float)) for v in pair
        ):
            raise ReadError(
                '"energy_retention": expected a fraction or [potential, kinetic], found '
                + json.dumps(value),
                path="<stdin>",
                line=n,
            )
        return tuple(float(v) for v in pair) if len(pair) == 2 else float(pair[0])


def batches(stdin, size: int = 1 << 16):
    """Lists of the complete lines available from the binary stream ``stdin`` at each read.

    ``read1`` returns what the pipe holds without waiting for more: a producer that sends one
    state and waits for its answer gets it at once, and one that streams thousands gets them
    answered a pipe-full at a time, with one flush per batch instead of per line.
    """
    read = getattr(stdin, "read1", None) or stdin.read
    carry = b""
    while chunk := read(size):
        lines = (carry + chunk).split(b"\n")
        carry = lines.pop()
        if lines:
            yield [ln.decode("utf-8", errors="replace") for ln in lines]
    if carry:
        yield [carry.decode("utf-8", errors="replace")]


def stream(table, src, dst, method, energy_retention, lines, out) -> int:
    """Carry every JSON line; one JSON line out per line in (an error object
    ``{"line": n, "error": ...}`` for a bad one).  Returns the number of bad lines.

    ``lines`` is an iterable of lines, or of lists of lines (see :func:`batches`): ``out`` is
    flushed after each list.
    """
    s = _Stream(table, src, dst, method, energy_retention)
    bad = 0
    n = 0
    for batch in lines:
        replies = []
        for text in [batch] if isinstance(batch, str) else batch:
            n += 1
            if not text.strip():
                continue
            try:
                replies.append(s.line(text, n))
            except LsqiError as e:
                bad += 1
                replies.append(dumps({"line": n, "error": str(e)}))
        if replies:
            # One write per batch, whatever the buffering of ``out`` (unbuffered under -u).
            out.write("\n".join(replies) + "\n")
            out.flush()
    return bad


@click.command()
@click.argument("table", type=click.Path(dir_okay=False))
@click.option("--from", "src", default=None, help="Source model name.")
@click.option("--to", "dst", default=None, help="Target model name.")
@click.option("--method", default="lsqi", type=click.Choice(METHODS))
@click.option(
    "--energy-retention",
    type=float,
    default=None,
    help="Fraction of energy kept (default: the manifest's plan, else 1).",
)
@click.option("--state", default="-", help='JSON {"eta": [...], "eta_dot": [...]}; - for stdin.')
@click.option(
    "--stream",
    "as_stream",
    is_flag=True,
    help="Read JSON lines from stdin ({from, to, eta, eta_dot, method, energy_retention}; "
    "--from/--to/--method/--energy-retention are the defaults) and write one JSON line per "
    "state; a bad line gets an error line and the stream goes on (exit 2 at the end).",
)
@guarded
def transition(table, src, dst, method, energy_retention, state, as_stream):
    """Carry an elastic state from one model to another; JSON on stdout."""
    if as_stream:
        stdin = getattr(sys.stdin, "buffer", sys.stdin)
        bad = stream(load(table), src, dst, method, energy_retention, batches(stdin), sys.stdout)
        sys.exit(EXIT_INPUT if bad else 0)
    if src is None or dst is None:
        raise click.UsageError("give --from and --to (or --stream with them in each line)")
    eta, eta_dot = read_state(state)
    tr = load(table).transition(src, dst, method=method, energy_retention=energy_retention)
    click.echo(dumps(result_doc(tr, tr.apply(eta, eta_dot)), indent=True))
