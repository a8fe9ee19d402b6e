"""End to end through the CLI: CSV mode sets -> manifest -> table -> transitions.

A spring-mass chain stands in for the vehicle: three stack models with draining mass and an
upper stage with half the points (a staging event).
"""

import json
import subprocess
import sys
from pathlib import Path

import h5py
import numpy as np
import pytest
from click.testing import CliRunner

from lsqi_prep import runtime
from lsqi_prep.cli import main
from lsqi_prep.readers.csv import write

from .chain import chain_modeset

MANIFEST = """\
format: lsqi-prep-manifest/1
models:
  - {name: s0, time: 0.0, source: s0.csv, label: liftoff}
  - {name: s1, time: 10.0, source: s1.csv}
  - {name: s2, time: 20.0, source: s2.csv}
  - {name: u0, time: 25.0, source: u0.csv, label: upper stage}
modes: {count: 6}
gridpoints: {ranges: [[1, 20]]}
components: [2, 3]
transitions:
  overrides:
    - {from: s2, to: u0, energy_retention: 0.4}
"""


@pytest.fixture
def model_set(tmp_path):
    rng = np.random.default_rng(7)
    base = 1000.0 + 50 * rng.random(20)
    for i, f in enumerate((1.0, 0.8, 0.6)):
        m = base.copy()
        m[:10] *= f  # the lower half drains
        write(chain_modeset(m, scale_max=(i == 1)), tmp_path / f"s{i}.csv")
    write(chain_modeset(base[10:], first_id=11), tmp_path / "u0.csv")
    (tmp_path / "m.yaml").write_text(MANIFEST)
    return tmp_path


def _run(*args, input=None):
    return CliRunner().invoke(main, [str(a) for a in args], input=input)


def test_build_validate_and_transition(model_set):
    out = model_set / "t.h5"
    r = _run("build", model_set / "m.yaml", "-o", out)
    assert r.exit_code == 0, r.output
    assert "4 models, 3 transitions" in r.output
    r = _run("validate", out)
    assert r.exit_code == 0, r.output
    table = runtime.load(out)
    assert table.models == ["s0", "s1", "s2", "u0"]
    assert table.model("u0").dofs.shape == (20, 2)
    assert table.planned_retention("s2", "u0") == (0.4, 0.4)

    src = table.model("s1")
    rng = np.random.default_rng(3)
    eta, eta_dot = rng.standard_normal(6), rng.standard_normal(6) * 30
    lsqi = table.transition("s1", "s2").apply(eta, eta_dot).diagnostics
    pinv = table.transition("s1", "s2", method="pinv").apply(eta, eta_dot).diagnostics
    # LSQI never adds energy; when the constraint is active it keeps exactly the old energy.
    assert lsqi.potential_ratio <= 1 + 1e-10 and lsqi.kinetic_ratio <= 1 + 1e-10
    if lsqi.displacement_active:
        assert abs(lsqi.potential_ratio - 1) < 1e-10
    # The unconstrained fit is the better (or equal) fit, at the price of energy continuity.
    assert pinv.displacement_residual <= lsqi.displacement_residual + 1e-12
    assert lsqi.potential_before == pytest.approx(np.sum((src.omega * eta) ** 2))

    staged = table.transition("s2", "u0").apply(eta, eta_dot).diagnostics
    assert staged.potential_ratio <= 0.4 + 1e-10 and staged.kinetic_ratio <= 0.4 + 1e-10


def test_transition_command_reads_state_json(model_set):
    out = model_set / "t.h5"
    assert _run("build", model_set / "m.yaml", "-o", out).exit_code == 0
    state = json.dumps({"eta": [0.01] * 6, "eta_dot": [0.1] * 6})
    r = _run("transition", out, "--from", "s0", "--to", "s1", "--method", "pinv", input=state)
    assert r.exit_code == 0, r.output
    doc = json.loads(r.output)
    assert doc["method"] == "pinv" and len(doc["eta"]) == 6
    assert doc["diagnostics"]["potential_before"] > 0
    r = _run("transition", out, "--from", "s0", "--to", "s1", input="[1, 2]")
    assert r.exit_code == 2 and 'keys "eta" and "eta_dot"' in r.output
    r = _run("transition", out, "--from", "s0", "--to", "nope", input=state)
    assert r.exit_code == 2 and "no model 'nope'" in r.output
    # Upper-stage DOFs exist in the stack, not the other way round.
    r = _run("transition", out, "--from", "u0", "--to", "s0", input=state)
    assert r.exit_code == 2 and "lacks 20 of the target's DOFs" in r.output


def test_norm_max_and_mass_normalized_routes_agree(model_set, tmp_path_factory):
    """s1 was written NORM=MAX with its generalized masses: the build normalizes it."""
    other = tmp_path_factory.mktemp("mass")
    rng = np.random.default_rng(7)
    base = 1000.0 + 50 * rng.random(20)
    m = base.copy()
    m[:10] *= 0.8
    write(chain_modeset(m), other / "s1.csv")
    man = "models:\n  - {name: s1, time: 0, source: s1.csv}\nmodes: {count: 6}\ngridpoints: {ranges: [[1, 20]]}\n"
    (other / "m.yaml").write_text(man)
    (model_set / "one.yaml").write_text(man)
    assert _run("build", other / "m.yaml", "-o", other / "a.h5").exit_code == 0
    assert _run("build", model_set / "one.yaml", "-o", other / "b.h5").exit_code == 0
    a, b = runtime.load(other / "a.h5").model("s1"), runtime.load(other / "b.h5").model("s1")
    np.testing.assert_allclose(a.shapes, b.shapes, rtol=1e-12, atol=1e-15)
    with h5py.File(other / "b.h5") as f:
        gm = f["models/s1/generalized_mass"][()]
    assert np.all(gm != 1.0)  # stored as read (NORM=MAX), while the shapes are normalized


