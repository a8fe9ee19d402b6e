"""The strap-on booster sample vehicle (``sample_fems/boosters/``): physics, frames, files."""

from __future__ import annotations

import functools

import numpy as np
import pytest
import scipy.linalg
import yaml

from lsqi_prep import runtime
from lsqi_prep.build import build_table
from lsqi_prep.geometry import to_basic
from lsqi_prep.manifest import load_manifest
from lsqi_prep.readers import read
from lsqi_prep.readers.bdf import read_geometry
from lsqi_prep.samples import fem, strapon
from lsqi_prep.samples import strapon_files as files

from .variants import BOOSTERS

TIMES = files.TIMES


@functools.cache
def model(t: float):
    return files.sample_model(t)


# ---------------------------------------------------------------------------- physics
@pytest.mark.parametrize("t", TIMES)
def test_free_free_with_six_rigid_modes_and_no_mechanism(t):
    asm = model(t).assembly
    K, M = asm.K, asm.M
    assert np.array_equal(K, K.T) and np.array_equal(M, M.T)
    lam = scipy.linalg.eigh(K, M, eigvals_only=True)
    near_zero = np.abs(lam) < 1e-10 * lam[-1]
    assert near_zero.sum() == fem.N_RIGID, lam[:10]
    R = fem.rigid_body_vectors(asm)
    assert np.linalg.norm(K @ R) <= 1e-12 * np.linalg.norm(K) * np.linalg.norm(R)
    f = model(t).modeset.frequencies_hz
    assert np.all(f[:6] < 1e-3 * f[6])


@pytest.mark.parametrize("t", TIMES)
def test_mass_matches_the_parts_list(t):
    sm = model(t)
    R = fem.rigid_body_vectors(sm.assembly)
    for axis in range(3):
        m = R[:, axis] @ sm.assembly.M @ R[:, axis]
        assert m == pytest.approx(strapon.total_mass(t), rel=1e-12)


