"""The f06 reader refuses files that contradict themselves, naming the line: never a quiet
success with fewer modes, points or masses than the file was written with."""

from __future__ import annotations

import io
import random

import numpy as np
import pytest

from lsqi_prep.errors import LsqiError, ReadError, SelectionError
from lsqi_prep.readers import f06
from tests.test_f06 import COLS, END, G6, PAGE, _eigtable, _header, _row, _sio


def _text(lines) -> str:
    return "\n".join(lines) + "\n"


def _three_modes(end=True, table=True, label=None) -> list[str]:
    """Three modes over grids 1-3, each vector on two pages, with their table."""
    rows = [(m, f"{m}.000000E+02", "1.000000E+00") for m in (1, 2, 3)]
    lines = _eigtable(rows, subcase=label) if table else []
    page = 2
    for m in (1, 2, 3):
        vals = [f"{m}.{k}00000E+00" for k in range(1, 7)]
        lines += [*_header(m, f"{m}.000000E+02", label, page), _row(1, "G", *vals)]
        lines += [*_header(m, f"{m}.000000E+02", label, page + 1)]
        lines += [_row(2, "G", *vals), _row(3, "G", *vals)]
        page += 2
    return [*lines, END] if end else lines


def _at(lines, pattern: str, nth: int = 0) -> int:
    return [i for i, t in enumerate(lines) if pattern in t][nth]


def test_the_snippet_reads():
    (ms,) = f06.read(_sio(_text(_three_modes())))
    assert ms.mode_ids.tolist() == [1, 2, 3] and ms.point_ids.tolist() == [1, 2, 3]
    np.testing.assert_array_equal(ms.generalized_mass, [1.0, 1.0, 1.0])


def test_a_deleted_header_line_is_an_error():
    lines = _three_modes()
    i = _at(lines, "E I G E N V E C T O R", 2)  # mode 2, first page
    del lines[i]
    with pytest.raises(ReadError, match=rf"line {i + 3}: point lines under no table title"):
        f06.read(_sio(_text(lines)))


@pytest.mark.parametrize("at", [46, 60, 75, 90])
def test_a_damaged_header_line_is_an_error(at):
    lines = _three_modes()
    i = _at(lines, "E I G E N V E C T O R", 3)  # mode 2, second page
    lines[i] = lines[i][:at] + "$" + lines[i][at:]
    with pytest.raises(
        ReadError, match=rf"line {i + 4}: point lines under a damaged eigenvector header"
    ):
        f06.read(_sio(_text(lines)))


def test_text_between_a_header_and_its_points_is_an_error():
    lines = _three_modes()
    i = _at(lines, "POINT ID.", 4)
    lines[i] = lines[i].replace("POINT ID.", "POINT IDX")
    with pytest.raises(
        ReadError,
        match=rf"line {i - 1}: eigenvector 3: expected point lines after the header, found "
        "'POINT IDX",
    ):
        f06.read(_sio(_text(lines)))


def test_point_lines_under_another_title_are_not_vectors():
    spc = [
        PAGE.format(n=20),
        "0",
        "      EIGENVALUE =  1.000000E+02",
        "                               F O R C E S   O F   S I N G L E - P O I N T   C O N S T R A I N T",
        " ",
        COLS,
        _row(1, "G", *G6),
    ]
    (ms,) = f06.read(_sio(_text(_three_modes()[:-1] + spc + [END])))
    assert ms.n_modes == 3 and ms.point_ids.tolist() == [1, 2, 3]


def test_a_file_cut_between_vectors_is_an_error():
    lines = _three_modes(end=False)
    cut = _at(lines, "E I G E N V E C T O R", 4) - 4  # before mode 3's page top
    with pytest.raises(
        ReadError,
        match=rf"line {cut}: the file ends at line {cut} with no END OF JOB, without the vectors "
        r"of 1 mode\(s\) that the eigenvalue table of line 5 lists with generalized masses \(3\)",
    ):
        f06.read(_sio(_text(lines[:cut])))


