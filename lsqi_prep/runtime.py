"""The runtime side: load a table, form transitions, carry elastic states across them.

This is the reference implementation of what ``schemas/runtime-guide.md`` tells a C, Fortran or
MATLAB simulator to do with the stored datasets.  Everything a transition needs is formed once
in :meth:`Table.transition`; :meth:`Transition.apply` then costs two matrix-vector products
(one of the state, one of the fits' coordinates and the state) and the scalar root-finds.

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
from collections.abc import Iterator
from pathlib import Path
from typing import NamedTuple

import numpy as np

from .dispersions.index import NAME as INDEX_NAME
from .dispersions.index import read_index
from .errors import SelectionError, TableError, listed
from .ids import dispersion_id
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


def _stacked(blocks, k: int) -> tuple[np.ndarray, list[int]]:
    """``(H, offsets)``: the blocks ``(rows, half)`` stacked into one matrix acting on
    ``u = [eta; eta_dot]`` (``2 k`` columns), each in the columns of its half (0 for ``eta``,
    1 for ``eta_dot``), and the row where each block starts (then the total)."""
    H = np.zeros((sum(m.shape[0] for m, _ in blocks), 2 * k))
    offsets = [0]
    for m, half in blocks:
        o = offsets[-1]
        H[o : o + m.shape[0], half * k : (half + 1) * k] = m
        offsets.append(o + m.shape[0])
    return H, offsets


def _segment_sums(lengths) -> np.ndarray:
    """The 0/1 matrix whose product with a vector's squares gives the squared norms of its
    consecutive segments of these lengths (an empty segment gives 0)."""
    M = np.zeros((sum(lengths), len(lengths)))
    o = 0
    for j, n in enumerate(lengths):
        M[o : o + n, j] = 1.0
        o += n
    return M


def _fit_factor(A: np.ndarray, S: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(R_A, W_A, R_N)``, the blocks of the triangular factor of ``[A, S]``,

        R = [[R_A, W_A],
             [0,   R_N]]        (R_A: k_dst x k_dst, W_A: k_dst x k_src, R_N: . x k_src)

    so that for any ``x`` and state ``eta`` the fit residual and right-hand side are

        ||A x - S eta||^2 = ||R_A x - W_A eta||^2 + ||R_N eta||^2
        ||S eta||^2       = ||W_A eta||^2 + ||R_N eta||^2

    from rows of ``k_dst + k_src`` instead of ``m``, the terms in ``eta`` alone computable
    before the fit."""
    kt = A.shape[1]
    R = np.linalg.qr(np.hstack([A, S]), mode="r")
    return R[:kt, :kt], R[:kt, kt:], R[kt:, kt:]


