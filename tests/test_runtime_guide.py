"""schemas/runtime-guide.md and the Python runtime say the same thing.

The guide's procedure is transliterated here line by line and run on a written table, reading
only the documented dataset names with h5py as a simulator would: every method, planned,
unplanned and overridden retention, every solve case, rigid columns (s = 0), the flight-time
lookup and the version rule.  It must give the Python runtime's answers; the constrained fits
are also checked against their optimality conditions, independently of both.
"""

from __future__ import annotations

import math
import re
from pathlib import Path

import h5py
import numpy as np
import pytest

from lsqi_prep import runtime
from lsqi_prep.errors import LsqiError
from lsqi_prep.table.schema import parse_version

from .test_table import TableTransition, make_content, make_model, set_factors, write_table

ROOT = Path(__file__).resolve().parents[1]

EPS = 2.220446049250313e-16

# ---------------------------------------------------------------- the guide, transliterated


def guide_version_ok(text: str) -> bool:
    """Section 0, step 2."""
    m = re.fullmatch(r"([0-9]+)\.([0-9]+)\.([0-9]+)", text)
    return m is not None and int(m.group(1)) == 1


def guide_model_at(times: list[float], t: float) -> int:
    """Section 1: the last model whose time is <= t; the first before the first."""
    if math.isnan(t):
        raise ValueError("a NaN time is refused")
    active = 0
    for i, ti in enumerate(times):
        if ti <= t:
            active = i
    return active


def guide_retention(f: h5py.File, src: str, dst: str) -> tuple[float, float]:
    """Section 1: the first planned entry of the pair, else 1 and 1."""
    g = f["transitions"]
    for a, b, rv, rt in zip(
        g["from_model"][()],
        g["to_model"][()],
        g["energy_retention_v"][()],
        g["energy_retention_t"][()],
        strict=True,
    ):
        if (a.decode(), b.decode()) == (src, dst):
            return float(rv), float(rt)
    return 1.0, 1.0


def guide_solve(c, s, beta, alpha):
    """Section 4, line by line; returns (y, mu, iterations, case)."""
    E = s > 0
    g = c[E] / s[E]
    r = g * g
    t = np.zeros_like(c)
    t[E] = s[E] * s[E] / c[E]
    p = g * beta[E]
    if not alpha > 0:
        y = beta / c
        y[E] = 0.0
        return y, (math.inf if E.any() else 0.0), 0, "rigid-only"

    def evaluate(mu):
        D = r + mu
        q2 = (p / D) ** 2
        return q2.sum(), (q2 / D).sum()

    q = beta[E] / g
    phi, d = (q**2).sum(), ((q / g) ** 2).sum()
    if phi <= alpha**2:
        return beta / c, 0.0, 0, "inactive"
    hi = math.sqrt(np.sum(p**2)) / alpha
    lo, mu, n = 0.0, 0.0, 0
    while True:
        nxt = mu + phi * (math.sqrt(phi) / alpha - 1) / d
        if not lo < nxt < hi:
            nxt = max(math.sqrt(lo * hi), lo + 0.01 * (hi - lo))
        if abs(nxt - mu) <= 4 * EPS * nxt:
            mu = nxt
            break
        mu = nxt
        phi, d = evaluate(mu)
        n += 1
        if abs(math.sqrt(phi) - alpha) <= 1e-12 * alpha:
            break
        if phi > alpha**2:
            lo = mu
        else:
            hi = mu
        if hi - lo <= 4 * EPS * hi:
            break
        assert n < 100, "the guide's root-find reached its cap"
    return beta / (c + mu * t), mu, n, "active"


