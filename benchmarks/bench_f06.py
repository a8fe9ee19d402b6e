"""Throughput of the f06 reader against a plain line-by-line reader.

``run(tmpdir, size_mb=200)`` writes an f06 of at least ``size_mb`` MB laid out as Nastran prints
it (page headers, an eigenvalue table, eigenvector headers repeated on every page a mode runs
over, data lines without trailing blanks as in real files, exact zeros as ``0.0``), reads it
with :func:`lsqi_prep.readers.f06.read` and with the baseline below, checks that both read the
same numbers, and reads it once more keeping 60 points to measure peak memory.

MB/s are given for wall-clock and for CPU time (all threads of the process: the reader hashes
the file on a second thread).  On a shared machine the CPU figures are the fairer comparison.
Both readers run in the same process, in alternation, and each figure is the best of its runs
(load from other processes only adds time); the medians and the load average are reported
with them, and ``sha256_cpu_s``, the CPU time of the file's digest (part of the reader's,
which the baseline does not compute).

The whole command is timed too, as a user runs it: ``lsqi-prep inspect --json FILE`` against
``python bench_f06.py --baseline FILE`` (the baseline reader in a process of its own), each the
operating system's account of the finished process, start-up and imports included; and
``lsqi-prep --help`` and ``lsqi-prep inspect --help`` for the start-up alone.
Run ``python benchmarks/bench_f06.py [size_mb]``.
"""

from __future__ import annotations

import sys
import tracemalloc
from pathlib import Path

import numpy as np

from lsqi_prep.readers import f06

sys.path.insert(0, str(Path(__file__).resolve().parent))  # also when loaded by file path
from timing import compare as _compare  # noqa: E402
from timing import hash_cpu as _hash_cpu  # noqa: E402
from timing import process as _process  # noqa: E402
from timing import ratios as _ratios  # noqa: E402
from timing import timed as _timed  # noqa: E402

LINES_PER_PAGE = 50
COLS = (
    "      POINT ID.   TYPE          T1             T2             T3             R1"
    "             R2             R3"
)


def _page_header(page: int) -> list[str]:
    return [
        f"1    BENCHMARK MODEL                                        JULY   1, 2024  "
        f"MSC Nastran  1/ 1/24   PAGE {page:>5}",
        "     GENERATED FOR READER THROUGHPUT",
        "0" + " " * 107 + "SUBCASE 1",
    ]


def _fmt(v: float) -> str:
    if v == 0.0:
        return " 0.0           "
    s = f"{v:13.6E}"
    return s + "  "


def generate(path: Path, size_mb: float, n_modes: int = 20, seed: int = 0) -> dict:
    """Write a modes f06 of at least ``size_mb`` MB; return its layout."""
    rng = np.random.default_rng(seed)
    line_bytes = 113  # a data line with its newline, at most 115; page headers come on top
    n_points = int(np.ceil(size_mb * 1e6 / (n_modes * line_bytes)))
    ids = np.cumsum(rng.integers(1, 4, n_points)) + 100
    eig = np.sort(rng.uniform(1.0, 1e6, n_modes))
    gm = rng.uniform(0.5, 2.0, n_modes)
    page = 1
    with open(path, "w") as f:
        f.write("\n".join(_page_header(page)) + "\n \n")
        f.write("                                              R E A L   E I G E N V A L U E S\n")
        f.write(
            "   MODE    EXTRACTION      EIGENVALUE            RADIANS             CYCLES"
            "            GENERALIZED         GENERALIZED\n"
        )
        f.write(
            "    NO.       ORDER                                                          "
            "             MASS              STIFFNESS\n"
        )
        for m in range(n_modes):
            w = np.sqrt(eig[m])
            f.write(
                f"{m + 1:>9}{m + 1:>10}        {eig[m]:12.6E}        {w:12.6E}        "
                f"{w / 2 / np.pi:12.6E}        {gm[m]:12.6E}        {gm[m] * eig[m]:12.6E}\n"
            )
        for m in range(n_modes):
            vals = rng.standard_normal((n_points, 6))
            vals[rng.random((n_points, 6)) < 0.1] = 0.0  # Nastran prints exact zeros as 0.0
            for p0 in range(0, n_points, LINES_PER_PAGE):
                page += 1
                head = _page_header(page) + [
                    f"      EIGENVALUE =  {eig[m]:12.6E}",
                    f"          CYCLES =  {np.sqrt(eig[m]) / 2 / np.pi:12.6E}         "
                    f"R E A L   E I G E N V E C T O R   N O .{m + 1:>11}",
                    " ",
                    COLS,
                ]
                body = [  # Nastran drops the trailing blanks of a line
                    (f" {ids[i]:>13}      G     " + "".join(_fmt(v) for v in vals[i])).rstrip()
                    for i in range(p0, min(p0 + LINES_PER_PAGE, n_points))
                ]
                f.write("\n".join(head + body) + "\n")
    return {"n_points": n_points, "n_modes": n_modes, "ids": ids}


