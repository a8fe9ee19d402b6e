"""The f06 reader: real Nastran files against an independent reading, and inline snippets."""

from __future__ import annotations

import io
import json

import numpy as np
import pytest

from lsqi_prep.errors import BucklingError, ReadError
from lsqi_prep.modeset import file_sha256
from lsqi_prep.readers import detect_format, f06, formats
from lsqi_prep.readers._fortran import (
    FortranFloatError,
    parse_char_matrix,
    parse_field_words,
    parse_float,
    parse_floats,
)
from tests.conftest import REAL_NASTRAN

SHARED = REAL_NASTRAN
REAL_F06 = sorted(
    p.relative_to(SHARED).as_posix() for p in SHARED.rglob("*.f06") if "expected" not in p.parts
)
COMPLEX_ONLY = {"models/fsi/fsi.f06"}
# A hand-edited fixture: point 4 is a scalar point in mode 1 and a grid point in mode 2.
INCONSISTENT = {"pyNastran/f06/test/tests/test_no_rotations.f06"}
# SOL 105: the vectors' eigenvalues are load factors (their headers print no CYCLES line).
BUCKLING = {"models/other/sbuckl2a.f06"}


def _expected(rel: str) -> dict:
    return json.loads((SHARED / "expected" / f"{rel}.json").read_text())


# Eigenvalue tables and no vectors: refused as a mode set, the tables read whole.
EIGENVALUE_ONLY = {
    rel for rel in REAL_F06 if not _expected(rel)["vectors"] and _expected(rel)["eigenvalue_tables"]
}
WITH_VECTORS = sorted(set(REAL_F06) - COMPLEX_ONLY - EIGENVALUE_ONLY)


def _component_sums(dofs, values):
    sums, abssums = [], []
    for c in range(1, 7):
        m = (dofs[:, 1] == c) | ((c == 1) & (dofs[:, 1] == 0))  # scalar points count in T1
        sums.append(values[m].sum())
        abssums.append(np.abs(values[m]).sum())
    return np.array(sums), np.array(abssums)


def _check_vector(got_dofs, got_values, got_types, got_eig, exp):
    assert got_eig == pytest.approx(exp["eigenvalue"], rel=1e-6)
    pids = got_dofs[np.sort(np.unique(got_dofs[:, 0], return_index=True)[1]), 0]
    assert pids.size == exp["npoints"]
    assert pids[0] == exp["first_point"] and pids[-1] == exp["last_point"]
    assert sorted(set(got_types)) == sorted(exp["types"])
    sums, abssums = _component_sums(got_dofs, got_values)
    ea = np.array(exp["abssum"])
    # Printed values carry 7 digits; sums may cancel, so the floor scales with abssum.
    np.testing.assert_allclose(abssums, ea, rtol=1e-6, atol=1e-30)
    es = np.array(exp["sum"])
    assert np.all(np.abs(sums - es) <= 1e-6 * np.abs(es) + 1e-9 * ea), (sums, es)


@pytest.mark.parametrize("rel", REAL_F06)
def test_real_file_vectors(rel):
    exp = _expected(rel)
    if rel in COMPLEX_ONLY:
        assert exp["vectors"] == []
        with pytest.raises(ReadError, match=r"line \d+: only complex eigenvectors"):
            f06.read(SHARED / rel)
        return
    if rel in EIGENVALUE_ONLY:
        with pytest.raises(ReadError, match=r"no eigenvectors: the file prints eigenvalue tables"):
            f06.read_vectors(SHARED / rel)
        return
    vectors = f06.read_vectors(SHARED / rel)
    assert [(v.subcase, v.mode) for v in vectors] == [
        (e["subcase"], e["mode"]) for e in exp["vectors"]
    ]
    for v, e in zip(vectors, exp["vectors"], strict=True):
        _check_vector(v.dofs, v.values, v.dof_types.tolist(), v.eigenvalue, e)


