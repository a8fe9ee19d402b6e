"""Gridpoint selection on synthetic free-free beam mode shapes."""

from __future__ import annotations

import json

import numpy as np
import pytest
import scipy.linalg

from lsqi_prep.errors import SelectionError
from lsqi_prep.gridpoints.baselines import evenly_spaced, random_baseline
from lsqi_prep.gridpoints.dopt import _Model, dopt_order
from lsqi_prep.gridpoints.linalg import svals_tall
from lsqi_prep.gridpoints.plot import plot_selection
from lsqi_prep.gridpoints.quality import candidate_blocks, fit_quality
from lsqi_prep.gridpoints.select import select_points
from lsqi_prep.modeset import ModeSet

# beta_n L of a free-free uniform beam (roots of cos(x) cosh(x) = 1).
ROOTS = (
    4.730040744862704,
    7.853204624095838,
    10.995607838001671,
    14.137165491257464,
    17.278759657399480,
    20.420352245626059,
    23.561944902040455,
    26.703537555508188,
)


def freefree(x, n):
    """Elastic mode n of a unit free-free beam at x in [0, 1], in an overflow-free form."""
    bl = ROOTS[n]
    z = bl * x
    den = np.sinh(bl) - np.sin(bl)
    one_m_sigma = (-np.exp(-bl) - np.sin(bl) + np.cos(bl)) / den  # 1 - sigma, no cancellation
    sigma = 1.0 - one_m_sigma
    cosh_m_sinh = 0.5 * (one_m_sigma * np.exp(z) + (1.0 + sigma) * np.exp(-z))
    return cosh_m_sinh + np.cos(z) - sigma * np.sin(z)


def beam_blocks(n_points=200, n_elastic=6, n_models=3, seed=0, mix=0.05):
    """Per-model (n_points, 2, k) blocks: bending in both lateral planes, slightly coupled.

    Each model mixes the analytic modes by its own ``I + mix * randn``: slightly different
    shapes per model, as at successive flight times.
    """
    rng = np.random.default_rng(seed)
    x = np.linspace(0.0, 1.0, n_points)
    base = np.column_stack([np.ones_like(x), x - 0.5] + [freefree(x, i) for i in range(n_elastic)])
    base /= np.linalg.norm(base, axis=0)
    m = base.shape[1]
    blocks = []
    for _ in range(n_models):
        blk = np.zeros((n_points, 2, 2 * m))
        blk[:, 0, :m] = base
        blk[:, 1, m:] = base
        blocks.append(blk @ (np.eye(2 * m) + mix * rng.standard_normal((2 * m, 2 * m))))
    return x, blocks


@pytest.fixture(scope="module")
def beam():
    x, blocks = beam_blocks()
    xyz = np.column_stack([x * 40.0, np.zeros_like(x), np.zeros_like(x)])
    return np.arange(1, x.size + 1) * 10, xyz, blocks


def test_default_selection_beats_random_sets_and_even_spacing(beam):
    pids, xyz, blocks = beam
    r = select_points(blocks, pids, xyz=xyz)
    k = max(b.shape[2] for b in blocks)
    assert r.chosen.n_rows >= np.ceil(1.5 * k)
    rb = random_baseline(blocks, r.point_ids.size, 1000, np.random.default_rng(7))
    print(
        f"\nworst cond: selected {r.chosen.worst_cond:.3f} (greedy D-opt alone "
        f"{r.before_refinement.worst_cond:.3f}), evenly spaced {r.evenly_spaced.worst_cond:.3f}, "
        f"random best {rb.best_worst_cond:.3f} median {rb.median_worst_cond:.3f}, "
        f"all candidates {r.all_candidates.worst_cond:.3f}"
    )
    assert r.refined
    assert r.chosen.worst_cond <= rb.best_worst_cond
    assert r.chosen.worst_cond < r.evenly_spaced.worst_cond
    # More rows never lower sigma_min (interlacing); the condition number has no such bound.
    assert np.all(r.all_candidates.sigma_min >= r.chosen.sigma_min)


def test_greedy_dopt_alone_far_better_than_typical_random_set(beam):
    # Pure D-optimal maximizes the determinant, not the condition number: it is well ahead
    # of a typical random set but (on this beam) not of the best of 1000 (see refine).
    pids, _, blocks = beam
    r = select_points(blocks, pids, refine=False)
    assert not r.refined
    rb = random_baseline(blocks, r.point_ids.size, 1000, np.random.default_rng(7))
    assert r.chosen.worst_cond < 0.5 * rb.median_worst_cond
    assert np.sum(r.chosen.log_det) > np.sum(r.evenly_spaced.log_det)


