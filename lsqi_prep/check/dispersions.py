"""The dispersion view of ``check --manifest``: every dispersion of a set against the nominal.

For each flight time, every mode of the nominal model is tracked by MAC into the same model of
each dispersion (:func:`~.modelset.track_modes`, one-to-one, near-repeated groups as
subspaces), which gives per nominal mode the frequency it has in each dispersion.  Then:

- MD001: the frequency spread of each nominal mode over the dispersions (mean, standard
  deviation, range);
- MD002: dispersions whose modes come in another order than the nominal's (mode swaps: a
  simulator that takes "mode 9" from every dispersion gets different physical modes);
- MD003: frequencies more than ``modelset.dispersion_outlier_sigma`` standard deviations from
  the mean; MD004: elastic nominal modes that have no match in a dispersion (none of its modes
  continues them: a mode left out of the dispersion's band, say), with their best MAC;
- MD005 / MD006: the twang forecast (:func:`~.modelset.energy_forecast`, the runtime's
  transition on the models as the build stores them, at the gridpoints the build fits at) of
  every transition of every dispersion, the worst over the set per transition;
- MD007: a dispersion that cannot be read or prepared; MD008: the dispersions not compared
  because the nominal cannot be read.

Every dispersion's input files get the nominal's per-file checks (MS002 non-finite values and
the rest, :func:`~.inputs.check_model_files`), in its task, as they are read for the
comparison: each file is read once.

Each dispersion is one task (:func:`view_dispersion`) on any engine of
:mod:`lsqi_prep.dispersions.engines`, the command's own process by default: it reads the
dispersion's files once and returns a few numbers a model; a process that runs tasks reads the
nominal's models once and keeps them.  Under a joint selection (``method: auto`` with
``dispersions.gridpoints: joint``) the selection's sample is read first and its candidate rows
come back, as a build's selection does it, until the points are chosen
(:func:`lsqi_prep.gridpoints.plan.choose_jointly`, the build's own); the sample's forecasts are
made from those rows then (:func:`forecast_held`), and every later dispersion's at those points.
What the tasks found is put together in the manifest's order, so the view is the same on every
engine.
"""

from __future__ import annotations

import dataclasses
import time

import numpy as np

from ..dispersions.engines import SerialEngine
from ..dispersions.tasks import Settings, coordinator_settings, keeps, running
from ..errors import LsqiError, listed
from ..factors import factor_model
from ..gridpoints.plan import choose_jointly, plan_fit
from ..load import fit_rows, load_models, prepare_in_order
from ..manifest import Manifest
from ..segments import plan_segments
from .config import CheckConfig
from .findings import CODES, Collector
from .inputs import check_model_files
from .modelset import ModelInput, energy_forecast, track_modes

DISPERSION_CODES = (
    "MD001-spread",
    "MD002-swapped",
    "MD003-outlier",
    "MD004-unmatched",
    "MD005-twang",
    "MD006-energy",
    "MD007-failed",
    "MD008-uncompared",
)


