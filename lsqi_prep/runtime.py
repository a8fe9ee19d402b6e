"""The runtime side: load a table, form transitions, carry elastic states across them.

This is the reference implementation of what ``schemas/runtime-guide.md`` tells a C, Fortran or
MATLAB simulator to do with the stored datasets.  Everything a transition needs is formed once
in :meth:`Table.transition`; :meth:`Transition.apply` then costs two small matrix-vector
products per problem and the scalar root-find.

Example
-------
>>> table = load("build/sample.h5")                       # doctest: +SKIP
>>> tr = table.transition("t060", "t075")                  # doctest: +SKIP
>>> new = tr.apply(eta, eta_dot)                           # doctest: +SKIP
>>> new.eta, new.diagnostics.potential_ratio               # doctest: +SKIP
"""

from __future__ import annotations

import bisect
import math
from pathlib import Path
from typing import NamedTuple

import numpy as np

from .dispersions.index import NAME as INDEX_NAME
from .dispersions.index import read_index
from .errors import SelectionError, TableError, listed
from .lsqi import CASES, SecularProblem
from .modeset import file_sha256
from .table import TableModel, read_table

METHODS = ("lsqi", "pinv", "direct", "zero")


#: A model as the table stores it (the one record from build to table to runtime).
Model = TableModel


def source_dofs(model: Model) -> tuple[np.ndarray, np.ndarray]:
    """``(dofs (n, 2), shapes (n, k))``: every row a transition from ``model`` can read, its
    fit DOFs then its transfer DOFs (the fit DOFs of its targets it does not fit on)."""
    if model.transfer_dofs is None or len(model.transfer_dofs) == 0:
        return model.dofs, model.shapes
    return (
        np.vstack([model.dofs, model.transfer_dofs]),
        np.vstack([model.shapes, model.transfer_shapes]),
    )


def rows_of(model: Model, dofs: np.ndarray) -> np.ndarray:
    """Row positions of ``dofs`` ((n, 2) point, component) among the rows of ``model`` that
    a transition from it reads (:func:`source_dofs`).

    Raises
    ------
    SelectionError
        Naming the DOFs the model lacks (a transition needs every target DOF in the source).
    """
    have, _ = source_dofs(model)
    keys = {(int(p), int(c)): i for i, (p, c) in enumerate(have)}
    rows, missing = [], []
    for p, c in np.asarray(dofs).reshape(-1, 2):
        i = keys.get((int(p), int(c)))
        (missing.append(f"{p}.{c}") if i is None else rows.append(i))
    if missing:
        raise SelectionError(
            f"model {model.name!r} lacks {len(missing)} of the target's DOFs "
            f"(point.component): {listed(missing)}; a transition needs every "
            "target DOF in the source"
        )
    return np.asarray(rows, dtype=np.int64)


class Diagnostics(NamedTuple):
    """What a transition did, for logs and for checking.

    Energies follow MATH.md section 1: ``V = eta^T diag(omega^2) eta``, ``T = eta_dot^T eta_dot``.
    Residuals are relative fit errors at the gridpoints, ``||A x - b|| / ||b||`` (0 when b = 0).
    """

    method: str
    potential_before: float
    potential_after: float
    kinetic_before: float
    kinetic_after: float
    potential_ratio: float
    kinetic_ratio: float
    displacement_residual: float
    velocity_residual: float
    displacement_multiplier: float
    velocity_multiplier: float
    displacement_iterations: int
    velocity_iterations: int
    displacement_case: str
    velocity_case: str

    @property
    def displacement_active(self) -> bool:
        """Whether the energy constraint bound the displacement fit."""
        return self.displacement_case == "active"

    @property
    def velocity_active(self) -> bool:
        return self.velocity_case == "active"

    def as_dict(self) -> dict:
        return self._asdict()


class TransitionResult(NamedTuple):
    """The new state: ``eta``, ``eta_dot`` (k_target,), and :class:`Diagnostics` (None when
    :meth:`Transition.apply` was asked for the state only)."""

    eta: np.ndarray
    eta_dot: np.ndarray
    diagnostics: Diagnostics | None


