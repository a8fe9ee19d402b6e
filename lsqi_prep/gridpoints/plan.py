"""The manifest's gridpoints for a set of prepared models (``gridpoints:`` in the manifest).

Explicit lists: each model keeps the listed points it has (across a staging event the
upper-stage models have fewer); a listed id that none of the models using the list has is an
error.

``method: auto``: the points are chosen from candidates by a selection engine.  Manifest
layout (``lsqi_prep.manifest`` parses it into :class:`~lsqi_prep.manifest.AutoOptions`)::

    gridpoints:
      method: auto
      ranges: [[101, 155]]        # ids / ranges / file: the candidate pool (default: every point)
      count: 12                   # points; or cond_below: 100 (fewest points reaching it);
                                  #   default ceil(1.5 k) rows
      share: segment              # segment (default) | model | all: which models share a list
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

A segment of the manifest (``segments:``) may give its own ``gridpoints`` in the same layout.
``components`` and ``length_scale`` are the manifest's own (the prepared models' rotational rows
are already scaled).  Basic coordinates come from the models' ``geometry`` files (for a point
in several, the first model in flight-time order).

Which models share a list, and which points can be chosen
---------------------------------------------------------
The models that share one list form a *group*: with ``share: segment`` the models of one
segment between topology events (:mod:`lsqi_prep.segments`), with ``share: model`` each model,
with ``share: all`` every model whose gridpoints are this specification.  A group's list is
chosen jointly over its models (the sum of their ``log det``), from the points every one of its
models has with every requested component.  The runtime forms a transition ``a -> b`` from the
source's shapes at the *target's* fit DOFs (MATH.md section 6), so the candidates of a group are
further restricted to the points that the source of every planned transition into the group has;
nothing more.  Across a separation the liftoff models therefore keep their own well-spread
points instead of the upper-stage grids that every model has (``share: all``, the rule before
segments, is there for comparison).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from ..errors import ManifestError, SelectionError, listed
from ..geometry import positions
from ..prepare import model_dofs
from ..segments import Segment, plan_segments, segment_of
from .baselines import RandomBaseline
from .candidates import CandidateSet, build_candidates
from .quality import candidate_blocks
from .select import SelectionResult, select_points


@dataclasses.dataclass(frozen=True, eq=False)
class Group:
    """Models that share one gridpoint list.

    Attributes
    ----------
    name : str
        The segment's name, the model's name (``share: model``) or ``"all models"``.
    models : tuple of str
        In flight order.
    spec : GridpointSpec
    event : Event or None
        The event that starts the group (its first segment's).
    sources : tuple of str
        Models outside the group that are sources of planned transitions into it: the
        group's points must exist in them too.
    """

    name: str
    models: tuple
    spec: object
    event: object
    sources: tuple


def gridpoint_groups(man, segments: tuple[Segment, ...]) -> list[Group]:
    """The groups of models sharing a gridpoint list (see the module docstring)."""
    groups: list[tuple[str, list[str], object, object]] = []
    shared: dict[int, int] = {}  # id(spec) -> group position for share: all
    for seg in segments:
        spec = man.gridpoints_for(seg.models[0])
        share = spec.auto.share if spec.method == "auto" else "segment"
        if share == "all":
            if id(spec) in shared:
                groups[shared[id(spec)]][1].extend(seg.models)
                continue
            shared[id(spec)] = len(groups)
            groups.append(("all models", list(seg.models), spec, seg.event))
        elif share == "model":
            for i, m in enumerate(seg.models):
                groups.append((m, [m], spec, seg.event if i == 0 else None))
        else:
            groups.append((seg.name, list(seg.models), spec, seg.event))
    if sum(1 for g in groups if g[0] == "all models") > 1:
        groups = [
            (f"all models ({g[1][0]}..{g[1][-1]})" if g[0] == "all models" else g[0], *g[1:])
            for g in groups
        ]
    out = []
    for name, models, spec, event in groups:
        inside = set(models)
        sources = tuple(
            dict.fromkeys(
                t.from_ for t in man.transitions if t.to in inside and t.from_ not in inside
            )
        )
        out.append(Group(name, tuple(models), spec, event, sources))
    return out


def choose_gridpoints(man, prepared, segments, given=None) -> tuple[dict, dict]:
    """The fit points of every prepared model, and notes on how they were chosen.

    Parameters
    ----------
    man : Manifest
    prepared : list of prepare.PreparedModel
        Every model of the manifest (modes selected, mass-normalized, basic frame).
    segments : tuple of Segment
        :func:`lsqi_prep.segments.plan_segments` of these models.
    given : (dict, dict), optional
        ``(points, notes)`` by model name chosen already (e.g. jointly over the dispersions of
        a set); a group all of whose models are given is not chosen again.

    Returns
    -------
    points : dict of str to list of int
        Per model name, in order (explicit: as listed; auto: as chosen, forced first).
    notes : dict of str to dict
        Per model name, JSON-ready figures for the table provenance (see
        :meth:`GroupPick.notes`).
    """
    by = {pm.spec.name: pm for pm in prepared}
    points, notes = {}, {}
    explicit: dict[int, list] = {}
    for g in gridpoint_groups(man, segments):
        if given is not None and all(m in given[0] for m in g.models):
            for m in g.models:
                points[m] = [int(p) for p in given[0][m]]
                notes[m] = dict(given[1].get(m, {}))
            continue
        if g.spec.method == "explicit":
            explicit.setdefault(id(g.spec), [g.spec, []])[1].extend(g.models)
            continue
        gp = pick_group(man, prepared, g)
        chosen = [int(i) for i in gp.result.point_ids]
        for m in g.models:
            points[m] = chosen
            notes[m] = {**gp.notes(), "segment": segment_of(segments, m).name}
    for spec, models in explicit.values():
        found = _explicit(spec.points, [by[m] for m in models])
        for m in models:
            points[m] = found
            notes[m] = {"gridpoint_method": "explicit", "segment": segment_of(segments, m).name}
    return points, notes


@dataclasses.dataclass(frozen=True, eq=False)
class FitPlan:
    """Where each model's fit looks, and what its transitions read.

    Attributes
    ----------
    points : dict of str to list of int
        Per model, its gridpoints (:func:`choose_gridpoints`).
    dofs : dict of str to (m, 2) int64
        Per model, its fit DOFs: the points it has, with the manifest's components
        (:func:`lsqi_prep.prepare.model_dofs`).
    transfer : dict of str to (t, 2) int64
        Per model, the DOFs beyond its own that its planned transitions read (the targets'
        fit DOFs); possibly empty.
    notes : dict of str to dict
        Per model, how its gridpoints were chosen (for the table provenance).
    """

    points: dict
    dofs: dict
    transfer: dict
    notes: dict


def plan_fit(man, prepared, segments, given=None) -> FitPlan:
    """The gridpoints, fit DOFs and transfer DOFs of every model (what build and check use).

    ``given``: gridpoints chosen already for some models, ``(points, notes)`` by model name
    (see :func:`choose_gridpoints`).

    Raises
    ------
    SelectionError
        The gridpoints cannot be chosen, or the source of a planned transition lacks some of
        its target's fit DOFs.
    """
    points, notes = choose_gridpoints(man, prepared, segments, given)
    by = {pm.spec.name: pm for pm in prepared}
    dofs = {n: model_dofs(pm.modes, points[n], man.components) for n, pm in by.items()}
    transfer = {}
    for name, pm in by.items():
        own = set(map(tuple, dofs[name].tolist()))
        extra: dict = {}
        for t in man.transitions:
            if t.from_ == name:
                for row in map(tuple, dofs[t.to].tolist()):
                    if row not in own:
                        extra.setdefault(row, t.to)
        have = set(map(tuple, pm.modes.dofs.tolist()))
        missing = [r for r in extra if r not in have]
        if missing:
            raise SelectionError(
                f"transition {name} -> {extra[missing[0]]}: model {name!r} lacks "
                f"{len(missing)} of the target's fit DOFs (point.component): "
                f"{listed(f'{p}.{c}' for p, c in missing)}; a transition needs every target "
                "DOF in the source (choose the target's gridpoints among the source's points)"
            )
        transfer[name] = np.array(list(extra), dtype=np.int64).reshape(-1, 2)
    return FitPlan(points, dofs, transfer, notes)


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


def _event(ev) -> dict | None:
    if ev is None:
        return None
    return {
        "label": ev.label,
        "named": bool(ev.named),
        "before": ev.before,
        "after": ev.after,
        "leaving": int(ev.leaving.size),
        "arriving": int(ev.arriving.size),
    }


@dataclasses.dataclass(frozen=True, eq=False)
class GroupPick:
    """An automatic selection for one group of models and what it was made from.

    Attributes
    ----------
    group : Group
    result : SelectionResult
    candidates : CandidateSet
    blocks : list of (n_candidates, n_comp, k_j) float64
        Per-model mode shapes at the candidates (for baselines and plots).
    n_modes : tuple of int
    geometry : (point_ids, xyz) or None
        Every vehicle point with a position (for plots), see :func:`vehicle_geometry`.
    """

    group: Group
    result: SelectionResult
    candidates: CandidateSet
    blocks: list
    n_modes: tuple
    geometry: tuple | None

    @property
    def model_names(self) -> tuple:
        return self.group.models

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
            "gridpoint_group": self.group.name,
            "gridpoint_share": self.group.spec.auto.share,
            "gridpoint_selection": r.method,
            "gridpoint_refined": bool(r.refined),
            "gridpoint_stop": r.stop,
            "gridpoint_ids": [int(p) for p in r.point_ids],
            "gridpoint_forced": [int(p) for p in r.forced],
            "gridpoint_count": int(q.n_points),
            "gridpoint_rows": int(q.n_rows),
            "gridpoint_components": list(self.candidates.components),
            "gridpoint_candidates": int(self.candidates.point_ids.size),
            "gridpoint_constrained_by": list(self.group.sources),
            "gridpoint_worst_cond": _num(q.worst_cond),
            "gridpoint_cond": {n: _num(c) for n, c in zip(self.model_names, q.cond, strict=True)},
            "gridpoint_evenly_spaced_worst_cond": _num(r.evenly_spaced.worst_cond),
            "gridpoint_all_candidates_worst_cond": _num(r.all_candidates.worst_cond),
        }

    def report(self, baseline: RandomBaseline) -> dict:
        """The explanation of one group ``lsqi-prep pick`` prints: points, per-model figures,
        comparisons with ``baseline`` (random sets of the chosen size)."""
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
        g = self.group
        return {
            "name": g.name,
            "models": models,
            "event": _event(g.event),
            "share": g.spec.auto.share,
            "method": r.method,
            "refined": bool(r.refined),
            "stop": r.stop,
            "components": list(cands.components),
            "candidates": {
                "count": int(cands.point_ids.size),
                "dropped": {name: int(m.size) for name, m in cands.missing},
                "constrained_by": list(g.sources),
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
            "worst_cond": {
                "chosen": _num(r.chosen.worst_cond),
                "before_refinement": _num(r.before_refinement.worst_cond),
                "best_random_set": _num(baseline.best_worst_cond),
                "median_random_set": _num(baseline.median_worst_cond),
                "evenly_spaced": _num(r.evenly_spaced.worst_cond),
                "all_candidates": _num(r.all_candidates.worst_cond),
            },
            "evenly_spaced_ids": [int(i) for i in r.evenly_spaced_ids],
        }


@dataclasses.dataclass(frozen=True, eq=False)
class ManifestPick:
    """Automatic selections for every group of a manifest's models.

    Attributes
    ----------
    groups : tuple of GroupPick
        In flight order.
    common : GroupPick or str or None
        With more than one group: the same selection over every model at once, from the
        points all of them have (the common-points rule), or why it cannot be made.
    geometry : (point_ids, xyz) or None
    """

    groups: tuple
    common: object
    geometry: tuple | None

    def report(self, baselines, *, manifest: str, seed: int) -> dict:
        """The document ``lsqi-prep pick --json`` prints.

        Parameters
        ----------
        baselines : sequence of RandomBaseline
            One per group.
        manifest : str
            How to name the manifest.
        seed : int
            The random sets' seed.
        """
        segs = [g.report(b) for g, b in zip(self.groups, baselines, strict=True)]
        worst = {m["name"]: m["cond"] for s in segs for m in s["models"] if m["cond"] is not None}
        doc = {
            "manifest": manifest,
            "segments": segs,
            "worst_cond": _num(max(worst.values())) if worst else None,
            "random_sets": {
                "count": int(baselines[0].worst_cond.size) if baselines else 0,
                "seed": int(seed),
            },
            "common_points_rule": None,
        }
        if isinstance(self.common, GroupPick):
            q = self.common.result.chosen
            doc["common_points_rule"] = {
                "candidates": int(self.common.candidates.point_ids.size),
                "points": int(q.n_points),
                "worst_cond": _num(q.worst_cond),
                "cond": {n: _num(c) for n, c in zip(self.common.model_names, q.cond, strict=True)},
            }
        elif isinstance(self.common, str):
            doc["common_points_rule"] = {"error": self.common}
        return doc


def pick_group(man, prepared, group: Group) -> GroupPick:
    """Choose gridpoints automatically for one group of a manifest's prepared models.

    Parameters
    ----------
    man : Manifest
        Its ``components`` are used.
    prepared : list of prepare.PreparedModel
        Every model of the manifest, modes already selected and mass-normalized, basic frame,
        rotations scaled.
    group : Group
        Its ``spec`` gives the pool and options (read as ``method: auto`` whatever its
        method).

    Raises
    ------
    SelectionError
        Too few candidates (naming the models and the points they lack), a condition target
        not met, or a model whose fit stays rank deficient on the chosen points.
    ManifestError
        Geometric filters without any geometry.
    """
    spec = group.spec
    opts = spec.auto
    by = {pm.spec.name: pm for pm in prepared}
    members = [by[m] for m in group.models]
    modesets = [pm.modes for pm in members]
    outside = [by[m].modes for m in group.sources]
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
        modesets + outside,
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
        model_names=group.models + tuple(f"{m} (source of a transition)" for m in group.sources),
    )
    blocks = candidate_blocks(modesets, cands.point_ids, comps)
    where = f"gridpoints ({group.name})"
    try:
        res = select_points(
            blocks,
            cands.point_ids,
            method=opts.method,
            count=opts.count,
            max_cond=opts.cond_below,
            max_count=opts.max_count,
            forced=cands.forced,
            xyz=cands.xyz,
            model_names=group.models,
            refine=opts.refine,
        )
    except SelectionError as e:
        raise SelectionError(f"{where}: {e}") from None
    bad = [n for n, c in zip(group.models, res.chosen.cond, strict=True) if not math.isfinite(c)]
    if bad:
        raise SelectionError(
            f"{where}: the {res.chosen.n_points} chosen points leave the fit rank deficient "
            f"for model(s) {bad} (even all {cands.point_ids.size} candidates give worst "
            f"condition number {res.all_candidates.worst_cond:.3g}); widen the candidates, "
            "add components, or leave out the modes the components do not observe "
            "(modes: {observed: 0.1})"
        )
    return GroupPick(group, res, cands, blocks, tuple(ms.n_modes for ms in modesets), geo)


def choose_jointly(man, read: dict) -> tuple[tuple[dict, dict], dict]:
    """One set of gridpoints per group for every dispersion of a set (``dispersions.gridpoints:
    joint``), chosen over the dispersions read.

    Parameters
    ----------
    man : Manifest
        The dispersed manifest.
    read : dict
        Dispersion id -> ``(models, points)``: its models in flight order (only the rows a
        selection can use are needed, :func:`lsqi_prep.load.fit_rows`) and each model's point
        ids at the pool (what the segments are planned from), in the order of the sample.

    Returns
    -------
    (points, notes), figures
        ``points`` and ``notes`` by model name for the automatic groups (what
        :func:`plan_fit` takes as ``given``); ``figures`` for ``index.json`` and provenance.
    """
    over = list(read)
    segments = plan_segments(man, read[over[0]][1])
    models = [
        dataclasses.replace(pm, spec=dataclasses.replace(pm.spec, name=f"{d}/{pm.spec.name}"))
        for d in over
        for pm in read[d][0]
    ]
    points, notes, cond, groups = {}, {}, {}, []
    for g in gridpoint_groups(man, segments):
        if g.spec.method != "auto":
            continue
        joint = Group(
            g.name,
            tuple(f"{d}/{m}" for d in over for m in g.models),
            g.spec,
            g.event,
            tuple(f"{d}/{m}" for d in over for m in g.sources),
        )
        pick = pick_group(man, models, joint)
        n = pick.notes()
        cond.update(n.pop("gridpoint_cond"))
        n["gridpoint_joint_over"] = over
        ids = [int(p) for p in pick.result.point_ids]
        for m in g.models:
            points[m] = ids
            notes[m] = {**n, "segment": segment_of(segments, m).name}
        groups.append(
            {
                "name": g.name,
                "models": list(g.models),
                "ids": ids,
                "worst_cond": n["gridpoint_worst_cond"],
            }
        )
    figures = {
        "selection": "joint",
        "method": "auto",
        "over": over,
        "ids": list(dict.fromkeys(p for g in groups for p in g["ids"])),
        "worst_cond": max(g["worst_cond"] for g in groups),
        "cond": cond,
        "groups": groups,
    }
    return (points, notes), figures


def pick_for_manifest(man, prepared, segments) -> ManifestPick:
    """Choose gridpoints automatically for every group of a manifest's prepared models.

    Every gridpoint specification is read as ``method: auto``.  With more than one group the
    common-points rule (one list for all models, from the points all of them have) is chosen
    too, for comparison (:attr:`ManifestPick.common`).
    """
    groups = gridpoint_groups(man, segments)
    picks = tuple(pick_group(man, prepared, g) for g in groups)
    common = None
    if len(groups) > 1:
        everyone = Group(
            "all models", tuple(pm.spec.name for pm in prepared), man.gridpoints, None, ()
        )
        try:
            common = pick_group(man, prepared, everyone)
        except SelectionError as e:
            common = str(e)
    return ManifestPick(picks, common, vehicle_geometry(prepared))
