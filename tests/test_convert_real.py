"""Every real Nastran file, through ``lsqi-prep convert`` and ``lsqi-prep inspect --json``,
against the independent reading in ``expected/`` (sums and absolute sums per component, point
counts and ids, point types, eigenvalues, generalized masses, every eigenvalue table row;
relative 1e-6, the print precision).

The CSV is parsed here with the standard library's ``csv`` module and the JSON with ``json``,
not the project's readers, so the check covers the whole path: reader, mode set, writer.
"""

import csv
import io
import json
import math

import pytest
from click.testing import CliRunner

from lsqi_prep.cli import main
from tests.conftest import REAL_NASTRAN

EXPECTED = sorted((REAL_NASTRAN / "expected").rglob("*.json"))
COMPONENTS = ("t1", "t2", "t3", "r1", "r2", "r3")


def _source(exp):
    rel = exp.relative_to(REAL_NASTRAN / "expected")
    return REAL_NASTRAN / str(rel)[: -len(".json")]


def _convert(path, subcase=None):
    args = ["convert", str(path), "-o", "-"]
    if subcase is not None:
        args += ["--subcase", str(subcase)]
    return CliRunner().invoke(main, args)


def _vectors(text):
    """{(subcase, mode): {"eigenvalue", "gm", "points", "types", "sum", "abssum"}} from CSV."""
    rows = csv.DictReader(io.StringIO("".join(ln for ln in text.splitlines(True) if ln[:1] != "#")))
    out = {}
    for r in rows:
        key = (int(r["subcase"]) if r["subcase"] else None, int(r["mode"]))
        v = out.setdefault(
            key,
            {
                "eigenvalue": float(r["eigenvalue"]),
                "gm": float(r["generalized_mass"]) if r.get("generalized_mass") else None,
                "points": [],
                "types": set(),
                "sum": [0.0] * 6,
                "abssum": [0.0] * 6,
            },
        )
        v["points"].append(int(r["point"]))
        v["types"].add(r["type"])
        for i, c in enumerate(COMPONENTS):
            x = float(r[c]) if r.get(c) else 0.0
            v["sum"][i] += x
            v["abssum"][i] += abs(x)
    return out


def _close(a, b, scale):
    return math.isclose(a, b, rel_tol=1e-6, abs_tol=1e-6 * scale)


def test_every_real_file_has_an_expected_reading():
    assert len(EXPECTED) >= 12, f"expected readings not found under {REAL_NASTRAN}"


@pytest.mark.parametrize("exp", EXPECTED, ids=lambda p: p.name[: -len(".json")])
def test_convert_agrees_with_the_independent_reading(exp):
    doc = json.loads(exp.read_text())
    src = _source(exp)
    if not doc["vectors"]:  # no mode set: refused, clearly
        r = _convert(src)
        assert r.exit_code == 2, r.output
        what = "eigenvalue tables only" if doc["eigenvalue_tables"] else "complex"
        assert what in r.output.lower() and str(src) in r.output
        assert "Traceback" not in r.output
        return
    subcases = list(dict.fromkeys(v["subcase"] for v in doc["vectors"]))
    got = {}
    for sc in subcases:
        r = _convert(src, sc if len(subcases) > 1 else None)
        assert r.exit_code == 0, r.output
        got.update(_vectors(r.stdout))
    want = {(v["subcase"], v["mode"]): v for v in doc["vectors"]}
    assert set(got) == set(want)
    tables = [row for t in doc["eigenvalue_tables"] for row in t]
    for key, w in want.items():
        g = got[key]
        assert len(g["points"]) == w["npoints"], key
        assert (min(g["points"]), max(g["points"])) == (w["first_point"], w["last_point"]), key
        assert g["types"] == set(w["types"]), key
        if w["eigenvalue"] is not None:
            assert _close(g["eigenvalue"], w["eigenvalue"], abs(w["eigenvalue"]) + 1e-3), key
        scale = max(w["abssum"]) or 1.0
        for i in range(6):
            assert _close(g["sum"][i], w["sum"][i], scale), (key, COMPONENTS[i])
            assert _close(g["abssum"][i], w["abssum"][i], scale), (key, COMPONENTS[i])
        # The generalized mass: that of a table row of the mode with the vector's eigenvalue,
        # attached whenever the file prints one (a printed 0.0 is no mass: not attached).
        rows = [t for t in tables if t["mode"] == key[1] and _same_root(t, w)]
        masses = [t["generalized_mass"] for t in rows if t["generalized_mass"] != 0.0]
        if masses:
            assert g["gm"] is not None, key
            assert any(_close(g["gm"], m, 1e-30) for m in masses), key
        else:
            assert g["gm"] is None, key