def baseline_read(path: Path) -> dict:
    """A straightforward reader: one Python pass over the lines, ``float`` per field.

    Returns ``{mode: (point_ids, values (n, 6))}`` for the real eigenvectors of the file.
    """
    out: dict = {}
    mode = None
    in_table = False
    with open(path) as f:
        for line in f:
            if "R E A L   E I G E N V E C T O R   N O ." in line:
                mode = int(line.split("N O .")[1])
                out.setdefault(mode, ([], []))
                in_table = True
                continue
            if not in_table:
                continue
            if len(line) > 26 and line[20] in "GSE" and line[1:14].strip().isdigit():
                pid = int(line[1:14])
                row = []
                for k in range(6):
                    field = line[26 + 15 * k : 41 + 15 * k].strip()
                    row.append(float(field) if field else np.nan)
                out[mode][0].append(pid)
                out[mode][1].append(row)
            elif line.startswith("1"):
                in_table = False  # a page break: the next page repeats the header
    return {m: (np.array(p), np.array(v)) for m, (p, v) in out.items()}


def run(tmpdir, size_mb: float = 200, rounds: int = 3) -> dict:
    """Generate, time and compare; return the figures (MB/s, ratio, peak MiB of the filter).

    Times are the best of ``2 * rounds`` reads with the reader and ``rounds`` with the
    baseline, interleaved (see :func:`_compare`); the medians are given too, and the ratio of
    each round (``speedup_*_rounds``).
    """
    path = Path(tmpdir) / "bench_modes.f06"
    layout = generate(path, size_mb)
    mb = path.stat().st_size / 1e6
    if mb < size_mb:
        raise RuntimeError(f"generated {mb:.1f} MB, expected at least {size_mb} MB")
    f06.read(path)  # warm-up: the file in the page cache, the modules imported
    t = _compare(lambda: f06.read(path), lambda: baseline_read(path), rounds)
    (ms,), base = t.pop("fast"), t.pop("base")
    for j, m in enumerate(ms.mode_ids.tolist()):  # both readers must read the same numbers
        pids, vals = base[m]
        if not (
            np.array_equal(pids, ms.point_ids) and np.array_equal(vals.reshape(-1), ms.shapes[:, j])
        ):
            raise RuntimeError(f"readers disagree on mode {m}")
    del ms, base
    rng = np.random.default_rng(1)
    keep = rng.choice(layout["ids"], 60, replace=False)
    t_filter, c_filter, _ = _timed(lambda: f06.read(path, points=keep))
    tracemalloc.start()  # tracing slows the read down: timed separately above
    (small,) = f06.read(path, points=keep)
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    if small.point_ids.size != 60:
        raise RuntimeError("the point filter kept the wrong points")
    whole = _whole_command(path, rounds)
    return {
        "file_mb": round(mb, 1),
        "n_points": layout["n_points"],
        "n_modes": layout["n_modes"],
        "timing": f"best of {t['fast_runs']} (reader) and {t['base_runs']} (baseline), interleaved",
        "load_avg_1min": f"{t['load_before']:.2f} before, {t['load_after']:.2f} after",
        "fast_wall_s": round(t["fast_wall"], 3),
        "fast_cpu_s": round(t["fast_cpu"], 3),
        "fast_cpu_s_median": round(t["fast_cpu_median"], 3),
        "fast_mb_per_s": round(mb / t["fast_wall"], 1),
        "fast_mb_per_cpu_s": round(mb / t["fast_cpu"], 1),
        "baseline_wall_s": round(t["base_wall"], 3),
        "baseline_cpu_s": round(t["base_cpu"], 3),
        "baseline_cpu_s_median": round(t["base_cpu_median"], 3),
        "baseline_mb_per_s": round(mb / t["base_wall"], 1),
        "baseline_mb_per_cpu_s": round(mb / t["base_cpu"], 1),
        "speedup_wall": round(t["base_wall"] / t["fast_wall"], 1),
        "speedup_cpu": round(t["base_cpu"] / t["fast_cpu"], 1),
        "speedup_cpu_median": round(t["base_cpu_median"] / t["fast_cpu_median"], 1),
        "speedup_wall_rounds": _ratios(t["wall_ratios"]),
        "speedup_cpu_rounds": _ratios(t["cpu_ratios"]),
        "sha256_cpu_s": round(_hash_cpu(path), 3),
        "filter_60_points_wall_s": round(t_filter, 3),
        "filter_60_points_cpu_s": round(c_filter, 3),
        "filter_60_points_peak_mib": round(peak / 2**20, 1),
        "full_shapes_mib": round(layout["n_points"] * 6 * layout["n_modes"] * 8 / 2**20, 1),
        **whole,
    }


