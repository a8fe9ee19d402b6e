"""The manifest's gridpoints for a set of prepared models (``gridpoints:`` in the manifest).

Explicit lists: each model keeps the listed points it has (across a staging event the
upper-stage models have fewer); a listed id that no model has is an error.

``method: auto``: the points are chosen from candidates by a selection engine.  Manifest
layout (``lsqi_prep.manifest`` parses it into :class:`~lsqi_prep.manifest.AutoOptions`)::

    gridpoints:
      method: auto
      ranges: [[101, 155]]        # ids / ranges / file: the candidate pool (default: every point)
      count: 12                   # points; or cond_below: 100 (fewest points reaching it);
                                  #   default ceil(1.5 k) rows
      selection: dopt             # dopt (default) | efi | qr, or a mapping:
      #   {method: dopt, refine: auto, max_count: 60}
      candidates:                 # optional filters on the pool
        radius: 0.5               # within 0.5 of the vehicle axis (basic frame) ...
        axis_point: [0, 0, 0]     # ... through this point
        axis_direction: [1, 0, 0] # ... along this direction
        box: [xmin, xmax, ymin, ymax, zmin, zmax]
        load_path: [101, 102]     # named load-path grids (united with the pool)
        exclude: [901]
        force: [155]              # always chosen (first)

``components`` and ``length_scale`` are the manifest's own.  Basic coordinates come from the
models' ``geometry`` files (for a point in several, the first model in flight-time order).

Which points can be chosen
--------------------------
The build fits every model on the chosen list (each model's rows are the chosen points it
has), and the runtime forms a transition ``a -> b`` from the source's shapes at the *target's*
DOFs, so a chosen point held by a target but not by its source breaks the transition.
Candidates are therefore the points that *every* model of the manifest has with every
requested component.  Each transition's target and source then hold every chosen point, the
quality figures are exactly the conditioning the build's factors see, and across a staging
event the upper-stage models (which have fewer points) decide.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from ..errors import ManifestError, SelectionError, listed
from ..geometry import positions
from .baselines import RandomBaseline
from .candidates import CandidateSet, build_candidates
from .quality import candidate_blocks
from .select import SelectionResult, select_points


def choose_gridpoints(man, prepared, spec=None) -> tuple[list[int], dict]:
    """``(point_ids, notes)``: the fit points of a manifest's prepared models.

    Parameters
    ----------
    man : Manifest
    prepared : list of prepare.PreparedModel
        Every model of the manifest (modes selected, mass-normalized, basic frame).
    spec : GridpointSpec, optional
        Default: the manifest's ``gridpoints``.

    Returns
    -------
    point_ids : list of int
        In order (explicit: as listed; auto: as chosen, forced first).
    notes : dict
        JSON-ready figures for the table provenance (see :meth:`ManifestPick.notes`).
    """
    spec = man.gridpoints if spec is None else spec
    if spec.method == "explicit":
        return _explicit(spec.points, prepared), {"gridpoint_method": "explicit"}
    p = pick_for_manifest(man, prepared, spec)
    return [int(i) for i in p.result.point_ids], p.notes()


def _explicit(points, prepared) -> list[int]:
    have = np.unique(np.concatenate([pm.modes.point_ids for pm in prepared]))
    found = points.in_order(have)
    missing = [p for p in points.ids if p not in set(found)]
    if missing:
        raise SelectionError(
            f"gridpoints: {len(missing)} listed id(s) are in none of the models: "
            f"{listed(missing, 10)}"
        )
    if not found:
        raise SelectionError(
            f"gridpoints: none of the listed points ({_describe(points)}) is in any model"
        )
    return found


def _describe(points) -> str:
    parts = [listed(points.ids, 10)] if points.ids else []
    parts += [f"{a}..{b}" for a, b in points.ranges]
    return ", ".join(parts)


def vehicle_geometry(prepared) -> tuple[np.ndarray, np.ndarray] | None:
    """``(point_ids (n,) int64, xyz (n, 3) float64)`` from the models' geometry, or None.

    Every grid of any model's geometry, once; a point in several takes its position from the
    first model (flight-time order).
    """
    ids, xyz = [], []
    seen: set = set()
    for pm in prepared:
        g = pm.geometry
        if g is None:
            continue
        new = np.array([int(p) not in seen for p in g.point_ids.tolist()], dtype=bool)
        ids.append(g.point_ids[new])
        xyz.append(g.xyz[new])
        seen.update(g.point_ids.tolist())
    if not ids:
        return None
    pids = np.concatenate(ids)
    order = np.argsort(pids, kind="stable")
    return pids[order], np.concatenate(xyz)[order]


def _num(v):
    v = float(v)
    return v if math.isfinite(v) else None


@dataclasses.dataclass(frozen=True, eq=False)
class ManifestPick:
    """An automatic selection for a manifest and what it was made from.

    Attributes
    ----------
    result : SelectionResult
    candidates : CandidateSet
    blocks : list of (n_candidates, n_comp, k_j) float64
        Per-model mode shapes at the candidates (for baselines and plots).
    spec : GridpointSpec
        What was asked for.
    model_names : tuple of str
    n_modes : tuple of int
    geometry : (point_ids, xyz) or None
        Every vehicle point with a position (for plots), see :func:`vehicle_geometry`.
    """

    result: SelectionResult
    candidates: CandidateSet
    blocks: list
    spec: object
    model_names: tuple
    n_modes: tuple
    geometry: tuple | None

    def coordinates(self, point_ids) -> np.ndarray:
        """Basic coordinates (m, 3) of ``point_ids``; NaN rows where unknown."""
        if self.geometry is None:
            return np.full((np.size(point_ids), 3), np.nan)
        return positions(*self.geometry, point_ids)

    def notes(self) -> dict:
        """JSON-ready notes on the selection (for the table provenance)."""
        r = self.result
        q = r.chosen
        return {
            "gridpoint_method": "auto",
            "gridpoint_selection": r.method,
            "gridpoint_refined": bool(r.refined),
            "gridpoint_stop": r.stop,
            "gridpoint_ids": [int(p) for p in r.point_ids],
            "gridpoint_forced": [int(p) for p in r.forced],
            "gridpoint_count": int(q.n_points),
            "gridpoint_rows": int(q.n_rows),
            "gridpoint_components": list(self.candidates.components),
            "gridpoint_candidates": int(self.candidates.point_ids.size),
            "gridpoint_worst_cond": _num(q.worst_cond),
            "gridpoint_cond": {n: _num(c) for n, c in zip(self.model_names, q.cond, strict=True)},
            "gridpoint_evenly_spaced_worst_cond": _num(r.evenly_spaced.worst_cond),
            "gridpoint_all_candidates_worst_cond": _num(r.all_candidates.worst_cond),
        }

    def report(self, baseline: RandomBaseline, *, manifest: str, seed: int) -> dict:
        """The explanation ``lsqi-prep pick`` prints: points, per-model figures, comparisons.

        Parameters
        ----------
        baseline : RandomBaseline
            Random sets of the chosen size.
        manifest : str
            How to name the manifest.
        seed : int
            The random sets' seed.
        """
        r = self.result
        best = int(np.argmin(baseline.worst_cond))
        xyz = self.coordinates(r.point_ids)
        models = [
            {
                "name": name,
                "modes": int(self.n_modes[j]),
                "cond": _num(r.chosen.cond[j]),
                "sigma_min": _num(r.chosen.sigma_min[j]),
                "cond_before_refinement": _num(r.before_refinement.cond[j]),
                "cond_best_random_set": _num(baseline.cond[best, j]),
                "cond_evenly_spaced": _num(r.evenly_spaced.cond[j]),
                "sigma_min_evenly_spaced": _num(r.evenly_spaced.sigma_min[j]),
                "cond_all_candidates": _num(r.all_candidates.cond[j]),
                "sigma_min_all_candidates": _num(r.all_candidates.sigma_min[j]),
            }
            for j, name in enumerate(self.model_names)
        ]
        cands = self.candidates
        forced = set(r.forced.tolist())
        return {
            "manifest": manifest,
            "method": r.method,
            "refined": bool(r.refined),
            "stop": r.stop,
            "components": list(cands.components),
            "candidates": {
                "count": int(cands.point_ids.size),
                "dropped": {name: int(m.size) for name, m in cands.missing},
            },
            "points": [
                {
                    "id": int(pid),
                    "xyz": None if np.any(np.isnan(x)) else [float(v) for v in x],
                    "forced": int(pid) in forced,
                }
                for pid, x in zip(r.point_ids, xyz, strict=True)
            ],
            "rows": int(r.chosen.n_rows),
            "models": models,
            "worst_cond": {
                "chosen": _num(r.chosen.worst_cond),
                "before_refinement": _num(r.before_refinement.worst_cond),
                "best_random_set": _num(baseline.best_worst_cond),
                "median_random_set": _num(baseline.median_worst_cond),
                "evenly_spaced": _num(r.evenly_spaced.worst_cond),
                "all_candidates": _num(r.all_candidates.worst_cond),
            },
            "random_sets": {"count": int(baseline.worst_cond.size), "seed": int(seed)},
            "evenly_spaced_ids": [int(i) for i in r.evenly_spaced_ids],
        }


def pick_for_manifest(man, prepared, spec=None) -> ManifestPick:
    """Choose gridpoints automatically for a manifest's prepared models.

    Parameters
    ----------
    man : Manifest
        Its ``components`` and ``length_scale`` are used.
    prepared : list of prepare.PreparedModel
        Every model of the manifest, modes already selected and mass-normalized, basic frame.
    spec : GridpointSpec, optional
        The pool and options (default: the manifest's ``gridpoints``, read as ``method:
        auto`` whatever its method).

    Returns
    -------
    ManifestPick

    Raises
    ------
    SelectionError
        Too few shared candidates (naming the models and the points they lack), a condition
        target not met, or a model whose fit stays rank deficient on the chosen points.
    ManifestError
        Geometric filters without any geometry.
    """
    spec = man.gridpoints if spec is None else spec
    opts = spec.auto
    names = tuple(pm.spec.name for pm in prepared)
    modesets = [pm.modes for pm in prepared]
    comps = tuple(man.components)
    geo = vehicle_geometry(prepared)
    if geo is None and (opts.radius is not None or opts.box is not None):
        raise ManifestError(
            "gridpoints.candidates: radius/box filters need basic coordinates, but no model "
            "gives a 'geometry' file",
            path=str(man.path),
        )
    k = max(ms.n_modes for ms in modesets)
    cands = build_candidates(
        modesets,
        components=comps,
        pool=spec.points,
        load_path=opts.load_path,
        point_ids=None if geo is None else geo[0],
        xyz=None if geo is None else geo[1],
        radius=opts.radius,
        axis_point=opts.axis_point,
        axis_direction=opts.axis_direction,
        box=opts.box,
        exclude=opts.exclude,
        force=opts.force,
        min_points=math.ceil(k / len(comps)),
        model_names=names,
    )
    blocks = candidate_blocks(modesets, cands.point_ids, comps, man.length_scale)
    res = select_points(
        blocks,
        cands.point_ids,
        method=opts.method,
        count=opts.count,
        max_cond=opts.cond_below,
        max_count=opts.max_count,
        forced=cands.forced,
        xyz=cands.xyz,
        model_names=names,
        refine=opts.refine,
    )
    bad = [n for n, c in zip(names, res.chosen.cond, strict=True) if not math.isfinite(c)]
    if bad:
        raise SelectionError(
            f"gridpoints: the {res.chosen.n_points} chosen points leave the fit rank deficient "
            f"for model(s) {bad} (even all {cands.point_ids.size} shared candidates give worst "
            f"condition number {res.all_candidates.worst_cond:.3g}); widen the candidates or "
            "add components"
        )
    return ManifestPick(res, cands, blocks, spec, names, tuple(ms.n_modes for ms in modesets), geo)
