"""Candidate point sets for gridpoint selection.

A candidate set is built from any of: explicit ids, inclusive id ranges, files of ids, a named
list of load-path grids, and geometric filters on basic coordinates (within a radius of the
vehicle axis, within a box).  Exclusions are removed, forced inclusions added, and the result
is restricted to the points that every participating model has with all requested components.
Across a staging event the models with fewer points (the upper stage) therefore decide: the
set is the intersection.

Geometry is passed as plain arrays (``point_ids`` (n,) and ``xyz`` (n, 3) in the basic frame),
so this module needs no geometry reader.
"""

from __future__ import annotations

import dataclasses
import re
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from .arrays import frozen
from .errors import ManifestError, ReadError, SelectionError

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
    try:
        a = np.asarray(list(values), dtype=np.float64).reshape(-1)
    except (TypeError, ValueError) as exc:
        raise ManifestError(f"{field}: expected a list of point ids, found {values!r}") from exc
    if a.size and (not np.all(np.isfinite(a)) or np.any(a != np.rint(a)) or np.any(a < 1)):
        raise ManifestError(f"{field}: expected positive integer point ids, found {values!r}")
    return a.astype(np.int64)


def read_id_file(path: str | Path) -> np.ndarray:
    """Point ids from a text file.

    Ids are separated by whitespace, commas or newlines; ``#`` starts a comment.

    Returns
    -------
    (n,) int64 in file order.

    Raises
    ------
    ReadError
        Naming the file and line of a token that is not a positive integer, or an empty file.
    """
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as exc:
        raise ReadError(f"cannot read the id file: {exc.strerror}", path=path) from exc
    out: list[int] = []
    for lineno, line in enumerate(text.splitlines(), start=1):
        body = line.split("#", 1)[0]
        for tok in re.split(r"[\s,]+", body.strip()):
            if not tok:
                continue
            if not re.fullmatch(r"\+?\d+", tok) or int(tok) < 1:
                raise ReadError(
                    f"expected a point id (positive integer), found {tok!r}", path=path, line=lineno
                )
            out.append(int(tok))
    if not out:
        raise ReadError("expected point ids, found none", path=path)
    return np.array(out, dtype=np.int64)


def ids_from_ranges(ranges, field: str = "ranges") -> np.ndarray:
    """Ids of inclusive ranges ``[[first, last], ...]``: (n,) int64, sorted, distinct."""
    parts = []
    for i, r in enumerate(ranges):
        try:
            a, b = (int(v) for v in r)
            ok = all(float(v) == int(v) for v in r)
        except (TypeError, ValueError):
            ok = False
        if not ok or a < 1 or b < a:
            raise ManifestError(
                f"{field}[{i}]: expected [first, last] with 1 <= first <= last, found {r!r}"
            )
        parts.append(np.arange(a, b + 1, dtype=np.int64))
    return np.unique(np.concatenate(parts)) if parts else np.zeros(0, np.int64)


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
        raise ManifestError(f"axis_direction: expected a nonzero 3-vector, found {d.tolist()}")
    d = d / nrm
    rel = np.asarray(xyz, dtype=np.float64).reshape(-1, 3) - np.asarray(
        axis_point, dtype=np.float64
    ).reshape(3)
    return np.linalg.norm(rel - np.outer(rel @ d, d), axis=1)


def within_radius(point_ids, xyz, radius: float, axis_point, axis_direction) -> np.ndarray:
    """Ids within ``radius`` of the vehicle axis (inclusive): (m,) int64 sorted."""
    pids, x = _geometry(point_ids, xyz)
    if not (np.isfinite(radius) and radius >= 0):
        raise ManifestError(f"radius: expected a finite length >= 0, found {radius!r}")
    return np.unique(pids[radial_distance(x, axis_point, axis_direction) <= radius])


def within_box(point_ids, xyz, box) -> np.ndarray:
    """Ids inside ``box = [xmin, xmax, ymin, ymax, zmin, zmax]`` (inclusive): (m,) int64 sorted."""
    pids, x = _geometry(point_ids, xyz)
    b = np.asarray(box, dtype=np.float64).reshape(-1)
    if b.size != 6 or np.any(b[1::2] < b[0::2]) or np.any(np.isnan(b)):
        raise ManifestError(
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
    ids=None,
    ranges=None,
    id_files: Sequence[str | Path] = (),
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
    ids, ranges, id_files, load_path : optional
        Inclusion lists: explicit ids; inclusive ``[[first, last], ...]``; files of ids (see
        :func:`read_id_file`); a named list of load-path grids (ids).  When none is given the
        pool is every point of any model.  Several are united.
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
    ManifestError, ReadError
        Malformed ids, ranges, box, or id files.
    """
    if len(modesets) == 0:
        raise SelectionError("modesets: expected at least one mode set, found none")
    names = tuple(model_names) if model_names is not None else tuple(m.describe() for m in modesets)
    if len(names) != len(modesets):
        raise SelectionError(f"model_names: expected {len(modesets)} names, found {len(names)}")
    comps = tuple(int(c) for c in components)
    if not comps or any(c < 1 or c > 6 for c in comps):
        raise SelectionError(f"components: expected components in 1..6, found {list(comps)}")

    parts = []
    if ids is not None:
        parts.append(_ids(ids, "ids"))
    if ranges is not None:
        parts.append(ids_from_ranges(ranges))
    for f in id_files:
        parts.append(read_id_file(f))
    if load_path is not None:
        parts.append(_ids(load_path, "load_path"))
    if parts:
        pool = np.unique(np.concatenate(parts))
        origin = "the requested points"
    else:
        pool = np.unique(np.concatenate([m.point_ids for m in modesets]))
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
        pos = np.searchsorted(gp, kept, sorter=order)
        pos = np.clip(pos, 0, max(gp.size - 1, 0))
        found = gp.size > 0 and np.all(gp[order[pos]] == kept)
        if found:
            out_xyz = frozen(gx[order[pos]])
    return CandidateSet(
        point_ids=frozen(kept),
        forced=frozen(forced),
        xyz=out_xyz,
        missing=tuple(missing),
        components=comps,
    )
