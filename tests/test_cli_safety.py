"""The command line under hostile use: outputs that are inputs, pipes, non-finite states."""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from lsqi_prep.cli import main

SAMPLES = Path(__file__).resolve().parents[1] / "sample_fems"


def _run(*args, input=None):
    return CliRunner().invoke(main, [str(a) for a in args], input=input)


@pytest.fixture
def sample(tmp_path):
    """A copy of three sample models (f06 + bdf) with a manifest of relative paths."""
    for name in ("t060", "t075", "t090"):
        for ext in ("f06", "bdf"):
            shutil.copy(SAMPLES / f"{name}.{ext}", tmp_path)
    (tmp_path / "ids.txt").write_text("\n".join(str(i) for i in range(101, 156)) + "\n")
    (tmp_path / "m.yaml").write_text(
        "models:\n"
        + "".join(
            f"  - {{name: {n}, time: {t}, source: {n}.f06, geometry: {n}.bdf}}\n"
            for n, t in (("t060", 60), ("t075", 75), ("t090", 90))
        )
        + "modes: {count: 6}\ngridpoints: {file: ids.txt}\n"
    )
    return tmp_path


def _digests(folder: Path) -> dict:
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir()) if p.is_file()}


@pytest.mark.parametrize(
    "args",
    [
        ("build", "{m}", "-o", "{d}/t060.f06"),
        ("build", "{m}", "-o", "{m}"),
        ("build", "{m}", "-o", "{d}/ids.txt"),
        ("build", "{m}", "-o", "{d}/sub/../t075.bdf"),
        ("build", "{m}", "-o", "{d}/link.h5"),
        ("build", "{m}", "-o", "{d}/hard.h5"),
        ("pick", "{m}", "-o", "{m}", "--random-sets", "5"),
        ("pick", "{m}", "--plot", "{d}/link.png", "--random-sets", "5"),
        ("check", "{d}/t060.f06", "--junit", "{d}/t060.f06"),
        ("check", "--manifest", "{m}", "--junit", "{d}/t090.bdf"),
        ("convert", "{d}/t060.f06", "-o", "{d}/t060.f06"),
    ],
)
def test_an_output_that_is_an_input_is_refused_and_nothing_changes(sample, args):
    (sample / "sub").mkdir()
    os.symlink(sample / "t060.f06", sample / "link.h5")
    os.symlink(sample / "t090.f06", sample / "link.png")  # a plot's name, an input's file
    os.link(sample / "t075.f06", sample / "hard.h5")
    before = _digests(sample)
    res = _run(*(a.format(m=sample / "m.yaml", d=sample) for a in args))
    assert res.exit_code == 2, res.output
    assert "is an input of this command" in res.output
    assert _digests(sample) == before


def test_build_to_stdout_is_refused(sample):
    res = _run("build", sample / "m.yaml", "-o", "-")
    assert res.exit_code == 2 and "binary file" in res.output
    assert not (Path.cwd() / "-").exists()


def test_a_closed_pipe_ends_quietly(sample):
    cmd = [sys.executable, "-m", "lsqi_prep.cli", "convert", str(sample / "t060.f06"), "-o", "-"]
    with subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE) as p:
        p.stdout.readline()
        p.stdout.close()  # as `| head -1` does
        err = p.stderr.read().decode()
        code = p.wait(timeout=60)
    assert err == "" and code == 141


def test_a_broken_pipe_that_is_not_stdout_is_an_internal_error():
    """Only a closed stdout ends quietly: another pipe of the command breaking (a worker's, a
    helper process's) is said, with exit 3."""
    code = (
        "from lsqi_prep.cli._common import guarded\n"
        "@guarded\n"
        "def f():\n"
        "    raise BrokenPipeError(32, 'Broken pipe')\n"
        "f()\n"
    )
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert res.returncode == 3, res
    assert res.stderr.startswith(
        "lsqi-prep: error: internal error: BrokenPipeError: [Errno 32] Broken pipe"
    )


@pytest.fixture(scope="module")
def table(tmp_path_factory):
    out = tmp_path_factory.mktemp("t") / "sample.h5"
    res = _run("build", SAMPLES / "manifest.yaml", "-o", out)
    assert res.exit_code == 0, res.output
    return out


@pytest.mark.parametrize(
    "value, match",
    [
        ("NaN", "expected finite numbers, found NaN"),
        ("Infinity", "expected finite numbers, found Infinity"),
        ("-Infinity", "expected finite numbers, found -Infinity"),
        ("1e400", r'"eta"\[3\]: expected a finite number, found inf'),
        ("true", r'"eta"\[3\]: expected a number, found true'),
        ('"1"', r'"eta"\[3\]: expected a number, found "1"'),
        ("null", r'"eta"\[3\]: expected a number, found null'),
    ],
)
def test_states_must_be_finite_numbers(table, value, match):
    eta = ["0"] * 10
    eta[3] = value
    state = f'{{"eta": [{", ".join(eta)}], "eta_dot": [{", ".join(["0"] * 10)}]}}'
    res = _run("transition", table, "--from", "t060", "--to", "t075", input=state)
    assert res.exit_code == 2
    assert res.output.count("\n") == 1 and "Traceback" not in res.output
    assert re.search(match, res.output), res.output


