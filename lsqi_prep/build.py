"""The build: manifest in, lookup table out.

The steps, each owned by its module: read each model's files once and prepare the model
(:mod:`.load`, :mod:`.prepare`), choose the gridpoints over all of them (:mod:`.gridpoints`),
restrict each model to its gridpoint DOFs and compute and check its factors (:mod:`.factors`),
check that every planned transition can be formed, and write the table atomically
(:mod:`.table`).
"""

from __future__ import annotations

import dataclasses
import datetime
import os
import time as _time

from . import __version__
from .errors import LsqiError, SelectionError
from .factors import FactoredModel, factor_model
from .gridpoints.plan import choose_gridpoints
from .ids import IdSet
from .load import Progress, load_models
from .manifest import GridpointSpec, Manifest
from .prepare import PreparedModel, model_dofs
from .runtime import rows_of
from .table import TableContent, TableTransition, write_table


@dataclasses.dataclass(frozen=True)
class BuildSummary:
    """What a build did, for the command's report.

    Attributes
    ----------
    output : str
    models : list of dict
        Per model: ``name, time, modes, dofs, cond_A, f_first, f_last``.
    transitions : list of (from, to, rho_V, rho_T)
    seconds : float
    warnings : list of str
    read_seconds : float
        Of ``seconds``, the time spent reading and preparing the models.
    """

    output: str
    models: list
    transitions: list
    seconds: float
    warnings: list
    read_seconds: float = 0.0


def source_date_utc(environ=os.environ) -> str | None:
    """The table time that ``SOURCE_DATE_EPOCH`` (seconds since 1970, UTC) fixes, or None.

    A build with it set writes the same bytes whatever the clock says.
    """
    value = environ.get("SOURCE_DATE_EPOCH")
    if not value:
        return None
    if not value.isdigit():
        raise LsqiError(f"SOURCE_DATE_EPOCH: expected seconds since 1970, found {value!r}")
    stamp = datetime.datetime.fromtimestamp(int(value), datetime.UTC)
    return stamp.strftime("%Y-%m-%dT%H:%M:%SZ")


def factor_models(
    man: Manifest,
    prepared: list[PreparedModel],
    progress: Progress | None = None,
    gridpoints: tuple[list[int], dict] | None = None,
) -> list[FactoredModel]:
    """Choose the gridpoints and factor every prepared model at its DOFs.

    ``gridpoints``, when given, is a choice made already ``(point_ids, notes)`` (e.g. jointly
    over the dispersions of a set, :mod:`lsqi_prep.dispersions`) instead of the manifest's.

    Raises
    ------
    SelectionError
        A model with none of the gridpoints, or a planned transition whose target DOFs are not
        all in its source.
    NumericalError
        Rank-deficient shapes at the gridpoints.
    """
    chosen, notes = choose_gridpoints(man, prepared) if gridpoints is None else gridpoints
    out = []
    for i, pm in enumerate(prepared):
        if progress:
            progress(i + 1, len(prepared), f"factoring {pm.spec.name}")
        dofs = model_dofs(pm.modes, chosen, man.components)
        if dofs.shape[0] == 0:
            raise SelectionError(
                f"model {pm.spec.name!r} ({pm.spec.source}) has none of the selected gridpoints"
            )
        out.append(factor_model(pm, dofs, notes))
    _check_transitions(man, out)
    return out


def _check_transitions(man: Manifest, models: list[FactoredModel]) -> None:
    """Every planned transition can be formed as the runtime forms it."""
    by = {m.record.name: m.record for m in models}
    for t in man.transitions:
        try:
            rows_of(by[t.from_], by[t.to].dofs)
        except SelectionError as e:
            raise SelectionError(f"transition {t.from_} -> {t.to}: {e}") from None


def build_table(
    man: Manifest,
    output,
    progress: Progress | None = None,
    *,
    gridpoints: tuple[list[int], dict] | None = None,
    created_utc: str | None = None,
) -> BuildSummary:
    """Build and atomically write the table for ``man``; returns a summary.

    Parameters
    ----------
    man : Manifest
    output : path
    progress : callable, optional
    gridpoints : (list of int, dict), optional
        Gridpoints chosen already, with their notes (see :func:`factor_models`); the models
        are then read for those points only.
    created_utc : str, optional
        The table's time (default: from ``SOURCE_DATE_EPOCH``, else the current time).
    """
    t0 = _time.perf_counter()
    n = len(man.models)
    created_utc = source_date_utc() if created_utc is None else created_utc

    def step(offset):
        if progress is None:
            return None
        return lambda i, _, what: progress(offset + i, 2 * n, what)

    reading = None
    if gridpoints is not None:
        reading = GridpointSpec("explicit", IdSet(tuple(dict.fromkeys(gridpoints[0]))))
    prepared = load_models(man, reading, progress=step(0))
    read_seconds = _time.perf_counter() - t0
    models = factor_models(man, prepared, step(n), gridpoints)
    content = TableContent(
        models=[m.record for m in models],
        transitions=[
            TableTransition(t.from_, t.to, t.energy_retention_v, t.energy_retention_t)
            for t in man.transitions
        ],
        build_parameters=man.build_parameters(),
        manifest_text=man.text,
        tool_version=__version__,
        created_utc=created_utc,
    )
    found: list = []
    write_table(output, content, warnings=found)
    # Exactly what `validate` would report of this table, both factor sets.
    warnings = [f"{f.path}: {f.message}" for f in found]
    summary = [
        {
            "name": m.record.name,
            "time": m.record.time,
            "modes": int(m.record.shapes.shape[1]),
            "dofs": int(m.record.shapes.shape[0]),
            "cond_A": float(m.displacement.checks.cond_a),
            "f_first": float(m.record.frequencies_hz[0]),
            "f_last": float(m.record.frequencies_hz[-1]),
            "source_sha256": m.record.provenance["source_sha256"],
        }
        for m in models
    ]
    return BuildSummary(
        str(output),
        summary,
        [(t.from_, t.to, t.energy_retention_v, t.energy_retention_t) for t in man.transitions],
        _time.perf_counter() - t0,
        warnings,
        read_seconds,
    )