def _diagnostics_matrix(A: np.ndarray, S: np.ndarray, omega: np.ndarray):
    """``(G, starts)``: the matrix whose product with ``v = [x; xd; eta; eta_dot]`` gives, in
    the segments that begin at ``starts``, ``omega o x``, ``xd``, the two fit residuals
    ``R [x; -eta]``, ``R [xd; -eta_dot]`` and the two right-hand sides ``R [0; eta]``,
    ``R [0; eta_dot]``, with ``R`` the triangular factor of ``[A, S]`` (so that
    ``||A x - S eta|| = ||R [x; -eta]||`` and ``||S eta|| = ||R [0; eta]||`` from rows of
    ``k_dst + k_src`` instead of ``m``).  The squared norms of the segments are the energies
    after the switch, ``V1`` and ``T1``, and the squared residual norms and right-hand-side
    norms: every diagnostic from one matrix-vector product of a state.
    """
    kt, k = A.shape[1], S.shape[1]
    R = np.linalg.qr(np.hstack([A, S]), mode="r")
    n = R.shape[0]
    Rx, Re = R[:, :kt], R[:, kt:]
    G = np.zeros((2 * kt + 4 * n, 2 * kt + 2 * k))
    G[:kt, :kt] = np.diag(omega)
    G[kt : 2 * kt, kt : 2 * kt] = np.eye(kt)
    rows = 2 * kt
    for fit in range(2):  # residuals: R [x; -eta], then R [xd; -eta_dot]
        G[rows : rows + n, fit * kt : (fit + 1) * kt] = Rx
        G[rows : rows + n, 2 * kt + fit * k : 2 * kt + (fit + 1) * k] = -Re
        rows += n
    for fit in range(2):  # right-hand sides: R [0; eta], R [0; eta_dot]
        G[rows : rows + n, 2 * kt + fit * k : 2 * kt + (fit + 1) * k] = Re
        rows += n
    starts = np.array([0, kt, 2 * kt, 2 * kt + n, 2 * kt + 2 * n, 2 * kt + 3 * n], dtype=np.intp)
    return G, starts


def _ratio(after: float, before: float) -> float:
    if before == 0.0:
        return 1.0 if after == 0.0 else float("inf")
    return after / before


