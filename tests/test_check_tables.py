"""Table checks: a table built from the beam model set, then damaged in several ways."""

import os

import h5py
import numpy as np
import pytest

from lsqi_prep.check import run_checks
from lsqi_prep.factors import factors_dict
from lsqi_prep.gsvd import gsvd_factors
from lsqi_prep.table import TableContent, TableModel, TableTransition, write_table
from tests.test_check_beam import beam_modeset


def _model(name, time, ms):
    ms = ms.select_modes(range(4, 10)).restrict(
        np.array([(p, c) for p in range(1, 14, 2) for c in (2, 3)])
    )
    sets = {
        "displacement": gsvd_factors(ms.shapes, ms.omega),
        "velocity": gsvd_factors(ms.shapes, np.ones(ms.n_modes)),
    }
    return TableModel(
        name=name,
        time=time,
        label="",
        dofs=ms.dofs,
        point_ids=ms.point_ids,
        coordinates=np.full((ms.point_ids.size, 3), np.nan),
        shapes=ms.shapes,
        mode_ids=ms.mode_ids,
        eigenvalues=ms.eigenvalues,
        omega=ms.omega,
        frequencies_hz=ms.frequencies_hz,
        generalized_mass=ms.generalized_mass,
        displacement=factors_dict(sets["displacement"]),
        velocity=factors_dict(sets["velocity"]),
        checks={s: f.checks.to_table() for s, f in sets.items()},
        provenance={
            "source_path": f"{name}.csv",
            "source_sha256": "",
            "source_format": "csv",
            "subcase": None,
            "normalization": "mass",
            "geometry_path": None,
            "build_info": {},
        },
    )


@pytest.fixture
def table(tmp_path):
    """A table of two beam models, written by the table module from freshly computed factors
    (what a build writes)."""
    models = [
        _model("t0", 0.0, beam_modeset(ei_y=2.2e6, fuel=30.0)),
        _model("t1", 10.0, beam_modeset(ei_y=2.2e6, fuel=20.0)),
    ]
    content = TableContent(
        models=models,
        transitions=[TableTransition("t0", "t1")],
        build_parameters={},
        manifest_text="",
        tool_version="0.1.0",
    )
    return write_table(tmp_path / "table.h5", content)


def _errors(rep):
    return [(f.code, f.severity) for f in rep.findings if f.severity != "info"]


def test_clean_table_is_silent(table):
    before = table.read_bytes()
    rep = run_checks([table])
    assert table.read_bytes() == before  # checking never changes data
    assert _errors(rep) == []
    assert {c for f, c in rep.ran if f == str(table)} == {
        "TB001-invalid",
        "TB002-factors",
        "TB003-version",
        "TB004-unreadable",
    }
    assert rep.exit_code(strict=True) == 0


def test_truncated_table(table):
    data = table.read_bytes()
    table.write_bytes(data[: len(data) // 2])
    rep = run_checks([table])
    assert _errors(rep) and all(sev == "error" for _, sev in _errors(rep))
    assert {code for code, _ in _errors(rep)} <= {"TB004-unreadable", "TB001-invalid"}
    assert rep.exit_code() == 1


def test_corrupted_dataset(table):
    with h5py.File(table, "r") as f:
        info = f["models/t0/shapes"].id.get_chunk_info(0)
    with open(table, "r+b") as fh:
        fh.seek(info.byte_offset + info.size // 2)
        byte = fh.read(1)
        fh.seek(-1, os.SEEK_CUR)
        fh.write(bytes([byte[0] ^ 0xFF]))
    rep = run_checks([table])
    (f,) = [f for f in rep.findings if f.severity == "error"]
    assert f.code == "TB001-invalid" and "/models/t0/shapes" in f.message
    assert "checksum" in f.message and f.model == "t0"


def test_factors_that_do_not_belong_to_the_shapes(table):
    with h5py.File(table, "a") as f:
        name = "models/t1/displacement/X"
        x = f[name][()]
        del f[name]
        f.create_dataset(name, data=x * (1 + 1e-6), chunks=True, fletcher32=True)
    rep = run_checks([table])
    found = [f for f in rep.findings if f.code == "TB002-factors"]
    assert found and all(f.model == "t1" for f in found)
    assert any("a_residual" in f.message for f in found)
    assert rep.exit_code() == 1


def test_unsupported_format_version(table):
    with h5py.File(table, "a") as f:
        f.attrs.create("format_version", np.bytes_("2.0.0"))
    rep = run_checks([table])
    assert _errors(rep) == [("TB003-version", "error")]
