"""LSQI from GSVD factors: agreement with an independent slow route, root-finder targets."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
import scipy.linalg

from lsqi_prep.errors import FactorArgumentError, LsqiError, NumericalError
from lsqi_prep.gsvd import gsvd_factors
from lsqi_prep.lsqi import CASES, SecularProblem, lsqi_solve, secular_solve

EPS = np.finfo(float).eps


def make_problem(rng, m, k, cond=1.0, n_rigid=0, w_span=1.0):
    """A (m, k) with prescribed condition number, w log-spaced over w_span, n_rigid zeros."""
    q1, _ = np.linalg.qr(rng.standard_normal((m, k)))
    q2, _ = np.linalg.qr(rng.standard_normal((k, k)))
    A = (q1 * np.logspace(0.0, -np.log10(cond), k)) @ q2.T
    w = np.logspace(0.0, np.log10(w_span), k)
    rng.shuffle(w)
    w[rng.choice(k, n_rigid, replace=False)] = 0.0
    return A, w


# --- the independent slow route: stacked least squares and bisection on mu ------------------


def stacked_x(A, w, b, mu):
    """argmin ||A x - b||^2 + mu ||diag(w) x||^2 as the least-squares [A; sqrt(mu) B] x = [b; 0]."""
    k = A.shape[1]
    M = np.vstack([A, math.sqrt(mu) * np.diag(w)])
    return scipy.linalg.lstsq(M, np.concatenate([b, np.zeros(k)]))[0]


def reference(A, w, b, alpha):
    """(x, case, mu) by case analysis on lstsq and log-bisection on mu; no GSVD involved."""
    k = A.shape[1]
    rigid = w == 0
    if alpha <= 0:
        x = np.zeros(k)
        if rigid.any():
            x[rigid] = scipy.linalg.lstsq(A[:, rigid], b)[0]
        return x, "rigid-only", math.inf
    x0 = scipy.linalg.lstsq(A, b)[0]
    if np.linalg.norm(w * x0) <= alpha:
        return x0, "inactive", 0.0

    def excess(mu):
        return np.linalg.norm(w * stacked_x(A, w, b, mu)) - alpha

    hi = 1.0
    while excess(hi) > 0:
        hi *= 1e3
    lo = hi / 1e3
    while excess(lo) <= 0:
        hi, lo = lo, lo / 1e3
    while hi / lo - 1.0 > 1e-14:
        mid = math.sqrt(lo * hi)
        if excess(mid) > 0:
            lo = mid
        else:
            hi = mid
    mu = math.sqrt(lo * hi)
    return stacked_x(A, w, b, mu), "active", mu


def kkt_residual(A, w, b, x, mu):
    return np.linalg.norm(A.T @ (A @ x - b) + mu * w * w * x) / (
        np.linalg.norm(A, 2) * np.linalg.norm(b)
    )


def kkt_limit(f):
    """The section-4 KKT target, 1e-10, up to cond(A) = 1e5.  Beyond, the factors' own
    backward error (tau-level, section 5) times cond(A) dominates and the limit grows with it:
    x = X y inherits ||U^T A X - C|| ||X|| ||y|| ~ eps cond(A) ||b|| / ||A||."""
    return 1e-10 * max(1.0, f.checks.cond_a / 1e5)


def test_agrees_with_slow_route_on_random_cases():
    """300 random problems: random m, k; cond up to 1e6; weights over 4 decades; rigid
    columns; inactive and alpha <= 0 cases.  Also the section-4 targets on every active case."""
    rng = np.random.default_rng(20240601)
    iterations = []
    seen = set()
    for _ in range(300):
        m = int(rng.integers(3, 40))
        k = int(rng.integers(1, min(m, 20) + 1))
        n_rigid = int(rng.integers(0, min(k, 6) + 1)) if rng.random() < 0.5 else 0
        A, w = make_problem(rng, m, k, 10 ** rng.uniform(0, 6), n_rigid, 10 ** rng.uniform(0, 4))
        b = rng.standard_normal(m)
        f = gsvd_factors(A, w)
        unconstrained = np.linalg.norm(w * scipy.linalg.lstsq(A, b)[0])
        u = rng.random()
        if u < 0.08:
            alpha = -float(rng.random()) if u < 0.04 else 0.0
        elif u < 0.2:
            alpha = unconstrained * 1.5
        else:
            alpha = unconstrained * 10 ** rng.uniform(-6, -0.01)

        r = lsqi_solve(f, b, alpha)
        x_ref, case_ref, mu_ref = reference(A, w, b, alpha)
        seen.add(r.case)
        assert r.case == case_ref
        assert np.linalg.norm(r.x - x_ref) <= 1e-8 * max(np.linalg.norm(x_ref), 1e-300)
        if r.case == "active":
            iterations.append(r.iterations)
            assert r.active
            assert abs(r.multiplier - mu_ref) <= 1e-8 * mu_ref
            assert abs(r.constraint - alpha) <= 1e-10 * alpha
            assert kkt_residual(A, w, b, r.x, r.multiplier) <= kkt_limit(f)
        elif r.case == "inactive":
            assert r.multiplier == 0.0 and r.iterations == 0 and not r.active
            assert r.constraint <= alpha
            assert kkt_residual(A, w, b, r.x, 0.0) <= kkt_limit(f)
        else:
            assert r.iterations == 0
            assert np.all(r.x[w > 0] == 0.0)
    assert seen == set(CASES)
    iterations = np.array(iterations)
    assert iterations.size > 150
    assert iterations.max() <= 15
    assert 3 <= np.median(iterations) <= 7


def test_wide_spectra_iteration_counts():
    """Generalized values over up to 20 decades, coefficients over 6: still <= 15 iterations."""
    rng = np.random.default_rng(7)
    counts = []
    for _ in range(2000):
        k = int(rng.integers(1, 40))
        span = rng.uniform(0, 20)
        gamma = 10 ** (rng.uniform(-span / 2, span / 2, k) + rng.uniform(-6, 6))
        s = 1 / np.hypot(1, gamma)
        c = gamma * s
        beta = rng.standard_normal(k) * 10 ** rng.uniform(-3, 3, k)
        alpha = np.linalg.norm(beta / gamma) * 10 ** rng.uniform(-12, -1e-6)
        y, mu, it, case = secular_solve(c, s, beta, alpha)
        assert case == 2
        assert abs(np.linalg.norm(s * y) - alpha) <= 1e-10 * alpha
        assert np.allclose(y, c * beta / (c * c + mu * s * s), rtol=1e-15, atol=0)
        counts.append(it)
    assert max(counts) <= 15
    assert 3 <= np.median(counts) <= 7


def test_multiplier_range_by_units():
    """Rescaling A, b by a and w, alpha by v leaves x alone and scales mu by a^2 / v^2: the
    root-find is relative, from mu ~ 1e-19 (m and rad/s of a stiff model) to ~ 1e9."""
    rng = np.random.default_rng(3)
    A, w = make_problem(rng, 24, 12, cond=1e3, n_rigid=2, w_span=1e4)
    b = rng.standard_normal(24)
    base_f = gsvd_factors(A, w)
    alpha = 0.05 * np.linalg.norm(w * scipy.linalg.lstsq(A, b)[0])
    base = lsqi_solve(base_f, b, alpha)
    assert base.case == "active"
    mus = []
    for target in (1e-19, 1e-12, 1e-3, 1e4, 1e9):
        # Split the change of mu between the length scale a and the frequency scale v.
        a = (target / base.multiplier) ** 0.25
        v = 1.0 / a
        r = lsqi_solve(gsvd_factors(a * A, v * w), a * b, v * alpha)
        assert r.case == "active" and r.iterations <= 15
        np.testing.assert_allclose(r.x, base.x, rtol=1e-9, atol=1e-9 * np.abs(base.x).max())
        assert r.multiplier == pytest.approx(base.multiplier * a**2 / v**2, rel=1e-9)
        assert abs(r.constraint - v * alpha) <= 1e-10 * v * alpha
        mus.append(r.multiplier)
    assert min(mus) < 1.1e-19 and max(mus) > 0.9e9


def plain_newton(c, s, beta, alpha, mu0, max_iter=50):
    """Hansen-style plain Newton on phi(mu) - alpha^2: no bracket, sqrt(eps) step test."""
    el = s > 0
    c, s, beta = c[el], s[el], beta[el]
    mu = mu0
    for it in range(1, max_iter + 1):
        d = c * c + mu * s * s
        q = s * c * beta / d
        phi = q @ q
        dphi = -2.0 * (q * q) @ (s * s / d)
        step = -(phi - alpha * alpha) / dphi
        mu += step
        if mu < 0:
            return mu, it, False
        if abs(step) <= math.sqrt(EPS) * mu:
            return mu, it, True
    return mu, max_iter, False


def test_safeguarded_newton_succeeds_where_plain_newton_fails():
    # Stiff modes with tiny generalized values (gamma ~ 1e-6, so gamma^2 ~ 1e-12) and a root
    # ten decades further out (a strongly reduced energy): from mu = 0, Newton on phi grows mu
    # by about 1.5x per step and exhausts its 50 iterations; from a guess right of the root
    # it overshoots to mu < 0.  psi = 1/sqrt(phi) - 1/alpha is nearly linear here.
    gamma = np.array([1e-6, 2e-6])
    s = 1 / np.hypot(1, gamma)
    c = gamma * s
    beta = np.array([1.0, 0.5])
    alpha = 1e-10 * np.linalg.norm(beta / gamma)
    y, mu, it, case = secular_solve(c, s, beta, alpha)
    assert case == 2 and it <= 4
    assert abs(np.linalg.norm(s * y) - alpha) <= 1e-12 * alpha
    _, n_left, ok_left = plain_newton(c, s, beta, alpha, mu0=0.0)
    assert not ok_left and n_left == 50
    mu_right, _, ok_right = plain_newton(c, s, beta, alpha, mu0=10 * mu)
    assert not ok_right and mu_right < 0


def test_case_analysis_small_inline():
    rng = np.random.default_rng(11)
    A, w = make_problem(rng, 10, 5, cond=10.0, n_rigid=2, w_span=100.0)
    b = rng.standard_normal(10)
    f = gsvd_factors(A, w)
    x_ls = scipy.linalg.lstsq(A, b)[0]
    # alpha = inf and alpha at exactly the unconstrained norm: inactive, least squares.
    for alpha in (math.inf, float(np.linalg.norm(w * x_ls)) * (1 + 1e-12)):
        r = lsqi_solve(f, b, alpha)
        assert r.case == "inactive" and r.multiplier == 0.0
        np.testing.assert_allclose(r.x, x_ls, rtol=1e-12)
    # alpha <= 0: only the rigid columns fit, elastic coordinates are exactly zero.
    x_r = scipy.linalg.lstsq(A[:, w == 0], b)[0]
    for alpha in (0.0, -3.0):
        r = lsqi_solve(f, b, alpha)
        assert r.case == "rigid-only" and r.iterations == 0 and r.active
        assert r.multiplier == math.inf
        np.testing.assert_allclose(r.x[w == 0], x_r, rtol=1e-12)
        assert r.constraint == 0.0


def test_no_rigid_and_no_elastic_columns():
    rng = np.random.default_rng(12)
    A, w = make_problem(rng, 8, 4, cond=5.0)
    b = rng.standard_normal(8)
    r = lsqi_solve(gsvd_factors(A, w), b, 0.0)
    assert r.case == "rigid-only" and np.all(r.x == 0.0)
    f0 = gsvd_factors(A, np.zeros(4))
    for alpha in (0.0, 1.0):
        r = lsqi_solve(f0, b, alpha)
        assert r.multiplier == 0.0
        np.testing.assert_allclose(r.x, scipy.linalg.lstsq(A, b)[0], rtol=1e-12)


def test_beta_route_matches_b_route_and_runtime_form():
    # The runtime precomputes W = U^T S_src and forms beta = W eta0.
    rng = np.random.default_rng(13)
    A, w = make_problem(rng, 30, 8, cond=1e2, n_rigid=1, w_span=1e3)
    S_src = rng.standard_normal((30, 11))
    eta0 = rng.standard_normal(11)
    f = gsvd_factors(A, w)
    W = f.U.T @ S_src
    b = S_src @ eta0
    alpha = 0.1 * np.linalg.norm(w * scipy.linalg.lstsq(A, b)[0])
    r_b = lsqi_solve(f, b, alpha)
    r_beta = lsqi_solve(f, alpha=alpha, beta=W @ eta0)
    np.testing.assert_allclose(r_beta.x, r_b.x, rtol=1e-12)
    assert r_beta.iterations == r_b.iterations and r_b.case == "active"
    # The reusable kernel object and the one-shot form agree with the wrapper on the same
    # beta exactly, and with the b route (a beta rounded otherwise) to rounding.
    problem = SecularProblem(f.c, f.s)
    y, mu, it, code = problem.solve(W @ eta0, alpha)
    assert (mu, it, CASES[code]) == (r_beta.multiplier, r_beta.iterations, r_beta.case)
    np.testing.assert_array_equal(f.X @ y, r_beta.x)
    np.testing.assert_allclose(mu, r_b.multiplier, rtol=1e-12)
    np.testing.assert_allclose(f.X @ y, r_b.x, rtol=1e-13)
    # Started from the sums that a product of the state with start_rows gives, the kernel
    # takes the same steps to the same answer (to rounding: the sums are ordered otherwise).
    z = problem.start_rows(W) @ eta0
    n = problem.n_elastic
    sums = [float(z[i * n : (i + 1) * n] @ z[i * n : (i + 1) * n]) for i in range(3)]
    p0, *loop_sums = problem.start(W @ eta0)
    np.testing.assert_allclose(z[2 * n :], p0, rtol=1e-13)
    np.testing.assert_allclose(sums, loop_sums, rtol=1e-13)
    y3, mu3, it3, code3 = problem.solve_from(W @ eta0, alpha, z[2 * n :].tolist(), *sums)
    assert (it3, code3) == (it, code)
    np.testing.assert_allclose(mu3, mu, rtol=1e-12)
    np.testing.assert_allclose(y3, y, rtol=1e-12)
    y2, mu2, _, _ = secular_solve(f.c, f.s, W @ eta0, alpha)
    np.testing.assert_array_equal(y2, y)
    assert mu2 == mu


def test_result_is_frozen():
    rng = np.random.default_rng(14)
    A, w = make_problem(rng, 6, 3, w_span=10.0)
    r = lsqi_solve(gsvd_factors(A, w), rng.standard_normal(6), 0.01)
    with pytest.raises(dataclasses.FrozenInstanceError):
        r.case = "inactive"  # type: ignore[misc]
    with pytest.raises(ValueError, match="read-only"):
        r.x[0] = 0.0


@pytest.fixture
def small():
    rng = np.random.default_rng(15)
    A, w = make_problem(rng, 6, 3, w_span=10.0)
    return gsvd_factors(A, w)


@pytest.mark.parametrize(
    "kwargs, err, match",
    [
        (
            {"b": np.ones(6), "alpha": 1.0, "beta": np.ones(3)},
            FactorArgumentError,
            r"b, beta: expected exactly one.*both",
        ),
        ({"alpha": 1.0}, FactorArgumentError, r"b, beta: expected exactly one.*neither"),
        ({"b": np.ones(5), "alpha": 1.0}, FactorArgumentError, r"b: expected shape \(6,\)"),
        ({"beta": np.ones(4), "alpha": 1.0}, FactorArgumentError, r"beta: expected shape \(3,\)"),
        (
            {"b": np.array([1, 2, np.nan, 0, 0, 0.0]), "alpha": 1.0},
            NumericalError,
            r"b: expected finite.*index 2",
        ),
        ({"b": np.ones(6)}, FactorArgumentError, r"alpha: expected a real number, found None"),
        ({"b": np.ones(6), "alpha": math.nan}, FactorArgumentError, r"alpha: .*found nan"),
        ({"b": np.ones(6), "alpha": "1"}, FactorArgumentError, r"alpha: .*found '1'"),
        (
            {"b": np.ones(6).astype(complex), "alpha": 1.0},
            FactorArgumentError,
            r"b: expected real numbers",
        ),
    ],
)
def test_bad_arguments(small, kwargs, err, match):
    with pytest.raises(err, match=match) as info:
        lsqi_solve(small, **kwargs)
    assert isinstance(info.value, LsqiError)


def test_bad_factors():
    with pytest.raises(FactorArgumentError, match=r"factors: expected GSVD factors.*'U'.*dict"):
        lsqi_solve({"U": np.eye(2)}, np.ones(2), 1.0)
