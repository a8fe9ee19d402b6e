"""One model, from what was read to what the fit needs: no I/O, no global state.

:func:`prepare_model` takes the mode set as read (one subcase), the companion eigenvalue tables
and the geometry that go with it, and the manifest's model and mode-selection specs, and returns
a :class:`PreparedModel`: generalized masses attached, mass-normalized (MATH.md section 1),
eigenvector components rotated into the basic frame, rotational rows multiplied by the
manifest's ``length_scale`` (so every later step, the fit, its conditioning, the stored
shapes and factors, the runtime and ``check``, works in the same units), modes selected and
the kept rigid-body modes given ``omega = 0``.  Inputs and output are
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
from .ids import IdSet
from .manifest import ModelSpec, ModeSelection
from .modeset import ModeSet
from .tracking import common_dofs, follow_modes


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
        gave it, or None), ``rigid_body_mass`` (:func:`rigid_body_mass`, or None),
        ``length_scale`` (when rotations were scaled) and the notes of
        :func:`select_modes` (``rigid_modes``, ``modes_left_out``, ``tracked``).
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


@dataclasses.dataclass(frozen=True)
class FitRegion:
    """Where a model's fit looks: the points it may use and the components.

    Attributes
    ----------
    components : tuple of int
        The manifest's ``components``.
    pool : IdSet or None
        The points the fit may use (:meth:`~lsqi_prep.manifest.GridpointSpec.pool`); None for
        every point of the model.
    """

    components: tuple
    pool: IdSet | None = None

    def rows(self, ms: ModeSet, *, translations: bool = False) -> np.ndarray:
        """(n_dof,) bool: rows of ``ms`` at pool points in the fit components (and, with
        ``translations``, in components 1..3 too)."""
        comps = set(self.components) | ({1, 2, 3} if translations else set())
        on = np.isin(ms.dofs[:, 1], sorted(comps))
        if self.pool is not None:
            on &= self.pool.mask(ms.dofs[:, 0])
        return on


def rigid_body_mass(ms: ModeSet, rigid: np.ndarray) -> float | None:
    """The total mass the rigid-body modes imply, or None when they do not span translations
    (or hold values that are not finite).

    Mass-normalized rigid-body modes ``Phi_R`` span the rigid translations: a unit translation
    ``u`` along a basic axis is ``Phi_R q`` with ``u^T M u = q^T q`` the total mass.  ``q`` is
    the least-squares fit of ``u`` on the grid rows of ``ms`` (translations and rotations, so
    a collinear stick model is not ambiguous about the roll mode); when the fit leaves more
    than 1e-3 of ``u``, or the three axes disagree by more than 1 %, there is no answer.

    Parameters
    ----------
    ms : ModeSet
        Mass-normalized, basic frame, rotations not scaled.
    rigid : (n_modes,) bool
    """
    if rigid.sum() < 3:
        return None
    on = np.isin(ms.dofs[:, 0], ms.point_ids[ms.point_types == "G"]) & (ms.dofs[:, 1] > 0)
    phi = ms.shapes[on][:, rigid]
    if not np.isfinite(phi).all():  # damaged values: no answer (the checks name them)
        return None
    comps = ms.dofs[on, 1]
    masses = []
    for axis in (1, 2, 3):
        u = (comps == axis).astype(float)
        if not u.any():
            return None
        q, *_ = np.linalg.lstsq(phi, u, rcond=None)
        if np.linalg.norm(phi @ q - u) > 1e-3 * np.linalg.norm(u):
            return None
        masses.append(float(q @ q))
    if max(masses) > 1.01 * min(masses):
        return None
    return float(np.mean(masses))


#: Values below this fraction of a mode's largest component are print noise (7 digits) for
#: the ``observed`` rule.
OBSERVED_NOISE = 1e-6


def observed_share(ms: ModeSet, region: FitRegion, length_scale: float | None = None):
    """How much each mode moves in the fit components, over its motion: (n_modes,) in [0, 1].

    ``||phi at the fit components|| / ||phi at the translations and the fit components||`` over
    the pool points, rotational rows multiplied by ``length_scale``, values below
    :data:`OBSERVED_NOISE` of the mode's largest component (as given, before any scaling)
    counted as 0; 0 for a mode that does not move there at all.

    Parameters
    ----------
    ms : ModeSet
        In the basic frame, rotations not yet scaled.
    region : FitRegion
    length_scale : float, optional
    """
    shapes = np.abs(ms.shapes)
    peak = shapes.max(axis=0) if ms.n_dof else np.zeros(ms.n_modes)
    x = np.where(shapes >= OBSERVED_NOISE * peak, ms.shapes, 0.0)
    if length_scale is not None:
        x = np.where((ms.dofs[:, 1] >= 4)[:, None], x * float(length_scale), x)
    num = np.linalg.norm(x[region.rows(ms)], axis=0)
    den = np.linalg.norm(x[region.rows(ms, translations=True)], axis=0)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(den > 0, num / den, 0.0)


def select_modes(
    ms: ModeSet,
    sel: ModeSelection,
    *,
    share: np.ndarray | None = None,
    reference: ModeSet | None = None,
    track_dofs: np.ndarray | None = None,
) -> tuple[ModeSet, dict]:
    """Apply a manifest's mode selection; returns the new set and what was done.

    Parameters
    ----------
    ms : ModeSet
        Every mode of the model.
    sel : ModeSelection
    share : (n_modes,) float64, optional
        :func:`observed_share` of each mode (required with ``sel.observed``).
    reference : ModeSet, optional
        With ``sel.track``: the previous model's selection (same segment), whose elastic
        modes this model's selection continues; None for a segment's first model.
    track_dofs : (m, 2) int, optional
        Where to compare shapes for tracking (both sets have them).

    Returns
    -------
    ModeSet
        The selected modes, ``rigid`` set (kept rigid-body modes have ``omega = 0``).
    dict
        ``rigid_modes`` (ids classified rigid), and with ``observed`` ``modes_left_out``
        (unobserved kept rigid-body modes and elastic modes below the highest selected
        frequency: ``mode``, ``frequency_hz``, ``share``) and ``observed_threshold``; with
        tracking ``tracked`` (``mode``, ``follows``, ``mac``).
    """
    rigid = rigid_mask(ms.frequencies_hz, sel.rigid_threshold)
    ms = ms.classify_rigid(rigid)
    info: dict = {"rigid_modes": ms.mode_ids[rigid].tolist()}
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
    f = ms.frequencies_hz
    elastic = np.flatnonzero(~rigid)
    elastic = elastic[np.argsort(f[elastic], kind="stable")]
    seen = np.ones(ms.n_modes, dtype=bool)
    if sel.observed is not None:
        if share is None:
            raise SelectionError("modes.observed: the share of each mode is needed")
        seen = share >= sel.observed
        info["observed_threshold"] = sel.observed
    candidates = elastic[seen[elastic]]
    if sel.track and reference is not None:
        idx = _tracked(ms, candidates, reference, track_dofs, info)
    else:
        idx = candidates
        if sel.band_hz is not None:
            lo, hi = sel.band_hz
            idx = idx[(f[idx] >= lo) & (f[idx] <= hi)]
        if sel.count is not None:
            if idx.size < sel.count:
                raise SelectionError(
                    f"{ms.describe()}: modes.count asks for {sel.count} modes, only {idx.size} "
                    "elastic modes are available"
                    + (f" in the band {list(sel.band_hz)} Hz" if sel.band_hz else "")
                    + (
                        f" that the fit components observe (share >= {sel.observed:g})"
                        if sel.observed is not None
                        else ""
                    )
                )
            idx = idx[: sel.count]
    rig = np.flatnonzero(rigid) if sel.keep_rigid else np.zeros(0, dtype=np.int64)
    if sel.observed is not None:
        top = f[idx].max() if idx.size else -np.inf
        out = np.concatenate([rig[~seen[rig]], elastic[~seen[elastic] & (f[elastic] <= top)]])
        info["modes_left_out"] = [
            {"mode": int(ms.mode_ids[j]), "frequency_hz": float(f[j]), "share": float(share[j])}
            for j in out
        ]
        rig = rig[seen[rig]]
    idx = np.concatenate([rig, idx])
    if idx.size == 0:
        raise SelectionError(f"{ms.describe()}: the mode selection keeps no modes")
    return ms.select_modes(idx), info


def _tracked(ms, candidates, reference, dofs, info) -> np.ndarray:
    """Positions in ``ms`` of the candidates that continue ``reference``'s elastic modes."""
    ref = reference
    if ref.rigid is not None:
        ref = ref.select_modes(np.flatnonzero(~ref.rigid))
    if candidates.size < ref.n_modes:
        raise SelectionError(
            f"{ms.describe()}: modes.track follows {ref.n_modes} elastic modes of the previous "
            f"model, but only {candidates.size} elastic modes are available here"
        )
    if dofs is None or len(dofs) == 0:
        dofs = common_dofs(ref, ms)
    index, mac = follow_modes(ref, ms.select_modes(candidates), dofs)
    chosen = candidates[index]
    info["tracked"] = [
        {"mode": int(ms.mode_ids[j]), "follows": int(m), "mac": float(v)}
        for j, m, v in zip(chosen, ref.mode_ids, mac, strict=True)
    ]
    return chosen[np.argsort(ms.frequencies_hz[chosen], kind="stable")]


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
    length_scale: float | None = None,
    region: FitRegion | None = None,
    reference: ModeSet | None = None,
) -> PreparedModel:
    """Attach generalized masses, mass-normalize, rotate to basic, scale the rotations and
    select the modes.

    Parameters
    ----------
    spec : ModelSpec
        The manifest's model (``mass_normalized``, names for messages).
    modes : ModeSet
        The model's subcase as read from ``spec.source``.
    selection : ModeSelection
        The model's ``modes`` (:meth:`~lsqi_prep.manifest.Manifest.modes_for`).
    companion : sequence of EigenTable, optional
        Read from ``spec.eigenvalues`` (required when given in the spec).
    geometry : Geometry, optional
        Read from ``spec.geometry``: output frames are rotated to the basic frame.
    length_scale : float, optional
        The manifest's ``length_scale``: rotational rows (components 4..6) are multiplied by
        it (fit units, used everywhere after this step).
    region : FitRegion, optional
        Where the fit looks (needed by ``selection.observed`` and tracking; default: every
        point, components (2, 3)).
    reference : ModeSet, optional
        With ``selection.track``: the previous model's selected modes, when it is in the same
        segment.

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
    region = FitRegion((2, 3)) if region is None else region
    info["rigid_body_mass"] = rigid_body_mass(
        ms, rigid_mask(ms.frequencies_hz, selection.rigid_threshold)
    )
    share = None
    if selection.observed is not None:
        share = observed_share(ms, region, length_scale)
    if length_scale is not None:
        ms = ms.scale_rotations(length_scale)
        info["length_scale"] = float(length_scale)
    dofs = None
    if selection.track and reference is not None:
        common = common_dofs(reference, ms)
        dofs = common[region.rows(ms.restrict(common))]
    ms, notes = select_modes(ms, selection, share=share, reference=reference, track_dofs=dofs)
    return PreparedModel(spec, ms, geometry, {**info, **notes})


def model_dofs(ms: ModeSet, point_ids, components) -> np.ndarray:
    """The ``(point, component)`` rows at ``point_ids`` that this model has (grid points get
    ``components``; scalar points component 0): (m, 2) int64, in the order of ``point_ids``."""
    have = set(ms.point_ids.tolist())
    present = [p for p in point_ids if p in have]
    rows = []
    for p, kind in zip(present, ms.types_of(present).tolist(), strict=True):
        if kind == "G":
            rows.extend((p, c) for c in components)
        else:
            rows.append((p, 0))
    return np.array(rows, dtype=np.int64).reshape(-1, 2)


def point_coordinates(geometry: Geometry | None, point_ids: np.ndarray) -> np.ndarray:
    """Basic-frame positions (p, 3) of ``point_ids``; NaN rows where unknown."""
    if geometry is None:
        return np.full((len(point_ids), 3), np.nan)
    return geometry.positions(point_ids)