@dataclasses.dataclass
class DispersionView:
    """What the view found (plain data; :func:`report_dispersions` turns it into findings).

    Attributes
    ----------
    models : list of (str, float)
        Model name and flight time, in flight order.
    mode_ids, nominal_hz : dict of str to ndarray
        Per model, the nominal's mode ids and frequencies (k,).
    dispersions : list
        The ids compared with the nominal (read and prepared), in the manifest's order.
    frequency_hz, mac : dict of str to (n_dispersions, k) float64
        The frequency and MAC of each nominal mode's match in each dispersion (NaN: no match;
        the modes of a near-repeated group matched as a subspace keep their pairing in it).
    unmatched : list of (dispersion, model, int, float or None, str)
        Elastic nominal modes no mode of a dispersion continues: the dispersion, the model, the
        nominal mode id, its best MAC there and what that was with.
    swaps : list of (dispersion, model, list of int)
        Dispersions whose modes change order, with the nominal mode ids involved.
    forecasts : dict of (str, str) to dict
        Per transition: the worst ``pinv_v``, ``pinv_t``, ``residual`` over the dispersions,
        each with the dispersion that gave it (keys ``*_dispersion``).
    failed : dict
        Dispersion id -> message.
    gridpoints : dict or None
        The joint selection's figures (as a build writes them into ``index.json``), when the
        forecasts fit at points chosen jointly.
    checked : dict
        Dispersion id -> (findings, checks that ran) of the per-file checks of its input
        files (:func:`~.inputs.check_model_files`, as the nominal's), in the manifest's order.
    uncompared : list
        The dispersions not compared with the nominal because the nominal cannot be read
        (their files are checked all the same).
    segments : list of (tuple of str, str or None)
        The nominal's segments in flight order: their models and the label of the event
        that starts each (None for the first).  Mode positions do not continue across an
        event (each segment selects its modes afresh).
    """

    models: list
    mode_ids: dict
    nominal_hz: dict
    dispersions: list = dataclasses.field(default_factory=list)
    frequency_hz: dict = dataclasses.field(default_factory=dict)
    mac: dict = dataclasses.field(default_factory=dict)
    unmatched: list = dataclasses.field(default_factory=list)
    swaps: list = dataclasses.field(default_factory=list)
    forecasts: dict = dataclasses.field(default_factory=dict)
    failed: dict = dataclasses.field(default_factory=dict)
    gridpoints: dict | None = None
    checked: dict = dataclasses.field(default_factory=dict)
    uncompared: list = dataclasses.field(default_factory=list)
    segments: list = dataclasses.field(default_factory=list)


def _model_inputs(man: Manifest, prepared, given=None, points=None) -> dict:
    """The models as the build stores them, for the energy forecasts (None where the model
    cannot be factored: the per-model checks say why).  ``given``: the jointly chosen points;
    ``points``: each model's point ids at the pool when ``prepared`` holds only fit rows."""
    if points is None:
        points = [pm.modes.point_ids for pm in prepared]
    plan = plan_fit(man, prepared, plan_segments(man, points), given=given)
    out = {}
    for pm in prepared:
        name = pm.spec.name
        dofs = plan.dofs[name]
        try:
            record = factor_model(pm, dofs, plan.notes[name], plan.transfer[name]).record
        except LsqiError:
            record = None
        rigid = np.asarray(pm.modes.rigid, dtype=bool)
        out[name] = ModelInput(name, pm.modes, rigid, dofs, record)
    return out


def _forecasts(man: Manifest, inputs: dict, cfg: CheckConfig) -> dict:
    """Per transition ``(from, to)``: one dispersion's ``pinv_v``, ``pinv_t`` and
    ``residual`` (transitions whose models cannot be factored or forecast are left out)."""
    out = {}
    for t in man.transitions:
        a, b = inputs[t.from_], inputs[t.to]
        if a.record is None or b.record is None:
            continue
        try:
            fc = energy_forecast(a, b, cfg, (t.energy_retention_v, t.energy_retention_t))
        except LsqiError:
            continue
        out[t.from_, t.to] = {"pinv_v": fc.pinv_v, "pinv_t": fc.pinv_t, "residual": fc.residual}
    return out


def _worst(view: DispersionView, d, forecasts: dict) -> None:
    """Fold one dispersion's forecasts into the view's worst per transition."""
    for key, values in forecasts.items():
        worst = view.forecasts.setdefault(key, {})
        for name, value in values.items():
            if np.isfinite(value) and value > worst.get(name, -np.inf):
                worst[name], worst[f"{name}_dispersion"] = float(value), d
        worst["n"] = worst.get("n", 0) + 1


