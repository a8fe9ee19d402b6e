"""Mode tracking: which modes of one model continue which modes of another.

The modal assurance criterion (MAC) of two shapes on the DOFs both models have, and a
one-to-one assignment maximizing it (the Hungarian method, so no mode is used twice).  Groups of
near-repeated modes (pitch/yaw pairs, the rigid-body modes) are judged as subspaces by their
principal angles, since any rotation within such a group is an equally valid eigenbasis.

Two users, one implementation: the mode selection ``modes: {track: true}``
(:func:`follow_modes`, through :func:`lsqi_prep.prepare.select_modes`) and ``check``'s
model-set findings (:func:`track_modes`, through :mod:`lsqi_prep.check.modelset`).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from .modeset import ModeSet

__all__ = ["Tracking", "common_dofs", "follow_modes", "mac_matrix", "track_modes"]


def _subspace_angle_deg(a: np.ndarray, b: np.ndarray) -> float:
    """The largest principal angle between the column spaces of ``a`` and ``b``, in degrees."""
    # Imported here: a build that tracks no near-repeated groups (every build with the
    # manifest's modes) starts without scipy.linalg (a fifth of a second).
    import scipy.linalg

    return float(np.degrees(np.max(scipy.linalg.subspace_angles(a, b))))


def _assignment(mac: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Rows and columns of the assignment maximizing the summed MAC."""
    # scipy.optimize takes a fifth of a second to import; only tracking needs it, and a
    # worker process of a dispersed build starts faster without it.
    from scipy.optimize import linear_sum_assignment

    return linear_sum_assignment(mac, maximize=True)


def common_dofs(a: ModeSet, b: ModeSet) -> np.ndarray:
    """DOFs of ``b`` that ``a`` also has, in ``b``'s order: (n, 2) int64."""
    ka = a.dofs[:, 0] * 8 + a.dofs[:, 1]
    kb = b.dofs[:, 0] * 8 + b.dofs[:, 1]
    return b.dofs[np.isin(kb, ka)]


def mac_matrix(pa: np.ndarray, pb: np.ndarray) -> np.ndarray:
    """Modal assurance criterion of every column pair: (ka, kb) in [0, 1].

    ``MAC_ij = (a_i . b_j)^2 / (|a_i|^2 |b_j|^2)`` on the rows given (unweighted: the mass
    matrix is not available); a zero column has MAC 0 with everything.
    """
    na = np.sum(pa * pa, axis=0)
    nb = np.sum(pb * pb, axis=0)
    denom = np.outer(na, nb)
    with np.errstate(invalid="ignore", divide="ignore"):
        mac = (pa.T @ pb) ** 2 / denom
    return np.where(denom > 0, mac, 0.0)


def follow_modes(reference: ModeSet, candidates: ModeSet, dofs: np.ndarray):
    """The candidates that continue the reference modes, one each.

    Parameters
    ----------
    reference : ModeSet
        The modes to follow (k_ref columns).
    candidates : ModeSet
        The modes to choose from (at least k_ref columns).
    dofs : (m, 2) int
        Where shapes are compared; both sets must have them.

    Returns
    -------
    index : (k_ref,) int64
        Position in ``candidates`` of the mode that continues each reference mode (the
        assignment maximizing the summed MAC).
    mac : (k_ref,) float64
        MAC of each pair.
    """
    if candidates.n_modes < reference.n_modes:
        raise ValueError(
            f"candidates: expected at least {reference.n_modes} modes to follow as many, found "
            f"{candidates.n_modes}"
        )
    mac = mac_matrix(reference.restrict(dofs).shapes, candidates.restrict(dofs).shapes)
    rows, cols = _assignment(mac)
    index = np.empty(reference.n_modes, dtype=np.int64)
    index[rows] = cols
    return index, mac[np.arange(reference.n_modes), index]


def _groups(ms: ModeSet, rigid: np.ndarray, rtol: float) -> list[np.ndarray]:
    """Positions of near-repeated groups: the rigid modes, then elastic modes whose sorted
    frequencies chain within ``rtol`` of each other.  Singletons are not listed."""
    out = []
    if rigid.sum() >= 2:
        out.append(np.flatnonzero(rigid))
    el = np.flatnonzero(~rigid)
    el = el[np.argsort(ms.eigenvalues[el], kind="stable")]
    f = np.sqrt(np.clip(ms.eigenvalues[el], 0.0, None))
    start = 0
    for i in range(1, el.size + 1):
        if i == el.size or not (f[i] - f[i - 1] <= rtol * f[i]):
            if i - start >= 2:
                out.append(el[start:i])
            start = i
    return out