class Transition:
    """Precomputed matrices for one switch ``source -> target``.

    Attributes
    ----------
    source, target : Model
    method : str
    energy_retention : (float, float)
        ``(rho_V, rho_T)``, fractions of potential and kinetic energy kept.
    S : (m, k_source) float64
        Source shapes at the target's DOFs (from its fit and transfer rows).
    W_displacement, W_velocity : (k_target, k_source) float64
        ``U^T S`` for the target's displacement and velocity factors (``beta = W eta``).
    """

    def __init__(self, source: Model, target: Model, method: str, energy_retention):
        if method not in METHODS:
            raise SelectionError(f"method: expected one of {METHODS}, found {method!r}")
        rho = np.broadcast_to(np.asarray(energy_retention, dtype=float), (2,))
        if not np.all(np.isfinite(rho)) or np.any(rho < 0) or np.any(rho > 1):
            raise SelectionError(
                f"energy_retention: expected a fraction in [0, 1] (or a pair), found {rho.tolist()}"
            )
        if method == "direct" and source.n_modes != target.n_modes:
            raise SelectionError(
                f"method 'direct' copies generalized coordinates and needs the same number of "
                f"modes: {source.name!r} has {source.n_modes}, {target.name!r} {target.n_modes}"
            )
        self.source, self.target, self.method = source, target, method
        self.energy_retention = (float(rho[0]), float(rho[1]))
        self.S = np.ascontiguousarray(source_dofs(source)[1][rows_of(source, target.dofs)])
        d, v = target.displacement, target.velocity
        self.W_displacement = d["U"].T @ self.S
        self.W_velocity = v["U"].T @ self.S
        self._Xd, self._Xv = d["X"], v["X"]
        self._disp = SecularProblem(d["c"], d["s"])
        self._vel = SecularProblem(v["c"], v["s"])
        # pinv(A) = X C^-1 U^T for any GSVD of a full-column-rank A (A = U C X^-1).
        self.P = v["X"] @ (self.W_velocity / v["c"][:, None])
        self._energy_src = np.vstack([source.omega**2, np.ones(source.n_modes)])
        # The diagnostics from one product G [x; xd; eta; eta_dot] (see _diagnostics_matrix).
        self._G, self._G_starts = _diagnostics_matrix(target.shapes, self.S, target.omega)
        self._rho = self.energy_retention
        # beta of both problems from one product: rows :k displacement, k: velocity.
        self._W = np.vstack([self.W_displacement, self.W_velocity])

    def _refuse(self, E: np.ndarray) -> None:
        """Name the entry of a state that is not a finite number (or its overflow)."""
        bad = np.argwhere(~np.isfinite(E))
        if bad.size:
            i, j = (int(v) for v in bad[0])
            key = ("eta", "eta_dot")[j]
            raise SelectionError(f"state: {key}[{i}] is {E[i, j]}; expected finite numbers")
        raise SelectionError(
            "state: the energy of the state overflows (values near 1e154 or beyond); "
            "expected a physical state"
        )

    def apply(self, eta, eta_dot, diagnostics: bool = True) -> TransitionResult:
        """Carry a state across the switch.

        Parameters
        ----------
        eta, eta_dot : (k_source,) array_like
            Generalized coordinates and rates in the source basis (finite numbers).
        diagnostics : bool
            Compute the :class:`Diagnostics` (energies after the switch, fit residuals).  A
            simulator loop that needs the new state only passes False and gets
            ``diagnostics`` None, in about half the time; the state is the same.

        Returns
        -------
        TransitionResult

        Raises
        ------
        SelectionError
            A state of the wrong length or with non-finite values (naming the entry).
        """
        # Both problems side by side as the columns of (k, 2) arrays: each product below is
        # one numpy call for the displacement and the velocity fit together.
        k = self.S.shape[1]
        try:
            E = np.empty((k, 2))
            if len(eta) != k or len(eta_dot) != k:
                raise ValueError
            E[:, 0] = eta
            E[:, 1] = eta_dot
        except (TypeError, ValueError):
            raise SelectionError(
                f"state: expected eta and eta_dot of length {k} (modes of {self.source.name!r}), "
                f"found shapes {np.shape(eta)} and {np.shape(eta_dot)}"
            ) from None
        # Both energies from one product: [omega_src^2; 1] @ [eta^2, eta_dot^2].
        (V0, _), (_, T0) = (self._energy_src @ (E * E)).tolist()
        if not (math.isfinite(V0) and math.isfinite(T0)):
            self._refuse(E)
        mu_d = mu_v = 0.0
        it_d = it_v = 0
        case_d = case_v = self.method
        if self.method == "lsqi":
            B = self._W @ E
            kt = self._disp.k
            y, mu_d, it_d, cd = self._disp.solve(B[:kt, 0], math.sqrt(self._rho[0] * V0))
            yd, mu_v, it_v, cv = self._vel.solve(B[kt:, 1], math.sqrt(self._rho[1] * T0))
            x = self._Xd @ y
            xd = self._Xv @ yd
            case_d, case_v = CASES[cd], CASES[cv]
        elif self.method == "pinv":
            Xp = self.P @ E
            x, xd = Xp[:, 0], Xp[:, 1]
        elif self.method == "direct":
            x, xd = E[:, 0].copy(), E[:, 1].copy()
        else:
            x = np.zeros(self.target.n_modes)
            xd = np.zeros(self.target.n_modes)
        if not diagnostics:
            return TransitionResult(x, xd, None)
        # Energies after the switch and fit residuals ||A x - b|| / ||b||, b = S eta, of both
        # problems: squared norms of the segments of one product (_diagnostics_matrix).
        v = np.concatenate((x, xd, E[:, 0], E[:, 1]))
        Gv = self._G @ v
        V1, T1, r0, r1, b0, b1 = np.add.reduceat(Gv * Gv, self._G_starts).tolist()
        nr, nb = (math.sqrt(r0), math.sqrt(r1)), (math.sqrt(b0), math.sqrt(b1))
        diag = Diagnostics(
            method=self.method,
            potential_before=V0,
            potential_after=V1,
            kinetic_before=T0,
            kinetic_after=T1,
            potential_ratio=_ratio(V1, V0),
            kinetic_ratio=_ratio(T1, T0),
            displacement_residual=nr[0] / nb[0] if nb[0] > 0 else nr[0],
            velocity_residual=nr[1] / nb[1] if nb[1] > 0 else nr[1],
            displacement_multiplier=float(mu_d),
            velocity_multiplier=float(mu_v),
            displacement_iterations=int(it_d),
            velocity_iterations=int(it_v),
            displacement_case=case_d,
            velocity_case=case_v,
        )
        return TransitionResult(x, xd, diag)


