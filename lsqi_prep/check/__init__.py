"""``lsqi-prep check``: the CI gate over mode-set files, model sets and built tables.

One call, :func:`run_checks`, does everything the command needs::

    report = run_checks(["t000.f06", "t060.pch", "build/table.h5"],
                        manifest="flight.yaml", config=None)
    print(report.text(strict=False))          # or report.json(), report.junit()
    status = report.exit_code(strict=False)   # 0 clean, 1 errors, 2 unreadable input

- Every FILE is checked on its own: a table (``.h5`` or the HDF5 signature) by
  :mod:`.tables`, anything else as a mode-set file by :mod:`.modes`.
- With a manifest, each model's source is checked with what the manifest says about it
  (companion eigenvalues, ``mass_normalized``, subcase, geometry), the selected gridpoints are
  judged per model (and the modes the ``observed`` rule left out listed), and the model set
  (flight order, segments and events, the manifest's mode selection and transitions) by
  :mod:`.modelset`; a dispersed manifest's nominal so, and every dispersion against the
  nominal by :mod:`.dispersions`.

Nothing here changes data.  Bad usage (no input at all, an invalid configuration or manifest)
raises :class:`~lsqi_prep.errors.LsqiError` (exit status 2 in the CLI); everything found in the
inputs, including files that cannot be read, is a :class:`Finding`.  The codes are listed in
``schemas/check-codes.md``.
"""

from __future__ import annotations

import dataclasses
import os
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from ..errors import LsqiError, SelectionError
from ..factors import factor_model
from ..gridpoints.plan import plan_fit
from ..load import prepare_in_order
from ..manifest import Manifest, load_manifest
from ..segments import event_between, plan_segments
from .config import CheckConfig, load_config
from .dispersions import DispersionView, dispersion_view, report_dispersions
from .findings import CODES, Collector, Finding, exit_code
from .inputs import check_model_files
from .modelset import ModelInput, check_modelset
from .modes import check_file, check_gridpoints, check_left_out
from .report import to_json, to_junit, to_text
from .tables import check_table, is_table_file

__all__ = [
    "CODES",
    "CheckConfig",
    "CheckReport",
    "Finding",
    "exit_code",
    "load_config",
    "run_checks",
]

PathLike = str | os.PathLike


@dataclasses.dataclass(frozen=True)
class CheckReport:
    """Everything :func:`run_checks` found.

    Attributes
    ----------
    findings : tuple of Finding
        In the order found.
    ran : tuple of (str or None, str)
        Every ``(file, code)`` check that ran, whether or not it found anything.
    config : CheckConfig
        The thresholds used.
    dispersions : DispersionView or None
        The dispersion view of a dispersed manifest (for ``--plot``).
    """

    findings: tuple
    ran: tuple
    config: CheckConfig
    dispersions: DispersionView | None = None

    def exit_code(self, *, strict: bool = False) -> int:
        """0 no errors, 1 errors (and warnings with ``strict``), 2 unreadable input."""
        return exit_code(self.findings, strict=strict)

    def text(self, *, strict: bool = False, show_info: bool = True) -> str:
        return to_text(self.findings, self.ran, strict=strict, show_info=show_info)

    def json(self, *, strict: bool = False) -> str:
        return to_json(self.findings, self.ran, strict=strict, config_source=self.config.source)

    def junit(self, *, strict: bool = False) -> str:
        return to_junit(self.findings, self.ran, strict=strict)


