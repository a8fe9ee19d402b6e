"""Candidate point sets for gridpoint selection.

A candidate set is built from a pool of ids (:class:`~lsqi_prep.ids.IdSet`: ids and
inclusive ranges, never expanded), a named list of load-path grids, and geometric filters on
basic coordinates (within a radius of the vehicle axis, within a box).  Exclusions are removed,
forced inclusions added, and the result is restricted to the points that every participating
model has with all requested components.  Across a staging event the models with fewer points
(the upper stage) therefore decide: the set is the intersection.

Geometry is passed as plain arrays (``point_ids`` (n,) and ``xyz`` (n, 3) in the basic frame),
so this module needs no geometry reader.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

import numpy as np

from ..arrays import frozen
from ..errors import SelectionError
from ..geometry import positions
from ..ids import IdSet, check_ids

_SHOW = 8  # ids shown per model in error messages


@dataclasses.dataclass(frozen=True, eq=False)
class CandidateSet:
    """Candidate points shared by all models.

    Attributes
    ----------
    point_ids : (n,) int64
        Sorted candidate ids (forced points included).
    forced : (n_forced,) int64
        Forced points in the order given.
    xyz : (n, 3) float64 or None
        Basic coordinates aligned with ``point_ids`` when coordinates were given for all.
    missing : tuple of (str, (m,) int64)
        Per model (by name): requested points it lacked (or lacked a component at), which
        were dropped from the set.
    components : tuple of int
    """

    point_ids: np.ndarray
    forced: np.ndarray
    xyz: np.ndarray | None
    missing: tuple
    components: tuple


def _ids(values, field: str) -> np.ndarray:
    return np.asarray(check_ids(values, field), dtype=np.int64)


def _geometry(point_ids, xyz) -> tuple[np.ndarray, np.ndarray]:
    pids = np.asarray(point_ids, dtype=np.int64).reshape(-1)
    x = np.asarray(xyz, dtype=np.float64)
    if x.shape != (pids.size, 3):
        raise SelectionError(f"xyz: expected shape ({pids.size}, 3), found {x.shape}")
    return pids, x


def radial_distance(xyz, axis_point, axis_direction) -> np.ndarray:
    """Distance of each point from the line through ``axis_point`` along ``axis_direction``.

    Parameters
    ----------
    xyz : (n, 3) float64
    axis_point, axis_direction : (3,) float64
        Basic-frame point on the vehicle axis and the axis direction (any nonzero length).

    Returns
    -------
    (n,) float64, model length units.
    """
    d = np.asarray(axis_direction, dtype=np.float64).reshape(3)
    nrm = np.linalg.norm(d)
    if not (np.isfinite(nrm) and nrm > 0):
        raise SelectionError(f"axis_direction: expected a nonzero 3-vector, found {d.tolist()}")
    d = d / nrm
    rel = np.asarray(xyz, dtype=np.float64).reshape(-1, 3) - np.asarray(
        axis_point, dtype=np.float64
    ).reshape(3)
    return np.linalg.norm(rel - np.outer(rel @ d, d), axis=1)


def within_radius(point_ids, xyz, radius: float, axis_point, axis_direction) -> np.ndarray:
    """Ids within ``radius`` of the vehicle axis (inclusive): (m,) int64 sorted."""
    pids, x = _geometry(point_ids, xyz)
    if not (np.isfinite(radius) and radius >= 0):
        raise SelectionError(f"radius: expected a finite length >= 0, found {radius!r}")
    return np.unique(pids[radial_distance(x, axis_point, axis_direction) <= radius])


def within_box(point_ids, xyz, box) -> np.ndarray:
    """Ids inside ``box = [xmin, xmax, ymin, ymax, zmin, zmax]`` (inclusive): (m,) int64 sorted."""
    pids, x = _geometry(point_ids, xyz)
    b = np.asarray(box, dtype=np.float64).reshape(-1)
    if b.size != 6 or np.any(b[1::2] < b[0::2]) or np.any(np.isnan(b)):
        raise SelectionError(
            f"box: expected [xmin, xmax, ymin, ymax, zmin, zmax] with min <= max, "
            f"found {np.asarray(box).tolist()}"
        )
    inside = np.all((x >= b[0::2]) & (x <= b[1::2]), axis=1)
    return np.unique(pids[inside])


def points_with_components(modeset, components: Sequence[int]) -> np.ndarray:
    """Ids of points at which ``modeset`` has every one of ``components``: (m,) int64 sorted."""
    comps = np.asarray(list(components), dtype=np.int64)
    d = modeset.dofs
    have = None
    for c in comps:
        p = np.unique(d[d[:, 1] == c, 0])
        have = p if have is None else np.intersect1d(have, p, assume_unique=True)
    return have if have is not None else np.zeros(0, np.int64)


def build_candidates(
    modesets: Sequence,
    *,
    components: Sequence[int] = (2, 3),
    pool: IdSet | None = None,
    load_path=None,
    point_ids=None,
    xyz=None,
    radius: float | None = None,
    axis_point=(0.0, 0.0, 0.0),
    axis_direction=(1.0, 0.0, 0.0),
    box=None,
    exclude=(),
    force=(),
    min_points: int = 1,
    model_names: Sequence[str] | None = None,
) -> CandidateSet:
    """The candidate point set shared by all participating models.

    Parameters
    ----------
    modesets : sequence of ModeSet
        Every model that takes part (e.g. both sides of a staging event).
    components : sequence of int
        Components each candidate must have in every model.
    pool : IdSet, optional
        The points that may be chosen (ids and inclusive ranges, intersected with the points
        the models have).  None or empty: every point of any model.
    load_path : ids, optional
        A named list of load-path grids, united with the pool.
    point_ids, xyz : (n,) int, (n, 3) float64
        Basic coordinates for the geometric filters and the returned ``xyz``.
    radius : float, optional
        Keep points within ``radius`` of the axis through ``axis_point`` along
        ``axis_direction`` (basic frame).
    box : [xmin, xmax, ymin, ymax, zmin, zmax], optional
        Keep points inside the box.  Filters apply together (intersection); points without
        coordinates fail a geometric filter.
    exclude : ids
        Removed from the pool.
    force : ids
        Always candidates (and meant to be passed on as forced selections); must not be
        excluded and must exist in every model.
    min_points : int
        Fewest candidates acceptable (e.g. ``ceil(k / n_comp)``).
    model_names : sequence of str, optional
        For messages (default: each mode set's ``describe()``).

    Returns
    -------
    CandidateSet

    Raises
    ------
    SelectionError
        When the set ends empty or smaller than ``min_points`` (naming which models lacked
        which points), or a forced point is excluded or missing from a model.
    """
    if len(modesets) == 0:
        raise SelectionError("modesets: expected at least one mode set, found none")
    names = tuple(model_names) if model_names is not None else tuple(m.describe() for m in modesets)
    if len(names) != len(modesets):
        raise SelectionError(f"model_names: expected {len(modesets)} names, found {len(names)}")
    comps = tuple(int(c) for c in components)
    if not comps or any(c < 1 or c > 6 for c in comps):
        raise SelectionError(f"components: expected components in 1..6, found {list(comps)}")

    everywhere = np.unique(np.concatenate([m.point_ids for m in modesets]))
    if pool or load_path is not None:
        listed = pool.select(everywhere) if pool else np.zeros(0, np.int64)
        lp = np.zeros(0, np.int64) if load_path is None else _ids(load_path, "load_path")
        pool = np.union1d(listed, lp)
        origin = "the requested points"
    else:
        pool = everywhere
        origin = "the points of any model"

    geo = None
    if point_ids is not None or xyz is not None:
        if point_ids is None or xyz is None:
            raise SelectionError("point_ids and xyz: give both or neither")
        geo = _geometry(point_ids, xyz)
    if radius is not None or box is not None:
        if geo is None:
            raise SelectionError("radius/box: geometric filters need point_ids and xyz")
        if radius is not None:
            pool = np.intersect1d(pool, within_radius(*geo, radius, axis_point, axis_direction))
        if box is not None:
            pool = np.intersect1d(pool, within_box(*geo, box))

    excl = np.unique(_ids(exclude, "exclude"))
    forced = _ids(force, "force")
    if np.unique(forced).size != forced.size:
        raise SelectionError(f"force: repeated point ids in {forced.tolist()}")
    clash = np.intersect1d(forced, excl)
    if clash.size:
        raise SelectionError(f"force and exclude: point(s) in both: {clash[:_SHOW].tolist()}")
    pool = np.union1d(np.setdiff1d(pool, excl), forced)

    missing = []
    kept = pool
    for name, ms in zip(names, modesets, strict=True):
        have = points_with_components(ms, comps)
        lack = np.setdiff1d(pool, have)
        lack_forced = np.intersect1d(forced, lack)
        if lack_forced.size:
            raise SelectionError(
                f"force: {name} lacks component(s) {list(comps)} at forced point(s) "
                f"{lack_forced[:_SHOW].tolist()}"
            )
        if lack.size:
            missing.append((name, frozen(lack)))
        kept = np.setdiff1d(kept, lack)

    if kept.size < max(1, int(min_points)):
        detail = "; ".join(
            f"{name} lacks {lack.size}: {lack[:_SHOW].tolist()}"
            + (" ..." if lack.size > _SHOW else "")
            for name, lack in missing
        )
        raise SelectionError(
            f"candidates: {kept.size} point(s) left, {max(1, int(min_points))} needed, from "
            f"{pool.size} of {origin} after filters and exclusions, restricted to points with "
            f"component(s) {list(comps)} in every model" + (f" ({detail})" if detail else "")
        )

    out_xyz = None
    if geo is not None:
        gp, gx = geo
        order = np.argsort(gp, kind="stable")
        xyz_kept = positions(gp[order], gx[order], kept)
        if not np.any(np.isnan(xyz_kept)):
            out_xyz = frozen(xyz_kept)
    return CandidateSet(
        point_ids=frozen(kept),
        forced=frozen(forced),
        xyz=out_xyz,
        missing=tuple(missing),
        components=comps,
    )
