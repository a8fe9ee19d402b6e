"""Throughput and memory of the punch reader against a line-by-line reader.

``run(tmpdir, size_mb)`` writes a synthetic punch file of about ``size_mb`` megabytes in the
layout Nastran writes (80 columns, CRLF, card counter in columns 73-80, one ``$EIGENVECTOR``
block per mode, grid points with a ``-CONT-`` line and a few scalar and extra points), then
times :func:`lsqi_prep.readers.punch.read` and the straightforward reader below in alternation
(each figure the best of its runs: load from other processes only adds time; medians and the
load average are reported too), checks that both give the same numbers, and measures the peak
traced memory of a read filtered to 60 points.  The file is in the page cache for every timed
run.

Run ``python benchmarks/bench_punch.py [size_mb]``.
"""

from __future__ import annotations

import os
import sys
import tracemalloc
from pathlib import Path

import numpy as np

from lsqi_prep.readers import punch

sys.path.insert(0, str(Path(__file__).resolve().parent))  # also when loaded by file path
from timing import compare as _compare  # noqa: E402
from timing import hash_cpu as _hash_cpu  # noqa: E402
from timing import ratios as _ratios  # noqa: E402

_HEADER = (
    "$TITLE   = SYNTHETIC MODES FOR THE PUNCH READER BENCHMARK",
    "$SUBTITLE=",
    "$LABEL   =",
    "$EIGENVECTOR",
    "$REAL OUTPUT",
)


def _card(text: str, counter: int) -> str:
    return f"{text:<72.72}{counter:8d}\r\n"


def write_punch(
    path,
    point_ids,
    point_types,
    shapes,
    eigenvalues,
    *,
    subcase=1,
    mode_ids=None,
    start_counter=1,
    append=False,
) -> int:
    """Write mode shapes as Nastran punches them; returns the next card counter.

    Parameters
    ----------
    path : path
    point_ids : (n_points,) int
    point_types : (n_points,) str, "G", "S" or "E"
    shapes : (n_modes, n_points, 6) float
        Per mode and point T1 T2 T3 R1 R2 R3 (scalar points use T1 only).
    eigenvalues : (n_modes,) float
    """
    mode_ids = np.arange(1, len(eigenvalues) + 1) if mode_ids is None else mode_ids
    c = start_counter
    with open(path, "a" if append else "w", newline="", encoding="ascii") as f:
        for j, (mid, eig) in enumerate(zip(mode_ids, eigenvalues, strict=True)):
            out = []
            for h in (
                *_HEADER,
                f"$SUBCASE ID = {subcase:11d}",
                f"$EIGENVALUE = {eig:14.7E}  MODE = {mid:5d}",
            ):
                out.append(_card(h, c))
                c += 1
            v = shapes[j]
            for i, (p, t) in enumerate(zip(point_ids.tolist(), point_types, strict=True)):
                r = v[i]
                if t == "G":
                    out.append(f"{p:10d}       G{r[0]:18.6E}{r[1]:18.6E}{r[2]:18.6E}{c:8d}\r\n")
                    out.append(
                        f"-CONT-            {r[3]:18.6E}{r[4]:18.6E}{r[5]:18.6E}{c + 1:8d}\r\n"
                    )
                    c += 2
                else:
                    out.append(f"{p:10d}       {t}{r[0]:18.6E}{'':36}{c:8d}\r\n")
                    c += 1
            f.write("".join(out))
    return c


def generate(
    path, size_mb: float = 200, *, n_grid: int = 10000, n_scalar: int = 10, seed: int = 0
) -> dict:
    """A punch file of about ``size_mb`` MB: one subcase, as many modes as it takes."""
    rng = np.random.default_rng(seed)
    pids = np.concatenate([np.arange(1, n_grid + 1) * 3, 900000 + np.arange(n_scalar)])
    types = ["G"] * n_grid + ["S" if k % 2 else "E" for k in range(n_scalar)]
    bytes_per_mode = 7 * 82 + n_grid * 164 + n_scalar * 82
    n_modes = max(1, round(size_mb * 1e6 / bytes_per_mode))
    c = 1
    for j in range(n_modes):
        v = rng.standard_normal((1, pids.size, 6)) * 10.0 ** rng.integers(-3, 3, (1, pids.size, 6))
        tiny = rng.random(v.shape) < 0.01  # rounding noise as solvers print it
        v[tiny] *= 1e-18
        v[:, n_grid:, 1:] = 0.0
        c = write_punch(
            path,
            pids,
            types,
            v,
            [float((j + 1) ** 2 * 10.0)],
            mode_ids=[j + 1],
            start_counter=c,
            append=j > 0,
        )
    return {"n_modes": n_modes, "n_points": int(pids.size), "point_ids": pids}