@pytest.mark.parametrize("rel", sorted(set(REAL_F06) - COMPLEX_ONLY))
def test_real_file_modesets(rel):
    exp = _expected(rel)
    path = SHARED / rel
    if rel in INCONSISTENT:
        # Mode 2 prints point 4 as a grid point, mode 1 as a scalar point (with 5 and 6 packed
        # on its line): no one mode set holds both, so read() refuses and says why.
        with pytest.raises(
            ReadError,
            match=r"line 45: eigenvector 2: points differ from mode 1 "
            r"\(line 34\): 2 point\(s\) \[5, 6\] missing, no "
            r"points extra, 1 point\(s\) of another type: 4 "
            r"\(S in mode 1, G here\)",
        ):
            f06.read(path)
        return
    if rel in EIGENVALUE_ONLY:
        with pytest.raises(
            ReadError,
            match=r"eigenvalue tables only .*companion eigenvalue source \('eigenvalues:'",
        ):
            f06.read(path)
        return
    if rel in BUCKLING:
        with pytest.raises(BucklingError, match=r"buckling eigenvectors .* load factors"):
            f06.read(path)
    sets = f06.read(path, buckling=rel in BUCKLING)
    by_key = {(s.subcase, int(m)): (s, j) for s in sets for j, m in enumerate(s.mode_ids)}
    assert len(by_key) == len(exp["vectors"])
    for e in exp["vectors"]:
        s, j = by_key[(e["subcase"], e["mode"])]
        types = s.point_types[
            np.searchsorted(np.sort(s.point_ids), s.dofs[:, 0], sorter=np.argsort(s.point_ids))
        ]
        _check_vector(s.dofs, s.shapes[:, j], types.tolist(), s.eigenvalues[j], e)
    for s in sets:
        assert s.provenance.format == "f06"
        assert s.provenance.sha256 == exp["sha256"] == file_sha256(path)
        # Generalized masses come from the table row of the same mode number.
        # ... of the table whose eigenvalues are the vectors' (sbuckl2a has one per subcase).
        matching = []
        for t in exp["eigenvalue_tables"]:
            rows = {r["mode"]: r for r in t}
            if all(
                int(m) in rows and rows[int(m)]["eigenvalue"] == pytest.approx(ev, rel=1e-6)
                for m, ev in zip(s.mode_ids, s.eigenvalues, strict=True)
            ):
                matching.append(rows)
        assert len(matching) == 1
        gm = np.array([matching[0][int(m)]["generalized_mass"] for m in s.mode_ids])
        np.testing.assert_allclose(s.generalized_mass, gm, rtol=1e-6)
        want = "mass" if np.all(np.abs(gm - 1) <= 1e-4) else "max"
        assert s.normalization == want


@pytest.mark.parametrize("rel", WITH_VECTORS)
def test_real_file_read_in_small_blocks_is_the_same(rel, monkeypatch):
    """Blocks that end anywhere (inside pages, between a header and its lines above) read the
    same vectors as whole-file blocks."""
    whole = f06.read_vectors(SHARED / rel)
    monkeypatch.setattr(f06._scan, "_CHUNK", 3000)
    small = f06.read_vectors(SHARED / rel)
    assert len(small) == len(whole)
    for a, b in zip(whole, small, strict=True):
        assert (a.subcase, a.mode, a.eigenvalue, a.line, a.pos) == (
            b.subcase,
            b.mode,
            b.eigenvalue,
            b.line,
            b.pos,
        )
        np.testing.assert_array_equal(a.dofs, b.dofs)
        np.testing.assert_array_equal(a.values, b.values)
        np.testing.assert_array_equal(a.dof_types, b.dof_types)


@pytest.mark.parametrize("rel", REAL_F06)
def test_real_file_eigenvalue_tables(rel):
    exp = _expected(rel)
    tables = f06.read_eigenvalues(SHARED / rel)
    assert len(tables) == len(exp["eigenvalue_tables"])
    for t, e in zip(tables, exp["eigenvalue_tables"], strict=True):
        assert t.mode_ids.tolist() == [r["mode"] for r in e]
        assert t.extraction_order.tolist() == [r["order"] for r in e]
        for attr, key in (
            ("eigenvalues", "eigenvalue"),
            ("radians", "radians"),
            ("cycles", "cycles"),
            ("generalized_mass", "generalized_mass"),
            ("generalized_stiffness", "generalized_stiffness"),
        ):
            np.testing.assert_allclose(
                getattr(t, attr), [r[key] for r in e], rtol=1e-6, atol=1e-300
            )


