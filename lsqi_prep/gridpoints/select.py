"""The selection front end: :func:`select_points` checks its arguments once, then runs an
engine (:mod:`.dopt`, :mod:`.efi`, :mod:`.qr`), the optional exchange pass (:mod:`.exchange`)
and the comparisons (:mod:`.baselines`), and returns a frozen :class:`SelectionResult`.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence

import numpy as np

from ..arrays import frozen
from ..errors import SelectionError
from . import SELECTION_METHODS as METHODS
from .baselines import axial_coordinate, evenly_spaced
from .dopt import dopt_order
from .efi import efi_order
from .exchange import exchange, exchange_cost, exchange_pool
from .qr import qr_order
from .quality import FitQuality, check_blocks, fit_quality, worst_cond


@dataclasses.dataclass(frozen=True, eq=False)
class SelectionResult:
    """A gridpoint selection and how good it is.

    Attributes
    ----------
    point_ids : (m,) int64
        Chosen points in the order chosen (forced points first).
    index : (m,) int64
        Their positions in the candidate list.
    method : str
        ``"dopt"``, ``"efi"`` or ``"qr"``.
    stop : str
        ``"count"`` (the requested or default count) or ``"max_cond"`` (condition target met).
    refined : bool
        Whether the condition-number exchange pass ran (``point_ids`` is then no longer the
        method's raw order: exchanged points take the place of the ones they replaced).
    forced : (n_forced,) int64
        Forced points (a prefix of ``point_ids``).
    model_names : tuple of str
    chosen : FitQuality
        The selection.
    before_refinement : FitQuality
        The method's own choice before the exchange pass (same as ``chosen`` if none ran).
    all_candidates : FitQuality
        Every candidate (the best attainable sigma_min, typically the best condition).
    evenly_spaced : FitQuality
        The same number of evenly spaced candidates, for comparison.
    evenly_spaced_ids : (m,) int64
    """

    point_ids: np.ndarray
    index: np.ndarray
    method: str
    stop: str
    refined: bool
    forced: np.ndarray
    model_names: tuple
    chosen: FitQuality
    before_refinement: FitQuality
    all_candidates: FitQuality
    evenly_spaced: FitQuality
    evenly_spaced_ids: np.ndarray

    def summary(self) -> dict:
        """Plain-Python figures (for logs and JSON)."""

        def fq(q: FitQuality) -> dict:
            return {
                "n_points": q.n_points,
                "n_rows": q.n_rows,
                "cond": dict(zip(self.model_names, q.cond.tolist(), strict=True)),
                "sigma_min": dict(zip(self.model_names, q.sigma_min.tolist(), strict=True)),
                "log_det": dict(zip(self.model_names, q.log_det.tolist(), strict=True)),
            }

        return {
            "method": self.method,
            "stop": self.stop,
            "refined": self.refined,
            "point_ids": self.point_ids.tolist(),
            "forced": self.forced.tolist(),
            "chosen": fq(self.chosen),
            "before_refinement": fq(self.before_refinement),
            "all_candidates": fq(self.all_candidates),
            "evenly_spaced": fq(self.evenly_spaced),
        }


# --------------------------------------------------------------------------- public entry point
def select_points(
    blocks,
    point_ids,
    *,
    method: str = "dopt",
    count: int | None = None,
    max_cond: float | None = None,
    max_count: int | None = None,
    forced: Sequence[int] = (),
    xyz=None,
    axis_direction=None,
    model_names: Sequence[str] | None = None,
    efi_fraction: float = 0.1,
    lazy: bool = True,
    refine: bool | str = "auto",
    refine_pool: int = 256,
) -> SelectionResult:
    """Choose fit gridpoints shared by all models.

    Parameters
    ----------
    blocks : list of (n_points, n_comp, k_j) float64
        Per-model mode shapes at the candidate points (see :func:`candidate_blocks`).
    point_ids : (n_points,) int
        Candidate point ids, one per block row.
    method : {"dopt", "efi", "qr"}
    count : int, optional
        Number of points.  Default (with no ``max_cond``): ``ceil(ceil(1.5 k) / n_comp)``,
        i.e. at least 1.5 k rows, with ``k`` the largest mode count.
    max_cond : float, optional
        Instead of a count: the fewest points (never fewer rows than modes) whose worst
        per-model condition number is <= ``max_cond``.
    max_count : int, optional
        Upper bound on the points tried with ``max_cond`` (default: all candidates).
    forced : sequence of int
        Point ids always selected; selection continues from them.
    xyz : (n_points, 3) float64, optional
        Basic coordinates of the candidates: the evenly spaced comparison then spaces points
        along the vehicle axis instead of along the sorted id list.
    axis_direction : (3,) float64, optional
        Vehicle axis for that comparison (default: principal direction of ``xyz``).
    model_names : sequence of str, optional
        For messages and :meth:`SelectionResult.summary` (default ``model0``, ...).
    efi_fraction : float
        EfI: fraction of the surplus points removed per elimination pass (0 < f <= 1).
    lazy : bool
        D-optimal: lazy evaluation of the exact scores (same choice as full re-scoring each
        step up to rounding ties; much faster on large candidate sets).
    refine : bool or "auto"
        After the method's choice, exchange non-forced points for others that lower the worst
        condition number (D-optimal and EfI sets cluster at antinodes, which is good for the
        determinant but not for the condition number).  ``"auto"``: only when one exchange
        pass is cheap (estimated 1e9 flops or less: a few seconds); ``True``: always (at
        most 5 passes); ``False``: never.
    refine_pool : int
        Candidates tried in exchanges: all when there are at most this many, else the ones
        with the highest leverage.

    Returns
    -------
    SelectionResult

    Raises
    ------
    SelectionError
        Inconsistent arguments, fewer rows than modes (requested or attainable), forced ids
        that are not candidates, or a condition target not met.
    """
    req = _request(
        blocks,
        point_ids,
        method,
        count,
        max_cond,
        max_count,
        forced,
        model_names,
        efi_fraction,
        refine,
        xyz,
        axis_direction,
    )
    order, stop = _engine(req, method, max_cond, efi_fraction, lazy)
    blocks, n = req.blocks, req.n
    greedy_quality = fit_quality(blocks, order)
    refined = False
    if refine is not False and order.size > req.forced_idx.size:
        pool_size = min(n, int(refine_pool))
        if refine is True or exchange_cost(blocks, order.size, pool_size) <= 1e9:
            order = exchange(blocks, order, req.forced_idx.size, exchange_pool(blocks, pool_size))
            refined = True
    even = evenly_spaced(n, order.size, req.coordinate)
    return SelectionResult(
        point_ids=frozen(req.pids[order]),
        index=frozen(order),
        method=method,
        stop=stop,
        refined=refined,
        forced=frozen(req.forced_ids),
        model_names=req.names,
        chosen=fit_quality(blocks, order),
        before_refinement=greedy_quality,
        all_candidates=fit_quality(blocks, np.arange(n)),
        evenly_spaced=fit_quality(blocks, even),
        evenly_spaced_ids=frozen(req.pids[even]),
    )


def _engine(req, method, max_cond, efi_fraction, lazy) -> tuple[np.ndarray, str]:
    """The engine's order and why it stopped; SelectionError when a target is not met."""
    blocks, n, forced_idx, limit, min_count = (
        req.blocks,
        req.n,
        req.forced_idx,
        req.limit,
        req.min_count,
    )
    if method == "dopt":
        order, stop = dopt_order(
            blocks, limit, forced_idx, max_cond=max_cond, min_count=min_count, lazy=lazy
        )
    else:
        full = (
            efi_order(blocks, limit if max_cond is None else min_count, forced_idx, efi_fraction)
            if method == "efi"
            else qr_order(blocks, limit, forced_idx)
        )
        stop = "count" if max_cond is None else "exhausted"
        order = full[:limit]
        if max_cond is not None:
            for m in range(max(min_count, forced_idx.size), min(limit, full.size) + 1):
                if worst_cond(blocks, full[:m]) <= max_cond:
                    order, stop = full[:m], "max_cond"
                    break
    if stop != "exhausted":
        return order, stop
    if max_cond is not None:
        best = worst_cond(blocks, order) if order.size else np.inf
        raise SelectionError(
            f"max_cond: no selection of up to {limit} points reaches a worst condition "
            f"number <= {max_cond:g} (method {method}; {order.size} points give "
            f"{best:.3g}; all {n} candidates give {worst_cond(blocks, np.arange(n)):.3g})"
        )
    raise SelectionError(f"method {method}: only {order.size} of {limit} points could be chosen")


@dataclasses.dataclass(frozen=True, eq=False)
class _Request:
    """The checked arguments of :func:`select_points`."""

    blocks: list
    pids: np.ndarray
    names: tuple
    forced_ids: np.ndarray
    forced_idx: np.ndarray
    min_count: int
    limit: int
    coordinate: np.ndarray | None

    @property
    def n(self) -> int:
        return self.blocks[0].shape[0]


def _request(
    blocks,
    point_ids,
    method,
    count,
    max_cond,
    max_count,
    forced,
    model_names,
    efi_fraction,
    refine,
    xyz,
    axis_direction,
) -> _Request:
    """Check every argument once; the engines trust what comes out."""
    blocks = check_blocks(blocks)
    n, c = blocks[0].shape[:2]
    ks = [b.shape[2] for b in blocks]
    k = max(ks)
    pids = np.asarray(point_ids, dtype=np.int64).reshape(-1)
    if pids.size != n:
        raise SelectionError(f"point_ids: expected {n} ids (block rows), found {pids.size}")
    if np.unique(pids).size != n:
        raise SelectionError("point_ids: candidate ids must be distinct")
    if method not in METHODS:
        raise SelectionError(f"method: expected one of {METHODS}, found {method!r}")
    names = (
        tuple(model_names)
        if model_names is not None
        else tuple(f"model{j}" for j in range(len(blocks)))
    )
    if len(names) != len(blocks):
        raise SelectionError(f"model_names: expected {len(blocks)} names, found {len(names)}")
    if count is not None and max_cond is not None:
        raise SelectionError("count and max_cond: give one of them, not both")
    if not (0 < efi_fraction <= 1):
        raise SelectionError(f"efi_fraction: expected 0 < f <= 1, found {efi_fraction}")
    min_count = math.ceil(k / c)
    if n < min_count:
        raise SelectionError(
            f"candidates: {n} points x {c} components = {n * c} rows, fewer than the "
            f"{k} modes of the largest model; the fit needs at least {min_count} points"
        )
    pos = {int(p): i for i, p in enumerate(pids.tolist())}
    forced_ids = np.asarray(list(forced), dtype=np.int64).reshape(-1)
    bad = [int(p) for p in forced_ids if int(p) not in pos]
    if bad:
        raise SelectionError(f"forced: point(s) not among the candidates: {bad[:8]}")
    if np.unique(forced_ids).size != forced_ids.size:
        raise SelectionError(f"forced: repeated point ids in {forced_ids.tolist()}")
    forced_idx = np.array([pos[int(p)] for p in forced_ids], dtype=np.int64)

    if max_cond is None:
        if count is None:
            count = math.ceil(math.ceil(1.5 * k) / c)
        count = int(count)
        if count * c < k:
            raise SelectionError(
                f"count: {count} points x {c} components = {count * c} rows, fewer than the "
                f"{k} modes of the largest model; use at least {min_count} points"
            )
        if count > n:
            raise SelectionError(f"count: {count} points requested, only {n} candidates")
        if forced_idx.size > count:
            raise SelectionError(
                f"forced: {forced_idx.size} forced points exceed the count of {count}"
            )
        limit = count
    else:
        if not (np.isfinite(max_cond) and max_cond >= 1):
            raise SelectionError(f"max_cond: expected a finite number >= 1, found {max_cond}")
        limit = n if max_count is None else int(max_count)
        if not (min_count <= limit <= n):
            raise SelectionError(f"max_count: expected {min_count}..{n}, found {max_count}")

    if refine not in (True, False, "auto"):
        raise SelectionError(f"refine: expected True, False or 'auto', found {refine!r}")
    coord = None if xyz is None else axial_coordinate(xyz, axis_direction)
    if coord is not None and coord.size != n:
        raise SelectionError(f"xyz: expected {n} rows (candidates), found {coord.size}")
    return _Request(blocks, pids, names, forced_ids, forced_idx, min_count, limit, coord)
