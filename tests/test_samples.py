"""The sample model generator: physics sanity, file layouts, determinism."""

from __future__ import annotations

import functools
import re
from pathlib import Path

import numpy as np
import pytest
import scipy.linalg
import yaml

from lsqi_prep.readers import read
from lsqi_prep.samples import fem, generate, nastran, vehicle
from tests.conftest import REAL_NASTRAN

ROOT = Path(__file__).resolve().parents[1]
SAMPLES = ROOT / "sample_fems"
REAL = REAL_NASTRAN
STACK_TIMES = [t for t in generate.TIMES if not vehicle.is_staged(t)]
UPPER_TIMES = [t for t in generate.TIMES if vehicle.is_staged(t)]


@functools.cache
def model(t: float) -> generate.SampleModel:
    return generate.sample_model(t)


@pytest.fixture(scope="module")
def fresh(tmp_path_factory):
    d = tmp_path_factory.mktemp("samples")
    return d, generate.generate(d)


# ---------------------------------------------------------------------------- physics
@pytest.mark.parametrize("t", [0.0, 120.0, 150.0])
def test_stiffness_symmetric_psd_with_six_rigid_modes(t):
    asm = model(t).assembly
    K, M = asm.K, asm.M
    assert np.array_equal(K, K.T) and np.array_equal(M, M.T)
    lam = scipy.linalg.eigh(K, M, eigvals_only=True)
    scale = lam[-1]
    assert np.all(lam > -1e-12 * scale)
    near_zero = np.abs(lam) < 1e-12 * scale
    assert near_zero.sum() == 6
    R = fem.rigid_body_vectors(asm)
    assert np.linalg.norm(K @ R) <= 1e-12 * np.linalg.norm(K) * np.linalg.norm(R)


def test_beam_element_matches_cantilever_tip_stiffness():
    # A cantilever of one element: tip deflection under a unit tip load is L^3 / (3 EI).
    L, EIy, EIz = 2.0, 3.0e9, 5.0e9
    K, _ = fem.beam_element(L, 1e10, EIy, EIz, 1e9, 100.0, 10.0)
    free = np.arange(6, 12)
    flex = np.linalg.inv(K[np.ix_(free, free)])
    assert flex[1, 1] == pytest.approx(L**3 / (3 * EIz), rel=1e-12)
    assert flex[2, 2] == pytest.approx(L**3 / (3 * EIy), rel=1e-12)
    # Tip rotation under a tip load in +z is negative about y (dw/dx = -ry).
    assert flex[4, 2] == pytest.approx(-(L**2) / (2 * EIy), rel=1e-12)
    assert flex[5, 1] == pytest.approx(L**2 / (2 * EIz), rel=1e-12)


@pytest.mark.parametrize("t", generate.TIMES)
def test_modes_mass_normalized_and_orthogonal(t):
    sm = model(t)
    S, asm = sm.shapes, sm.assembly
    np.testing.assert_allclose(S.T @ asm.M @ S, np.eye(S.shape[1]), atol=1e-10)
    np.testing.assert_allclose(
        S.T @ asm.K @ S, np.diag(sm.eigenvalues), atol=1e-9 * sm.eigenvalues.max()
    )
    # The six-component mode set carries the same vectors with zero oscillator rotations.
    ms = sm.modeset
    osc_rot = np.isin(ms.dofs[:, 0], [o.grid_id for o in sm.stick.oscillators]) & (
        ms.dofs[:, 1] > 3
    )
    assert np.all(ms.shapes[osc_rot] == 0.0)
    assert ms.normalization == "mass" and ms.subcase == 1
    assert ms.mode_ids.tolist() == list(range(1, generate.N_MODES + 1))


@pytest.mark.parametrize("t", generate.TIMES)
def test_rigid_modes_near_zero_then_elastic(t):
    f = model(t).modeset.frequencies_hz
    assert np.all(f[:6] < 1e-3 * f[6])
    assert np.all(np.diff(model(t).eigenvalues[6:]) > 0)