def _same_root(row, vec):
    """The table row is the vector's root: the same eigenvalue to the header's print precision
    (NASTRAN-95 prints 6 digits on the vector page, 7 in the table)."""
    e = vec["eigenvalue"]
    return e is None or math.isclose(
        row["eigenvalue"], e, rel_tol=1e-5, abs_tol=1e-5 * (abs(e) + 1e-3)
    )


def _inspect(path):
    return CliRunner().invoke(main, ["inspect", str(path), "--json"])


@pytest.mark.parametrize("exp", EXPECTED, ids=lambda p: p.name[: -len(".json")])
def test_inspect_json_agrees_with_the_independent_reading(exp):
    doc = json.loads(exp.read_text())
    src = _source(exp)
    r = _inspect(src)
    if not doc["vectors"] and not doc["eigenvalue_tables"]:  # complex only: refused
        assert r.exit_code == 2 and "complex" in r.output.lower(), r.output
        return
    assert r.exit_code == 0, r.output
    got = json.loads(r.stdout)
    assert got["file"] == str(src) and got["sha256"] == doc["sha256"]
    # Every eigenvalue table, every row, as printed.
    assert len(got["eigenvalue_tables"]) == len(doc["eigenvalue_tables"])
    for t, e in zip(got["eigenvalue_tables"], doc["eigenvalue_tables"], strict=True):
        assert [r["mode"] for r in t["rows"]] == [r["mode"] for r in e]
        assert [r["order"] for r in t["rows"]] == [r["order"] for r in e]
        for row, want in zip(t["rows"], e, strict=True):
            for k in (
                "eigenvalue",
                "radians",
                "cycles",
                "generalized_mass",
                "generalized_stiffness",
            ):
                assert _close(row[k], want[k], 1e-30), (row["mode"], k)
    if not doc["vectors"]:
        assert got["kind"] == "eigenvalues" and got["subcases"] == []
        assert "no vectors" in got["note"] and "'eigenvalues:'" in got["note"]
        return
    want = {(v["subcase"], v["mode"]): v for v in doc["vectors"]}
    tables = [row for t in doc["eigenvalue_tables"] for row in t]
    seen = set()
    for sc in got["subcases"]:
        for m in sc["mode_table"]:
            key = (sc["subcase"], m["mode"])
            w = want[key]
            seen.add(key)
            assert sc["points"] == w["npoints"], key
            value = m["load_factor"] if got["kind"] == "buckling" else m["eigenvalue"]
            if w["eigenvalue"] is not None:
                assert _close(value, w["eigenvalue"], abs(w["eigenvalue"]) + 1e-3), key
            rows = [t for t in tables if t["mode"] == key[1] and _same_root(t, w)]
            masses = [t["generalized_mass"] for t in rows if t["generalized_mass"] != 0.0]
            if masses:
                assert any(_close(m["generalized_mass"], x, 1e-30) for x in masses), key
            else:
                assert m["generalized_mass"] is None, key
    assert seen == set(want)


def test_modes_over_different_points_are_written_as_printed_with_a_warning():
    src = REAL_NASTRAN / "pyNastran/f06/test/tests/test_no_rotations.f06"
    r = _convert(src)
    assert r.exit_code == 0
    assert "warning" in r.stderr and "points differ" in r.stderr and "a build refuses" in r.stderr
    got = _vectors(r.stdout)
    assert got[(None, 1)]["points"] == [1, 2, 3, 4, 5, 6]
    assert got[(None, 2)]["points"] == [1, 2, 3, 4]
    # and inspect shows them as printed, saying why no mode set holds them (the mode-set
    # reader refuses the file: tests/test_f06.py)
    r = CliRunner().invoke(main, ["inspect", str(src), "--json"])
    assert r.exit_code == 0
    doc = json.loads(r.stdout)
    assert doc["kind"] == "as-printed" and "4 (S in mode 1, G here)" in doc["note"]
    assert [s["points"] for s in doc["subcases"]] == [6, 4]
    r = CliRunner().invoke(main, ["check", str(src)])
    assert r.exit_code == 1 and "4 (S in mode 1, G here)" in r.output
