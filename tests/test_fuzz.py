"""Seeded mutation testing of the readers (``tests/fuzzing.py``; ``make fuzz`` runs thousands).

The suite runs a few hundred cases over the formats whose readers are clean here: punch,
CSV and bulk data.  The f06 reader is left to ``make fuzz`` until its damaged-file work
lands: a file cut at a block boundary, or a vector header deleted, is still read with fewer
modes and no finding there.
"""

from __future__ import annotations

import collections

import numpy as np
import pytest

from lsqi_prep.errors import ReadError
from tests import fuzzing
from tests.conftest import REAL_NASTRAN

IN_SUITE = ("f06", "punch", "csv", "bdf")
CASES = 300


@pytest.fixture(scope="module")
def targets():
    return fuzzing.corpus(REAL_NASTRAN, IN_SUITE)


@pytest.fixture(scope="module")
def results(targets):
    return fuzzing.campaign(targets, CASES, seed=0, cli_every=10)


def test_mutated_files_are_refused_or_read_whole(results):
    bad = [c.line() for c in results if c.outcome in fuzzing.FAILURES]
    assert not bad, "\n".join(bad) + "\nreplay one with: python -m tests.fuzzing --replay SEED"


def test_the_campaign_covers_every_mutation_format_and_outcome(targets, results):
    assert {t.fmt for t in targets} == set(IN_SUITE)
    assert any("real_nastran" in str(t.path) for t in targets)
    assert {c.mutation.split(" ")[0] for c in results} >= {
        "delete",
        "duplicate",
        "swap",
        "insert",
        "truncate",
        "flip",
    }
    kinds = collections.Counter(
        str(np.random.default_rng(c.seed).choice(fuzzing.kinds(t)))
        for c, t in zip(results, [targets[k % len(targets)] for k in range(CASES)], strict=True)
    )
    assert set(kinds) == set(fuzzing.MUTATIONS)
    outcomes = collections.Counter(c.outcome for c in results)
    assert outcomes["refused"] and outcomes["same"] and outcomes["finding"]


def _csv_target(targets):
    return next(t for t in targets if t.fmt == "csv")


def test_a_quiet_loss_is_caught(targets, monkeypatch, tmp_path):
    """A reader that drops the last mode of a damaged file without a word fails the fuzzer."""
    real = fuzzing.read_all

    def drops_a_mode(path, **kw):
        sets = real(path, **kw)
        if path.parent == tmp_path:
            sets = [s.select_modes(np.arange(s.n_modes - 1)) for s in sets]
        return sets

    monkeypatch.setattr(fuzzing, "read_all", drops_a_mode)
    t = _csv_target(targets)
    cases = [fuzzing.run_case(t, seed, tmp_path) for seed in range(12)]
    lost = [c for c in cases if c.outcome == "loss"]
    assert lost and "lost [(1, 18)]" in lost[0].detail
    assert not [c for c in cases if c.outcome == "same"]


@pytest.mark.parametrize(
    "error, outcome",
    [(IndexError("index 3 is out of bounds"), "crash"), (ReadError("bad"), "unclear")],
)
def test_a_crash_or_a_refusal_without_the_file_is_caught(
    targets, monkeypatch, tmp_path, error, outcome
):
    real = fuzzing.read_all

    def fails(path, **kw):
        if path.parent == tmp_path:
            raise error
        return real(path, **kw)

    monkeypatch.setattr(fuzzing, "read_all", fails)
    case = fuzzing.run_case(_csv_target(targets), 1, tmp_path)
    assert case.outcome == outcome and type(error).__name__ in case.detail


def test_cli_exit_3_is_a_crash(targets, monkeypatch, tmp_path):
    monkeypatch.setattr(fuzzing, "_cli_exit", lambda path: 3)
    case = fuzzing.run_case(_csv_target(targets), 2, tmp_path, cli=True)
    assert case.outcome == "crash" and "exits 3" in case.detail


def test_cases_replay_from_their_seed(targets, tmp_path):
    t = _csv_target(targets)
    a, b = fuzzing.run_case(t, 7, tmp_path), fuzzing.run_case(t, 7, tmp_path)
    assert a == b


def test_mutations_do_what_they_say():
    data = b"$TITLE a\nx 1\ny 2\n$TITLE b\nz 3\n"
    src = fuzzing.Source.of(data, "punch")
    assert src.blocks == (0, 3) and src.marked == (0, 3)
    rng = np.random.default_rng(0)
    for kind in fuzzing.MUTATIONS:
        out, what = fuzzing.mutate(src, rng, kind)
        assert out != data and what
    out, what = fuzzing.mutate(src, np.random.default_rng(0), "truncate_block")
    assert out == b"$TITLE a\nx 1\ny 2\n" and what == "truncate before line 4 (a block boundary)"
    out, _ = fuzzing.mutate(src, np.random.default_rng(3), "delete")
    assert len(out.splitlines()) == 4
    out, _ = fuzzing.mutate(src, np.random.default_rng(3), "long_line")
    assert len(out) > 200_000
    out, what = fuzzing.mutate(src, np.random.default_rng(5), "non_utf8")
    assert max(out) >= 0x80 and "insert" in what