@pytest.mark.parametrize("t", generate.TIMES)
def test_total_mass_matches_vehicle_definition(t):
    sm = model(t)
    R = fem.rigid_body_vectors(sm.assembly)
    for axis in range(3):
        assert R[:, axis] @ sm.assembly.M @ R[:, axis] == pytest.approx(
            vehicle.total_mass(t), rel=1e-12
        )
    # The parts list itself: 500 t at liftoff, an upper stage of about 100 t.
    parts = sum(e["mu"] * e["L"] for e in sm.stick.elements)
    parts += sum(o.mass for o in sm.stick.oscillators)
    assert parts == pytest.approx(vehicle.total_mass(t), rel=1e-12)


def test_vehicle_masses_as_specified():
    assert vehicle.total_mass(0.0) == pytest.approx(500e3, rel=0.02)
    assert vehicle.total_mass(vehicle.US_IGNITION) == pytest.approx(100e3, rel=0.05)
    assert vehicle.total_mass(120.0) < 0.3 * vehicle.total_mass(0.0)
    assert 85.0 <= vehicle.SECTIONS[-1].x1 <= 95.0
    assert 50 <= vehicle.NODE_IDS.size <= 60
    assert np.diff(vehicle.STATIONS).max() <= vehicle.ELEMENT_LENGTH + 1e-9


def test_first_bending_frequency_rises_as_propellant_drains():
    f = [model(t).modeset.frequencies_hz[generate.first_bending(model(t))] for t in STACK_TIMES]
    assert 1.0 <= f[0] <= 3.0
    assert np.all(np.diff(f) > 0), f
    f_upper = [
        model(t).modeset.frequencies_hz[generate.first_bending(model(t))] for t in UPPER_TIMES
    ]
    assert min(f_upper) > f[-1]


@pytest.mark.parametrize("t", [0.0, 90.0, 120.0, 125.0])
def test_oscillator_modes_barely_move_the_centreline(t):
    sm = model(t)
    share = generate.centreline_share(sm)
    S, M, dofs = sm.shapes, sm.assembly.M, sm.assembly.dofs
    n_tanks = sum(1 for k in vehicle.TANKS if k.stage in vehicle.stages_present(t))
    # One slosh mode per tank and lateral direction, mostly off the centreline.
    assert np.sum(share[6:] < 0.25) >= 2 * n_tanks
    on = np.isin(dofs[:, 0], sm.stick.node_ids) & np.isin(dofs[:, 1], (2, 3))
    bend = np.abs(S[on, generate.first_bending(sm)]).max()
    slosh_ids = [k.slosh_id for k in vehicle.TANKS if k.stage in vehicle.stages_present(t)]
    for gid in slosh_ids:
        rows = dofs[:, 0] == gid
        energy = np.einsum("ij,ij->j", S[rows], (M @ S)[rows])
        for j in np.argsort(energy)[-2:]:  # its y and z modes
            assert share[j] < 0.25
            assert np.abs(S[on, j]).max() < 0.5 * bend


def test_upper_stage_models_share_ids_with_stack():
    stack = model(120.0)
    for t in UPPER_TIMES:
        up = model(t)
        assert up.stick.node_ids.size < stack.stick.node_ids.size
        assert set(up.stick.node_ids) < set(stack.stick.node_ids)
        expect = stack.stick.node_ids[stack.stick.node_x >= vehicle.SEPARATION_X - 1e-9]
        assert up.stick.node_ids.tolist() == expect.tolist()
        np.testing.assert_array_equal(
            up.stick.node_x, stack.stick.node_x[np.isin(stack.stick.node_ids, expect)]
        )
        assert set(up.modeset.point_ids) < set(stack.modeset.point_ids)


def test_manifest_selection_is_well_posed():
    """The manifest's mode count on lateral centreline DOFs gives a full-rank, usable fit."""
    man = yaml.safe_load((SAMPLES / "manifest.yaml").read_text())
    k = man["modes"]["count"]
    assert k == generate.MANIFEST_MODE_COUNT <= generate.N_MODES - fem.N_RIGID
    ((lo, hi),) = man["gridpoints"]["ranges"]
    for t in generate.TIMES:
        ms = model(t).modeset
        rows = (ms.dofs[:, 0] >= lo) & (ms.dofs[:, 0] <= hi) & np.isin(ms.dofs[:, 1], (2, 3))
        A = ms.shapes[rows][:, 6 : 6 + k]
        assert np.linalg.matrix_rank(A) == k
        assert np.linalg.cond(A) < 1e3


