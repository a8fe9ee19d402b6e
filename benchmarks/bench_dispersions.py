"""Throughput of a dispersed build: 1 and 2 workers, a local Dask cluster of 2 workers.

The set: ``FLIGHT_TIMES`` x ``DISPERSIONS`` = 200 generated models (f06 with NORM=MAX vectors
and generalized masses, one bulk-data file per flight time) of ``GRIDS`` grids x 6 components
and ``MODES`` modes (6 rigid-body + 24 elastic).  The shapes are synthetic (smooth beam-like
functions of the station with a per-model phase and frequency scatter), not a structural
solution: the build neither knows nor cares, and generating 200 eigensolutions of this size
would take longer than the build.  The set is written once into ``build/bench-dispersions/``
and reused while its parameters stay the same.

Each engine runs the build in a fresh coordinator process (``python THIS child ...``) that
reports its wall time and its own peak RSS (``getrusage``), so the coordinator's memory is not
mixed with the bench's or the workers'.  The reader time of a model is the time
:func:`lsqi_prep.load.read_model_files` takes for its source and geometry with the build's
point filter, measured in this process.  Set ``LSQI_BENCH_QUICK=1`` for a 20-model set.
"""

from __future__ import annotations

import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
QUICK = bool(os.environ.get("LSQI_BENCH_QUICK"))
FLIGHT_TIMES = 4 if QUICK else 10
DISPERSIONS = 5 if QUICK else 20
GRIDS = 400
MODES = 30
RIGID = 6
LENGTH = 88.0
#: Fit points: every 10th grid, lateral components.
FIT_EVERY = 10