def test_real_file_specifics():
    bah = f06.read(SHARED / "pyNastran/bdf/cards/aero/examples/gloads/case4/bah.f06")[0]
    assert bah.n_modes == 11 and bah.mode_ids.tolist() == list(range(1, 12))
    assert bah.eigenvalues[0] == pytest.approx(-1.939822e-14, rel=1e-6)
    table = f06.read_eigenvalues(SHARED / "pyNastran/bdf/cards/aero/examples/gloads/case4/bah.f06")
    assert table[0].extraction_order[0] == 12 and table[0].generalized_mass[-1] == 0.0
    buck = f06.read(SHARED / "models/other/sbuckl2a.f06", buckling=True)
    assert [s.subcase for s in buck] == [2, 4]
    assert [s.mode_ids.tolist() for s in buck] == [[1, 2], [1, 2]]
    assert buck[0].generalized_mass[0] == pytest.approx(3.067983)
    assert buck[1].generalized_mass[0] != buck[0].generalized_mass[0]
    rot = f06.read(SHARED / "pyNastran/f06/test/tests/test_no_rotations.f06", points=[1, 2, 3])
    assert rot[0].dofs[:, 1].max() == 3  # blank R1-R3: no rotation DOFs
    fm = f06.read(SHARED / "pyNastran/bdf/cards/aero/examples/nlfltr/case3/fict_mass.f06")[0]
    assert fm.n_modes == 35 and fm.point_ids.size == 413


# ------------------------------------------------------------------------------ snippets
def _f(v: str) -> str:
    return (v if v.startswith("-") else " " + v).ljust(15)


def _row(pid: int, typ: str, *vals: str) -> str:
    return f" {pid:>13}      {typ}     " + "".join(_f(v) for v in vals)


PAGE = "1    SNIPPET                                              JULY   1, 2024  NX NASTRAN   PAGE {n}"
COLS = (
    "      POINT ID.   TYPE          T1             T2             T3             R1"
    "             R2             R3"
)


def _header(mode: int, eig: str, subcase: int | None = None, page: int = 1) -> list[str]:
    label = "0" + (f"{'':100}SUBCASE {subcase}" if subcase is not None else "")
    return [
        PAGE.format(n=page),
        "     SUBTITLE",
        label,
        f"      EIGENVALUE =  {eig}",
        f"          CYCLES =  1.000000E+00         R E A L   E I G E N V E C T O R   N O ."
        f"{mode:>11}",
        " ",
        COLS,
    ]


def _eigtable(rows, subcase=None) -> list[str]:
    label = "0" + (f"{'':100}SUBCASE {subcase}" if subcase is not None else "")
    out = [
        PAGE.format(n=1),
        "     SUBTITLE",
        label,
        " ",
        "                                              R E A L   E I G E N V A L U E S",
        "   MODE    EXTRACTION      EIGENVALUE            RADIANS             CYCLES"
        "            GENERALIZED         GENERALIZED",
        "    NO.       ORDER                                                          "
        "             MASS              STIFFNESS",
    ]
    for mode, eig, gm in rows:
        w = np.sqrt(abs(float(eig)))
        k = float(eig) * float(gm)
        out.append(
            f"{mode:>9}{mode:>10}        {eig}        {w:.6E}        {w / 2 / np.pi:.6E}"
            f"        {gm}        {k:.6E}"
        )
    return out


G6 = (
    "1.000000E+00",
    "2.000000E+00",
    "3.000000E+00",
    "4.000000E+00",
    "5.000000E+00",
    "6.000000E+00",
)