def guide_apply(f: h5py.File, src: str, dst: str, method: str, rho, eta0, eta_dot0) -> dict:
    """Sections 2, 3, 5 and 6 for one state."""
    gs, gd = f["models"][src], f["models"][dst]
    # Section 2, steps 1-2: the source's fit rows, then its transfer rows (since 1.1.0).
    dofs, shapes = gs["dofs"][()], gs["shapes"][()]
    if "transfer_dofs" in gs:
        dofs = np.vstack([dofs, gs["transfer_dofs"][()]])
        shapes = np.vstack([shapes, gs["transfer_shapes"][()]])
    rows = {tuple(x): i for i, x in enumerate(dofs.tolist())}
    r = [rows[tuple(x)] for x in gd["dofs"][()].tolist()]  # every target DOF is in the source
    s_rows = shapes[r]
    disp = {n: gd["displacement"][n][()] for n in ("U", "c", "s", "X")}
    vel = {n: gd["velocity"][n][()] for n in ("U", "c", "s", "X")}
    W_disp, W_vel = disp["U"].T @ s_rows, vel["U"].T @ s_rows
    P = vel["X"] @ (W_vel / vel["c"][:, None])
    rho_v, rho_t = guide_retention(f, src, dst) if rho is None else rho
    om_src, om_dst = gs["omega"][()], gd["omega"][()]
    V0, T0 = np.sum(om_src**2 * eta0**2), np.sum(eta_dot0**2)
    out = {"mu": (0.0, 0.0), "n": (0, 0), "case": (method, method)}
    if method == "lsqi":
        yd, mu_d, n_d, case_d = guide_solve(
            disp["c"], disp["s"], W_disp @ eta0, math.sqrt(rho_v * V0)
        )
        yv, mu_v, n_v, case_v = guide_solve(
            vel["c"], vel["s"], W_vel @ eta_dot0, math.sqrt(rho_t * T0)
        )
        x, xd = disp["X"] @ yd, vel["X"] @ yv
        out.update(mu=(mu_d, mu_v), n=(n_d, n_v), case=(case_d, case_v))
    elif method == "pinv":
        x, xd = P @ eta0, P @ eta_dot0
    elif method == "direct":
        x, xd = eta0.copy(), eta_dot0.copy()
    else:
        x, xd = np.zeros(len(om_dst)), np.zeros(len(om_dst))
    A = gd["shapes"][()]
    V1, T1 = np.sum(om_dst**2 * x**2), np.sum(xd**2)

    def ratio(after, before):
        return (1.0 if after == 0 else math.inf) if before == 0 else after / before

    def residual(z, b):
        nb = np.linalg.norm(b)
        return np.linalg.norm(A @ z - b) / nb if nb > 0 else np.linalg.norm(A @ z - b)

    out.update(
        x=x,
        xd=xd,
        energies=(V0, V1, T0, T1, ratio(V1, V0), ratio(T1, T0)),
        residuals=(residual(x, s_rows @ eta0), residual(xd, s_rows @ eta_dot0)),
        rho=(rho_v, rho_t),
    )
    return out


# ---------------------------------------------------------------- a written table


@pytest.fixture(scope="module")
def table_path(tmp_path_factory):
    """src (4 modes, 12 DOFs) and dst (3 modes, 8 of src's DOFs in another order), each with a
    rigid column (omega 0, so s = 0 in its displacement factors), and same (4 modes, src's DOFs)
    for `direct`; src -> dst is planned with retention 0.01 / 0.02, src -> same is not."""
    rng = np.random.default_rng(7)
    src = make_model(rng, "src", 0.0, 4)
    src.dofs = np.array([(p, c) for p in (10, 20, 30, 40) for c in (1, 2, 3)], np.int64)
    src.point_ids = np.array([10, 20, 30, 40], np.int64)
    src.coordinates = rng.standard_normal((4, 3))
    src.shapes = rng.standard_normal((12, 4))
    dst = make_model(rng, "dst", 10.0, 3)
    order = rng.permutation(12)[:8]
    dst.dofs = src.dofs[order]
    dst.point_ids = np.unique(dst.dofs[:, 0])
    dst.coordinates = rng.standard_normal((len(dst.point_ids), 3))
    dst.shapes = rng.standard_normal((8, 3))
    same = make_model(rng, "same", 10.0, 4)
    same.dofs, same.point_ids, same.coordinates = src.dofs, src.point_ids, src.coordinates
    same.shapes = src.shapes + 0.1 * rng.standard_normal((12, 4))
    for model in (src, dst, same):
        set_factors(model)
    content = make_content(
        models=[src, dst, same], transitions=[TableTransition("src", "dst", 0.01, 0.02)]
    )
    return write_table(tmp_path_factory.mktemp("guide") / "t.h5", content)


def _states(rng, k):
    return [
        (rng.standard_normal(k) * 3, rng.standard_normal(k) * 40),
        (np.zeros(k), np.zeros(k)),
        (np.zeros(k), rng.standard_normal(k)),
    ]


RUNS = [
    ("src", "dst", "lsqi", None),  # planned: 0.01, 0.02 (the constraints bind)
    ("src", "dst", "lsqi", (0.0, 0.0)),  # rigid only
    ("src", "same", "lsqi", None),  # not planned: 1, 1
    ("src", "same", "lsqi", (0.3, 1.0)),
    ("src", "dst", "pinv", None),
    ("src", "same", "direct", None),
    ("src", "dst", "zero", None),
]


