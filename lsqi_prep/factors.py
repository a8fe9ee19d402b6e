"""A prepared model at its fit DOFs: both GSVD factor sets, checked, as the table's record.

:func:`factor_model` restricts a :class:`~lsqi_prep.prepare.PreparedModel` to its gridpoint
DOFs, computes the displacement factors of ``(A, diag(omega))`` and the velocity factors of
``(A, I)`` (MATH.md section 3) with their checks (section 5), and fills in the one model record
that the table stores and the runtime turns into transitions
(:class:`~lsqi_prep.table.TableModel`).  The build writes these records; ``check`` forms its
transition forecasts from the same records through :mod:`lsqi_prep.runtime`, so a forecast
cannot disagree with what a simulator gets.
"""

from __future__ import annotations

import dataclasses
import json

import numpy as np

from .errors import NumericalError
from .geometry import Geometry
from .gsvd import GsvdFactors, gsvd_factors
from .modeset import ModeSet, dof_label
from .prepare import PreparedModel, point_coordinates
from .table import TableModel


@dataclasses.dataclass(frozen=True, eq=False)
class FactoredModel:
    """A model's table record and the factor objects it was filled from.

    Attributes
    ----------
    record : TableModel
        What the table stores and the runtime reads.
    displacement, velocity : GsvdFactors
        With their :class:`~lsqi_prep.gsvd.FactorChecks`.
    """

    record: TableModel
    displacement: GsvdFactors
    velocity: GsvdFactors


def factors_dict(f: GsvdFactors) -> dict:
    """The arrays of a factor set under the table's dataset names."""
    return {"U": f.U, "c": f.c, "s": f.s, "X": f.X, "V": f.V, "w": f.w}


def factor_model(
    pm: PreparedModel,
    dofs: np.ndarray,
    notes: dict | None = None,
    transfer_dofs: np.ndarray | None = None,
) -> FactoredModel:
    """Restrict a prepared model to ``dofs`` and compute and check both GSVD factor sets.

    Parameters
    ----------
    pm : PreparedModel
    dofs : (m, 2) int64
        The model's fit DOFs (:func:`lsqi_prep.prepare.model_dofs`); ``m >= k``.
    notes : dict, optional
        More JSON-ready notes for the record's provenance (e.g. how gridpoints were chosen).
    transfer_dofs : (t, 2) int64, optional
        DOFs beyond ``dofs`` that transitions from this model read (its targets' fit DOFs).

    Raises
    ------
    NumericalError
        Fewer DOFs than modes, or rank-deficient shapes at the DOFs (naming the model).
    """
    spec = pm.spec
    return model_record(
        pm.modes,
        dofs,
        name=spec.name,
        time=spec.time,
        label=spec.label,
        geometry=pm.geometry,
        info={**pm.info, **(notes or {})},
        source=str(spec.source),
        transfer_dofs=transfer_dofs,
    )


def model_record(
    ms: ModeSet,
    dofs: np.ndarray,
    *,
    name: str,
    time: float = 0.0,
    label: str = "",
    geometry: Geometry | None = None,
    info: dict | None = None,
    source: str = "",
    transfer_dofs: np.ndarray | None = None,
) -> FactoredModel:
    """The table record of a mass-normalized mode set at ``dofs`` (see :func:`factor_model`).

    The displacement weights are ``ms.omega``: exactly 0 for the modes ``ms.rigid`` flags.
    """
    if dofs.shape[0] < ms.n_modes:
        raise NumericalError(
            f"model {name!r}: {dofs.shape[0]} gridpoint DOFs for {ms.n_modes} modes; the fit "
            "needs at least as many rows as modes (add gridpoints or components)"
        )
    sub = ms.restrict(dofs)
    where = f" ({source})" if source else ""
    _require_finite(sub, f"model {name!r}{where}", "the fit gridpoints")
    try:
        disp = gsvd_factors(sub.shapes, sub.omega)
        vel = gsvd_factors(sub.shapes, np.ones(sub.n_modes))
    except NumericalError as e:
        raise NumericalError(f"model {name!r}{where}: {e}") from None
    pids = np.array(list(dict.fromkeys(dofs[:, 0].tolist())), dtype=np.int64)
    transfer = None
    if transfer_dofs is not None and len(transfer_dofs):
        transfer = ms.restrict(np.asarray(transfer_dofs, dtype=np.int64).reshape(-1, 2))
        _require_finite(transfer, f"model {name!r}{where}", "the gridpoints its transitions read")
    info = info or {}
    prov = sub.provenance
    gm = info.get("gm_as_read")
    record = TableModel(
        name=name,
        time=float(time),
        label=label,
        dofs=sub.dofs,
        point_ids=sub.point_ids,
        coordinates=point_coordinates(geometry, pids),
        shapes=sub.shapes,
        mode_ids=sub.mode_ids,
        eigenvalues=sub.eigenvalues,
        omega=sub.omega,
        frequencies_hz=sub.frequencies_hz,
        generalized_mass=np.full(sub.n_modes, np.nan)
        if gm is None
        else np.array([gm[int(m)] for m in sub.mode_ids], dtype=float),
        displacement=factors_dict(disp),
        velocity=factors_dict(vel),
        checks={"displacement": disp.checks.to_table(), "velocity": vel.checks.to_table()},
        provenance={
            "source_path": source,
            "source_sha256": prov.sha256 if prov else "",
            "source_format": prov.format if prov else "",
            "subcase": -1 if sub.subcase is None else int(sub.subcase),
            "normalization": info.get("normalization_as_read", ""),
            "build_info": _build_info(info),
        },
        rigid=None if sub.rigid is None else sub.rigid.astype(np.uint8),
        transfer_dofs=None if transfer is None else transfer.dofs,
        transfer_shapes=None if transfer is None else transfer.shapes,
    )
    return FactoredModel(record, disp, vel)


def _require_finite(sub: ModeSet, what: str, where: str) -> None:
    """Refuse shapes that are not finite at the rows a table keeps, naming the first value by
    mode and DOF (the file's own line is the reader's to give: ``lsqi-prep check`` does)."""
    bad = ~np.isfinite(sub.shapes)
    if not bad.any():
        return
    r, c = np.argwhere(bad)[0]
    more = int(bad.sum()) - 1
    raise NumericalError(
        f"{what}: mode {int(sub.mode_ids[c])} at {dof_label(*sub.dofs[r].tolist())}: expected "
        f"finite shape values at {where}, found {sub.shapes[r, c]}"
        + (f" ({more} more value(s) not finite there)" if more else "")
    )


def _build_info(info: dict) -> dict:
    """The notes on a model (rigid modes, gridpoint selection, ...) as plain JSON; the
    generalized masses as read have their own dataset."""
    notes = {k: v for k, v in info.items() if k != "gm_as_read"}
    return json.loads(json.dumps(notes, default=_jsonable))


def _jsonable(v):
    if isinstance(v, np.ndarray):
        return v.tolist()
    if isinstance(v, (np.integer, np.floating)):
        return v.item()
    return str(v)