def _two_mode_text(eig1="1.000000E+02", eig2="4.000000E+02") -> str:
    lines = [
        *_header(1, eig1),
        _row(1, "G", *G6),
        _row(2, "G", *G6),
        *_header(1, eig1, page=2),
        _row(3, "G", *G6),
        *_header(2, eig2, page=3),
        _row(1, "G", *G6),
        _row(2, "G", *G6),
        _row(3, "G", *G6),
    ]
    return "\n".join(lines) + "\n"


def _sio(text: str) -> io.StringIO:
    return io.StringIO(text, newline="")


def test_page_break_continues_the_vector():
    (ms,) = f06.read(_sio(_two_mode_text()))
    assert ms.subcase is None and ms.mode_ids.tolist() == [1, 2]
    assert ms.point_ids.tolist() == [1, 2, 3]
    assert ms.dofs.shape == (18, 2)
    np.testing.assert_array_equal(ms.shapes[:, 0], np.tile(np.arange(1.0, 7.0), 3))
    np.testing.assert_array_equal(ms.eigenvalues, [100.0, 400.0])
    assert ms.generalized_mass is None and ms.normalization == "unknown"
    assert ms.provenance.path == "<stream>" and ms.provenance.sha256 == ""


def test_crlf_reads_the_same(tmp_path):
    text = _two_mode_text()
    (a,) = f06.read(_sio(text))
    (b,) = f06.read(_sio(text.replace("\n", "\r\n")))
    p = tmp_path / "crlf.f06"
    p.write_bytes(text.replace("\n", "\r\n").encode())
    (c,) = f06.read(p)
    for other in (b, c):
        np.testing.assert_array_equal(a.dofs, other.dofs)
        np.testing.assert_array_equal(a.shapes, other.shapes)
    assert c.provenance.sha256 == file_sha256(p)


def test_lines_without_trailing_blanks(tmp_path):
    """Real files end a line after its last printed character: inside the last field, after
    a trailing 0.0, or after T3 when the rotations are blank."""
    lines = [
        *_header(1, "1.000000E+02"),
        _row(1, "G", *G6[:5], "-6.000000E-01"),
        _row(2, "G", *G6[:5], "0.0"),
        _row(3, "G", *G6[:3]),
        _row(4, "G", *G6[:3]),
        *_header(2, "2.000000E+02"),
        _row(1, "G", *G6),
        _row(2, "G", *G6),
        _row(3, "G", *G6[:3]),
        _row(4, "G", *G6[:3]),
    ]
    text = "\n".join(line.rstrip() for line in lines) + "\n"
    (ms,) = f06.read(_sio(text))
    assert ms.dofs[:, 1].tolist() == [1, 2, 3, 4, 5, 6] * 2 + [1, 2, 3] * 2
    np.testing.assert_array_equal(ms.shapes[:12, 0], [1, 2, 3, 4, 5, -0.6, 1, 2, 3, 4, 5, 0])
    p = tmp_path / "trimmed.f06"
    p.write_bytes(text.replace("\n", "\r\n").encode())
    (crlf,) = f06.read(p)
    np.testing.assert_array_equal(crlf.shapes, ms.shapes)


def test_errors_on_files_name_the_line(tmp_path):
    """A file is memory-mapped; its errors are ReadErrors all the same (not a failure to
    unmap it)."""
    p = tmp_path / "bad.f06"
    p.write_text(
        "\n".join(
            [
                *_header(1, "1.000000E+02"),
                _row(1, "G", *G6),
                _row(2, "G", "1.000000E+00", "1.0000O0E+00", *G6[2:]),
            ]
        )
        + "\n"
    )
    with pytest.raises(
        ReadError,
        match=r"bad.f06, line 9: point 2, column T2: expected a "
        r"number, found '1.0000O0E\+00'",
    ):
        f06.read(p)
    p.write_text(_two_mode_text() + "\n".join(_header(3, "9.000000E+02", page=4)) + "\n")
    with pytest.raises(ReadError, match=r"line 32: eigenvector 3: expected point lines"):
        f06.read(p)


