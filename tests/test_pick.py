"""``lsqi-prep pick`` through click's test runner, on the bundled sample set."""

from __future__ import annotations

import importlib.util
import json

import numpy as np
import pytest
from click.testing import CliRunner

from lsqi_prep.build import build_table
from lsqi_prep.cli import main
from lsqi_prep.ids import read_id_file
from lsqi_prep.manifest import load_manifest
from lsqi_prep.runtime import load

from .test_select_build import sample_manifest


def _run(*args):
    return CliRunner().invoke(main, ["pick", *(str(a) for a in args)])


@pytest.fixture(scope="module")
def auto(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("pick")
    return tmp, sample_manifest(tmp, {"method": "auto"})


@pytest.fixture(scope="module")
def doc(auto):
    _, path = auto
    res = _run(path, "--json")
    assert res.exit_code == 0, res.output
    return json.loads(res.output)


def test_json_document(auto, doc):
    _, path = auto
    names = [m.name for m in load_manifest(path).models]
    assert [m["name"] for m in doc["models"]] == names
    assert doc["method"] == "dopt" and doc["random_sets"]["count"] == 1000
    w = doc["worst_cond"]
    assert w["chosen"] <= w["best_random_set"] and w["chosen"] < w["evenly_spaced"]
    assert w["chosen"] == pytest.approx(max(m["cond"] for m in doc["models"]))
    for m in doc["models"]:
        assert m["sigma_min"] > 0 and m["cond"] >= 1
    # Coordinates come from the bulk data: the sample models all have geometry.
    assert all(p["xyz"] is not None and len(p["xyz"]) == 3 for p in doc["points"])
    k = max(m["modes"] for m in doc["models"])
    assert doc["rows"] >= np.ceil(1.5 * k)


def test_text_output(auto, doc):
    _, path = auto
    res = _run(path)
    assert res.exit_code == 0, res.output
    out = res.output
    assert f"chose {len(doc['points'])} points, {doc['rows']} rows" in out
    for m in doc["models"]:
        assert f"  {m['name']:<12}" in out
    assert "best of 1000 random sets" in out and "evenly spaced" in out
    first = doc["points"][0]
    assert f"{first['id']:>8}" in out.splitlines()[3]


def test_options_override_manifest(auto):
    _, path = auto
    res = _run(path, "--json", "--method", "qr", "--count", "9", "--random-sets", "20")
    assert res.exit_code == 0, res.output
    d = json.loads(res.output)
    assert d["method"] == "qr" and len(d["points"]) == 9 and d["random_sets"]["count"] == 20


def test_id_file_round_trips_into_a_manifest(auto, doc):
    tmp, path = auto
    ids_path = tmp / "chosen.txt"
    res = _run(path, "-o", ids_path, "--random-sets", "10")
    assert res.exit_code == 0, res.output
    ids = [p["id"] for p in doc["points"]]
    assert list(read_id_file(ids_path)) == ids
    man = load_manifest(sample_manifest(tmp, {"file": str(ids_path)}, "explicit.yaml"))
    assert list(man.gridpoints.points.ids) == ids
    out = tmp / "explicit.h5"
    build_table(man, out)
    tab = load(out)
    for m in man.models:
        assert tab.model(m.name).point_ids.tolist() == ids


@pytest.mark.skipif(importlib.util.find_spec("matplotlib") is None, reason="no matplotlib")
def test_plot(auto):
    tmp, path = auto
    png = tmp / "pick.png"
    res = _run(path, "--plot", png, "--random-sets", "10")
    assert res.exit_code == 0, res.output
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_plot_without_matplotlib_exits_2(auto, monkeypatch):
    tmp, path = auto
    real = importlib.util.find_spec
    monkeypatch.setattr(
        importlib.util,
        "find_spec",
        lambda name, *a: None if name == "matplotlib" else real(name, *a),
    )
    res = _run(path, "--plot", tmp / "no.png", "-o", tmp / "no.txt")
    assert res.exit_code == 2
    assert "--plot needs matplotlib" in res.output
    assert not (tmp / "no.png").exists() and not (tmp / "no.txt").exists()


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--count", "1"], "fewer than the"),
        (["--cond-below", "1.0"], "max_cond: no selection"),
        (["--count", "5", "--cond-below", "10"], "give --count or --cond-below"),
        (["--method", "best"], "Invalid value for '--method'"),
    ],
)
def test_bad_input_exits_2_with_message_and_no_file(auto, args, message):
    tmp, path = auto
    out = tmp / "bad.txt"
    res = _run(path, "-o", out, *args)
    assert res.exit_code == 2, res.output
    assert message in res.output and "Traceback" not in res.output
    assert not out.exists()


def test_bad_manifest_exits_2(tmp_path):
    path = sample_manifest(tmp_path, {"method": "auto", "count": "ten"})
    res = _run(path)
    assert res.exit_code == 2
    assert "gridpoints.count: expected an integer, found 'ten'" in res.output
    res = _run(tmp_path / "missing.yaml")
    assert res.exit_code == 2 and "lsqi-prep: error:" in res.output


def test_manifest_as_is_picks_from_its_listed_ids():
    from .test_select_build import SAMPLES

    path = SAMPLES / "manifest.yaml"
    res = _run(path, "--json", "--random-sets", "10")
    assert res.exit_code == 0, res.output
    listed = set(load_manifest(path).gridpoints.points.listed())
    assert {p["id"] for p in json.loads(res.output)["points"]} <= listed


def test_runs_as_module_without_traceback(auto):
    # cli imports pick at its end: under python -m the import order must still work.
    import subprocess
    import sys

    _, path = auto
    proc = subprocess.run(
        [sys.executable, "-m", "lsqi_prep.cli", "pick", str(path), "--count", "1"],
        capture_output=True,
        text=True,
    )
    assert proc.returncode == 2, proc.stderr
    assert "lsqi-prep: error: count: 1 points" in proc.stderr and "Traceback" not in proc.stderr


def test_command_line_candidate_options(auto, doc):
    tmp, path = auto
    chosen = [p["id"] for p in doc["points"]]
    pool = tmp / "pool.txt"
    pool.write_text("# pool\n" + ", ".join(str(i) for i in sorted(chosen)))
    res = _run(
        path,
        "--json",
        "--ids-file",
        pool,
        "--count",
        "5",
        "--exclude",
        chosen[1],
        "--force",
        f"{chosen[2]},{chosen[3]}",
        "--random-sets",
        "10",
    )
    assert res.exit_code == 0, res.output
    d = json.loads(res.output)
    ids = [p["id"] for p in d["points"]]
    assert d["candidates"]["count"] == len(chosen) - 1
    assert ids[:2] == [chosen[2], chosen[3]] and chosen[1] not in ids and len(ids) == 5
    xs = [p["xyz"][0] for p in doc["points"]]
    lo, hi = sorted(xs)[2], max(xs)
    res = _run(
        path,
        "--json",
        "--box",
        f"{lo},{hi},-1e9,1e9,-1e9,1e9",
        "--count",
        "5",
        "--random-sets",
        "10",
    )
    assert res.exit_code == 0, res.output
    assert all(lo <= p["xyz"][0] <= hi for p in json.loads(res.output)["points"])
    res = _run(path, "--box", "1,0,0,1,0,1")
    assert res.exit_code == 2 and "expected six numbers" in res.output
