"""The build: manifest in, lookup table out.

The steps, each owned by its module: read each model's files once and prepare the model
(:mod:`.load`, :mod:`.prepare`), choose the gridpoints over all of them (:mod:`.gridpoints`),
restrict each model to its gridpoint DOFs and compute and check its factors (:mod:`.factors`),
check that every planned transition can be formed, and write the table atomically
(:mod:`.table`).
"""

from __future__ import annotations

import dataclasses
import time as _time

from . import __version__
from .errors import SelectionError
from .factors import FactoredModel, factor_model
from .gridpoints.plan import choose_gridpoints
from .load import Progress, load_models
from .manifest import Manifest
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
    """

    output: str
    models: list
    transitions: list
    seconds: float
    warnings: list


def factor_models(
    man: Manifest, prepared: list[PreparedModel], progress: Progress | None = None
) -> list[FactoredModel]:
    """Choose the gridpoints and factor every prepared model at its DOFs.

    Raises
    ------
    SelectionError
        A model with none of the gridpoints, or a planned transition whose target DOFs are not
        all in its source.
    NumericalError
        Rank-deficient shapes at the gridpoints.
    """
    chosen, notes = choose_gridpoints(man, prepared)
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


def build_table(man: Manifest, output, progress: Progress | None = None) -> BuildSummary:
    """Build and atomically write the table for ``man``; returns a summary."""
    t0 = _time.perf_counter()
    n = len(man.models)

    def step(offset):
        if progress is None:
            return None
        return lambda i, _, what: progress(offset + i, 2 * n, what)

    prepared = load_models(man, progress=step(0))
    models = factor_models(man, prepared, step(n))
    content = TableContent(
        models=[m.record for m in models],
        transitions=[
            TableTransition(t.from_, t.to, t.energy_retention_v, t.energy_retention_t)
            for t in man.transitions
        ],
        build_parameters=man.build_parameters(),
        manifest_text=man.text,
        tool_version=__version__,
    )
    write_table(output, content)
    warnings = [
        f"model {m.record.name}: {f.message}"
        for m in models
        for f in m.displacement.checks.findings()
    ]
    summary = [
        {
            "name": m.record.name,
            "time": m.record.time,
            "modes": int(m.record.shapes.shape[1]),
            "dofs": int(m.record.shapes.shape[0]),
            "cond_A": float(m.displacement.checks.cond_a),
            "f_first": float(m.record.frequencies_hz[0]),
            "f_last": float(m.record.frequencies_hz[-1]),
        }
        for m in models
    ]
    return BuildSummary(
        str(output),
        summary,
        [(t.from_, t.to, t.energy_retention_v, t.energy_retention_t) for t in man.transitions],
        _time.perf_counter() - t0,
        warnings,
    )
