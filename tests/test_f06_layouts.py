"""The f06 layouts beyond MSC's plain one, as tiny listings: NASTRAN-95 tables and harmonics,
subtitled and superelement tables, modes printed in parts, MYSTRAN, buckling; what
``readers.describe`` says a file holds; and what reading imports."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from lsqi_prep import readers
from lsqi_prep.cli import main
from lsqi_prep.errors import BucklingError, NumericalError, ReadError
from lsqi_prep.readers import f06
from tests.conftest import REAL_NASTRAN
from tests.test_f06 import END, G6, _eigtable, _header, _row, _sio


def _text(lines) -> str:
    return "\n".join(lines) + "\n"


def _vals(m: int) -> list[str]:
    return [f"{m}.{k}00000E+00" for k in range(1, 7)]


# ------------------------------------------------------------------------------ NASTRAN-95
N95_TABLE = [
    "1     DEMONSTRATION                                                 /    95 SUN SOLARIS NASTRAN    / MAY 17, 95 / PAGE    2",
    "0",
    " ",
    "                                              R E A L   E I G E N V A L U E S",
    "",
    "   MODE    EXTRACTION       EIGENVALUE            RADIAN              CYCLIC           GENERALIZED         GENERALIZED",
    "    NO.       ORDER                              FREQUENCY           FREQUENCY            MASS              STIFFNESS",
    "",
    "",
    "                                     ****************************************************************",
    "                                     *                                                              *",
    "                                     *",
    "+                                             NASTRAN INFORMATION MESSAGE 3307, POTENTIALLY         *",
    "                                     *         1 EIGENVALUE(S) AT LOW FREQ. END NOT FOUND           *",
    "                                     ****************************************************************",
    "",
    "        1         2        1.000000E+02        1.000000E+01        1.591549E+00        2.500000E+00        2.500000E+02",
    "        2         1        4.000000E+02        2.000000E+01        3.183099E+00        0.0                 0.0",
]


def _n95_header(mode: int, eig: str, harmonic: bool = False) -> list[str]:
    cols = (
        "     HARMONIC   POINT-ID     T1        POINT-ID     T1"
        if harmonic
        else "      POINT ID.   TYPE          T1             T2             T3             R1"
    )
    return [
        "1     DEMONSTRATION                                                 /    95 SUN SOLARIS NASTRAN    / MAY 17, 95 / PAGE    3",
        "0",
        f"      EIGENVALUE =  {eig}    (CYCLIC FREQUENCY =  1.591549E+00 HZ)",
        "",
        f"                                         R E A L   E I G E N V E C T O R   N O .{mode:>11}",
        " ",
        cols,
    ]


def test_nastran95_table_with_blank_lines_and_a_message_box():
    lines = [*N95_TABLE]
    for m, eig in ((1, "0.100000E+03"), (2, "0.400000E+03")):
        lines += [*_n95_header(m, eig), _row(10, "S", "1.000000E+00", f"{m}.000000E-01")]
        # the fluid harmonics, printed again under the same header: not part of the vector
        lines += [
            *_n95_header(m, eig, harmonic=True),
            "           1*     1090   5.125281E-02    2090   1.013905E-01",
        ]
    (t,) = f06.read_eigenvalues(_sio(_text([*lines, END])))
    assert t.mode_ids.tolist() == [1, 2] and t.extraction_order.tolist() == [2, 1]
    np.testing.assert_array_equal(t.generalized_mass, [2.5, 0.0])
    (ms,) = f06.read(_sio(_text([*lines, END])))
    assert ms.point_ids.tolist() == [10, 11] and ms.point_types.tolist() == ["S", "S"]
    np.testing.assert_array_equal(ms.shapes, [[1.0, 1.0], [0.1, 0.2]])
    # A generalized mass printed as 0.0 next to a vector is none: NaN, never divided by.
    assert ms.generalized_mass[0] == 2.5 and np.isnan(ms.generalized_mass[1])
    assert ms.normalization == "max"  # told by the vectors (largest magnitude 1), not the masses
    with pytest.raises(NumericalError, match="generalized masses are unknown"):
        ms.mass_normalized()


# ------------------------------------------------------------------------------ tables
def test_a_subtitled_table_is_read_and_the_vectors_take_the_one_that_matches():
    before = _eigtable([(1, "1.000000E+02", "2.000000E+00")])
    before.insert(
        5, "                                         (BEFORE AUGMENTATION OF RESIDUAL VECTORS)"
    )
    after = _eigtable([(1, "1.000000E+02", "1.000000E+00"), (2, "9.000000E+02", "1.000000E+00")])
    after.insert(
        5, "                                         (AFTER AUGMENTATION OF RESIDUAL VECTORS)"
    )
    lines = [*before, *after]
    for m, eig in ((1, "1.000000E+02"), (2, "9.000000E+02")):
        lines += [*_header(m, eig), _row(1, "G", *G6)]
    tables = f06.read_eigenvalues(_sio(_text([*lines, END])))
    assert [t.subtitle for t in tables] == [
        "BEFORE AUGMENTATION OF RESIDUAL VECTORS",
        "AFTER AUGMENTATION OF RESIDUAL VECTORS",
    ]
    assert [t.mode_ids.size for t in tables] == [1, 2]
    (ms,) = f06.read(_sio(_text([*lines, END])))
    np.testing.assert_array_equal(ms.generalized_mass, [1.0, 1.0])


def test_superelement_vectors_take_the_residual_table():
    """A superelement run prints the residual modes' table once, under the residual's
    subcase, and the same modes' vectors again under each superelement's."""
    rows = [(1, "1.000000E+02", "3.000000E+00"), (2, "4.000000E+02", "3.000000E+00")]
    lines = [
        *_eigtable([(1, "7.000000E+05", "1.000000E+00")], subcase=1),
        *_eigtable(rows, subcase=3),
    ]
    for sc in (3, 1):
        for m, eig in ((1, "1.000000E+02"), (2, "4.000000E+02")):
            lines += [*_header(m, eig, sc), _row(1 if sc == 3 else 6, "G", *G6)]
    sets = f06.read(_sio(_text([*lines, END])))
    assert [s.subcase for s in sets] == [3, 1]
    for s in sets:
        np.testing.assert_array_equal(s.generalized_mass, [3.0, 3.0])


# ------------------------------------------------------------------------------ chunks
def test_a_mode_printed_in_two_parts_is_joined():
    """MSC flutter runs print every vector over the structural grids, then again over the
    aerodynamic grids on later pages, under the same mode number."""
    lines = []
    for grids in ((1, 2), (601, 602)):
        for m, eig in ((1, "1.000000E+02"), (2, "4.000000E+02")):
            lines += [*_header(m, eig), *(_row(g, "G", *_vals(m)) for g in grids)]
    (ms,) = f06.read(_sio(_text(lines)))
    assert ms.mode_ids.tolist() == [1, 2] and ms.point_ids.tolist() == [1, 2, 601, 602]
    np.testing.assert_array_equal(ms.shapes[:, 1], np.tile([2.1, 2.2, 2.3, 2.4, 2.5, 2.6], 4))
    (v1, v2) = f06.read_vectors(_sio(_text(lines)))
    assert v1.point_ids.tolist() == [1, 2, 601, 602] and v1.line == 5


def test_parts_of_one_mode_with_other_eigenvalues_are_an_error():
    lines = [*_header(1, "1.000000E+02"), _row(1, "G", *G6), *_header(2, "4.000000E+02")]
    lines += [_row(1, "G", *G6), *_header(1, "1.100000E+02"), _row(601, "G", *G6)]
    with pytest.raises(
        ReadError,
        match=r"line 21: eigenvector 1: printed again with EIGENVALUE = 110.0, expected 100.0",
    ):
        f06.read(_sio(_text(lines)))


def test_parts_of_one_mode_over_one_point_must_agree():
    lines = [*_header(1, "1.000000E+02"), _row(1, "G", *G6), *_header(2, "4.000000E+02")]
    lines += [_row(1, "G", *G6), *_header(1, "1.000000E+02"), _row(1, "G", *_vals(7))]
    with pytest.raises(
        ReadError, match=r"line 24: eigenvector 1: point 1 printed twice with different values"
    ):
        f06.read(_sio(_text(lines)))


# ------------------------------------------------------------------------------ MYSTRAN
MYSTRAN_TABLE = [
    "                                            R E A L   E I G E N V A L U E S",
    "    MODE  EXTRACTION      EIGENVALUE           RADIANS              CYCLES            GENERALIZED         GENERALIZED        ",
    "   NUMBER   ORDER                                                                        MASS              STIFFNESS",
    "",
    "        1       1       -2.808731E-11*       5.299746E-06        8.434808E-07        1.000000E+00       -2.808731E-11",
    "        2       2        1.379829E+05        3.714605E+02        5.911978E+01        1.000000E+00        1.379829E+05",
    " ",
    " *INFORMATION: ASTERISK INDICATES        1 NEGATIVE EIGENVALUES.",
]


def _mystran_vector(mode: int, title: str = "E I G E N V E C T O R") -> list[str]:
    return [
        " ",
        f" OUTPUT FOR EIGENVECTOR {mode:>8}",
        " BAR WITH 2 ELEMENTS",
        " FREE-FREE EIGENVALUES",
        " ",
        f"                                                         {title}",
        "                                              (in global coordinate system at each grid)",
        "           GRID     COORD      T1            T2            T3            R1            R2            R3",
        "                     SYS",
        f"              1        0  0.0           0.0           {mode}.000000E+00  0.0           3.908714E-01  0.0         ",
        f"              2        0  0.0           0.0          -{mode}.000000E+00  0.0           3.908714E-01  0.0         ",
        "                         ------------- ------------- ------------- ------------- ------------- -------------",
        " MAX (for output set):    0.0           0.0           3.964108E+00  0.0           3.908714E-01  0.0         ",
    ]


def _mystran(vectors) -> str:
    spc = _mystran_vector(1, "S P C   F O R C E S")[:9]  # another table of the same mode
    return _text([*MYSTRAN_TABLE, *vectors, *spc, " >> MYSTRAN END"])


def test_mystran_layout_reads_with_the_eigenvalues_of_its_table():
    text = _mystran([*_mystran_vector(1), *_mystran_vector(2)])
    (ms,) = f06.read(_sio(text))
    assert ms.subcase is None and ms.mode_ids.tolist() == [1, 2]
    np.testing.assert_array_equal(ms.eigenvalues, [-2.808731e-11, 1.379829e05])
    np.testing.assert_array_equal(ms.generalized_mass, [1.0, 1.0])
    assert ms.point_ids.tolist() == [1, 2] and ms.dofs.shape == (12, 2)
    np.testing.assert_array_equal(ms.shapes[[2, 8], 1], [2.0, -2.0])
    (v1, _) = f06.read_vectors(_sio(text))
    assert v1.eigenvalue == -2.808731e-11 and v1.line == 10


def test_mystran_damaged_title_is_an_error():
    text = _mystran([*_mystran_vector(1), *_mystran_vector(2, "E I G E N V E $ C T O R")])
    with pytest.raises(
        ReadError, match=r"line 23: MYSTRAN output for eigenvector 2: expected the title"
    ):
        f06.read(_sio(text))


def test_mystran_buckling_table_is_labelled():
    table = [
        "                                            R E A L   E I G E N V A L U E S",
        "                                           (subcase 1 buckling load factors)",
        "",
        "                                         MODE  EXTRACTION      EIGENVALUE",
        "                                        NUMBER   ORDER",
        "",
        "                                              1       1        2.500000E+00",
        "                                              2       2        7.100000E+00",
        " ",
    ]
    text = _text([*table, *_mystran_vector(1), *_mystran_vector(2), " >> MYSTRAN END"])
    (t,) = f06.read_eigenvalues(_sio(text))
    assert t.buckling and t.subtitle == "subcase 1 buckling load factors"
    np.testing.assert_array_equal(t.eigenvalues, [2.5, 7.1])
    assert np.isnan(t.generalized_mass).all()
    with pytest.raises(BucklingError, match="eigenvalues 2.5, 7.1 are load factors"):
        f06.read(_sio(text))
    (ms,) = f06.read(_sio(text), buckling=True)
    assert ms.generalized_mass is None


# ------------------------------------------------------------------------------ buckling
def _buckling_header(mode: int, eig: str, subcase: int) -> list[str]:
    """SOL 105: the vector header prints the eigenvalue (a load factor), no CYCLES."""
    h = _header(mode, eig, subcase)
    h[4] = (
        f"                                         R E A L   E I G E N V E C T O R   N O .{mode:>11}"
    )
    return h


def test_buckling_vectors_are_refused_as_a_mode_set_and_read_when_asked():
    lines = [*_buckling_header(1, "2.060657E+00", 2), _row(100, "G", *G6)]
    lines += [*_buckling_header(2, "3.126716E+00", 2), _row(100, "G", *G6)]
    with pytest.raises(
        BucklingError,
        match=r"line 5: subcase 2: buckling eigenvectors \(eigenvalues 2.060657, 3.126716 are load "
        r"factors, not omega\^2",
    ):
        f06.read(_sio(_text(lines)))
    (ms,) = f06.read(_sio(_text(lines)), buckling=True)
    np.testing.assert_array_equal(ms.eigenvalues, [2.060657, 3.126716])
    assert [v.buckling for v in f06.read_vectors(_sio(_text(lines)))] == [True, True]
    # one header of a subcase printed as normal modes print theirs: the file is damaged
    lines[8 + 4] = _header(2, "3.126716E+00", 2)[4]
    with pytest.raises(
        ReadError, match=r"line 13: subcase 2, eigenvector 2: its header has the 'CYCLES ='"
    ):
        f06.read(_sio(_text(lines)), buckling=True)


# ------------------------------------------------------------------------------ contents
def test_describe_says_what_a_file_holds(tmp_path):
    modes = readers.describe(_sio(_text([*_header(1, "1.000000E+02"), _row(1, "G", *G6)])))
    assert modes.kind == "modes" and modes.format == "f06" and len(modes.sets) == 1
    table = _text([*_eigtable([(1, "1.000000E+02", "1.000000E+00")]), END])
    only = readers.describe(_sio(table))
    assert only.kind == "eigenvalues" and only.sets == () and len(only.tables) == 1
    assert "can serve as the companion eigenvalue source ('eigenvalues:'" in only.note
    buck = readers.describe(REAL_NASTRAN / "models/other/sbuckl2a.f06")
    assert buck.kind == "buckling" and [s.subcase for s in buck.sets] == [2, 4]
    assert "load factors" in buck.note and len(buck.tables) == 2
    bulk = readers.describe(REAL_NASTRAN / "models/other/sbuckl2a.bdf")
    assert bulk.kind == "bulk" and bulk.format == "bdf" and bulk.geometry.point_ids.size == 34
    deck = tmp_path / "deck.nas.txt"
    deck.write_text("BEGIN BULK\nGRID,1,,0.,0.,0.\nGRID,2,,1.,0.,0.\nENDDATA\n")
    assert readers.describe(deck).kind == "bulk"
    csv = readers.describe(Path(__file__).parents[1] / "sample_fems" / "t000.csv")
    assert csv.kind == "modes" and csv.format == "csv" and csv.tables == ()
    with pytest.raises(ReadError, match="unrecognised format"):
        readers.describe(_sio("nothing to see here\n"))


def test_inspect_shows_eigenvalue_tables_and_bulk_data():
    path = (
        REAL_NASTRAN
        / "vtpasquale+NASTRAN_CoFE/CoFE_examples/a6_joinedwing/NASTRAN_comparisons/modes.f06"
    )
    r = CliRunner().invoke(main, ["inspect", str(path)])
    assert r.exit_code == 0, r.output
    assert "eigenvalue tables only (1 table(s), 10 row(s)), no vectors" in r.output
    assert "eigenvalue table 1 (line 1631, subcase none): 10 rows" in r.output
    bdf = REAL_NASTRAN / "models/other/sbuckl2a.bdf"
    r = CliRunner().invoke(main, ["inspect", str(bdf), "--json"])
    assert r.exit_code == 0, r.output
    doc = json.loads(r.stdout)
    assert doc["kind"] == "bulk" and doc["geometry"] == {"grids": 34, "frames": 2}
    assert doc["subcases"] == [] and doc["eigenvalue_tables"] == []
    r = CliRunner().invoke(main, ["inspect", str(REAL_NASTRAN / "models/other/sbuckl2a.f06")])
    assert r.exit_code == 0 and "load factor" in r.output and "freq [Hz]" not in r.output


def test_convert_writes_buckling_vectors_with_a_warning():
    r = CliRunner().invoke(
        main,
        ["convert", str(REAL_NASTRAN / "models/other/sbuckl2a.f06"), "-o", "-", "--subcase", "4"],
    )
    assert r.exit_code == 0
    assert "warning" in r.stderr and "load factors in the eigenvalue column" in r.stderr
    assert "0.8669733" in r.stdout


def test_reading_an_f06_imports_neither_scipy_nor_h5py_nor_yaml():
    code = (
        "import sys; from lsqi_prep.readers import read_all; "
        f"read_all({str(REAL_NASTRAN / 'models/beam_modes/beam_modes.f06')!r}); "
        "print(sorted(m for m in ('scipy', 'h5py', 'yaml', 'click') if m in sys.modules))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


def test_a_file_that_cannot_be_mapped_is_a_read_error(tmp_path, monkeypatch):
    import mmap

    from lsqi_prep.readers import _input

    p = tmp_path / "x.f06"
    p.write_text(_text([*_header(1, "1.000000E+02"), _row(1, "G", *G6)]))

    def refuse(*args, **kwargs):
        raise OSError(19, "No such device")

    monkeypatch.setattr(_input.mmap, "mmap", refuse)
    with pytest.raises(
        ReadError, match=r"x.f06: cannot read the file: \[Errno 19\] No such device"
    ):
        f06.read(p)
    monkeypatch.setattr(_input.mmap, "mmap", mmap.mmap)
    with pytest.raises(ReadError, match="expected a file, found a directory"):
        f06.read(tmp_path)
