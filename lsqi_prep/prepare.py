"""One model, from what was read to what the fit needs: no I/O, no global state.

:func:`prepare_model` takes the mode set as read (one subcase), the companion eigenvalue tables
and the geometry that go with it, and the manifest's model and mode-selection specs, and returns
a :class:`PreparedModel`: generalized masses attached, mass-normalized (MATH.md section 1),
eigenvector components rotated into the basic frame, modes selected.  Inputs and output are
plain frozen records of arrays, so a worker process can run it unchanged (they pickle).

The gridpoint DOFs of a prepared model (:func:`model_dofs`) and its point positions
(:func:`point_coordinates`) are here too: they are how every later step (gridpoint selection,
factors, checks) looks at one model.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

import numpy as np

from .errors import NumericalError, SelectionError, listed
from .geometry import Geometry, to_basic
from .manifest import ModelSpec, ModeSelection
from .modeset import ModeSet


@dataclasses.dataclass(frozen=True, eq=False)
class PreparedModel:
    """A model ready for gridpoint selection and factoring.

    Attributes
    ----------
    spec : ModelSpec
    modes : ModeSet
        Selected modes, mass-normalized, components in the basic frame.
    geometry : Geometry or None
    info : dict
        What was done on the way (JSON-ready, for the table's provenance):
        ``normalization_as_read``, ``gm_as_read`` (mode id -> generalized mass as the source
        gave it, or None), ``rigid_modes`` (ids the rigid-body rule classified as rigid).
    """

    spec: ModelSpec
    modes: ModeSet
    geometry: Geometry | None
    info: dict


# --------------------------------------------------------------------------- mode selection
def rigid_mask(frequencies_hz: np.ndarray, ratio: float = 1e-3, max_rigid: int = 12) -> np.ndarray:
    """Which modes are rigid-body modes.

    A mode is rigid when its frequency is below ``ratio`` times the first elastic frequency
    (MATH.md section 5).  The first elastic mode is found as the last of the lowest
    ``max_rigid + 1`` modes (in ascending frequency) that sits above a gap of ``1/ratio``
    from every mode below it; with no such gap there are no rigid-body modes.

    Parameters
    ----------
    frequencies_hz : (n,) float64
        Frequencies (negative eigenvalues already clipped to 0).
    ratio : float
        Rigid-body threshold relative to the first elastic frequency.
    """
    f = np.asarray(frequencies_hz, dtype=float)
    order = np.argsort(f, kind="stable")
    fs = f[order]
    first_elastic = 0
    for j in range(1, min(f.size, max_rigid + 1)):
        if fs[j] > 0 and fs[j - 1] < ratio * fs[j]:
            first_elastic = j
    mask = np.zeros(f.size, dtype=bool)
    if first_elastic:
        mask[order[:first_elastic]] = True
    return mask


def select_modes(ms: ModeSet, sel: ModeSelection) -> tuple[ModeSet, dict]:
    """Apply a manifest's mode selection; returns the new set and what was done."""
    rigid = rigid_mask(ms.frequencies_hz, sel.rigid_threshold)
    keep = ~rigid if not sel.keep_rigid else np.ones(ms.n_modes, dtype=bool)
    info = {"rigid_modes": ms.mode_ids[rigid].tolist()}
    if sel.ids is not None:
        want = np.asarray(sel.ids, dtype=np.int64)
        missing = np.setdiff1d(want, ms.mode_ids)
        if missing.size:
            raise SelectionError(
                f"{ms.describe()}: modes.ids lists mode(s) {missing.tolist()} that the file does "
                f"not hold (it has {ms.mode_ids.min()}..{ms.mode_ids.max()})"
            )
        idx = np.array([int(np.nonzero(ms.mode_ids == m)[0][0]) for m in want])
        return ms.select_modes(idx), info
    idx = np.nonzero(keep)[0]
    idx = idx[np.argsort(ms.frequencies_hz[idx], kind="stable")]
    if sel.band_hz is not None:
        lo, hi = sel.band_hz
        f = ms.frequencies_hz[idx]
        idx = idx[(f >= lo) & (f <= hi)]
    if sel.count is not None:
        if idx.size < sel.count:
            raise SelectionError(
                f"{ms.describe()}: modes.count asks for {sel.count} modes, only {idx.size} "
                f"{'elastic ' if not sel.keep_rigid else ''}modes are available"
                + (f" in the band {list(sel.band_hz)} Hz" if sel.band_hz else "")
            )
        idx = idx[: sel.count]
    if idx.size == 0:
        raise SelectionError(f"{ms.describe()}: the mode selection keeps no modes")
    return ms.select_modes(idx), info


# --------------------------------------------------------------------------- companion masses
def _same_subcase(a: int | None, b: int | None) -> bool:
    """Nastran calls a run without a SUBCASE label subcase 1."""
    return (1 if a is None else a) == (1 if b is None else b)


def attach_companion(ms: ModeSet, tables: Sequence, spec: ModelSpec) -> ModeSet:
    """``ms`` with the generalized masses (and stiffnesses) of its companion eigenvalue table.

    The table is the one of the same subcase (a file without a SUBCASE label is subcase 1),
    or the only table there is; whether it belongs to the same run is decided by the
    eigenvalues: every mode of ``ms`` must have a row there with the same eigenvalue to print
    precision, and every row with a generalized mass (a mode whose vector the run computed) a
    mode in ``ms``.  Of several tables of one subcase (e.g. before and after residual-vector
    augmentation) the first that matches is taken.

    Parameters
    ----------
    ms : ModeSet
        As read from ``spec.source``.
    tables : sequence of EigenTable
        Read from ``spec.eigenvalues``.
    spec : ModelSpec
        For messages.

    Raises
    ------
    SelectionError
        No table of the subcase, modes without a row, eigenvalues that differ (not the same
        run), or modes of the table missing from ``ms`` (a vector file cut short), naming both
        files.
    """
    sc = ms.subcase
    match = [t for t in tables if _same_subcase(t.subcase, sc)]
    if not match and len(tables) == 1:
        match = list(tables)
    if not match:
        listed_sc = [t.subcase for t in tables]
        raise SelectionError(
            f"{spec.eigenvalues}: no eigenvalue table for subcase {1 if sc is None else sc} of "
            f"{spec.source} (it holds {listed_sc})"
        )
    problem = None
    for t in match:
        pos = {int(m): i for i, m in enumerate(t.mode_ids)}
        missing = [int(m) for m in ms.mode_ids if int(m) not in pos]
        if missing:
            problem = problem or (
                f"{spec.eigenvalues}: no eigenvalue row for mode(s) {listed(missing, 10)} of "
                f"{spec.source}"
            )
            continue
        idx = np.array([pos[int(m)] for m in ms.mode_ids])
        eig = t.eigenvalues[idx]
        tol = 1e-5 * np.maximum(np.abs(ms.eigenvalues), np.abs(eig).max() * 1e-9)
        bad = ~(np.abs(eig - ms.eigenvalues) <= tol)
        if np.any(bad):
            j = int(np.nonzero(bad)[0][0])
            problem = (
                f"{spec.eigenvalues}: mode {int(ms.mode_ids[j])} has eigenvalue {eig[j]:.7g} "
                f"there but {ms.eigenvalues[j]:.7g} in {spec.source}: not the same run"
            )
            continue
        # A row with a generalized mass is a mode whose vector the run computed: if the vector
        # file lacks it, the file was cut (a punch file cut at a block boundary looks complete).
        have = set(ms.mode_ids.tolist())
        gm = np.asarray(t.generalized_mass, dtype=float)
        lost = [int(m) for m, g in zip(t.mode_ids, gm, strict=True) if int(m) not in have and g > 0]
        if lost:
            problem = (
                f"{spec.eigenvalues}: mode(s) {listed(lost)} have a generalized mass in its "
                f"eigenvalue table but no vector in {spec.source} ({ms.n_modes} modes): expected "
                "every mode of the run (the vector file cut short?); a run that output only some "
                "vectors (OMODES) needs an eigenvalue source listing those modes only"
            )
            continue
        gk = None if t.generalized_stiffness is None else t.generalized_stiffness[idx]
        return ms.replace(generalized_mass=t.generalized_mass[idx], generalized_stiffness=gk)
    raise SelectionError(problem)


# --------------------------------------------------------------------------- one model
def prepare_model(
    spec: ModelSpec,
    modes: ModeSet,
    selection: ModeSelection,
    *,
    companion: Sequence | None = None,
    geometry: Geometry | None = None,
) -> PreparedModel:
    """Attach generalized masses, mass-normalize, rotate to basic and select the modes.

    Parameters
    ----------
    spec : ModelSpec
        The manifest's model (``mass_normalized``, names for messages).
    modes : ModeSet
        The model's subcase as read from ``spec.source``.
    selection : ModeSelection
        The manifest's ``modes``.
    companion : sequence of EigenTable, optional
        Read from ``spec.eigenvalues`` (required when given in the spec).
    geometry : Geometry, optional
        Read from ``spec.geometry``: output frames are rotated to the basic frame.

    Returns
    -------
    PreparedModel

    Raises
    ------
    NumericalError
        Generalized masses unknown and the vectors not declared mass-normalized.
    SelectionError
        A companion that does not fit, a mode selection the set cannot satisfy, grids
        missing from the geometry.
    """
    ms = modes
    if companion is not None:
        ms = attach_companion(ms, companion, spec)
    info = {
        "normalization_as_read": ms.normalization,
        "gm_as_read": None
        if ms.generalized_mass is None
        else dict(zip(ms.mode_ids.tolist(), ms.generalized_mass.tolist(), strict=True)),
    }
    if spec.mass_normalized:
        ms = ms.replace(normalization="mass")
    elif ms.generalized_mass is None:
        raise NumericalError(
            f"{spec.source}: the file gives no generalized masses (a punch file never does), so "
            "its vectors cannot be mass-normalized without guessing; give a companion "
            f"eigenvalue source ('eigenvalues:' on model {spec.name!r}: the run's f06 or a CSV) "
            "or state 'mass_normalized: true' if the vectors are mass-normalized"
        )
    ms = ms.mass_normalized()
    if geometry is not None:
        ms = to_basic(ms, geometry)
    ms, notes = select_modes(ms, selection)
    return PreparedModel(spec, ms, geometry, {**info, **notes})


def model_dofs(ms: ModeSet, point_ids, components) -> np.ndarray:
    """The ``(point, component)`` rows at ``point_ids`` that this model has (grid points get
    ``components``; scalar points component 0): (m, 2) int64, in the order of ``point_ids``."""
    have = set(ms.point_ids.tolist())
    rows = []
    for p in point_ids:
        if p not in have:
            continue
        if ms.point_type(p) == "G":
            rows.extend((p, c) for c in components)
        else:
            rows.append((p, 0))
    return np.array(rows, dtype=np.int64).reshape(-1, 2)


def point_coordinates(geometry: Geometry | None, point_ids: np.ndarray) -> np.ndarray:
    """Basic-frame positions (p, 3) of ``point_ids``; NaN rows where unknown."""
    if geometry is None:
        return np.full((len(point_ids), 3), np.nan)
    return geometry.positions(point_ids)