def test_fortran_floats_without_exponent_letter():
    lines = [
        *_header(1, "1.000000E+02"),
        _row(7, "G", "1.234567-100", "-3.600000-05", "0.0", "-2.500000+10", "1.0", "-0.5"),
    ]
    (ms,) = f06.read(_sio("\n".join(lines)))
    np.testing.assert_array_equal(
        ms.shapes[:, 0], [1.234567e-100, -3.6e-05, 0.0, -2.5e10, 1.0, -0.5]
    )


def test_scalar_points_packed_on_a_line():
    lines = [
        *_header(1, "1.000000E+02"),
        _row(1, "G", *G6),
        _row(10, "S", "1.000000E-01", "2.000000E-01", "3.000000E-01"),
        _row(20, "E", "7.000000E+00"),
    ]
    (ms,) = f06.read(_sio("\n".join(lines) + "\n"))
    assert ms.point_ids.tolist() == [1, 10, 11, 12, 20]
    assert ms.point_types.tolist() == ["G", "S", "S", "S", "E"]
    np.testing.assert_array_equal(ms.dofs[6:], [[10, 0], [11, 0], [12, 0], [20, 0]])
    np.testing.assert_array_equal(ms.shapes[6:, 0], [0.1, 0.2, 0.3, 7.0])


def test_blank_rotations_give_no_rotation_dofs():
    lines = [*_header(1, "1.000000E+02"), _row(1, "G", *G6[:3]), _row(2, "G", *G6[:3])]
    (ms,) = f06.read(_sio("\n".join(lines)))
    assert ms.dofs.tolist() == [[1, 1], [1, 2], [1, 3], [2, 1], [2, 2], [2, 3]]


def test_truncated_table_names_the_line():
    text = _two_mode_text() + "\n".join(_header(3, "9.000000E+02", page=4)) + "\n"
    with pytest.raises(
        ReadError,
        match=r"<stream>, line 32: eigenvector 3: expected point "
        r"lines after the header, found end of file",
    ):
        f06.read(_sio(text))
    # Cut in the middle of mode 2: its points differ from mode 1's.
    cut = _two_mode_text().splitlines()[:-1]
    with pytest.raises(
        ReadError,
        match=r"line 22: eigenvector 2: points differ from mode 1 "
        r"\(line 5\): 1 point\(s\) \[3\] missing",
    ):
        f06.read(_sio("\n".join(cut)))


def test_non_numeric_field_names_line_and_column():
    lines = [
        *_header(1, "1.000000E+02"),
        _row(1, "G", *G6),
        _row(2, "G", "1.000000E+00", "ABC", *G6[2:]),
    ]
    with pytest.raises(
        ReadError,
        match=r"line 9: point 2, column T2: expected a number, "
        r"found 'ABC'",
    ):
        f06.read(_sio("\n".join(lines)))


def test_missing_points_between_modes_is_an_error():
    lines = [
        *_header(1, "1.000000E+02"),
        _row(1, "G", *G6),
        _row(2, "G", *G6),
        *_header(2, "2.000000E+02"),
        _row(1, "G", *G6),
        _row(5, "G", *G6),
    ]
    with pytest.raises(ReadError, match=r"\[2\] missing, 1 point\(s\) \[5\] extra"):
        f06.read(_sio("\n".join(lines)))
    vectors = f06.read_vectors(_sio("\n".join(lines)))  # each vector on its own still reads
    assert [v.point_ids.tolist() for v in vectors] == [[1, 2], [1, 5]]


def test_a_mode_printed_in_another_point_order_follows_the_first():
    """Modes 1 and 3 print points 1, 2, 3; mode 2 prints 3, 1, 2: its values land on the rows
    of the first mode's points (and modes 1 and 3 take the band-wise copy of whole vectors)."""
    lines = []
    for m, order in ((1, (1, 2, 3)), (2, (3, 1, 2)), (3, (1, 2, 3))):
        lines += _header(m, f"{m}.000000E+02", page=m)
        lines += [_row(p, "G", *(f"{m}.{p}{c}0000E+00" for c in range(6))) for p in order]
    (ms,) = f06.read(_sio("\n".join(lines) + "\n"))
    assert ms.point_ids.tolist() == [1, 2, 3]
    want = [[m + p / 10 + c / 100 for m in (1, 2, 3)] for p in (1, 2, 3) for c in range(6)]
    np.testing.assert_allclose(ms.shapes, want, rtol=1e-12)


