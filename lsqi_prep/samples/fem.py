"""Finite-element assembly and eigensolution of a 3-D beam stick model with oscillators.

Beam nodes carry 6 DOFs (T1 T2 T3 R1 R2 R3 in the basic frame); an oscillator grid carries
its 3 translations only (its rotations are not DOFs of the model and read as 0 in the mode
shapes, as for a Nastran grid with PS=456).  Beam elements are Euler-Bernoulli 3-D frame
elements along x with consistent mass (several parallel beams: a core and strap-on boosters);
springs connect an oscillator to its node, and one node to another (booster attachments),
through a rigid offset.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import scipy.linalg

#: Rigid-body modes of a free-free model.
N_RIGID = 6


def _bending(L: float, EI: float, mu: float) -> tuple[np.ndarray, np.ndarray]:
    """Planar bending stiffness and consistent mass for (w1, w1', w2, w2')."""
    k = (EI / L**3) * np.array(
        [
            [12.0, 6 * L, -12.0, 6 * L],
            [6 * L, 4 * L * L, -6 * L, 2 * L * L],
            [-12.0, -6 * L, 12.0, -6 * L],
            [6 * L, 2 * L * L, -6 * L, 4 * L * L],
        ]
    )
    m = (mu * L / 420.0) * np.array(
        [
            [156.0, 22 * L, 54.0, -13 * L],
            [22 * L, 4 * L * L, 13 * L, -3 * L * L],
            [54.0, 13 * L, 156.0, -22 * L],
            [-13 * L, -3 * L * L, -22 * L, 4 * L * L],
        ]
    )
    return k, m


def beam_element(L, EA, EIy, EIz, GJ, mu, ip) -> tuple[np.ndarray, np.ndarray]:
    """Stiffness and consistent mass of a 3-D beam element along +x.

    Parameters
    ----------
    L : float
        Length, m.
    EA, GJ : float
        Axial (N) and torsional (N m^2) stiffness.
    EIy, EIz : float
        Bending stiffness about y (bending in the x-z plane) and about z (x-y plane), N m^2.
    mu : float
        Translational mass per length, kg/m.
    ip : float
        Torsional mass moment of inertia per length, kg m.

    Returns
    -------
    K, M : (12, 12) float64
        DOF order ``[u1 v1 w1 rx1 ry1 rz1 u2 v2 w2 rx2 ry2 rz2]``.
    """
    K = np.zeros((12, 12))
    M = np.zeros((12, 12))
    bar_k = np.array([[1.0, -1.0], [-1.0, 1.0]])
    bar_m = np.array([[2.0, 1.0], [1.0, 2.0]]) / 6.0
    for dof, stiff, inertia in ((0, EA, mu), (3, GJ, ip)):
        idx = np.array([dof, 6 + dof])
        K[np.ix_(idx, idx)] += stiff / L * bar_k
        M[np.ix_(idx, idx)] += inertia * L * bar_m
    # x-y plane: (v, rz) with rz = dv/dx.
    k, m = _bending(L, EIz, mu)
    idx = np.array([1, 5, 7, 11])
    K[np.ix_(idx, idx)] += k
    M[np.ix_(idx, idx)] += m
    # x-z plane: (w, -ry) since a positive ry tilts z toward x, so dw/dx = -ry.
    k, m = _bending(L, EIy, mu)
    idx = np.array([2, 4, 8, 10])
    sign = np.array([1.0, -1.0, 1.0, -1.0])
    K[np.ix_(idx, idx)] += sign[:, None] * k * sign[None, :]
    M[np.ix_(idx, idx)] += sign[:, None] * m * sign[None, :]
    return K, M


def _cross(r: np.ndarray) -> np.ndarray:
    """Matrix of ``v -> r x v``."""
    return np.array([[0.0, -r[2], r[1]], [r[2], 0.0, -r[0]], [-r[1], r[0], 0.0]])


@dataclasses.dataclass(frozen=True)
class Link:
    """A spring between two beam nodes (a strap-on booster's attachment strut).

    The spring acts at ``point``, which each node reaches through a rigid offset, so that
    rigid-body motion of the two nodes costs no strain energy and the strut resists the
    nodes' rotations as a real offset strut does.

    Attributes
    ----------
    a, b : int
        Positions of the two nodes in the structure's node list.
    point : (3,) float64
        Where the strut acts, basic frame, m.
    stiffness : (3,) float64
        Spring rates along basic x, y, z, N/m.
    """

    a: int
    b: int
    point: np.ndarray
    stiffness: np.ndarray


@dataclasses.dataclass(frozen=True)
class Assembly:
    """Global matrices of a stick model.

    Attributes
    ----------
    K, M : (n, n) float64
        Stiffness (N/m, N, N m) and mass (kg, kg m, kg m^2) over the model DOFs.
    dofs : (n, 2) int64
        ``(grid id, component)`` per row; components 1..6 for nodes, 1..3 for oscillators.
    coords : dict
        Grid id -> (3,) basic coordinates, m.
    """

    K: np.ndarray
    M: np.ndarray
    dofs: np.ndarray
    coords: dict


def _spring(K, rows_a, r_a, rows_b, r_b, stiffness) -> None:
    """Add a spring from the point ``u_a + rot_a x r_a`` to ``u_b (+ rot_b x r_b)``.

    ``rows_a`` are the 6 rows of node a; ``rows_b`` the 3 translation rows of an oscillator
    (``r_b`` unused) or the 6 rows of node b.
    """
    # Spring stretch d = (u_b + rot_b x r_b) - (u_a + rot_a x r_a), rot x r = [r]x^T rot:
    # d = [-I, [r_a]x, I, -[r_b]x] @ (u_a, rot_a, u_b, rot_b).
    blocks = [-np.eye(3), _cross(r_a), np.eye(3)]
    if len(rows_b) == 6:
        blocks.append(-_cross(r_b))
    T = np.hstack(blocks)
    idx = np.r_[rows_a, rows_b]
    K[np.ix_(idx, idx)] += T.T @ np.diag(stiffness) @ T


def assemble(model) -> Assembly:
    """Assemble K and M of a stick model (free-free).

    ``model`` has ``node_ids`` (n,), ``node_xyz`` (n, 3) basic positions, ``elements`` (beam
    elements along +x between node positions ``i`` and ``j``, see :func:`beam_element` for the
    properties), ``oscillators`` (:class:`~lsqi_prep.samples.vehicle.Oscillator`) and
    ``links`` (:class:`Link`, node-to-node springs).
    """
    n_nodes = model.node_ids.size
    n = 6 * n_nodes + 3 * len(model.oscillators)
    K = np.zeros((n, n))
    M = np.zeros((n, n))
    for e in model.elements:
        ke, me = beam_element(e["L"], e["EA"], e["EIy"], e["EIz"], e["GJ"], e["mu"], e["ip"])
        idx = np.r_[6 * e["i"] : 6 * e["i"] + 6, 6 * e["j"] : 6 * e["j"] + 6]
        K[np.ix_(idx, idx)] += ke
        M[np.ix_(idx, idx)] += me
    pos = {int(g): k for k, g in enumerate(model.node_ids)}
    coords = {
        int(g): np.array([float(x), float(y), float(z)])
        for g, (x, y, z) in zip(model.node_ids, model.node_xyz, strict=True)
    }
    dofs = [(int(g), c) for g in model.node_ids for c in range(1, 7)]
    for link in model.links:
        ga, gb = int(model.node_ids[link.a]), int(model.node_ids[link.b])
        _spring(
            K,
            np.arange(6 * link.a, 6 * link.a + 6),
            link.point - coords[ga],
            np.arange(6 * link.b, 6 * link.b + 6),
            link.point - coords[gb],
            link.stiffness,
        )
    for k, o in enumerate(model.oscillators):
        node = pos[o.node_id]
        osc = np.arange(6 * n_nodes + 3 * k, 6 * n_nodes + 3 * k + 3)
        _spring(
            K,
            np.arange(6 * node, 6 * node + 6),
            o.position - coords[o.node_id],
            osc,
            None,
            o.stiffness,
        )
        M[osc, osc] += o.mass
        coords[o.grid_id] = np.asarray(o.position, dtype=float)
        dofs.extend((o.grid_id, c) for c in (1, 2, 3))
    return Assembly(K, M, np.array(dofs, dtype=np.int64), coords)


def rigid_body_vectors(asm: Assembly) -> np.ndarray:
    """Translations along x, y, z and rotations about x, y, z (through the origin).

    Returns
    -------
    (n_dof, 6) float64
        Unit translations (m) and unit rotations (rad), in ``asm.dofs`` order.
    """
    R = np.zeros((asm.dofs.shape[0], 6))
    for row, (g, c) in enumerate(asm.dofs):
        p = asm.coords[int(g)]
        if c <= 3:
            R[row, c - 1] = 1.0
            # Translation due to a unit rotation about axis j: (e_j x p)[c-1].
            for j in range(3):
                R[row, 3 + j] = np.cross(np.eye(3)[j], p)[c - 1]
        else:
            R[row, 3 + c - 4] = 1.0
    return R


def normal_modes(asm: Assembly, n_modes: int) -> tuple[np.ndarray, np.ndarray]:
    """The lowest ``n_modes`` eigenpairs of ``K phi = lambda M phi``, mass-normalized.

    The six rigid-body modes come out of the solver as an arbitrary basis of a nearly
    degenerate subspace; they are rotated (within that subspace, so they stay eigenvectors to
    round-off) to the basis closest to the M-orthonormalized translations and rotations, which
    makes them reproducible and readable.  Their eigenvalues are the Rayleigh quotients, round-off
    sized and possibly negative, left as they are.  Each elastic mode is signed so that its
    largest-magnitude component is positive.

    Returns
    -------
    eigenvalues : (n_modes,) float64
        (rad/s)^2, ascending.
    shapes : (n_dof, n_modes) float64
        With ``shapes.T @ M @ shapes = I``.
    """
    # The full divide-and-conquer solve is more accurate here than the subset driver (gvx), and
    # cheap at a few hundred DOFs; a Rayleigh-Ritz step on the kept subspace then makes the
    # eigenvalues the Rayleigh quotients of the vectors to round-off.
    lam, phi = scipy.linalg.eigh(asm.K, asm.M, driver="gvd")
    phi = phi[:, :n_modes]
    lam_r, y = scipy.linalg.eigh(phi.T @ asm.K @ phi, phi.T @ asm.M @ phi)
    lam, phi = lam_r, phi @ y
    R = rigid_body_vectors(asm)
    # M-orthonormalize the analytic rigid-body vectors in the order Tx Ty Tz Rx Ry Rz.
    L = np.linalg.cholesky(R.T @ asm.M @ R)
    R0 = scipy.linalg.solve_triangular(L, R.T, lower=True).T
    Q = phi[:, :N_RIGID]
    u, _, vt = np.linalg.svd(Q.T @ asm.M @ R0)
    Qr = Q @ (u @ vt)
    phi = phi.copy()
    phi[:, :N_RIGID] = Qr
    lam = lam.copy()
    lam[:N_RIGID] = np.einsum("ij,ij->j", Qr, asm.K @ Qr)
    for j in range(N_RIGID, n_modes):
        k = int(np.argmax(np.abs(phi[:, j])))
        if phi[k, j] < 0:
            phi[:, j] = -phi[:, j]
    return lam, phi


def expand_to_six(asm: Assembly, shapes: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Shapes over 6 components per grid: oscillator rotations filled with exact zeros.

    Returns
    -------
    dofs : (6 n_grids, 2) int64
    shapes6 : (6 n_grids, n_modes) float64
    """
    grids = list(dict.fromkeys(int(g) for g in asm.dofs[:, 0]))
    dofs = np.array([(g, c) for g in grids for c in range(1, 7)], dtype=np.int64)
    row = {(int(g), int(c)): i for i, (g, c) in enumerate(dofs)}
    out = np.zeros((dofs.shape[0], shapes.shape[1]))
    out[[row[(int(g), int(c))] for g, c in asm.dofs]] = shapes
    return dofs, out
