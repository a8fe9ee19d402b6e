"""``check --manifest`` on a dispersed set: every dispersion's files get the nominal's per-file
checks (on every engine, each file read once), a nominal that cannot be read is said so, and
the plot numbers and breaks its lines as the report and the segments do."""

from __future__ import annotations

import json
import re
import shutil
import xml.etree.ElementTree as ET
from collections import Counter
from pathlib import Path

import pytest
from click.testing import CliRunner

from lsqi_prep import load, readers
from lsqi_prep.check import run_checks
from lsqi_prep.check.dispersion_plot import figure_of
from lsqi_prep.cli import main
from lsqi_prep.dispersions.engines import ProcessEngine
from lsqi_prep.samples import dispersed

TIMES = (60.0, 75.0, 120.0, 125.0)  # a separation between t120 and t125
MODELS = ("t060", "t075", "t120", "t125")


@pytest.fixture(scope="module")
def sample(tmp_path_factory):
    d = tmp_path_factory.mktemp("dispersed")
    dispersed.generate_dispersions(d, 3, times=TIMES)
    return d


def _copy(sample, tmp_path) -> Path:
    work = tmp_path / "set"
    shutil.copytree(sample, work)
    return work


def _nan_in_mode(f06: Path, mode: int) -> None:
    """One value of mode ``mode``'s vector in an f06 replaced by NaN, as a broken solver run
    or a converter prints it."""
    lines = f06.read_text().split("\n")
    head = re.compile(rf"E I G E N V E C T O R   N O \.\s+{mode}$")
    i = next(k for k, line in enumerate(lines) if head.search(line))
    j = next(k for k in range(i, len(lines)) if re.match(r"\s+\d+\s+G\s", lines[k]))
    value = lines[j].split()[3]  # T2 of the first point
    lines[j] = lines[j].replace(value, "NaN".ljust(len(value)), 1)
    f06.write_text("\n".join(lines))


def _run(*args):
    return CliRunner().invoke(main, ["check", *map(str, args)])


def test_a_nan_in_a_dispersion_fails_the_check_on_every_engine(sample, tmp_path):
    work = _copy(sample, tmp_path)
    bad = work / "d002" / "t075.f06"
    _nan_in_mode(bad, 7)
    assert "MS002-nonfinite" in _run(bad).output  # the file on its own
    serial = run_checks(manifest=work / "manifest.yaml")
    (f,) = [f for f in serial.findings if f.code == "MS002-nonfinite"]
    assert (f.file, f.model, f.severity, f.modes) == (str(bad), "2/t075", "error", (7,))
    # The dispersion a build fails is failed here too, instead of being compared.
    (failed,) = [f for f in serial.findings if f.code == "MD007-failed"]
    assert failed.model == "2" and "t075" in failed.message and "MS002" in failed.message
    assert serial.exit_code() == 1
    assert serial.dispersions.dispersions == [1, 3]
    # Every file of the set was checked: the manifest and 4 models of 4 dispersions.
    files = {file for file, _ in serial.ran}
    assert len(files) == 1 + 4 * 4
    for d in range(4):
        for name in MODELS:
            assert (str(work / f"d{d:03d}" / f"{name}.f06"), "MS002-nonfinite") in serial.ran
    assert serial.text().splitlines()[-1].startswith("FAILED: 17 file(s)")
    engine = ProcessEngine(2)
    try:
        pooled = run_checks(manifest=work / "manifest.yaml", engine=engine)
    finally:
        engine.close()
    assert pooled.findings == serial.findings and pooled.ran == serial.ran
    assert pooled.text() == serial.text()


def test_the_dispersions_findings_in_json_and_junit(sample, tmp_path):
    work = _copy(sample, tmp_path)
    bad = work / "d001" / "t120.f06"
    _nan_in_mode(bad, 9)
    junit = tmp_path / "check.xml"
    r = _run("--manifest", work / "manifest.yaml", "--json", "--junit", junit)
    assert r.exit_code == 1, r.output
    doc = json.loads(r.stdout)
    assert doc["exit_code"] == 1
    assert {"file": str(bad), "code": "MS002-nonfinite", "status": "failed", "findings": 1} in doc[
        "checks"
    ]
    assert any(f["file"] == str(bad) and f["code"] == "MS002-nonfinite" for f in doc["findings"])
    cases = ET.parse(junit).getroot().iter("testcase")
    failing = [(c.get("classname"), c.get("name")) for c in cases if c.find("failure") is not None]
    assert (str(bad), "MS002-nonfinite") in failing
    r = _run("--manifest", work / "manifest.yaml")
    lines = r.output.splitlines()
    assert any(ln.startswith(f"{bad} [1/t120]: error: MS002-nonfinite: ") for ln in lines), r.output
    assert lines[-1].startswith("FAILED: 17 file(s)")