class Table:
    """A loaded lookup table: models in flight-time order and the planned transitions."""

    def __init__(self, content, path: str = "<memory>"):
        self.path = path
        self.content = content
        self._models = {m.name: m for m in content.models}
        self.transitions = [
            (t.from_, t.to, (t.energy_retention_v, t.energy_retention_t))
            for t in content.transitions
        ]

    @property
    def models(self) -> list[str]:
        """Model names in flight-time order."""
        return list(self._models)

    @property
    def length_scale(self) -> float:
        """What the stored rotational rows were multiplied by (1 for a format 1.0 table)."""
        scale = self.content.length_scale
        return 1.0 if scale is None else float(scale)

    def model(self, name: str) -> Model:
        try:
            return self._models[name]
        except KeyError:
            raise SelectionError(
                f"{self.path}: no model {name!r}; the table holds {self.models}"
            ) from None

    def model_at(self, time: float) -> Model:
        """The model active at flight time ``time`` (s).

        Each model holds from its own time until the next model's: the active model is the
        last one, in table order, whose time is ``<= time``, so at exactly a switch time the
        new model is active.  Before the first model's time the first model is active, after
        the last model's time the last one.  ``schemas/runtime-guide.md`` states the same rule.
        """
        t = float(time)
        if math.isnan(t):
            raise SelectionError("time: expected a flight time in s, found nan")
        models = list(self._models.values())
        i = bisect.bisect_right([m.time for m in models], t)
        return models[max(i - 1, 0)]

    def switch_times(self) -> list[tuple[float, str, str]]:
        """The planned switches ``(time, from, to)``, one per planned transition, in the
        table's order; the time is the target's flight time, when :meth:`model_at` changes."""
        return [(self._models[b].time, a, b) for a, b, _ in self.transitions]

    def planned_retention(self, src: str, dst: str):
        """The energy retention the manifest planned for ``src -> dst`` (None if unplanned)."""
        for a, b, rho in self.transitions:
            if (a, b) == (src, dst):
                return rho
        return None

    def transition(
        self, src: str, dst: str, method: str = "lsqi", energy_retention=None
    ) -> Transition:
        """The transition ``src -> dst``.

        Parameters
        ----------
        src, dst : str
            Model names.
        method : {"lsqi", "pinv", "direct", "zero"}
        energy_retention : float or (float, float), optional
            Fraction of potential (and kinetic) energy kept; defaults to what the manifest
            planned for this pair, else 1.0.
        """
        if energy_retention is None:
            energy_retention = self.planned_retention(src, dst) or 1.0
        return Transition(self.model(src), self.model(dst), method, energy_retention)


def load(path: str | Path) -> Table | TableSet:
    """Load a table written by ``lsqi-prep build`` (checksums verified on read); a dispersed
    set's ``index.json`` (or its folder) gives the :class:`TableSet` (see :func:`load_set`)."""
    p = Path(path)
    if p.is_dir() or p.name == INDEX_NAME:
        return load_set(p)
    return Table(read_table(path), str(path))


class TableSet:
    """A dispersed set built by ``lsqi-prep build`` (one table per dispersion, ``index.json``).

    Tables are opened when asked for, so a set of thousands costs nothing to open.

    Attributes
    ----------
    folder : Path
    index : dict
        ``index.json`` as read (:mod:`lsqi_prep.dispersions.index`).
    ids : list
        Every dispersion id, the nominal first.
    nominal : int or str
    """

    def __init__(self, folder: Path, index: dict):
        self.folder, self.index = folder, index
        self._entries = {e["id"]: e for e in index["dispersions"]}
        self.ids = list(self._entries)
        self.nominal = index.get("nominal", self.ids[0] if self.ids else None)

    def __len__(self) -> int:
        return len(self.ids)

    def entry(self, dispersion) -> dict:
        """The index entry of ``dispersion`` (status, table, digests, findings, message)."""
        if dispersion not in self._entries:
            raise SelectionError(
                f"{self.folder}: no dispersion {dispersion!r} in the set "
                f"(it has {listed(self.ids)})"
            )
        return self._entries[dispersion]

    @property
    def ok(self) -> list:
        """The ids whose table was built."""
        return [d for d, e in self._entries.items() if e["status"] == "ok"]

    def table(self, dispersion) -> Table:
        """The table of ``dispersion``.

        Raises
        ------
        SelectionError
            No such dispersion, or its build failed (with the index's message).
        TableError
            The table file does not read or is not the one the index recorded (digest).
        """
        e = self.entry(dispersion)
        if e["status"] != "ok":
            raise SelectionError(
                f"{self.folder}: dispersion {dispersion!r} failed to build: {e.get('message')}"
            )
        path = self.folder / e["table"]
        if e.get("sha256") and file_sha256(path) != e["sha256"]:
            raise TableError(
                f"{path}: not the table index.json recorded for dispersion {dispersion!r} "
                "(its sha256 differs): rebuild the set"
            )
        return Table(read_table(path), str(path))

    __getitem__ = table


def load_set(folder: str | Path) -> TableSet:
    """Open a dispersed set: ``folder`` holds ``index.json`` (or is that file)."""
    p = Path(folder)
    if p.name == INDEX_NAME and not p.is_dir():
        p = p.parent
    return TableSet(p, read_index(p))
