"""Checks on one mode-set file and on the shapes at selected gridpoints.

:func:`check_file` reads a file with the reader registry (a reader's refusal becomes a finding,
not an exception), then runs :func:`check_modeset` on every subcase.  :func:`check_gridpoints`
judges the shapes at chosen DOFs (rank, conditioning); :func:`check_geometry` whether the
chosen grids and output frames are known.  Nothing here changes data.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from .. import readers
from ..errors import LsqiError, ReadError, listed
from ..ids import IdSet
from ..modeset import ModeSet
from ..prepare import rigid_mask
from .config import CheckConfig
from .findings import ERROR, WARNING, Collector

__all__ = [
    "FileResult",
    "Unreadable",
    "check_file",
    "check_geometry",
    "check_gridpoints",
    "check_left_out",
    "check_modeset",
    "model_label",
    "open_for_check",
    "read_for_check",
    "rigid_body_mask",
]

_EPS = float(np.finfo(np.float64).eps)
#: Checks :func:`check_modeset` runs on every readable subcase.
MODESET_CODES = (
    "MS002-nonfinite",
    "MS003-order",
    "MS005-rigid",
    "MS006-rigid-count",
    "MS007-mass-unknown",
    "MS008-mass-unit",
    "MS009-mass-scaled",
    "MS010-mass-nonpositive",
    "MS011-stiffness",
    "MS012-duplicate",
    "MS014-max-unit-mass",
)
GRIDPOINT_CODES = ("GP001-missing", "GP002-rows", "GP003-rank", "GP004-cond")
#: A vector whose largest magnitude is within this of 1 is NORM=MAX as printed (7 digits).
_MAX_RTOL = 1e-6


def model_label(file: str, ms: ModeSet, n_sets: int) -> str:
    """``"<file>"``, or ``"<file> subcase N"`` when the file holds several or labels one."""
    if ms.subcase is None and n_sets == 1:
        return file
    return f"{file} subcase {1 if ms.subcase is None else ms.subcase}"


def rigid_body_mask(ms: ModeSet, ratio: float) -> np.ndarray:
    """(n_modes,) bool: rigid-body modes, frequency below ``ratio`` x the first elastic one.

    Frequencies are ``sqrt(|eigenvalue|) / 2 pi`` here (as Nastran prints them), so a rigid
    mode with a round-off eigenvalue of either sign counts by its magnitude.
    """
    f = np.sqrt(np.abs(ms.eigenvalues)) / (2.0 * np.pi)
    return rigid_mask(np.where(np.isfinite(f), f, np.inf), ratio)


# --------------------------------------------------------------------------- one mode set
def check_modeset(
    ms: ModeSet,
    out: Collector,
    config: CheckConfig,
    *,
    file: str | None = None,
    model: str | None = None,
    declared_mass_normalized: bool = False,
) -> None:
    """Run the MS002..MS012 checks on one mode set, adding findings to ``out``.

    Parameters
    ----------
    ms : ModeSet
        As read (not normalized).
    out : Collector
    config : CheckConfig
    file, model : str, optional
        How findings name the source.
    declared_mass_normalized : bool
        The manifest states that the vectors are mass-normalized (``mass_normalized: true``).
    """
    out.ran_on(file, MODESET_CODES)
    at = {"file": file, "model": model}
    c = config.modes
    _duplicates(ms, out, at)
    finite = _nonfinite(ms, out, at)  # eigenvalues finite: order and rigid modes can be judged
    lam = ms.eigenvalues
    noise = c["eigenvalue_noise"] * (
        float(np.max(np.abs(lam[np.isfinite(lam)]))) if np.any(np.isfinite(lam)) else 0.0
    )
    if finite:
        drop = np.diff(lam)
        bad = np.flatnonzero(drop < -noise)
        if bad.size:
            j = int(bad[0])
            out.add(
                "MS003-order",
                f"eigenvalues decrease: mode {ms.mode_ids[j]} has {lam[j]:.7g}, the next "
                f"mode {ms.mode_ids[j + 1]} {lam[j + 1]:.7g} ({bad.size} decrease(s)); "
                "expected non-decreasing eigenvalues within a subcase",
                modes=np.unique(np.concatenate([ms.mode_ids[bad], ms.mode_ids[bad + 1]])),
                value=float(drop[j]),
                threshold=-noise,
                **at,
            )
        _rigid(ms, out, at, c)
    _masses(ms, out, at, c, noise, declared_mass_normalized)
    _max_with_unit_masses(ms, out, at)


def _max_with_unit_masses(ms: ModeSet, out: Collector, at: dict) -> None:
    """MS014: NORM=MAX vectors (every largest magnitude 1, over all components or over the
    translations) beside generalized masses that are all exactly 1.  Such masses belong to
    mass-normalized vectors (or were never printed), so the build would take the MAX vectors
    as mass-normalized: shapes too large by ``1/sqrt(m_gen)``, typically 10 to 1000 times."""
    gm = ms.generalized_mass
    if gm is None or ms.n_modes < 2 or ms.n_dof == 0 or not np.all(gm == 1.0):
        return
    # NORM=MAX scales the largest component to 1: of all components, or of the
    # translations where a solver (or a converter) leaves the rotations out.
    peaks = [np.max(np.abs(ms.shapes), axis=0)]
    trans = np.isin(ms.dofs[:, 1], (0, 1, 2, 3))
    if np.any(trans):
        peaks.append(np.max(np.abs(ms.shapes[trans]), axis=0))
    if not any(np.all(np.abs(p - 1.0) <= _MAX_RTOL) for p in peaks):
        return
    out.add(
        "MS014-max-unit-mass",
        f"every one of the {ms.n_modes} vectors has its largest component exactly 1 (NORM=MAX) "
        "but every generalized mass is exactly 1, as for mass-normalized vectors: the "
        "masses belong to another normalization (or were not printed), and the vectors would "
        "be used unscaled; give the generalized masses of this run",
        modes=ms.mode_ids,
        value=ms.n_modes,
        **at,
    )


def check_left_out(
    left_out, threshold, out: Collector, *, file: str | None, model: str | None
) -> None:
    """GP006: the modes the manifest's ``observed`` rule left out of a model's selection.

    Parameters
    ----------
    left_out : list of dict or None
        ``mode, frequency_hz, share`` per mode (:func:`lsqi_prep.prepare.select_modes`).
    threshold : float or None
        The rule's least share.
    """
    out.ran_on(file, ["GP006-unobserved"])
    if not left_out:
        return
    shown = ", ".join(
        f"{x['mode']} ({x['frequency_hz']:.4g} Hz, share {x['share']:.2f})" for x in left_out
    )
    out.add(
        "GP006-unobserved",
        f"{len(left_out)} mode(s) left out of the selection: the fit components do not observe "
        f"them: {shown}",
        modes=[x["mode"] for x in left_out],
        value=max(x["share"] for x in left_out),
        threshold=threshold,
        **{"file": file, "model": model},
    )


def _duplicates(ms: ModeSet, out: Collector, at: dict) -> None:
    keys = ms.dofs[:, 0] * 8 + ms.dofs[:, 1]
    u, counts = np.unique(keys, return_counts=True)
    if np.any(counts > 1):
        dup = u[counts > 1]
        shown = ", ".join(f"{k // 8}.{k % 8}" for k in dup[:8])
        out.add(
            "MS012-duplicate",
            f"{dup.size} DOF(s) (point.component) appear more than once: {shown}",
            points=np.unique(dup // 8),
            value=int(dup.size),
            **at,
        )
    for what, ids in (("point", ms.point_ids), ("mode", ms.mode_ids)):
        u, counts = np.unique(ids, return_counts=True)
        if np.any(counts > 1):
            key = "points" if what == "point" else "modes"
            out.add(
                "MS012-duplicate",
                f"{what} id(s) {listed(u[counts > 1])} appear more than once",
                value=int(np.sum(counts > 1)),
                **{key: u[counts > 1]},
                **at,
            )


def _nonfinite(ms: ModeSet, out: Collector, at: dict) -> bool:
    """Report non-finite values; True when the eigenvalues are all finite."""
    ok = True
    bad = ~np.isfinite(ms.shapes)
    if np.any(bad):
        modes = ms.mode_ids[np.any(bad, axis=0)]
        points = np.unique(ms.dofs[np.any(bad, axis=1), 0])
        out.add(
            "MS002-nonfinite",
            f"{int(bad.sum())} non-finite shape value(s) in mode(s) {listed(modes)} at "
            f"point(s) {listed(points)}",
            modes=modes,
            points=points,
            value=int(bad.sum()),
            **at,
        )
    bad = ~np.isfinite(ms.eigenvalues)
    if np.any(bad):
        ok = False
        out.add(
            "MS002-nonfinite",
            f"non-finite eigenvalue(s) for mode(s) {listed(ms.mode_ids[bad])}",
            modes=ms.mode_ids[bad],
            value=int(bad.sum()),
            **at,
        )
    for name in ("generalized_mass", "generalized_stiffness"):
        v = getattr(ms, name)
        # NaN stands for "not given" in a mass column; infinity is never valid.
        if v is not None and np.any(np.isinf(v)):
            out.add(
                "MS002-nonfinite",
                f"infinite {name.replace('_', ' ')} for mode(s) {listed(ms.mode_ids[np.isinf(v)])}",
                modes=ms.mode_ids[np.isinf(v)],
                value=int(np.isinf(v).sum()),
                **at,
            )
    return ok


def _rigid(ms: ModeSet, out: Collector, at: dict, c) -> None:
    rigid = rigid_body_mask(ms, c["rigid_frequency_ratio"])
    n = int(rigid.sum())
    if not n:
        return
    f = np.sqrt(np.abs(ms.eigenvalues)) / (2.0 * np.pi)
    elastic = f[~rigid]
    first = f"{elastic.min():.6g} Hz" if elastic.size else "none"
    out.add(
        "MS005-rigid",
        f"{n} rigid-body mode(s) ({listed(ms.mode_ids[rigid])}), up to {f[rigid].max():.3g} Hz;"
        f" first elastic frequency {first}",
        modes=ms.mode_ids[rigid],
        value=n,
        threshold=c["rigid_frequency_ratio"],
        **at,
    )
    if n > c["max_rigid_modes"]:
        out.add(
            "MS006-rigid-count",
            f"{n} rigid-body modes, more than the {c['max_rigid_modes']} of a free body: a "
            "mechanism or unconnected parts?",
            modes=ms.mode_ids[rigid],
            value=n,
            threshold=c["max_rigid_modes"],
            **at,
        )


def _masses(ms: ModeSet, out: Collector, at: dict, c, noise: float, declared: bool) -> None:
    gm = ms.generalized_mass
    is_mass = declared or ms.normalization == "mass"
    known = np.zeros(ms.n_modes, bool) if gm is None else np.isfinite(gm)
    if not is_mass and not np.all(known):
        miss = ms.mode_ids[~known]
        out.add(
            "MS007-mass-unknown",
            f"generalized mass unknown for mode(s) {listed(miss)} and the modes are not "
            f"declared mass-normalized (normalization {ms.normalization!r}); give a "
            "companion eigenvalue source or state mass_normalized: true in the manifest",
            modes=miss,
            value=int(miss.size),
            **at,
        )
    if gm is None or not np.any(known):
        return
    nonpos = known & (gm <= 0)
    if np.any(nonpos):
        out.add(
            "MS010-mass-nonpositive",
            f"generalized mass <= 0 for mode(s) {listed(ms.mode_ids[nonpos])} (smallest "
            f"{gm[nonpos].min():.7g}); expected > 0",
            modes=ms.mode_ids[nonpos],
            value=float(gm[nonpos].min()),
            threshold=0.0,
            **at,
        )
    dev = np.where(known, np.abs(gm - 1.0), 0.0)
    tol = c["mass_normalization"]
    off = dev > tol
    if np.any(off):
        j = int(np.argmax(dev))
        if is_mass:
            why = "declared in the manifest" if declared else "normalization 'mass'"
            out.add(
                "MS008-mass-unit",
                f"mass-normalized ({why}) but |m_gen - 1| > {tol:g} for mode(s) "
                f"{listed(ms.mode_ids[off])} (worst: mode {ms.mode_ids[j]}, m_gen = "
                f"{gm[j]:.7g})",
                modes=ms.mode_ids[off],
                value=float(dev[j]),
                threshold=tol,
                **at,
            )
        else:
            g = gm[known]
            out.add(
                "MS009-mass-scaled",
                f"generalized masses {g.min():.4g} .. {g.max():.4g} (normalization "
                f"{ms.normalization!r}); the modes will be divided by sqrt(m_gen)",
                modes=ms.mode_ids[off],
                value=float(dev[j]),
                threshold=tol,
                **at,
            )
    gk = ms.generalized_stiffness
    if gk is not None:
        both = known & np.isfinite(gk) & np.isfinite(ms.eigenvalues)
        prod = ms.eigenvalues * np.where(both, gm, 0.0)
        scale = np.maximum(np.abs(gk), np.abs(prod))
        floor = noise * (float(np.max(np.abs(gm[known]))) if np.any(known) else 0.0)
        err = np.where(both, np.abs(gk - prod), 0.0)
        bad = err > c["stiffness_rtol"] * scale + floor
        if np.any(bad):
            rel = err / np.where(scale > 0, scale, 1.0)
            j = int(np.argmax(np.where(bad, rel, -1.0)))
            out.add(
                "MS011-stiffness",
                f"generalized stiffness differs from eigenvalue x generalized mass for "
                f"mode(s) {listed(ms.mode_ids[bad])} (worst: mode {ms.mode_ids[j]}, k_gen = "
                f"{gk[j]:.7g}, eigenvalue x m_gen = {prod[j]:.7g})",
                modes=ms.mode_ids[bad],
                value=float(rel[j]),
                threshold=c["stiffness_rtol"],
                **at,
            )


def check_printed(
    ms: ModeSet, table, out: Collector, config: CheckConfig, *, file=None, model=None
) -> None:
    """MS004: the vectors' eigenvalues against the file's eigenvalue table (and the printed
    radians/cycles where the table carries them as ``radians`` / ``cycles`` attributes).

    Parameters
    ----------
    table : lsqi_prep.readers.EigenTable
        The table of the same subcase.
    """
    out.ran_on(file, ["MS004-printed"])
    at = {"file": file, "model": model}
    rtol = config.modes["printed_rtol"]
    lam = ms.eigenvalues
    scale_all = float(np.max(np.abs(lam))) if lam.size and np.all(np.isfinite(lam)) else 0.0
    floor = config.modes["eigenvalue_noise"] * scale_all
    pos = {int(m): i for i, m in enumerate(np.asarray(table.mode_ids))}
    absent = [int(m) for m in ms.mode_ids if int(m) not in pos]
    if absent:
        out.add(
            "MS004-printed",
            f"mode(s) {listed(absent)} have vectors but no row in the eigenvalue table",
            severity=WARNING,
            modes=absent,
            **at,
        )
    gm = np.asarray(table.generalized_mass, dtype=float)
    mine = {int(m) for m in ms.mode_ids}
    unprinted = [
        int(m) for m, g in zip(table.mode_ids, gm, strict=True) if g != 0 and m not in mine
    ]
    if unprinted:
        # A root with a generalized mass has a vector; the run printed only some of them (an
        # output request for some modes), or the file lost them.
        out.add(
            "MS004-printed",
            f"mode(s) {listed(unprinted)} have a generalized mass in the eigenvalue table but "
            "no vector in the file",
            severity=WARNING,
            modes=unprinted,
            **at,
        )
    have = np.array([int(m) in pos for m in ms.mode_ids])
    if not np.any(have):
        return
    mine = np.flatnonzero(have)
    rows = np.array([pos[int(m)] for m in ms.mode_ids[have]])

    def compare(what, a, b, fl):
        a = np.asarray(a, dtype=float)
        b = np.asarray(b, dtype=float)
        ok = np.isfinite(a) & np.isfinite(b)
        err = np.where(ok, np.abs(a - b), 0.0)
        bad = err > rtol * np.maximum(np.abs(a), np.abs(b)) + fl
        if np.any(bad):
            j = int(np.argmax(np.where(bad, err, -1.0)))
            ids = ms.mode_ids[mine][bad]
            out.add(
                "MS004-printed",
                f"{what} for mode(s) {listed(ids)} (worst: mode {ms.mode_ids[mine][j]}, "
                f"{a[j]:.7g} vs {b[j]:.7g}; relative tolerance {rtol:g})",
                modes=ids,
                value=float(err[j] / max(abs(a[j]), abs(b[j]), 1e-300)),
                threshold=rtol,
                **at,
            )

    compare(
        "eigenvalue of the vector differs from the eigenvalue table",
        lam[mine],
        np.asarray(table.eigenvalues)[rows],
        floor,
    )
    radians = getattr(table, "radians", None)
    if radians is not None:
        radians = np.asarray(radians, dtype=float)[rows]
        compare(
            "printed radians differ from sqrt(|eigenvalue|)",
            np.sqrt(np.abs(lam[mine])),
            radians,
            np.sqrt(floor),
        )
        cycles = getattr(table, "cycles", None)
        if cycles is not None:
            compare(
                "printed cycles differ from radians / 2 pi",
                radians / (2 * np.pi),
                np.asarray(cycles, dtype=float)[rows],
                np.sqrt(floor) / (2 * np.pi),
            )


# --------------------------------------------------------------------------- gridpoints
def check_gridpoints(
    ms: ModeSet,
    dofs: np.ndarray,
    out: Collector,
    config: CheckConfig,
    *,
    file: str | None = None,
    model: str | None = None,
    declared_mass_normalized: bool = False,
) -> None:
    """GP001..GP004 on the mode shapes at ``dofs``.

    Parameters
    ----------
    ms : ModeSet
        All modes that take part (rigid-body modes included).
    dofs : (m, 2) int
        ``(point, component)`` rows of the selection.
    declared_mass_normalized : bool
        Take the vectors as mass-normalized (else they are scaled by the generalized masses
        when known, and used as given when not).
    """
    out.ran_on(file, GRIDPOINT_CODES)
    at = {"file": file, "model": model}
    dofs = np.asarray(dofs, dtype=np.int64).reshape(-1, 2)
    keys = ms.dofs[:, 0] * 8 + ms.dofs[:, 1]
    want = dofs[:, 0] * 8 + dofs[:, 1]
    present = np.isin(want, keys)
    if not np.all(present):
        miss = dofs[~present]
        shown = ", ".join(f"{p}.{c}" for p, c in miss[:8])
        out.add(
            "GP001-missing",
            f"{len(miss)} selected DOF(s) (point.component) not in the mode set: {shown}",
            points=np.unique(miss[:, 0]),
            value=len(miss),
            **at,
        )
        dofs = dofs[present]
    m, k = dofs.shape[0], ms.n_modes
    if m < k:
        out.add(
            "GP002-rows",
            f"{m} selected DOFs for {k} modes; the fit needs at least as many rows as modes",
            value=m,
            threshold=k,
            **at,
        )
        return
    A = _normalized(ms, declared_mass_normalized).restrict(dofs).shapes
    if not np.all(np.isfinite(A)):
        return  # reported as MS002; an SVD of it means nothing
    _rank_and_cond(A, ms.mode_ids, out, config, at, np.unique(dofs[:, 0]))


def _normalized(ms: ModeSet, declared: bool) -> ModeSet:
    if declared or ms.normalization == "mass":
        return ms
    gm = ms.generalized_mass
    if gm is None or not np.all(np.isfinite(gm) & (gm > 0)):
        return ms  # masses unknown (MS007) or bad (MS010): judge the shapes as given
    return ms.mass_normalized()


def _rank_and_cond(A, mode_ids, out, config, at, points) -> None:
    m, k = A.shape
    _, sv, vt = np.linalg.svd(A, full_matrices=False)
    tol = sv[0] * max(m, k) * _EPS if sv.size else 0.0
    rank = int(np.count_nonzero(sv > tol))
    if rank < k:
        # The modes the shapes cannot tell apart: those in the numerical null space.
        null = vt[rank:]
        weight = np.sqrt(np.sum(null**2, axis=0))
        involved = mode_ids[weight > 0.1]
        out.add(
            "GP003-rank",
            f"rank {rank} at the selected DOFs, expected {k} (one per mode); mode(s) "
            f"{listed(involved)} cannot be told apart there: choose other gridpoints",
            modes=involved,
            points=points,
            value=rank,
            threshold=k,
            **at,
        )
        return
    cond = float(sv[0] / sv[-1])
    g = config.gridpoints
    if cond > g["cond_fail"]:
        out.add(
            "GP004-cond",
            f"cond(A) = {cond:.3g} at the selected DOFs exceeds "
            f"{g['cond_fail']:.3g}: the fit is numerically meaningless",
            severity=ERROR,
            points=points,
            value=cond,
            threshold=g["cond_fail"],
            **at,
        )
    elif cond > g["cond_warn"]:
        out.add(
            "GP004-cond",
            f"cond(A) = {cond:.3g} at the selected DOFs exceeds "
            f"{g['cond_warn']:.3g}: the fit cannot separate the modes well",
            severity=WARNING,
            points=points,
            value=cond,
            threshold=g["cond_warn"],
            **at,
        )


def check_geometry(
    ms: ModeSet,
    geometry,
    points: IdSet | None,
    out: Collector,
    *,
    file: str | None = None,
    model: str | None = None,
) -> None:
    """GP005 (selected points without geometry) and MS013 (grids of the mode set whose output
    frame the geometry does not define).

    Parameters
    ----------
    geometry : lsqi_prep.geometry.Geometry
    points : IdSet, optional
        The selected points; all grid points of the mode set when omitted.
    """
    out.ran_on(file, ["GP005-geometry", "MS013-frame"])
    at = {"file": file, "model": model}
    grids = ms.point_ids[ms.point_types == "G"]
    sel = grids if points is None else points.select(grids)
    _, found = geometry.lookup(sel)
    if not np.all(found):
        out.add(
            "GP005-geometry",
            f"{int((~found).sum())} selected grid(s) not in the geometry "
            f"({', '.join(geometry.files) or '<memory>'}): {listed(sel[~found])}",
            points=sel[~found],
            value=int((~found).sum()),
            **at,
        )
    _, found_all = geometry.lookup(grids)
    missing = grids[~found_all]
    if missing.size:
        out.add(
            "MS013-frame",
            f"{missing.size} grid(s) of the mode set are not in the geometry, so their "
            f"output frames (CD) are unknown: {listed(missing)}",
            points=missing,
            value=int(missing.size),
            **at,
        )


# --------------------------------------------------------------------------- one file
@dataclasses.dataclass(frozen=True)
class FileResult:
    """What :func:`check_file` read: the mode sets (as read, with companion masses attached)
    and how findings name them."""

    file: str
    sets: tuple[ModeSet, ...]
    labels: tuple[str, ...]


def check_file(
    path: str | Path,
    out: Collector,
    config: CheckConfig,
    *,
    format: str | None = None,
    subcase: int | None = None,
    declared_mass_normalized: bool = False,
    label: str | None = None,
) -> FileResult:
    """Read a mode-set file and run the per-mode-set checks on each of its subcases.

    Parameters
    ----------
    path : path
    out : Collector
    config : CheckConfig
    format : str, optional
        Reader name (detected when omitted).
    subcase : int, optional
        Check only this subcase (default: every subcase of the file).
    declared_mass_normalized : bool
        The mode sets are declared mass-normalized.
    label : str, optional
        Model name for findings (default: file name, with the subcase when needed).

    Returns
    -------
    FileResult
        With no sets when the file could not be read.
    """
    file = str(path)
    contents = read_for_check(path, out, format=format, label=label)
    if contents is None:
        return FileResult(file, (), ())
    sets = contents.sets
    if subcase is not None:
        try:
            sets = (readers.pick_subcase(sets, subcase, file),)
        except LsqiError as e:
            out.add("MS001-read", str(e), file=file, model=label)
            return FileResult(file, (), ())
    return check_sets(
        file,
        sets,
        contents.tables,
        out,
        config,
        declared_mass_normalized=declared_mass_normalized,
        label=label,
    )


@dataclasses.dataclass(frozen=True)
class Unreadable:
    """Why :func:`open_for_check` could not read a file: the finding's code and message."""

    code: str
    message: str