def test_refinement_never_worsens_and_keeps_forced(beam):
    pids, _, blocks = beam
    forced = [pids[100], pids[50]]
    r = select_points(blocks, pids, forced=forced, refine=True)
    assert r.point_ids[:2].tolist() == forced
    assert r.chosen.worst_cond <= r.before_refinement.worst_cond
    assert np.unique(r.point_ids).size == r.point_ids.size


def test_dopt_first_k_rows_equal_qr_column_pivoting():
    # mix > 0 breaks the mirror symmetry of the beam, whose exact ties make any order valid.
    x, blocks = beam_blocks(n_models=1, n_elastic=8, mix=0.1)
    phi = blocks[0][:, :1, :10]  # one component, 10 modes: one point = one row
    k = phi.shape[2]
    order, _ = dopt_order([phi], k, np.zeros(0, np.int64), lazy=True)
    order_full, _ = dopt_order([phi], k, np.zeros(0, np.int64), lazy=False)
    _, piv = scipy.linalg.qr(phi[:, 0, :].T, mode="r", pivoting=True)
    assert order.tolist() == piv[:k].tolist()
    assert order_full.tolist() == piv[:k].tolist()
    r = select_points([phi], np.arange(x.size), method="qr", count=k, refine=False)
    assert r.index.tolist() == piv[:k].tolist()


def test_lazy_scoring_equals_full_rescoring_with_straddle():
    # Mode counts 13, 12 and 11 with two rows per point: models reach full rank in the middle
    # of a point (the straddle step) at different steps.
    _, blocks = beam_blocks(n_elastic=5)
    blocks = [blocks[0][:, :, :13], blocks[1][:, :, :12], blocks[2][:, :, :11]]
    a, _ = dopt_order(blocks, 14, np.zeros(0, np.int64), lazy=True)
    b, _ = dopt_order(blocks, 14, np.zeros(0, np.int64), lazy=False)
    assert a.tolist() == b.tolist()


def _logpdet(rows):
    s = np.linalg.svd(rows, compute_uv=False)
    s = s[s > 1e-10 * s[0]]
    return 2 * np.sum(np.log(s))


@pytest.mark.parametrize("n_sel", [2, 3, 5])  # gram (rank 4, 6 < 7) then straddle, then full
def test_gain_formulas_match_brute_force_log_det(n_sel):
    rng = np.random.default_rng(3)
    blk = rng.standard_normal((20, 2, 7))
    m = _Model(blk)
    for i in range(n_sel):
        m.add(i)
    expect_phase = {2: "gram", 3: "straddle", 5: "full"}[n_sel]
    assert m.phase == expect_phase
    got = m.gains(None)
    rows = blk[:n_sel].reshape(-1, 7)
    for j in range(n_sel, 20):
        want = _logpdet(np.vstack([rows, blk[j]])) - _logpdet(rows)
        assert got[j] == pytest.approx(want, rel=1e-10, abs=1e-10)
    np.testing.assert_allclose(m.gains(np.arange(n_sel, 20)), got[n_sel:], rtol=1e-12)


def test_efi_comparable_to_dopt(beam):
    pids, _, blocks = beam
    d = select_points(blocks, pids, refine=False)
    e = select_points(blocks, pids, method="efi", refine=False)
    q = select_points(blocks, pids, method="qr", refine=False)
    print(
        f"\nworst cond dopt {d.chosen.worst_cond:.3f} efi {e.chosen.worst_cond:.3f} "
        f"qr {q.chosen.worst_cond:.3f}"
    )
    assert e.chosen.worst_cond < 1.5 * d.chosen.worst_cond
    assert np.sum(e.chosen.log_det) > np.sum(d.chosen.log_det) - 0.05 * abs(
        np.sum(d.chosen.log_det)
    )
    assert q.chosen.worst_cond < 2.0 * d.chosen.worst_cond


def test_efi_one_step_removes_lowest_leverage_row():
    rng = np.random.default_rng(5)
    phi = rng.standard_normal((12, 1, 4))
    r = select_points([phi], np.arange(12), method="efi", count=11, refine=False)
    u, _, _ = np.linalg.svd(phi[:, 0, :], full_matrices=False)
    lev = np.sum(u**2, axis=1)
    assert int(np.argmin(lev)) not in r.index.tolist()


def test_max_cond_stopping_rule(beam):
    pids, _, blocks = beam
    free = select_points(blocks, pids, count=30, refine=False)
    target = 0.5 * (free.chosen.worst_cond + fit_quality(blocks, free.index[:10]).worst_cond)
    r = select_points(blocks, pids, max_cond=target, refine=False)
    assert r.stop == "max_cond"
    assert r.chosen.worst_cond <= target
    k = max(b.shape[2] for b in blocks)
    shorter = r.index[:-1]
    assert shorter.size * 2 < k or fit_quality(blocks, shorter).worst_cond > target
    for method in ("efi", "qr"):
        rm = select_points(blocks, pids, max_cond=target, method=method, refine=False)
        assert rm.stop == "max_cond" and rm.chosen.worst_cond <= target