# ------------------------------------------------------------------- per-dispersion tasks
@dataclasses.dataclass(frozen=True)
class ViewTask:
    """One dispersion of the view, for any engine (:mod:`lsqi_prep.dispersions.engines`).

    Attributes
    ----------
    manifest : Manifest
        The whole set's.
    dispersion : int or str
    config : CheckConfig
    given : (list of int, dict) or None
        The jointly chosen points the forecasts fit at (None: the manifest's own).
    stage : str
        ``"sample"``: a dispersion of a joint selection's sample, read before the points are
        chosen: its candidate rows come back instead of forecasts; ``"forecast"``: forecasts
        at the manifest's or the given points; ``"track"``: no forecasts (the joint points
        could not be chosen); ``"files"``: only the per-file checks and the preparation (the
        nominal cannot be read, so nothing is compared with it).
    settings : Settings
    """

    manifest: Manifest
    dispersion: object
    config: CheckConfig
    given: tuple | None
    stage: str
    settings: Settings


@dataclasses.dataclass(frozen=True)
class ViewResult:
    """What a :class:`ViewTask` found: a few numbers a model (and, for a sample dispersion,
    the candidate rows its forecasts are made from once the points are chosen).

    Attributes
    ----------
    dispersion : int or str
    failed : str or None
        Why the dispersion could not be read or prepared.
    frequency_hz, mac : list of (k,) float64
        Per model, as :attr:`DispersionView.frequency_hz` rows.
    swaps : list of (str, list of int)
    unmatched : list of (str, int, float or None, str)
    forecasts : dict
        As :func:`_forecasts` gives them.
    held : (list of PreparedModel, list of (n,) int64) or None
        A sample dispersion's fit rows and each model's points at the pool.
    findings, ran : tuple
        The per-file checks of the dispersion's input files: what they found and which ran.
    """

    dispersion: object
    failed: str | None = None
    frequency_hz: list = dataclasses.field(default_factory=list)
    mac: list = dataclasses.field(default_factory=list)
    swaps: list = dataclasses.field(default_factory=list)
    unmatched: list = dataclasses.field(default_factory=list)
    forecasts: dict = dataclasses.field(default_factory=dict)
    held: tuple | None = None
    findings: tuple = ()
    ran: tuple = ()


#: The nominal's manifest and prepared models of the last set a process compared with (a
#: worker reads them once for all its dispersions; the coordinator's own read serves a serial
#: view).
_NOMINAL: dict = {}
keeps(_NOMINAL.clear)


def _nominal(man: Manifest):
    key = (str(man.path), man.sha256, man.dispersions.nominal)
    if key not in _NOMINAL:
        _NOMINAL.clear()
        nominal_man = man.for_dispersion(man.dispersions.nominal)
        _NOMINAL[key] = (nominal_man, load_models(nominal_man))
    return _NOMINAL[key]