def test_the_guide_gives_the_runtime_answers(table_path):
    table = runtime.load(table_path)
    rng = np.random.default_rng(3)
    cases = set()
    with h5py.File(table_path, "r") as f:
        for src, dst, method, rho in RUNS:
            tr = table.transition(src, dst, method=method, energy_retention=rho)
            for eta, eta_dot in _states(rng, 4):
                g = guide_apply(f, src, dst, method, rho, eta, eta_dot)
                res = tr.apply(eta, eta_dot)
                d = res.diagnostics
                where = (src, dst, method, rho)
                assert g["rho"] == tr.energy_retention, where
                for mine, theirs in ((g["x"], res.eta), (g["xd"], res.eta_dot)):
                    scale = max(np.max(np.abs(theirs)), 1e-300)
                    assert np.max(np.abs(mine - theirs)) <= 1e-12 * scale, where
                energies = tuple(getattr(d, f) for f in runtime.Diagnostics._fields[1:7])
                assert g["energies"] == pytest.approx(energies, rel=1e-12, abs=0), where
                residuals = (d.displacement_residual, d.velocity_residual)
                assert g["residuals"] == pytest.approx(residuals, rel=1e-12, abs=1e-15), where
                multipliers = (d.displacement_multiplier, d.velocity_multiplier)
                assert g["mu"] == pytest.approx(multipliers, rel=1e-9, abs=0), where
                assert g["n"] == (d.displacement_iterations, d.velocity_iterations), where
                assert g["case"] == (d.displacement_case, d.velocity_case), where
                cases.update(g["case"])
    assert cases == {"rigid-only", "inactive", "active", "pinv", "direct", "zero"}


def test_the_guide_fits_are_optimal(table_path):
    """Independent of both: the active fits solve min ||A x - b|| s.t. ||B x|| <= alpha (KKT);
    the rigid-only fit has no constrained energy and fits the rigid column."""
    rng = np.random.default_rng(11)
    eta, eta_dot = rng.standard_normal(4) * 3, rng.standard_normal(4) * 40
    with h5py.File(table_path, "r") as f:
        g = guide_apply(f, "src", "dst", "lsqi", None, eta, eta_dot)
        g0 = guide_apply(f, "src", "dst", "lsqi", (0.0, 0.0), eta, eta_dot)
        gd, gs = f["models/dst"], f["models/src"]
        rows = {tuple(x): i for i, x in enumerate(gs["dofs"][()].tolist())}
        s_rows = gs["shapes"][()][[rows[tuple(x)] for x in gd["dofs"][()].tolist()]]
        A, om_src = gd["shapes"][()], gs["omega"][()]
        fits = (
            ("displacement", eta, g["x"], g0["x"], 0.01 * np.sum(om_src**2 * eta**2), 0),
            ("velocity", eta_dot, g["xd"], g0["xd"], 0.02 * np.sum(eta_dot**2), 1),
        )
        for fs, state, x, x0, alpha2, i in fits:
            B = np.diag(gd[fs]["w"][()])
            b, mu = s_rows @ state, g["mu"][i]
            assert g["case"][i] == "active" and mu > 0
            assert abs(np.linalg.norm(B @ x) - math.sqrt(alpha2)) <= 1e-10 * math.sqrt(alpha2)
            kkt = A.T @ (A @ x - b) + mu * B.T @ B @ x
            assert np.linalg.norm(kkt) <= 1e-10 * np.linalg.norm(A, 2) * np.linalg.norm(b)
            assert np.linalg.norm(B @ x0) <= 1e-12 * np.linalg.norm(x)
            rigid = gd[fs]["s"][()] == 0
            assert np.any(x0[rigid] != 0) == np.any(rigid) == (fs == "displacement")


def test_the_guide_lookup_and_retention_rules(table_path, tmp_path):
    table = runtime.load(table_path)
    times = [table.model(n).time for n in table.models]
    for t in [-1.0, *times, *(t - 1e-9 for t in times), *(t + 1 for t in times), 1e9]:
        assert table.models[guide_model_at(times, t)] == table.model_at(t).name, t
    with pytest.raises(LsqiError):
        table.model_at(float("nan"))
    assert table.switch_times() == [(10.0, "src", "dst")]
    with h5py.File(table_path, "r") as f:
        for src, dst in (("src", "dst"), ("src", "same"), ("dst", "src")):
            rho = table.planned_retention(src, dst) or (1.0, 1.0)
            assert guide_retention(f, src, dst) == rho
    for bad in ((1.5, 1.0), (0.5, -0.1), (math.nan, 1.0)):
        with pytest.raises(LsqiError, match="energy_retention"):
            table.transition("src", "dst", energy_retention=bad)