def test_max_cond_unreachable_raises(beam):
    pids, _, blocks = beam
    with pytest.raises(SelectionError, match="max_cond: no selection of up to 20 points"):
        select_points(blocks, pids, max_cond=1.0001, max_count=20)


@pytest.mark.parametrize("method", ["dopt", "efi", "qr"])
def test_forced_points_first_and_kept(beam, method):
    pids, _, blocks = beam
    forced = [pids[77], pids[3], pids[150]]
    r = select_points(blocks, pids, method=method, forced=forced, count=12)
    assert r.point_ids[:3].tolist() == forced
    assert r.point_ids.size == 12 and np.unique(r.point_ids).size == 12
    assert r.forced.tolist() == forced


def test_candidates_restricted_by_caller_are_never_chosen(beam):
    pids, _, blocks = beam
    keep = np.ones(pids.size, bool)
    keep[[0, 199, 37, 38, 79]] = False  # points the greedy likes (antinodes and ends)
    r = select_points([b[keep] for b in blocks], pids[keep])
    assert not set(r.point_ids.tolist()) & set(pids[~keep].tolist())


def test_rows_at_least_modes_enforced(beam):
    pids, _, blocks = beam
    k = blocks[0].shape[2]  # 16 modes, 2 rows per point: at least 8 points
    with pytest.raises(SelectionError, match=r"count: 7 points x 2 components = 14 rows"):
        select_points(blocks, pids, count=7)
    assert select_points(blocks, pids, count=8, refine=False).chosen.n_rows == k
    with pytest.raises(SelectionError, match="fewer than the 16 modes"):
        select_points([b[:7] for b in blocks], pids[:7])
    with pytest.raises(SelectionError, match="forced: 9 forced points exceed the count of 8"):
        select_points(blocks, pids, count=8, forced=pids[:9].tolist())


def test_argument_errors(beam):
    pids, _, blocks = beam
    with pytest.raises(SelectionError, match="forced: point"):
        select_points(blocks, pids, forced=[5])
    with pytest.raises(SelectionError, match="give one of them"):
        select_points(blocks, pids, count=9, max_cond=10.0)
    with pytest.raises(SelectionError, match=r"blocks\[1\]: expected 200 points"):
        select_points([blocks[0], blocks[1][:10]], pids)
    with pytest.raises(SelectionError, match="method"):
        select_points(blocks, pids, method="random")


def test_evenly_spaced_along_coordinate():
    coord = np.array([0.0, 0.1, 0.2, 5.0, 9.8, 9.9, 10.0, 4.0])
    idx = evenly_spaced(coord.size, 3, coord)
    assert sorted(coord[idx].tolist()) == [0.0, 5.0, 10.0]
    assert evenly_spaced(10, 4).tolist() == [0, 3, 6, 9]


def test_summary_is_json(beam):
    pids, xyz, blocks = beam
    r = select_points(blocks, pids, xyz=xyz, model_names=["liftoff", "maxq", "burnout"])
    d = json.loads(json.dumps(r.summary()))
    assert set(d["chosen"]["cond"]) == {"liftoff", "maxq", "burnout"}
    assert d["point_ids"] == r.point_ids.tolist()


def _modeset(pids, comps, k, rng):
    dofs = np.array([(p, c) for p in pids for c in comps], dtype=np.int64)
    return ModeSet(
        point_ids=np.array(pids),
        point_types=np.array(["G"] * len(pids)),
        dofs=dofs,
        shapes=rng.standard_normal((dofs.shape[0], k)),
        mode_ids=np.arange(1, k + 1),
        eigenvalues=np.arange(k, dtype=float),
    )


def test_candidate_blocks_from_modesets():
    rng = np.random.default_rng(11)
    a = _modeset([1, 2, 3, 4], [1, 2, 3, 4, 5, 6], 5, rng)
    b = _modeset([1, 2, 3], [1, 2, 3, 4, 5, 6], 4, rng)
    blk = candidate_blocks([a, b], [3, 1])
    assert blk[0].shape == (2, 2, 5) and blk[1].shape == (2, 2, 4)
    rows = a.dof_index(np.array([[3, 2], [3, 3], [1, 2], [1, 3]]))
    np.testing.assert_array_equal(blk[0].reshape(4, 5), a.shapes[rows])
    # Rotational rows are taken as the mode set holds them: scaled by the length scale first.
    rot = candidate_blocks([a.scale_rotations(12.5)], [2], components=(2, 6))[0]
    np.testing.assert_allclose(rot[0, 1], 12.5 * a.shapes[a.dof_index(np.array([[2, 6]]))[0]])
    np.testing.assert_array_equal(rot[0, 0], a.shapes[a.dof_index(np.array([[2, 2]]))[0]])
    with pytest.raises(SelectionError, match=r"4\.2"):
        candidate_blocks([a, b], [1, 4])
    with pytest.raises(SelectionError, match="components"):
        candidate_blocks([a], [1], components=(2, 2))