def _modeset(t_index: int, d: int):
    from lsqi_prep.modeset import ModeSet

    rng = np.random.default_rng([2012, t_index, d])
    ids = 1001 + np.arange(GRIDS, dtype=np.int64)
    x = np.linspace(0.0, 1.0, GRIDS)[:, None]
    n = np.arange(1, MODES - RIGID + 1)[None, :]
    shapes = np.zeros((GRIDS, 6, MODES))
    shapes[:, 0, :RIGID] = 1.0 / np.sqrt(GRIDS)
    for c in range(6):
        phase = 0.3 * c + 0.05 * rng.standard_normal(n.shape)
        amp = (1.0 if c in (1, 2) else 0.2) / np.sqrt(GRIDS)
        shapes[:, c, RIGID:] = amp * np.sin(np.pi * (n + 0.5) * x + phase)
    for c in range(RIGID):
        shapes[:, c % 6, c] += 0.5 / np.sqrt(GRIDS) * (1 + x[:, 0]) ** (c // 3)
    f = 1.2 * (1 + 0.01 * t_index) * n[0] ** 1.3 * (1 + 0.02 * rng.standard_normal(n.size))
    f = np.sort(f)
    lam = np.concatenate([1e-6 * rng.standard_normal(RIGID), (2 * np.pi * f) ** 2])
    return ModeSet(
        point_ids=ids,
        point_types=np.full(GRIDS, "G"),
        dofs=np.column_stack([np.repeat(ids, 6), np.tile(np.arange(1, 7), GRIDS)]),
        shapes=shapes.reshape(GRIDS * 6, MODES),
        mode_ids=np.arange(1, MODES + 1),
        eigenvalues=lam,
        generalized_mass=np.ones(MODES),
        generalized_stiffness=lam.copy(),
        subcase=1,
        normalization="mass",
    )


def generate(folder: Path) -> Path:
    """Write the set (once) and its manifest; returns the manifest."""
    from lsqi_prep.samples import nastran

    key = f"{FLIGHT_TIMES}x{DISPERSIONS}x{GRIDS}x{MODES}-1"
    manifest = folder / "manifest.yaml"
    if (folder / "KEY").is_file() and (folder / "KEY").read_text() == key:
        return manifest
    folder.mkdir(parents=True, exist_ok=True)
    xs = np.linspace(0.0, LENGTH, GRIDS)
    points = {1001 + i: (float(x), 0.0, 0.0) for i, x in enumerate(xs)}
    models = []
    for ti in range(FLIGHT_TIMES):
        name = f"t{10 * ti:03d}"
        nastran.write_bdf(points, folder / f"{name}.bdf")
        for d in range(DISPERSIONS):
            sub = folder / f"d{d:03d}"
            sub.mkdir(exist_ok=True)
            nastran.write_f06(_modeset(ti, d), sub / f"{name}.f06", norm="max")
        models.append(
            f'  - {{name: {name}, time: {10.0 * ti}, source: "d{{dispersion:03d}}/{name}.f06", '
            f"geometry: {name}.bdf}}"
        )
    fit = [1001 + i for i in range(0, GRIDS, FIT_EVERY)]
    manifest.write_text(
        "format: lsqi-prep-manifest/1\n"
        f"dispersions: {{range: [0, {DISPERSIONS - 1}], table: 'd{{dispersion:03d}}.h5'}}\n"
        "models:\n" + "\n".join(models) + "\n"
        f"modes: {{count: {MODES - RIGID}}}\n"
        f"gridpoints: {{ids: {fit}}}\n"
        "components: [2, 3]\n"
    )
    (folder / "KEY").write_text(key)
    return manifest


def _child(kind: str, manifest: str, out: str, address: str | None) -> None:
    """Run one build as a coordinator and print its figures as JSON."""
    from lsqi_prep.dispersions.batch import build_set
    from lsqi_prep.dispersions.engines import DaskEngine, ProcessEngine, SerialEngine
    from lsqi_prep.manifest import load_manifest

    man = load_manifest(manifest)
    t0 = time.perf_counter()
    engine = {
        "serial": SerialEngine,
        "pool": lambda: ProcessEngine(2),
        "dask": lambda: DaskEngine(address),
    }[kind]()
    try:
        s = build_set(man, out, engine)
    finally:
        engine.close()
    seconds = time.perf_counter() - t0
    print(
        json.dumps(
            {
                "seconds": seconds,
                "rss_MiB": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
                "failed": len(s.failed),
                "models": sum(r.models for r in s.results),
                "per_model_s": [r.seconds / r.models for r in s.results if r.models],
                "read_per_model_s": [r.read_seconds / r.models for r in s.results if r.models],
            }
        )
    )


def _run_child(kind, manifest, out, address=None) -> dict:
    cmd = [sys.executable, __file__, "child", kind, str(manifest), str(out), address or ""]
    # A fixed table time, so the engines' tables can be compared byte for byte.
    env = {**os.environ, "SOURCE_DATE_EPOCH": "1704067200"}
    p = subprocess.run(cmd, capture_output=True, text=True, check=True, timeout=900, env=env)
    return json.loads(p.stdout.strip().splitlines()[-1])


class _Cluster:
    """A scheduler and two single-threaded workers on 127.0.0.1, stopped on exit."""

    def __init__(self, folder: Path):
        self.folder, self.procs = folder, []

    def __enter__(self) -> str:
        dask = str(Path(sys.executable).parent / "dask")
        local = ["--dashboard-address", "127.0.0.1:0"]
        sched = self.folder / "scheduler.json"
        quiet = {"stdout": subprocess.DEVNULL, "stderr": subprocess.DEVNULL}
        self.procs.append(
            subprocess.Popen(
                [
                    dask,
                    "scheduler",
                    "--host",
                    "127.0.0.1",
                    "--port",
                    "0",
                    *local,
                    "--scheduler-file",
                    str(sched),
                ],
                **quiet,
            )
        )
        deadline = time.monotonic() + 120
        while not sched.is_file():
            if time.monotonic() > deadline:
                raise RuntimeError("the Dask scheduler did not start within 120 s")
            time.sleep(0.2)
        address = json.loads(sched.read_text())["address"]
        for _ in range(2):
            self.procs.append(
                subprocess.Popen(
                    [
                        dask,
                        "worker",
                        address,
                        "--host",
                        "127.0.0.1",
                        "--no-dashboard",
                        "--nthreads",
                        "1",
                        "--death-timeout",
                        "60",
                    ],
                    **quiet,
                )
            )
        import distributed

        with distributed.Client(address, timeout=120) as c:
            c.wait_for_workers(2, timeout=120)
        return address

    def __exit__(self, *exc):
        for p in self.procs:
            p.terminate()
        for p in self.procs:
            try:
                p.wait(timeout=30)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait(timeout=10)


def _reader_times(manifest: Path) -> list[float]:
    from lsqi_prep.load import read_model_files
    from lsqi_prep.manifest import load_manifest

    man = load_manifest(manifest)
    points = man.gridpoints.reader_filter()
    out = []
    for d in man.dispersions.ids:
        for spec in man.for_dispersion(d).models:
            t0 = time.perf_counter()
            read_model_files(spec, points)
            out.append(time.perf_counter() - t0)
    return out


def run() -> dict:
    manifest = generate(ROOT / "build" / "bench-dispersions")
    n = FLIGHT_TIMES * DISPERSIONS
    read = _reader_times(manifest)
    figures = {"models": n, "grids": GRIDS, "modes": MODES}
    size = sum(p.stat().st_size for p in manifest.parent.rglob("*.f06")) / n / 1e6
    figures["f06 MB per model"] = size
    runs = {}
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        runs["1 worker"] = _run_child("serial", manifest, tmp / "serial")
        runs["2 workers"] = _run_child("pool", manifest, tmp / "pool")
        try:
            with _Cluster(tmp) as address:
                runs["dask 2 workers"] = _run_child("dask", manifest, tmp / "dask", address)
        except (ImportError, RuntimeError) as e:
            figures["dask"] = f"not run: {e}"
        same = all(
            (tmp / "serial" / f"d{d:03d}.h5").read_bytes()
            == (tmp / k / f"d{d:03d}.h5").read_bytes()
            for d in range(DISPERSIONS)
            for k in ("pool", "dask")
            if (tmp / k).is_dir()
        )
    for name, r in runs.items():
        figures[f"{name}: models/s"] = r["models"] / r["seconds"]
        figures[f"{name}: coordinator peak RSS MiB"] = r["rss_MiB"]
        if r["failed"]:
            figures[f"{name}: failed"] = r["failed"]
    one, two = runs["1 worker"], runs["2 workers"]
    figures["2 workers / 1 worker (aim >= 1.7)"] = one["seconds"] / two["seconds"]
    if "dask 2 workers" in runs:
        figures["dask / process pool (aim >= 0.85)"] = (
            two["seconds"] / runs["dask 2 workers"]["seconds"]
        )
    per_model = statistics.median(one["per_model_s"])
    figures["per-model build time, median ms (1 worker)"] = per_model * 1e3
    figures["  of which reading and preparing, ms"] = (
        statistics.median(one["read_per_model_s"]) * 1e3
    )
    figures["reader time of its files, median ms"] = statistics.median(read) * 1e3
    figures["per-model build / reader time (aim <= 1.5)"] = per_model / statistics.median(read)
    figures["tables bit-identical across engines"] = same
    return figures


if __name__ == "__main__":
    if len(sys.argv) > 1 and sys.argv[1] == "child":
        _child(sys.argv[2], sys.argv[3], sys.argv[4], sys.argv[5] or None)
    else:
        for k, v in run().items():
            print(f"  {k}: {v:.4g}" if isinstance(v, float) else f"  {k}: {v}")
