"""Checks across a model set: mode tracking and transition forecasts.

For consecutive models (flight order) on the DOFs both share:

- modes are tracked by MAC, with a one-to-one assignment (Hungarian) so that no mode is used
  twice; groups of near-repeated modes (pitch/yaw pairs, the rigid-body modes) are judged as
  subspaces by their principal angles (``scipy.linalg.subspace_angles``), since any rotation
  within such a group is an equally valid eigenbasis;
- lost, new and swapped (order-changed) modes are reported;
- for representative states (each source mode excited alone at unit energy, and a few random
  states) the energy ratios ``V1/V0`` and ``T1/T0`` of the unconstrained pinv fit are set
  beside LSQI's, with the LSQI fit residual, both through the runtime's transition
  (:class:`lsqi_prep.runtime.Transition`) on the models as the build stores them.  A pinv ratio far
  above 1 forecasts the "twang" (a jump of strain energy at the switch) the paper describes.

The mode sets given here must be mass-normalized (MATH.md section 1).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

import numpy as np
import scipy.linalg
import scipy.optimize

from ..errors import LsqiError
from ..factors import model_record
from ..modeset import ModeSet
from ..runtime import Transition
from ..table import TableModel
from .config import CheckConfig
from .findings import Collector

__all__ = [
    "EnergyForecast",
    "ModelInput",
    "Tracking",
    "check_modelset",
    "energy_forecast",
    "mac_matrix",
    "track_modes",
]

MODELSET_CODES = (
    "MX001-common",
    "MX002-lost",
    "MX003-new",
    "MX004-swapped",
    "MX005-subspace",
    "MX006-energy",
    "MX007-twang",
    "MX008-residual",
    "MX009-skipped",
)


@dataclasses.dataclass(frozen=True, eq=False)
class ModelInput:
    """One model of a model set.

    Attributes
    ----------
    name : str
    modes : ModeSet
        Mass-normalized; the modes that take part in the transitions.
    rigid : (n_modes,) bool
        Rigid-body modes (unconstrained in the fit, no strain energy).
    fit_dofs : (m, 2) int64 or None
        The gridpoint DOFs a fit *into* this model uses; all DOFs shared with the source
        when None.
    record : TableModel or None
        The model as the build would store it (at ``fit_dofs``): the energy forecast then
        runs the runtime's transition on exactly what a simulator gets.  When None, a record
        is formed from ``modes`` at the fit DOFs.
    """

    name: str
    modes: ModeSet
    rigid: np.ndarray
    fit_dofs: np.ndarray | None = None
    record: TableModel | None = None


def _common(a: ModeSet, b: ModeSet) -> np.ndarray:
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


def _groups(ms: ModeSet, rigid: np.ndarray, rtol: float) -> list[np.ndarray]:
    """Positions of near-repeated groups: the rigid modes, then elastic modes whose sorted
    frequencies chain within ``rtol`` of each other.  Singletons are not listed."""
    out = []
    if rigid.sum() >= 2:
        out.append(np.flatnonzero(rigid))
    el = np.flatnonzero(~rigid)
    el = el[np.argsort(ms.eigenvalues[el], kind="stable")]
    f = ms.omega[el]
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
    config: CheckConfig,
    dofs: np.ndarray | None = None,
) -> Tracking:
    """Track the modes of ``src`` into ``dst`` on ``dofs`` (default: the DOFs both have).

    Parameters
    ----------
    src, dst : ModeSet
    rigid_src, rigid_dst : (k,) bool
    config : CheckConfig
        ``modelset.mac_match``, ``repeated_rtol``, ``subspace_angle_deg``.
    dofs : (m, 2) int, optional
    """
    c = config.modelset
    dofs = _common(src, dst) if dofs is None else np.asarray(dofs, dtype=np.int64)
    pa = src.restrict(dofs).shapes
    pb = dst.restrict(dofs).shapes
    mac = mac_matrix(pa, pb)
    rows, cols = scipy.optimize.linear_sum_assignment(mac, maximize=True)
    assigned = dict(zip(rows.tolist(), cols.tolist(), strict=True))
    ok = {i: j for i, j in assigned.items() if mac[i, j] >= c["mac_match"]}

    subspaces = []
    in_group_src: dict[int, tuple] = {}  # position -> (side, group number)
    in_group_dst: dict[int, tuple] = {}
    # A group matches as a whole when the span of its modes and the span of their partners
    # are close; then no mode of it is lost, whatever the individual MACs.
    for side, groups in (
        ("src", _groups(src, rigid_src, c["repeated_rtol"])),
        ("dst", _groups(dst, rigid_dst, c["repeated_rtol"])),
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
            angle = float(np.degrees(np.max(scipy.linalg.subspace_angles(pa[:, ga], pb[:, gb]))))
            if angle <= c["subspace_angle_deg"]:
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


@dataclasses.dataclass(frozen=True)
class EnergyForecast:
    """Worst energy ratios of one transition over the representative states.

    Attributes
    ----------
    pinv_v, pinv_t : float
        Largest ``V1/V0`` and ``T1/T0`` of the unconstrained least-squares fit.
    lsqi_v, lsqi_t : (float, float)
        Smallest and largest ``V1/V0`` and ``T1/T0`` of the LSQI fit (at most ``rho``).
    residual : float
        Largest LSQI relative residual ``||A x - b|| / ||b||`` (both problems).
    pinv_v_state, pinv_t_state, residual_state : str
        Which state gave each worst value.
    n_states : int
    """

    pinv_v: float
    pinv_t: float
    lsqi_v: tuple
    lsqi_t: tuple
    residual: float
    pinv_v_state: str
    pinv_t_state: str
    residual_state: str
    n_states: int


def energy_forecast(
    src: ModelInput, dst: ModelInput, config: CheckConfig, rho: tuple[float, float] | None = None
) -> EnergyForecast:
    """pinv and LSQI energy ratios of the transition ``src -> dst``, as the runtime applies it.

    States: every elastic source mode alone with unit strain energy (``eta0 = e_i / omega_i``),
    every source mode alone with unit kinetic energy (``eta0' = e_i``), and
    ``modelset.random_states`` random states of unit energy (seeded by ``modelset.seed``).
    Each goes through :class:`lsqi_prep.runtime.Transition` with the methods ``pinv`` and
    ``lsqi``.

    Parameters
    ----------
    src, dst : ModelInput
        Mass-normalized.  The fit uses ``dst.record`` (or ``dst.fit_dofs``, default the DOFs
        both have).
    rho : (float, float), optional
        Energy retention (potential, kinetic); default ``modelset.energy_retention``.

    Raises
    ------
    LsqiError
        When the target's shapes at the fit DOFs are rank deficient, or the source lacks the
        target's DOFs.
    """
    c = config.modelset
    rho = (c["energy_retention"],) * 2 if rho is None else tuple(rho)
    target = dst.record
    if target is None:
        dofs = _common(src.modes, dst.modes) if dst.fit_dofs is None else dst.fit_dofs
        target = model_record(dst.modes, dofs, name=dst.name).record
    source = src.record
    if source is None or not _has(source.dofs, target.dofs):
        source = model_record(src.modes, target.dofs, name=src.name).record
    pinv = Transition(source, target, "pinv", rho)
    lsqi = Transition(source, target, "lsqi", rho)
    om_src = src.modes.omega
    el = np.flatnonzero(~src.rigid & (om_src > 0))
    ids = src.modes.mode_ids
    k = src.modes.n_modes

    # Columns of generalized states, each of unit energy.
    disp = [np.eye(k)[:, i] / om_src[i] for i in el]
    disp_names = [f"source mode {ids[i]} displaced" for i in el]
    vel = [np.eye(k)[:, i] for i in range(k)]
    vel_names = [f"source mode {ids[i]} moving" for i in range(k)]
    rng = np.random.default_rng(c["seed"])
    for r in range(c["random_states"]):
        if el.size:
            e = np.zeros(k)
            e[el] = rng.standard_normal(el.size) / om_src[el]
            disp.append(e / np.sqrt(np.sum((om_src * e) ** 2)))
            disp_names.append(f"random state {r + 1}")
        v = rng.standard_normal(k)
        vel.append(v / np.linalg.norm(v))
        vel_names.append(f"random state {r + 1}")

    worst = {"pv": (-np.inf, ""), "pt": (-np.inf, ""), "res": (-np.inf, "")}
    lv, lt = [], []

    def note(key, value, name):
        if value > worst[key][0]:
            worst[key] = (value, name)

    zero = np.zeros(k)
    for eta, name in zip(disp, disp_names, strict=True):
        if not np.any(pinv.S @ eta):
            continue
        d = lsqi.apply(eta, zero).diagnostics
        note("pv", pinv.apply(eta, zero).diagnostics.potential_after, name)
        lv.append(d.potential_after)
        note("res", d.displacement_residual, name)
    for eta_dot, name in zip(vel, vel_names, strict=True):
        if not np.any(pinv.S @ eta_dot):
            continue
        d = lsqi.apply(zero, eta_dot).diagnostics
        note("pt", pinv.apply(zero, eta_dot).diagnostics.kinetic_after, name)
        lt.append(d.kinetic_after)
        note("res", d.velocity_residual, name)

    def span(v):
        return (min(v), max(v)) if v else (np.nan, np.nan)

    return EnergyForecast(
        pinv_v=worst["pv"][0] if lv else np.nan,
        pinv_t=worst["pt"][0] if lt else np.nan,
        lsqi_v=span(lv),
        lsqi_t=span(lt),
        residual=worst["res"][0] if (lv or lt) else np.nan,
        pinv_v_state=worst["pv"][1],
        pinv_t_state=worst["pt"][1],
        residual_state=worst["res"][1],
        n_states=len(disp) + len(vel),
    )


def _has(dofs: np.ndarray, want: np.ndarray) -> bool:
    """Whether every row of ``want`` is a row of ``dofs`` ((n, 2) point, component)."""
    keys = set(map(tuple, np.asarray(dofs).tolist()))
    return all(tuple(r) in keys for r in np.asarray(want).tolist())


def check_modelset(
    models: Sequence[ModelInput],
    out: Collector,
    config: CheckConfig,
    *,
    transitions: Sequence[tuple[str, str, float, float]] | None = None,
    file: str | None = None,
) -> None:
    """MX001..MX009 over a model set.

    Parameters
    ----------
    models : sequence of ModelInput
        In flight order, mass-normalized.
    out : Collector
    config : CheckConfig
    transitions : sequence of (from, to, rho_v, rho_t), optional
        Default: consecutive models, ``modelset.energy_retention``.
    file : str, optional
        The manifest, as findings name it.
    """
    out.ran_on(file, MODELSET_CODES)
    by = {m.name: m for m in models}
    if transitions is None:
        r = config.modelset["energy_retention"]
        transitions = [(a.name, b.name, r, r) for a, b in zip(models, models[1:], strict=False)]
    finite = {m.name: bool(np.isfinite(m.modes.shapes).all()) for m in models}
    for a_name, b_name, rho_v, rho_t in transitions:
        a, b = by[a_name], by[b_name]
        at = {"file": file, "model": f"{a_name} -> {b_name}"}
        broken = [n for n in (a_name, b_name) if not finite[n]]
        if broken:
            out.add(
                "MX009-skipped",
                f"mode shapes of {' and '.join(broken)} hold NaN or infinite values (see "
                "MS002), so modes are not tracked and energies not forecast",
                **at,
            )
            continue
        common = _common(a.modes, b.modes)
        need = max(a.modes.n_modes, b.modes.n_modes)
        if common.shape[0] < need:
            out.add(
                "MX001-common",
                f"{common.shape[0]} DOFs in common for {need} modes; modes cannot be "
                "compared or fitted",
                value=common.shape[0],
                threshold=need,
                **at,
            )
            continue
        if b.fit_dofs is not None:
            missing = b.fit_dofs.shape[0] - _common(a.modes, b.modes.restrict(b.fit_dofs)).shape[0]
            if missing:
                out.add(
                    "MX001-common",
                    f"{missing} of the target's gridpoint DOFs are not in the source; "
                    "the fit needs them all",
                    value=missing,
                    threshold=0,
                    **at,
                )
                continue
        _report_tracking(
            a, b, track_modes(a.modes, b.modes, a.rigid, b.rigid, config, common), out, at
        )
        try:
            fc = energy_forecast(a, b, config, (rho_v, rho_t))
        except LsqiError as e:
            out.add("MX009-skipped", f"energy forecast not computed: {e}", **at)
            continue
        _report_energy(fc, out, config, at)


def _report_tracking(a: ModelInput, b: ModelInput, tr: Tracking, out: Collector, at) -> None:
    ia, ib = a.modes.mode_ids, b.modes.mode_ids
    fa, fb = a.modes.frequencies_hz, b.modes.frequencies_hz
    for i in tr.lost:
        j = int(np.argmax(tr.mac[i])) if tr.mac.shape[1] else None
        best = "" if j is None else f" (best MAC {tr.mac[i, j]:.2f} with mode {ib[j]})"
        out.add(
            "MX002-lost",
            f"mode {ia[i]} ({fa[i]:.4g} Hz) of {a.name} has no match in {b.name}{best}",
            modes=[ia[i]],
            value=None if j is None else float(tr.mac[i, j]),
            **at,
        )
    for j in tr.new:
        i = int(np.argmax(tr.mac[:, j])) if tr.mac.shape[0] else None
        best = "" if i is None else f" (best MAC {tr.mac[i, j]:.2f} with mode {ia[i]})"
        out.add(
            "MX003-new",
            f"mode {ib[j]} ({fb[j]:.4g} Hz) of {b.name} matches no mode of {a.name}{best}",
            modes=[ib[j]],
            value=None if i is None else float(tr.mac[i, j]),
            **at,
        )
    if tr.swapped:
        shown = "; ".join(
            f"{a.name} mode {ia[a1]} -> {b.name} mode {ib[b1]} but {ia[a2]} -> {ib[b2]}"
            for (a1, b1), (a2, b2) in tr.swapped[:6]
        )
        involved = sorted({int(ia[p[0]]) for s in tr.swapped for p in s})
        out.add(
            "MX004-swapped",
            f"{len(tr.swapped)} pair(s) of modes change order: {shown}",
            modes=involved,
            value=len(tr.swapped),
            **at,
        )
    for ga, gb, angle in tr.subspaces:
        out.add(
            "MX005-subspace",
            f"near-repeated modes {', '.join(str(ia[i]) for i in ga)} of {a.name} match "
            f"modes {', '.join(str(ib[j]) for j in gb)} of {b.name} as a subspace "
            f"(largest principal angle {angle:.2g} deg), not one by one",
            modes=[ia[i] for i in ga],
            value=angle,
            **at,
        )


def _report_energy(fc: EnergyForecast, out: Collector, config: CheckConfig, at) -> None:
    c = config.modelset
    out.add(
        "MX006-energy",
        f"over {fc.n_states} unit-energy states: pinv V1/V0 up to {fc.pinv_v:.3g}, T1/T0 "
        f"up to {fc.pinv_t:.3g}; LSQI V1/V0 {fc.lsqi_v[0]:.3g} .. {fc.lsqi_v[1]:.3g}, "
        f"T1/T0 {fc.lsqi_t[0]:.3g} .. {fc.lsqi_t[1]:.3g}; LSQI residual up to "
        f"{fc.residual:.3g}",
        value=fc.pinv_v,
        **at,
    )
    for what, value, state in (
        ("V1/V0", fc.pinv_v, fc.pinv_v_state),
        ("T1/T0", fc.pinv_t, fc.pinv_t_state),
    ):
        if value > c["twang_ratio"]:
            out.add(
                "MX007-twang",
                f"the pinv fit multiplies the energy: {what} = {value:.3g} for {state} "
                f"(LSQI keeps it at most the retention fraction)",
                value=value,
                threshold=c["twang_ratio"],
                **at,
            )
    if fc.residual > c["residual_warn"]:
        out.add(
            "MX008-residual",
            f"the LSQI fit leaves a relative residual of {fc.residual:.3g} for "
            f"{fc.residual_state}: the target modes cannot represent that motion",
            value=fc.residual,
            threshold=c["residual_warn"],
            **at,
        )
