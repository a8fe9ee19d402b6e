"""Timing helpers shared by the reader benchmarks (``bench_f06.py``, ``bench_punch.py``)."""

from __future__ import annotations

import hashlib
import os
import statistics
import subprocess
import tempfile
import time


def timed(fn) -> tuple[float, float, object]:
    """Wall and CPU (this process, all threads) seconds of one call of ``fn``, and its result."""
    t, c = time.perf_counter(), time.process_time()
    result = fn()
    return time.perf_counter() - t, time.process_time() - c, result


def hash_cpu(path) -> float:
    """CPU seconds of the SHA-256 of the file (the provenance digest the reader computes on a
    second thread and the baseline does not compute): least of three."""
    best = float("inf")
    for _ in range(3):
        c = time.process_time()
        with open(path, "rb") as f:
            hashlib.file_digest(f, "sha256")
        best = min(best, time.process_time() - c)
    return best


def process(argv) -> tuple[float, float, None]:
    """Wall and CPU seconds (user + system of the child, all its threads) of one run of the
    command ``argv``, as the operating system accounts the finished process."""
    with tempfile.TemporaryFile() as err:
        t = time.perf_counter()
        child = subprocess.Popen(argv, stdout=subprocess.DEVNULL, stderr=err)
        _, status, usage = os.wait4(child.pid, 0)
        wall = time.perf_counter() - t
        child.returncode = os.waitstatus_to_exitcode(status)
        if child.returncode != 0:
            err.seek(0)
            raise RuntimeError(f"{argv} exited {child.returncode}: {err.read().decode()[-500:]}")
    return wall, usage.ru_utime + usage.ru_stime, None


def compare(fast, base, rounds: int, fast_per_round: int = 2, measure=timed) -> dict:
    """Time ``fast`` and ``base`` in alternation: ``rounds`` times ``fast_per_round`` calls of
    ``fast`` then one of ``base``, so that both see the same machine load.

    The figures are the best (least) wall and CPU seconds of each over its calls: load from
    other processes only ever adds time, so the least is the steadiest estimate of either
    reader's own cost (the convention of ``timeit``).  Also gives the medians, the 1-minute
    load average before and after, and the ratio of each round (``base`` over the quicker
    ``fast`` call of the same round; ``wall_ratios`` and ``cpu_ratios``), which shows how far
    the ratio moves within one run.  ``measure(fn) -> (wall, cpu, result)`` times one call:
    :func:`timed` in this process, or ``lambda argv: process(argv)`` for whole commands.
    """
    times: dict = {"fast": [], "base": []}
    out: dict = {"load_before": os.getloadavg()[0], "wall_ratios": [], "cpu_ratios": []}
    for _ in range(rounds):
        for _ in range(fast_per_round):
            out["fast"] = None  # each run starts without the last one's result in memory
            w, c, out["fast"] = measure(fast)
            times["fast"].append((w, c))
        out["base"] = None
        w, c, out["base"] = measure(base)
        times["base"].append((w, c))
        this = times["fast"][-fast_per_round:]
        out["wall_ratios"].append(w / min(x[0] for x in this))
        out["cpu_ratios"].append(c / min(x[1] for x in this))
    out["load_after"] = os.getloadavg()[0]
    for k, v in times.items():
        wall, cpu = zip(*v, strict=True)
        out[k + "_runs"] = len(v)
        out[k + "_wall"], out[k + "_cpu"] = min(wall), min(cpu)
        out[k + "_wall_median"] = statistics.median(wall)
        out[k + "_cpu_median"] = statistics.median(cpu)
    return out


def ratios(values) -> str:
    """Per-round ratios as printed: ``"5.8, 6.1, 6.0"``."""
    return ", ".join(f"{v:.1f}" for v in values)