def view_dispersion(task: ViewTask) -> ViewResult:
    """Read one dispersion, check its files as the nominal's are checked, and compare it with
    the nominal (never raises for bad input: a dispersion that cannot be read or prepared is
    ``failed``)."""
    d, cfg = task.dispersion, task.config
    with running(task.settings):
        try:
            dman = task.manifest.for_dispersion(d)
            found, prepared, why = _read_dispersion(dman, d, cfg)
        except (LsqiError, OSError, UnicodeDecodeError) as e:
            return ViewResult(d, failed=str(e))
        checked = {"findings": tuple(found.findings), "ran": tuple(found.ran)}
        if why is not None:
            return ViewResult(d, failed=why, **checked)
        if task.stage == "files":
            return ViewResult(d, **checked)
        try:
            _, nominal = _nominal(task.manifest)
        except (LsqiError, OSError, UnicodeDecodeError) as e:
            return ViewResult(d, failed=str(e), **checked)
        res = ViewResult(d, **checked)
        for nom, pm in zip(nominal, prepared, strict=True):
            rigid_n = np.isin(nom.modes.mode_ids, nom.info.get("rigid_modes", []))
            rigid_d = np.isin(pm.modes.mode_ids, pm.info.get("rigid_modes", []))
            tr = track_modes(nom.modes, pm.modes, rigid_n, rigid_d, cfg)
            f, mac = _matches(tr, nom.modes, pm.modes)
            res.frequency_hz.append(f)
            res.mac.append(mac)
            for i in tr.lost:
                if not rigid_n[i]:
                    best, what = _best_match(tr, i, nom.modes, pm.modes)
                    res.unmatched.append((nom.spec.name, int(nom.modes.mode_ids[i]), best, what))
            if tr.swapped:
                ids = nom.modes.mode_ids
                involved = sorted({int(ids[p[0]]) for s in tr.swapped for p in s})
                res.swaps.append((nom.spec.name, involved))
        if task.stage == "sample":
            rows = [fit_rows(dman, pm) for pm in prepared]
            return dataclasses.replace(res, held=(rows, [pm.modes.point_ids for pm in prepared]))
        if task.stage == "forecast":
            try:
                inputs = _model_inputs(dman, prepared, task.given)
                res = dataclasses.replace(res, forecasts=_forecasts(dman, inputs, cfg))
            except LsqiError:
                pass  # the model-set checks of the model report it
        return res


def _read_dispersion(dman: Manifest, d, cfg: CheckConfig):
    """A dispersion's files, each read once and checked as it comes
    (:func:`~.inputs.check_model_files`, the nominal's checks), then its models prepared.

    Returns ``(findings, prepared, why)``: a :class:`Collector` of the per-file checks,
    the prepared models (None when the dispersion fails) and why it fails (None when it does
    not): a file a build cannot read, or a mode set with NaN or infinite values (MS002) a
    build cannot prepare.  A file that cannot be opened at all is reported by that reason
    (MD007: the dispersion fails alone) instead of IO001 / IO002, which would mark the whole
    input unreadable.  Of each file checked only the points the preparation reads are kept
    (the manifest's reader filter), so one file is held whole at a time, as a build holds it.
    """
    found = Collector(cfg.severity)
    points = dman.reader_filter()
    why, files = [], []
    for spec in dman.models:
        checked = check_model_files(spec, dman, found, cfg, label=f"{d}/{spec.name}")
        why.extend(f"model {spec.name}: {w}" for w in checked.unread)
        if not checked.unread and not checked.finite:
            why.append(f"model {spec.name}: NaN or infinite values in its mode set (MS002)")
        files.append(None if why else _kept(checked.files, points))
    gone = {f.file for f in found.findings if CODES[f.code].unreadable}
    if gone:
        kept = Collector(cfg.severity)
        kept.absorb(
            [f for f in found.findings if f.file not in gone],
            [r for r in found.ran if r[0] not in gone],
        )
        found = kept
    if why:
        return found, None, "; ".join(why)
    try:
        return found, list(prepare_in_order(dman, files, points)), None
    except LsqiError as e:
        return found, None, str(e)


def _kept(mf, points):
    """``mf`` with only the subcase it is prepared from, at ``points`` (None: all)."""
    if points is None:
        return mf
    try:
        return dataclasses.replace(mf, sets=(mf.modes(points),))
    except LsqiError:
        return mf  # no such subcase: preparing it says so


@dataclasses.dataclass(frozen=True)
class HeldTask:
    """The forecasts of a joint selection's sample dispersion at the chosen points, from the
    candidate rows it was read into (each file read once)."""

    manifest: Manifest
    dispersion: object
    config: CheckConfig
    given: tuple
    held: tuple
    settings: Settings


def forecast_held(task: HeldTask) -> dict:
    """:func:`_forecasts` of a sample dispersion from its held rows ({} when its models
    cannot be planned at the points)."""
    with running(task.settings):
        dman = task.manifest.for_dispersion(task.dispersion)
        rows, points = task.held
        try:
            return _forecasts(dman, _model_inputs(dman, rows, task.given, points), task.config)
        except LsqiError:
            return {}