def test_a_complete_file_may_print_some_modes_only():
    """An output request for some modes only (OMODES): the run ends normally, and the
    vectors it printed read; the table still lists every root."""
    lines = _three_modes()
    i = _at(lines, "E I G E N V E C T O R", 4) - 4
    del lines[i : i + 17]  # mode 3's two pages
    (ms,) = f06.read(_sio(_text(lines)))
    assert ms.mode_ids.tolist() == [1, 2]
    (t,) = f06.read_eigenvalues(_sio(_text(lines)))
    assert t.mode_ids.tolist() == [1, 2, 3]


def test_a_file_cut_after_a_later_table_is_an_error():
    lines = _three_modes(end=False) + _eigtable([(1, "7.000000E+02", "1.000000E+00")], subcase=2)
    lines.append(PAGE.format(n=99))
    with pytest.raises(
        ReadError,
        match=rf"line {len(lines)}: the file ends at line {len(lines)} with no END OF "
        rf"JOB, after the eigenvalue table of line {len(lines) - 4}",
    ):
        f06.read(_sio(_text(lines)))


def test_vectors_labelled_and_not_in_one_file_are_an_error():
    lines = _three_modes(label=1)
    i = _at(lines, "SUBCASE 1", 5)  # the label of mode 3's first page
    lines[i] = "0"
    with pytest.raises(
        ReadError,
        match=r"eigenvector 3 has no SUBCASE label on its page, where subcase 1, eigenvector 1",
    ):
        f06.read(_sio(_text(lines)))


def test_a_vector_that_disagrees_with_its_table_is_an_error():
    lines = [t.replace("N O .          3", "N O .          7") for t in _three_modes()]
    with pytest.raises(
        ReadError,
        match=r"eigenvector 7: EIGENVALUE = 3.000000E\+02 on its page, but the eigenvalue table "
        r"of line 5 \(which agrees with the other vectors\) lists no mode 7",
    ):
        f06.read(_sio(_text(lines)))


def test_pages_of_one_mode_over_a_point_twice_must_agree():
    lines = _three_modes()
    i = _at(lines, "E I G E N V E C T O R", 1)  # mode 1, second page: grids 2, 3
    lines.insert(i + 3, _row(1, "G", *["1.100000E+00"] * 6))
    with pytest.raises(
        ReadError,
        match=rf"line {i + 4}: eigenvector 1: point 1 printed twice with different values \(1.2 "
        rf"on line {i - 4}, 1.1 here, component T2\)",
    ):
        f06.read(_sio(_text(lines)))
    lines[i + 3] = _row(1, "G", *[f"1.{k}00000E+00" for k in range(1, 7)])  # as printed before
    (ms,) = f06.read(_sio(_text(lines)))
    assert ms.point_ids.tolist() == [1, 2, 3]


@pytest.mark.parametrize(("column", "field"), [(2, "eigenvalue"), (5, "generalized mass")])
def test_an_eigenvalue_table_value_that_is_not_finite_names_its_line(column, field):
    lines = _three_modes()
    i = [k for k, t in enumerate(lines) if t.split()[:2] == ["2", "2"]][0]  # mode 2's row
    words = lines[i].split()
    lines[i] = lines[i].replace(words[column], "NaN".rjust(len(words[column])), 1)
    with pytest.raises(
        ReadError,
        match=rf"line {i + 1}: eigenvalue table, mode 2, {field}: expected a finite number, "
        "found 'NaN'",
    ):
        f06.read(_sio(_text(lines)))


