"""Time and peak memory of gridpoint selection on large random mode sets.

Full size: 100,000 candidate points x 2 lateral components x 100 modes x 10 models, float64
(1.6 GB of shapes, all held in memory: every greedy step scores every model).  Shapes are
Gaussian with columns scaled to about unit norm ("orthonormal-ish").  Peak memory is measured
with tracemalloc (numpy reports its buffers to it) from after the data are built, so it is
the selection's own working memory on top of the inputs.

Run: ``.venv/bin/python benchmarks/bench_select.py [full|small]``; ``benchmarks/run.py`` (``make
bench``) calls :func:`run` with ``quick=True`` under ``LSQI_BENCH_QUICK=1``.  ``peak_rss_MiB``
is the process's peak resident size so far (inputs included), from ``getrusage``.
"""

from __future__ import annotations

import json
import resource
import sys
import time
import tracemalloc

import numpy as np

from lsqi_prep.gridpoints.dopt import dopt_order
from lsqi_prep.gridpoints.quality import fit_quality
from lsqi_prep.gridpoints.select import select_points


def _blocks(n_points, n_comp, n_modes, n_models, seed):
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n_models):
        b = rng.standard_normal((n_points, n_comp, n_modes))
        b *= 1.0 / np.sqrt(n_points * n_comp)
        out.append(b)
    return out


def _measure(fn):
    tracemalloc.start()
    tracemalloc.reset_peak()
    t = time.perf_counter()
    value = fn()
    dt = time.perf_counter() - t
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    return value, dt, peak / 2**20


def _peak_rss_mib() -> float:
    # ru_maxrss is in KiB on Linux (bytes on macOS).
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return rss / (2**20 if sys.platform == "darwin" else 2**10)


def run(size: str = "full", quick: bool = False) -> dict:
    """Benchmark figures as a dict (seconds, MiB); ``quick`` means ``size="small"``."""
    if quick:
        size = "small"
    if size == "full":
        dims = dict(n_points=100_000, n_comp=2, n_modes=100, n_models=10)
        small = dict(n_points=10_000, n_comp=2, n_modes=100, n_models=2)
    else:
        dims = dict(n_points=10_000, n_comp=2, n_modes=50, n_models=3)
        small = dict(n_points=2_000, n_comp=2, n_modes=50, n_models=2)
    out: dict = {"dims": dims}
    t = time.perf_counter()
    blocks = _blocks(**dims, seed=1)
    out["generate_s"] = time.perf_counter() - t
    out["input_MiB"] = sum(b.nbytes for b in blocks) / 2**20
    n, c, k = dims["n_points"], dims["n_comp"], dims["n_modes"]
    count = int(np.ceil(np.ceil(1.5 * k) / c))
    none = np.zeros(0, np.int64)

    order, dt, peak = _measure(lambda: dopt_order(blocks, count, none, lazy=True)[0])
    out["dopt_greedy"] = {"points": int(order.size), "seconds": dt, "peak_MiB": peak}
    q = fit_quality(blocks, order)
    out["dopt_greedy"]["worst_cond"] = q.worst_cond
    out["dopt_greedy"]["peak_rss_MiB"] = _peak_rss_mib()

    res, dt, peak = _measure(lambda: select_points(blocks, np.arange(1, n + 1), refine="auto"))
    out["select_points_default"] = {
        "seconds": dt,
        "peak_MiB": peak,
        "refined": res.refined,
        "worst_cond": res.chosen.worst_cond,
        "evenly_spaced_worst_cond": res.evenly_spaced.worst_cond,
        "all_candidates_worst_cond": res.all_candidates.worst_cond,
        "peak_rss_MiB": _peak_rss_mib(),
    }
    del blocks[1:]  # free most of the 1.6 GB; one model stays for the single-model figure

    order, dt, peak = _measure(lambda: dopt_order(blocks, count, none, lazy=True)[0])
    out["dopt_greedy_one_model"] = {"points": int(order.size), "seconds": dt, "peak_MiB": peak}
    blocks.clear()

    # EfI, QR and the exchange pass cost far more per candidate: a smaller set.
    sb = _blocks(**small, seed=2)
    pids = np.arange(1, small["n_points"] + 1)
    out["small_dims"] = small
    for method in ("dopt", "efi", "qr"):
        r, dt, peak = _measure(lambda m=method: select_points(sb, pids, method=m, refine=False))
        out[f"small_{method}"] = {
            "seconds": dt,
            "peak_MiB": peak,
            "worst_cond": r.chosen.worst_cond,
        }
    # The condition-number exchange re-scores swaps pairwise: a smaller pool still.
    n_x = small["n_points"] // 5
    xb = [b[:n_x] for b in sb]
    r, dt, peak = _measure(lambda: select_points(xb, pids[:n_x], method="dopt", refine=True))
    out["exchange_dims"] = {**small, "n_points": n_x}
    out["exchange_dopt_refined"] = {
        "seconds": dt,
        "peak_MiB": peak,
        "worst_cond": r.chosen.worst_cond,
    }
    return out


if __name__ == "__main__":
    print(json.dumps(run(sys.argv[1] if len(sys.argv) > 1 else "full"), indent=2))