def _lost_view(task, message: str) -> ViewResult:
    return ViewResult(task.dispersion, failed=message)


def _lost_forecast(task, message: str) -> str:
    return message  # dispersion_view reports it (MD007); the dispersion's tracking stands


def dispersion_view(
    man: Manifest, cfg: CheckConfig, progress=None, engine=None, settings=None
) -> DispersionView | None:
    """Compare every dispersion of ``man`` with its nominal (None when the nominal itself
    cannot be read: ``failed`` then says why, through :func:`report_dispersions`).

    The dispersions are read and compared by ``engine`` (default: this process, one after the
    other; any engine of :mod:`lsqi_prep.dispersions.engines`), and what they found is put
    together in the manifest's order, so the view is the same on every engine.
    ``progress(done, total, what, stage)`` is called after each dispersion is read (stage
    ``"check"``) and before and after a joint gridpoint choice (``"choose"``)."""
    if engine is None:
        engine = SerialEngine()
        try:
            return dispersion_view(man, cfg, progress, engine, settings)
        finally:
            engine.close()  # lets go of the nominal's models it kept
    spec = man.dispersions
    settings = coordinator_settings() if settings is None else settings
    count = [0]

    def tried(d, ok: bool) -> None:
        count[0] += 1
        if progress is not None:
            what = "read" if ok else "failed"
            progress(count[0], len(spec.ids), f"dispersion {d}: {what}", "check")

    results: dict = {}
    forecasts: dict = {}

    def run(tasks) -> None:
        for task, res in engine.map(view_dispersion, tasks, lost=_lost_view):
            results[task.dispersion] = res
            tried(task.dispersion, res.failed is None)

    def view_task(d, stage, given=None):
        return ViewTask(man, d, cfg, given, stage, settings)

    try:
        nominal_man, nominal = _nominal(man)
    except (LsqiError, OSError, UnicodeDecodeError) as e:
        # Nothing to compare with; every dispersion's files are checked all the same.
        view = DispersionView([], {}, {})
        view.failed[spec.nominal] = str(e)
        tried(spec.nominal, False)
        run(view_task(d, "files") for d in spec.ids[1:])
        view.uncompared = list(spec.ids[1:])
        _gather(view, spec.ids, results, forecasts)
        return view
    tried(spec.nominal, True)
    view = DispersionView(
        [(pm.spec.name, pm.spec.time) for pm in nominal],
        {pm.spec.name: pm.modes.mode_ids for pm in nominal},
        {pm.spec.name: pm.modes.frequencies_hz for pm in nominal},
    )
    view.segments = [
        (seg.models, None if seg.event is None else seg.event.label)
        for seg in plan_segments(nominal_man, [pm.modes.point_ids for pm in nominal])
    ]

    given = None
    first: list = []
    joint = man.chooses_jointly()
    if joint:
        # The sample first, so that the points are chosen before the other dispersions are
        # read; its candidate rows are kept until then, as a build's selection keeps them.
        sample = spec.selection_sample()
        first = [d for d in sample if d != spec.nominal]
        run(view_task(d, "sample") for d in first)
        rows = [fit_rows(nominal_man, pm) for pm in nominal]
        held = {spec.nominal: (rows, [pm.modes.point_ids for pm in nominal])}
        held.update({d: results[d].held for d in first if results[d].failed is None})
        if progress is not None:
            models = sum(len(v[0]) for v in held.values())
            what = f"choosing jointly over {models} models of {len(held)} dispersions"
            progress(0, 1, f"gridpoints: {what}", "choose")
        t0 = time.perf_counter()
        try:
            given, view.gridpoints = choose_jointly(man, {k: held[k] for k in sample if k in held})
        except LsqiError:
            pass  # no joint points, so no forecasts: a build of the set fails the same way
        if progress is not None:
            done = "chosen" if given is not None else "not chosen"
            progress(1, 1, f"gridpoints: {done} in {time.perf_counter() - t0:.1f} s", "choose")
        if given is not None:
            held_tasks = [HeldTask(man, d, cfg, given, held[d], settings) for d in held]
            for task, fc in engine.map(forecast_held, held_tasks, lost=_lost_forecast):
                forecasts[task.dispersion] = fc  # a str: why they were not made
        held.clear()
        for d in first:
            if results[d].failed is None:
                results[d] = dataclasses.replace(results[d], held=None)
    else:
        try:
            inputs = _model_inputs(nominal_man, nominal)
            forecasts[spec.nominal] = _forecasts(nominal_man, inputs, cfg)
        except LsqiError:
            pass  # the model-set checks of the nominal report it
    early = set(first)
    stage = "forecast" if given is not None or not joint else "track"
    run(view_task(d, stage, given) for d in spec.ids[1:] if d not in early)

    _gather(view, spec.ids, results, forecasts)
    k = {name: ids.size for name, ids in view.mode_ids.items()}
    for j, (name, _) in enumerate(view.models):
        f = [results[d].frequency_hz[j] for d in view.dispersions]
        m = [results[d].mac[j] for d in view.dispersions]
        view.frequency_hz[name] = np.array(f).reshape(-1, k[name])
        view.mac[name] = np.array(m).reshape(-1, k[name])
    return view