def run_checks(
    files: Sequence[PathLike] = (),
    *,
    manifest: PathLike | None = None,
    config: PathLike | CheckConfig | None = None,
    progress=None,
    engine=None,
) -> CheckReport:
    """Check mode-set files, tables and (with a manifest) a model set.

    Parameters
    ----------
    files : sequence of path
        Mode-set files (any format the readers know) and table files, in any mix.
    manifest : path or Manifest, optional
        A build manifest: its models are checked as a model set (and their sources as files).
    config : path or CheckConfig, optional
        Thresholds (default ``schemas/check-config.yaml``).
    progress : callable, optional
        ``progress(done, total, what, stage)`` as a dispersed manifest's dispersions are read
        (stage ``"check"``) and around a joint gridpoint choice (``"choose"``), as
        :data:`lsqi_prep.dispersions.batch.Progress`.
    engine : optional
        Where a dispersed manifest's dispersions are read and compared
        (:func:`lsqi_prep.dispersions.engines.make_engine`; default: this process).

    Returns
    -------
    CheckReport

    Raises
    ------
    ManifestError
        An invalid configuration or manifest (naming file and line).
    SelectionError
        Neither files nor a manifest given.
    """
    cfg = config if isinstance(config, CheckConfig) else load_config(config)
    if not files and manifest is None:
        raise SelectionError("expected at least one FILE or a manifest to check, found none")
    out = Collector(cfg.severity)
    man = (
        manifest if manifest is None or isinstance(manifest, Manifest) else load_manifest(manifest)
    )
    covered = set() if man is None else {Path(m.source).resolve() for m in man.models}
    for f in files:
        if Path(f).resolve() in covered:
            continue  # checked below, with what the manifest says about it
        if is_table_file(f) and Path(f).is_file():
            check_table(f, out, cfg)
        else:
            check_file(f, out, cfg)
    view = None
    if man is not None and man.dispersions is not None:
        # The nominal is checked as any model set; then every dispersion against it.
        try:
            _check_manifest(man.for_dispersion(man.dispersions.nominal), out, cfg)
        except LsqiError:
            pass  # the dispersion view reports the nominal as failed
        view = dispersion_view(man, cfg, progress, engine)
        report_dispersions(view, out, cfg, str(man.path))
    elif man is not None:
        _check_manifest(man, out, cfg)
    return CheckReport(tuple(out.findings), tuple(out.ran), cfg, view)


def _check_manifest(man, out: Collector, cfg: CheckConfig) -> None:
    """Each model's files (read once) with what the manifest says about them, then the model
    set prepared, segmented, gridpoints chosen and factored exactly as the build does it."""
    mfile = str(man.path)
    checked = [check_model_files(spec, man, out, cfg) for spec in man.models]
    for spec, mf in zip(man.models, checked, strict=True):
        if mf.files is None:
            out.add(
                "MX009-skipped",
                f"model {spec.name} cannot be read, so the model set is not checked",
                file=mfile,
                model=spec.name,
            )
            return
    files = [mf.files for mf in checked]
    prepared = []
    models = prepare_in_order(man, files, man.reader_filter())
    for spec in man.models:
        try:
            prepared.append(next(models))
        except LsqiError as e:
            out.add(
                "MX009-skipped",
                f"model {spec.name} cannot be prepared, so the model set is not checked: {e}",
                file=mfile,
                model=spec.name,
            )
            return
    segments = plan_segments(man, [pm.modes.point_ids for pm in prepared])
    try:
        plan = plan_fit(man, prepared, segments)
    except LsqiError as e:
        out.add("MX009-skipped", f"gridpoints cannot be chosen: {e}", file=mfile)
        return
    inputs = []
    for pm in prepared:
        name = pm.spec.name
        dofs = plan.dofs[name]
        check_gridpoints(
            pm.modes,
            dofs,
            out,
            cfg,
            file=str(pm.spec.source),
            model=name,
            declared_mass_normalized=True,
        )
        check_left_out(
            pm.info.get("modes_left_out"),
            pm.info.get("observed_threshold"),
            out,
            file=str(pm.spec.source),
            model=name,
        )
        inputs.append(
            ModelInput(
                name,
                pm.modes,
                np.asarray(pm.modes.rigid, dtype=bool),
                dofs,
                _record(pm, dofs, plan.notes[name], plan.transfer[name]),
                mass=pm.info.get("rigid_body_mass"),
            )
        )
    points = {pm.spec.name: pm.modes.point_ids for pm in prepared}
    events = {}
    for t in man.transitions:
        ev = event_between(segments, t.from_, t.to, points)
        if ev is not None:
            events[(t.from_, t.to)] = ev
    transitions = [
        (t.from_, t.to, t.energy_retention_v, t.energy_retention_t) for t in man.transitions
    ]
    check_modelset(inputs, out, cfg, transitions=transitions, file=mfile, events=events)


def _record(pm, dofs, notes, transfer):
    """The table record of a model at its gridpoints (None when it cannot be factored: the
    gridpoint checks above say why)."""
    if dofs.shape[0] < pm.modes.n_modes:
        return None
    try:
        return factor_model(pm, dofs, notes, transfer).record
    except LsqiError:
        return None