def _lateral_share_of_centreline(sm: generate.SampleModel) -> np.ndarray:
    """Per mode: lateral (T2, T3) part of the centreline kinetic energy, over all of it."""
    dofs, S = sm.assembly.dofs, sm.shapes
    mphi = sm.assembly.M @ S
    on = np.isin(dofs[:, 0], sm.stick.node_ids)

    def energy(mask):
        return np.einsum("ij,ij->j", S[mask], mphi[mask])

    return energy(on & np.isin(dofs[:, 1], (2, 3))) / energy(on)


@pytest.mark.parametrize("t", generate.TIMES)
def test_selected_modes_move_the_centreline_laterally(t):
    """With components [2, 3] the selected modes must not be axial or torsion modes (invisible
    laterally); the slosh and engine modes, mostly off the centreline, are lateral there."""
    share = _lateral_share_of_centreline(model(t))
    k = generate.MANIFEST_MODE_COUNT
    assert np.all(share[fem.N_RIGID : fem.N_RIGID + k] > 0.9), share


def test_upper_stage_axial_mode_is_just_past_the_selection():
    # Why the count is 10: the upper stage's 11th elastic mode is its first axial mode.
    share = _lateral_share_of_centreline(model(UPPER_TIMES[0]))
    assert share[fem.N_RIGID + generate.MANIFEST_MODE_COUNT] < 0.01


# ---------------------------------------------------------------------------- files
def test_every_model_in_every_format_under_5_mb():
    names = [generate.model_name(t) for t in generate.TIMES]
    expect = {f"{n}.{ext}" for n in names for ext in ("csv", "f06", "pch", "bdf")}
    expect |= set(generate.MANIFESTS) | {"README.md", generate.STRAPON_DIR}
    assert {p.name for p in SAMPLES.iterdir()} == expect
    assert sum(p.stat().st_size for p in SAMPLES.iterdir() if p.is_file()) < 5_000_000
    # Both vehicles together stay a few MB.
    assert sum(p.stat().st_size for p in SAMPLES.rglob("*") if p.is_file()) < 7_000_000


@pytest.mark.parametrize(
    "name, source, companion",
    [
        ("manifest.yaml", "f06", None),
        ("manifest-csv.yaml", "csv", None),
        ("manifest-punch.yaml", "pch", "f06"),
    ],
)
def test_manifest_routes(name, source, companion):
    """Three manifests, the same model set from CSV, f06 and punch files."""
    man = yaml.safe_load((SAMPLES / name).read_text())
    ref = yaml.safe_load((SAMPLES / "manifest.yaml").read_text())
    for m in man["models"]:
        assert m["source"] == f"{m['name']}.{source}"
        assert m.get("eigenvalues") == (None if companion is None else f"{m['name']}.{companion}")
        assert (SAMPLES / m["source"]).is_file()
    strip = ("source", "eigenvalues")
    assert [{k: v for k, v in m.items() if k not in strip} for m in man["models"]] == [
        {k: v for k, v in m.items() if k not in strip} for m in ref["models"]
    ]
    assert {k: v for k, v in man.items() if k != "models"} == {
        k: v for k, v in ref.items() if k != "models"
    }


def test_manifest_layout():
    man = yaml.safe_load((SAMPLES / "manifest.yaml").read_text())
    assert man["format"] == "lsqi-prep-manifest/1"
    names = [m["name"] for m in man["models"]]
    times = [m["time"] for m in man["models"]]
    assert times == sorted(times) and len(times) == len(generate.TIMES)
    assert sum(1 for x in times if x <= vehicle.S1_BURNOUT) >= 8
    assert sum(1 for x in times if x > vehicle.S1_BURNOUT) >= 2
    for m in man["models"]:
        assert (SAMPLES / m["source"]).is_file() and (SAMPLES / m["geometry"]).is_file()
    assert man["components"] == [2, 3]
    pairs = [(tr["from"], tr["to"]) for tr in man["transitions"]]
    assert pairs == list(zip(names, names[1:], strict=False))
    rho = {(tr["from"], tr["to"]): tr.get("energy_retention", 1.0) for tr in man["transitions"]}
    staged = [
        (a, b)
        for a, b in pairs
        if model(times[names.index(b)]).stick.staged
        and not model(times[names.index(a)]).stick.staged
    ]
    assert len(staged) == 1 and 0.0 < rho[staged[0]] < 1.0
    assert all(r == 1.0 for p, r in rho.items() if p != staged[0])


