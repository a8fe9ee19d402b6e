"""Point-id sets: one rule for ids, ranges and id files everywhere."""

from __future__ import annotations

import numpy as np
import pytest

from lsqi_prep.errors import ReadError, SelectionError
from lsqi_prep.ids import IdSet, parse_id_list, read_id_file, write_id_file


def test_ranges_are_intersected_never_expanded():
    s = IdSet((9, 3), ((1, 100_000_000), (50, 60)))
    have = np.array([7, 3, 200_000_000, 9, 55, 100_000_000])
    assert s.select(have).tolist() == [3, 7, 9, 55, 100_000_000]
    assert s.mask(have).tolist() == [True, True, False, True, True, True]
    assert s.size == 2 + 100_000_000 + 11
    assert s.reader_filter() is None  # too many to hand a reader: read all and intersect
    assert IdSet((5,), ((1, 3),)).reader_filter() == [5, 1, 2, 3]


def test_in_order_keeps_listed_ids_first():
    s = IdSet((9, 1), ((2, 4),))
    assert s.in_order([1, 2, 3, 4, 9, 10]) == [9, 1, 2, 3, 4]
    assert s.in_order([3, 9]) == [9, 3]


def test_command_line_lists():
    s = parse_id_list("101,105, 110-112")
    assert s.ids == (101, 105) and s.ranges == ((110, 112),)
    assert s.listed() == [101, 105, 110, 111, 112]
    for bad in ("0", "5-3", "x", "1-", "-2", "1.5"):
        with pytest.raises(SelectionError, match="expected"):
            parse_id_list(bad)


def test_id_file_formats_and_round_trip(tmp_path):
    f = tmp_path / "ids.txt"
    f.write_text("# load path grids\n101\n102, 103  104\n\n105,106 # comment 999\n101\n")
    assert read_id_file(f) == (101, 102, 103, 104, 105, 106)
    out = tmp_path / "out.ids"
    write_id_file(out, [7, 3, 5], ["chosen by a test"])
    assert out.read_text().startswith("# chosen by a test\n")
    assert read_id_file(out) == (7, 3, 5)


@pytest.mark.parametrize(
    "text, line, token",
    [
        ("1\n2\nabc\n", 3, "abc"),
        ("1, 2\n# c\n3 4.5\n", 3, "4.5"),
        ("7 -3\n", 1, "-3"),
        ("0\n", 1, "0"),
    ],
)
def test_id_file_errors_name_file_and_line(tmp_path, text, line, token):
    f = tmp_path / "bad.ids"
    f.write_text(text)
    with pytest.raises(ReadError, match=rf"bad\.ids, line {line}: .*found '{token}'") as ei:
        read_id_file(f)
    assert ei.value.line == line and ei.value.path == str(f)


def test_id_file_empty_missing_and_not_text(tmp_path):
    f = tmp_path / "empty.ids"
    f.write_text("# nothing\n\n")
    with pytest.raises(ReadError, match="empty.ids: expected point ids, found none"):
        read_id_file(f)
    with pytest.raises(ReadError, match="nope.ids: no such file"):
        read_id_file(tmp_path / "nope.ids")
    g = tmp_path / "latin.ids"
    g.write_bytes(b"1\n2\xe9\n")
    with pytest.raises(ReadError, match=r"latin.ids: expected UTF-8 text, found byte 0xe9"):
        read_id_file(g)
