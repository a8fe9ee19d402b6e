"""Reports (text, JSON, JUnit), the exit-code decision, and the code list's documentation."""

import json
import re
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

from lsqi_prep.check import CODES, run_checks
from lsqi_prep.check.findings import Collector, Finding, exit_code
from lsqi_prep.errors import SelectionError

DOC = Path(__file__).parents[1] / "schemas" / "check-codes.md"


def _f(code, severity=None):
    return Finding(code, severity or CODES[code].severity, "m")


def test_exit_code_decision():
    assert exit_code([]) == 0
    assert exit_code([_f("MS005-rigid")]) == 0
    assert exit_code([_f("MS005-rigid")], strict=True) == 0
    assert exit_code([_f("MS006-rigid-count")]) == 0
    assert exit_code([_f("MS006-rigid-count")], strict=True) == 1
    assert exit_code([_f("MS002-nonfinite"), _f("MS005-rigid")]) == 1
    assert exit_code([_f("MS002-nonfinite"), _f("IO001-missing")]) == 2
    assert exit_code([_f("IO002-format")], strict=True) == 2


def test_collector_refuses_unknown_codes_and_finding_unknown_severities():
    with pytest.raises(ValueError, match="registered codes"):
        Collector().add("XX999-nope", "m")
    with pytest.raises(ValueError, match="registered code"):
        Collector().ran_on("f", ["XX999-nope"])
    with pytest.raises(ValueError, match="severity"):
        Finding("MS002-nonfinite", "fatal", "m")


def test_severity_overrides_and_off(check_files):
    _, _, warn = check_files
    rep = run_checks([warn], config="severity:\n  MS006-rigid-count: error\n")
    assert [f.severity for f in rep.findings if f.code == "MS006-rigid-count"] == ["error"]
    assert rep.exit_code() == 1
    rep = run_checks([warn], config="severity:\n  MS006-rigid-count: 'off'\n")
    assert not [f for f in rep.findings if f.code == "MS006-rigid-count"]
    assert (str(warn), "MS006-rigid-count") not in rep.ran
    out = Collector({"MS005-rigid": "off"})
    out.add("MS005-rigid", "x")
    assert out.findings == []


def test_text_report(check_files):
    clean, bad, warn = check_files
    rep = run_checks([clean, bad, warn])
    text = rep.text()
    lines = text.splitlines()
    assert any(ln.startswith(f"{bad}: error: MS002-nonfinite: ") for ln in lines)
    assert any(ln.startswith(f"{warn}: warning: MS006-rigid-count: ") for ln in lines)
    assert re.match(
        r"FAILED: 3 file\(s\), \d+ check\(s\) run; 1 error\(s\), 1 warning\(s\), "
        r"3 info$",
        lines[-1],
    )
    assert run_checks([clean]).text().splitlines()[-1].startswith("passed: 1 file(s)")
    assert "info" not in "".join(rep.text(show_info=False).splitlines()[:-1])


def test_json_is_one_document(check_files):
    clean, bad, warn = check_files
    rep = run_checks([clean, bad, warn])
    doc = json.loads(rep.json())
    assert doc["exit_code"] == 1 and doc["summary"] == {"error": 1, "warning": 1, "info": 3}
    (nan,) = [f for f in doc["findings"] if f["code"] == "MS002-nonfinite"]
    assert nan["file"] == str(bad) and nan["modes"] == [6] and nan["points"] == [1]
    assert set(nan) == {
        "code",
        "severity",
        "message",
        "file",
        "model",
        "modes",
        "points",
        "value",
        "threshold",
    }
    assert len(doc["checks"]) == len(rep.ran)
    status = {(c["file"], c["code"]): c["status"] for c in doc["checks"]}
    assert status[(str(bad), "MS002-nonfinite")] == "failed"
    assert status[(str(warn), "MS006-rigid-count")] == "passed"
    strict = json.loads(rep.json(strict=True))
    assert strict["exit_code"] == 1 and strict["strict"] is True
    assert {(c["file"], c["code"]): c["status"] for c in strict["checks"]}[
        (str(warn), "MS006-rigid-count")
    ] == "failed"


def test_json_with_infinite_values():
    out = Collector()
    out.add("GP004-cond", "x", value=np.inf, threshold=1e3)
    assert out.findings[0].as_dict()["value"] == "inf"


def test_junit_failures_warnings_and_strict(check_files):
    clean, bad, warn = check_files
    rep = run_checks([clean, bad, warn])

    def parse(xml):
        root = ET.fromstring(xml)
        cases = {(c.get("classname"), c.get("name")): c for c in root.iter("testcase")}
        return root, cases

    root, cases = parse(rep.junit())
    assert len(cases) == len(rep.ran)
    assert {f for f, _ in cases} == {str(clean), str(bad), str(warn)}
    assert cases[(str(bad), "MS002-nonfinite")].find("failure").get("type") == "MS002-nonfinite"
    w = cases[(str(warn), "MS006-rigid-count")]
    assert w.find("failure") is None and "MS006-rigid-count" in w.find("system-out").text
    assert cases[(str(clean), "MS003-order")].find("failure") is None
    assert root.find("testsuite").get("failures") == "1"
    root, cases = parse(rep.junit(strict=True))
    assert cases[(str(warn), "MS006-rigid-count")].find("failure") is not None
    assert root.find("testsuite").get("failures") == "2"


def test_no_input_is_a_usage_error():
    with pytest.raises(SelectionError, match="at least one FILE"):
        run_checks([])


def test_checks_never_change_the_files(check_files):
    before = {p: p.read_bytes() for p in check_files}
    run_checks(list(check_files))
    assert {p: p.read_bytes() for p in check_files} == before


def test_every_code_is_documented_and_only_those():
    text = DOC.read_text()
    documented = re.findall(r"^\| `([A-Z]{2}\d{3}-[a-z-]+)` \| (\w+) \|", text, flags=re.M)
    assert documented == [(c.code, c.severity) for c in CODES.values()]
    unreadable = [c.code for c in CODES.values() if c.unreadable]
    assert all(f"`{c}`" in text.split("unreadable*:")[1] for c in unreadable)
