"""The runtime's dispersed set (runtime.load_set, TableSet): a mapping of ids to tables that
opens nothing until asked, the manifest's id rule for ids given as text, a failed dispersion,
a table gone after the build, and inputs that are not a set."""

from __future__ import annotations

import json
import re
import shutil

import numpy as np
import pytest

from lsqi_prep import runtime
from lsqi_prep.dispersions.batch import build_set
from lsqi_prep.dispersions.engines import SerialEngine
from lsqi_prep.dispersions.tasks import Settings
from lsqi_prep.errors import SelectionError, TableError
from lsqi_prep.manifest import load_manifest
from lsqi_prep.samples import dispersed

TIMES = (60.0, 75.0)


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    """A set of dispersions 0..3 whose dispersion 2 failed (one of its f06 files truncated)."""
    src = tmp_path_factory.mktemp("set-src")
    dispersed.generate_dispersions(src, 3, times=TIMES)
    f06 = src / "d002" / "t060.f06"
    f06.write_bytes(f06.read_bytes()[:3000])
    out = tmp_path_factory.mktemp("set")
    settings = Settings(created_utc="2024-01-01T00:00:00Z", blas_threads=1)
    summary = build_set(
        load_manifest(src / "manifest.yaml"), out, SerialEngine(), settings=settings
    )
    assert [r.status for r in summary.results] == ["ok", "ok", "failed", "ok"]
    return out


@pytest.fixture
def tables(built):
    return runtime.load_set(built)


def _unopenable(monkeypatch):
    """Make opening any table an error, to show an operation opens none."""

    def refuse(*_):
        raise AssertionError("a table was opened")

    monkeypatch.setattr(runtime, "read_table", refuse)
    monkeypatch.setattr(runtime, "file_sha256", refuse)


# ------------------------------------------------------------------ the mapping
def test_len_iter_and_membership_open_no_table(tables, monkeypatch):
    _unopenable(monkeypatch)
    assert len(tables) == 4
    assert list(tables) == [0, 1, 2, 3] == tables.ids
    # Every id of the set is in it, the failed one too; others are not, and asking opens nothing.
    assert all(d in tables for d in (0, 1, 2, 3))
    assert "1" in tables and "2" in tables
    for other in (4, -1, "mc1", "01", None, [1], True, False, 1.0, 2.5):
        assert other not in tables, other
    assert tables.ok == [0, 1, 3] and tables.failed == [2]


def test_items_gives_the_built_tables_in_index_order(tables):
    pairs = list(tables.items())
    assert [d for d, _ in pairs] == [0, 1, 3]
    for d, t in pairs:
        assert isinstance(t, runtime.Table) and t.path.endswith(f"d{d:03d}.h5")
        assert t.models == ["t060", "t075"]
    res = pairs[1][1].transition("t060", "t075").apply(np.r_[0.01, np.zeros(9)], np.zeros(10))
    assert res.diagnostics.potential_ratio <= 1 + 1e-9


def test_items_opens_each_table_when_reached(tables, monkeypatch):
    _unopenable(monkeypatch)
    items = tables.items()
    with pytest.raises(AssertionError, match="a table was opened"):
        next(iter(items))


def test_a_failed_dispersion_says_why(tables):
    with pytest.raises(SelectionError, match=r"dispersion 2 failed to build: .*t060\.f06"):
        tables[2]
    assert tables.entry(2)["status"] == "failed"


# ------------------------------------------------------------------ ids
@pytest.mark.parametrize("given", ["1", 1, np.int64(1)])
def test_an_id_given_as_canonical_text_is_the_integer(tables, given):
    assert tables[given].path == tables[1].path
    assert tables.entry(given) is tables.entry(1)


@pytest.mark.parametrize("given", ["01", "1.0", "1_0", "0x1"])
def test_non_canonical_text_stays_a_name(tables, given):
    with pytest.raises(SelectionError, match=rf"no dispersion {re.escape(repr(given))} in the set"):
        tables[given]


@pytest.mark.parametrize("given", ["+1", " 1", True, False, 1.0, 2.5])
def test_what_is_no_id_is_refused(tables, given):
    """Bools and floats are not the id 1, nor text no manifest could name (the rule of
    :func:`lsqi_prep.ids.dispersion_id`)."""
    with pytest.raises(SelectionError, match=r"expected a dispersion id \(an integer, or a name"):
        tables[given]
    with pytest.raises(SelectionError, match=r"expected a dispersion id"):
        tables.entry(given)
    assert given not in tables


def test_named_ids_follow_the_rule(built):
    """Text that is not canonical decimal is a name ('007' is not 7); '-3' is the int -3."""
    doc = json.loads((built / "index.json").read_text())
    ok = doc["dispersions"][0]
    entries = [{**ok, "id": i} for i in ("007", 7, -3, "mc1")]
    s = runtime.TableSet(built, {**doc, "dispersions": entries, "nominal": "007"})
    assert list(s) == ["007", 7, -3, "mc1"] and s.nominal == "007"
    assert s.entry("007") is entries[0] and s.entry("7") is entries[1]
    assert s.entry("-3") is entries[2] and s.entry("mc1") is entries[3]
    assert "007" in s and "7" in s and "-3" in s and "0007" not in s


# ------------------------------------------------------------------ files gone or wrong
def test_a_table_deleted_after_the_build(built, tmp_path):
    out = tmp_path / "set"
    shutil.copytree(built, out)
    (out / "d001.h5").unlink()
    s = runtime.load_set(out)
    with pytest.raises(
        TableError,
        match=r"d001\.h5: the table of dispersion 1 is missing, though index\.json lists it as built",
    ):
        s[1]
    assert 1 in s and s.ok == [0, 1, 3]  # the index still says so; only opening it fails
    # A table without a recorded digest is refused the same way.
    doc = json.loads((out / "index.json").read_text())
    doc["dispersions"][1]["sha256"] = None
    (out / "index.json").write_text(json.dumps(doc))
    with pytest.raises(TableError, match=r"the table of dispersion 1 is missing"):
        runtime.load_set(out)[1]


def test_load_set_of_a_table_points_to_load(built):
    with pytest.raises(
        TableError,
        match=r"d000\.h5: expected a folder holding index\.json or an index\.json file, "
        r"found another file; runtime\.load opens a single table",
    ):
        runtime.load_set(built / "d000.h5")


def test_load_set_of_nothing(tmp_path):
    with pytest.raises(TableError, match=r"nowhere: no such folder or file; expected a folder"):
        runtime.load_set(tmp_path / "nowhere")
    with pytest.raises(Exception, match=r"index\.json: no such file"):
        runtime.load_set(tmp_path)


def test_load_dispatches_on_the_path(built):
    assert isinstance(runtime.load(built / "d000.h5"), runtime.Table)
    for p in (built, built / "index.json", str(built)):
        s = runtime.load(p)
        assert isinstance(s, runtime.TableSet) and s.folder == built and list(s) == [0, 1, 2, 3]