def test_subcases_are_keyed_and_modes_restart():
    lines = [
        *_eigtable(
            [(1, "1.000000E+02", "1.000000E+00"), (2, "2.000000E+02", "1.000000E+00")], subcase=1
        ),
        *_header(1, "1.000000E+02", 1),
        _row(1, "G", *G6),
        *_header(2, "2.000000E+02", 1),
        _row(1, "G", *G6),
        *_eigtable([(1, "5.000000E+02", "3.000000E+00")], subcase=2),
        *_header(1, "5.000000E+02", 2),
        _row(1, "G", *G6[:3]),
        _row(4, "G", *G6[:3]),
    ]
    sets = f06.read(_sio("\n".join(lines)))
    assert [s.subcase for s in sets] == [1, 2]
    assert [s.mode_ids.tolist() for s in sets] == [[1, 2], [1]]
    assert sets[0].normalization == "mass" and sets[1].normalization == "max"
    np.testing.assert_array_equal(sets[1].generalized_mass, [3.0])
    assert sets[1].point_ids.tolist() == [1, 4]
    tables = f06.read_eigenvalues(_sio("\n".join(lines)))
    assert [t.subcase for t in tables] == [1, 2]


def test_the_table_matching_the_vectors_is_used():
    # Before and after residual-vector augmentation: the second lists the extra mode 3.
    before = _eigtable([(1, "1.000000E+02", "2.000000E+00"), (2, "2.000000E+02", "2.000000E+00")])
    after = _eigtable([(1, "1.000000E+02", "1.000000E+00"), (2, "2.000000E+02", "1.000000E+00")])
    after_p2 = _eigtable([(3, "3.000000E+02", "1.000000E+00")])  # the same table, next page
    lines = [*before, *after, *after_p2]
    for m in (1, 2, 3):
        lines += [*_header(m, f"{m}.000000E+02"), _row(1, "G", *G6)]
    tables = f06.read_eigenvalues(_sio("\n".join(lines)))
    assert [t.mode_ids.tolist() for t in tables] == [[1, 2], [1, 2, 3]]
    (ms,) = f06.read(_sio("\n".join(lines)))
    np.testing.assert_array_equal(ms.generalized_mass, [1.0, 1.0, 1.0])
    assert ms.normalization == "mass"


def test_points_filter_keeps_only_those_points():
    lines = [
        *_header(1, "1.000000E+02"),
        _row(1, "G", *G6),
        _row(2, "G", *G6),
        _row(10, "S", "1.000000E-01", "2.000000E-01", "3.000000E-01"),
        *_header(2, "2.000000E+02"),
        _row(1, "G", *G6),
        _row(2, "G", *G6),
        _row(10, "S", "4.000000E-01", "5.000000E-01", "6.000000E-01"),
    ]
    (ms,) = f06.read(_sio("\n".join(lines)), points=[2, 11, 99])
    assert ms.point_ids.tolist() == [2, 11]
    np.testing.assert_array_equal(ms.shapes[-1], [0.2, 0.5])
    assert ms.dofs.shape == (7, 2)


def test_other_tables_and_complex_vectors_are_ignored():
    disp = [
        PAGE.format(n=9),
        "0",
        "                                             D I S P L A C E M E N T   V E C T O R",
        " ",
        COLS,
        _row(1, "G", *G6),
        _row(2, "G", *G6),
    ]
    cplx = [
        "0",
        "      COMPLEX EIGENVALUE =  0.000000E+00,  1.000000E+00",
        "                                       C O M P L E X   E I G E N V E C T O R   NO."
        "          1",
        "                                                          (REAL/IMAGINARY)",
        " ",
        COLS,
        "0" + _row(1, "G", *G6)[1:],
        "   " + "".join(_f(v) for v in G6),
    ]
    text = _two_mode_text() + "\n".join(disp + cplx) + "\n"
    (ms,) = f06.read(_sio(text))
    assert ms.n_modes == 2 and ms.point_ids.tolist() == [1, 2, 3]


