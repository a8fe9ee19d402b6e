"""The table's guarantees through the command line: exit codes, refusals, reproducible builds."""

from __future__ import annotations

import hashlib
import json

import h5py
import numpy as np
import pytest
from click.testing import CliRunner

from lsqi_prep.cli import main
from lsqi_prep.modeset import ModeSet
from lsqi_prep.readers.csv import write
from lsqi_prep.table import read_table, write_table

from .test_pipeline import model_set  # noqa: F401  (a fixture)
from .test_table import make_content


def _run(*args, input=None, env=None):
    return CliRunner().invoke(main, [str(a) for a in args], input=input, env=env)


@pytest.fixture
def table(tmp_path):
    return write_table(tmp_path / "t.h5", make_content())


STATE = json.dumps({"eta": [0.01, 0.0, 0.0], "eta_dot": [0.0, 0.1, 0.0]})


def test_validate_exits_2_on_a_file_it_cannot_open(tmp_path):
    text = tmp_path / "notes.h5"
    text.write_text("not HDF5")
    for path, message in ((tmp_path / "nothing.h5", "no such file"), (text, "cannot open")):
        r = _run("validate", path)
        assert r.exit_code == 2, r.output
        assert r.output.startswith(f"lsqi-prep: error: {path}: {message}")
        assert "Traceback" not in r.output


def _damage_metadata(path):
    """Flip a byte in the object header of /models/maxq/velocity (its checksum then fails)."""
    with h5py.File(path, "r") as f:
        addr = h5py.h5o.get_info(f["models/maxq/velocity"].id).addr
    with open(path, "r+b") as fh:
        fh.seek(addr + 11)
        byte = fh.read(1)
        fh.seek(addr + 11)
        fh.write(bytes([byte[0] ^ 0x10]))


def test_damaged_metadata_is_a_finding_or_a_refusal_never_an_internal_error(table):
    _damage_metadata(table)
    r = _run("validate", table)
    assert r.exit_code == 1, r.output
    assert f"{table}: error: metadata: " in r.output and "/models/maxq/velocity" in r.output
    r = _run("validate", table, "--json")
    assert r.exit_code == 1
    doc = json.loads(r.output)
    assert not doc["valid"] and {f["code"] for f in doc["findings"]} == {"metadata"}
    assert all(f["path"].startswith("/models/maxq/velocity") for f in doc["findings"])
    r = _run("check", table)
    assert r.exit_code == 1, r.output
    assert "TB001-invalid" in r.output and "[metadata]" in r.output
    r = _run("transition", table, "--from", "liftoff", "--to", "maxq", input=STATE)
    assert r.exit_code == 2, r.output
    assert r.output.startswith(f"lsqi-prep: error: {table}: /models/maxq/velocity")
    assert "Traceback" not in r.output


@pytest.mark.parametrize(
    ("dataset", "index", "value", "where"),
    [
        ("transitions/energy_retention_v", 0, 7.0, "/transitions/energy_retention_v"),
        ("models/maxq/displacement/X", (1, 1), np.nan, "/models/maxq/displacement/X"),
    ],
)
def test_a_table_the_runtime_refuses_fails_validate(table, dataset, index, value, where):
    with h5py.File(table, "a") as f:
        f[dataset][index] = value
    r = _run("validate", table)
    assert r.exit_code == 1, r.output
    assert where in r.output
    r = _run("transition", table, "--from", "liftoff", "--to", "maxq", input=STATE)
    assert r.exit_code == 2, r.output
    assert where in r.output and "Traceback" not in r.output


def _ill_conditioned(folder):
    """A mode set whose first two modes are nearly the same at every DOF: cond(A) ~ 1e10,
    above MATH.md's fail threshold 1e8, yet of full rank."""
    rng = np.random.default_rng(3)
    n = 8
    shapes = rng.standard_normal((2 * n, 4))
    shapes[:, 1] = shapes[:, 0] + 1e-10 * rng.standard_normal(2 * n)
    ms = ModeSet(
        point_ids=np.arange(1, n + 1),
        point_types=["G"] * n,
        dofs=np.array([(p, c) for p in range(1, n + 1) for c in (2, 3)]),
        shapes=shapes,
        mode_ids=np.arange(1, 5),
        eigenvalues=np.array([10.0, 20.0, 30.0, 40.0]) ** 2,
        generalized_mass=np.ones(4),
        normalization="mass",
    )
    write(ms, folder / "a.csv")
    manifest = folder / "m.yaml"
    manifest.write_text(
        "format: lsqi-prep-manifest/1\n"
        "models:\n  - {name: a, time: 0.0, source: a.csv}\n"
        "modes: {count: 4}\ngridpoints: {ranges: [[1, 8]]}\ncomponents: [2, 3]\n"
    )
    return manifest


def test_build_refuses_a_table_that_validate_would_reject(tmp_path):
    manifest = _ill_conditioned(tmp_path)
    out = tmp_path / "t.h5"
    r = _run("build", manifest, "-o", out)
    assert r.exit_code == 2, r.output
    assert "not written, the table would fail validation" in r.output
    assert "/models/a/displacement: cond(A) = " in r.output and "exceeds 1e+08" in r.output
    assert not out.exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.csv", "m.yaml"]


def test_two_builds_of_one_manifest_are_bit_identical(model_set):  # noqa: F811
    env = {"SOURCE_DATE_EPOCH": "1700000000"}
    digests = []
    for name in ("a.h5", "b.h5"):
        r = _run("build", model_set / "m.yaml", "-o", model_set / name, env=env)
        assert r.exit_code == 0, r.output
        digests.append(hashlib.sha256((model_set / name).read_bytes()).hexdigest())
    assert digests[0] == digests[1]
    assert read_table(model_set / "a.h5").created_utc == "2023-11-14T22:13:20Z"
    r = _run(
        "build", model_set / "m.yaml", "-o", model_set / "c.h5", env={"SOURCE_DATE_EPOCH": "x"}
    )
    assert r.exit_code == 2
    assert "SOURCE_DATE_EPOCH: expected seconds since 1970, found 'x'" in r.output
    assert not (model_set / "c.h5").exists()


def test_a_second_build_of_one_output_is_refused(model_set):  # noqa: F811
    import subprocess
    import sys

    out = model_set / "t.h5"
    out.write_bytes(b"previous table")
    holder = subprocess.Popen(
        [sys.executable, "-c", _HOLDER, str(out)],
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        text=True,
    )
    try:
        assert holder.stdout.readline() == "locked\n"  # a build of out.h5 is running
        r = _run("build", model_set / "m.yaml", "-o", out)
        assert r.exit_code == 2, r.output
        assert f"{out} is being written by another process (pid {holder.pid}" in r.output
        assert out.read_bytes() == b"previous table"
    finally:
        holder.communicate("", timeout=30)
    assert _run("build", model_set / "m.yaml", "-o", out).exit_code == 0
    assert sorted(p.name for p in model_set.iterdir() if p.name.startswith(".")) == []


_HOLDER = """
import sys
from lsqi_prep.atomic import output_lock
with output_lock(sys.argv[1]):
    print("locked", flush=True)
    sys.stdin.read()
"""
