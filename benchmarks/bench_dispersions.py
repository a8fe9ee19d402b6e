"""Throughput of a dispersed build, as a user runs it: 1 and 2 workers, a local Dask cluster.

The set: ``FLIGHT_TIMES`` x ``DISPERSIONS`` generated models (f06 with NORM=MAX vectors and
generalized masses, one bulk-data file per flight time, shared by the dispersions) of
``GRIDS`` grids x 6 components and ``MODES`` modes (6 rigid-body + 24 elastic).  The shapes
are synthetic (smooth beam-like functions of the station with a per-model phase and frequency
scatter), not a structural solution: the build neither knows nor cares, and generating the
eigensolutions of this size would take longer than the build.  The set is written once into
``build/bench-dispersions/`` and reused while its parameters stay the same.

Every figure is of the whole command, ``lsqi-prep build MANIFEST -o OUTDIR --quiet`` with
``--jobs 1``, ``--jobs 2`` or ``--scheduler ADDRESS``, run as a process of its own: interpreter
start-up, imports, the manifest, the workers' start and the index are all in the wall time.
The command's peak resident memory is the coordinator's own (``VmHWM`` of its
``/proc/self/status`` when it exits; the workers are other processes): ``getrusage`` of a child
would also count the peak of the process that started it, which the kernel carries over an
``exec``.  The coordinator's memory is measured on half the dispersions and on all of them, with
the manifest's fixed gridpoints and with a joint selection (``method: auto``), whose sample's
candidate rows the coordinator holds while it chooses.  The reader time of a model is the time
the readers take for its f06 (with the build's point filter) and its bulk data, each read
afresh, measured in this process.  Set ``LSQI_BENCH_QUICK=1`` for a 20-model set.
"""

from __future__ import annotations

import json
import os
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

#: The command, with its peak resident memory written to the file named in LSQI_BENCH_PEAK
#: as it exits (the ``lsqi-prep`` script does no more than the last two lines).
_RUNNER = """
import atexit, os, sys

def _peak():
    try:
        with open("/proc/self/status") as f:
            kb = next(int(l.split()[1]) for l in f if l.startswith("VmHWM:"))
    except (OSError, StopIteration):
        return
    with open(os.environ["LSQI_BENCH_PEAK"], "w") as f:
        f.write(str(kb / 1024))

atexit.register(_peak)
from lsqi_prep.cli import main
sys.argv[0] = "lsqi-prep"
main()
"""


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


def _manifest(models: list[str], dispersions: int, gridpoints: str) -> str:
    return (
        "format: lsqi-prep-manifest/1\n"
        f"dispersions: {{range: [0, {dispersions - 1}], table: 'd{{dispersion:03d}}.h5'}}\n"
        "models:\n" + "\n".join(models) + "\n"
        f"modes: {{count: {MODES - RIGID}}}\n"
        f"gridpoints: {gridpoints}\n"
        "components: [2, 3]\n"
    )


def generate(folder: Path) -> dict[str, Path]:
    """Write the set (once) and its manifests: ``fixed`` (the fit points listed) and ``joint``
    (chosen jointly, ``method: auto``), each for every dispersion and for the first half."""
    from lsqi_prep.samples import nastran

    key = f"{FLIGHT_TIMES}x{DISPERSIONS}x{GRIDS}x{MODES}-2"
    manifests = {
        (kind, part): folder / f"{kind}-{part}.yaml"
        for kind in ("fixed", "joint")
        for part in ("all", "half")
    }
    if (folder / "KEY").is_file() and (folder / "KEY").read_text() == key:
        return manifests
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
    grids = {"fixed": f"{{ids: {fit}}}", "joint": f"{{method: auto, count: {len(fit)}}}"}
    for (kind, part), path in manifests.items():
        n = DISPERSIONS if part == "all" else DISPERSIONS // 2
        path.write_text(_manifest(models, n, grids[kind]))
    (folder / "KEY").write_text(key)
    return manifests


