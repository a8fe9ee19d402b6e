"""Checks across a model set: mode tracking and transition forecasts.

For consecutive models (flight order) on the DOFs both share:

- modes are tracked by MAC (:mod:`lsqi_prep.tracking`: a one-to-one assignment, near-repeated
  groups judged as subspaces by their principal angles);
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
from collections.abc import Mapping, Sequence

import numpy as np
import scipy.linalg

from .. import tracking
from ..errors import LsqiError
from ..factors import model_record
from ..modeset import ModeSet
from ..runtime import Transition, source_dofs
from ..table import TableModel
from ..tracking import Tracking, common_dofs, mac_matrix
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
    "MX010-event",
    "MX011-event-retention",
    "MX012-unexplained",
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
    mass : float or None
        Total mass implied by the rigid-body modes of the file
        (:func:`lsqi_prep.prepare.rigid_body_mass`), for event reports.
    """

    name: str
    modes: ModeSet
    rigid: np.ndarray
    fit_dofs: np.ndarray | None = None
    record: TableModel | None = None
    mass: float | None = None


_common = common_dofs


def track_modes(
    src: ModeSet,
    dst: ModeSet,
    rigid_src: np.ndarray,
    rigid_dst: np.ndarray,
    config: CheckConfig,
    dofs: np.ndarray | None = None,
) -> Tracking:
    """:func:`lsqi_prep.tracking.track_modes` with the thresholds of ``config.modelset``
    (``mac_match``, ``repeated_rtol``, ``subspace_angle_deg``)."""
    c = config.modelset
    return tracking.track_modes(
        src,
        dst,
        rigid_src,
        rigid_dst,
        mac_match=c["mac_match"],
        repeated_rtol=c["repeated_rtol"],
        subspace_angle_deg=c["subspace_angle_deg"],
        dofs=dofs,
    )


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
    src: ModelInput,
    dst: ModelInput,
    config: CheckConfig,
    rho: tuple[float, float] | None = None,
    judged: Sequence[int] | None = None,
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
    judged : sequence of int, optional
        Source mode positions whose states the residual is judged on (at an event: the modes
        that continue in the target); default every state, random ones included.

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
    if source is None or not _has(source_dofs(source)[0], target.dofs):
        source = model_record(src.modes, target.dofs, name=src.name).record
    pinv = Transition(source, target, "pinv", rho)
    lsqi = Transition(source, target, "lsqi", rho)
    om_src = src.modes.omega
    el = np.flatnonzero(~src.rigid & (om_src > 0))
    ids = src.modes.mode_ids
    k = src.modes.n_modes

    # Columns of generalized states, each of unit energy, and whether the residual of each
    # is judged.
    keep = set(range(k)) if judged is None else {int(i) for i in judged}
    disp = [np.eye(k)[:, i] / om_src[i] for i in el]
    disp_names = [f"source mode {ids[i]} displaced" for i in el]
    disp_judged = [int(i) in keep for i in el]
    vel = [np.eye(k)[:, i] for i in range(k)]
    vel_names = [f"source mode {ids[i]} moving" for i in range(k)]
    vel_judged = [i in keep for i in range(k)]
    rng = np.random.default_rng(c["seed"])
    for r in range(c["random_states"]):
        if el.size:
            e = np.zeros(k)
            e[el] = rng.standard_normal(el.size) / om_src[el]
            disp.append(e / np.sqrt(np.sum((om_src * e) ** 2)))
            disp_names.append(f"random state {r + 1}")
            disp_judged.append(judged is None)
        v = rng.standard_normal(k)
        vel.append(v / np.linalg.norm(v))
        vel_names.append(f"random state {r + 1}")
        vel_judged.append(judged is None)

    worst = {"pv": (-np.inf, ""), "pt": (-np.inf, ""), "res": (-np.inf, "")}
    lv, lt = [], []

    def note(key, value, name):
        if value > worst[key][0]:
            worst[key] = (value, name)

    zero = np.zeros(k)
    for eta, name, j in zip(disp, disp_names, disp_judged, strict=True):
        if not np.any(pinv.S @ eta):
            continue
        d = lsqi.apply(eta, zero).diagnostics
        note("pv", pinv.apply(eta, zero).diagnostics.potential_after, name)
        lv.append(d.potential_after)
        if j:
            note("res", d.displacement_residual, name)
    for eta_dot, name, j in zip(vel, vel_names, vel_judged, strict=True):
        if not np.any(pinv.S @ eta_dot):
            continue
        d = lsqi.apply(zero, eta_dot).diagnostics
        note("pt", pinv.apply(zero, eta_dot).diagnostics.kinetic_after, name)
        lt.append(d.kinetic_after)
        if j:
            note("res", d.velocity_residual, name)

    def span(v):
        return (min(v), max(v)) if v else (np.nan, np.nan)

    return EnergyForecast(
        pinv_v=worst["pv"][0] if lv else np.nan,
        pinv_t=worst["pt"][0] if lt else np.nan,
        lsqi_v=span(lv),
        lsqi_t=span(lt),
        residual=worst["res"][0] if worst["res"][1] else np.nan,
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
    events: Mapping | None = None,
) -> None:
    """MX001..MX012 over a model set.

    A transition across an event (a separation: grids leave) is judged by what an event
    should look like: one MX010 report (grids leaving, modes lost with the departing
    structure, new modes, the planned retention beside the mass ratio of the rigid-body
    modes), MX011 when the planned retention keeps all the energy although grids leave, and
    the LSQI residual judged on the modes that continue.  A transition without an event
    whose two mode sets span different motions is MX012 (a model in other frames or units
    looks like that).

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
    events : mapping of (from, to) to lsqi_prep.segments.Event, optional
        The transitions that cross an event.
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
        tr = track_modes(a.modes, b.modes, a.rigid, b.rigid, config, common)
        event = (events or {}).get((a_name, b_name))
        judged = None
        if event is None:
            _report_tracking(a, b, tr, out, at)
            _unexplained(a, b, common, out, config, at)
        else:
            _report_event(a, b, tr, event, (rho_v, rho_t), out, config, at)
            judged = [i for i, _, _ in tr.pairs]
        try:
            fc = energy_forecast(a, b, config, (rho_v, rho_t), judged)
        except LsqiError as e:
            out.add("MX009-skipped", f"energy forecast not computed: {e}", **at)
            continue
        _report_energy(fc, out, config, at)


def leaving_share(ms: ModeSet, leaving: np.ndarray) -> np.ndarray:
    """Per mode, the share of its squared motion (all rows of ``ms``) on the ``leaving``
    points: (n_modes,) in [0, 1]."""
    on = np.isin(ms.dofs[:, 0], leaving)
    total = np.sum(ms.shapes**2, axis=0)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(total > 0, np.sum(ms.shapes[on] ** 2, axis=0) / total, 0.0)


def _report_event(a, b, tr: Tracking, event, rho, out: Collector, config: CheckConfig, at):
    """MX010, and MX011 when grids leave but all the energy is planned to stay.

    Lost and new modes are what an event does (the structure changed), so they are counted
    here instead of being reported one by one."""
    c = config.modelset
    share = leaving_share(a.modes, event.leaving)
    departing = [i for i in tr.lost if share[i] >= c["event_leaving_share"]]
    ia = a.modes.mode_ids
    grids = []
    if event.leaving.size:
        grids.append(f"{event.leaving.size} grids leave")
    if event.arriving.size:
        grids.append(f"{event.arriving.size} grids arrive")
    lost = f"{len(tr.lost)} modes lost"
    if tr.lost:
        lost += f" ({len(departing)} of them mostly on the leaving grids)"
    mass = ""
    if a.mass is not None and b.mass is not None and a.mass > 0:
        mass = (
            f"; mass from the rigid-body modes {a.mass:.4g} -> {b.mass:.4g} "
            f"(ratio {b.mass / a.mass:.3g})"
        )
    retention = (
        f"retention {rho[0]:g} planned"
        if rho[0] == rho[1]
        else f"retention V {rho[0]:g}, T {rho[1]:g} planned"
    )
    out.add(
        "MX010-event",
        f"{event.label} at {b.name}: {', '.join(grids) or 'no grid leaves'}, {lost}, "
        f"{len(tr.new)} new modes, {len(tr.pairs)} continue; {retention}{mass}",
        modes=[ia[i] for i in tr.lost],
        points=event.leaving,
        value=rho[0],
        **at,
    )
    if event.leaving.size and rho[0] == 1.0 and rho[1] == 1.0:
        ratio = (
            f" (the rigid-body modes give a mass ratio of {b.mass / a.mass:.3g})"
            if a.mass and b.mass
            else ""
        )
        out.add(
            "MX011-event-retention",
            f"{event.leaving.size} grids leave at {b.name} but the planned energy retention "
            f"is 1: the energy of the departing structure stays in the vehicle; plan "
            f"energy_retention for {a.name} -> {b.name}{ratio}",
            value=1.0,
            threshold=1.0,
            **at,
        )


def _unexplained(a, b, common, out: Collector, config: CheckConfig, at) -> None:
    """MX012: the two mode sets span different motions although no topology change happens.

    Modes that only re-mix within the span the two sets share (burnout changing slosh and
    bending coupling, near-repeated pairs rotating) leave the principal angles between the
    spans small; a mode crossing the edge of a count window makes one of them large; a model
    in other output frames or units makes many of them large.
    """
    c = config.modelset
    angles = np.degrees(
        scipy.linalg.subspace_angles(
            a.modes.restrict(common).shapes, b.modes.restrict(common).shapes
        )
    )
    large = int(np.sum(angles > c["subspace_angle_deg"]))
    share = large / max(angles.size, 1)
    if large >= 2 and share > c["unexplained_share"]:
        out.add(
            "MX012-unexplained",
            f"{large} of the {angles.size} principal angles between the mode sets of {a.name} "
            f"and {b.name} exceed {c['subspace_angle_deg']:g} deg (largest "
            f"{angles.max():.3g} deg) with no topology change between them: is one of them in "
            "other output frames (geometry), other units, or of another structure? (name the "
            "event in 'segments:' if one happens here)",
            value=share,
            threshold=c["unexplained_share"],
            **at,
        )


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
        f"T1/T0 {fc.lsqi_t[0]:.3g} .. {fc.lsqi_t[1]:.3g}; "
        + (
            f"LSQI residual up to {fc.residual:.3g}"
            if np.isfinite(fc.residual)
            else "no state to judge the LSQI residual by (no source mode continues)"
        ),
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