def baseline_read(path, points=None) -> list[dict]:
    """A straightforward line-by-line reader: per subcase mode_ids, eigenvalues, dofs, shapes."""
    keep = None if points is None else set(int(p) for p in points)
    subcases: dict = {}
    cur = None
    subcase = None
    last = None
    with open(path, encoding="latin-1") as f:
        for line in f:
            if line.startswith("$"):
                if line.startswith("$TITLE"):
                    subcase = None
                elif line.startswith("$SUBCASE ID"):
                    subcase = int(line[13:72])
                elif line.startswith("$EIGENVALUE"):
                    head = line[:72].split()
                    cur = {"eig": float(head[2]), "mode": int(head[5]), "pts": {}}
                    subcases.setdefault(subcase, []).append(cur)
                continue
            if line.startswith("-CONT-"):
                if last is not None:
                    last.extend(float(line[a : a + 18]) for a in (18, 36, 54))
                continue
            pid = int(line[:10])
            typ = line[17]
            vals = [float(line[18:36])]
            if typ == "G":
                vals += [float(line[36:54]), float(line[54:72])]
            last = None
            if keep is None or pid in keep:
                cur["pts"][pid] = (typ, vals)
                last = vals if typ == "G" else None
    out = []
    for sc, modes in subcases.items():
        first = modes[0]["pts"]
        dofs = []
        for p, (t, _) in first.items():
            dofs.extend([(p, k) for k in range(1, 7)] if t == "G" else [(p, 0)])
        shapes = np.array([[v for _, (_, vals) in m["pts"].items() for v in vals] for m in modes]).T
        out.append(
            {
                "subcase": sc,
                "mode_ids": np.array([m["mode"] for m in modes]),
                "eigenvalues": np.array([m["eig"] for m in modes]),
                "dofs": np.array(dofs, dtype=np.int64).reshape(-1, 2),
                "shapes": shapes.reshape(len(dofs), len(modes)),
            }
        )
    return out


def _peak(fn) -> int:
    tracemalloc.start()
    try:
        fn()
        return tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()


def run(tmpdir, size_mb: float = 200, *, rounds: int = 3) -> dict:
    """Generate a punch file of ``size_mb`` MB in ``tmpdir`` and time both readers.

    Times are the best of ``2 * rounds`` reads with the reader and ``rounds`` with the
    baseline, interleaved (see :func:`_compare`).

    Returns
    -------
    dict
        ``size_mb`` (actual), ``n_modes``, ``n_points``, ``timing`` and ``load_avg_1min``
        (how it was measured), ``reader_s`` and ``baseline_s`` (best wall-clock seconds),
        ``reader_mb_s``, ``baseline_mb_s``, ``speedup``, the same in CPU seconds
        (``*_cpu_*``, steadier on a shared machine; ``*_median`` the medians,
        ``speedup_*_rounds`` the ratio of each round), ``agree``
        (both readers give identical arrays), ``peak_filtered_mb`` (peak traced memory
        reading 60 points), ``peak_full_mb`` (reading everything) and ``sha256_cpu_s`` (the
        part of the reader's CPU time that goes to the file's digest, which the baseline
        does not compute).
    """
    path = Path(tmpdir) / f"bench_{size_mb:g}mb.pch"
    info = generate(path, size_mb)
    mb = os.path.getsize(path) / 1e6
    punch.read(path)  # warm-up: the file in the page cache, the modules imported
    t = _compare(lambda: punch.read(path), lambda: baseline_read(path), rounds)
    sets, base = t.pop("fast"), t.pop("base")
    ms, b = sets[0], base[0]
    agree = (
        len(sets) == len(base)
        and np.array_equal(ms.dofs, b["dofs"])
        and np.array_equal(ms.shapes, b["shapes"])
        and np.array_equal(ms.eigenvalues, b["eigenvalues"])
        and np.array_equal(ms.mode_ids, b["mode_ids"])
    )
    del sets, base, ms, b
    rng = np.random.default_rng(1)
    pick = rng.choice(info["point_ids"], 60, replace=False)
    peak_filtered = _peak(lambda: punch.read(path, points=pick))
    peak_full = _peak(lambda: punch.read(path))
    return {
        "size_mb": round(mb, 1),
        "n_modes": info["n_modes"],
        "n_points": info["n_points"],
        "timing": f"best of {t['fast_runs']} (reader) and {t['base_runs']} (baseline), interleaved",
        "load_avg_1min": f"{t['load_before']:.2f} before, {t['load_after']:.2f} after",
        "reader_s": round(t["fast_wall"], 3),
        "baseline_s": round(t["base_wall"], 3),
        "reader_mb_s": round(mb / t["fast_wall"], 1),
        "baseline_mb_s": round(mb / t["base_wall"], 1),
        "speedup": round(t["base_wall"] / t["fast_wall"], 1),
        "reader_cpu_s": round(t["fast_cpu"], 3),
        "baseline_cpu_s": round(t["base_cpu"], 3),
        "reader_cpu_mb_s": round(mb / t["fast_cpu"], 1),
        "baseline_cpu_mb_s": round(mb / t["base_cpu"], 1),
        "speedup_cpu": round(t["base_cpu"] / t["fast_cpu"], 1),
        "reader_cpu_s_median": round(t["fast_cpu_median"], 3),
        "baseline_cpu_s_median": round(t["base_cpu_median"], 3),
        "speedup_cpu_median": round(t["base_cpu_median"] / t["fast_cpu_median"], 1),
        "speedup_wall_rounds": _ratios(t["wall_ratios"]),
        "speedup_cpu_rounds": _ratios(t["cpu_ratios"]),
        "sha256_cpu_s": round(_hash_cpu(path), 3),
        "agree": bool(agree),
        "peak_filtered_mb": round(peak_filtered / 1e6, 1),
        "peak_full_mb": round(peak_full / 1e6, 1),
    }


if __name__ == "__main__":
    import tempfile

    size = float(sys.argv[1]) if len(sys.argv) > 1 else 200
    with tempfile.TemporaryDirectory() as d:
        for k, v in run(d, size).items():
            print(f"{k:22s} {v}")