@pytest.mark.parametrize(
    "version",
    [
        "1.0.0",
        "1.12.3",
        "01.2.3",
        "2.0.0",
        "0.9.9",
        "1.0",
        "1.0.0.1",
        "v1.0.0",
        "1.0.0-rc1",
        "1.0.0 ",
        " 1.0.0",
        "+1.0.0",
        "1..0",
        "",
        "1.0.x",
    ],
)
def test_the_guide_version_rule_is_the_readers(table_path, tmp_path, version):
    try:
        accepted = parse_version(version)[0] == 1
    except ValueError:
        accepted = False
    assert guide_version_ok(version) == accepted
    path = tmp_path / "v.h5"
    path.write_bytes(table_path.read_bytes())
    with h5py.File(path, "r+") as f:
        f.attrs.create("format_version", np.bytes_(version or "\0"))
    if accepted:
        runtime.load(path)
    else:
        with pytest.raises(LsqiError, match="format version"):
            runtime.load(path)


def test_the_guide_on_the_sample_set_with_rigid_modes_kept(tmp_path):
    """Rigid-body modes kept make the displacement factors' X ill-conditioned: there the pinv of
    the guide (velocity factors) and the one of the displacement factors differ by about 1e-10
    of the state, far beyond rounding (about 1e-15 here), so the new states must agree to 1e-12
    of their size."""
    from lsqi_prep.build import build_table
    from lsqi_prep.manifest import load_manifest

    from .test_c_runtime import _rigid_manifest

    path = tmp_path / "rigid.h5"
    build_table(load_manifest(_rigid_manifest(tmp_path)), path)
    table = runtime.load(path)
    rng = np.random.default_rng(5)
    with h5py.File(path, "r") as f:
        for src, dst in (("t000", "t015"), ("t060", "t075"), ("t120", "t125"), ("t105", "t150")):
            k = table.model(src).n_modes
            eta, eta_dot = rng.standard_normal(k) * 1e-2, rng.standard_normal(k) * 1e-1
            for method in runtime.METHODS:
                g = guide_apply(f, src, dst, method, None, eta, eta_dot)
                res = table.transition(src, dst, method=method).apply(eta, eta_dot)
                for mine, theirs in ((g["x"], res.eta), (g["xd"], res.eta_dot)):
                    scale = max(np.max(np.abs(theirs)), 1e-300)
                    assert np.max(np.abs(mine - theirs)) <= 1e-12 * scale, (src, dst, method)
                d = res.diagnostics
                assert g["case"] == (d.displacement_case, d.velocity_case)


def test_the_guide_across_separations_with_transfer_rows(tmp_path):
    """The strap-on vehicle fits each flight segment on its own gridpoints: across a
    separation the target's fit DOFs are among the source's transfer rows (section 2)."""
    from lsqi_prep.build import build_table
    from lsqi_prep.manifest import load_manifest

    path = tmp_path / "boosters.h5"
    build_table(load_manifest(ROOT / "sample_fems" / "boosters" / "manifest.yaml"), path)
    table = runtime.load(path)
    rng = np.random.default_rng(11)
    used_transfer = 0
    with h5py.File(path, "r") as f:
        for src, dst, _ in table.transitions:
            own = {tuple(x) for x in f["models"][src]["dofs"][()].tolist()}
            used_transfer += not {tuple(x) for x in f["models"][dst]["dofs"][()].tolist()} <= own
            k = table.model(src).n_modes
            eta, eta_dot = rng.standard_normal(k) * 1e-2, rng.standard_normal(k) * 1e-1
            for method in ("lsqi", "pinv", "zero"):
                g = guide_apply(f, src, dst, method, None, eta, eta_dot)
                res = table.transition(src, dst, method=method).apply(eta, eta_dot)
                for mine, theirs in ((g["x"], res.eta), (g["xd"], res.eta_dot)):
                    scale = max(np.max(np.abs(theirs)), 1e-300)
                    assert np.max(np.abs(mine - theirs)) <= 1e-12 * scale, (src, dst, method)
    assert used_transfer >= 2  # booster and core separation
