"""The build step: manifest in, lookup table out.

Per model: read the mode set (one subcase), attach a companion eigenvalue table if given,
mass-normalize, rotate eigenvector components into the basic frame where a geometry file gives
non-basic output frames, select the modes, restrict to the gridpoint DOFs, and compute and check
the displacement and velocity GSVD factors.  Then the table is written atomically.
"""

from __future__ import annotations

import dataclasses
import time as _time
from collections.abc import Callable

import numpy as np

from . import __version__
from .errors import NumericalError, SelectionError
from .gsvd import gsvd_factors
from .manifest import Manifest, ModelSpec, ModeSelection
from .modeset import ModeSet
from .readers import read, read_eigenvalues

Progress = Callable[[int, int, str], None]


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


# --------------------------------------------------------------------------- one model
@dataclasses.dataclass(frozen=True)
class LoadedModel:
    """A model's mode set ready for selection, with what was read along the way."""

    spec: ModelSpec
    modes: ModeSet  # mass-normalized, basic frame
    geometry: object | None  # lsqi_prep.geometry.Geometry
    info: dict


def load_model(spec: ModelSpec, points=None) -> LoadedModel:
    """Read, attach generalized masses, mass-normalize and rotate one model's mode set."""
    ms = read(spec.source, format=spec.format, subcase=spec.subcase, points=points)
    if spec.eigenvalues is not None:
        ms = attach_companion(ms, spec)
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
    geometry = None
    if spec.geometry is not None:
        from .geometry import to_basic
        from .readers.bdf import read_geometry

        geometry = read_geometry(spec.geometry)
        ms = to_basic(ms, geometry)
    return LoadedModel(spec, ms, geometry, info)


def load_selected(spec: ModelSpec, modes_spec, points=None) -> LoadedModel:
    """:func:`load_model`, then the manifest's mode selection (``info`` gains its notes)."""
    lm = load_model(spec, points=points)
    modes, info = select_modes(lm.modes, modes_spec)
    return dataclasses.replace(lm, modes=modes, info={**lm.info, **info})


def attach_companion(ms: ModeSet, spec: ModelSpec) -> ModeSet:
    tables = read_eigenvalues(spec.eigenvalues)
    sc = ms.subcase
    match = [t for t in tables if t.subcase == sc or (sc is None and len(tables) == 1)]
    if not match:
        listed = [t.subcase for t in tables]
        raise SelectionError(
            f"{spec.eigenvalues}: no eigenvalue table for subcase {sc} (it holds {listed})"
        )
    t = match[0]
    pos = {int(m): i for i, m in enumerate(t.mode_ids)}
    missing = [int(m) for m in ms.mode_ids if int(m) not in pos]
    if missing:
        raise SelectionError(
            f"{spec.eigenvalues}: no eigenvalue row for mode(s) {missing[:10]} of {spec.source}"
        )
    idx = np.array([pos[int(m)] for m in ms.mode_ids])
    eig = t.eigenvalues[idx]
    tol = 1e-5 * np.maximum(np.abs(ms.eigenvalues), np.abs(eig).max() * 1e-9)
    bad = np.abs(eig - ms.eigenvalues) > tol
    if np.any(bad):
        j = int(np.nonzero(bad)[0][0])
        raise SelectionError(
            f"{spec.eigenvalues}: mode {int(ms.mode_ids[j])} has eigenvalue {eig[j]:.7g} there "
            f"but {ms.eigenvalues[j]:.7g} in {spec.source}: not the same run"
        )
    gk = None if t.generalized_stiffness is None else t.generalized_stiffness[idx]
    return ms.replace(generalized_mass=t.generalized_mass[idx], generalized_stiffness=gk)


@dataclasses.dataclass(frozen=True)
class PreparedModel:
    spec: ModelSpec
    modes: ModeSet  # selected modes, selected DOFs, mass-normalized, basic frame
    coordinates: np.ndarray  # (p, 3) of modes.point_ids (NaN without geometry)
    displacement: object
    velocity: object
    info: dict


def point_coordinates(geometry, point_ids: np.ndarray) -> np.ndarray:
    """Basic-frame positions (p, 3) of ``point_ids``; NaN rows where unknown."""
    xyz = np.full((len(point_ids), 3), np.nan)
    if geometry is None:
        return xyz
    pos = {int(p): i for i, p in enumerate(geometry.point_ids)}
    for r, p in enumerate(point_ids):
        i = pos.get(int(p))
        if i is not None:
            xyz[r] = geometry.xyz[i]
    return xyz


def model_dofs(ms: ModeSet, point_ids, components) -> np.ndarray:
    """The ``(point, component)`` rows at ``point_ids`` that this model has (grid points get
    ``components``; scalar points component 0)."""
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


def factor_model(spec: ModelSpec, ms: ModeSet, dofs: np.ndarray, coords, info) -> PreparedModel:
    """Restrict to ``dofs`` and compute both GSVD factor sets (raises on rank deficiency)."""
    if dofs.shape[0] < ms.n_modes:
        raise NumericalError(
            f"model {spec.name!r}: {dofs.shape[0]} gridpoint DOFs for {ms.n_modes} modes; the fit "
            "needs at least as many rows as modes (add gridpoints or components)"
        )
    sub = ms.restrict(dofs)
    A = sub.shapes
    try:
        disp = gsvd_factors(A, sub.omega)
        vel = gsvd_factors(A, np.ones(sub.n_modes))
    except NumericalError as e:
        raise NumericalError(f"model {spec.name!r} ({spec.source}): {e}") from None
    return PreparedModel(spec, sub, coords, disp, vel, info)


