"""Mode selection: the ``observed`` rule, tracking by MAC along a segment (the count window's
false alarm gone), rigid-body modes kept with omega exactly 0, and the length scale of
rotational rows applied the same way everywhere."""

from __future__ import annotations

import numpy as np
import pytest
import yaml

from lsqi_prep.build import build_table
from lsqi_prep.check import run_checks
from lsqi_prep.errors import LsqiError
from lsqi_prep.gridpoints.plan import pick_for_manifest
from lsqi_prep.gsvd import gsvd_factors
from lsqi_prep.ids import IdSet
from lsqi_prep.load import load_models
from lsqi_prep.lsqi import lsqi_solve
from lsqi_prep.manifest import ModeSelection, load_manifest
from lsqi_prep.modeset import ModeSet
from lsqi_prep.prepare import FitRegion, observed_share, select_modes
from lsqi_prep.readers.csv import write
from lsqi_prep.runtime import load
from lsqi_prep.segments import plan_segments
from lsqi_prep.tracking import follow_modes

from .test_check_beam import beam_modeset
from .variants import BOOSTERS, SAMPLES, booster_data, variant


def _tiny(shapes, eigenvalues, dofs) -> ModeSet:
    dofs = np.asarray(dofs)
    pids = np.array(list(dict.fromkeys(dofs[:, 0].tolist())))
    return ModeSet(
        point_ids=pids,
        point_types=["G"] * pids.size,
        dofs=dofs,
        shapes=np.asarray(shapes, dtype=float),
        mode_ids=np.arange(1, len(eigenvalues) + 1),
        eigenvalues=eigenvalues,
        generalized_mass=np.ones(len(eigenvalues)),
        normalization="mass",
    )


# ---------------------------------------------------------------------------- observed
def test_observed_share_of_lateral_axial_and_torsion_modes():
    dofs = [(p, c) for p in (1, 2) for c in range(1, 7)]
    lateral = np.zeros(12)
    lateral[[1, 7]] = [0.3, 0.5]  # t2 at both points
    axial = np.zeros(12)
    axial[[0, 6]] = 0.4
    axial[[1, 7]] = 1e-9  # print noise in t2: below 1e-6 of the peak, counted as 0
    torsion = np.zeros(12)
    torsion[[3, 9]] = 1.0  # r1 only: no translation at all
    mixed = np.zeros(12)
    mixed[[0, 1]] = [0.3, 0.4]
    ms = _tiny(np.column_stack([lateral, axial, torsion, mixed]), [1.0, 4.0, 9.0, 16.0], dofs)
    share = observed_share(ms, FitRegion((2, 3)))
    np.testing.assert_allclose(share, [1.0, 0.0, 0.0, 0.8])
    # Rotations in the fit components count at the length scale.
    share = observed_share(ms, FitRegion((2, 3, 4)), length_scale=2.0)
    assert share[2] == 1.0 and share[0] == 1.0
    # Only the pool's points count.
    assert observed_share(ms, FitRegion((2,), IdSet((2,))))[3] == 0.0


def test_observed_rule_counts_only_modes_it_observes_and_reports_the_others():
    dofs = [(1, 1), (1, 2), (2, 1), (2, 2)]
    # Rows: the DOFs; columns: a rigid mode along x, lateral, axial, lateral, axial.
    shapes = np.array(
        [
            [1, 0, 0, 0, 0],
            [0, 1, 0, 1, 0],
            [0, 0, 1, 0, 1],
            [0, 1, 0, -1, 0],
        ],
        dtype=float,
    )
    ms = _tiny(shapes, [1e-9, 4.0, 9.0, 16.0, 25.0], dofs)
    share = observed_share(ms, FitRegion((2,)))
    sel = ModeSelection(count=2, observed=0.1, keep_rigid=True, rigid_threshold=1e-3)
    out, info = select_modes(ms, sel, share=share)
    assert out.mode_ids.tolist() == [2, 4]  # the rigid x mode and the axial mode left out
    assert [x["mode"] for x in info["modes_left_out"]] == [1, 3]
    assert info["observed_threshold"] == 0.1
    without, _ = select_modes(ms, ModeSelection(count=2), share=share)
    assert without.mode_ids.tolist() == [2, 3]


