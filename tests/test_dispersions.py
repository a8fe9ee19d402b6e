"""Dispersed sets: the manifest's dispersions, the batch on every engine, resume, failures,
joint gridpoints, the runtime's set, the check's dispersion view."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import time
from concurrent.futures.process import BrokenProcessPool
from pathlib import Path

import h5py
import numpy as np
import pytest
from click.testing import CliRunner

from lsqi_prep import load, runtime
from lsqi_prep.build import build_table
from lsqi_prep.check import run_checks
from lsqi_prep.check.config import load_config
from lsqi_prep.check.modelset import ModelInput, energy_forecast
from lsqi_prep.cli import main
from lsqi_prep.dispersions import batch, tasks
from lsqi_prep.dispersions.batch import build_set, joint_gridpoints
from lsqi_prep.dispersions.engines import ProcessEngine, SerialEngine
from lsqi_prep.dispersions.tasks import Settings
from lsqi_prep.errors import ManifestError
from lsqi_prep.load import load_models
from lsqi_prep.manifest import load_manifest
from lsqi_prep.modeset import file_sha256
from lsqi_prep.readers import read_file
from lsqi_prep.samples import dispersed, nastran

TIMES = (60.0, 75.0, 120.0, 125.0)
SETTINGS = Settings(created_utc="2024-01-01T00:00:00Z", blas_threads=1)


@pytest.fixture(scope="module")
def sample(tmp_path_factory):
    d = tmp_path_factory.mktemp("dispersed")
    dispersed.generate_dispersions(d, 3, times=TIMES)
    return d


@pytest.fixture(scope="module")
def serial(sample, tmp_path_factory):
    out = tmp_path_factory.mktemp("serial")
    summary = build_set(
        load_manifest(sample / "manifest.yaml"), out, SerialEngine(), settings=SETTINGS
    )
    return out, summary


def _manifest(tmp_path, text: str) -> Path:
    p = tmp_path / "m.yaml"
    p.write_text(text)
    return p


BASE = """format: lsqi-prep-manifest/1
{dispersions}
models:
  - {{name: a, time: 0.0, source: "{source}"}}
gridpoints: [101]
"""


# ------------------------------------------------------------------ manifest
@pytest.mark.parametrize(
    ("block", "ids", "nominal"),
    [
        ("dispersions: {ids: [3, 1, 2]}", (3, 1, 2), 3),
        ("dispersions: {range: [1, 4]}", (1, 2, 3, 4), 1),
        ("dispersions: {range: [1, 3], nominal: 0}", (0, 1, 2, 3), 0),
        ("dispersions: {ids: [a, b], nominal: b}", ("b", "a"), "b"),
    ],
)
def test_dispersion_ids(tmp_path, block, ids, nominal):
    (tmp_path / "x.f06").write_text("")
    man = load_manifest(_manifest(tmp_path, BASE.format(dispersions=block, source="x.f06")))
    assert man.dispersions.ids == ids and man.dispersions.nominal == nominal


def test_dispersion_id_file_and_templates(tmp_path):
    (tmp_path / "ids.txt").write_text("# the set\n7\n 9  # a comment\n\n12\n")
    for i in (7, 9):
        (tmp_path / f"d{i:03d}.f06").write_text("")
    block = "dispersions: {file: ids.txt, table: 'run-{dispersion:02d}.h5'}"
    man = load_manifest(
        _manifest(tmp_path, BASE.format(dispersions=block, source="d{dispersion:03d}.f06"))
    )
    assert man.dispersions.ids == (7, 9, 12)
    assert man.dispersions.table_name(9) == "run-09.h5"
    one = man.for_dispersion(9)
    assert one.models[0].source == (tmp_path / "d009.f06").absolute()
    assert one.dispersion == 9 and one.build_parameters()["dispersion"] == 9
    with pytest.raises(
        ManifestError,
        match=r"m.yaml, line 4: models\[0\].source: expected an existing file, found no file at .*d012.f06",
    ):
        man.for_dispersion(12)
    with pytest.raises(ManifestError, match="13 is not one of the set's ids"):
        man.for_dispersion(13)


@pytest.mark.parametrize(
    ("block", "source", "message"),
    [
        (
            "",
            "d{dispersion}.f06",
            r"line 4: models\[0\].source: 'd\{dispersion\}.f06' uses \{dispersion\}, but the manifest has no 'dispersions'",
        ),
        (
            "dispersions: {ids: [1], range: [1, 2]}",
            "x.f06",
            r"line 2: dispersions: expected one of ids, range or file, found \['ids', 'range'\]",
        ),
        (
            "dispersions: {range: [3, 1]}",
            "x.f06",
            r"line 2: dispersions.range: expected first <= last",
        ),
        ("dispersions: {ids: [1, 1]}", "x.f06", "dispersion id 1 given twice"),
        (
            "dispersions: {ids: [1, 'a b']}",
            "x.f06",
            r"dispersions.ids\[1\]: expected a dispersion id",
        ),
        ("dispersions: {ids: [a], other: 1}", "x.f06", "other"),
        (
            "dispersions: {ids: [a]}",
            "d{dispersion:03d}.f06",
            r"models\[0\].source: expected a path with \{dispersion\} .*'a'",
        ),
        (
            "dispersions: {ids: [1]}",
            "d{disp}.f06",
            r"found 'd\{disp\}.f06': unknown field \{disp\} \(the one field is \{dispersion\}\)",
        ),
        ("dispersions: {ids: [1]}", "d{}.f06", r"a field without a name \(write \{dispersion\}\)"),
        ("dispersions: {ids: [1]}", "d{dispersion.f06", "expected '}' before end of string"),
        (
            "dispersions: {ids: [1, x2], table: 'd{dispersion:03d}.h5'}",
            "x.f06",
            r"table of dispersion 'x2': a format spec that does not fit dispersion 'x2' \(a str\)",
        ),
        (
            "dispersions: {ids: [1, 2], table: same.h5}",
            "x.f06",
            "dispersions 1 and 2 both get table 'same.h5'",
        ),
        (
            "dispersions: {ids: [1], table: ../up.h5}",
            "x.f06",
            "expected a relative name ending in .h5",
        ),
        ("dispersions: {ids: [1], gridpoints: some}", "x.f06", "expected 'joint' or 'each'"),
    ],
)
def test_dispersion_errors(tmp_path, block, source, message):
    (tmp_path / "x.f06").write_text("")
    with pytest.raises(ManifestError, match=message):
        load_manifest(_manifest(tmp_path, BASE.format(dispersions=block, source=source)))


# ------------------------------------------------------------------ the batch
def test_every_dispersion_built_and_indexed(sample, serial):
    out, summary = serial
    doc = json.loads((out / "index.json").read_text())
    assert [e["id"] for e in doc["dispersions"]] == [0, 1, 2, 3]
    assert doc["nominal"] == 0 and doc["summary"] == {"ok": 4, "failed": 0}
    for e in doc["dispersions"]:
        table = out / e["table"]
        assert e["status"] == "ok" and e["message"] is None
        assert e["table"] == f"d{e['id']:03d}.h5"
        assert e["sha256"] == file_sha256(table)
        want = {str((sample / f"d{e['id']:03d}" / f"t{int(t):03d}.f06").absolute()) for t in TIMES}
        want |= {str((sample / f"t{int(t):03d}.bdf").absolute()) for t in TIMES}
        assert set(e["inputs"]) == want
        assert all(v == file_sha256(k) for k, v in e["inputs"].items())
    # The dispersions differ (each is its own FEM) and each table says which one it is.
    tables = runtime.load_set(out)
    f = [tables[d].model("t060").frequencies_hz for d in tables.ids]
    assert all(not np.array_equal(f[0], g) for g in f[1:])
    with h5py.File(out / "d002.h5") as f:
        assert json.loads(f.attrs["build_parameters"])["dispersion"] == 2


def test_pool_gives_the_same_bytes(sample, serial, tmp_path):
    out, _ = serial
    engine = ProcessEngine(2)
    try:
        build_set(load_manifest(sample / "manifest.yaml"), tmp_path, engine, settings=SETTINGS)
    finally:
        engine.close()
    for name in ["index.json"] + [f"d{i:03d}.h5" for i in range(4)]:
        assert (tmp_path / name).read_bytes() == (out / name).read_bytes(), name


def test_a_coordinator_with_the_manifests_points_imports_none_of_the_build(sample, tmp_path):
    # The workers build; the command itself only expands the manifest and collects results.
    code = (
        "import atexit, sys\n"
        "atexit.register(lambda: print(sorted(m for m in ('scipy', 'h5py') if m in sys.modules)))\n"
        "from lsqi_prep.cli import main\n"
        f"sys.argv = ['lsqi-prep', 'build', {str(sample / 'manifest.yaml')!r}, '-o', "
        f"{str(tmp_path / 'out')!r}, '--quiet', '--jobs', '2']\n"
        "main()\n"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip().splitlines()[-1] == "[]"
    assert json.loads((tmp_path / "out" / "index.json").read_text())["summary"]["failed"] == 0


def _dies_on_two(n: int) -> int:
    if n == 2:
        os._exit(3)  # as a worker killed by the system would end
    return 10 * n


def test_a_worker_that_dies_fails_its_task_only():
    engine = ProcessEngine(2)
    try:
        got = dict(engine.map(_dies_on_two, range(7), lost=lambda task, message: message))
        assert {t: r for t, r in got.items() if t != 2} == {t: 10 * t for t in range(7) if t != 2}
        assert "worker process died" in got[2]
        (note,) = engine.notes()  # the user hears of it even when every task came through
        assert note.startswith("a worker process died 2 time(s)")  # 2, again alone
        # The pool that replaced the broken one runs on.
        assert dict(engine.map(_dies_on_two, [5, 6])) == {5: 50, 6: 60}
        with pytest.raises(BrokenProcessPool):  # nobody to tell: the engine raises
            list(engine.map(_dies_on_two, [1, 2, 3]))
    finally:
        engine.close()


def _dies_on_two_late(n: int) -> int:
    if n == 2:
        time.sleep(0.3)
        os._exit(3)
    return 10 * n


def _slow_square(n: int) -> int:
    time.sleep(0.5)
    return n * n


def test_pool_workers_leave_ctrl_c_to_the_coordinator():
    """A terminal's Ctrl-C reaches the whole process group: the workers ignore it, so that the
    coordinator decides (drain: the running tasks finish and are recorded)."""
    import signal

    engine = ProcessEngine(2)
    try:
        futures = [engine._pool.submit(_slow_square, n) for n in (3, 4)]
        time.sleep(0.2)
        pids = [p.pid for p in engine._pool._processes.values()]
        assert len(pids) == 2
        for pid in pids:
            os.kill(pid, signal.SIGINT)
        assert [f.result(timeout=30) for f in futures] == [9, 16]
    finally:
        engine.close()


def test_a_worker_that_dies_while_results_are_taken_fails_its_task_only():
    # The pool breaks while the caller holds the first result: the next submit finds it broken.
    engine = ProcessEngine(2)
    got = {}
    try:
        for task, result in engine.map(_dies_on_two_late, range(8), lost=lambda t, m: m):
            if not got:
                time.sleep(1.5)
            got[task] = result
    finally:
        engine.close()
    assert {t: r for t, r in got.items() if t != 2} == {t: 10 * t for t in range(8) if t != 2}
    assert "worker process died" in got[2]


class _LosesTwo(SerialEngine):
    """Dispersion 2's worker dies; the batch records it and builds the others."""

    def map(self, fn, tasks, lost=None):
        for task in tasks:
            yield task, (lost(task, "died") if task.dispersion == 2 else fn(task))