# --------------------------------------------------------------------------- the whole build
@dataclasses.dataclass(frozen=True)
class BuildSummary:
    output: str
    models: list
    transitions: list
    seconds: float
    warnings: list


def prepare_models(man: Manifest, progress: Progress | None = None) -> list[PreparedModel]:
    """Everything the table holds, computed in memory (no file written)."""
    from .gridpoints import choose_gridpoints

    n = len(man.models)
    loaded = []
    # Explicit gridpoints let readers drop every other point while reading.
    explicit = man.gridpoints.explicit_ids()
    for i, spec in enumerate(man.models):
        if progress:
            progress(i + 1, 2 * n, f"reading {spec.name} ({spec.source.name})")
        loaded.append(load_selected(spec, man.modes, points=explicit))
    chosen, notes = choose_gridpoints(man, loaded)
    out = []
    for i, lm in enumerate(loaded):
        if progress:
            progress(n + i + 1, 2 * n, f"factoring {lm.spec.name}")
        dofs = model_dofs(lm.modes, chosen, man.components)
        if dofs.shape[0] == 0:
            raise SelectionError(
                f"model {lm.spec.name!r} ({lm.spec.source}) has none of the selected gridpoints"
            )
        pids = np.array(list(dict.fromkeys(dofs[:, 0].tolist())), dtype=np.int64)
        coords = point_coordinates(lm.geometry, pids)
        out.append(factor_model(lm.spec, lm.modes, dofs, coords, {**lm.info, **notes}))
    _check_transitions(man, out)
    return out


def _check_transitions(man: Manifest, models: list[PreparedModel]) -> None:
    by = {m.spec.name: m for m in models}
    for t in man.transitions:
        src, dst = by[t.from_].modes, by[t.to].modes
        try:
            src.dof_index(dst.dofs)
        except SelectionError as e:
            raise SelectionError(
                f"transition {t.from_} -> {t.to}: the target's gridpoint DOFs must all exist in "
                f"the source; {e}"
            ) from None


def build_table(man: Manifest, output, progress: Progress | None = None) -> BuildSummary:
    """Build and atomically write the table for ``man``; returns a summary."""
    from .table import TableContent, TableTransition, write_table

    t0 = _time.perf_counter()
    models = prepare_models(man, progress)
    tmodels = [_table_model(p) for p in models]
    trans = [
        TableTransition(t.from_, t.to, t.energy_retention_v, t.energy_retention_t)
        for t in man.transitions
    ]
    content = TableContent(
        models=tmodels,
        transitions=trans,
        build_parameters=man.build_parameters(),
        manifest_text=man.text,
        tool_version=__version__,
    )
    write_table(output, content)
    warnings = []
    for p in models:
        for f in p.displacement.checks.findings():
            warnings.append(f"model {p.spec.name}: {f.message}")
    summary = [
        {
            "name": p.spec.name,
            "time": p.spec.time,
            "modes": p.modes.n_modes,
            "dofs": p.modes.n_dof,
            "cond_A": float(p.displacement.checks.cond_a),
            "f_first": float(p.modes.frequencies_hz[0]),
            "f_last": float(p.modes.frequencies_hz[-1]),
        }
        for p in models
    ]
    return BuildSummary(
        str(output),
        summary,
        [(t.from_, t.to, t.energy_retention_v, t.energy_retention_t) for t in man.transitions],
        _time.perf_counter() - t0,
        warnings,
    )


def _gm_as_read(p: PreparedModel) -> np.ndarray:
    """Generalized masses as the source gave them, for the selected modes (NaN unknown)."""
    gm = p.info.get("gm_as_read")
    if gm is None:
        return np.full(p.modes.n_modes, np.nan)
    return np.array([gm[int(m)] for m in p.modes.mode_ids], dtype=float)


def factors_dict(f) -> dict:
    return {"U": f.U, "c": f.c, "s": f.s, "X": f.X, "V": f.V, "w": f.w}


def _table_model(p: PreparedModel):
    from .table import TableModel

    ms, spec = p.modes, p.spec
    prov = ms.provenance
    return TableModel(
        name=spec.name,
        time=float(spec.time),
        label=spec.label,
        dofs=ms.dofs,
        point_ids=ms.point_ids,
        coordinates=p.coordinates,
        shapes=ms.shapes,
        mode_ids=ms.mode_ids,
        eigenvalues=ms.eigenvalues,
        omega=ms.omega,
        frequencies_hz=ms.frequencies_hz,
        generalized_mass=_gm_as_read(p),
        displacement=factors_dict(p.displacement),
        velocity=factors_dict(p.velocity),
        checks={
            "displacement": p.displacement.checks.to_table(),
            "velocity": p.velocity.checks.to_table(),
        },
        provenance={
            "source_path": str(spec.source),
            "source_sha256": prov.sha256 if prov else "",
            "source_format": prov.format if prov else "",
            "subcase": -1 if ms.subcase is None else int(ms.subcase),
            "normalization": p.info.get("normalization_as_read", ""),
            "build_info": _build_info(p.info),
        },
    )


def _build_info(info: dict) -> dict:
    """The build's notes on a model (rigid modes, gridpoint selection, ...) as plain JSON;
    the generalized masses as read have their own dataset."""
    import json

    notes = {k: v for k, v in info.items() if k != "gm_as_read"}
    return json.loads(json.dumps(notes, default=_jsonable))


def _jsonable(v):
    if isinstance(v, np.ndarray):
        return v.tolist()
    if isinstance(v, (np.integer, np.floating)):
        return v.item()
    return str(v)