def test_unobserved_modes_refused_without_the_rule_and_left_out_with_it(tmp_path):
    """The upper stage after core separation: its first axial mode sits among its lateral
    modes.  With a plain count the build refuses (rank deficient); with 'observed' it leaves
    the mode out and says so."""
    data = booster_data()
    segs = data["segments"]
    segs[2]["modes"] = {"count": 8}
    path = variant(tmp_path, BOOSTERS / "manifest.yaml", segments=segs)
    with pytest.raises(LsqiError, match=r"rank deficient|rank"):
        build_table(load_manifest(path), tmp_path / "x.h5")
    man = load_manifest(BOOSTERS / "manifest.yaml")
    summary = build_table(man, tmp_path / "ok.h5")
    left = {m["name"]: [x["mode"] for x in m["left_out"]] for m in summary.models}
    assert 13 in left["t202"] and 13 in left["t260"] and left["t000"] == []
    tab = load(tmp_path / "ok.h5")
    info = tab.model("t202").provenance["build_info"]
    assert 13 in [x["mode"] for x in info["modes_left_out"]] and info["observed_threshold"] == 0.1
    report = run_checks(manifest=BOOSTERS / "manifest.yaml")
    gp6 = [f for f in report.findings if f.code == "GP006-unobserved"]
    assert {f.model for f in gp6} == {"t202", "t260"} and all(13 in f.modes for f in gp6)


# ---------------------------------------------------------------------------- tracking
def _crossing_pair(tmp_path, track: bool):
    """Two models of one beam whose 5th and 6th elastic modes cross: a count window of 5
    elastic modes holds different physical modes in each."""
    a = beam_modeset(ei_y=2.6e6, n_modes=12)
    factor = np.ones(12)
    factor[8] = 1.4  # the 5th elastic mode climbs above the 6th
    b = beam_modeset(ei_y=2.6e6, n_modes=12, stiffness_factor=factor)
    order = np.argsort(b.eigenvalues, kind="stable")
    b = b.select_modes(order).replace(mode_ids=np.arange(1, 13))
    write(a, tmp_path / "a.csv")
    write(b, tmp_path / "b.csv")
    modes = {"count": 5, **({"track": True} if track else {})}
    man = {
        "format": "lsqi-prep-manifest/1",
        "models": [
            {"name": "t0", "time": 0.0, "source": "a.csv"},
            {"name": "t1", "time": 1.0, "source": "b.csv"},
        ],
        "modes": modes,
        "gridpoints": {"ranges": [[1, 13]]},
        "components": [2, 3],
    }
    path = tmp_path / f"crossing-{track}.yaml"
    path.write_text(yaml.safe_dump(man))
    return path


def test_a_count_window_false_alarm_is_gone_with_tracking(tmp_path):
    count = run_checks(manifest=_crossing_pair(tmp_path, track=False))
    residual = [f for f in count.findings if f.code == "MX008-residual"]
    assert residual and residual[0].value > 0.9  # the mode that left the window
    tracked = run_checks(manifest=_crossing_pair(tmp_path, track=True))
    assert not [f for f in tracked.findings if f.code in ("MX008-residual", "MX002-lost")]
    man = load_manifest(_crossing_pair(tmp_path, track=True))
    a, b = load_models(man)
    # The second model keeps the modes that continue the first's: its 7th, not its 6th.
    assert a.modes.mode_ids.tolist() == [5, 6, 7, 8, 9]
    assert b.modes.mode_ids.tolist() == [5, 6, 7, 8, 10]
    assert [t["follows"] for t in b.info["tracked"]] == [5, 6, 7, 8, 9]
    assert min(t["mac"] for t in b.info["tracked"]) > 0.999


def test_follow_modes_needs_enough_candidates():
    ms = beam_modeset(n_modes=8)
    with pytest.raises(ValueError, match="at least 8 modes"):
        follow_modes(ms, ms.select_modes([0, 1]), ms.dofs)
    index, mac = follow_modes(ms.select_modes([5, 6]), ms, ms.dofs)
    assert index.tolist() == [5, 6] and np.allclose(mac, 1.0)


# ---------------------------------------------------------------------------- rigid modes
RIGID_IDS = [2, 3, 5, 6]  # lateral translations and pitch / yaw of the sample's rigid basis


