"""What loading a table costs: the sample table and a large synthetic one.

``runtime.load`` = the walk over the file (layout, types, chunk indexes, every dataset read so
HDF5 verifies its checksum) + the content checks (finite values, DOFs, retention, the factor
identities on four random vectors, the stored checks against the data).  For comparison,
``validate_table``, which checks the factor identities in full.  CPU time of this process
(less moved by other work on a shared machine than wall-clock time): the median and, in
brackets, the least of several runs.
"""

from __future__ import annotations

import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def _cpu(fn, repeat: int) -> str:
    """``"median (least) ms"`` of the CPU time of ``fn()``."""
    fn()
    times = []
    for _ in range(repeat):
        t0 = time.process_time()
        fn()
        times.append(time.process_time() - t0)
    return f"{statistics.median(times) * 1e3:.1f} ({min(times) * 1e3:.1f}) ms"


def _synthetic(path: Path, n_models: int, m: int, k: int) -> None:
    from lsqi_prep.gsvd import gsvd_factors
    from lsqi_prep.table import TableContent, TableModel, TableTransition, write_table

    rng = np.random.default_rng(5)
    pts = np.arange(1, m // 2 + 1)
    dofs = np.array([(p, c) for p in pts for c in (2, 3)], dtype=np.int64)
    models = []
    for i in range(n_models):
        A = rng.standard_normal((m, k))
        omega = np.sort(rng.random(k)) * 100 + 1
        sets = {"displacement": gsvd_factors(A, omega), "velocity": gsvd_factors(A, np.ones(k))}
        models.append(
            TableModel(
                name=f"m{i:03d}",
                time=float(i),
                label="",
                dofs=dofs,
                point_ids=pts,
                coordinates=np.zeros((pts.size, 3)),
                shapes=A,
                mode_ids=np.arange(1, k + 1),
                eigenvalues=omega**2,
                omega=omega,
                frequencies_hz=omega / (2 * np.pi),
                generalized_mass=np.ones(k),
                displacement={n: getattr(sets["displacement"], n) for n in "UcsXVw"},
                velocity={n: getattr(sets["velocity"], n) for n in "UcsXVw"},
                checks={s: f.checks.to_table() for s, f in sets.items()},
                provenance={
                    "source_path": f"m{i}.csv",
                    "source_sha256": "",
                    "source_format": "csv",
                    "subcase": None,
                    "normalization": "mass",
                },
            )
        )
    trans = [TableTransition(a.name, b.name) for a, b in zip(models, models[1:], strict=False)]
    write_table(
        path,
        TableContent(
            models=models,
            transitions=trans,
            build_parameters={},
            manifest_text="",
            tool_version="bench",
            created_utc="2024-01-01T00:00:00Z",
        ),
    )


def _figures(path: Path, repeat: int) -> dict:
    from lsqi_prep import runtime
    from lsqi_prep.table import validate_table

    out = {"file MB": round(path.stat().st_size / 1e6, 2)}
    out["runtime.load"] = _cpu(lambda: runtime.load(path), repeat)
    try:  # the phases (this version of the reader)
        from lsqi_prep.table.integrity import LOAD_PROBES, content_findings
        from lsqi_prep.table.reader import walk_file
        from lsqi_prep.table.schema import load_schema
    except ImportError:
        return out
    schema = load_schema()
    walk = walk_file(path, schema)
    content = walk.content()
    out["of which the walk (layout, chunk indexes, checksums)"] = _cpu(
        lambda: walk_file(path, schema), repeat
    )
    out["of which the content checks (as loading runs them)"] = _cpu(
        lambda: content_findings(content, probes=LOAD_PROBES), repeat
    )
    out["content checks with the identities in full (validate)"] = _cpu(
        lambda: content_findings(content), max(3, repeat // 3)
    )
    out["validate_table"] = _cpu(lambda: validate_table(path), max(3, repeat // 3))
    return out


def run(quick: bool = False) -> dict:
    from lsqi_prep.build import build_table
    from lsqi_prep.manifest import load_manifest

    figures = {}
    with tempfile.TemporaryDirectory() as tmp:
        sample = Path(tmp) / "sample.h5"
        build_table(load_manifest(ROOT / "sample_fems" / "manifest.yaml"), sample)
        figures["sample table (11 models, 110 x 10 and 62 x 10)"] = _figures(sample, 41)
        n, m, k = (4, 600, 50) if quick else (10, 3000, 100)
        big = Path(tmp) / "big.h5"
        _synthetic(big, n, m, k)
        figures[f"synthetic table ({n} models, {m} x {k})"] = _figures(big, 7)
    return figures


if __name__ == "__main__":
    for title, figs in run(quick="--quick" in sys.argv).items():
        print(title)
        for key, value in figs.items():
            print(f"  {key}: {value}")