def _diagnostics_matrix(R_A, W_A, omega, Xd, Xv) -> np.ndarray:
    """The matrix whose product with ``v = [y; yd; eta; eta_dot]``, where the new state is
    ``x = Xd y``, ``xd = Xv yd``, gives in consecutive segments ``x``, ``xd``, ``omega o x``
    and the fit residuals' parts that depend on the fit, ``R_A x - W_A eta`` and
    ``R_A xd - W_A eta_dot`` (:func:`_fit_factor`).  Past the state, the squared norms of the
    segments are ``T1``, ``V1`` and those parts of the squared residuals: the state and its
    diagnostics from one matrix-vector product.  ``Xd = Xv = I`` when ``v`` holds the state.
    """
    kt, k = W_A.shape
    G = np.zeros((5 * kt, 2 * kt + 2 * k))
    fits = (slice(0, kt), slice(kt, 2 * kt))
    states = (slice(2 * kt, 2 * kt + k), slice(2 * kt + k, 2 * kt + 2 * k))
    G[:kt, fits[0]] = Xd
    G[kt : 2 * kt, fits[1]] = Xv
    G[2 * kt : 3 * kt, fits[0]] = omega[:, None] * Xd
    for i, X in enumerate((Xd, Xv)):
        rows = slice((3 + i) * kt, (4 + i) * kt)
        G[rows, fits[i]] = R_A @ X
        G[rows, states[i]] = -W_A
    return G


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
    P : (k_target, k_source) float64
        The unconstrained least-squares fit (method ``pinv``) from the velocity factors.

    Notes
    -----
    :meth:`apply` is two matrix-vector products and the root-finds.  The first product, of
    ``u = [eta; eta_dot]``, gives blocks whose squared norms are wanted: ``omega_src o eta``
    and ``eta_dot`` (``V0``, ``T0``), the parts of the fit residuals and right-hand sides in the
    state alone (:func:`_fit_factor`) and, for ``lsqi``, the blocks of
    :meth:`~lsqi_prep.lsqi.SecularProblem.start_rows` of both fits that start the root-finds;
    then ``beta`` of both fits (``lsqi``) or the new state (``pinv``).  The second, of
    ``[y; yd; u]``, gives the new state and the rest of its diagnostics
    (:func:`_diagnostics_matrix`).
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
        # pinv(A) = X C^-1 U^T for any GSVD of a full-column-rank A (A = U C X^-1).
        self.P = v["X"] @ (self.W_velocity / v["c"][:, None])
        self._disp = SecularProblem(d["c"], d["s"])
        self._vel = SecularProblem(v["c"], v["s"])
        self._rho = self.energy_retention
        self._lsqi = method == "lsqi"
        k, kt = source.n_modes, target.n_modes
        self._k, self._kt = k, kt
        R_A, W_A, R_N = _fit_factor(target.shapes, self.S)
        # The blocks of the first product, by name.  The first `squared` of them are wanted as
        # squared norms: V0, T0, the parts of the fit residuals (n) and right-hand sides (b) in
        # the state alone (_fit_factor), and for lsqi the three sums that start each
        # root-find (start_rows; the p blocks are wanted themselves too).
        blocks = [
            ("V0", np.diag(source.omega), 0),
            ("T0", np.eye(k), 1),
            ("n0", R_N, 0),
            ("n1", R_N, 1),
            ("b0", W_A, 0),
            ("b1", W_A, 1),
        ]
        if method == "lsqi":
            starts = {}
            for fit, problem, W, half in (
                ("d", self._disp, self.W_displacement, 0),
                ("v", self._vel, self.W_velocity, 1),
            ):
                n = problem.n_elastic
                start = problem.start_rows(W)
                for i, name in enumerate(("phi", "d", "p")):
                    starts[f"{name}_{fit}"] = (start[i * n : (i + 1) * n], half)
            # Both fits' p blocks side by side, for one conversion to Python floats.
            order = ("phi_d", "d_d", "phi_v", "d_v", "p_d", "p_v")
            blocks += [(name, *starts[name]) for name in order]
        squared = len(blocks)
        if method == "lsqi":
            blocks += [("beta_d", self.W_displacement, 0), ("beta_v", self.W_velocity, 1)]
        elif method == "pinv":
            blocks += [("x", self.P, 0), ("xd", self.P, 1)]
        self._H, o = _stacked([(m, half) for _, m, half in blocks], k)
        at = {name: i for i, (name, _, _) in enumerate(blocks)}
        rows = {name: slice(o[i], o[i + 1]) for name, i in at.items()}
        self._squared = o[squared]
        self._sums = _segment_sums(np.diff(o[: squared + 1]))
        if method == "lsqi":
            # Where each fit's phi(0), d(0) and pp are in the sums, p of both fits and each
            # fit's beta in the product.
            self._starts = tuple(tuple(at[f"{n}_{f}"] for n in ("phi", "d", "p")) for f in "dv")
            self._p = (slice(o[at["p_d"]], o[at["p_v"] + 1]), self._disp.n_elastic)
            self._beta = (rows["beta_d"], rows["beta_v"])
            Xd, Xv = d["X"], v["X"]
        else:
            if method == "pinv":
                self._pinv = (rows["x"], rows["xd"])
            Xd = Xv = np.eye(kt)
        self._fits = np.zeros(2 * kt)  # v = [y; yd; eta; eta_dot] starts as these and the state
        self._G = _diagnostics_matrix(R_A, W_A, target.omega, Xd, Xv)
        self._G_state = self._G[: 2 * kt]
        self._G_sums = _segment_sums([kt, kt, kt, kt])

    def _refuse(self, u: np.ndarray) -> None:
        """Name the entry of a state that is not a finite number (or its overflow)."""
        bad = np.flatnonzero(~np.isfinite(u))
        if bad.size:
            key, i = divmod(int(bad[0]), self._k)
            raise SelectionError(
                f"state: {('eta', 'eta_dot')[key]}[{i}] is {u[bad[0]]}; expected finite numbers"
            )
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
            ``diagnostics`` None, a little sooner; the state is the same.

        Returns
        -------
        TransitionResult

        Raises
        ------
        SelectionError
            A state of the wrong length or with non-finite values (naming the entry).
        """
        k, kt = self._k, self._kt
        try:
            if len(eta) != k or len(eta_dot) != k:
                raise ValueError
            # v = [y; yd; eta; eta_dot], the second product's operand (see the class notes).
            v = np.concatenate((self._fits, eta, eta_dot), dtype=np.float64, casting="same_kind")
        except (TypeError, ValueError):
            shapes = np.shape(eta), np.shape(eta_dot)
            if shapes == ((k,), (k,)):
                kinds = [np.asarray(x).dtype.name for x in (eta, eta_dot)]
                raise SelectionError(
                    f"state: expected real numbers in eta and eta_dot, found {kinds[0]} and "
                    f"{kinds[1]}"
                ) from None
            raise SelectionError(
                f"state: expected eta and eta_dot of length {k} (modes of {self.source.name!r}), "
                f"found shapes {shapes[0]} and {shapes[1]}"
            ) from None
        u = v[2 * kt :]
        # A state with a NaN, an infinity or entries near 1e154 (its square overflows) is
        # refused before the products, where an infinity times a zero would be NaN.
        if not math.isfinite(np.dot(u, u)):
            self._refuse(u)
        z = np.dot(self._H, u)
        sums = np.dot(np.square(z[: self._squared]), self._sums).tolist()
        V0, T0 = sums[0], sums[1]
        if not (math.isfinite(V0) and math.isfinite(T0)):
            self._refuse(u)
        mu_d = mu_v = 0.0
        it_d = it_v = 0
        case_d = case_v = self.method
        if self._lsqi:
            (bd, bv), (both, nd), (sd, sv) = self._beta, self._p, self._starts
            p = z[both].tolist()
            _, mu_d, it_d, cd = self._disp.solve_from(
                z[bd],
                math.sqrt(self._rho[0] * V0),
                p[:nd],
                sums[sd[0]],
                sums[sd[1]],
                sums[sd[2]],
                out=v[:kt],
            )
            _, mu_v, it_v, cv = self._vel.solve_from(
                z[bv],
                math.sqrt(self._rho[1] * T0),
                p[nd:],
                sums[sv[0]],
                sums[sv[1]],
                sums[sv[2]],
                out=v[kt : 2 * kt],
            )
            case_d, case_v = CASES[cd], CASES[cv]
            Gv = np.dot(self._G if diagnostics else self._G_state, v)
            x, xd = Gv[:kt], Gv[kt : 2 * kt]
            if not diagnostics:
                return TransitionResult(x, xd, None)
        else:
            if self.method == "pinv":
                x, xd = z[self._pinv[0]], z[self._pinv[1]]
            elif self.method == "direct":
                x, xd = u[:k].copy(), u[k:].copy()
            else:
                x, xd = np.zeros(kt), np.zeros(kt)
            if not diagnostics:
                return TransitionResult(x, xd, None)
            v[:kt] = x
            v[kt : 2 * kt] = xd
            Gv = np.dot(self._G, v)
        # Energies after the switch and fit residuals ||A x - b|| / ||b||, b = S eta, of both
        # problems: squared norms of segments of the two products (_fit_factor).
        T1, V1, r0, r1 = np.dot(np.square(Gv[kt:]), self._G_sums).tolist()
        n0, n1, b0, b1 = sums[2:6]
        r0, r1 = math.sqrt(r0 + n0), math.sqrt(r1 + n1)
        b0, b1 = math.sqrt(b0 + n0), math.sqrt(b1 + n1)
        diag = Diagnostics(  # positional, in the order of the fields
            self.method,
            V0,
            V1,
            T0,
            T1,
            _ratio(V1, V0),
            _ratio(T1, T0),
            r0 / b0 if b0 > 0 else r0,
            r1 / b1 if b1 > 0 else r1,
            float(mu_d),
            float(mu_v),
            it_d,
            it_v,
            case_d,
            case_v,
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
    set's folder or its ``index.json`` gives the :class:`TableSet` (see :func:`load_set`)."""
    p = Path(path)
    if _names_a_set(p):
        return load_set(p)
    return Table(read_table(path), str(path))