@pytest.mark.parametrize("name", ["t000", "t125"])
def test_csv_reads_back_equal_to_generator_arrays(name):
    """The committed CSV holds exactly the arrays the generator computes (rounded to CSV_DIGITS
    significant digits), and they are the eigensolution to that precision."""
    sm = model(generate.TIMES[[generate.model_name(t) for t in generate.TIMES].index(name)])
    ms = read(SAMPLES / f"{name}.csv")
    ref = sm.modeset
    digits = generate.CSV_DIGITS
    shapes6 = fem.expand_to_six(sm.assembly, sm.shapes)[1]
    np.testing.assert_allclose(ref.shapes, shapes6, rtol=0.5 * 10.0 ** (1 - digits), atol=0)
    np.testing.assert_allclose(
        ref.eigenvalues, sm.eigenvalues, rtol=0.5 * 10.0 ** (1 - digits), atol=0
    )
    text = (SAMPLES / f"{name}.csv").read_text()
    mantissas = re.findall(r"(?<![\w.])-?(\d\.?\d*)(?:e[-+]?\d+)?(?=,|$)", text, re.M)
    assert max(len(m.replace(".", "").lstrip("0")) for m in mantissas) <= digits
    np.testing.assert_array_equal(ms.dofs, ref.dofs)
    np.testing.assert_array_equal(ms.point_ids, ref.point_ids)
    np.testing.assert_array_equal(ms.shapes, ref.shapes)
    np.testing.assert_array_equal(ms.eigenvalues, ref.eigenvalues)
    np.testing.assert_array_equal(ms.generalized_mass, np.ones(ref.n_modes))
    assert ms.normalization == "mass" and ms.subcase == 1


@pytest.mark.slow
def test_generate_is_deterministic_and_matches_committed(fresh):
    d, written = fresh
    names = sorted(str(p.relative_to(d)) for p in written)
    assert names == sorted(str(p.relative_to(SAMPLES)) for p in SAMPLES.rglob("*") if p.is_file())
    # Both vehicles: the strap-on booster set is in its own directory.
    assert any(n.startswith(f"{generate.STRAPON_DIR}/") for n in names)
    for p in written:
        rel = p.relative_to(d)
        assert p.read_bytes() == (SAMPLES / rel).read_bytes(), rel


def _starts(line: str) -> list[int]:
    return [m.start() for m in re.finditer(r"\S+", line)]


def _ends(line: str) -> list[int]:
    return [m.end() for m in re.finditer(r"\S+", line)]