def _gather(view: DispersionView, ids, results: dict, forecasts: dict) -> None:
    """Put what the tasks found together in the manifest's order (the same view whatever
    order the results came in)."""
    for d in ids:
        if isinstance(forecasts.get(d), str):  # its worker died: reported, tracking kept
            view.failed[d] = f"its forecasts were not made: {forecasts[d]}"
        elif d in forecasts:
            _worst(view, d, forecasts[d])
        res = results.get(d)
        if res is None:
            continue
        if res.findings or res.ran:
            view.checked[d] = (res.findings, res.ran)
        if res.failed is not None:
            view.failed[d] = res.failed
            continue
        _worst(view, d, res.forecasts)
        view.swaps.extend((d, name, involved) for name, involved in res.swaps)
        view.unmatched.extend((d, *u) for u in res.unmatched)
    compared = not view.uncompared
    view.dispersions = [
        d for d in ids[1:] if compared and d in results and results[d].failed is None
    ]


def _matches(tr, nom, disp) -> tuple[np.ndarray, np.ndarray]:
    """Per nominal mode, the frequency and MAC of its match in the dispersion (NaN: none)."""
    f = np.full(nom.n_modes, np.nan)
    mac = np.full(nom.n_modes, np.nan)
    for i, j, value in tr.pairs:  # (modes of a group matched as a subspace among them)
        f[i], mac[i] = disp.frequencies_hz[j], value
    return f, mac


def _best_match(tr, i: int, nom, disp) -> tuple[float | None, str]:
    """Nominal mode ``i``'s best MAC in the dispersion (it has no match) and what with."""
    if not tr.mac.shape[1]:
        return None, "the dispersion has no modes"
    j = int(np.argmax(tr.mac[i]))
    owner = [a for a, b, _ in tr.pairs if b == j]
    taken = f", which continues nominal mode {int(nom.mode_ids[owner[0]])}" if owner else ""
    best = float(tr.mac[i, j])
    return best, (
        f"best MAC {best:.2f}, with mode {int(disp.mode_ids[j])} of the "
        f"dispersion's {disp.n_modes}{taken}"
    )