def test_eigenvalue_table_rows_must_follow_each_other():
    rows = [(m, f"{m}.000000E+02", "1.000000E+00") for m in (1, 2, 3, 4)]
    table = _eigtable(rows)
    for damage, match in (
        (
            lambda t: t.pop(9),
            r"line 10: eigenvalue table of line 5: expected mode 3 after mode 2, found mode 4",
        ),
        (
            lambda t: t.insert(9, t[8]),
            r"line 10: eigenvalue table of line 5: expected mode 3 after mode 2, found mode 2",
        ),
        (
            lambda t: t.__setitem__(9, t[9][:8] + "$" + t[9][8:]),
            r"line 10: eigenvalue table of line 5: expected a row \(mode 3\) or the table's end",
        ),
        (
            lambda t: t.pop(7),
            r"line 8: eigenvalue table: expected its first row to be mode 1, found mode 2",
        ),
        (lambda t: t.pop(4), r"line 7: eigenvalue-table rows under no table title"),
    ):
        lines = list(table)
        damage(lines)
        with pytest.raises(ReadError, match=match):
            f06.read_eigenvalues(_sio(_text([*lines, END])))


def test_eigenvalue_table_rows_fewer_than_the_roots_found_are_an_error():
    summary = ["                                     NUMBER OF ROOTS FOUND ................     4"]
    rows = [(m, f"{m}.000000E+02", "1.000000E+00") for m in (1, 2, 3)]
    text = _text([*summary, *_eigtable(rows), END])
    with pytest.raises(
        ReadError, match=r"lists 3 mode\(s\) where the summary above it reports 4 roots found"
    ):
        f06.read_eigenvalues(_sio(text))


def test_points_filter_of_non_integers_is_a_selection_error():
    with pytest.raises(SelectionError, match="points: expected integer point ids, found dtype"):
        f06.read(_sio(_text(_three_modes())), points=[1.5, 2.0])


def _signature(text):
    sets = f06.read(io.StringIO(text, newline=""), buckling=True)
    tables = f06.read_eigenvalues(io.StringIO(text, newline=""))
    return (
        [(s.subcase, s.mode_ids.tolist(), s.point_ids.tolist(), s.shapes.shape) for s in sets],
        [t.mode_ids.tolist() for t in tables],
    )


def test_no_line_damage_is_a_quiet_loss():
    """Every line of a small listing deleted, repeated, or with a '$' put in it: the reader
    either refuses the file with one of the project's errors or reads the same modes, points
    and table rows as from the intact file."""
    lines = _three_modes()
    base = _signature(_text(lines))
    rng = random.Random(20121213)
    for i in range(len(lines)):
        variants = [lines[:i] + lines[i + 1 :], lines[: i + 1] + lines[i:]]
        for _ in range(2):
            j = rng.randrange(len(lines[i]) + 1)
            variants.append([*lines[:i], lines[i][:j] + "$" + lines[i][j:], *lines[i + 1 :]])
        for v in variants:
            try:
                got = _signature(_text(v))
            except LsqiError:
                continue
            assert got == base, (i, lines[i])


def test_a_file_cut_before_later_subcases_of_its_case_control_is_an_error():
    echo = [
        "0                                        C A S E    C O N T R O L    E C H O",
        "                 COMMAND",
        "                 COUNT",
        "                  1      SUBCASE 1",
        "                  2      SUBCASE 2",
        "0                                        I N P U T   B U L K   D A T A   D E C K   E C H O",
    ]
    lines = [*echo, *_three_modes(end=False, label=1)]
    with pytest.raises(
        ReadError,
        match=rf"line {len(lines)}: the file ends at line {len(lines)} with no END OF JOB, without "
        r"the vectors of subcase\(s\) 2 of its case control",
    ):
        f06.read(_sio(_text(lines)))
    (ms,) = f06.read(_sio(_text([*lines, END])))  # the run ended: subcase 2 was statics
    assert ms.subcase == 1


def test_numbers_too_long_for_an_integer_are_refused_not_a_crash():
    lines = _three_modes()
    i = _at(lines, "E I G E N V E C T O R", 2)
    lines[i] = lines[i] + "9" * 5000  # the mode number runs on
    with pytest.raises(ReadError, match="damaged eigenvector header"):
        f06.read(_sio(_text(lines)))
    lines = _three_modes()
    lines[8] = "9" * 5000 + lines[8]  # a table row's mode number
    with pytest.raises(ReadError, match="eigenvalue table"):
        f06.read(_sio(_text(lines)))