def _lsqi_prep() -> list[str]:
    """The ``lsqi-prep`` command beside this interpreter (as installed), else ``-m``."""
    script = Path(sys.executable).with_name("lsqi-prep")
    return [str(script)] if script.exists() else [sys.executable, "-m", "lsqi_prep.cli"]


def _whole_command(path: Path, rounds: int) -> dict:
    """``lsqi-prep inspect --json`` against the baseline reader's process, whole processes."""
    mb = path.stat().st_size / 1e6
    inspect = [*_lsqi_prep(), "inspect", "--json", str(path)]
    base = [sys.executable, str(Path(__file__).resolve()), "--baseline", str(path)]
    _process(inspect)  # warm-up
    t = _compare(inspect, base, rounds, measure=_process)
    start = {}
    for name, argv in (
        ("help", [*_lsqi_prep(), "--help"]),
        ("inspect_help", [*_lsqi_prep(), "inspect", "--help"]),
    ):
        runs = [_process(argv)[:2] for _ in range(5)]
        start[f"startup_{name}_wall_s"] = round(min(w for w, _ in runs), 3)
    return {
        "command": "lsqi-prep inspect --json FILE vs python bench_f06.py --baseline FILE",
        "command_timing": f"best of {t['fast_runs']} and {t['base_runs']} runs, interleaved",
        "command_load_avg_1min": f"{t['load_before']:.2f} before, {t['load_after']:.2f} after",
        "command_wall_s": round(t["fast_wall"], 3),
        "command_cpu_s": round(t["fast_cpu"], 3),
        "command_mb_per_s": round(mb / t["fast_wall"], 1),
        "baseline_command_wall_s": round(t["base_wall"], 3),
        "baseline_command_cpu_s": round(t["base_cpu"], 3),
        "command_speedup_wall": round(t["base_wall"] / t["fast_wall"], 1),
        "command_speedup_cpu": round(t["base_cpu"] / t["fast_cpu"], 1),
        "command_speedup_wall_median": round(t["base_wall_median"] / t["fast_wall_median"], 1),
        "command_speedup_wall_rounds": _ratios(t["wall_ratios"]),
        "command_speedup_cpu_rounds": _ratios(t["cpu_ratios"]),
        **start,
    }


if __name__ == "__main__":
    import tempfile

    if sys.argv[1:2] == ["--baseline"]:  # the baseline reader as a command of its own
        read = baseline_read(Path(sys.argv[2]))
        print(f"{len(read)} modes")
        sys.exit(0)
    size = float(sys.argv[1]) if len(sys.argv) > 1 else 200
    with tempfile.TemporaryDirectory() as d:
        for k, v in run(d, size).items():
            print(f"{k:>28}: {v}")
