"""``make bench``: the figures the README quotes, measured in one run on this machine.

Prints, in order: GSVD factor times (106 x 16, the paper's size, and 3000 x 100), the median
time of ``Transition.apply`` at the paper's size (53 gridpoints x 2 lateral components, 16
modes), the build time per model of the bundled sample set, and then the reader, C runtime,
gridpoint selection and table-loading benchmarks (``benchmarks/bench_*.py``).  Set
``LSQI_BENCH_QUICK=1`` for small sizes.

The package's modules are byte-compiled first, as pip compiles an installed package: a checkout
run with ``PYTHONDONTWRITEBYTECODE=1`` would otherwise compile every module it imports at every
start of a command, a cost no user's command has, and every whole-command figure (start-up,
``transition --stream``, ``inspect``, the dispersed builds) would carry it.
"""

from __future__ import annotations

import compileall
import importlib.util
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
QUICK = bool(os.environ.get("LSQI_BENCH_QUICK"))


def _median_time(fn, repeat: int, number: int = 1) -> float:
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        for _ in range(number):
            fn()
        times.append((time.perf_counter() - t0) / number)
    return statistics.median(times)


def _interleaved_medians(fns: dict, rounds: int, number: int) -> dict:
    """Per function, the median over ``rounds`` of the time of one call (averaged over
    ``number`` calls), the functions taking turns round by round: a slow spell of a shared
    machine then falls on a few rounds of each instead of on all the rounds of one."""
    times = {name: [] for name in fns}
    for _ in range(rounds):
        for name, fn in fns.items():
            t0 = time.perf_counter()
            for _ in range(number):
                fn()
            times[name].append((time.perf_counter() - t0) / number)
    return {name: statistics.median(t) for name, t in times.items()}


def _beam_like(m: int, k: int, rng) -> np.ndarray:
    """Free-free-beam-like shapes at m rows: smooth, with a decade of conditioning."""
    x = np.linspace(0.0, 1.0, m)[:, None]
    n = np.arange(1, k + 1)[None, :]
    return np.sin(np.pi * (n + 0.5) * x + 0.3 * n) + 0.05 * rng.standard_normal((m, k))


def bench_gsvd(rng) -> list[str]:
    from lsqi_prep import gsvd_factors

    out = []
    for m, k, rep in ((106, 16, 200), (3000, 100, 10)):
        A = _beam_like(m, k, rng)
        w = np.concatenate([np.zeros(2), np.geomspace(6.0, 600.0, k - 2)])
        t = _median_time(lambda A=A, w=w: gsvd_factors(A, w), repeat=rep)
        out.append(
            f"gsvd_factors {m}x{k} (2 rigid columns): median {t * 1e3:.3f} ms over {rep} runs"
        )
    return out


def _model(name, time_s, dofs, shapes, omega):
    """A table record of synthetic mass-normalized shapes, as the build makes them."""
    from lsqi_prep.factors import model_record
    from lsqi_prep.modeset import ModeSet

    pts = np.array(list(dict.fromkeys(dofs[:, 0].tolist())), dtype=np.int64)
    ms = ModeSet(
        point_ids=pts,
        point_types=np.full(pts.size, "G"),
        dofs=dofs,
        shapes=shapes,
        mode_ids=np.arange(1, omega.size + 1),
        eigenvalues=omega**2,
        normalization="mass",
    )
    return model_record(ms, dofs, name=name, time=time_s).record


def bench_apply(rng) -> list[str]:
    from lsqi_prep.runtime import Transition

    n_grid, k = 53, 16
    dofs = np.array([(p, c) for p in range(1, n_grid + 1) for c in (2, 3)], dtype=np.int64)
    m = dofs.shape[0]
    src = _model("a", 0.0, dofs, _beam_like(m, k, rng), np.geomspace(12.0, 400.0, k))
    dst = _model("b", 10.0, dofs, _beam_like(m, k, rng), np.geomspace(12.5, 410.0, k))
    out = []
    t0 = time.perf_counter()
    n_form = 200
    for _ in range(n_form):
        Transition(src, dst, "lsqi", 1.0)
    t_form = (time.perf_counter() - t0) / n_form
    tr = Transition(src, dst, "lsqi", 1.0)
    eta, eta_dot = rng.standard_normal(k) * 1e-3, rng.standard_normal(k) * 1e-2
    its = tr.apply(eta, eta_dot).diagnostics
    pinv = Transition(src, dst, "pinv", 1.0)
    t = _interleaved_medians(
        {
            "lsqi": lambda: tr.apply(eta, eta_dot),
            "state": lambda: tr.apply(eta, eta_dot, diagnostics=False),
            "pinv": lambda: pinv.apply(eta, eta_dot),
        },
        rounds=201,
        number=100,
    )
    out.append(
        f"Transition(...) forming W = U^T S etc. ({m} rows, {k} modes): {t_form * 1e6:.1f} us"
    )
    out.append(
        f"transition.apply lsqi ({n_grid} gridpoints x 2 components, {k} modes): median "
        f"{t['lsqi'] * 1e6:.1f} us over 201 rounds of 100 calls, the three figures here taking "
        f"turns (root-find iterations: displacement {its.displacement_iterations}, velocity "
        f"{its.velocity_iterations})"
    )
    out.append(
        "transition.apply lsqi, the new state only (diagnostics=False): "
        f"median {t['state'] * 1e6:.1f} us"
    )
    out.append(
        f"transition.apply pinv (same size): median {t['pinv'] * 1e6:.1f} us; "
        f"lsqi/pinv = {t['lsqi'] / t['pinv']:.2f}"
    )
    return out