def test_a_dispersion_whose_worker_died_is_failed_in_the_index(sample, tmp_path):
    summary = build_set(
        load_manifest(sample / "manifest.yaml"), tmp_path, _LosesTwo(), settings=SETTINGS
    )
    entries = {e["id"]: e for e in json.loads(summary.index.read_text())["dispersions"]}
    assert entries[2]["status"] == "failed" and entries[2]["message"] == "died"
    assert [entries[d]["status"] for d in (0, 1, 3)] == ["ok", "ok", "ok"]


def _datasets(path):
    out = {}

    def visit(name, obj):
        if isinstance(obj, h5py.Dataset):
            out[name] = obj[()].tobytes() if obj.shape != () else bytes(obj[()])
        for k, v in obj.attrs.items():
            out[f"{name}@{k}"] = np.asarray(v).tobytes()

    with h5py.File(path, "r") as f:
        for k, v in f.attrs.items():
            out[f"@{k}"] = np.asarray(v).tobytes()
        f.visititems(visit)
    return out


def test_the_same_as_building_the_dispersion_alone(sample, serial, tmp_path, monkeypatch):
    """A hand-written manifest of dispersion 2 gives the same datasets, bit for bit, but for
    the manifest's own text and digest (and its path and the dispersion id in the parameters)."""
    out, _ = serial
    text = (sample / "manifest.yaml").read_text()
    # (a comment where the dispersions were, so the models keep their line numbers)
    text = "\n".join(
        "# one dispersion" if l.startswith("dispersions:") else l for l in text.splitlines()
    )
    text = text.replace("d{dispersion:03d}/", str(sample / "d002") + "/")
    text = text.replace("geometry: t", f"geometry: {sample}/t")
    single = tmp_path / "single.yaml"
    single.write_text(text + "\n")
    monkeypatch.setenv("SOURCE_DATE_EPOCH", "1704067200")  # 2024-01-01T00:00:00Z
    build_table(load_manifest(single), tmp_path / "alone.h5")
    alone, batch = _datasets(tmp_path / "alone.h5"), _datasets(out / "d002.h5")
    assert alone.keys() == batch.keys()
    own = {"provenance/manifest_text", "provenance@manifest_sha256", "@build_parameters"}
    differ = {k for k in alone if alone[k] != batch[k]}
    assert differ == own
    p_alone, p_batch = (json.loads(d["@build_parameters"]) for d in (alone, batch))
    for p in (p_alone, p_batch):
        for key in ("manifest", "manifest_sha256", "dispersion"):
            p.pop(key, None)
    assert p_alone == p_batch