def test_plot_writes_png(tmp_path, beam):
    pids, xyz, blocks = beam
    xyz = xyz + np.column_stack([np.zeros(200), np.sin(np.arange(200)), np.zeros(200)])
    r = select_points(blocks, pids, xyz=xyz)
    out = plot_selection(r, pids, xyz, tmp_path / "sel.png")
    data = out.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 5000


def _reference_dopt(blocks, count):
    """Straightforward greedy: score every candidate by the summed log pseudo-determinant of
    its model's selected rows with the candidate added (SVD from scratch each time)."""
    chosen: list[int] = []
    n = blocks[0].shape[0]
    for _ in range(count):
        best, arg = -np.inf, -1
        for i in range(n):
            if i in chosen:
                continue
            score = sum(_logpdet(b[chosen + [i]].reshape(-1, b.shape[2])) for b in blocks)
            if score > best:
                best, arg = score, i
        chosen.append(arg)
    return chosen


def test_fast_dopt_equals_straightforward_reference():
    # Generic random shapes: every pick adds full rank, so the greedy gain is the increase of
    # log pdet; mode counts 7, 8, 9 with two rows per point cross gram, straddle and full.
    rng = np.random.default_rng(17)
    blocks = [rng.standard_normal((40, 2, k)) for k in (7, 8, 9)]
    want = _reference_dopt(blocks, 9)
    got, stop = dopt_order(blocks, 9, np.zeros(0, np.int64), lazy=True)
    assert stop == "count"
    assert got.tolist() == want


def test_fast_dopt_equals_full_rescoring_on_many_candidates():
    # Enough candidates and steps for lazy batches, streaming passes over stale candidates
    # (more than _MAX_PENDING steps of pending downdates) and forced points.
    rng = np.random.default_rng(23)
    blocks = [rng.standard_normal((3000, 2, k)) / 50 for k in (20, 24)]
    forced = np.array([5, 2999])
    a, _ = dopt_order(blocks, 30, forced, lazy=True)
    b, _ = dopt_order(blocks, 30, forced, lazy=False)
    assert a.tolist() == b.tolist()
    assert a[:2].tolist() == [5, 2999]


def test_downdated_states_match_direct_computation():
    # Downdated c x c states give the same gains as the rows, in the gram and full phases.
    rng = np.random.default_rng(29)
    blk = rng.standard_normal((50, 2, 9))
    m = _Model(blk)
    m.rebuild()
    assert m.add(0, 1) and m.add(1, 2)  # gram -> gram: downdates kept
    got = m.scores(np.arange(50), np.zeros(50, np.int64))
    np.testing.assert_allclose(got[2:], m.gains(np.arange(2, 50)), rtol=1e-11)
    for i in range(2, 5):
        m.add(i, i + 1)  # through the straddle step to full rank
    assert m.phase == "full"
    m.rebuild()
    assert m.add(5, 6) and m.add(6, 7)  # full -> full: Sherman-Morrison-Woodbury downdates
    got = m.scores(np.arange(50), np.full(50, 5, np.int64))
    np.testing.assert_allclose(got[7:], m.gains(np.arange(7, 50)), rtol=1e-11)


def test_tall_singular_values_gram_and_tsqr_paths():
    rng = np.random.default_rng(31)
    x = rng.standard_normal((3000, 12))
    np.testing.assert_allclose(svals_tall(x), scipy.linalg.svdvals(x), rtol=1e-10)
    bad = x @ np.diag(np.logspace(0, -7, 12))  # cond 1e7: the QR path
    np.testing.assert_allclose(svals_tall(bad), scipy.linalg.svdvals(bad), rtol=1e-9)


def test_full_rank_factor_update_whitens_the_information():
    """Past full rank the selected rows' factor is updated by QR, not an SVD: ``a a^T`` stays
    the inverse of the information ``S^T S`` of every row selected, and the rank stays full."""
    rng = np.random.default_rng(31)
    m = _Model(rng.standard_normal((30, 2, 6)))
    for step, i in enumerate(range(12)):
        m.add(i, step + 1)
        if m.phase == "full":
            info = m.rows.T @ m.rows
            np.testing.assert_allclose(m.a @ m.a.T @ info, np.eye(6), atol=1e-10)
    assert m.phase == "full" and m.rank == 6 and m.factor is not None
    assert m.rows.shape[0] == 24 and m.factor.shape == (6, 6)
