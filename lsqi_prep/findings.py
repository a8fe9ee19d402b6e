"""The one finding record: what a check found, for factor checks, table validation and ``check``.

A :class:`Finding` is plain data: a code, a severity, a message for a person, and where and
how much.  The factor checks (:meth:`lsqi_prep.gsvd.FactorChecks.findings`), table validation
(:func:`lsqi_prep.table.validate_table`) and ``lsqi-prep check`` (which keeps its own registry
of codes in :mod:`lsqi_prep.check.findings`) all produce this one type.
"""

from __future__ import annotations

import dataclasses
import math
import numbers
from collections.abc import Iterable

__all__ = ["ERROR", "INFO", "SEVERITIES", "WARNING", "Finding", "errors"]

ERROR, WARNING, INFO = "error", "warning", "info"
#: Severities, most severe first.
SEVERITIES = (ERROR, WARNING, INFO)


def _number(v):
    """A plain Python number (numpy scalars converted; non-finite floats kept)."""
    if isinstance(v, numbers.Integral):
        return int(v)
    if isinstance(v, numbers.Real):
        return float(v)
    raise TypeError(f"expected a real number, found {type(v).__name__}")


@dataclasses.dataclass(frozen=True)
class Finding:
    """One thing a check found.

    Attributes
    ----------
    code : str
        Stable identifier: ``"cond_a"`` from the factor checks, ``"checksum"`` or
        ``"factors.cond_a"`` from table validation, ``"TB002-factors"`` from ``check``.
    severity : str
        ``"error"``, ``"warning"`` or ``"info"``.
    message : str
        One or two sentences for a person: what was found and what was expected.
    path : str or None
        Where in a table file: ``/models/A/shapes`` for a dataset, ``/models/A/velocity@cs``
        for an attribute.
    file : str or None
        The input file as given.
    model : str or None
        Model (``"<file> subcase 2"``, or a manifest or table model name), or ``"a -> b"`` for
        a transition.
    modes : tuple of int
        Mode ids concerned (as the source numbers them).
    points : tuple of int
        Point ids concerned.
    value, threshold : float or None
        The measured quantity and the limit it was held to.
    """

    code: str
    severity: str
    message: str
    path: str | None = None
    file: str | None = None
    model: str | None = None
    modes: tuple = ()
    points: tuple = ()
    value: float | None = None
    threshold: float | None = None

    def __post_init__(self):
        if not isinstance(self.code, str) or not self.code:
            raise ValueError(f"code: expected a non-empty string, found {self.code!r}")
        if self.severity not in SEVERITIES:
            raise ValueError(f"severity: expected one of {SEVERITIES}, found {self.severity!r}")
        object.__setattr__(self, "modes", tuple(int(m) for m in self.modes))
        object.__setattr__(self, "points", tuple(int(p) for p in self.points))
        for name in ("value", "threshold"):
            v = getattr(self, name)
            if v is not None:
                object.__setattr__(self, name, _number(v))

    def as_dict(self) -> dict:
        """A JSON-ready dict; non-finite numbers as the strings ``"inf"``, ``"nan"``.

        ``path`` is left out when None (findings about mode-set files have none).
        """
        d = dataclasses.asdict(self)
        d["modes"] = list(self.modes)
        d["points"] = list(self.points)
        if self.path is None:
            del d["path"]
        for name in ("value", "threshold"):
            v = d[name]
            if isinstance(v, float) and not math.isfinite(v):
                d[name] = str(v)
        return d


def errors(findings: Iterable[Finding]) -> list[Finding]:
    """The findings of severity ``"error"``, in order."""
    return [f for f in findings if f.severity == ERROR]
