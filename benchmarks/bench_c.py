"""The C runtime's figures for ``make bench``: open, form and apply at the paper's size.

Builds a two-model table (53 gridpoints x 2 lateral components, 16 modes: the size of
``run.bench_apply``) from CSV mode sets with ``lsqi-prep build``, then runs ``build/c/lsqi-bench``
(``benchmarks/lsqi_bench.c``, built by ``make c-bench``) on the transition ``a -> b`` with one
state, and times the Python runtime's ``apply`` on the same transition and state beside it.
"""

from __future__ import annotations

import statistics
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
BENCH = ROOT / "build" / "c" / "lsqi-bench"
N_GRID, K = 53, 16

MANIFEST = f"""\
format: lsqi-prep-manifest/1
models:
  - {{name: a, time: 0.0, source: a.csv}}
  - {{name: b, time: 10.0, source: b.csv}}
modes: {{count: {K}}}
gridpoints: {{ranges: [[1, {N_GRID}]]}}
components: [2, 3]
"""


def _modeset(rng, omega):
    from lsqi_prep.modeset import ModeSet

    x = np.linspace(0.0, 1.0, 2 * N_GRID)[:, None]
    n = np.arange(1, K + 1)[None, :]
    shapes = np.sin(np.pi * (n + 0.5) * x + 0.3 * n) + 0.05 * rng.standard_normal((2 * N_GRID, K))
    pids = np.arange(1, N_GRID + 1)
    return ModeSet(
        point_ids=pids,
        point_types=["G"] * N_GRID,
        dofs=np.array([(p, c) for p in pids for c in (2, 3)]),
        shapes=shapes,
        mode_ids=np.arange(1, K + 1),
        eigenvalues=omega**2,
        generalized_mass=np.ones(K),
        normalization="mass",
    )


def _table(tmp: Path, rng) -> Path:
    from lsqi_prep.readers.csv import write

    write(_modeset(rng, np.geomspace(12.0, 400.0, K)), tmp / "a.csv")
    write(_modeset(rng, np.geomspace(12.5, 410.0, K)), tmp / "b.csv")
    (tmp / "m.yaml").write_text(MANIFEST, encoding="utf-8")
    table = tmp / "bench.h5"
    cli = Path(sys.executable).with_name("lsqi-prep")
    subprocess.run(
        [str(cli), "build", str(tmp / "m.yaml"), "-o", str(table)], check=True, capture_output=True
    )
    return table


def run(tmp: Path) -> dict:
    """The figures, as ``{name: text}``."""
    if not BENCH.exists():
        return {"skipped": f"{BENCH.relative_to(ROOT)} not built (no C compiler or HDF5 C library)"}
    from lsqi_prep import runtime

    rng = np.random.default_rng(2012)
    path = _table(tmp, rng)
    eta, eta_dot = rng.standard_normal(K) * 1e-3, rng.standard_normal(K) * 1e-2
    state = " ".join(repr(float(v)) for v in (*eta, *eta_dot))
    out = subprocess.run(
        [str(BENCH), str(path), "a", "b"], input=state, capture_output=True, text=True, check=True
    ).stdout
    rows = {line.split()[0]: line.split()[1:] for line in out.splitlines()}

    tr = runtime.load(path).transition("a", "b")
    times = []
    for _ in range(101):
        t0 = time.process_time()
        for _ in range(100):
            tr.apply(eta, eta_dot)
        times.append((time.process_time() - t0) / 100)
    python_apply = statistics.median(times)
    d = tr.apply(eta, eta_dot).diagnostics

    def us(name, which=0):
        return float(rows[name][which]) * 1e6

    def figure(name, scale=1.0, unit="us"):
        return f"least {us(name) / scale:.3f} {unit}, median {us(name, 1) / scale:.3f} {unit}"

    it_d, it_v = rows["iterations"]
    return {
        "size": f"{N_GRID} gridpoints x 2 components, {K} modes (table {path.stat().st_size} B)",
        "clock": "this thread's CPU time; least and median over 21 rounds",
        "open (read and check the whole table)": figure("open", 1e3, "ms"),
        "form (lsqi; W, pinv matrix, root-find constants)": figure("form"),
        "apply lsqi with diagnostics": (
            f"{figure('apply_lsqi')} ({rows['apply_lsqi'][3]} calls a round; root-find "
            f"iterations {it_d} / {it_v}, Python {d.displacement_iterations} / "
            f"{d.velocity_iterations})"
        ),
        "apply lsqi without diagnostics": figure("apply_lsqi_no_diagnostics"),
        "apply pinv with diagnostics": figure("apply_pinv"),
        "Python apply lsqi, same transition and state": (
            f"least {min(times) * 1e6:.1f} us, median {python_apply * 1e6:.1f} us "
            "(process CPU time, 101 rounds of 100 calls)"
        ),
    }
