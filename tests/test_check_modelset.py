"""Model-set checks: mode tracking (MAC, subspaces), swaps, energy forecasts."""

import numpy as np
import pytest

from lsqi_prep.check import load_config, run_checks
from lsqi_prep.check.findings import Collector
from lsqi_prep.check.modelset import (
    ModelInput,
    check_modelset,
    energy_forecast,
    mac_matrix,
    track_modes,
)
from lsqi_prep.check.modes import rigid_body_mask
from lsqi_prep.readers.csv import write
from tests.test_check_beam import beam_modeset

CFG = load_config()


def _model(name, ms, fit_dofs=None):
    return ModelInput(name, ms, rigid_body_mask(ms, 1e-3), fit_dofs)


def _run(*models, cfg=CFG):
    out = Collector()
    check_modelset(list(models), out, cfg)
    return out


def _codes(out, severities=("error", "warning")):
    return {f.code for f in out.findings if f.severity in severities}


def test_mac_matrix_of_a_set_with_itself_is_identity():
    ms = beam_modeset(ei_y=2.2e6)
    # The two planes' modes are orthogonal on any DOFs; within a plane the unweighted MAC is
    # not exactly 0 (the mass matrix is not identity), but the diagonal is 1.
    mac = mac_matrix(ms.shapes, ms.shapes)
    np.testing.assert_allclose(np.diag(mac), 1.0, rtol=1e-12)
    assert np.all((mac >= 0) & (mac <= 1 + 1e-12))


def test_clean_transition_is_silent():
    a = beam_modeset(ei_y=2.2e6, fuel=30.0)
    b = beam_modeset(ei_y=2.2e6, fuel=20.0)
    out = _run(_model("t0", a), _model("t1", b))
    assert _codes(out) == set()
    (e,) = [f for f in out.findings if f.code == "MX006-energy"]
    assert e.model == "t0 -> t1" and 0.5 < e.value < 2.0
    assert not [f for f in out.findings if f.code in ("MX002-lost", "MX003-new")]


def test_swapped_modes_between_two_models():
    # The y-plane is softer in t0, the z-plane in t1: each elastic pair changes order.
    a = beam_modeset(ei_y=2.2e6, ei_z=2.0e6)
    b = beam_modeset(ei_y=2.0e6, ei_z=2.2e6)
    tr = track_modes(a, b, rigid_body_mask(a, 1e-3), rigid_body_mask(b, 1e-3), CFG)
    assert not tr.lost and not tr.new
    assert {(i, j) for i, j, _ in tr.pairs if i >= 4} == {
        (4, 5),
        (5, 4),
        (6, 7),
        (7, 6),
        (8, 9),
        (9, 8),
    }
    out = _run(_model("t0", a), _model("t1", b))
    (f,) = [f for f in out.findings if f.code == "MX004-swapped"]
    assert f.severity == "warning" and f.value == 3
    assert set(f.modes) == {5, 6, 7, 8, 9, 10}


def test_repeated_pairs_match_as_subspaces_without_swaps():
    # Exactly repeated pairs: eigh returns an arbitrary basis of each pair's plane.
    a = beam_modeset()
    b = beam_modeset(fuel=20.0)
    rot = np.eye(10)
    for j in (4, 6, 8):  # rotate the pairs of b by 40 degrees within their span
        c, s = np.cos(0.7), np.sin(0.7)
        rot[j : j + 2, j : j + 2] = [[c, -s], [s, c]]
    b = b.replace(shapes=b.shapes @ rot)
    out = _run(_model("t0", a), _model("t1", b))
    assert _codes(out) == set()
    sub = [f for f in out.findings if f.code == "MX005-subspace"]
    # The rigid-body modes are one group too (their basis moves with the centre of mass).
    assert (
        {(5, 6), (7, 8), (9, 10)}
        <= {f.modes for f in sub}
        <= {(1, 2, 3, 4), (5, 6), (7, 8), (9, 10)}
    )
    assert all(f.value < 5.0 for f in sub)


def test_lost_and_new_modes():
    a = beam_modeset(ei_y=2.2e6)
    b = beam_modeset(ei_y=2.2e6, n_modes=12)
    keep = [0, 1, 2, 3, 4, 5, 6, 7, 10, 11]  # b lacks a's modes 9, 10 and has two others
    b = b.select_modes(keep)
    out = _run(_model("t0", a), _model("t1", b))
    lost = sorted(f.modes[0] for f in out.findings if f.code == "MX002-lost")
    new = sorted(f.modes[0] for f in out.findings if f.code == "MX003-new")
    assert lost == [9, 10] and new == [11, 12]


def test_twang_forecast_for_a_stiffened_target():
    a = beam_modeset(ei_y=2.2e6)
    factor = np.ones(10)
    factor[4] = 1e4  # one target mode a hundred times stiffer in frequency
    b = beam_modeset(ei_y=2.2e6, stiffness_factor=factor)
    out = _run(_model("t0", a), _model("t1", b))
    (f,) = [f for f in out.findings if f.code == "MX007-twang"]
    assert f.value == pytest.approx(1e4, rel=1e-6) and "source mode 5 displaced" in f.message
    fc = energy_forecast(_model("t0", a), _model("t1", b), CFG)
    assert fc.pinv_v == pytest.approx(1e4, rel=1e-6)
    assert fc.lsqi_v[1] <= 1.0 + 1e-9  # LSQI keeps at most the energy it had
    assert fc.pinv_t == pytest.approx(1.0, rel=1e-9)  # velocities are fitted exactly