@pytest.fixture(scope="module")
def rigid_table(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("rigid")
    modes = {"ids": RIGID_IDS + list(range(7, 17)), "rigid_threshold": 1.0e-3}
    path = variant(tmp, SAMPLES / "manifest.yaml", modes=modes)
    out = tmp / "rigid.h5"
    build_table(load_manifest(path), out)
    return load(out)


def test_rigid_modes_kept_have_omega_exactly_zero(rigid_table):
    for name in rigid_table.models:
        m = rigid_table.model(name)
        rigid = np.isin(m.mode_ids, RIGID_IDS)
        assert m.rigid.astype(bool).tolist() == rigid.tolist()
        assert np.all(m.omega[rigid] == 0.0) and np.all(m.omega[~rigid] > 0)
        assert np.all(m.displacement["s"][: rigid.sum()] == 0.0)  # unconstrained columns
        assert np.all(m.displacement["w"] == m.omega)
        # The printed eigenvalues are round-off, not zero: the rule, not the file, decides.
        assert np.any(m.eigenvalues[rigid] != 0.0)


def test_a_rigid_state_survives_lsqi(rigid_table):
    """A pure rigid lateral displacement carried t045 -> t060: LSQI keeps it (rigid columns
    are unconstrained), as the unconstrained fit does."""
    src, dst = rigid_table.model("t045"), rigid_table.model("t060")
    eta = np.zeros(src.n_modes)
    eta[list(src.mode_ids).index(2)] = 1e-2
    res = rigid_table.transition("t045", "t060").apply(eta, np.zeros(src.n_modes))
    ref = rigid_table.transition("t045", "t060", method="pinv").apply(eta, np.zeros(src.n_modes))
    d = res.diagnostics
    assert d.potential_before == 0.0 and d.displacement_case == "rigid-only"
    assert d.displacement_residual < 1e-6
    # The same rigid coordinates; pinv adds print noise to the elastic ones, LSQI (no strain
    # energy to keep) none.
    np.testing.assert_allclose(res.eta, ref.eta, atol=1e-6 * np.abs(ref.eta).max())
    assert np.abs(res.eta[np.isin(dst.mode_ids, RIGID_IDS)]).max() > 0.5e-2
    # With omega taken from the printed round-off eigenvalues the same fit zeroes it.
    printed = np.sqrt(np.clip(dst.eigenvalues, 0.0, None))
    f = gsvd_factors(dst.shapes, printed)
    b = rigid_table.transition("t045", "t060").S @ eta
    x = lsqi_solve(f, b, 0.0).x
    assert np.linalg.norm(dst.shapes @ x - b) / np.linalg.norm(b) > 0.99


# ---------------------------------------------------------------------------- length scale
def _rotations(tmp_path, scale, gridpoints=None):
    name = f"rot-{scale:g}.yaml"
    grids = gridpoints or {"ranges": [[101, 155]]}
    path = variant(
        tmp_path,
        SAMPLES / "manifest.yaml",
        name,
        components=[2, 3, 5, 6],
        length_scale=scale,
        gridpoints=grids,
    )
    out = tmp_path / f"rot-{scale:g}.h5"
    build_table(load_manifest(path), out)
    return path, load(out)


def test_length_scale_changes_the_table_as_it_should(tmp_path):
    _, small = _rotations(tmp_path, 2.5)
    _, big = _rotations(tmp_path, 1000.0)
    assert (small.length_scale, big.length_scale) == (2.5, 1000.0)
    for name in small.models:
        a, b = small.model(name), big.model(name)
        np.testing.assert_array_equal(a.dofs, b.dofs)
        rot = a.dofs[:, 1] >= 4
        # Translations as they are, rotations times the scale, in the stored shapes...
        np.testing.assert_array_equal(a.shapes[~rot], b.shapes[~rot])
        np.testing.assert_allclose(b.shapes[rot], 400.0 * a.shapes[rot], rtol=1e-15)
        # ... and so in the fit: other factors, other conditioning.
        assert a.checks["displacement"]["cond_A"] != b.checks["displacement"]["cond_A"]
        np.testing.assert_allclose(
            a.shapes,
            a.displacement["U"] * a.displacement["c"] @ np.linalg.inv(a.displacement["X"]),
            atol=1e-10 * np.abs(a.shapes).max(),
        )
    eta = np.linspace(1e-3, 2e-3, small.model("t060").n_modes)
    x_small = small.transition("t060", "t075").apply(eta, eta).eta
    x_big = big.transition("t060", "t075").apply(eta, eta).eta
    assert not np.allclose(x_small, x_big)


def test_pick_build_and_check_see_the_same_scaled_conditioning(tmp_path):
    auto = {"method": "auto", "ranges": [[101, 155]]}
    path, tab = _rotations(tmp_path, 2.5, auto)
    man = load_manifest(path)
    loaded = load_models(man)
    p = pick_for_manifest(man, loaded, plan_segments(man, [lm.modes.point_ids for lm in loaded]))
    for g in p.groups:
        for name, cond in zip(g.model_names, g.result.chosen.cond, strict=True):
            assert tab.model(name).checks["displacement"]["cond_A"] == pytest.approx(cond, rel=1e-9)
    cfg = tmp_path / "cfg.yaml"
    cfg.write_text("version: 1\ngridpoints: {cond_warn: 1.0, cond_fail: 1.0e12}\n")
    report = run_checks(manifest=path, config=cfg)
    seen = {f.model: f.value for f in report.findings if f.code == "GP004-cond"}
    for name in tab.models:
        assert seen[name] == pytest.approx(
            tab.model(name).checks["displacement"]["cond_A"], rel=1e-9
        )
