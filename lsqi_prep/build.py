"""The build: manifest in, lookup table out.

The steps, each owned by its module: read each model's files once and prepare the model
(:mod:`.load`, :mod:`.prepare`), find the segments between topology events (:mod:`.segments`),
choose the gridpoints of each group of models that share them (:mod:`.gridpoints`), restrict
each model to its gridpoint DOFs and compute and check its factors (:mod:`.factors`), with the
rows its planned transitions read beyond them (the targets' fit DOFs), and write the table
atomically (:mod:`.table`).
"""

from __future__ import annotations

import dataclasses
import time as _time

from . import __version__
from .errors import SelectionError
from .factors import FactoredModel, factor_model
from .gridpoints.plan import plan_fit
from .load import Progress, load_models
from .manifest import Manifest
from .prepare import PreparedModel
from .reproducible import source_date_utc
from .runtime import rows_of
from .segments import Segment, plan_segments
from .table import TableContent, TableTransition, write_table


@dataclasses.dataclass(frozen=True)
class BuildSummary:
    """What a build did, for the command's report.

    Attributes
    ----------
    output : str
    models : list of dict
        Per model: ``name, time, segment, modes, dofs, transfer_dofs, cond_A, f_first, f_last,
        left_out`` (the modes the ``observed`` rule left out: ``mode, frequency_hz, share``).
    transitions : list of (from, to, rho_V, rho_T)
    seconds : float
    warnings : list of str
    read_seconds : float
        Of ``seconds``, the time spent reading and preparing the models.
    segments : list of dict
        ``name, models, event`` (the event that starts it, as text, or None).
    """

    output: str
    models: list
    transitions: list
    seconds: float
    warnings: list
    read_seconds: float = 0.0
    segments: list = dataclasses.field(default_factory=list)


def factor_models(
    man: Manifest,
    prepared: list[PreparedModel],
    progress: Progress | None = None,
    gridpoints: tuple[dict, dict] | None = None,
    segments: tuple[Segment, ...] | None = None,
) -> list[FactoredModel]:
    """Choose the gridpoints and factor every prepared model at its DOFs.

    Parameters
    ----------
    man : Manifest
    prepared : list of PreparedModel
        In the manifest's order.
    progress : callable, optional
    gridpoints : (dict, dict), optional
        Gridpoints chosen already for some models, ``(points, notes)`` by model name (e.g.
        jointly over the dispersions of a set, :mod:`lsqi_prep.dispersions`); the other
        models' are chosen as the manifest says.
    segments : tuple of Segment, optional
        Default: :func:`lsqi_prep.segments.plan_segments` of the prepared models.

    Raises
    ------
    SelectionError
        A model with none of its gridpoints, or a planned transition whose target's fit DOFs
        are not all in its source.
    NumericalError
        Rank-deficient shapes at the gridpoints.
    """
    if segments is None:
        segments = plan_segments(man, [pm.modes.point_ids for pm in prepared])
    plan = plan_fit(man, prepared, segments, given=gridpoints)
    out = []
    for i, pm in enumerate(prepared):
        name = pm.spec.name
        if progress:
            progress(i + 1, len(prepared), f"factoring {name}")
        if plan.dofs[name].shape[0] == 0:
            raise SelectionError(
                f"model {name!r} ({pm.spec.source}) has none of the selected gridpoints"
            )
        out.append(factor_model(pm, plan.dofs[name], plan.notes[name], plan.transfer[name]))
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


def _reading(man: Manifest, gridpoints) -> list[int] | None:
    """The points to read: the manifest's, or only the given gridpoints when they are all a
    build needs (the ``observed`` and ``track`` rules look at the whole pool)."""
    if gridpoints is None or set(gridpoints[0]) != {m.name for m in man.models}:
        return man.reader_filter()
    if man.selection_reads_pool():
        return man.reader_filter()
    return list(dict.fromkeys(p for ids in gridpoints[0].values() for p in ids))


def build_table(
    man: Manifest,
    output,
    progress: Progress | None = None,
    *,
    gridpoints: tuple[dict, dict] | None = None,
    created_utc: str | None = None,
) -> BuildSummary:
    """Build and atomically write the table for ``man``; returns a summary.

    Parameters
    ----------
    man : Manifest
    output : path
    progress : callable, optional
    gridpoints : (dict, dict), optional
        Gridpoints chosen already, with their notes, by model name (see
        :func:`factor_models`); when they cover every model and the mode selection needs no
        more points (no ``observed`` or ``track``), the models are read for those points only.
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

    prepared = load_models(man, progress=step(0), points=_reading(man, gridpoints))
    read_seconds = _time.perf_counter() - t0
    segments = plan_segments(man, [pm.modes.point_ids for pm in prepared])
    models = factor_models(man, prepared, step(n), gridpoints, segments)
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
        length_scale=1.0 if man.length_scale is None else float(man.length_scale),
    )
    found: list = []
    checked = {
        m.record.name: {"displacement": m.displacement.checks, "velocity": m.velocity.checks}
        for m in models
    }
    write_table(output, content, warnings=found, checked=checked)
    # Exactly what `validate` would report of this table, both factor sets.
    warnings = [f"{f.path}: {f.message}" for f in found]
    summary = [
        {
            "name": m.record.name,
            "time": m.record.time,
            "segment": m.record.provenance["build_info"].get("segment", ""),
            "modes": int(m.record.shapes.shape[1]),
            "dofs": int(m.record.shapes.shape[0]),
            "transfer_dofs": 0 if m.record.transfer_dofs is None else len(m.record.transfer_dofs),
            "cond_A": float(m.displacement.checks.cond_a),
            "f_first": float(m.record.frequencies_hz[0]),
            "f_last": float(m.record.frequencies_hz[-1]),
            "source_sha256": m.record.provenance["source_sha256"],
            "left_out": list(m.record.provenance["build_info"].get("modes_left_out", [])),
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
        [
            {
                "name": seg.name,
                "models": list(seg.models),
                "event": None if seg.event is None else seg.event.describe(),
            }
            for seg in segments
        ],
    )
