"""GSVD of (A, diag(w)): identities, ordering, independent routes, checks, bad arguments."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest
import scipy.linalg
import yaml

from lsqi_prep.errors import FactorArgumentError, LsqiError, NumericalError
from lsqi_prep.gsvd import (
    TABLE_NAMES,
    THRESHOLD_SOURCES,
    THRESHOLDS,
    factor_checks,
    gsvd_factors,
)

EPS = np.finfo(float).eps


def make_problem(rng, m, k, cond=1.0, n_rigid=0, w_span=1.0):
    """A (m, k) with prescribed 2-norm condition, w log-spaced over w_span, n_rigid zeros."""
    q1, _ = np.linalg.qr(rng.standard_normal((m, k)))
    q2, _ = np.linalg.qr(rng.standard_normal((k, k)))
    sv = np.logspace(0.0, -np.log10(cond), k)
    A = (q1 * sv) @ q2.T
    w = np.logspace(0.0, np.log10(w_span), k)
    rng.shuffle(w)
    w[rng.choice(k, n_rigid, replace=False)] = 0.0
    return A, w


def assert_section5(f, A, w):
    """Every error-severity check passes and the identities hold against recomputation."""
    errors = [x for x in f.checks.findings() if x.severity == "error"]
    assert errors == []
    m, k = A.shape
    tau = 100 * max(m, k) * EPS
    assert f.checks.tau == pytest.approx(tau)
    assert f.checks.rank_a == k
    # Recompute the identities here rather than trusting the record.
    nx = np.linalg.norm(f.X, 2)
    assert np.linalg.norm(f.U.T @ f.U - np.eye(k)) <= tau
    assert np.linalg.norm(f.V.T @ f.V - np.eye(k)) <= tau
    assert np.max(np.abs(f.c**2 + f.s**2 - 1)) <= 10 * EPS
    assert np.linalg.norm(f.U.T @ A @ f.X - np.diag(f.c)) <= tau * np.linalg.norm(A, 2) * nx
    if np.any(w > 0):
        bx = np.diag(w) @ f.X
        assert np.linalg.norm(f.V.T @ bx - np.diag(f.s)) <= tau * np.max(w) * nx
    assert np.all(np.isfinite(f.X)) and f.checks.cond_x < 1 / (1e3 * EPS)


def assert_ordering(f, w):
    r = int(np.count_nonzero(w == 0))
    assert f.n_rigid == r
    np.testing.assert_array_equal(f.s[:r], 0.0)
    np.testing.assert_array_equal(f.c[:r], 1.0)
    assert np.all(f.s[r:] > 0)
    g = f.gamma[r:]
    assert np.all(np.diff(g) <= 0), "elastic generalized values must be non-increasing"


@pytest.mark.parametrize("seed", range(40))
def test_identities_random_ill_conditioned_rigid(seed):
    rng = np.random.default_rng(seed)
    m = int(rng.integers(3, 50))
    k = int(rng.integers(1, m + 1))
    n_rigid = int(rng.integers(0, min(k, 6) + 1))
    cond = 10 ** rng.uniform(0, 6)
    w_span = 10 ** rng.uniform(0, 4)  # omega from 1 to 1e4 rad/s
    A, w = make_problem(rng, m, k, cond, n_rigid, w_span)
    f = gsvd_factors(A, w)
    assert_section5(f, A, w)
    assert_ordering(f, w)


def test_worst_case_conditioning_and_decades():
    # cond(A) = 1e6 with weights spanning 1..1e4 and six rigid columns: the case where a single
    # projection pass (no re-projection of U) fails the tau orthonormality threshold.
    for seed in range(5):
        rng = np.random.default_rng(100 + seed)
        A, w = make_problem(rng, 60, 46, cond=1e6, n_rigid=6, w_span=1e4)
        f = gsvd_factors(A, w)
        assert_section5(f, A, w)
        assert_ordering(f, w)


def test_unit_weights_reduce_to_svd():
    rng = np.random.default_rng(1)
    A, _ = make_problem(rng, 12, 7, cond=1e3)
    f = gsvd_factors(A, np.ones(7))
    u, sv, vt = scipy.linalg.svd(A, full_matrices=False)
    np.testing.assert_allclose(f.gamma, sv, rtol=1e-12)
    # Left vectors and X = V diag(s) up to the sign of each column.
    signs = np.sign(np.sum(f.U * u, axis=0))
    np.testing.assert_allclose(f.U, u * signs, atol=1e-10)
    np.testing.assert_allclose(f.X, vt.T * (f.s * signs), atol=1e-10)


def test_generalized_values_match_generalized_eigenproblem():
    # Independent route (fine for a well-conditioned case): gamma^2 are the eigenvalues of
    # A^T A z = lambda diag(w)^2 z.
    rng = np.random.default_rng(2)
    A, w = make_problem(rng, 15, 8, cond=10.0, w_span=50.0)
    f = gsvd_factors(A, w)
    lam = scipy.linalg.eigh(A.T @ A, np.diag(w**2), eigvals_only=True)
    np.testing.assert_allclose(np.sort(f.gamma**2), np.sort(lam), rtol=1e-10)


def test_orthogonal_columns_known_answer():
    rng = np.random.default_rng(3)
    q, _ = np.linalg.qr(rng.standard_normal((9, 5)))
    norms = np.array([3.0, 0.5, 2.0, 7.0, 1.0])
    w = np.array([1.0, 0.0, 4.0, 2.0, 10.0])
    f = gsvd_factors(q * norms, w)
    elastic = w > 0
    expected = np.sort(norms[elastic] / w[elastic])[::-1]
    np.testing.assert_allclose(f.gamma[1:], expected, rtol=1e-13)
    assert f.n_rigid == 1


def test_all_rigid_columns():
    rng = np.random.default_rng(4)
    A = rng.standard_normal((8, 3))
    f = gsvd_factors(A, np.zeros(3))
    assert_section5(f, A, np.zeros(3))
    np.testing.assert_allclose(A @ f.X, f.U, atol=1e-13)


def test_ascending_weight_order_invariance():
    # Permuting A's columns (with w) permutes X's rows and leaves c, s, U unchanged.
    rng = np.random.default_rng(5)
    A, w = make_problem(rng, 20, 10, cond=1e2, n_rigid=2, w_span=1e4)
    perm = rng.permutation(10)
    f = gsvd_factors(A, w)
    g = gsvd_factors(A[:, perm], w[perm])
    np.testing.assert_allclose(g.c, f.c, rtol=1e-12)
    np.testing.assert_allclose(g.s, f.s, rtol=1e-12)
    np.testing.assert_allclose(np.abs(np.sum(g.U[:, 2:] * f.U[:, 2:], axis=0)), 1.0, atol=1e-9)


def test_factor_checks_on_stored_factors_without_v():
    rng = np.random.default_rng(6)
    A, w = make_problem(rng, 20, 9, cond=1e4, n_rigid=3, w_span=1e3)
    f = gsvd_factors(A, w)
    ch = factor_checks(A, w, f.U, f.c, f.s, f.X)
    assert not ch.v_given
    assert [x.code for x in ch.findings() if x.severity == "error"] == []
    assert ch.cond_a == pytest.approx(f.checks.cond_a)
    assert ch.b_residual <= ch.tau and ch.v_orthonormality <= ch.tau


@pytest.mark.parametrize(
    "field, code",
    [("X", "a_residual"), ("U", "u_orthonormality"), ("s", "unit_circle"), ("Xb", "b_residual")],
)
def test_factor_checks_detect_corruption(field, code):
    rng = np.random.default_rng(7)
    A, w = make_problem(rng, 14, 6, cond=10.0, n_rigid=1, w_span=10.0)
    f = gsvd_factors(A, w)
    U, c, s, X = f.U.copy(), f.c.copy(), f.s.copy(), f.X.copy()
    if field == "X":
        X[2, 3] *= 1 + 1e-9
    elif field == "U":
        U[0, 0] += 1e-9
    elif field == "s":
        s[-1] *= 1 + 1e-12
    else:
        # Scale an elastic column of X in the elastic rows only: breaks V^T B X = diag(s).
        X[w > 0, 4] *= 1 + 1e-9
    codes = [x.code for x in factor_checks(A, w, U, c, s, X, f.V).findings()]
    assert code in codes


def test_condition_findings_and_overrides():
    rng = np.random.default_rng(8)
    A, w = make_problem(rng, 12, 6, cond=1e4, w_span=10.0)
    ch = gsvd_factors(A, w).checks
    found = {x.code: x for x in ch.findings()}
    assert found["cond_a"].severity == "warning"
    assert found["cond_a"].threshold == THRESHOLDS["cond_a_warn"]
    assert ch.findings({"cond_a_warn": 1e5}) == []
    assert {x.severity for x in ch.findings({"cond_a_fail": 1e3})} == {"error"}
    with pytest.raises(FactorArgumentError, match="unknown key.*cond_warn"):
        ch.findings({"cond_warn": 1.0})
    assert set(THRESHOLD_SOURCES) == set(THRESHOLDS)
    with pytest.raises(TypeError):
        THRESHOLDS["cond_a_warn"] = 1.0  # type: ignore[index]


def test_cond_a_above_fail_limit_is_an_error_finding():
    rng = np.random.default_rng(9)
    A, w = make_problem(rng, 12, 6, cond=1e9, w_span=10.0)
    ch = gsvd_factors(A, w).checks
    assert ch.rank_a == 6
    assert [(x.code, x.severity) for x in ch.findings() if x.code == "cond_a"] == [
        ("cond_a", "error")
    ]
    assert not ch.ok


def test_records_are_frozen():
    rng = np.random.default_rng(10)
    A, w = make_problem(rng, 6, 3)
    f = gsvd_factors(A, w)
    with pytest.raises(dataclasses.FrozenInstanceError):
        f.c = f.s  # type: ignore[misc]
    with pytest.raises(ValueError, match="read-only"):
        f.X[0, 0] = 1.0


@pytest.mark.parametrize(
    "A, w, err, match",
    [
        (np.ones(3), np.ones(3), FactorArgumentError, r"A: expected a 2-D"),
        (np.ones((2, 3)), np.ones(3), FactorArgumentError, r"A: .*found m=2 < k=3"),
        (np.eye(3), np.ones(2), FactorArgumentError, r"w: expected shape \(3,\)"),
        (np.eye(3), np.array([1.0, -2.0, 1.0]), FactorArgumentError, r"w: .*>= 0.*-2.0.*1"),
        (np.eye(3) * np.nan, np.ones(3), NumericalError, r"A: expected finite"),
        (np.eye(3), np.array([1.0, np.inf, 1.0]), NumericalError, r"w: expected finite.*index 1"),
        (np.eye(3).astype(complex), np.ones(3), FactorArgumentError, r"A: expected real"),
        (np.zeros((3, 0)), np.ones(0), FactorArgumentError, r"A: expected at least one column"),
        (
            np.array([[1.0, 2.0], [2.0, 4.0], [3.0, 6.0]]),
            np.ones(2),
            NumericalError,
            r"A: expected full column rank 2, found numerical rank 1",
        ),
    ],
)
def test_bad_arguments(A, w, err, match):
    with pytest.raises(err, match=match) as info:
        gsvd_factors(A, w)
    assert isinstance(info.value, LsqiError)


def test_factor_checks_shape_mismatch():
    rng = np.random.default_rng(11)
    A, w = make_problem(rng, 6, 3)
    f = gsvd_factors(A, w)
    with pytest.raises(FactorArgumentError, match=r"X: expected shape \(3, 3\).*found \(2, 2\)"):
        factor_checks(A, w, f.U, f.c, f.s, f.X[:2, :2])


def test_table_names_match_the_schema():
    schema = yaml.safe_load((Path(__file__).parents[1] / "schemas" / "table-1.yaml").read_text())
    stored = [entry["name"] for entry in schema["definitions"]["factor_checks"]]
    assert sorted(TABLE_NAMES.values()) == sorted(stored)
    rng = np.random.default_rng(12)
    A, w = make_problem(rng, 6, 3, n_rigid=1)
    ch = gsvd_factors(A, w).checks
    table = ch.to_table()
    assert sorted(table) == sorted(stored)
    assert table["rank"] == 3.0 and table["cond_A"] == ch.cond_a


# ---------------------------------------------------------------- checks on random vectors


@pytest.mark.parametrize(
    ("m", "k", "cond", "n_rigid", "w_span"),
    [(14, 6, 10.0, 1, 10.0), (200, 30, 1e4, 3, 1e3), (120, 40, 1e7, 0, 1e5), (60, 10, 1e2, 6, 1.0)],
)
def test_probed_checks_bound_the_full_ones_from_below(m, k, cond, n_rigid, w_span):
    """With probes the m-sized quantities are lower bounds of the full ones, so factors that
    pass in full pass with probes; the k-sized ones and the conditioning agree."""
    rng = np.random.default_rng(int(cond) + m)
    A, w = make_problem(rng, m, k, cond=cond, n_rigid=n_rigid, w_span=w_span)
    f = gsvd_factors(A, w)
    full = factor_checks(A, w, f.U, f.c, f.s, f.X, f.V)
    quick = factor_checks(A, w, f.U, f.c, f.s, f.X, f.V, probes=4)
    assert quick.probes == 4 and full.probes is None
    assert quick.u_orthonormality <= full.u_orthonormality
    assert quick.a_residual <= full.a_residual
    for name in ("v_orthonormality", "unit_circle", "b_residual", "cond_x", "rank_a", "tau"):
        assert getattr(quick, name) == getattr(full, name), name
    assert quick.cond_a == pytest.approx(full.cond_a, rel=1e4 * EPS * full.cond_a + 1e-9)
    assert [x.code for x in quick.findings()] == [x.code for x in full.findings()]


def _transposed(U, c, s, X, A):
    return U, c, s, X.T.copy(), A


def _scaled(U, c, s, X, A):
    return U, c, s, X, A * 1.01


def _rows_swapped(U, c, s, X, A):
    A = A.copy()
    A[[0, 5]] = A[[5, 0]]
    return U, c, s, X, A


def _u_perturbed(U, c, s, X, A):
    U = U.copy()
    U[3, 2] += 1e-9
    return U, c, s, X, A


def _c_perturbed(U, c, s, X, A):
    return U, c * (1 + 1e-12), s, X, A


@pytest.mark.parametrize(
    ("damage", "code"),
    [
        (_transposed, "a_residual"),
        (_scaled, "a_residual"),
        (_rows_swapped, "a_residual"),
        (_u_perturbed, "u_orthonormality"),
        (_c_perturbed, "unit_circle"),
    ],
)
def test_probed_checks_detect_corruption(damage, code):
    rng = np.random.default_rng(13)
    A, w = make_problem(rng, 300, 20, cond=30.0, n_rigid=2, w_span=100.0)
    f = gsvd_factors(A, w)
    U, c, s, X, A2 = damage(f.U, f.c, f.s, f.X, A)
    found = factor_checks(A2, w, U, c, s, X, f.V, probes=4).findings()
    assert code in [x.code for x in found]
    assert all("random vectors" in x.message for x in found if x.code in ("a_residual",))


@pytest.mark.parametrize("probes", [None, 4])
def test_non_finite_factors_fail_the_checks_without_an_exception(probes):
    rng = np.random.default_rng(14)
    A, w = make_problem(rng, 12, 4, n_rigid=1)
    f = gsvd_factors(A, w)
    X = f.X.copy()
    X[1, 1] = np.nan
    ch = factor_checks(A, w, f.U, f.c, f.s, X, f.V, probes=probes)
    codes = {x.code for x in ch.findings() if x.severity == "error"}
    assert {"a_residual", "b_residual"} <= codes
    A2 = A.copy()
    A2[0, 0] = np.inf
    assert "a_residual" in {x.code for x in factor_checks(A2, w, f.U, f.c, f.s, f.X).findings()}


@pytest.mark.parametrize("probes", [0, -1, 2.5, True, "4"])
def test_probes_must_be_a_positive_whole_number(probes):
    rng = np.random.default_rng(15)
    A, w = make_problem(rng, 6, 3)
    f = gsvd_factors(A, w)
    with pytest.raises(FactorArgumentError, match="probes: expected a whole number >= 1"):
        factor_checks(A, w, f.U, f.c, f.s, f.X, probes=probes)