def read_for_check(
    path: str | Path, out: Collector, *, format: str | None = None, label: str | None = None
):
    """The file's :class:`~lsqi_prep.readers.FileContents`, or None with a finding (IO001,
    IO002 or MS001) saying why it cannot be read."""
    got = open_for_check(path, out, format=format, label=label)
    return None if isinstance(got, Unreadable) else got


def open_for_check(
    path: str | Path, out: Collector, *, format: str | None = None, label: str | None = None
):
    """As :func:`read_for_check`, but the :class:`Unreadable` the finding was made from
    instead of None (for a caller that reports it in other words too)."""
    file = str(path)
    out.ran_on(file, ["IO001-missing", "IO002-format", "MS001-read"])
    got = _open(Path(path), format)
    if isinstance(got, Unreadable):
        model = label if got.code == "MS001-read" else None
        out.add(got.code, got.message, file=file, model=model)
    return got


def _open(p: Path, format: str | None):
    if not p.exists() or p.is_dir():
        what = "no such file" if not p.exists() else "expected a file, found a directory"
        return Unreadable("IO001-missing", what)
    try:
        reader = readers.detect_format(p) if format is None else readers.formats()[format]
    except ReadError as e:
        return Unreadable("IO002-format", str(e))
    except KeyError:
        return Unreadable(
            "IO002-format", f"format {format!r} is not one of {sorted(readers.formats())}"
        )
    try:
        return readers.read_file(p, format=reader.name)
    except LsqiError as e:
        return Unreadable("MS001-read", str(e))


