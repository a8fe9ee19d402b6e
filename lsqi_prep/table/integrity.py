"""What a table's numbers must satisfy beyond its layout: the checks shared by writing, loading
and validation.

:func:`content_findings` is the one list of these checks.  The writer refuses content with an
error among them, :func:`~lsqi_prep.table.read_table` (so ``runtime.load``) refuses a file with
one, and :func:`~lsqi_prep.table.validate_table` and ``check`` report them.  Loading passes
``probes``: the factor identities of a large model (``m k^2 >= 1e6``) are then checked on a
few random vectors instead of in full (:func:`lsqi_prep.gsvd.factor_checks`), so loading costs
``O(m k)`` per model and vector plus ``O(k^3)``, and a table that passes in full passes with
probes too; smaller models are checked in full, which costs less there.

Per table: finite model times in order, transitions naming models of the table, energy
retention in [0, 1].  Per model: at least one mode and as many DOFs as modes; finite numbers
(NaN only where the format means "not known": coordinates, generalized masses); DOFs unique
(and, from format 1.1, sorted as the writer stores them) with components 0..6; their points
listed once in ``point_ids``; weights ``w = omega >= 0`` for displacement and ones for velocity,
``omega`` exactly 0 for the modes flagged ``rigid``, finite transfer rows;
the factor identities and thresholds of MATH.md section 5 for both factor sets; and the checks
the table stores (rank, tau, cond(A), cond(X), the residuals) agreeing with its data.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Mapping, Sequence

import numpy as np

from ..findings import ERROR, Finding
from ..gsvd import TABLE_NAMES, FactorChecks, factor_checks, threshold_values
from .records import TableContent, TableModel

__all__ = ["FACTOR_SETS", "LOAD_PROBES", "content_findings", "factor_findings", "findings_message"]

#: The factor sets of a model, as the schema's ``factor_set`` placeholder lists them.
FACTOR_SETS = ("displacement", "velocity")
#: Random vectors per factor identity when a table is loaded.
LOAD_PROBES = 4
#: Below this many ``m k^2`` the full identities cost less than the probes: check in full.
_PROBE_WORK = 1e6
_EPS = float(np.finfo(np.float64).eps)
#: Stored condition numbers agree with the data to this relative tolerance (plus
#: ``_COND_ULPS * eps * cond``, the rounding of the smallest singular value): generous against
#: rounding differences between machines, decisive against a number that is not the data's.
_COND_RTOL = 1e-3
_COND_ULPS = 1e4
#: Arrays that must be finite, and those where NaN means "not known" (never infinite).
_FINITE = ("shapes", "eigenvalues", "omega", "frequencies_hz")
_NAN_ALLOWED = ("coordinates", "generalized_mass")
_FACTOR_ARRAYS = ("U", "c", "s", "X", "V", "w")
#: Stored checks held to a threshold: table name -> (threshold key, scaled by tau or eps).
_STORED_LIMITS = {
    "orth_U": ("orthonormality_tau", "tau"),
    "orth_V": ("orthonormality_tau", "tau"),
    "cs": ("unit_circle_eps", "eps"),
    "resid_A": ("residual_tau", "tau"),
    "resid_B": ("residual_tau", "tau"),
}


def content_findings(
    content: TableContent,
    *,
    thresholds: Mapping[str, float] | None = None,
    probes: int | None = None,
    sorted_rows: bool = True,
    checked: Mapping[str, Mapping[str, FactorChecks]] | None = None,
) -> list[Finding]:
    """Every check of a table's numbers; empty for a sound table.

    Parameters
    ----------
    content : TableContent
        As read (or about to be written).
    thresholds : mapping, optional
        Overrides of :data:`lsqi_prep.gsvd.THRESHOLDS` for the factor checks.
    probes : int, optional
        Check the factor identities of models with ``m k^2 >= 1e6`` on this many random vectors
        instead of in full.
    sorted_rows : bool
        Require ``dofs`` in ascending ``(point, component)`` order (format 1.1 and later);
        unique rows are required in any case.
    checked : mapping, optional
        Model name -> factor set -> the :func:`lsqi_prep.gsvd.factor_checks` of exactly that
        model's arrays (``shapes`` and the set's ``w``, ``U``, ``c``, ``s``, ``X``, ``V``),
        computed already (a build has them from factoring); those are judged instead of being
        computed again.  Only without ``probes``.

    Returns
    -------
    list of Finding
        Codes ``content.*`` and ``factors.<check>``, each with the ``path`` of the dataset or
        attribute concerned and the ``model``.
    """
    th = threshold_values(thresholds)
    out = []
    names = [m.name for m in content.models]
    times = [float(m.time) for m in content.models]
    if not all(math.isfinite(t) for t in times) or any(b < a for a, b in itertools.pairwise(times)):
        out.append(
            Finding(
                "content.order",
                ERROR,
                f"models are not in flight-time order with finite times: {times}",
                path="/model_times",
            )
        )
    for i, t in enumerate(content.transitions):
        for end in (t.from_, t.to):
            if end not in names:
                out.append(
                    Finding(
                        "content.transition",
                        ERROR,
                        f"transition {i} names model {end!r}, not in /model_names",
                        path="/transitions",
                    )
                )
        for which, rho in (("v", t.energy_retention_v), ("t", t.energy_retention_t)):
            if not (0.0 <= float(rho) <= 1.0):
                out.append(
                    Finding(
                        "content.retention",
                        ERROR,
                        f"transition {i} ({t.from_} -> {t.to}): energy retention {rho!r}; "
                        "expected a fraction in [0, 1]",
                        path=f"/transitions/energy_retention_{which}",
                        value=float(rho),
                    )
                )
    checked = {} if checked is None or probes is not None else checked
    for model in content.models:
        out += _model_findings(model, th, probes, sorted_rows, checked.get(model.name, {}))
    return out


def factor_findings(
    model: TableModel,
    *,
    thresholds: Mapping[str, float] | None = None,
    probes: int | None = None,
) -> list[Finding]:
    """The MATH.md section 5 checks of both factor sets of one model, against its shapes.

    Codes ``factors.<check>`` (``factors.a_residual``, ``factors.cond_a``, ...) at
    ``/models/<name>/<set>``, with the value and the threshold.
    """
    th = threshold_values(thresholds)
    found = []
    for name in FACTOR_SETS:
        found += _factor_set(model, name, th, probes)[0]
    return found


def findings_message(found: Sequence[Finding], limit: int = 5) -> str:
    """``"<path>: <message>; ..."`` for at most ``limit`` findings, with how many more."""
    shown = "; ".join(f"{x.path}: {x.message}" if x.path else x.message for x in found[:limit])
    more = f" (and {len(found) - limit} more)" if len(found) > limit else ""
    return shown + more


def _factor_set(
    model: TableModel, name: str, th: dict, probes: int | None, checks: FactorChecks | None = None
) -> tuple[list[Finding], FactorChecks]:
    if checks is None:
        f = getattr(model, name)
        m, k = np.shape(model.shapes)
        if probes is not None and m * k * k < _PROBE_WORK:
            probes = None
        checks = factor_checks(
            model.shapes, f["w"], f["U"], f["c"], f["s"], f["X"], f.get("V"), probes=probes
        )
    found = [
        Finding(
            f"factors.{g.code}",
            g.severity,
            g.message,
            path=f"/models/{model.name}/{name}",
            model=model.name,
            value=g.value,
            threshold=g.threshold,
        )
        for g in checks.findings(th)
    ]
    return found, checks


def _model_findings(
    model: TableModel, th: dict, probes, sorted_rows: bool, checked: Mapping
) -> list[Finding]:
    base = f"/models/{model.name}"
    out = []

    def add(code, where, message, **kw):
        out.append(Finding(code, ERROR, message, path=base + where, model=model.name, **kw))

    m, k = np.shape(model.shapes)
    if k < 1:
        add("content.rows", "/shapes", f"expected at least one mode, found k = {k}")
    elif m < k:
        add("content.rows", "/shapes", f"fewer DOFs than modes: m = {m} < k = {k}")
    numeric_ok = 1 <= k <= m
    arrays = [(f"/{n}", getattr(model, n), False) for n in _FINITE]
    arrays += [(f"/{n}", getattr(model, n), True) for n in _NAN_ALLOWED]
    for fs in FACTOR_SETS:
        arrays += [(f"/{fs}/{n}", getattr(model, fs)[n], False) for n in _FACTOR_ARRAYS]
    if model.transfer_shapes is not None:
        arrays.append(("/transfer_shapes", model.transfer_shapes, False))
    for where, value, nan_ok in arrays:
        a = np.asarray(value, dtype=np.float64)
        bad = np.isinf(a) if nan_ok else ~np.isfinite(a)
        if np.any(bad):
            first = tuple(int(i) for i in np.argwhere(bad)[0])
            add(
                "content.nonfinite",
                where,
                f"{int(np.count_nonzero(bad))} {'infinite' if nan_ok else 'non-finite'} "
                f"value(s), the first {_word(a[first])} at index {first}; expected finite "
                "numbers" + (" (or NaN for not known)" if nan_ok else ""),
            )
            numeric_ok = False
    _dof_findings(model, add, sorted_rows)
    omega = np.asarray(model.omega, dtype=np.float64)
    if np.any(omega < 0):
        add("content.weights", "/omega", f"expected omega >= 0, found {omega.min():.6g}")
        numeric_ok = False
    for fs, want in (("displacement", omega), ("velocity", np.ones(omega.shape))):
        w = np.asarray(getattr(model, fs)["w"], dtype=np.float64)
        if not np.array_equal(w, want):
            what = "omega" if fs == "displacement" else "ones"
            add("content.weights", f"/{fs}/w", f"expected w = {what}, found {w.tolist()}")
    if model.rigid is not None:
        flagged = np.asarray(model.rigid).astype(bool)
        if flagged.shape == omega.shape and np.any(flagged & (omega != 0)):
            bad = flagged & (omega != 0)
            add(
                "content.rigid",
                "/rigid",
                f"modes {np.asarray(model.mode_ids)[bad].tolist()} are flagged rigid but their "
                f"omega is {omega[bad].tolist()}, not exactly 0",
            )
    if not numeric_ok:
        return out  # identities of non-finite or misshapen numbers tell nothing more
    for fs in FACTOR_SETS:
        found, checks = _factor_set(model, fs, th, probes, checked.get(fs))
        out += found
        _stored_findings(model, fs, checks, th, add)
    return out


def _word(x: float) -> str:
    """``nan``, ``inf``, ``-inf`` for a person (never ``np.float64(nan)``)."""
    return str(float(x))


def _dof_findings(model: TableModel, add, sorted_rows: bool) -> None:
    dofs = np.asarray(model.dofs).reshape(-1, 2)
    points = np.asarray(model.point_ids).reshape(-1)
    key = dofs[:, 0].astype(np.int64) * 8 + dofs[:, 1]
    comp = dofs[:, 1]
    if np.any((comp < 0) | (comp > 6)):
        bad = comp[(comp < 0) | (comp > 6)]
        add("content.dofs", "/dofs", f"components must be 0..6, found {sorted(set(bad.tolist()))}")
    elif sorted_rows and np.any(np.diff(key) <= 0):
        i = int(np.flatnonzero(np.diff(key) <= 0)[0])
        add(
            "content.dofs",
            "/dofs",
            f"rows must be unique and in ascending (point, component) order, as written; row "
            f"{i + 1} {dofs[i + 1].tolist()} follows {dofs[i].tolist()}",
        )
    elif np.unique(key).size != key.size:
        add("content.dofs", "/dofs", "a (point, component) row appears more than once")
    missing = np.setdiff1d(dofs[:, 0], points)
    if missing.size:
        add("content.points", "/point_ids", f"points of dofs not listed: {missing.tolist()}")
    if np.unique(points).size != points.size:
        add("content.points", "/point_ids", "a point appears more than once")


def _stored_findings(model: TableModel, fs: str, checks: FactorChecks, th: dict, add) -> None:
    """The checks the table stores against those of its data."""
    stored = model.checks.get(fs, {}) if isinstance(model.checks, Mapping) else {}
    tau = th["tau_factor"] * max(checks.m, checks.k) * _EPS
    computed = {
        "rank": float(checks.k),
        "tau": checks.tau,
        "cond_A": checks.cond_a,
        "cond_X": checks.cond_x,
    }
    for attr in TABLE_NAMES.values():
        value = stored.get(attr)
        if value is None:
            continue
        value = float(value)
        where = f"/{fs}@{attr}"
        if attr in _STORED_LIMITS:
            key, scale = _STORED_LIMITS[attr]
            limit = th[key] * (tau if scale == "tau" else _EPS)
            if not (0.0 <= value <= limit):
                add(
                    "content.checks",
                    where,
                    f"records {attr} = {_g(value)}, outside [0, {limit:.3g}]: the table "
                    "records a check its factors did not pass",
                    value=value,
                    threshold=limit,
                )
            continue
        want = computed[attr]
        if attr in ("rank", "tau"):
            ok = value == want or abs(value - want) <= 1e-12 * abs(want)
        else:
            tol = (_COND_RTOL + _COND_ULPS * _EPS * want) * want
            ok = math.isfinite(want) and abs(value - want) <= tol
        if not ok:
            add(
                "content.checks",
                where,
                f"records {attr} = {_g(value)}, but the stored "
                f"{'shapes' if attr != 'cond_X' else 'X'} give {_g(want)}",
                value=value,
                threshold=want,
            )


def _g(x: float) -> str:
    return f"{float(x):.6g}"
