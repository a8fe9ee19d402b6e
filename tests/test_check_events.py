"""``check`` tells events from broken models: a separation report, the retention an event
needs, a model in the wrong frames, and NORM=MAX vectors beside unit generalized masses."""

from __future__ import annotations

import shutil

import numpy as np
import pytest

from lsqi_prep.check import load_config, run_checks
from lsqi_prep.check.findings import Collector
from lsqi_prep.check.modes import check_modeset
from lsqi_prep.readers.csv import write

from .test_check_beam import beam_modeset
from .variants import BOOSTERS, SAMPLES, booster_data, variant

CFG = load_config()


def _by_code(report, code):
    return [f for f in report.findings if f.code == code]


@pytest.fixture(scope="module")
def booster_report():
    return run_checks(manifest=BOOSTERS / "manifest.yaml")


def test_separations_are_reported_as_events(booster_report):
    events = {f.model: f for f in _by_code(booster_report, "MX010-event")}
    assert set(events) == {"t100 -> t102", "t200 -> t202"}
    bsep = events["t100 -> t102"]
    assert bsep.message.startswith("booster separation at t102: 30 grids leave, ")
    assert "retention 0.84 planned" in bsep.message and bsep.value == 0.84
    # The retention the manifest plans is the mass share the rigid-body modes give.
    assert "mass from the rigid-body modes" in bsep.message and "(ratio 0.832)" in bsep.message
    assert len(bsep.points) == 30
    csep = events["t200 -> t202"]
    assert csep.message.startswith("core separation at t202: 20 grids leave")
    # Events are judged as events: their lost and new modes are not findings of their own,
    # and the sample set raises no alarm about them.
    for code in ("MX002-lost", "MX003-new", "MX011-event-retention", "MX012-unexplained"):
        assert not [f for f in _by_code(booster_report, code) if f.model in events], code
    assert booster_report.exit_code(strict=True) == 0


def test_two_stage_staging_is_an_event_too():
    report = run_checks(manifest=SAMPLES / "manifest.yaml")
    (ev,) = _by_code(report, "MX010-event")
    assert ev.message.startswith("separation at t125: 24 grids leave")
    assert not _by_code(report, "MX012-unexplained")


def test_an_event_that_keeps_all_energy_is_a_warning(tmp_path):
    data = booster_data()
    data["transitions"]["overrides"][0]["energy_retention"] = 1.0
    path = variant(tmp_path, BOOSTERS / "manifest.yaml", transitions=data["transitions"])
    report = run_checks(manifest=path)
    (w,) = _by_code(report, "MX011-event-retention")
    assert w.model == "t100 -> t102" and w.severity == "warning"
    assert "30 grids leave at t102" in w.message and "mass ratio of 0.832" in w.message


def test_a_model_in_the_wrong_frames_is_not_an_event(tmp_path):
    """The bulk data of t050 loses the boosters' output frames (CD): their components are
    read as basic.  Same points, no event: the check says the model does not fit."""
    work = tmp_path / "boosters"
    shutil.copytree(BOOSTERS, work)
    lines = []
    for line in (work / "t050.bdf").read_text().splitlines():
        if line.startswith("GRID") and line[16:24].strip() in ("10", "20"):
            line = line[:48]  # CP kept, CD (field 7) dropped
        lines.append(line)
    (work / "t050.bdf").write_text("\n".join(lines) + "\n")
    report = run_checks(manifest=work / "manifest.yaml")
    broken = {f.model for f in _by_code(report, "MX012-unexplained")}
    assert broken == {"t000 -> t050", "t050 -> t100"}
    assert {f.model for f in _by_code(report, "MX010-event")} == {"t100 -> t102", "t200 -> t202"}
    assert report.exit_code(strict=True) == 1


def test_norm_max_vectors_with_unit_masses(tmp_path):
    ms = beam_modeset(ei_y=2.2e6, normalization="max")
    out = Collector()
    check_modeset(ms, out, CFG, file="ok")
    assert not [f for f in out.findings if f.code == "MS014-max-unit-mass"]
    wrong = ms.replace(generalized_mass=np.ones(ms.n_modes))
    out = Collector()
    check_modeset(wrong, out, CFG, file="wrong")
    (f,) = [f for f in out.findings if f.code == "MS014-max-unit-mass"]
    assert f.severity == "error" and len(f.modes) == ms.n_modes
    # Mass-normalized vectors with unit masses are what they should be.
    out = Collector()
    check_modeset(beam_modeset(ei_y=2.2e6), out, CFG, file="mass")
    assert not [f for f in out.findings if f.code == "MS014-max-unit-mass"]
    # Through the command path: a CSV that says NORM=MAX in its vectors, 1 in its masses.
    path = tmp_path / "wrong.csv"
    write(wrong.replace(normalization="mass"), path)
    report = run_checks([path])
    assert _by_code(report, "MS014-max-unit-mass") and report.exit_code() == 1