def test_residual_when_the_target_cannot_represent_the_motion():
    a = beam_modeset(ei_y=2.2e6)
    b = beam_modeset(ei_y=2.2e6).select_modes(range(8))  # drops a's two highest modes
    fit = np.array([(p, c) for p in range(1, 14) for c in (2, 3)])
    out = _run(_model("t0", a), _model("t1", b, fit))
    (f,) = [f for f in out.findings if f.code == "MX008-residual"]
    assert f.value > 0.9  # a mode orthogonal to every target mode is not fitted at all


def test_too_few_common_dofs():
    a = beam_modeset()
    b = beam_modeset().restrict(np.array([(p, 2) for p in range(1, 6)]))
    out = _run(_model("t0", a), _model("t1", b))
    assert [f.code for f in out.findings] == ["MX001-common"]


def _manifest(tmp_path, sets, extra=""):
    lines = ["format: lsqi-prep-manifest/1", "models:"]
    for i, ms in enumerate(sets):
        write(ms, tmp_path / f"t{i}.csv")
        lines += [f"  - name: t{i}", f"    time: {10.0 * i}", f"    source: t{i}.csv"]
    lines += [
        "modes:",
        "  count: 6",
        "gridpoints:",
        "  ids: [1, 3, 5, 7, 9, 11, 13]",
        "components: [2, 3]",
        extra,
    ]
    path = tmp_path / "flight.yaml"
    path.write_text("\n".join(lines) + "\n")
    return path


def test_run_checks_with_a_manifest(tmp_path):
    sets = [beam_modeset(ei_y=2.2e6, fuel=f) for f in (40.0, 30.0, 20.0)]
    path = _manifest(tmp_path, sets)
    rep = run_checks([], manifest=path)
    assert {f.code for f in rep.findings if f.severity != "info"} == set()
    energy = [f for f in rep.findings if f.code == "MX006-energy"]
    assert [f.model for f in energy] == ["t0 -> t1", "t1 -> t2"]
    ran = {(f, c) for f, c in rep.ran}
    assert (str(tmp_path / "t0.csv"), "GP003-rank") in ran
    assert (str(path), "MX004-swapped") in ran


def test_run_checks_with_a_manifest_reports_swaps_and_bad_gridpoints(tmp_path):
    sets = [beam_modeset(ei_y=2.2e6), beam_modeset(ei_z=2.2e6)]
    path = _manifest(tmp_path, sets)
    rep = run_checks([], manifest=path)
    assert {f.code for f in rep.findings if f.severity != "info"} == {"MX004-swapped"}
    path.write_text(path.read_text().replace("components: [2, 3]", "components: [2]"))
    rep = run_checks([], manifest=path)
    rank = [f for f in rep.findings if f.code == "GP003-rank"]
    assert [f.model for f in rank] == ["t0", "t1"]
    assert rep.exit_code() == 1


def _bdf(path, grids, cd=None):
    cd = cd or {}
    lines = ["BEGIN BULK"]
    for p in grids:
        lines.append(f"GRID,{p},,{(p - 1) * 10.0 / 12},0.0,0.0" + (f",{cd[p]}" if p in cd else ""))
    lines.append("ENDDATA")
    path.write_text("\n".join(lines) + "\n")


def _with_geometry(path):
    text = path.read_text().replace(
        "    source: t0.csv", "    source: t0.csv\n    geometry: t0.bdf"
    )
    path.write_text(text)


def test_manifest_geometry_complete_is_silent(tmp_path):
    path = _manifest(tmp_path, [beam_modeset(ei_y=2.2e6, fuel=f) for f in (30.0, 20.0)])
    _bdf(tmp_path / "t0.bdf", range(1, 14))
    _with_geometry(path)
    rep = run_checks([], manifest=path)
    assert {f.code for f in rep.findings if f.severity != "info"} == set()
    assert (str(tmp_path / "t0.csv"), "MS013-frame") in rep.ran


def test_manifest_geometry_missing_grids_and_undefined_frames(tmp_path):
    path = _manifest(tmp_path, [beam_modeset(ei_y=2.2e6, fuel=f) for f in (30.0, 20.0)])
    _bdf(tmp_path / "t0.bdf", range(1, 13))  # grid 13 (selected) missing
    _with_geometry(path)
    rep = run_checks([], manifest=path)
    codes = {(f.code, f.severity, f.points) for f in rep.findings if f.severity != "info"}
    assert ("GP005-geometry", "warning", (13,)) in codes
    assert ("MS013-frame", "error", (13,)) in codes
    assert rep.exit_code() == 1
    _bdf(tmp_path / "t0.bdf", range(1, 14), cd={5: 7})  # frame 7 defined nowhere
    rep = run_checks([], manifest=path)
    (f,) = [f for f in rep.findings if f.code == "MS013-frame"]
    assert f.severity == "error" and "frame 7" in f.message and f.model == "t0"


@pytest.mark.parametrize("column", [4, 6, 9])
def test_a_nan_in_one_model_skips_its_transitions_with_a_finding(tmp_path, column):
    # Equal bending stiffness in both planes: the modes come in repeated pairs, which are
    # matched as subspaces (where a NaN used to end in an internal error).
    sets = [beam_modeset(fuel=f) for f in (40.0, 30.0, 20.0)]
    shapes = sets[1].shapes.copy()
    shapes[0, column] = np.nan  # an elastic mode, at a fit DOF (point 1)
    sets[1] = sets[1].replace(shapes=shapes)
    rep = run_checks([], manifest=_manifest(tmp_path, sets))
    assert rep.exit_code() == 1
    assert [f.code for f in rep.findings if f.severity == "error"] == ["MS002-nonfinite"]
    skipped = [f for f in rep.findings if f.code == "MX009-skipped"]
    assert [f.model for f in skipped] == ["t0 -> t1", "t1 -> t2"]
    assert all("t1 hold NaN or infinite values" in f.message for f in skipped)