def check_sets(
    file: str,
    sets: Sequence[ModeSet],
    tables: Sequence,
    out: Collector,
    config: CheckConfig,
    *,
    declared_mass_normalized: bool = False,
    label: str | None = None,
) -> FileResult:
    """The per-mode-set checks on mode sets already read from ``file`` (one per subcase), and
    their vectors' eigenvalues against the file's eigenvalue ``tables``."""
    labels = []
    for ms in sets:
        if label is None:
            name = model_label(file, ms, len(sets))
        else:
            name = label if len(sets) == 1 else f"{label} subcase {ms.subcase}"
        labels.append(name)
        check_modeset(
            ms,
            out,
            config,
            file=file,
            model=name,
            declared_mass_normalized=declared_mass_normalized,
        )
        table = _table_of(tables, ms, len(sets))
        if table is not None:
            check_printed(ms, table, out, config, file=file, model=name)
    return FileResult(file, tuple(sets), tuple(labels))


def _table_of(tables, ms, n_sets):
    """The table the vectors belong to (the reader's choice: every mode listed with the
    vectors' eigenvalues); else the first of the same subcase, to report how they differ."""
    from ..readers import matching_table

    k = matching_table(tables, ms.subcase, ms.mode_ids, ms.eigenvalues)
    if k is not None:
        return tables[k]
    for t in tables:
        if t.subcase == ms.subcase:
            return t
    if len(tables) == 1 and n_sets == 1:
        return tables[0]
    return None
