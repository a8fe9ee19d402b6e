"""Loading a manifest's models: every input file opened once by build, pick and check."""

from __future__ import annotations

import builtins
import collections
import io
import os
from pathlib import Path

import pytest
from click.testing import CliRunner

from lsqi_prep import load
from lsqi_prep.cli import main
from lsqi_prep.errors import ReadError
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


def test_a_shared_deck_is_parsed_once_while_its_files_stay_the_same(tmp_path, monkeypatch):
    parsed = []
    real = load.read_geometry
    monkeypatch.setattr(load, "read_geometry", lambda p: parsed.append(p) or real(p))
    monkeypatch.setattr(load, "_DECKS", load._Decks(load.DECK_POINTS))
    (tmp_path / "more.inc").write_text("GRID    2               2.      0.      0.\n")
    top = tmp_path / "deck.bdf"
    top.write_text("GRID    1               1.      0.      0.\nINCLUDE 'more.inc'\n")
    first = load.read_deck(top)
    assert load.read_deck(top) is first and len(parsed) == 1
    # Another spelling of the same file is the same deck.
    monkeypatch.chdir(tmp_path)
    assert load.read_deck("deck.bdf") is first and len(parsed) == 1
    # The deck changed: parsed again (same size, so not a size or time check).
    top.write_text("GRID    1               7.      0.      0.\nINCLUDE 'more.inc'\n")
    assert load.read_deck(top).xyz[0, 0] == 7.0 and len(parsed) == 2
    # An INCLUDE changed.
    (tmp_path / "more.inc").write_text("GRID    2               9.      0.      0.\n")
    assert load.read_deck(top).xyz[1, 0] == 9.0 and len(parsed) == 3
    # An INCLUDE gone: parsed again, and the reader says what is missing.
    (tmp_path / "more.inc").unlink()
    with pytest.raises(ReadError, match=r"INCLUDE 'more\.inc': cannot read"):
        load.read_deck(top)


def test_the_decks_kept_are_bounded_by_their_points(tmp_path, monkeypatch):
    monkeypatch.setattr(load, "_DECKS", load._Decks(3))
    decks = []
    for i in range(3):
        decks.append(tmp_path / f"d{i}.bdf")
        decks[-1].write_text(
            "".join(f"GRID    {p:<8d}        {i}.      0.      0.\n" for p in (1, 2))
        )
    a = load.read_deck(decks[0])
    assert load.read_deck(decks[0]) is a
    load.read_deck(decks[1])  # 4 points: the oldest deck goes
    assert load.read_deck(decks[0]) is not a
    assert [len(g.point_ids) for g in load._DECKS._kept.values()] == [2]
