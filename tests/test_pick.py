"""``lsqi-prep pick`` through click's test runner, on the bundled sample set."""

from __future__ import annotations

import importlib.util
import json

import numpy as np
import pytest
import yaml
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
    segs = doc["segments"]
    assert [m["name"] for s in segs for m in s["models"]] == names
    # The sample set stages once: two segments, the second after the separation.
    assert len(segs) == 2 and segs[0]["event"] is None
    ev = segs[1]["event"]
    assert ev["label"] == "separation" and ev["after"] == segs[1]["models"][0]["name"]
    assert ev["leaving"] > 0 and not ev["named"]
    assert doc["random_sets"]["count"] == 1000
    for s in segs:
        assert s["method"] == "dopt" and s["share"] == "segment"
        w = s["worst_cond"]
        assert w["chosen"] <= w["best_random_set"] and w["chosen"] < w["evenly_spaced"]
        assert w["chosen"] == pytest.approx(max(m["cond"] for m in s["models"]))
        for m in s["models"]:
            assert m["sigma_min"] > 0 and m["cond"] >= 1
        # Coordinates come from the bulk data: the sample models all have geometry.
        assert all(p["xyz"] is not None and len(p["xyz"]) == 3 for p in s["points"])
        k = max(m["modes"] for m in s["models"])
        assert s["rows"] >= np.ceil(1.5 * k)
    assert doc["worst_cond"] == pytest.approx(max(s["worst_cond"]["chosen"] for s in segs))
    # The segment after staging chooses among points its source (the last stack model) has.
    assert segs[1]["candidates"]["constrained_by"] == [segs[0]["models"][-1]["name"]]
    assert segs[0]["candidates"]["constrained_by"] == []
    # One list for every model (the points all of them have) is worse for the stack models.
    common = doc["common_points_rule"]
    assert common["worst_cond"] > 10 * doc["worst_cond"]


def test_text_output(auto, doc):
    _, path = auto
    res = _run(path)
    assert res.exit_code == 0, res.output
    out = res.output
    for s in doc["segments"]:
        assert f"segment {s['name']} " in out
        assert f"chose {len(s['points'])} points, {s['rows']} rows" in out
        for m in s["models"]:
            assert f"    {m['name']:<12}" in out
        first = s["points"][0]
        assert any(line.split()[:2] == ["1", str(first["id"])] for line in out.splitlines()), first
    assert "best of 1000 random sets" in out and "evenly spaced" in out
    assert "one list for all models instead" in out
    assert "after separation at" in out


def test_options_override_manifest(auto):
    _, path = auto
    res = _run(path, "--json", "--method", "qr", "--count", "9", "--random-sets", "20")
    assert res.exit_code == 0, res.output
    d = json.loads(res.output)
    assert all(s["method"] == "qr" and len(s["points"]) == 9 for s in d["segments"])
    assert d["random_sets"]["count"] == 20
    res = _run(path, "--json", "--share", "all", "--random-sets", "20")
    (one,) = json.loads(res.output)["segments"]
    assert one["name"] == "all models" and one["share"] == "all"
    assert json.loads(res.output)["common_points_rule"] is None


def test_id_files_round_trip_into_a_manifest(auto, doc):
    tmp, path = auto
    ids_path = tmp / "chosen.txt"
    res = _run(path, "-o", ids_path, "--random-sets", "10")
    assert res.exit_code == 0, res.output
    # One file per segment, named after it, each read back as that segment's list.
    segs = doc["segments"]
    files = [tmp / f"chosen-{s['name']}.txt" for s in segs]
    for f, s in zip(files, segs, strict=True):
        assert list(read_id_file(f)) == [p["id"] for p in s["points"]]
    named = [
        {"name": f"part{i}", "from": s["models"][0]["name"], "gridpoints": {"file": str(f)}}
        for i, (f, s) in enumerate(zip(files, segs, strict=True))
    ]
    data = yaml.safe_load(path.read_text())
    data["segments"] = named
    explicit = tmp / "explicit.yaml"
    explicit.write_text(yaml.safe_dump(data, sort_keys=False))
    man = load_manifest(explicit)
    out = tmp / "explicit.h5"
    build_table(man, out)
    tab = load(out)
    for s in segs:
        ids = [p["id"] for p in s["points"]]
        for m in s["models"]:
            assert tab.model(m["name"]).point_ids.tolist() == ids
    # The last model before staging carries the rows its target fits on as transfer rows.
    before, after = segs[0]["models"][-1]["name"], segs[1]["models"][0]["name"]
    src, dst = tab.model(before), tab.model(after)
    have = {tuple(r) for r in src.dofs.tolist()} | {tuple(r) for r in src.transfer_dofs.tolist()}
    assert {tuple(r) for r in dst.dofs.tolist()} <= have
    assert not {tuple(r) for r in src.transfer_dofs.tolist()} & {
        tuple(r) for r in src.dofs.tolist()
    }
    tab.transition(before, after).apply(np.ones(src.n_modes) * 1e-3, np.zeros(src.n_modes))


@pytest.mark.skipif(importlib.util.find_spec("matplotlib") is None, reason="no matplotlib")
def test_plot(auto, doc):
    tmp, path = auto
    png = tmp / "pick.png"
    res = _run(path, "--plot", png, "--random-sets", "10")
    assert res.exit_code == 0, res.output
    for s in doc["segments"]:
        assert (tmp / f"pick-{s['name']}.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_a_plot_not_named_png_is_refused_before_any_work(auto):
    tmp, path = auto
    res = _run(path, "--plot", tmp / "svg-plot.svg", "-o", tmp / "svg-ids.txt")
    assert res.exit_code == 2, res.output
    assert "--plot: expected a file name ending in .png (the plot is a PNG)" in res.output
    assert not list(tmp.glob("svg-*"))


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
    assert not list(tmp.glob("no*"))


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
    assert not list(tmp.glob("bad*"))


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
    for s in json.loads(res.output)["segments"]:
        assert {p["id"] for p in s["points"]} <= listed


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
    assert "lsqi-prep: error: gridpoints (" in proc.stderr and "count: 1 points" in proc.stderr
    assert "Traceback" not in proc.stderr


def test_command_line_candidate_options(auto):
    tmp, path = auto
    res = _run(path, "--json", "--share", "all", "--random-sets", "10")
    (one,) = json.loads(res.output)["segments"]
    chosen = [p["id"] for p in one["points"]]
    pool = tmp / "pool.txt"
    pool.write_text("# pool\n" + ", ".join(str(i) for i in sorted(chosen)))
    res = _run(
        path,
        "--json",
        "--share",
        "all",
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
    (d,) = json.loads(res.output)["segments"]
    ids = [p["id"] for p in d["points"]]
    assert d["candidates"]["count"] == len(chosen) - 1
    assert ids[:2] == [chosen[2], chosen[3]] and chosen[1] not in ids and len(ids) == 5
    xs = [p["xyz"][0] for p in one["points"]]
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
    for s in json.loads(res.output)["segments"]:
        assert all(lo <= p["xyz"][0] <= hi for p in s["points"])
    res = _run(path, "--box", "1,0,0,1,0,1")
    assert res.exit_code == 2 and "expected six numbers" in res.output