def _names_a_set(p: Path) -> bool:
    """Whether ``p`` names a dispersed set: a folder, or a file called ``index.json``."""
    return p.is_dir() or p.name == INDEX_NAME


class TableSet:
    """A dispersed set built by ``lsqi-prep build`` (one table per dispersion, ``index.json``).

    A read-only mapping of dispersion ids to tables: ``len(s)``, ``iter(s)`` over the ids in
    the index's order (the nominal first), ``d in s`` for any id of the set, built or failed,
    ``s[d]`` (:meth:`table`), and :meth:`items` over the built tables.  Tables are opened when
    asked for, so a set of thousands costs nothing to open and nothing to walk.

    An id is an int or a str; a str of canonical decimal (``"1"``, ``"-3"``) is that int, as
    in the manifest, and any other str a name (``"007"`` is not 7).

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

    def __iter__(self) -> Iterator[int | str]:
        return iter(self.ids)

    def __contains__(self, dispersion) -> bool:
        """Whether ``dispersion`` is an id of the set (built or failed); opens no table."""
        try:
            return dispersion_id(dispersion) in self._entries
        except SelectionError:
            return False

    def entry(self, dispersion) -> dict:
        """The index entry of ``dispersion`` (status, table, digests, findings, message).

        Raises
        ------
        SelectionError
            Not an id (a bool, a float, ...), or no dispersion of the set.
        """
        key = dispersion_id(dispersion)
        if key not in self._entries:
            raise SelectionError(
                f"{self.folder}: no dispersion {key!r} in the set (it has {listed(self.ids)})"
            )
        return self._entries[key]

    @property
    def ok(self) -> list:
        """The ids whose table was built, in the index's order."""
        return [d for d, e in self._entries.items() if e["status"] == "ok"]

    @property
    def failed(self) -> list:
        """The ids whose build failed (:meth:`entry` gives each one's ``message``)."""
        return [d for d, e in self._entries.items() if e["status"] != "ok"]

    def items(self) -> Iterator[tuple[int | str, Table]]:
        """``(id, table)`` for every dispersion that built (:attr:`ok`), in the index's order,
        each table read when the loop reaches it (a loop that keeps none holds one at a time).
        The failed dispersions are left out (:attr:`failed`); ``s[d]`` of one says why."""
        for d in self.ok:
            yield d, self.table(d)

    def table(self, dispersion) -> Table:
        """The table of ``dispersion``.

        Raises
        ------
        SelectionError
            Not an id, no such dispersion, or its build failed (with the index's message).
        TableError
            The table file is gone, does not read or is not the one the index recorded
            (digest).
        """
        d = dispersion_id(dispersion)
        e = self.entry(d)
        if e["status"] != "ok":
            raise SelectionError(
                f"{self.folder}: dispersion {d!r} failed to build: {e.get('message')}"
            )
        path = self.folder / e["table"]
        if not path.is_file():
            raise TableError(
                f"{path}: the table of dispersion {d!r} is missing, though {INDEX_NAME} lists "
                "it as built; rebuild the set (build --resume rebuilds only what is missing)"
            )
        if e.get("sha256") and file_sha256(path) != e["sha256"]:
            raise TableError(
                f"{path}: not the table {INDEX_NAME} recorded for dispersion {d!r} "
                "(its sha256 differs): rebuild the set"
            )
        return Table(read_table(path), str(path))

    __getitem__ = table


def load_set(folder: str | Path) -> TableSet:
    """Open a dispersed set: ``folder`` holds ``index.json`` (or is that file).

    Raises
    ------
    TableError
        ``folder`` does not exist, or is a file other than ``index.json`` (a single table
        opens with :func:`load`).
    ReadError, TableError
        The folder has no ``index.json``, or it is not an index (naming the file).
    """
    p = Path(folder)
    expected = f"expected a folder holding {INDEX_NAME} or an {INDEX_NAME} file"
    if not p.exists():
        raise TableError(f"{p}: no such folder or file; {expected}")
    if not _names_a_set(p):
        raise TableError(f"{p}: {expected}, found another file; runtime.load opens a single table")
    if not p.is_dir():
        p = p.parent
    return TableSet(p, read_index(p))