def test_a_broken_model_fails_its_dispersion_only(sample, tmp_path):
    broken = tmp_path / "set"
    shutil.copytree(sample, broken)
    f06 = broken / "d002" / "t075.f06"
    f06.write_text(f06.read_text()[:5000])
    r = CliRunner().invoke(
        main, ["build", str(broken / "manifest.yaml"), "-o", str(tmp_path / "out"), "-j", "1", "-q"]
    )
    assert r.exit_code == 1, r.output
    doc = json.loads((tmp_path / "out" / "index.json").read_text())
    status = {e["id"]: e["status"] for e in doc["dispersions"]}
    assert status == {0: "ok", 1: "ok", 2: "failed", 3: "ok"}
    e = doc["dispersions"][2]
    assert "t075.f06" in e["message"] and e["sha256"] is None
    assert not (tmp_path / "out" / "d002.h5").exists()
    failed = [line for line in r.output.splitlines() if line.strip().startswith("failed:")]
    assert len(failed) == 1 and failed[0].startswith("  failed: dispersion 2: ")
    assert "3 ok" in r.output and "1 failed" in r.output


def test_a_folder_keeps_no_table_that_is_not_its_index(sample, tmp_path):
    """A dispersion that fails now loses its earlier table; tables of ids the set no longer
    has are removed when the earlier index is of this manifest and they are as it recorded,
    and named (left) otherwise."""
    work = tmp_path / "set"
    shutil.copytree(sample, work)
    out = tmp_path / "out"
    man = load_manifest(work / "manifest.yaml")
    build_set(man, out, SerialEngine(), settings=SETTINGS)
    assert {p.name for p in out.glob("*.h5")} == {f"d{d:03d}.h5" for d in range(4)}
    f06 = work / "d002" / "t075.f06"
    good = f06.read_text()
    f06.write_text(good[:5000])
    s = build_set(man, out, SerialEngine(), resume=True, settings=SETTINGS)
    assert [r.status for r in s.results] == ["ok", "ok", "failed", "ok"]
    assert not (out / "d002.h5").exists() and s.notes == ()
    f06.write_text(good)
    build_set(man, out, SerialEngine(), settings=SETTINGS)
    # Fewer ids: the tables of the two left out go, and the summary says so.
    text = (work / "manifest.yaml").read_text()
    assert "range: [0, 3]" in text
    (work / "manifest.yaml").write_text(text.replace("range: [0, 3]", "range: [0, 1]"))
    (out / "d003.h5").write_bytes((out / "d003.h5").read_bytes() + b"x")  # changed since
    s = build_set(load_manifest(work / "manifest.yaml"), out, SerialEngine(), settings=SETTINGS)
    assert {p.name for p in out.glob("*.h5")} == {"d000.h5", "d001.h5", "d003.h5"}
    assert s.notes == (
        "removed 1 table(s) of the earlier build that this set no longer has: d002.h5",
        f"{out} still holds 1 table(s) of the earlier index that are not in this set's index "
        "and were changed since: d003.h5",
    )
    # Another manifest's build into the folder removes nothing of the one before.
    other = tmp_path / "other.yaml"
    other.write_text((work / "manifest.yaml").read_text().replace("range: [0, 1]", "ids: [0]"))
    other.write_text(
        other.read_text().replace("d{dispersion:03d}/", f"{work}/d{{dispersion:03d}}/")
    )
    other.write_text(other.read_text().replace("geometry: t", f"geometry: {work}/t"))
    s = build_set(load_manifest(other), out, SerialEngine(), settings=SETTINGS)
    assert (out / "d001.h5").is_file()
    assert s.notes == (
        f"{out} still holds 1 table(s) of the earlier index that are not in this set's index "
        "and are of another manifest's build: d001.h5",
    )


def test_an_output_folder_that_cannot_take_the_index_is_refused_before_any_work(sample, tmp_path):
    out = tmp_path / "out"
    (out / "index.json").mkdir(parents=True)
    r = CliRunner().invoke(
        main, ["build", str(sample / "manifest.yaml"), "-o", str(out), "-j", "1", "-q"]
    )
    assert r.exit_code == 2 and "index.json: expected the index file (or none), found a folder" in (
        r.output
    )
    assert sorted(p.name for p in out.iterdir()) == ["index.json"]
    # A second build of one folder at the same time is refused before any work.
    (out / "index.json").rmdir()
    holder = subprocess.Popen(
        [
            sys.executable,
            "-c",
            "import sys, time; from lsqi_prep.atomic import output_lock\n"
            "with output_lock(sys.argv[1]):\n print('held', flush=True); time.sleep(60)",
            str(out / "index.json"),
        ],
        stdout=subprocess.PIPE,
        text=True,
    )
    try:
        assert holder.stdout.readline() == "held\n"
        r = CliRunner().invoke(
            main, ["build", str(sample / "manifest.yaml"), "-o", str(out), "-j", "1", "-q"]
        )
        assert r.exit_code == 2 and "is being written by another process" in r.output, r.output
        assert [p.name for p in out.iterdir()] == [".index.json.lock"]
    finally:
        holder.kill()
        holder.wait()
        holder.stdout.close()


