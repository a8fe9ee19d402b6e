"""A dispersed build on a real Dask cluster: a scheduler and two workers on 127.0.0.1 (every
port, the dashboards and the workers' HTTP too), started without the coordinator's
SOURCE_DATE_EPOCH and thread settings, stopped at the end.  The tables must be the bytes the
serial engine writes."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest
from click.testing import CliRunner

from lsqi_prep.cli import main
from lsqi_prep.dispersions.batch import build_set
from lsqi_prep.dispersions.engines import DaskEngine, SerialEngine
from lsqi_prep.dispersions.tasks import Settings
from lsqi_prep.errors import LsqiError
from lsqi_prep.manifest import load_manifest
from lsqi_prep.samples import dispersed

distributed = pytest.importorskip("distributed")

pytestmark = pytest.mark.slow
START_TIMEOUT = 90.0
DASK = str(Path(sys.executable).parent / "dask")


def _clean_env() -> dict:
    drop = ("SOURCE_DATE_EPOCH", "OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")
    return {k: v for k, v in os.environ.items() if k not in drop}


def _scheduler(d: Path, env: dict, stderr) -> tuple[subprocess.Popen, str]:
    """A Dask scheduler on 127.0.0.1 (its dashboard too) and its address, once it has one."""
    sched_file = d / "scheduler.json"
    proc = subprocess.Popen(
        [
            DASK,
            "scheduler",
            "--host",
            "127.0.0.1",
            "--port",
            "0",
            "--dashboard-address",
            "127.0.0.1:0",
            "--scheduler-file",
            str(sched_file),
        ],
        env=env,
        cwd=d,
        stdout=subprocess.DEVNULL,
        stderr=stderr,
    )
    deadline = time.monotonic() + START_TIMEOUT
    while not sched_file.is_file() and time.monotonic() < deadline:
        time.sleep(0.2)
    if not sched_file.is_file():
        proc.terminate()
        proc.wait(timeout=30)
        raise AssertionError(f"no Dask scheduler started in {START_TIMEOUT:g} s ({d})")
    address = json.loads(sched_file.read_text())["address"]
    assert address.startswith("tcp://127.0.0.1:")
    return proc, address


@pytest.fixture(scope="module")
def cluster(tmp_path_factory):
    d = tmp_path_factory.mktemp("dask")
    local = ["--dashboard-address", "127.0.0.1:0"]
    procs, logs = [], []
    env = _clean_env()

    def log(name):
        logs.append(open(d / name, "w"))
        return logs[-1]

    try:
        # A task that kills its worker is given up after one retry (the default, 3, only
        # makes the test of such a task slower).
        scheduler, address = _scheduler(
            d,
            {**env, "DASK_DISTRIBUTED__SCHEDULER__ALLOWED_FAILURES": "1"},
            log("scheduler.log"),
        )
        procs.append(scheduler)
        for i in range(2):
            procs.append(
                subprocess.Popen(
                    [
                        DASK,
                        "worker",
                        address,
                        "--host",
                        "127.0.0.1",
                        *local,
                        "--nthreads",
                        "1",
                        "--nworkers",
                        "1",
                        "--no-dashboard",
                        "--death-timeout",
                        "60",
                    ],
                    # The second worker without Dask's statistical profiler (the build's note
                    # counts the workers that run it).
                    env=env
                    if i == 0
                    else {**env, "DASK_DISTRIBUTED__WORKER__PROFILE__ENABLED": "False"},
                    cwd=d,
                    stdout=subprocess.DEVNULL,
                    stderr=log(f"worker{i}.log"),
                )
            )
        with distributed.Client(address, timeout=START_TIMEOUT) as client:
            client.wait_for_workers(2, timeout=START_TIMEOUT)
            hosts = [w["host"] for w in client.scheduler_info()["workers"].values()]
        assert hosts == ["127.0.0.1", "127.0.0.1"]
        yield address
    finally:
        for p in reversed(procs):
            p.terminate()
        for p in reversed(procs):
            try:
                p.wait(timeout=30)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait(timeout=10)
        for f in logs:
            f.close()


def test_dask_gives_the_serial_bytes(cluster, tmp_path):
    dispersed.generate_dispersions(tmp_path / "set", 3, times=(60.0, 75.0, 120.0, 125.0))
    # Relative paths: resolved by the coordinator before the tasks leave it.
    os.chdir(tmp_path)
    man = load_manifest(Path("set") / "manifest.yaml")
    settings = Settings(created_utc="2024-01-01T00:00:00Z", blas_threads=1)
    build_set(man, tmp_path / "serial", SerialEngine(), settings=settings)
    r = CliRunner(env={"SOURCE_DATE_EPOCH": "1704067200", "OPENBLAS_NUM_THREADS": "1"}).invoke(
        main, ["build", "set/manifest.yaml", "-o", "dask", "--scheduler", cluster]
    )
    assert r.exit_code == 0, r.output
    assert "(dask, 2 workers): 4 ok" in r.output
    assert "note: Dask's statistical profiler runs in 1 of the 2 workers (a sample" in r.output
    assert "DASK_DISTRIBUTED__WORKER__PROFILE__ENABLED=False" in r.output
    for name in ["index.json"] + [f"d{i:03d}.h5" for i in range(4)]:
        assert (tmp_path / "dask" / name).read_bytes() == (tmp_path / "serial" / name).read_bytes()


def test_unreachable_scheduler_is_a_clean_error(tmp_path):
    dispersed.generate_dispersions(tmp_path, 1, times=(60.0, 75.0, 120.0, 125.0))
    r = CliRunner().invoke(
        main,
        [
            "build",
            str(tmp_path / "manifest.yaml"),
            "-o",
            str(tmp_path / "o"),
            "--scheduler",
            "tcp://127.0.0.1:9",
        ],
    )
    assert r.exit_code == 2 and "cannot reach a Dask scheduler" in r.output


def test_a_task_whose_workers_die_fails_alone(cluster):
    # Defined outside any importable module, so that it travels to the workers by value.
    ns = {"__name__": "__main__"}
    exec(
        "import os\ndef dies_on_two(n):\n    if n == 2:\n        os._exit(3)\n    return 10 * n\n",
        ns,
    )
    engine = DaskEngine(cluster)
    try:
        got = dict(engine.map(ns["dies_on_two"], range(4), lost=lambda task, message: message))
        # The nannies start the killed workers again: the cluster serves on.
        assert dict(engine.map(ns["dies_on_two"], [3])) == {3: 30}
        notes = engine.notes()
    finally:
        engine.close()
        with distributed.Client(cluster, timeout=START_TIMEOUT) as client:
            client.wait_for_workers(2, timeout=START_TIMEOUT)  # both back before teardown
    assert {t: r for t, r in got.items() if t != 2} == {0: 0, 1: 10, 3: 30}
    assert "worker process died" in got[2]
    # The user hears of it: the workers that left, and the task Dask gave up on.
    assert any("Dask workers the build started with left the cluster" in n for n in notes), notes
    assert any(" task(s) lost their Dask workers (KilledWorker" in n for n in notes), notes


@pytest.mark.parametrize("address", ["bogus", "127.0.0.1", "tcp://127.0.0.1:x", "host:0"])
def test_a_malformed_scheduler_address_is_refused_at_once(address):
    t0 = time.monotonic()
    with pytest.raises(LsqiError, match=r"expected a Dask scheduler's address, tcp://HOST:PORT"):
        DaskEngine(address)
    assert time.monotonic() - t0 < 10


def test_a_bare_host_and_port_nothing_listens_on_is_refused_at_once():
    with pytest.raises(LsqiError, match=r"cannot reach a Dask scheduler at '127.0.0.1:9'"):
        DaskEngine("127.0.0.1:9")


def test_a_cluster_without_workers_is_an_error_not_a_wait(tmp_path):
    proc, address = _scheduler(tmp_path, _clean_env(), subprocess.DEVNULL)
    try:
        with pytest.raises(LsqiError, match=r"has no workers \(waited 2 s\); start them with"):
            DaskEngine(address, timeout=2.0)
    finally:
        proc.terminate()
        proc.wait(timeout=30)


def test_check_view_on_dask_gives_the_serial_findings(cluster, tmp_path):
    dispersed.generate_dispersions(tmp_path / "set", 2, times=(60.0, 75.0, 120.0, 125.0))
    m = str(tmp_path / "set" / "manifest.yaml")
    serial = CliRunner().invoke(main, ["check", "--manifest", m, "--json"])
    dask = CliRunner().invoke(main, ["check", "--manifest", m, "--json", "--scheduler", cluster])
    assert dask.exit_code == serial.exit_code, dask.output
    assert json.loads(dask.stdout) == json.loads(serial.stdout)


# Defined outside any importable module, so that it travels to the workers by value.
_NS = {"__name__": "__main__"}
exec(
    "def kept():\n    from lsqi_prep.check import dispersions\n"
    "    return len(dispersions._NOMINAL)\n",
    _NS,
)
_kept = _NS["kept"]


def test_workers_let_go_of_the_nominal_when_the_engine_closes(cluster, tmp_path):
    """Dask's workers outlive the command: what the check's tasks keep there (the nominal's
    models) is let go of when the engine closes."""
    from lsqi_prep.check import run_checks

    dispersed.generate_dispersions(tmp_path / "set", 2, times=(60.0, 75.0, 120.0, 125.0))
    engine = DaskEngine(cluster)
    try:
        run_checks(manifest=tmp_path / "set" / "manifest.yaml", engine=engine)
        with distributed.Client(cluster, timeout=START_TIMEOUT) as client:
            assert sorted(client.run(_kept).values()) in ([0, 1], [1, 1])
            assert max(client.run(_kept).values()) == 1
    finally:
        engine.close()
    with distributed.Client(cluster, timeout=START_TIMEOUT) as client:
        assert set(client.run(_kept).values()) == {0}


def test_an_interrupted_dask_build_records_what_the_cluster_finishes(cluster, tmp_path):
    dispersed.generate_dispersions(tmp_path / "set", 5, times=(60.0, 75.0))
    out = tmp_path / "out"

    def stop(i, n, what, stage):
        if stage == "build" and i == 1:
            raise KeyboardInterrupt

    engine = DaskEngine(cluster)
    try:
        with pytest.raises(KeyboardInterrupt):
            build_set(load_manifest(tmp_path / "set" / "manifest.yaml"), out, engine, progress=stop)
        index_time = (out / "index.json").stat().st_mtime_ns
    finally:
        engine.close()
    time.sleep(1.0)  # a task left running would write its table about now
    entries = json.loads((out / "index.json").read_text())["dispersions"]
    ok = {e["table"] for e in entries if e["status"] == "ok"}
    assert len(ok) >= 2 and {p.name for p in out.glob("*.h5")} == ok
    assert all(p.stat().st_mtime_ns <= index_time for p in out.glob("*.h5"))
