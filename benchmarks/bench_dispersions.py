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
The Dask cluster's workers are started without Dask's statistical profiler, as the README
says to start them; a last phase runs the process pool and a cluster with the profiler on
(Dask's default) in turns, for what a user gets who starts the workers as they come.  The
command's peak resident memory is the coordinator's own (``VmHWM`` of its
``/proc/self/status`` when it exits; the workers are other processes): ``getrusage`` of a child
would also count the peak of the process that started it, which the kernel carries over an
``exec``.  The coordinator's memory is measured on half the dispersions and on all of them, with
the manifest's fixed gridpoints and with a joint selection (``method: auto``), whose sample's
candidate rows the coordinator holds while it chooses.  The reader time of a model is the time
the readers take for its f06 (with the build's point filter) and its bulk data, each read
afresh, measured in this process in every round beside the commands; the per-model ratio is
the median of the rounds' ratios (each round's 1-worker command over that round's readers).
The package's modules are byte-compiled first, as an installed package's are (pip compiles
them): a checkout run with ``PYTHONDONTWRITEBYTECODE=1`` would otherwise compile every module
it imports at every start, a cost no user's command has (``benchmarks/run.py`` does the same
for all of ``make bench``).

Every timed command runs ``REPEAT`` times, the engines taking turns (the pool right after the
1-worker command, Dask right after the pool), and the figures are the medians; each ratio is the
median of the rounds' own ratios, so that a change of the machine's pace between rounds does not
enter it. Beside the engines, the same work split into two independent ``--jobs 1`` commands
(the first and the second half of the dispersions) run at the same time gives what two cores of
this machine deliver on this work with no coordination at all: the ceiling any two-worker engine
can reach here (two processes of this kind share memory bandwidth and caches, and a virtual
machine's cores may be shared with its neighbours). The 1-worker command over one dispersion, in
the same turns, gives the part of a command that no engine spreads over workers (interpreter
start, imports, the manifest, the first use of the build, the index: the one-dispersion command
less one dispersion's share of the whole set's), and with it the bound a two-worker command has
with that fixed cost even on a machine whose two cores never slow each other (Amdahl's law). Set
``LSQI_BENCH_QUICK=1`` for a 20-model set run once.
"""

from __future__ import annotations

import compileall
import json
import os
import shutil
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
#: Runs of each timed command (the medians are reported).
REPEAT = 1 if QUICK else 5

#: The command, with its peak resident memory and its own CPU seconds (every thread of it, not
#: its workers) written to the file named in LSQI_BENCH_PEAK as it exits.  It runs the installed
#: ``lsqi-prep`` script itself as ``__main__``, so that the pool's workers start as a user's do
#: (each imports the script, and with it the command line, before its first task).
_RUNNER = """
import atexit, os, sys

def _peak():
    try:
        with open("/proc/self/status") as f:
            kb = next(int(l.split()[1]) for l in f if l.startswith("VmHWM:"))
    except (OSError, StopIteration):
        return
    t = os.times()
    with open(os.environ["LSQI_BENCH_PEAK"], "w") as f:
        f.write(f"{kb / 1024} {t.user + t.system}")

atexit.register(_peak)
import runpy
sys.argv[0] = os.environ["LSQI_BENCH_SCRIPT"]
runpy.run_path(sys.argv[0], run_name="__main__")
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


def _manifest(models: list[str], span: tuple[int, int], gridpoints: str) -> str:
    return (
        "format: lsqi-prep-manifest/1\n"
        f"dispersions: {{range: [{span[0]}, {span[1]}], table: 'd{{dispersion:03d}}.h5'}}\n"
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
    half = DISPERSIONS // 2
    spans = {
        "all": (0, DISPERSIONS - 1),
        "half": (0, half - 1),
        "rest": (half, DISPERSIONS - 1),
        "one": (0, 0),
    }
    manifests = {
        (kind, part): folder / f"{kind}-{part}.yaml"
        for kind in ("fixed", "joint")
        for part in spans
    }
    names = [f"t{10 * ti:03d}" for ti in range(FLIGHT_TIMES)]
    if not ((folder / "KEY").is_file() and (folder / "KEY").read_text() == key):
        folder.mkdir(parents=True, exist_ok=True)
        xs = np.linspace(0.0, LENGTH, GRIDS)
        points = {1001 + i: (float(x), 0.0, 0.0) for i, x in enumerate(xs)}
        for ti, name in enumerate(names):
            nastran.write_bdf(points, folder / f"{name}.bdf")
            for d in range(DISPERSIONS):
                sub = folder / f"d{d:03d}"
                sub.mkdir(exist_ok=True)
                nastran.write_f06(_modeset(ti, d), sub / f"{name}.f06", norm="max")
        (folder / "KEY").write_text(key)
    models = [
        f'  - {{name: {name}, time: {10.0 * ti}, source: "d{{dispersion:03d}}/{name}.f06", '
        f"geometry: {name}.bdf}}"
        for ti, name in enumerate(names)
    ]
    fit = [1001 + i for i in range(0, GRIDS, FIT_EVERY)]
    grids = {"fixed": f"{{ids: {fit}}}", "joint": f"{{method: auto, count: {len(fit)}}}"}
    for (kind, part), path in manifests.items():
        path.write_text(_manifest(models, spans[part], grids[kind]))
    return manifests


def _start(manifest: Path, out: Path, *engine: str):
    """Start one ``lsqi-prep build`` run: ``(process, peak file, command)``."""
    if out.exists():
        shutil.rmtree(out)
    peak = out.parent / f"{out.name}.peak"
    # A fixed table time, so the engines' tables can be compared byte for byte.
    env = {
        **os.environ,
        "SOURCE_DATE_EPOCH": "1704067200",
        "LSQI_BENCH_PEAK": str(peak),
        "LSQI_BENCH_SCRIPT": str(Path(sys.executable).parent / "lsqi-prep"),
    }
    cmd = [sys.executable, "-c", _RUNNER, "build", str(manifest), "-o", str(out), "--quiet"]
    p = subprocess.Popen(
        [*cmd, *engine], stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=env
    )
    return p, peak, " ".join([*cmd[3:], *engine])


def _finish(run, out: Path) -> dict:
    p, peak, what = run
    text, _ = p.communicate(timeout=900)
    if p.returncode != 0:
        raise RuntimeError(f"{what}: exit {p.returncode}: {text}")
    index = json.loads((out / "index.json").read_text())
    rss, cpu = peak.read_text().split() if peak.is_file() else ("nan", "nan")
    return {"rss_MiB": float(rss), "cpu_s": float(cpu), "failed": index["summary"]["failed"]}


def _command(manifest: Path, out: Path, *engine: str) -> dict:
    """Wall seconds and the coordinator's peak RSS of one ``lsqi-prep build`` run."""
    t0 = time.perf_counter()
    result = _finish(_start(manifest, out, *engine), out)
    return {"seconds": time.perf_counter() - t0, **result}


def _halves_at_once(first: Path, rest: Path, out: Path) -> dict:
    """Wall seconds until two independent ``--jobs 1`` commands over the two halves of the
    dispersions, started together, have both ended."""
    t0 = time.perf_counter()
    runs = [_start(first, out / "first", "--jobs", "1"), _start(rest, out / "rest", "--jobs", "1")]
    try:
        parts = zip(runs, ("first", "rest"), strict=True)
        failed = sum(_finish(r, out / name)["failed"] for r, name in parts)
    finally:
        for p, _, _ in runs:
            if p.poll() is None:
                p.kill()
                p.wait()
    return {
        "seconds": time.perf_counter() - t0,
        "rss_MiB": float("nan"),
        "cpu_s": float("nan"),
        "failed": failed,
    }


def _median(runs: list[dict]) -> dict:
    """The run of median wall time (its memory and failures with it)."""
    return sorted(runs, key=lambda r: r["seconds"])[len(runs) // 2]


class _Cluster:
    """A scheduler and two single-threaded workers on 127.0.0.1, stopped on exit; the workers
    without Dask's statistical profiler (as the README says to start them) unless
    ``profiler``."""

    def __init__(self, folder: Path, profiler: bool = False):
        self.folder, self.procs = folder, []
        self.env = dict(os.environ)
        if not profiler:
            self.env["DASK_DISTRIBUTED__WORKER__PROFILE__ENABLED"] = "False"

    def __enter__(self) -> str:
        dask = str(Path(sys.executable).parent / "dask")
        local = ["--dashboard-address", "127.0.0.1:0"]
        self.folder.mkdir(parents=True, exist_ok=True)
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
                    env=self.env,
                    **quiet,
                )
            )
        import distributed

        with distributed.Client(address, timeout=120) as c:
            c.wait_for_workers(2, timeout=120)
        return address

    def cpu_seconds(self) -> float:
        """CPU seconds the workers have used so far (each ``dask worker`` with the process it
        starts), from psutil, which Dask itself depends on."""
        import psutil

        total = 0.0
        for p in self.procs[1:]:
            proc = psutil.Process(p.pid)
            for q in [proc, *proc.children(recursive=True)]:
                t = q.cpu_times()
                total += t.user + t.system
        return total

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
    compileall.compile_dir(ROOT / "lsqi_prep", quiet=1)
    manifests = generate(ROOT / "build" / "bench-dispersions")
    fixed = manifests["fixed", "all"]
    n = FLIGHT_TIMES * DISPERSIONS
    reads = []  # per round: the median reader time of a model
    figures = {"models": n, "grids": GRIDS, "modes": MODES}
    sources = [
        fixed.parent / f"d{d:03d}" / f"t{10 * ti:03d}.f06"
        for ti in range(FLIGHT_TIMES)
        for d in range(DISPERSIONS)
    ]
    size = sum(p.stat().st_size for p in sources) / n / 1e6
    figures["f06 MB per model"] = size
    figures["load average before"] = os.getloadavg()[0]
    samples: dict[str, list] = {}
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        (tmp / "halves").mkdir()
        commands = {
            "1 worker": lambda: _command(fixed, tmp / "serial", "--jobs", "1"),
            "2 workers": lambda: _command(fixed, tmp / "pool", "--jobs", "2"),
            "1 worker, one dispersion": lambda: _command(
                manifests["fixed", "one"], tmp / "one", "--jobs", "1"
            ),
            "two 1-worker commands on halves at once": lambda: _halves_at_once(
                manifests["fixed", "half"], manifests["fixed", "rest"], tmp / "halves"
            ),
        }
        cluster = _Cluster(tmp / "cluster")
        try:
            address = cluster.__enter__()
        except (ImportError, RuntimeError) as e:
            cluster.__exit__(None, None, None)  # whatever did start
            cluster = None
            figures["dask"] = f"not run: {e}"
        else:
            commands["dask 2 workers"] = lambda: _on_cluster(cluster, fixed, tmp / "dask", address)
        # Each ratio below compares commands that ran one after the other in a round.
        order = ["1 worker", "2 workers", "dask 2 workers", "1 worker, one dispersion"]
        order += [name for name in commands if name not in order]
        commands = {name: commands[name] for name in order if name in commands}
        try:
            for _ in range(REPEAT):  # the engines take turns, the readers with them
                reads.append(statistics.median(_reader_times(fixed)))
                for name, command in commands.items():
                    samples.setdefault(name, []).append(command())
        finally:
            if cluster is not None:
                cluster.__exit__(None, None, None)
        runs = {name: _median(s) for name, s in samples.items()}
        half = _command(manifests["fixed", "half"], tmp / "half", "--jobs", "2")
        joint = {
            part: _command(manifests["joint", part], tmp / f"joint-{part}", "--jobs", "2")
            for part in ("half", "all")
        }
        profiled = _with_the_profiler(fixed, tmp) if "dask 2 workers" in runs else None
        same = all(
            (tmp / "serial" / f"d{d:03d}.h5").read_bytes()
            == (tmp / k / f"d{d:03d}.h5").read_bytes()
            for d in range(DISPERSIONS)
            for k in ("pool", "dask", "dask-profiled")
            if (tmp / k).is_dir()
        )
    figures["runs of each command (medians below)"] = REPEAT
    for name, r in runs.items():
        if name == "1 worker, one dispersion":
            continue  # not the whole set: only its fixed cost is used, below
        figures[f"{name}: models/s"] = n / r["seconds"]
        if r["rss_MiB"] == r["rss_MiB"]:
            figures[f"{name}: coordinator peak RSS MiB"] = r["rss_MiB"]
        if r["failed"]:
            figures[f"{name}: failed"] = r["failed"]
    one, two = runs["1 worker"], runs["2 workers"]

    def paired(a: str, b: str) -> list[float]:
        """Per round, command ``b``'s seconds over command ``a``'s (a speed-up of a over b)."""
        return [y["seconds"] / x["seconds"] for x, y in zip(samples[a], samples[b], strict=True)]

    # Each ratio is the median of the rounds' own ratios (the two commands ran one after the
    # other), so that a change of the machine's pace between rounds does not enter it.
    rounds = paired("2 workers", "1 worker")
    figures["2 workers / 1 worker (aim >= 1.7)"] = statistics.median(rounds)
    figures["  its rounds"] = ", ".join(f"{x:.2f}" for x in rounds)
    # Above 1 when the 1-worker command's own threads (the inputs' SHA-256 beside the parsing)
    # already use some of the second core.
    figures["1 worker: cores the command keeps busy (its CPU seconds / wall seconds)"] = (
        one["cpu_s"] / one["seconds"]
    )
    halves = "two 1-worker commands on halves at once"
    figures["two halves at once / 1 worker (this machine's ceiling for 2 workers)"] = (
        statistics.median(paired(halves, "1 worker"))
    )
    figures["2 workers / two halves at once (the pool's own efficiency)"] = statistics.median(
        paired("2 workers", halves)
    )
    # What no engine spreads over workers: the 1-worker command's time less its dispersions'
    # share (interpreter, imports, the manifest, each process's first use of the build, the
    # index), from the one-dispersion and the whole-set commands of this run.
    single = runs["1 worker, one dispersion"]["seconds"]
    each = (one["seconds"] - single) / (DISPERSIONS - 1)
    start = single - each
    figures[
        "1 worker: start-up and other fixed cost, s (one-dispersion command less its share)"
    ] = start
    figures["  per dispersion, s"] = each
    figures["bound for 2 workers with that fixed cost and perfect scaling (Amdahl)"] = one[
        "seconds"
    ] / (start + (one["seconds"] - start) / 2)
    # Two workers each keep their own digest thread busy beside their parsing: the second core
    # the 1-worker command borrows is not free for them (an estimate: the command's CPU over
    # wall includes its single-threaded start-up).
    busy = one["cpu_s"] / one["seconds"]
    figures["  and with the 1-worker command's own second-core use (its cores busy, above)"] = one[
        "seconds"
    ] / (start + busy * (one["seconds"] - start) / 2)
    if "dask 2 workers" in runs:
        rounds = paired("dask 2 workers", "2 workers")
        figures["dask / process pool (aim >= 0.85)"] = statistics.median(rounds)
        figures["  its rounds (dask)"] = ", ".join(f"{x:.2f}" for x in rounds)
    per_model = one["seconds"] / n
    figures["per-model cost, 1-worker command (start-up included), ms"] = per_model * 1e3
    figures["reader time of its files, median ms"] = statistics.median(reads) * 1e3
    # Each round's command against the same round's readers, so that a change of the machine's
    # pace between rounds does not enter the ratio.
    ratios = [r["seconds"] / n / t for r, t in zip(samples["1 worker"], reads, strict=True)]
    figures["per-model cost / reader time (aim <= 1.5)"] = statistics.median(ratios)
    figures["  its rounds (per model)"] = ", ".join(f"{x:.2f}" for x in ratios)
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
    if profiled is not None:
        pool_s, dask_s = profiled
        figures["dask 2 workers with Dask's statistical profiler on (its default): models/s"] = (
            n / statistics.median(d["seconds"] for d in dask_s)
        )
        rounds = [p / d["seconds"] for p, d in zip(pool_s, dask_s, strict=True)]
        figures["  / process pool in the same rounds"] = statistics.median(rounds)
        figures["  its rounds (dask, profiler on)"] = ", ".join(f"{x:.2f}" for x in rounds)
        off = statistics.median(r["workers_cpu_s"] for r in samples["dask 2 workers"])
        on = statistics.median(d["workers_cpu_s"] for d in dask_s)
        figures["dask: the workers' CPU seconds a build, profiler off / on"] = (
            f"{off:.2f} / {on:.2f} ({on / off - 1:+.0%})"
        )
    figures["load average after"] = os.getloadavg()[0]
    return figures


def _with_the_profiler(manifest: Path, tmp: Path) -> tuple[list, list] | None:
    """Seconds of the process pool and of a cluster whose workers run Dask's statistical
    profiler (Dask's default), one after the other in each of ``REPEAT`` rounds: what a user
    gets who starts the workers as they come."""
    cluster = _Cluster(tmp / "cluster-profiled", profiler=True)
    try:
        address = cluster.__enter__()
        pool, dask = [], []
        for _ in range(REPEAT):
            pool.append(_command(manifest, tmp / "pool", "--jobs", "2")["seconds"])
            dask.append(_on_cluster(cluster, manifest, tmp / "dask-profiled", address))
    except (ImportError, RuntimeError):
        return None
    finally:
        cluster.__exit__(None, None, None)
    return pool, dask


def _on_cluster(cluster: _Cluster, manifest: Path, out: Path, address: str) -> dict:
    """:func:`_command` on the cluster, with the CPU seconds its workers spent on it."""
    before = cluster.cpu_seconds()
    result = _command(manifest, out, "--scheduler", address)
    return {**result, "workers_cpu_s": cluster.cpu_seconds() - before}


if __name__ == "__main__":
    for k, v in run().items():
        print(f"  {k}: {v:.4g}" if isinstance(v, float) else f"  {k}: {v}")