def report_dispersions(view: DispersionView, out: Collector, cfg: CheckConfig, file: str) -> None:
    """The per-file findings of the dispersions' files, then MD001..MD008, from a
    :class:`DispersionView`."""
    for found, ran in view.checked.values():
        out.absorb(found, ran)
    out.ran_on(file, DISPERSION_CODES)
    c = cfg.modelset
    for d, message in view.failed.items():
        out.add("MD007-failed", f"dispersion {d}: {message}", file=file, model=str(d))
    if view.uncompared:
        out.add(
            "MD008-uncompared",
            f"dispersion(s) {listed(view.uncompared)} not compared with the nominal, which "
            "cannot be read (MD007): their files are checked, but no frequency spread, mode "
            "order, match or forecast is reported",
            file=file,
            value=len(view.uncompared),
        )
    ids = view.dispersions
    for name, _ in view.models:
        f = view.frequency_hz[name]
        for j, mode in enumerate(view.mode_ids[name]):
            nom = float(view.nominal_hz[name][j])
            col = f[:, j]
            have = col[np.isfinite(col)]
            if have.size:
                mean, std = float(have.mean()), float(have.std())
                out.add(
                    "MD001-spread",
                    f"mode {mode} ({nom:.4g} Hz nominal): mean {mean:.4g} Hz, standard "
                    f"deviation {std / mean:.2%}, {have.min():.4g} .. {have.max():.4g} Hz over "
                    f"{have.size} dispersion(s)",
                    file=file,
                    model=name,
                    modes=[mode],
                    value=std / mean,
                )
                if have.size >= 3 and std > 0:
                    for i in np.flatnonzero(
                        np.abs(col - mean) > c["dispersion_outlier_sigma"] * std
                    ):
                        z = abs(col[i] - mean) / std
                        out.add(
                            "MD003-outlier",
                            f"dispersion {ids[i]}: mode {mode} at {col[i]:.4g} Hz is {z:.2f} "
                            f"standard deviations from the mean {mean:.4g} Hz",
                            file=file,
                            model=f"{ids[i]}/{name}",
                            modes=[mode],
                            value=z,
                            threshold=c["dispersion_outlier_sigma"],
                        )
            for d, model, lost, best, what in view.unmatched:
                if model == name and lost == mode:
                    out.add(
                        "MD004-unmatched",
                        f"dispersion {d}: nominal mode {mode} ({nom:.4g} Hz) has no match "
                        f"among the dispersion's modes ({what})",
                        file=file,
                        model=f"{d}/{name}",
                        modes=[mode],
                        value=best,
                        threshold=c["mac_match"],
                    )
    for d, name, involved in view.swaps:
        out.add(
            "MD002-swapped",
            f"dispersion {d}: the modes come in another order than the nominal's "
            f"(nominal modes {', '.join(map(str, involved))} change places)",
            file=file,
            model=f"{d}/{name}",
            modes=involved,
            value=len(involved),
        )
    for (a, b), w in view.forecasts.items():
        if "pinv_v" not in w and "pinv_t" not in w:
            continue
        at = {"file": file, "model": f"{a} -> {b}"}
        parts = [
            f"{label} up to {w[key]:.3g} (dispersion {w[key + '_dispersion']})"
            for key, label in (("pinv_v", "pinv V1/V0"), ("pinv_t", "pinv T1/T0"))
            if key in w
        ]
        if "residual" in w:
            parts.append(
                f"LSQI residual up to {w['residual']:.3g} (dispersion {w['residual_dispersion']})"
            )
        out.add(
            "MD006-energy",
            f"over {w['n']} dispersion(s): " + "; ".join(parts),
            value=w.get("pinv_v"),
            **at,
        )
        for key, what in (("pinv_v", "V1/V0"), ("pinv_t", "T1/T0")):
            if w.get(key, 0.0) > c["twang_ratio"]:
                out.add(
                    "MD005-twang",
                    f"in dispersion {w[key + '_dispersion']} the pinv fit multiplies the "
                    f"energy: {what} = {w[key]:.3g} (LSQI keeps it at most the retention)",
                    value=w[key],
                    threshold=c["twang_ratio"],
                    **at,
                )