END = "1                                        * * * END OF JOB * * *"


def test_no_vectors_is_an_error():
    with pytest.raises(ReadError, match="no real eigenvector table and no eigenvalue table found"):
        f06.read(_sio(PAGE.format(n=1) + "\n" + END + "\n"))
    table = "\n".join([*_eigtable([(1, "1.000000E+02", "1.000000E+00")]), END]) + "\n"
    with pytest.raises(
        ReadError, match=r"eigenvalue tables only \(1 table\(s\), 1 row\(s\), from line 5\)"
    ):
        f06.read(_sio(table))
    (t,) = f06.read_eigenvalues(_sio(table))
    assert t.mode_ids.tolist() == [1] and t.line == 5


def test_a_file_ending_inside_the_eigenvalue_table_is_an_error():
    rows = [(m, f"{m}.000000E+02", "1.000000E+00") for m in (1, 2, 3)]
    for tail in ("\n", "\n \n\n"):  # ends on the last row, or on blank lines after it
        with pytest.raises(
            ReadError,
            match=r"line 10: the file ends inside the eigenvalue table of line 5 \(after 3 row\(s\)\)",
        ):
            f06.read_eigenvalues(_sio("\n".join(_eigtable(rows)) + tail))


def test_registered_and_sniffed():
    assert formats()["f06"].read is f06.read
    assert detect_format(_sio(_two_mode_text())).name == "f06"


# ------------------------------------------------------------------------------ _fortran
def test_parse_floats_matches_python_float_exactly():
    rng = np.random.default_rng(7)
    v = rng.standard_normal(20000) * 10.0 ** rng.integers(-40, 40, 20000)
    texts = np.array([f"{x:15.6E}" for x in v])
    np.testing.assert_array_equal(parse_floats(texts), [float(t) for t in texts])
    chars = np.frombuffer("".join(t.ljust(15) for t in texts).encode(), np.uint8)
    got = parse_char_matrix(chars.reshape(-1, 15), at=2)
    np.testing.assert_array_equal(got, [float(t) for t in texts])


@pytest.mark.parametrize(
    "text, value",
    [
        ("1.234567-100", 1.234567e-100),
        ("-3.6-05", -3.6e-05),
        ("2.9+7", 2.9e7),
        (" 1.0D+00", 1.0),
        ("-.5", -0.5),
        ("12", 12.0),
        ("-0.000000E+00", -0.0),
        ("1.5e3", 1500.0),
    ],
)
def test_fortran_forms(text, value):
    assert parse_float(text) == value
    assert parse_floats([text, b"1.0"])[0] == value


def test_parse_floats_names_the_bad_field():
    with pytest.raises(FortranFloatError, match="found 'x1'") as e:
        parse_floats([["1.0", "2.0"], ["x1", "3"]])
    assert e.value.index == 2
    with pytest.raises(FortranFloatError) as e:
        parse_floats(["1.0", "   "])
    assert e.value.index == 1


def _words(texts):
    """Two '<u8' words per 15-column field, as the f06 reader cuts them from a line."""
    chars = np.frombuffer(("".join(texts) + " ").encode(), np.uint8)
    n = len(texts)
    return (
        np.ndarray((n,), "<u8", buffer=chars, strides=(15,)),
        np.ndarray((n,), "<u8", buffer=chars, offset=8, strides=(15,)),
    )