def bench_build() -> list[str]:
    from lsqi_prep.build import build_table
    from lsqi_prep.manifest import load_manifest

    out = []
    for manifest in sorted((ROOT / "sample_fems").glob("manifest*.yaml")):
        man = load_manifest(manifest)
        with tempfile.TemporaryDirectory() as tmp:
            runs = []
            for _ in range(3):
                t0 = time.perf_counter()
                build_table(man, Path(tmp) / "t.h5")
                runs.append(time.perf_counter() - t0)
        t = statistics.median(runs)
        out.append(
            f"build {manifest.name}: {len(man.models)} models, median {t:.3f} s "
            f"({t / len(man.models) * 1e3:.1f} ms per model, 3 runs)"
        )
    return out


def bench_stream(n_states: int = 20_000) -> list[str]:
    """``lsqi-prep transition TABLE --stream`` as a whole process (start-up included) on
    ``n_states`` JSON lines alternating across the sample set's planned transitions."""
    import json
    import subprocess

    from lsqi_prep.build import build_table
    from lsqi_prep.manifest import load_manifest
    from lsqi_prep.runtime import load

    rng = np.random.default_rng(7)
    with tempfile.TemporaryDirectory() as tmp:
        table = Path(tmp) / "sample.h5"
        build_table(load_manifest(ROOT / "sample_fems" / "manifest.yaml"), table)
        tab = load(table)
        lines = []
        for i in range(n_states):
            a, b, _ = tab.transitions[i % len(tab.transitions)]
            k = tab.model(a).n_modes
            lines.append(
                json.dumps(
                    {
                        "from": a,
                        "to": b,
                        "eta": (rng.standard_normal(k) * 1e-3).tolist(),
                        "eta_dot": (rng.standard_normal(k) * 1e-2).tolist(),
                    }
                )
            )
        data = ("\n".join(lines) + "\n").encode()
        exe = Path(sys.executable).parent / "lsqi-prep"
        runs = []
        for _ in range(3):
            t0 = time.perf_counter()
            out = subprocess.run(
                [str(exe), "transition", str(table), "--stream"],
                input=data,
                capture_output=True,
                check=True,
            )
            runs.append(time.perf_counter() - t0)
        assert out.stdout.count(b"\n") == n_states
    t = statistics.median(runs)
    return [
        f"transition --stream, {n_states} states over {len(tab.transitions)} transitions, whole "
        f"process: median {t:.2f} s, {n_states / t:,.0f} states/s (3 runs)"
    ]


def _load_bench(name: str):
    path = HERE / f"{name}.py"
    if not path.exists():
        return None
    spec = importlib.util.spec_from_file_location(name, path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _fmt(value) -> str:
    if isinstance(value, float):
        return f"{value:.4g}"
    if isinstance(value, dict):
        return ", ".join(f"{k} {_fmt(v)}" for k, v in value.items())
    return str(value)


def _print_dict(title: str, figures: dict) -> None:
    print(title)
    for key, value in figures.items():
        print(f"  {key}: {_fmt(value)}")


def main() -> int:
    compileall.compile_dir(ROOT / "lsqi_prep", quiet=1)
    rng = np.random.default_rng(2012)
    try:
        from threadpoolctl import threadpool_info

        blas = ", ".join(
            f"{i['internal_api']} {i.get('architecture', '')}" for i in threadpool_info()
        )
    except ImportError:
        blas = "unknown (threadpoolctl not installed)"
    print(
        f"lsqi-prep benchmarks: python {sys.version.split()[0]}, numpy {np.__version__}, "
        f"{os.cpu_count()} cores, BLAS {blas}, OPENBLAS_NUM_THREADS="
        f"{os.environ.get('OPENBLAS_NUM_THREADS', 'unset')}, load average "
        + " ".join(f"{x:.2f}" for x in os.getloadavg())
    )
    for line in bench_gsvd(rng) + bench_apply(rng) + bench_build() + bench_stream():
        print(line)
    size = 20 if QUICK else 200
    with tempfile.TemporaryDirectory() as tmp:
        for name in ("bench_f06", "bench_punch"):
            mod = _load_bench(name)
            if mod is not None:
                _print_dict(f"{name} ({size} MB file):", mod.run(Path(tmp), size_mb=size))
    mod = _load_bench("bench_dispersions")
    if mod is not None:
        _print_dict("bench_dispersions (a dispersed set, whole runs):", mod.run())
    with tempfile.TemporaryDirectory() as tmp:
        mod = _load_bench("bench_c")
        if mod is not None:
            _print_dict("C runtime (runtimes/c):", mod.run(Path(tmp)))
    mod = _load_bench("bench_select")
    if mod is not None:
        _print_dict(
            "bench_select:",
            mod.run(quick=QUICK) if "quick" in mod.run.__code__.co_varnames else mod.run(),
        )
    mod = _load_bench("bench_table")
    if mod is not None:
        for title, figures in mod.run(quick=QUICK).items():
            _print_dict(f"bench_table, {title}:", figures)
    return 0


if __name__ == "__main__":
    sys.exit(main())