def test_f06_layout_matches_real_msc_output():
    real = REAL / "snl-dakota+dakota/examples/script_interfaces/Nastran/cylinder/modal.f06"
    rl = real.read_text().splitlines()
    ours = (SAMPLES / "t000.f06").read_text().splitlines()
    # Page header: PAGE, date and program columns; SUBCASE column on the third line.
    r_head = next(line for line in rl if line.startswith("1 ") and "PAGE" in line)
    o_head = ours[0]
    assert len(o_head) == len(r_head)
    assert o_head.index("PAGE") == r_head.index("PAGE")
    assert o_head.index("2024") == r_head.index("2002")
    r_sub = next(line for line in rl if line.startswith("0") and "SUBCASE 1" in line)
    o_sub = next(line for line in ours if line.startswith("0") and "SUBCASE 1" in line)
    assert o_sub.index("SUBCASE") == r_sub.index("SUBCASE") and len(o_sub) == len(r_sub)
    for key in (
        "R E A L   E I G E N V A L U E S",
        "MODE    EXTRACTION",
        "NO.       ORDER",
        "POINT ID.   TYPE",
    ):
        r = next(line for line in rl if key in line).rstrip()
        o = next(line for line in ours if key in line).rstrip()
        assert o == r, key
    # Data rows: same field starts (value sign column) as the real file.
    i_r = next(i for i, line in enumerate(rl) if "MODE    EXTRACTION" in line) + 2
    i_o = next(i for i, line in enumerate(ours) if "MODE    EXTRACTION" in line) + 2
    r_row = rl[i_r + 6]  # an elastic mode row (positive values) in both
    o_row = ours[i_o + 6]
    assert _ends(o_row) == _ends(r_row)
    r_vec = next(line for line in rl if re.match(r"\s+\d+\s+G\s", line))
    o_vec = next(line for line in ours if re.match(r"\s+\d+\s+G\s", line))
    assert _ends(o_vec) == _ends(r_vec)
    for key in ("      EIGENVALUE =", "          CYCLES ="):
        r = next(line for line in rl if line.startswith(key))
        o = next(line for line in ours if line.startswith(key))
        assert o.index("=") == r.index("=")
    r_cyc = next(line for line in rl if line.startswith("          CYCLES ="))
    o_cyc = next(line for line in ours if line.startswith("          CYCLES ="))
    assert o_cyc.index("N O .") == r_cyc.index("N O .") and len(o_cyc) == len(r_cyc)


def _parse_f06(path):
    """Minimal reading of our own f06: gen. masses and vectors per mode."""
    lines = Path(path).read_text().splitlines()
    gm, vecs, mode = {}, {}, None
    in_table = False
    for line in lines:
        if "MODE    EXTRACTION" in line:
            in_table = True
            continue
        if in_table:
            f = line.split()
            if len(f) == 7 and f[0].isdigit():
                gm[int(f[0])] = float(f[5])
                continue
            if f and f[0] != "NO.":
                in_table = False
        m = re.search(r"N O \.\s+(\d+)", line)
        if m:
            mode = int(m.group(1))
            vecs.setdefault(mode, {})
            continue
        f = line.split()
        if mode is not None and len(f) >= 3 and f[1] == "G" and f[0].isdigit():
            vecs[mode][int(f[0])] = [float(x) for x in f[2:]]
    return gm, vecs


def test_f06_is_norm_max_and_mass_normalizes_back():
    sm = model(0.0)
    gm, vecs = _parse_f06(SAMPLES / "t000.f06")
    ms = sm.modeset
    assert sorted(gm) == ms.mode_ids.tolist() and sorted(vecs) == ms.mode_ids.tolist()
    for j, mid in enumerate(ms.mode_ids):
        v = np.array([vecs[mid][int(p)] for p in ms.point_ids])  # (n_points, 6)
        assert np.abs(v).max() == 1.0
        assert gm[mid] != pytest.approx(1.0)
        ref = ms.shapes[:, j].reshape(-1, 6)
        ref = ref * np.sign(ref.flat[np.argmax(np.abs(ref))])  # NORM=MAX makes the peak +1
        np.testing.assert_allclose(v / np.sqrt(gm[mid]), ref, rtol=0, atol=2e-6 * np.abs(ref).max())


def test_f06_continues_long_modes_over_pages(tmp_path):
    rng = np.random.default_rng(3)
    ms = model(0.0).modeset
    n = 120
    big = ms.replace(
        point_ids=np.arange(1, n + 1),
        point_types=np.full(n, "G"),
        dofs=np.array([(p, c) for p in range(1, n + 1) for c in range(1, 7)]),
        shapes=rng.standard_normal((6 * n, 2)),
        mode_ids=[1, 2],
        eigenvalues=[1.0, 4.0],
        generalized_mass=[1.0, 1.0],
        generalized_stiffness=None,
    )
    nastran.write_f06(big, tmp_path / "big.f06", norm="mass")
    text = (tmp_path / "big.f06").read_text().splitlines()
    heads = [i for i, line in enumerate(text) if re.search(r"N O \.\s+1$", line)]
    assert len(heads) == 3  # 120 points, 50 a page
    for i in heads:
        assert text[i - 4].startswith("1    ") and "PAGE" in text[i - 4]
        assert text[i - 1].startswith("      EIGENVALUE =  1.000000E+00")
    gm, vecs = _parse_f06(tmp_path / "big.f06")
    np.testing.assert_allclose(
        np.array([vecs[1][p] for p in range(1, n + 1)]).ravel(),
        big.shapes[:, 0],
        rtol=1e-6,
        atol=1e-6,
    )