@dataclasses.dataclass(frozen=True)
class Tracking:
    """How the modes of one model continue in the next.

    Attributes
    ----------
    pairs : list of (int, int, float)
        ``(source position, target position, MAC)`` of the matched modes.
    subspaces : list of (tuple, tuple, float)
        Near-repeated groups matched as subspaces: source positions, target positions and the
        largest principal angle in degrees.
    lost, new : list of int
        Unmatched source / target positions.
    swapped : list of ((int, int), (int, int))
        Pairs of matches whose order differs: ``((a1, b1), (a2, b2))`` with a1 < a2, b1 > b2.
    mac : (ka, kb) float64
    """

    pairs: list
    subspaces: list
    lost: list
    new: list
    swapped: list
    mac: np.ndarray


def track_modes(
    src: ModeSet,
    dst: ModeSet,
    rigid_src: np.ndarray,
    rigid_dst: np.ndarray,
    *,
    mac_match: float,
    repeated_rtol: float,
    subspace_angle_deg: float,
    dofs: np.ndarray | None = None,
) -> Tracking:
    """Track the modes of ``src`` into ``dst`` on ``dofs`` (default: the DOFs both have).

    Parameters
    ----------
    src, dst : ModeSet
    rigid_src, rigid_dst : (k,) bool
    mac_match : float
        Least MAC of a match.
    repeated_rtol : float
        Modes whose frequencies differ by less than this (relative) form a near-repeated group.
    subspace_angle_deg : float
        A group matches as a whole when its largest principal angle is at most this.
    dofs : (m, 2) int, optional
    """
    dofs = common_dofs(src, dst) if dofs is None else np.asarray(dofs, dtype=np.int64)
    pa = src.restrict(dofs).shapes
    pb = dst.restrict(dofs).shapes
    mac = mac_matrix(pa, pb)
    rows, cols = _assignment(mac)
    assigned = dict(zip(rows.tolist(), cols.tolist(), strict=True))
    ok = {i: j for i, j in assigned.items() if mac[i, j] >= mac_match}

    subspaces = []
    in_group_src: dict[int, tuple] = {}  # position -> (side, group number)
    in_group_dst: dict[int, tuple] = {}
    # A group matches as a whole when the span of its modes and the span of their partners
    # are close; then no mode of it is lost, whatever the individual MACs.
    for side, groups in (
        ("src", _groups(src, rigid_src, repeated_rtol)),
        ("dst", _groups(dst, rigid_dst, repeated_rtol)),
    ):
        inverse = {j: i for i, j in assigned.items()}
        for g_id, g in enumerate(groups):
            if side == "src":
                ga = [int(i) for i in g if int(i) in assigned]
                gb = [assigned[i] for i in ga]
            else:
                gb = [int(j) for j in g if int(j) in inverse]
                ga = [inverse[j] for j in gb]
            if len(ga) < 2:
                continue
            for i in ga:
                in_group_src[i] = (side, g_id)
            for j in gb:
                in_group_dst[j] = (side, g_id)
            angle = _subspace_angle_deg(pa[:, ga], pb[:, gb])
            if angle <= subspace_angle_deg:
                individually = all(i in ok for i in ga)
                for i, j in zip(ga, gb, strict=True):
                    ok.setdefault(i, j)
                if not individually:
                    subspaces.append((tuple(ga), tuple(gb), angle))
    pairs = sorted((i, j, float(mac[i, j])) for i, j in ok.items())
    lost = [i for i in range(src.n_modes) if i not in ok]
    used = set(ok.values())
    new = [j for j in range(dst.n_modes) if j not in used]
    swapped = []
    order = np.argsort(src.eigenvalues, kind="stable")
    rank_src = np.empty(src.n_modes, dtype=np.int64)
    rank_src[order] = np.arange(src.n_modes)
    order_b = np.argsort(dst.eigenvalues, kind="stable")
    rank_dst = np.empty(dst.n_modes, dtype=np.int64)
    rank_dst[order_b] = np.arange(dst.n_modes)
    for x in range(len(pairs)):
        for y in range(x + 1, len(pairs)):
            (a1, b1, _), (a2, b2, _) = pairs[x], pairs[y]
            same = (a1 in in_group_src and in_group_src.get(a1) == in_group_src.get(a2)) or (
                b1 in in_group_dst and in_group_dst.get(b1) == in_group_dst.get(b2)
            )
            if same:
                continue  # order within a near-repeated group means nothing
            if (rank_src[a1] - rank_src[a2]) * (rank_dst[b1] - rank_dst[b2]) < 0:
                swapped.append(((a1, b1), (a2, b2)))
    return Tracking(pairs, subspaces, lost, new, swapped, mac)