def test_transition_output_is_strict_json_for_a_zero_state(table):
    state = json.dumps({"eta": [0.0] * 10, "eta_dot": [0.0] * 10})
    res = _run("transition", table, "--from", "t060", "--to", "t075", input=state)
    assert res.exit_code == 0, res.output
    json.loads(res.output, parse_constant=lambda c: pytest.fail(f"bare {c} in JSON"))


def test_inspect_json_says_null_for_an_unknown_mass(tmp_path):
    src = (SAMPLES / "t060.csv").read_text().splitlines()
    head = [i for i, line in enumerate(src) if line.startswith("subcase,")][0]
    rows = [line.split(",") for line in src[head + 1 :] if line]
    for r in rows:
        if r[1] == "3":
            r[3] = "nan"
    f = tmp_path / "nan.csv"
    f.write_text("\n".join(src[: head + 1] + [",".join(r) for r in rows]) + "\n")
    res = _run("inspect", f, "--json")
    assert res.exit_code == 0, res.output
    doc = json.loads(res.output, parse_constant=lambda c: pytest.fail(f"bare {c} in JSON"))
    masses = {r["mode"]: r["generalized_mass"] for r in doc["subcases"][0]["mode_table"]}
    assert masses[3] is None and masses[4] == 1.0


def test_stream_carries_each_line_and_reports_bad_lines_in_place(table):
    from lsqi_prep.runtime import load

    zeros = [0.0] * 10
    good = {"from": "t060", "to": "t075", "eta": [0.01] + zeros[1:], "eta_dot": zeros}
    lines = [
        json.dumps(good),
        "",
        '{"eta": [NaN]}',
        json.dumps({**good, "to": "nope"}),
        json.dumps({**good, "method": "pinv", "energy_retention": [0.5, 0.25]}),
        json.dumps({**good, "colour": "red"}),
        json.dumps({"eta": good["eta"], "eta_dot": zeros}),  # --from/--to defaults
    ]
    res = _run(
        "transition", table, "--stream", "--from", "t120", "--to", "t125", input="\n".join(lines)
    )
    assert res.exit_code == 2
    out = [json.loads(line) for line in res.output.splitlines()]
    assert [o["line"] for o in out] == [1, 3, 4, 5, 6, 7]
    assert "line 3: expected finite numbers, found NaN" in out[1]["error"]
    assert "no model 'nope'" in out[2]["error"]
    assert "unknown key(s) ['colour']" in out[4]["error"]
    tab = load(table)
    want = tab.transition("t060", "t075").apply(good["eta"], zeros)
    assert out[0]["eta"] == want.eta.tolist()
    assert out[0]["diagnostics"]["potential_ratio"] == want.diagnostics.potential_ratio
    assert out[3]["method"] == "pinv" and out[3]["energy_retention"] == [0.5, 0.25]
    assert out[5]["from"] == "t120" and out[5]["to"] == "t125"
    assert out[5]["energy_retention"] == list(tab.planned_retention("t120", "t125"))


@pytest.mark.parametrize(
    "eta, match",
    [
        ([1.0], r"found shapes \(1,\)"),
        (1.0, r"found shapes \(\)"),
        ([[0.0]] * 10, r"found shapes \(10, 1\)"),
        ([0.0] * 9 + [float("nan")], r"eta\[9\] is nan"),
        ([1j] * 10, r"expected real numbers in eta and eta_dot, found complex128 and float64"),
        (["a"] * 10, r"expected real numbers in eta and eta_dot, found str32 and float64"),
    ],
)
def test_apply_refuses_states_of_the_wrong_shape_or_not_finite(table, eta, match):
    from lsqi_prep.errors import SelectionError
    from lsqi_prep.runtime import load

    tr = load(table).transition("t060", "t075")
    with pytest.raises(SelectionError, match=match):
        tr.apply(eta, [0.0] * 10)


def test_apply_refuses_a_state_whose_energy_overflows(table):
    from lsqi_prep.errors import SelectionError
    from lsqi_prep.runtime import load

    tr = load(table).transition("t060", "t075")
    # numpy warns of the overflow in the energy; the state is refused all the same.
    with (
        pytest.warns(RuntimeWarning, match="overflow"),
        pytest.raises(SelectionError, match="overflows"),
    ):
        tr.apply([0.0] * 9 + [1e200], [0.0] * 10)


def test_stream_batches_keep_lines_whole_across_reads():
    import io

    from lsqi_prep.cli.transition import batches

    data = "".join(f'{{"n": {i}, "text": "é{i}"}}\n' for i in range(50)) + '{"last": 1}'
    got = [line for batch in batches(io.BytesIO(data.encode()), size=7) for line in batch]
    assert got == data.split("\n")
    assert [len(b) for b in batches(io.BytesIO(b"a\nb\n"), size=1 << 16)] == [2]


def test_apply_without_diagnostics_gives_the_same_state(table):
    from lsqi_prep.runtime import load

    tab = load(table)
    rng = np.random.default_rng(4)
    for a, b, _ in tab.transitions:
        for method in ("lsqi", "pinv", "zero"):
            tr = tab.transition(a, b, method)
            k = tr.source.n_modes
            eta, eta_dot = rng.standard_normal(k) * 1e-2, rng.standard_normal(k) * 1e-1
            full, lean = tr.apply(eta, eta_dot), tr.apply(eta, eta_dot, diagnostics=False)
            assert lean.diagnostics is None and full.diagnostics is not None
            assert np.array_equal(full.eta, lean.eta) and np.array_equal(full.eta_dot, lean.eta_dot)