@pytest.mark.parametrize("t", [0.0, 125.0])
def test_punch_layout_and_values(t):
    """NORM=MAX vectors, as the f06 of the same run prints them; no generalized masses."""
    sm = model(t)
    lines = (SAMPLES / f"{sm.name}.pch").read_text().splitlines()
    assert all(len(line) == 80 for line in lines)
    assert [int(line[72:80]) for line in lines] == list(range(1, len(lines) + 1))
    assert not any("MASS" in line for line in lines)
    ms = sm.modeset
    vals, mode = {}, 0
    for line in lines:
        if line.startswith("$EIGENVALUE"):
            mode = int(line[37:42])
            vals[mode] = []
        elif not line.startswith("$"):
            vals[mode].extend(float(line[a : a + 18]) for a in (18, 36, 54))
    _, f06_vecs = _parse_f06(SAMPLES / f"{sm.name}.f06")
    assert sorted(vals) == ms.mode_ids.tolist()
    for j, mid in enumerate(ms.mode_ids):
        v = np.array(vals[mid])
        assert np.abs(v).max() == 1.0 and v[np.argmax(np.abs(v))] == 1.0
        ref = ms.shapes[:, j] / ms.shapes[np.argmax(np.abs(ms.shapes[:, j])), j]
        np.testing.assert_allclose(v, ref, rtol=0, atol=5e-7 * np.abs(ref).max())
        f06 = np.array([f06_vecs[mid][int(p)] for p in ms.point_ids]).ravel()
        np.testing.assert_array_equal(v, f06)


def test_punch_field_columns_match_real_punch():
    rl = (
        (REAL / "su2code+Tutorials/multiphysics/unsteady_fsi_python/Ma01/modal.pch")
        .read_text()
        .splitlines()
    )
    ours = (SAMPLES / "t000.pch").read_text().splitlines()

    def ends(line):
        return _ends(line[:72])

    assert ends(ours[7]) == ends(rl[7]) and ends(ours[8]) == ends(rl[8])
    assert ours[3] == rl[3][:72].ljust(72) + ours[3][72:]
    assert ours[5][:72] == rl[5][:72]
    assert ours[6].index("MODE =") == rl[6].index("MODE =")
    assert ends(ours[6])[:2] == ends(rl[6])[:2]


def _read_grids(path):
    lines = Path(path).read_text().splitlines()
    grids, i = {}, 0
    while i < len(lines):
        line = lines[i]
        if line.startswith("GRID*"):
            cont = lines[i + 1]
            gid = int(line[8:24])
            xyz = (float(line[40:56]), float(line[56:72]), float(cont[8:24]))
            i += 2
        elif line.startswith("GRID"):
            gid = int(line[8:16])
            xyz = tuple(float(line[a : a + 8]) for a in (24, 32, 40))
            i += 1
        else:
            i += 1
            continue
        grids[gid] = xyz
    return grids


@pytest.mark.parametrize("name, t", [("t000", 0.0), ("t150", 150.0)])
def test_bdf_grids_match_model(name, t):
    grids = _read_grids(SAMPLES / f"{name}.bdf")
    pts = model(t).stick.points_xyz()
    assert list(grids) == list(pts)
    for g, xyz in pts.items():
        np.testing.assert_allclose(grids[g], xyz, rtol=0, atol=1e-5)
    text = (SAMPLES / f"{name}.bdf").read_text()
    assert "GRID*" in text and "\nGRID    " in text  # both field formats


def test_real_formatter_fits_fields():
    for x in (0.0, 1.0, -45.5, 1.0 / 3.0, 12345.678901, 1.5e-7, -2.5e12):
        for w in (8, 16):
            s = nastran._real(x, w)
            assert len(s) <= w and ("." in s)
            assert float(s.replace("E", "e")) == pytest.approx(x, rel=10.0 ** (3 - w), abs=0)
