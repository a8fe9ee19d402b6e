"""The table's content as plain data: models, transitions, and the whole table.

These records are what :func:`~lsqi_prep.table.write_table` takes and
:func:`~lsqi_prep.table.read_table` returns: numbers, strings, numpy arrays and dicts, with no
tie to HDF5.  ``schemas/table-1.yaml`` names, for every member of the file, the field of these
records it holds.
"""

from __future__ import annotations

import dataclasses

import numpy as np

__all__ = ["TableContent", "TableModel", "TableTransition"]


@dataclasses.dataclass(eq=False)
class TableModel:
    """One model (mode set) of a table, at its selected DOFs.

    Attributes
    ----------
    name : str
        ASCII, unique in the table, no ``/``; the HDF5 group name.
    time : float
        Flight time, s.
    label : str
        Free text (ASCII).
    dofs : (m, 2) int64
        ``(point_id, component)`` of each selected DOF.
    point_ids : (p,) int64
        Distinct points among ``dofs[:, 0]``.
    coordinates : (p, 3) float64
        Basic-frame coordinates of ``point_ids``; NaN when there is no geometry.
    shapes : (m, k) float64
        Mass-normalized mode shapes at ``dofs`` (rotational rows times the length scale).
    mode_ids : (k,) int64
    eigenvalues : (k,) float64, (rad/s)^2
    omega : (k,) float64, rad/s
    frequencies_hz : (k,) float64, Hz
    generalized_mass : (k,) float64
        As read; NaN when not known.
    displacement, velocity : dict of str to ndarray
        GSVD factors ``U (m, k), c (k,), s (k,), X (k, k), V (k, k), w (k,)``; ``w`` is
        ``omega`` for the displacement set and ones for the velocity set.
    checks : dict of str to dict of str to float
        ``checks[set][name]`` for set in ``displacement``, ``velocity`` and name in ``orth_U,
        orth_V, cs, resid_A, resid_B, cond_A, cond_X, rank, tau`` (MATH.md section 5).
    provenance : dict
        ``source_path, source_sha256, source_format, normalization`` (str) and ``subcase``
        (int or None).
    rigid : (k,) uint8 or None
        1 for the modes the rigid-body rule classified as rigid (omega exactly 0); None: none
        flagged (a format 1.0 table).
    transfer_dofs : (t, 2) int64 or None
        DOFs beyond ``dofs`` that transitions from this model read (its targets' fit DOFs).
    transfer_shapes : (t, k) float64 or None
        The shapes at ``transfer_dofs``.
    """

    name: str
    time: float
    label: str
    dofs: np.ndarray
    point_ids: np.ndarray
    coordinates: np.ndarray
    shapes: np.ndarray
    mode_ids: np.ndarray
    eigenvalues: np.ndarray
    omega: np.ndarray
    frequencies_hz: np.ndarray
    generalized_mass: np.ndarray
    displacement: dict
    velocity: dict
    checks: dict
    provenance: dict
    rigid: np.ndarray | None = None
    transfer_dofs: np.ndarray | None = None
    transfer_shapes: np.ndarray | None = None

    @property
    def n_modes(self) -> int:
        return self.shapes.shape[1]


@dataclasses.dataclass(eq=False)
class TableTransition:
    """A transition the manifest plans: from model ``from_`` to model ``to``.

    ``energy_retention_v`` (rho_V) and ``energy_retention_t`` (rho_T) are the fractions of the
    potential and kinetic energy the target may keep (1 keeps all).
    """

    from_: str
    to: str
    energy_retention_v: float = 1.0
    energy_retention_t: float = 1.0


@dataclasses.dataclass(eq=False)
class TableContent:
    """Everything a table holds.

    Attributes
    ----------
    models : list of TableModel
        In flight-time order (non-decreasing ``time``).
    transitions : list of TableTransition
    build_parameters : dict
        JSON-serializable build parameters.
    manifest_text : str
        The manifest file's text.
    tool_version : str
    created_utc : str or None
        ISO 8601 UTC time; the writer fills in the current time when None.
    length_scale : float or None
        What the rotational rows were multiplied by (None: not recorded, a format 1.0 table).
    """

    models: list
    transitions: list
    build_parameters: dict
    manifest_text: str
    tool_version: str
    created_utc: str | None = None
    length_scale: float | None = None