def test_bad_input_exits_2_without_traceback_or_partial_file(model_set):
    (model_set / "bad.yaml").write_text(MANIFEST.replace("count: 6", "count: six"))
    out = model_set / "t.h5"
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "lsqi_prep.cli",
            "build",
            str(model_set / "bad.yaml"),
            "-o",
            str(out),
        ],
        capture_output=True,
        text=True,
    )
    assert proc.returncode == 2
    assert "bad.yaml, line 7: modes.count: expected an integer, found 'six'" in proc.stderr
    assert "Traceback" not in proc.stderr
    assert not out.exists() and not list(model_set.glob(".t.h5*"))


def test_failed_build_leaves_no_table(model_set):
    # Too few gridpoints for six modes in the upper stage: fails after the first models load.
    (model_set / "few.yaml").write_text(MANIFEST.replace("[[1, 20]]", "[[1, 12]]"))
    out = model_set / "t.h5"
    out.write_text("previous table")
    r = _run("build", model_set / "few.yaml", "-o", out)
    assert r.exit_code == 2
    assert "model 'u0'" in r.output and "4 gridpoint DOFs for 6 modes" in r.output
    assert out.read_text() == "previous table"
    assert not list(model_set.glob(".t.h5*"))


def test_a_shape_that_is_not_finite_is_named_by_mode_and_dof(model_set):
    ms = chain_modeset(np.full(20, 1000.0))
    shapes = ms.shapes.copy()
    row = int(np.flatnonzero((ms.dofs[:, 0] == 5) & (ms.dofs[:, 1] == 3))[0])
    shapes[row, 2] = np.nan
    shapes[row + 1, 2] = np.inf
    write(ms.replace(shapes=shapes), model_set / "s1.csv")
    r = _run("build", model_set / "m.yaml", "-o", model_set / "t.h5")
    assert r.exit_code == 2, r.output
    assert (
        f"model 's1' ({model_set / 's1.csv'}): mode {int(ms.mode_ids[2])} at 5 T3: expected "
        "finite shape values at the fit gridpoints, found nan (1 more value(s) not finite there)"
    ) in r.output
    assert not (model_set / "t.h5").exists()


def test_unnormalizable_source_is_refused(model_set):
    text = (model_set / "s0.csv").read_text().splitlines()
    # Drop the generalized masses: like a punch file alone.
    lines = [
        ",".join(f for i, f in enumerate(l.split(",")) if i != 3) if not l.startswith("#") else l
        for l in text
    ]
    (model_set / "s0.csv").write_text(
        "\n".join(lines).replace("normalization: mass", "normalization: unknown") + "\n"
    )
    r = _run("build", model_set / "m.yaml", "-o", model_set / "t.h5")
    assert r.exit_code == 2
    assert "no generalized masses" in r.output and "mass_normalized: true" in r.output


def test_convert_and_inspect(model_set):
    r = _run("convert", model_set / "s1.csv", "-o", "-")
    assert r.exit_code == 0 and r.output.startswith("# lsqi-prep mode set")
    assert r.output == (model_set / "s1.csv").read_text()
    r = _run("inspect", model_set / "s1.csv", "--json")
    doc = json.loads(r.output)
    assert doc["subcases"][0]["modes"] == 10 and doc["subcases"][0]["points"] == 20
    assert doc["subcases"][0]["normalization"] == "max"
    r = _run("inspect", model_set / "missing.csv")
    assert r.exit_code == 2 and "missing.csv: no such file" in r.output


def test_build_warns_of_exactly_what_validate_reports(tmp_path):
    from lsqi_prep.table import validate_table
    from tests.test_select_build import sample_manifest

    path = sample_manifest(tmp_path, {"ranges": [[120, 155]]})
    out = tmp_path / "t.h5"
    res = CliRunner().invoke(main, ["build", str(path), "-o", str(out)])
    assert res.exit_code == 0, res.output
    warned = sorted(
        ln.split("warning: ", 1)[1] for ln in res.output.splitlines() if "warning: " in ln
    )
    found = sorted(f"{f.path}: {f.message}" for f in validate_table(out) if f.severity == "warning")
    assert warned == found and len(found) > 2


def test_a_build_with_the_manifests_points_imports_no_scipy(tmp_path):
    # The factors come from numpy's LAPACK routines; scipy (a fifth of a second to import) is
    # for selections, tracking of near-repeated groups, and the checks.
    root = Path(__file__).resolve().parents[1] / "sample_fems"
    for manifest in ("manifest.yaml", "manifest-punch.yaml"):
        code = (
            "import atexit, sys\n"
            "atexit.register(lambda: print('scipy' in sys.modules))\n"
            "from lsqi_prep.cli import main\n"
            f"sys.argv = ['lsqi-prep', 'build', {str(root / manifest)!r}, '-o', "
            f"{str(tmp_path / 'out.h5')!r}]\n"
            "main()\n"
        )
        r = subprocess.run(
            [sys.executable, "-c", code], capture_output=True, text=True, timeout=300
        )
        assert r.returncode == 0, r.stderr
        assert r.stdout.strip().splitlines()[-1] == "False", manifest
        assert runtime.load(tmp_path / "out.h5").models
        (tmp_path / "out.h5").unlink()