def test_a_clean_set_counts_every_file_and_reads_each_once(sample, monkeypatch):
    reads = Counter()
    real = readers.read_file

    def counted(path, *a, **kw):
        reads[str(path)] += 1
        return real(path, *a, **kw)

    monkeypatch.setattr(readers, "read_file", counted)  # the check's own reads
    monkeypatch.setattr(load, "read_file", counted)  # the nominal's, to compare with
    report = run_checks(manifest=sample / "manifest.yaml")
    assert report.exit_code() == 0
    assert report.text().splitlines()[-1].startswith("passed: 17 file(s)")
    for d in (1, 2, 3):
        for name in MODELS:
            assert reads[str(sample / f"d{d:03d}" / f"{name}.f06")] == 1, (d, name)


def test_an_unreadable_dispersion_file_fails_that_dispersion_alone(sample, tmp_path):
    # The reader's refusal is reported on the file (MS001, as for the nominal's), the
    # dispersion fails as a build fails it (MD007, naming the file), the exit status is 1, and
    # the dispersion's other files are checked all the same.
    work = _copy(sample, tmp_path)
    broken = work / "d003" / "t060.f06"
    broken.write_text("not an f06\n")
    report = run_checks(manifest=work / "manifest.yaml")
    (failed,) = [f for f in report.findings if f.code == "MD007-failed"]
    assert failed.model == "3" and str(broken) in failed.message
    assert [f.code for f in report.findings if f.file == str(broken)] == ["MS001-read"]
    assert (str(work / "d003" / "t075.f06"), "MS002-nonfinite") in report.ran
    assert report.exit_code() == 1


def test_a_nominal_that_cannot_be_read_is_said_and_the_dispersions_files_checked(sample, tmp_path):
    work = _copy(sample, tmp_path)
    (work / "d000" / "t075.f06").write_text("not an f06\n")
    bad = work / "d002" / "t120.f06"
    _nan_in_mode(bad, 8)
    report = run_checks(manifest=work / "manifest.yaml")
    by = {}
    for f in report.findings:
        by.setdefault(f.code, []).append(f)
    (nominal,) = [f for f in by["MD007-failed"] if f.model == "0"]
    assert "t075.f06" in nominal.message
    (note,) = by["MD008-uncompared"]
    assert note.severity == "warning" and note.file == str(work / "manifest.yaml")
    assert note.message.startswith("dispersion(s) 1, 2, 3 not compared with the nominal")
    assert [f.file for f in by["MS002-nonfinite"]] == [str(bad)]
    assert {f.model for f in by["MD007-failed"]} == {"0", "2"}  # 2: its NaN
    assert "MD001-spread" not in by and report.dispersions.dispersions == []
    assert report.exit_code() >= 1


def test_plot_numbers_the_modes_as_the_report_and_breaks_at_the_event(sample):
    report = run_checks(manifest=sample / "manifest.yaml")
    view = report.dispersions
    assert [event for _, event in view.segments] == [None, "separation"]
    reported = sorted({f.modes[0] for f in report.findings if f.code == "MD001-spread"})
    fig = figure_of(view)
    ax = fig.axes[0]
    lines = [ln for ln in ax.get_lines() if ln.get_marker() == "o"]
    labels = [ln.get_label() for ln in lines if not ln.get_label().startswith("_")]
    assert labels == [f"mode {m}" for m in reported] == [f"mode {m}" for m in range(7, 17)]
    for ln in lines:  # no line joins t120 to t125
        assert list(ln.get_xdata()) in ([60.0, 75.0, 120.0], [125.0])
    assert len(lines) == 2 * 10


def test_plot_refuses_a_name_that_is_not_png_before_any_work(sample, tmp_path):
    svg = tmp_path / "modes.svg"
    r = _run("--manifest", tmp_path / "no-such.yaml", "--plot", svg)
    assert r.exit_code == 2 and "--plot: expected a file name ending in .png" in r.output
    assert str(svg) in r.output and "no-such.yaml" not in r.output
    r = _run("--manifest", sample / "manifest.yaml", "--plot", svg)
    assert r.exit_code == 2 and not svg.exists()
    png = tmp_path / "modes.PNG"
    r = _run("--manifest", sample / "manifest.yaml", "-q", "--plot", png)
    assert r.exit_code == 0, r.output
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