def test_parse_field_words_matches_python_float_exactly():
    rng = np.random.default_rng(11)
    v = rng.standard_normal(30000) * 10.0 ** rng.integers(-40, 40, 30000)
    v[rng.random(v.size) < 0.1] = 0.0
    texts = [" 0.0           " if x == 0 else f"{x:13.6E}".rjust(13).ljust(15) for x in v]
    texts += [
        "               ",
        " 1.234567-100  ",
        "-3.600000-05   ",
        " 1.0           ",
        "-0.000000E+00  ",
        " 9.999999E+16  ",
        " 1.000000E+17  ",
        "-1.000000E-17  ",
        "  12           ",
        " 1.5D+03       ",
    ]
    vals, present = parse_field_words(*_words(texts))
    want = [parse_float(t) if t.strip() else 0.0 for t in texts]
    np.testing.assert_array_equal(vals, want)
    np.testing.assert_array_equal(np.signbit(vals), np.signbit(want))
    assert present.tolist() == [bool(t.strip()) for t in texts]


def test_parse_field_words_row_width_blanks_past_the_line():
    texts = [" 1.000000E+00\n ", "-2.500000E-03\r\n", " 0.0\n123456789A", "\nXXXXXXXXXXXXXX"]
    w0, w1 = _words(texts)
    vals, present = parse_field_words(w0.reshape(1, 4), w1.reshape(1, 4), [34])
    assert vals.tolist() == [[1.0, -0.0025, 0.0, 0.0]]
    assert present.tolist() == [[True, True, True, False]]
    # A row that ends before its first field (or before the column the fields start in).
    vals, present = parse_field_words(np.stack([w0, w0]), np.stack([w1, w1]), np.array([0, -5]))
    assert vals.tolist() == [[0.0] * 4] * 2 and not present.any()


@pytest.mark.parametrize("base", [" 1.234567E+05  ", "-9.876543E-12  ", " 0.0           "])
def test_parse_field_words_every_single_character_change(base):
    """Each column of a field replaced by each byte value: the word-wise fast path gives what
    the character-matrix parser gives (value and sign bit, or an error for the same field)."""

    def outcome(fn):
        try:
            v = float(fn())
        except FortranFloatError:
            return "error"
        return (v, bool(np.signbit(v)))

    for col in range(15):
        for byte in range(256):
            text = bytearray(base.encode())
            text[col] = byte
            chars = np.frombuffer(bytes(text) + b" ", np.uint8)
            w0 = np.ndarray((1,), "<u8", buffer=chars)
            w1 = np.ndarray((1,), "<u8", buffer=chars, offset=8)
            fast = outcome(lambda: parse_field_words(w0, w1)[0][0])  # noqa: B023
            ref = outcome(lambda: parse_char_matrix(chars[None, :15], at=0)[0])  # noqa: B023
            if bytes(text).strip() == b"":
                ref = (0.0, False)  # a blank field: 0.0, not present
            assert fast == ref, (bytes(text), fast, ref)


@pytest.mark.parametrize(
    "bad",
    [
        "!1.000000E+00  ",
        " 1.000000E+00 x",
        " 1.00000aE+00  ",
        " 1,000000E+00  ",
        " 1.000000F+00  ",
        " 1.000000E*00  ",
        "(1.000000E+00  ",
        " :.000000E+00  ",
        "-1/000000E+00  ",
        " 1.000000E+/0  ",
    ],
)
def test_parse_field_words_names_the_bad_field(bad):
    with pytest.raises(FortranFloatError) as e:
        parse_field_words(*_words([" 1.000000E+00  ", bad, " 2.0           "]))
    assert e.value.index == 1 and e.value.text == bad.strip()


def test_benchmark_file_reads_the_same_with_both_readers(tmp_path):
    """The benchmark's generated f06 (real page layout) gives the same numbers with the reader
    and the line-by-line baseline (``run`` raises otherwise), and the 60-point filter keeps 60
    points (speed: make bench)."""
    import importlib.util
    from pathlib import Path

    path = Path(__file__).parents[1] / "benchmarks" / "bench_f06.py"
    spec = importlib.util.spec_from_file_location("bench_f06", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    res = mod.run(tmp_path, 2, rounds=1)
    assert res["file_mb"] >= 2 and res["n_modes"] == 20
    assert len(res["speedup_cpu_rounds"].split(", ")) == 1
    # the whole command ran (it exits 0, or the figure raises) against the baseline's process
    assert res["command_cpu_s"] > 0 and res["baseline_command_cpu_s"] > 0
