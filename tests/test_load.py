"""Loading a manifest's models: every input file opened once by build, pick and check."""

from __future__ import annotations

import builtins
import collections
import io
import os
from pathlib import Path

import pytest
from click.testing import CliRunner

from lsqi_prep.cli import main
from lsqi_prep.load import load_models
from lsqi_prep.manifest import load_manifest

SAMPLES = Path(__file__).resolve().parents[1] / "sample_fems"


@pytest.fixture
def opens(monkeypatch):
    """Counts of ``open()`` calls per resolved path while the test runs."""
    counts: collections.Counter = collections.Counter()
    real = builtins.open

    def counting(file, *args, **kwargs):
        if isinstance(file, (str, os.PathLike)):
            counts[Path(file).resolve()] += 1
        return real(file, *args, **kwargs)

    monkeypatch.setattr(builtins, "open", counting)
    monkeypatch.setattr(io, "open", counting)
    return counts


def _inputs(manifest: Path) -> list[Path]:
    man = load_manifest(manifest)
    return [manifest.resolve()] + [p.resolve() for m in man.models for p in m.paths()]


@pytest.mark.parametrize(
    "manifest, args",
    [
        ("manifest.yaml", ["check", "--manifest", "{m}", "-q"]),
        ("manifest-punch.yaml", ["check", "--manifest", "{m}", "-q"]),
        ("manifest.yaml", ["build", "{m}", "-o", "{out}"]),
        ("manifest-punch.yaml", ["build", "{m}", "-o", "{out}"]),
        ("manifest.yaml", ["pick", "{m}", "--all-points", "--random-sets", "5"]),
    ],
)
def test_each_input_file_is_opened_once(tmp_path, opens, manifest, args):
    m = SAMPLES / manifest
    inputs = _inputs(m)
    opens.clear()
    argv = [a.format(m=m, out=tmp_path / "t.h5") for a in args]
    res = CliRunner().invoke(main, argv)
    assert res.exit_code == 0, res.output
    counts = {p: opens[p] for p in inputs}
    assert all(n == 1 for n in counts.values()), {str(p): n for p, n in counts.items() if n != 1}


def test_models_prepare_in_flight_order_with_the_manifest_filter():
    man = load_manifest(SAMPLES / "manifest.yaml")
    models = load_models(man)
    assert [pm.spec.name for pm in models] == [m.name for m in man.models]
    listed = set(man.gridpoints.points.listed())
    for pm in models:
        assert set(pm.modes.point_ids.tolist()) <= listed
        assert pm.modes.normalization == "mass"
        assert pm.modes.n_modes == man.modes.count