def test_separations_drop_the_boosters_then_the_core():
    before, after = model(100.0).stick, model(102.0).stick
    b_ids = {int(g) for g in before.node_ids if g // 1000 in (2, 3)}
    assert b_ids and not b_ids & set(after.node_ids.tolist())
    assert set(after.node_ids.tolist()) < set(before.node_ids.tolist())
    assert not after.links and len(before.links) == 2 * len(strapon.ATTACHMENTS)
    core, upper = model(200.0).stick, model(202.0).stick
    x = dict(zip(core.node_ids.tolist(), core.node_xyz[:, 0], strict=True))
    assert all(x[int(g)] >= strapon.CORE_SEPARATION_X - 1e-9 for g in upper.node_ids)
    assert strapon.total_mass(100.0) > strapon.total_mass(102.0) > strapon.total_mass(202.0)


def test_boosters_take_part_in_the_bending_modes():
    """At liftoff the first bending pair carries a fifth of its kinetic energy in the boosters,
    and some modes are the boosters' own (their lateral modes on the struts)."""
    sm = model(0.0)
    asm = sm.assembly
    boosters = [g for g in sm.stick.node_ids if g // 1000 in (2, 3)] + list(strapon.NOZZLE_IDS)
    on = np.isin(asm.dofs[:, 0], boosters)
    mphi = asm.M @ sm.shapes
    share = np.einsum("ij,ij->j", sm.shapes[on], mphi[on])[fem.N_RIGID :]
    f = sm.modeset.frequencies_hz[fem.N_RIGID :]
    bending = np.flatnonzero(f > 1.5)[:2]  # above the slosh modes
    assert np.all(share[bending] > 0.15), share
    assert np.sum(share > 0.9) >= 2


# ---------------------------------------------------------------------------- frames and files
def test_booster_grids_are_in_rotated_cord2r_frames():
    g = read_geometry(BOOSTERS / "t000.bdf")
    st = model(0.0).stick
    for b, cid in enumerate(strapon.BOOSTER_FRAMES):
        frame = g.frames[cid]
        assert frame.kind == "R"
        np.testing.assert_allclose(frame.rotation, strapon.booster_frame(b).rotation, atol=1e-15)
        assert not np.allclose(frame.rotation, np.eye(3))
    ids = np.array(sorted(st.grid_frames))
    rows, found = g.lookup(ids)
    assert found.all()
    assert g.cd[rows].tolist() == [st.grid_frames[int(i)] for i in ids]
    pts = st.points_xyz()
    np.testing.assert_allclose(g.positions(ids), [pts[int(i)] for i in ids], atol=1e-12)


@pytest.mark.parametrize(("name", "t"), [("t000", 0.0), ("t150", 150.0)])
def test_files_rotated_to_basic_give_the_model(name, t):
    ref = model(t).modeset
    geo = read_geometry(BOOSTERS / f"{name}.bdf")
    csv = read(BOOSTERS / f"{name}.csv")
    np.testing.assert_array_equal(to_basic(csv, geo).shapes, ref.shapes)
    f06 = read(BOOSTERS / f"{name}.f06").mass_normalized()
    basic = to_basic(f06, geo)
    sign = np.sign(np.sum(basic.shapes * ref.shapes, axis=0))
    scale = np.abs(ref.shapes).max(axis=0)
    assert np.all(np.abs(basic.shapes * sign - ref.shapes) <= 2e-6 * scale)
    if t <= strapon.BOOSTER_BURNOUT:
        # As printed, the boosters' components are in their frames, not basic.
        assert not np.allclose(csv.shapes, ref.shapes)


def test_manifest_uses_automatic_gridpoints_and_segments():
    data = yaml.safe_load((BOOSTERS / "manifest.yaml").read_text())
    assert data["gridpoints"]["method"] == "auto" and data["components"] == [2, 3]
    assert [s["from"] for s in data["segments"]] == ["t000", "t102", "t202"]
    assert [s.get("event") for s in data["segments"]] == [
        None,
        "booster separation",
        "core separation",
    ]
    rho = {(o["from"], o["to"]): o["energy_retention"] for o in data["transitions"]["overrides"]}
    assert rho == {
        ("t100", "t102"): round(strapon.total_mass(100.0 + 1e-6) / strapon.total_mass(100.0), 3),
        ("t200", "t202"): round(strapon.total_mass(200.0 + 1e-6) / strapon.total_mass(200.0), 3),
    }
    names = [m["name"] for m in data["models"]]
    assert names == [files.model_name(t) for t in TIMES]


@pytest.fixture(scope="module")
def routes(tmp_path_factory):
    out = tmp_path_factory.mktemp("boosters")
    tables = {}
    for route, name in (("f06", "manifest.yaml"), ("csv", "manifest-csv.yaml")):
        build_table(load_manifest(BOOSTERS / name), out / f"{route}.h5")
        tables[route] = runtime.load(out / f"{route}.h5")
    return tables


def test_f06_and_csv_routes_build_the_same_table(routes):
    a, b = routes["f06"], routes["csv"]
    assert a.models == b.models and a.transitions == b.transitions
    for name in a.models:
        ma, mb = a.model(name), b.model(name)
        assert ma.point_ids.tolist() == mb.point_ids.tolist(), name
        assert ma.mode_ids.tolist() == mb.mode_ids.tolist(), name
        np.testing.assert_allclose(ma.omega, mb.omega, rtol=1e-6, atol=0)
        # NORM=MAX makes each printed vector's peak +1: a mode may come out with the other
        # sign (a rigid pitch mode whose peak is negative); otherwise print precision.
        sign = np.sign(np.sum(ma.shapes * mb.shapes, axis=0))
        scale = np.abs(mb.shapes).max(axis=0)
        assert np.all(np.abs(ma.shapes * sign - mb.shapes) <= 2e-6 * scale), name
        ca, cb = (m.checks["displacement"]["cond_A"] for m in (ma, mb))
        assert ca == pytest.approx(cb, rel=1e-4)
