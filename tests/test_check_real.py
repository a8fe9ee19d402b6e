"""The checks on real Nastran output (../shared/real_nastran, read in place)."""

import json
import xml.etree.ElementTree as ET

import pytest

from lsqi_prep.check import run_checks
from tests.conftest import REAL_NASTRAN

REAL = REAL_NASTRAN
CYLINDER = REAL / "snl-dakota+dakota/examples/script_interfaces/Nastran/cylinder/modal.f06"
NORM_MAX = REAL / "models/beam_modes/beam_modes.f06"
NORM_MASS = [
    REAL / "models/sol_101_elements/mode_solid_shell_bar.f06",
    REAL / "pyNastran/bdf/cards/aero/examples/flutter/case2/crop.f06",
    REAL / "su2code+Tutorials/multiphysics/unsteady_fsi_python/Ma01/modal.f06",
]


def _expected(path):
    return json.loads((REAL / "expected" / (str(path.relative_to(REAL)) + ".json")).read_text())


def _not_info(rep):
    return [(f.code, f.message) for f in rep.findings if f.severity != "info"]


def test_cylinder_reports_six_rigid_body_modes():
    rep = run_checks([CYLINDER])
    assert _not_info(rep) == []
    (f,) = [f for f in rep.findings if f.code == "MS005-rigid"]
    # The independent reading: the six lowest eigenvalues are round-off (|lambda| < 1e-4),
    # the seventh is 2.85e8.
    eig = [v["eigenvalue"] for v in _expected(CYLINDER)["vectors"]]
    assert all(abs(e) < 1e-4 for e in eig[:6]) and eig[6] > 1e8
    assert f.modes == (1, 2, 3, 4, 5, 6) and f.value == 6


def test_norm_max_masses_are_info():
    rep = run_checks([NORM_MAX])
    assert _not_info(rep) == []
    (f,) = [f for f in rep.findings if f.code == "MS009-mass-scaled"]
    rows = _expected(NORM_MAX)["eigenvalue_tables"][0]
    assert f.severity == "info" and len(f.modes) == len(rows)
    assert all(abs(r["generalized_mass"] - 1) > 1e-4 for r in rows)


@pytest.mark.parametrize("path", NORM_MASS, ids=lambda p: p.name)
def test_norm_mass_files_are_silent_on_masses(path):
    rows = _expected(path)["eigenvalue_tables"][0]
    assert all(r["generalized_mass"] == 1.0 for r in rows)
    rep = run_checks([path])
    assert _not_info(rep) == []
    assert not [f for f in rep.findings if f.code.startswith(("MS007", "MS008", "MS009"))]
    # The eigenvalue table and the printed radians and cycles were compared, and agree.
    assert (str(path), "MS004-printed") in rep.ran


def test_punch_without_masses_needs_a_companion():
    pch = REAL / "su2code+Tutorials/multiphysics/unsteady_fsi_python/Ma01/modal.pch"
    rep = run_checks([pch])
    assert [f.code for f in rep.findings if f.severity == "error"] == ["MS007-mass-unknown"]


def test_complex_modes_are_a_read_error_not_a_crash():
    rep = run_checks([REAL / "models/fsi/fsi.f06", CYLINDER])
    codes = [(f.file, f.code) for f in rep.findings if f.severity == "error"]
    assert codes == [(str(REAL / "models/fsi/fsi.f06"), "MS001-read")]
    assert rep.exit_code() == 1


def test_junit_has_one_testcase_per_file_and_check():
    files = [CYLINDER, NORM_MAX, REAL / "models/fsi/fsi.f06"]
    rep = run_checks(files)
    root = ET.fromstring(rep.junit())
    cases = root.findall("./testsuite/testcase")
    keys = [(c.get("classname"), c.get("name")) for c in cases]
    assert len(keys) == len(set(keys)) == len(rep.ran)
    assert {k[0] for k in keys} == {str(f) for f in files}
    failed = [(c.get("classname"), c.get("name")) for c in cases if c.find("failure") is not None]
    assert failed == [(str(REAL / "models/fsi/fsi.f06"), "MS001-read")]
    assert int(root.find("testsuite").get("failures")) == 1
    (rigid,) = [
        c for c in cases if c.get("name") == "MS005-rigid" and c.get("classname") == str(CYLINDER)
    ]
    assert "6 rigid-body mode(s)" in rigid.find("system-out").text


@pytest.mark.parametrize(
    "rel",
    [
        # 9 modes BEFORE AUGMENTATION, then the 5 system modes the vectors belong to
        "vtpasquale+NASTRAN_CoFE/testing/superelements/gitControlTestDir/cantilever_bar/no_super/dynamicreduction.f06",
        # the residual modes' table under SUBCASE 3, their vectors under 3, 1 and 2
        "vtpasquale+NASTRAN_CoFE/testing/superelements/gitControlTestDir/cantilever_bar/part_super_cb/cbsuper3modes.f06",
        "models/aero/fmondsp.f06",
    ],
    ids=lambda r: r.rsplit("/", 1)[-1],
)
def test_vectors_are_checked_against_the_table_they_belong_to(rel):
    rep = run_checks([REAL / rel])
    assert _not_info(rep) == []
    assert (str(REAL / rel), "MS004-printed") in rep.ran


def test_a_table_root_with_a_mass_and_no_vector_is_a_warning(tmp_path):
    """A run that prints the vectors of some modes only (an output request) ends normally:
    the file reads, and the check says which roots of its table have no vector."""
    from tests.test_f06_damaged import _at, _text, _three_modes

    lines = _three_modes()
    i = _at(lines, "E I G E N V E C T O R", 4) - 4
    del lines[i : i + 17]  # mode 3's two pages
    path = tmp_path / "some_modes.f06"
    path.write_text(_text(lines))
    rep = run_checks([path])
    (f,) = [f for f in rep.findings if f.severity != "info"]  # and the rest is consistent
    assert (f.code, f.severity, f.modes) == ("MS004-printed", "warning", (3,))
    assert "mode(s) 3 have a generalized mass in the eigenvalue table but no vector" in f.message