def _command(manifest: Path, out: Path, *engine: str) -> dict:
    """Wall seconds and the coordinator's peak RSS of one ``lsqi-prep build`` run."""
    peak = out.parent / f"{out.name}.peak"
    # A fixed table time, so the engines' tables can be compared byte for byte.
    env = {**os.environ, "SOURCE_DATE_EPOCH": "1704067200", "LSQI_BENCH_PEAK": str(peak)}
    cmd = [sys.executable, "-c", _RUNNER, "build", str(manifest), "-o", str(out), "--quiet"]
    t0 = time.perf_counter()
    p = subprocess.run([*cmd, *engine], capture_output=True, text=True, timeout=900, env=env)
    seconds = time.perf_counter() - t0
    if p.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd[3:])} {' '.join(engine)}: exit {p.returncode}: {p}")
    index = json.loads((out / "index.json").read_text())
    return {
        "seconds": seconds,
        "rss_MiB": float(peak.read_text()) if peak.is_file() else float("nan"),
        "failed": index["summary"]["failed"],
    }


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
    """Per model, the readers' time for its source (with the build's point filter) and its
    bulk data, each read afresh (the build parses a deck its dispersions share only once)."""
    from lsqi_prep.manifest import load_manifest
    from lsqi_prep.readers import read_file
    from lsqi_prep.readers.bdf import read_geometry

    man = load_manifest(manifest)
    points = man.reader_filter()
    out = []
    for d in man.dispersions.ids:
        for spec in man.for_dispersion(d).models:
            t0 = time.perf_counter()
            read_file(spec.source, format=spec.format, points=points)
            read_geometry(spec.geometry)
            out.append(time.perf_counter() - t0)
    return out


def run() -> dict:
    manifests = generate(ROOT / "build" / "bench-dispersions")
    fixed = manifests["fixed", "all"]
    n = FLIGHT_TIMES * DISPERSIONS
    read = _reader_times(fixed)
    figures = {"models": n, "grids": GRIDS, "modes": MODES}
    size = sum(p.stat().st_size for p in fixed.parent.rglob("*.f06")) / n / 1e6
    figures["f06 MB per model"] = size
    figures["load average before"] = os.getloadavg()[0]
    runs = {}
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        runs["1 worker"] = _command(fixed, tmp / "serial", "--jobs", "1")
        runs["2 workers"] = _command(fixed, tmp / "pool", "--jobs", "2")
        try:
            with _Cluster(tmp) as address:
                runs["dask 2 workers"] = _command(fixed, tmp / "dask", "--scheduler", address)
        except (ImportError, RuntimeError) as e:
            figures["dask"] = f"not run: {e}"
        same = all(
            (tmp / "serial" / f"d{d:03d}.h5").read_bytes()
            == (tmp / k / f"d{d:03d}.h5").read_bytes()
            for d in range(DISPERSIONS)
            for k in ("pool", "dask")
            if (tmp / k).is_dir()
        )
        half = _command(manifests["fixed", "half"], tmp / "half", "--jobs", "2")
        joint = {
            part: _command(manifests["joint", part], tmp / f"joint-{part}", "--jobs", "2")
            for part in ("half", "all")
        }
    for name, r in runs.items():
        figures[f"{name}: models/s"] = n / r["seconds"]
        figures[f"{name}: coordinator peak RSS MiB"] = r["rss_MiB"]
        if r["failed"]:
            figures[f"{name}: failed"] = r["failed"]
    one, two = runs["1 worker"], runs["2 workers"]
    figures["2 workers / 1 worker (aim >= 1.7)"] = one["seconds"] / two["seconds"]
    if "dask 2 workers" in runs:
        figures["dask / process pool (aim >= 0.85)"] = (
            two["seconds"] / runs["dask 2 workers"]["seconds"]
        )
    per_model = one["seconds"] / n
    figures["per-model cost, 1-worker command (start-up included), ms"] = per_model * 1e3
    figures["reader time of its files, median ms"] = statistics.median(read) * 1e3
    figures["per-model cost / reader time (aim <= 1.5)"] = per_model / statistics.median(read)
    figures["tables bit-identical across engines"] = same
    figures[
        f"coordinator peak RSS MiB, 2 workers, {DISPERSIONS // 2} / {DISPERSIONS} dispersions"
    ] = f"{half['rss_MiB']:.1f} / {two['rss_MiB']:.1f}"
    figures[
        f"joint selection (method auto), 2 workers, {DISPERSIONS // 2} / {DISPERSIONS} "
        "dispersions: seconds"
    ] = f"{joint['half']['seconds']:.2f} / {joint['all']['seconds']:.2f}"
    figures["  coordinator peak RSS MiB"] = (
        f"{joint['half']['rss_MiB']:.1f} / {joint['all']['rss_MiB']:.1f}"
    )
    figures["load average after"] = os.getloadavg()[0]
    return figures


if __name__ == "__main__":
    for k, v in run().items():
        print(f"  {k}: {v:.4g}" if isinstance(v, float) else f"  {k}: {v}")