def test_resume_over_an_index_it_cannot_read_says_so(sample, tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    (out / "index.json").write_text("{not json")
    s = build_set(
        load_manifest(sample / "manifest.yaml"), out, SerialEngine(), resume=True, settings=SETTINGS
    )
    assert s.skipped == 0 and s.notes == (
        f"--resume: {out / 'index.json'} cannot be read: nothing was kept",
    )


def test_resume_keeps_what_is_unchanged(sample, serial, tmp_path):
    work = tmp_path / "set"
    shutil.copytree(sample, work)
    out = tmp_path / "out"
    man = load_manifest(work / "manifest.yaml")
    build_set(man, out, SerialEngine(), settings=SETTINGS)
    first = {i: (out / f"d{i:03d}.h5").read_bytes() for i in range(4)}
    again = build_set(man, out, SerialEngine(), resume=True, settings=SETTINGS)
    assert again.skipped == 4
    # An input that changes (a dispersion refitted) is rebuilt; so is a table that was damaged.
    src = work / "d001" / "t060.f06"
    src.write_text(src.read_text().replace("DISPERSION 1", "DISPERSION 1 (rerun)"))
    (out / "d003.h5").write_bytes(first[3][:-100])
    third = build_set(man, out, SerialEngine(), resume=True, settings=SETTINGS)
    assert [r.skipped for r in third.results] == [True, False, True, False]
    assert (out / "d003.h5").read_bytes() == first[3]
    r = CliRunner().invoke(
        main, ["build", str(work / "manifest.yaml"), "-o", str(out), "--resume", "-j", "1", "-q"]
    )
    assert r.exit_code == 0 and "4 ok (4 kept from an earlier build)" in r.output
    assert "  gridpoints: the manifest's, the same in every dispersion" in r.output
    # Without --resume everything is built again, to the same bytes.
    fourth = build_set(man, out, SerialEngine(), settings=SETTINGS)
    assert fourth.skipped == 0 and (out / "d003.h5").read_bytes() == first[3]


def test_resume_validates_only_tables_another_version_wrote(sample, tmp_path, monkeypatch):
    """A kept table whose bytes are the ones this version wrote (by digest) is not validated
    again (the same bytes give the same findings); one of another version is."""
    import lsqi_prep.table as table_module

    out = tmp_path / "out"
    man = load_manifest(sample / "manifest.yaml")
    build_set(man, out, SerialEngine(), settings=SETTINGS)
    validated = []
    real = table_module.validate_table
    monkeypatch.setattr(
        table_module, "validate_table", lambda p: validated.append(Path(p).name) or real(p)
    )
    assert build_set(man, out, SerialEngine(), resume=True, settings=SETTINGS).skipped == 4
    assert validated == []
    doc = json.loads((out / "index.json").read_text())
    (out / "index.json").write_text(json.dumps({**doc, "tool_version": "0.0.1"}))
    assert build_set(man, out, SerialEngine(), resume=True, settings=SETTINGS).skipped == 4
    assert validated == [f"d{d:03d}.h5" for d in range(4)]


def _auto(sample, tmp_path, extra: str) -> Path:
    text = (sample / "manifest.yaml").read_text()
    text = text.replace("d{dispersion:03d}/", str(sample) + "/d{dispersion:03d}/")
    text = text.replace("geometry: t", f"geometry: {sample}/t")
    text = text.replace("table: ", extra + "table: ")
    lines = [
        "gridpoints: {method: auto, ranges: [[125, 155]], count: 14}"
        if l.startswith("gridpoints:")
        else l
        for l in text.splitlines()
    ]
    p = tmp_path / "auto.yaml"
    p.write_text("\n".join(lines) + "\n")
    return p


def test_joint_gridpoints_one_set_for_all(sample, tmp_path):
    man = load_manifest(_auto(sample, tmp_path, ""))
    s = build_set(man, tmp_path / "out", SerialEngine(), settings=SETTINGS)
    g = s.gridpoints
    assert g["selection"] == "joint" and g["over"] == [0, 1, 2, 3] and len(g["ids"]) == 14
    assert set(g["cond"]) == {f"{d}/t{int(t):03d}" for d in range(4) for t in TIMES}
    assert g["worst_cond"] == max(g["cond"].values())
    index = json.loads((tmp_path / "out" / "index.json").read_text())
    assert index["gridpoints"]["ids"] == g["ids"]
    for d in range(4):
        table = runtime.load(tmp_path / "out" / f"d{d:03d}.h5")
        for name in table.models:
            m = table.model(name)
            assert m.point_ids.tolist() == sorted(g["ids"]) or set(m.point_ids.tolist()) == set(
                g["ids"]
            )
            info = m.provenance["build_info"]
            assert info["gridpoint_ids"] == g["ids"] and info["gridpoint_joint_over"] == [
                0,
                1,
                2,
                3,
            ]


def test_joint_selection_reads_candidate_rows_and_chooses_as_over_whole_models(
    sample, tmp_path, monkeypatch
):
    man = load_manifest(_auto(sample, tmp_path, ""))
    models, points = tasks.selection_models(tasks.DispersionTask(man, 1, "", None, "", SETTINGS))
    whole = load_models(man.for_dispersion(1))
    assert [p.tolist() for p in points] == [pm.modes.point_ids.tolist() for pm in whole]
    for pm, full in zip(models, whole, strict=True):
        rows = pm.modes.dofs
        assert set(rows[:, 1].tolist()) == set(man.components)
        assert rows[:, 0].min() >= 125 and rows[:, 0].max() <= 155
        assert pm.modes.shapes.size < full.modes.shapes.size / 2
        np.testing.assert_array_equal(pm.modes.shapes, full.modes.restrict(rows).shapes)
    # The same choice as over the whole models.
    chosen, figures, _ = joint_gridpoints(man, SerialEngine(), SETTINGS)
    monkeypatch.setattr(load, "fit_rows", lambda man, pm: pm)
    assert joint_gridpoints(man, SerialEngine(), SETTINGS) == (chosen, figures, {})


def test_joint_gridpoints_over_a_sample_and_per_dispersion(sample, tmp_path):
    man = load_manifest(_auto(sample, tmp_path, "sample: 1, "))
    assert man.dispersions.selection_sample() == (0, 1)
    s = build_set(man, tmp_path / "a", SerialEngine(), settings=SETTINGS)
    assert s.gridpoints["over"] == [0, 1]
    each = load_manifest(_auto(sample, tmp_path, "gridpoints: each, "))
    s = build_set(each, tmp_path / "b", SerialEngine(), settings=SETTINGS)
    assert s.gridpoints["selection"] == "each"
    assert all(r.gridpoints is not None and r.gridpoints["cond"] for r in s.results)


def test_resume_keeps_a_joint_choice_whose_sample_is_unchanged(sample, tmp_path, monkeypatch):
    work = tmp_path / "set"
    shutil.copytree(sample, work)
    man = load_manifest(_auto(work, tmp_path, ""))
    out = tmp_path / "out"
    first = build_set(man, out, SerialEngine(), settings=SETTINGS)
    index_bytes = (out / "index.json").read_bytes()
    tables = {d: (out / f"d{d:03d}.h5").read_bytes() for d in range(4)}
    assert not first.gridpoints_kept

    def choose_again(*args, **kwargs):
        raise AssertionError("the joint choice was made again")

    with monkeypatch.context() as m:
        m.setattr(batch, "joint_gridpoints", choose_again)
        # All kept, to the byte of the index; a lost table is built again at the kept choice,
        # to the bytes of the first build (the choice read back from index.json is the same).
        calls, progress = _recorder()
        hashed = []
        m.setattr(tasks, "file_sha256", lambda p: hashed.append(str(p)) or file_sha256(p))
        again = build_set(
            man, out, SerialEngine(), resume=True, progress=progress, settings=SETTINGS
        )
        assert again.gridpoints_kept and again.skipped == 4
        assert [c[:3] for c in calls] == [("compare", i, 4) for i in range(1, 5)] + [
            ("build", i, 4) for i in range(1, 5)
        ]
        # Each dispersion's inputs are hashed once (to compare the sample), each table once.
        inputs = [k for d in json.loads(index_bytes)["dispersions"] for k in d["inputs"]]
        assert sorted(h for h in hashed if not h.endswith(".h5")) == sorted(inputs)
        assert len([h for h in hashed if h.endswith(".h5")]) == 4
        assert (out / "index.json").read_bytes() == index_bytes
        (out / "d002.h5").unlink()
        third = build_set(man, out, SerialEngine(), resume=True, settings=SETTINGS)
        assert [r.skipped for r in third.results] == [True, True, False, True]
        assert (out / "d002.h5").read_bytes() == tables[2]
        assert (out / "index.json").read_bytes() == index_bytes
        r = CliRunner().invoke(
            main, ["build", str(man.path), "-o", str(out), "--resume", "-j", "1", "-q"]
        )
        assert r.exit_code == 0, r.output
        assert "gridpoints: the earlier build's joint choice, kept" in r.output

    # What the choice depends on changes: it is made again.
    calls = []

    def counted(*args, **kwargs):
        calls.append(1)
        return joint_gridpoints(*args, **kwargs)

    monkeypatch.setattr(batch, "joint_gridpoints", counted)
    doc = json.loads(index_bytes)
    for name, edit in [
        ("another version", lambda d: d.update(tool_version="0.0.0")),
        (
            "a choice that is not the digest's",
            lambda d: d["gridpoints"]["chosen"]["points"].update({"t060": [101]}),
        ),
        ("no choice recorded", lambda d: d["gridpoints"].pop("chosen")),
        ("another sample", lambda d: d["gridpoints"].update(over=[0, 1])),
    ]:
        changed = json.loads(index_bytes)
        edit(changed)
        (out / "index.json").write_text(json.dumps(changed))
        calls.clear()
        s = build_set(man, out, SerialEngine(), resume=True, settings=SETTINGS)
        # Made again over unchanged models, the choice is the same: every table is kept.
        assert calls and not s.gridpoints_kept and s.skipped == 4, name
    assert doc["gridpoints"]["chosen"]["points"]["t060"] == doc["gridpoints"]["ids"]
    src = work / "d003" / "t125.f06"
    src.write_text(src.read_text().replace("DISPERSION 3", "DISPERSION 3 (rerun)"))
    calls.clear()
    s = build_set(man, out, SerialEngine(), resume=True, settings=SETTINGS)
    assert calls and not s.gridpoints_kept
    assert [r.skipped for r in s.results] == [True, True, True, False]


def test_runtime_opens_a_set(serial):
    out, _ = serial
    for s in (runtime.load_set(out), runtime.load(out / "index.json"), runtime.load(out)):
        assert s.ids == [0, 1, 2, 3] and s.nominal == 0 and s.ok == [0, 1, 2, 3]
        t = s.table(1)
        assert t.models == ["t060", "t075", "t120", "t125"]
        tr = t.transition("t060", "t075")
        res = tr.apply(np.r_[0.01, np.zeros(9)], np.zeros(10))
        assert res.diagnostics.potential_ratio <= 1 + 1e-9
    with pytest.raises(Exception, match="no dispersion 9 in the set"):
        s.table(9)


def test_cli_single_table_refuses_batch_options(tmp_path):
    root = Path(__file__).resolve().parents[1] / "sample_fems" / "manifest.yaml"
    r = CliRunner().invoke(main, ["build", str(root), "-o", str(tmp_path / "t.h5"), "--jobs", "2"])
    assert r.exit_code == 2 and "--jobs: only for a manifest with 'dispersions'" in r.output
    assert not (tmp_path / "t.h5").exists()


# ------------------------------------------------------------------ the check's view
def test_check_view_spread_and_forecasts(sample):
    report = run_checks(manifest=sample / "manifest.yaml")
    codes = [f.code for f in report.findings]
    spread = [f for f in report.findings if f.code == "MD001-spread"]
    assert len(spread) == len(TIMES) * 10
    assert all(0 < f.value < 0.05 for f in spread)  # mass +-5 %, stiffness +-3 %
    assert codes.count("MD006-energy") == len(TIMES) - 1
    assert "MD002-swapped" not in codes and "MD007-failed" not in codes
    assert report.dispersions.dispersions == [1, 2, 3]
    assert report.dispersions.gridpoints is None  # the manifest's own points


def test_check_view_forecasts_at_the_points_a_build_chooses_jointly(sample, tmp_path, monkeypatch):
    # The view reads each file once: the selection's sample first, its candidate rows kept
    # until the points are chosen, then the rest; the points are the build's.
    from lsqi_prep.check import dispersions as view_module

    plans = []
    real = view_module.plan_fit

    def plan_fit(man, prepared, segments, given=None):
        plans.append(given)
        return real(man, prepared, segments, given=given)

    monkeypatch.setattr(view_module, "plan_fit", plan_fit)
    for extra, over in (("", [0, 1, 2, 3]), ("sample: 1, ", [0, 1])):
        path = _auto(sample, tmp_path, extra)
        plans.clear()
        report = run_checks(manifest=path)
        view = report.dispersions
        built = build_set(
            load_manifest(path), tmp_path / f"built{len(over)}", SerialEngine(), settings=SETTINGS
        )
        assert view.gridpoints["over"] == built.gridpoints["over"] == over
        assert view.gridpoints["ids"] == built.gridpoints["ids"]
        assert view.gridpoints["groups"] == built.gridpoints["groups"]
        # Every dispersion's forecast was planned at those points, the models' own lists.
        assert len(plans) == 4
        for given in plans:
            points, _ = given
            for g in built.gridpoints["groups"]:
                assert all(points[m] == g["ids"] for m in g["models"])
        energy = [f for f in report.findings if f.code == "MD006-energy"]
        assert len(energy) == len(TIMES) - 1
        # Every dispersion forecast, the sample's once the points were chosen.
        assert all("over 4 dispersion(s)" in f.message for f in energy)
        assert view.dispersions == [1, 2, 3]
        # And the forecasts are those of the built tables' models.
        cfg, man = load_config(), load_manifest(path)
        tables = [runtime.load(tmp_path / f"built{len(over)}" / f"d{d:03d}.h5") for d in range(4)]
        modes = [
            {pm.spec.name: pm.modes for pm in load_models(man.for_dispersion(d))} for d in range(4)
        ]
        for (a, b), worst in view.forecasts.items():
            values = []
            for table, ms in zip(tables, modes, strict=True):
                src, dst = table.model(a), table.model(b)
                fc = energy_forecast(
                    ModelInput(a, ms[a], np.asarray(src.rigid, bool), src.dofs, src),
                    ModelInput(b, ms[b], np.asarray(dst.rigid, bool), dst.dofs, dst),
                    cfg,
                    table.planned_retention(a, b) or (1.0, 1.0),
                )
                values.append(fc.pinv_v)
            assert worst["pinv_v"] == pytest.approx(max(values), rel=1e-9), (a, b)
    each = run_checks(manifest=_auto(sample, tmp_path, "gridpoints: each, "))
    assert each.dispersions.gridpoints is None
    assert [f.code for f in each.findings].count("MD006-energy") == len(TIMES) - 1


def test_check_view_forecasts_nothing_when_the_joint_points_cannot_be_chosen(
    sample, tmp_path, monkeypatch
):
    # A build of such a set fails at the selection: no dispersion gets a forecast at points of
    # its own instead.
    from lsqi_prep.check import dispersions as view_module
    from lsqi_prep.errors import SelectionError

    def refuse(man, read):
        raise SelectionError("gridpoints: no selection")

    monkeypatch.setattr(view_module, "choose_jointly", refuse)
    # A sample of one: dispersions 2 and 3 are read after the choice failed.
    report = run_checks(manifest=_auto(sample, tmp_path, "sample: 1, "))
    assert report.dispersions.forecasts == {} and report.dispersions.gridpoints is None
    assert "MD006-energy" not in [f.code for f in report.findings]
    assert report.dispersions.dispersions == [1, 2, 3]  # the rest of the view is there


def test_check_view_finds_a_swap_and_a_broken_dispersion(sample, tmp_path):
    work = tmp_path / "set"
    shutil.copytree(sample, work)
    # Dispersion 1 at t075: two lateral modes' shapes exchanged (the order a different
    # stiffness distribution can give), frequencies left ascending.
    f06 = work / "d001" / "t075.f06"
    ms = read_file(f06).sets[0]
    order = np.arange(ms.n_modes)
    order[[8, 9]] = [9, 8]
    shapes = ms.shapes[:, order]
    swapped = ms.replace(shapes=shapes, generalized_mass=ms.generalized_mass[order])
    nastran.write_f06(swapped, f06, norm="max")
    (work / "d003" / "t060.f06").unlink()
    report = run_checks(manifest=work / "manifest.yaml")
    swaps = [f for f in report.findings if f.code == "MD002-swapped"]
    assert [(f.model, f.modes) for f in swaps] == [("1/t075", (9, 10))]
    failed = [f for f in report.findings if f.code == "MD007-failed"]
    assert len(failed) == 1 and failed[0].model == "3" and "t060.f06" in failed[0].message
    assert report.exit_code() == 1
    r = CliRunner().invoke(
        main,
        [
            "check",
            "--manifest",
            str(work / "manifest.yaml"),
            "--json",
            "--plot",
            str(tmp_path / "d.png"),
        ],
    )
    doc = json.loads(r.output)
    assert {"MD002-swapped", "MD007-failed"} <= {f["code"] for f in doc["findings"]}
    assert (tmp_path / "d.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_samples_command_writes_a_seeded_set(tmp_path):
    a, b = dispersed.dispersion(5), dispersed.dispersion(5)
    assert a == b and a != dispersed.dispersion(6)
    assert all(abs(v - 1) <= dispersed.MASS_SPREAD for v in a.mass.values())
    assert all(abs(v - 1) <= dispersed.STIFFNESS_SPREAD for v in a.stiffness.values())
    assert set(dispersed.dispersion(0).mass.values()) == {1.0}
    r = CliRunner().invoke(
        main, ["samples", "--dispersions", "1", str(tmp_path)], catch_exceptions=False
    )
    assert r.exit_code == 0
    man = load_manifest(tmp_path / "manifest.yaml")
    assert man.dispersions.ids == (0, 1) and len(man.for_dispersion(1).models) == 11
    assert os.path.getsize(tmp_path / "dispersions.csv") > 0


def test_sample_dispersions_over_times_without_the_staging(tmp_path):
    dispersed.generate_dispersions(tmp_path, 1, times=(60.0, 75.0))
    man = load_manifest(tmp_path / "manifest.yaml")
    assert [(t.from_, t.to) for t in man.transitions] == [("t060", "t075")]
    assert "energy_retention" not in (tmp_path / "manifest.yaml").read_text()


def test_cli_a_dispersed_manifest_that_is_not_valid_is_refused_with_its_workers_started(
    sample, tmp_path
):
    # The text says dispersions, so the workers start before parsing; the parse fails and the
    # command ends as for any bad manifest, with the engine closed and nothing written.
    bad = tmp_path / "bad.yaml"
    bad.write_text((sample / "manifest.yaml").read_text() + "colour: blue\n")
    out = tmp_path / "out"
    r = CliRunner().invoke(main, ["build", str(bad), "-o", str(out), "--jobs", "2"])
    assert r.exit_code == 2 and "colour" in r.output, r.output
    assert not out.exists()
    # And a manifest whose text only mentions dispersions in a comment builds one table.
    one = tmp_path / "one.yaml"
    root = Path(__file__).resolve().parents[1] / "sample_fems"
    text = (root / "manifest.yaml").read_text()
    text = text.replace("source: ", f"source: {root}/").replace("geometry: ", f"geometry: {root}/")
    one.write_text("# dispersions: none here\n" + text)
    r = CliRunner().invoke(main, ["build", str(one), "-o", str(tmp_path / "t.h5")])
    assert r.exit_code == 0, r.output


def _recorder():
    calls = []
    return calls, lambda i, n, what, stage: calls.append((stage, i, n, what))


def test_progress_of_a_joint_build_by_stage(sample, tmp_path):
    """The sample's reading, the choice (before and after) and the build, in that order, each
    counted to its end."""
    (tmp_path / "set").mkdir()
    shutil.copytree(sample, tmp_path / "set", dirs_exist_ok=True)
    (tmp_path / "set" / "d002" / "t075.f06").write_text("not an f06\n")
    man = load_manifest(_auto(tmp_path / "set", tmp_path, ""))
    calls, progress = _recorder()
    build_set(man, tmp_path / "out", SerialEngine(), progress=progress, settings=SETTINGS)
    stages = [c[0] for c in calls]
    assert stages == ["sample"] * 4 + ["choose"] * 2 + ["build"] * 3
    assert [c[1:3] for c in calls if c[0] == "sample"] == [(i, 4) for i in range(1, 5)]
    assert calls[2][3] == "dispersion 2: failed" and calls[1][3] == "dispersion 1: read"
    assert calls[4][1:3] == (0, 1) and "over 12 models of 3 dispersions" in calls[4][3]
    assert calls[5][1:3] == (1, 1) and calls[5][3].startswith("gridpoints: chosen in ")
    # The dispersion that failed in the sample is done before the build starts.
    assert [c[1:3] for c in calls if c[0] == "build"] == [(2, 4), (3, 4), (4, 4)]


def test_progress_of_the_check_view(sample, tmp_path):
    calls, progress = _recorder()
    run_checks(manifest=sample / "manifest.yaml", progress=progress)
    assert [c[:3] for c in calls] == [("check", i, 4) for i in range(1, 5)]
    calls, progress = _recorder()
    run_checks(manifest=_auto(sample, tmp_path, ""), progress=progress)
    assert [c[0] for c in calls] == ["check"] * 4 + ["choose"] * 2


class _Clock:
    def __init__(self):
        self.now = 100.0

    def __call__(self):
        return self.now


@pytest.fixture
def clock(monkeypatch):
    """The progress printer's clock, moved by hand."""
    from lsqi_prep.cli import _common

    c = _Clock()
    monkeypatch.setattr(_common.time, "monotonic", c)
    return c


def test_set_progress_lines(clock, capsys):
    """Plain lines: one at each stage's end (and every ``every`` seconds), the choice's two
    lines; each stage's rate counts from the end of the one before."""
    from lsqi_prep.cli import _common

    report = _common.set_progress(False, every=10.0, beat=False)
    clock.now += 1.0
    report(1, 2, "dispersion 0: read", "check")
    clock.now += 1.0
    report(2, 2, "dispersion 1: failed", "check")
    report(0, 1, "gridpoints: choosing", "choose")
    clock.now += 30.0
    report(1, 1, "gridpoints: chosen in 30.0 s", "choose")
    clock.now += 1.0
    report(1, 4, "dispersion 0: ok", "build")
    clock.now += 10.0
    report(2, 4, "dispersion 1: ok", "build")  # 11 s after the stage began: a line
    clock.now += 1.0
    report(3, 4, "dispersion 2: ok", "build")  # 1 s after the last line: none
    clock.now += 4.0
    report(4, 4, "dispersion 3: failed", "build")
    assert capsys.readouterr().err.splitlines() == [
        "check: 2/2 dispersions read, 1 failed, 1.00/s, 0 s left (2.0 s)",
        "gridpoints: choosing",
        "gridpoints: chosen in 30.0 s",
        "build: 2/4 dispersions, 0 failed, 0.18/s, 11 s left (11.0 s)",
        "build: 4/4 dispersions, 1 failed, 0.25/s, 0 s left (16.0 s)",
    ]


def test_set_progress_off_a_terminal_says_where_work_stands_while_nothing_finishes(capsys):
    """A long task or a stalled cluster is not silence: a line every ``every`` seconds."""
    from lsqi_prep.cli import _common

    report = _common.set_progress(False, every=0.2)
    try:
        time.sleep(0.5)
        report(1, 5, "dispersion 0: ok", "build")
        time.sleep(0.5)
        report(0, 1, "gridpoints: choosing jointly over 10 models of 2 dispersions", "choose")
        time.sleep(0.5)
    finally:
        report.close()
    after = capsys.readouterr().err.splitlines()
    time.sleep(0.5)
    assert capsys.readouterr().err == ""  # closed: no more lines
    assert after[0].startswith("working: waiting for the first results (")
    i = after.index(next(line for line in after if line.startswith("build: 1/5")))
    assert after[i + 1].startswith("build: 1/5 dispersions, 0 failed, still working (")
    j = after.index("gridpoints: choosing jointly over 10 models of 2 dispersions")
    assert after[j + 1].startswith("gridpoints: still choosing (")


def test_set_progress_leaves_a_choice_out_of_the_stage_it_interrupts(clock, capsys):
    from lsqi_prep.cli import _common

    report = _common.set_progress(False, every=1e9, beat=False)
    clock.now += 1.0
    report(1, 2, "dispersion 0: read", "check")
    report(0, 1, "gridpoints: choosing", "choose")
    clock.now += 30.0
    report(1, 1, "gridpoints: chosen", "choose")
    clock.now += 1.0
    report(2, 2, "dispersion 1: read", "check")
    assert capsys.readouterr().err.splitlines()[-1] == (
        "check: 2/2 dispersions read, 0 failed, 1.00/s, 0 s left (2.0 s)"
    )


def test_set_progress_bar_ends_its_line_before_the_choice(clock, capsys):
    from lsqi_prep.cli import _common

    report = _common.set_progress(True)
    clock.now += 2.0
    report(1, 2, "dispersion 0: read", "sample")
    report(0, 1, "gridpoints: choosing", "choose")
    # (click leaves the terminal's erase-to-end code out when stderr is not a terminal)
    assert capsys.readouterr().err == (
        "\rgridpoint sample: [###############---------------] 1/2 dispersions read, 0 failed, "
        "0.50/s, 2 s left\ngridpoints: choosing\n"
    )


def test_cli_check_progress_only_when_asked_or_on_a_terminal(sample):
    m = str(sample / "manifest.yaml")
    quiet = CliRunner().invoke(main, ["check", "--manifest", m, "--json"])
    assert "dispersions read" not in quiet.stderr
    json.loads(quiet.stdout)
    shown = CliRunner().invoke(main, ["check", "--manifest", m, "--json", "--progress"])
    assert "check: 4/4 dispersions read, 0 failed" in shown.stderr
    assert json.loads(shown.stdout) == json.loads(quiet.stdout)


def test_cli_a_dispersed_build_into_a_file_is_refused(sample, tmp_path):
    target = tmp_path / "tables"
    target.write_text("not a folder")
    r = CliRunner().invoke(
        main, ["build", str(sample / "manifest.yaml"), "-o", str(target), "--jobs", "1"]
    )
    assert r.exit_code == 2
    assert "-o: a dispersed manifest writes a folder" in r.output and str(target) in r.output
    assert target.read_text() == "not a folder"


def test_cli_an_interrupted_build_says_what_the_index_holds(sample, tmp_path, monkeypatch):
    from lsqi_prep.dispersions import batch

    real = batch.build_set

    def interrupted(man, folder, engine, **kw):
        calls = []

        def stop(i, n, what, stage):
            calls.append(what)
            if len(calls) == 2:
                raise KeyboardInterrupt

        return real(man, folder, engine, progress=stop, settings=SETTINGS)

    monkeypatch.setattr(batch, "build_set", interrupted)
    out = tmp_path / "out"
    r = CliRunner().invoke(
        main, ["build", str(sample / "manifest.yaml"), "-o", str(out), "--jobs", "1"]
    )
    assert r.exit_code == 130
    assert f"build: interrupted; {out / 'index.json'} records what was built" in r.output
    index = json.loads((out / "index.json").read_text())
    assert [e["status"] for e in index["dispersions"]] == ["ok", "ok", "failed", "failed"]
    assert index["dispersions"][2]["message"] == "not built: the build was interrupted"


def test_an_interrupted_pool_build_records_what_its_workers_finish(sample, tmp_path):
    """Ctrl-C in the coordinator: the dispersions already out finish and are in the index,
    no table is written after it, and no more are started."""
    out = tmp_path / "out"
    calls = []

    def stop(i, n, what, stage):
        calls.append((stage, what))
        if stage == "build" and i == 1:
            raise KeyboardInterrupt

    engine = ProcessEngine(2)
    try:
        with pytest.raises(KeyboardInterrupt):
            build_set(
                load_manifest(sample / "manifest.yaml"),
                out,
                engine,
                progress=stop,
                settings=SETTINGS,
            )
        index_time = (out / "index.json").stat().st_mtime_ns
    finally:
        engine.close()
    entries = json.loads((out / "index.json").read_text())["dispersions"]
    ok = {e["table"] for e in entries if e["status"] == "ok"}
    assert len(ok) >= 2  # the first, and what was out beside it (a window of 4)
    assert {p.name for p in out.glob("*.h5")} == ok
    assert all(p.stat().st_mtime_ns <= index_time for p in out.glob("*.h5"))
    notes = [w for st, w in calls if st == "note"]
    assert notes == [
        "interrupted: the dispersions running on the workers finish and go into index.json "
        "(interrupt again to leave at once)"
    ]


def test_an_interrupted_resume_keeps_the_entries_it_did_not_reach(sample, tmp_path):
    """A resume stopped early must not cost the next one the tables it never looked at."""
    work = tmp_path / "set"
    shutil.copytree(sample, work)
    out = tmp_path / "out"
    man = load_manifest(work / "manifest.yaml")
    build_set(man, out, SerialEngine(), settings=SETTINGS)
    first = json.loads((out / "index.json").read_text())["dispersions"]
    src = work / "d000" / "t060.f06"
    src.write_text(src.read_text().replace("DISPERSION 0", "DISPERSION 0 (rerun)"))

    def stop(i, n, what, stage):
        if i == 1:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        build_set(man, out, SerialEngine(), resume=True, progress=stop, settings=SETTINGS)
    entries = json.loads((out / "index.json").read_text())["dispersions"]
    assert entries[0]["status"] == "ok" and entries[0]["inputs"] != first[0]["inputs"]
    assert entries[1:] == first[1:]  # not reached: as the earlier build recorded them
    again = build_set(man, out, SerialEngine(), resume=True, settings=SETTINGS)
    assert again.skipped == 4
    # A manifest that changed in between: what was not reached is not built, as before.
    (work / "manifest.yaml").write_text((work / "manifest.yaml").read_text() + "# edited\n")
    edited = load_manifest(work / "manifest.yaml")
    with pytest.raises(KeyboardInterrupt):
        build_set(edited, out, SerialEngine(), resume=True, progress=stop, settings=SETTINGS)
    entries = json.loads((out / "index.json").read_text())["dispersions"]
    assert [e["status"] for e in entries] == ["ok", "failed", "failed", "failed"]
    # An earlier index of another version: what was not reached is not built either (its
    # tables must be validated by this version's rules, which a copied entry would skip).
    build_set(edited, out, SerialEngine(), settings=SETTINGS)
    doc = json.loads((out / "index.json").read_text())
    (out / "index.json").write_text(json.dumps({**doc, "tool_version": "0.0.1"}))
    src.write_text(src.read_text().replace("(rerun)", "(rerun 2)"))
    with pytest.raises(KeyboardInterrupt):
        build_set(edited, out, SerialEngine(), resume=True, progress=stop, settings=SETTINGS)
    entries = json.loads((out / "index.json").read_text())["dispersions"]
    assert [e["status"] for e in entries] == ["ok", "failed", "failed", "failed"]


def test_check_view_a_mode_a_dispersion_lacks_is_unmatched(sample, tmp_path):
    """A dispersion whose model has one mode fewer (out of its band, say): the nominal mode no
    mode continues is MD004 for that dispersion, naming its best MAC, and its spread is over
    the dispersions that have it."""
    work = tmp_path / "set"
    shutil.copytree(sample, work)
    f06 = work / "d002" / "t060.f06"
    ms = read_file(f06).sets[0]
    text = (work / "manifest.yaml").read_text()
    count = int(text.split("modes: {count: ")[1].split(",")[0])
    gone = 6 + count - 1  # position of the last elastic mode the manifest keeps
    keep = np.delete(np.arange(ms.n_modes), gone)
    fewer = ms.replace(
        shapes=ms.shapes[:, keep],
        mode_ids=np.arange(1, keep.size + 1),
        eigenvalues=ms.eigenvalues[keep],
        generalized_mass=ms.generalized_mass[keep],
        generalized_stiffness=ms.generalized_stiffness[keep],
    )
    nastran.write_f06(fewer, f06, norm="max")
    # The dispersion keeps as many modes, one of them the nominal's next, which the band of
    # the nominal does not hold: the nominal's last mode has no match there.
    report = run_checks(manifest=work / "manifest.yaml")
    lost = [f for f in report.findings if f.code == "MD004-unmatched"]
    assert [(f.model, f.modes) for f in lost] == [("2/t060", (int(ms.mode_ids[gone]),))]
    assert "has no match among the dispersion's modes (best MAC " in lost[0].message
    spread = [
        f
        for f in report.findings
        if f.code == "MD001-spread" and f.model == "t060" and f.modes == (ms.mode_ids[gone],)
    ]
    assert len(spread) == 1 and spread[0].message.endswith("over 2 dispersion(s)")
    others = [f for f in report.findings if f.code == "MD001-spread" and f.model == "t060"]
    assert sum(f.message.endswith("over 3 dispersion(s)") for f in others) == count - 1


def test_check_view_is_the_same_on_a_process_pool(sample, tmp_path):
    """The view's dispersions read and compared by worker processes: the same findings, in
    the same order, as in this process, with a broken dispersion, a swap and a joint
    selection."""
    work = tmp_path / "set"
    shutil.copytree(sample, work)
    f06 = work / "d001" / "t075.f06"
    ms = read_file(f06).sets[0]
    order = np.arange(ms.n_modes)
    order[[8, 9]] = [9, 8]
    swapped = ms.replace(shapes=ms.shapes[:, order], generalized_mass=ms.generalized_mass[order])
    nastran.write_f06(swapped, f06, norm="max")
    (work / "d003" / "t060.f06").unlink()
    joint = _auto(work, tmp_path, "")
    for manifest in (work / "manifest.yaml", joint):
        serial = run_checks(manifest=manifest)
        engine = ProcessEngine(2)
        try:
            pooled = run_checks(manifest=manifest, engine=engine)
        finally:
            engine.close()
        assert pooled.findings == serial.findings
        codes = {f.code for f in serial.findings}
        assert {"MD002-swapped", "MD007-failed", "MD005-twang", "MD006-energy"} & codes
        assert "MD007-failed" in codes and "MD006-energy" in codes
    assert pooled.dispersions.gridpoints is not None  # the joint manifest's


def test_cli_check_jobs_only_for_a_dispersed_manifest(sample, tmp_path):
    m = str(sample / "manifest.yaml")
    one = CliRunner().invoke(main, ["check", "--manifest", m, "--json"])
    two = CliRunner().invoke(main, ["check", "--manifest", m, "--json", "--jobs", "2"])
    assert one.exit_code == two.exit_code and json.loads(one.stdout) == json.loads(two.stdout)
    single = load_manifest(sample / "manifest.yaml").for_dispersion(0)
    r = CliRunner().invoke(main, ["check", str(single.models[0].source), "--jobs", "2"])
    assert r.exit_code == 2 and "only with a dispersed --manifest" in r.output


def test_check_view_lets_go_of_the_nominal(sample):
    from lsqi_prep.check import dispersions

    run_checks(manifest=sample / "manifest.yaml")
    assert dispersions._NOMINAL == {}
    engine = SerialEngine()
    run_checks(manifest=sample / "manifest.yaml", engine=engine)
    assert len(dispersions._NOMINAL) == 1  # the caller's engine: kept until it closes
    engine.close()
    assert dispersions._NOMINAL == {}


class _ForecastDiesOnTwo(SerialEngine):
    """The worker making dispersion 2's forecasts from its held rows dies."""

    def map(self, fn, tasks, lost=None):
        for task in tasks:
            died = fn.__name__ == "forecast_held" and task.dispersion == 2
            yield task, (lost(task, "died") if died else fn(task))


def test_check_view_reports_forecasts_a_worker_died_making(sample, tmp_path):
    """A joint selection's sample dispersion whose forecast task is lost: MD007 says so, and
    its tracking still counts in the spread (nothing it found is dropped silently)."""
    manifest = _auto(sample, tmp_path, "")
    report = run_checks(manifest=manifest, engine=_ForecastDiesOnTwo())
    failed = [f for f in report.findings if f.code == "MD007-failed"]
    assert [(f.model, f.message) for f in failed] == [
        ("2", "dispersion 2: its forecasts were not made: died")
    ]
    assert report.dispersions.dispersions == [1, 2, 3]
    whole = run_checks(manifest=manifest)
    n = {k: w["n"] for k, w in whole.dispersions.forecasts.items()}
    assert {k: w["n"] for k, w in report.dispersions.forecasts.items()} == {
        k: v - 1 for k, v in n.items()
    }
