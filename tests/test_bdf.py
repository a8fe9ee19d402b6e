"""Bulk-data geometry reader: every card form on inline snippets, and the real decks."""

from __future__ import annotations

import hashlib
import io
import math
import re
from pathlib import Path

import numpy as np
import pytest

from lsqi_prep.errors import ReadError
from lsqi_prep.readers._fortran import parse_float
from lsqi_prep.readers.bdf import read_geometry
from tests.conftest import REAL_NASTRAN

REAL = REAL_NASTRAN
MODELS = REAL / "models"
CYLINDER = REAL / "snl-dakota+dakota/examples/script_interfaces/Nastran/cylinder/modal.bdf"


def geo(text: str):
    return read_geometry(io.StringIO(text))


def pos(g, gid):
    return g.xyz[g.index([gid])[0]]


def small(*fields) -> str:
    """A small-field line from its 10 fields (name first), each padded to 8 columns."""
    return "".join(f"{f:<8}"[:8] if i == 0 else f"{f:>8}"[:8] for i, f in enumerate(fields))


def grep_grids(*paths: Path) -> list[str]:
    """GRID lines of the files, comments and continuation ignored (GRID fits on one line)."""
    return [
        ln
        for p in paths
        for ln in p.read_text().splitlines()
        if re.match(r"GRID[ *,\t]", ln, re.IGNORECASE)
    ]


def fixed_fields(line: str) -> list[str]:
    return [line[k : k + 8].strip() for k in range(0, 72, 8)]


def sph(r, th, ph):
    t, p = math.radians(th), math.radians(ph)
    return np.array([r * math.sin(t) * math.cos(p), r * math.sin(t) * math.sin(p), r * math.cos(t)])


# ----------------------------------------------------------------------------- numbers
@pytest.mark.parametrize(
    "text,value",
    [
        ("1.", 1.0),
        (".5", 0.5),
        ("-.5", -0.5),
        ("2.9+7", 2.9e7),
        ("-3.6-05", -3.6e-5),
        ("1.-3", 1e-3),
        ("7.4851-4", 7.4851e-4),
        ("1.5E+3", 1500.0),
        ("1.5e3", 1500.0),
        ("1.5D-2", 0.015),
        ("+4.", 4.0),
        ("12", 12.0),
        (" 1.1506 ", 1.1506),
    ],
)
def test_real_field_forms(text, value):
    """Every Nastran real form, read by the one Fortran-real parser the f06 reader uses."""
    g = geo(small("GRID", "1", "", text[:8], "0.", "0."))
    assert g.xyz[0, 0] == pytest.approx(value, rel=1e-15)
    assert parse_float(text) == g.xyz[0, 0]


@pytest.mark.parametrize(
    "text", ["1.2.3", "abc", "1.E", "--1.", "1.0+", "nan", "inf", "-Infinity", "1 .0", "1.\xe9"]
)
def test_real_field_refuses(text):
    with pytest.raises(ReadError, match=r"line 1: GRID: field 4 \(X1\): expected a real number"):
        geo(small("GRID", "1", "", text, "0.", "0."))


# ----------------------------------------------------------------------------- card forms
def test_small_large_free_field_give_the_same_grid():
    want = np.array([1.25, -3.5e-3, 2.9e7])
    decks = {
        "small": small("GRID", "7", "", "1.25", "-3.5-3", "2.9+7"),
        "large": "GRID*   "
        + f"{'7':>16}{'':>16}{'1.25':>16}{'-3.5-3':>16}"
        + "*G7\n"
        + "*G7     "
        + f"{'2.9+7':>16}",
        "large implicit": "GRID*   "
        + f"{'7':>16}{'':>16}{'1.25':>16}{'-3.5-3':>16}\n"
        + "*       "
        + f"{'2.9+7':>16}",
        "free": "GRID,7,,1.25,-3.5-3,2.9+7",
        "free lower case, spaces": "grid, 7 , , 1.25, -3.5-3 ,2.9+7",
        "free large": "GRID*,7,,1.25,-3.5-3\n*,2.9+7",
        "tabs": "GRID\t7\t\t1.25\t-3.5-3\t2.9+7",
    }
    for label, text in decks.items():
        g = geo(text)
        assert g.point_ids.tolist() == [7], label
        np.testing.assert_array_equal(g.xyz[0], want, err_msg=label)
        assert g.cp[0] == 0 and g.cd[0] == 0, label


def test_large_field_second_line_holds_cd_ps_seid():
    g = geo(
        "GRID*   "
        + f"{'3':>16}{'0':>16}{'1.':>16}{'2.':>16}"
        + "\n"
        + "*       "
        + f"{'3.':>16}{'0':>16}{'123':>16}{'5':>16}"
    )
    assert g.ps.tolist() == ["123"] and g.seid.tolist() == [5]
    np.testing.assert_array_equal(g.xyz[0], [1.0, 2.0, 3.0])


def test_tab_rules():
    # A tab moves to the next multiple of 8 columns; spaces and tabs may be mixed
    # (as in sbuckl2a.bdf), and a tab after a short field ends that field.
    g = geo(
        "GRID\t6\t\t1.\t2.\t3.\n"
        "GRID\t   102\t        1.1506  0.715   5.\n"
        "GRID\t 7\t\t1.\t2.\t3.\t\t123\n"
    )
    assert g.point_ids.tolist() == [6, 7, 102]
    np.testing.assert_array_equal(pos(g, 6), [1.0, 2.0, 3.0])
    np.testing.assert_array_equal(pos(g, 102), [1.1506, 0.715, 5.0])
    assert g.ps[g.index([7])[0]] == "123"


def test_continuations_explicit_implicit_and_mixed():
    a, b, c = (1.0, 2.0, 3.0), (1.0, 2.0, 4.0), (2.0, 2.0, 3.0)  # frame translated to (1,2,3)
    head = small("CORD2R", "1", "", *map(str, a + b))
    decks = [
        head + "+C1\n" + small("+C1", *map(str, c)),  # explicit markers
        head + "\n" + small("", *map(str, c)),  # blank first field
        head + "\n" + "+" + small("", *map(str, c))[1:],  # bare '+'
        f"CORD2R,1,,{','.join(map(str, a + b))},+C\n+C,{','.join(map(str, c))}",  # free field
        f"CORD2R,1,,{','.join(map(str, a + b))}\n,{','.join(map(str, c))}",
        # large field, continued in small field, with a comment line in between
        "CORD2R* "
        + f"{'1':>16}{'':>16}{'1.':>16}{'2.':>16}"
        + "\n"
        + "*       "
        + f"{'3.':>16}{'1.':>16}{'2.':>16}{'4.':>16}"
        + "\n$ comment\n"
        + small("+", *map(str, c)),
    ]
    for k, text in enumerate(decks):
        g = geo(text + "\nGRID    9       1       1.      0.      0.\n")
        np.testing.assert_allclose(pos(g, 9), [2.0, 2.0, 3.0], atol=1e-15, err_msg=str(k))
        np.testing.assert_allclose(g.frames[1].origin, a, err_msg=str(k))


def test_comments_and_blank_lines():
    g = geo(
        "$ a comment GRID 1\nGRID    1               1.      2.      3.$ trailing\n"
        "\n$GRID    2               9.      9.      9.\n   \n"
        "GRID    2               4.      5.      6.      $ CD blank\n"
    )
    assert g.point_ids.tolist() == [1, 2]
    np.testing.assert_array_equal(g.xyz, [[1, 2, 3], [4, 5, 6]])


def test_other_cards_and_their_continuations_are_skipped():
    g = geo(
        "CQUAD4  1       1       1       2       3       4\n"
        "        GRID    bad     card\n"  # a continuation of CQUAD4, not a GRID
        "PCOMP,6,,,,,,,\n,1,0.1\n"
        "GRID    1               1.      2.      3.\n"
    )
    assert g.point_ids.tolist() == [1]


def test_grdset_fills_blank_fields_wherever_it_appears():
    g = geo(
        "GRID    1               1.      0.      0.\n"
        "GRID    2       0       1.      0.      0.      0       6       3\n"
        "GRDSET          5                               5       345     2\n"
        "CORD2R  5               0.      0.      0.      0.      0.      1.\n"
        "        1.      0.      0.\n"
    )
    i1, i2 = g.index([1, 2])
    assert (g.cp[i1], g.cd[i1], g.ps[i1], g.seid[i1]) == (5, 5, "345", 2)
    assert (g.cp[i2], g.cd[i2], g.ps[i2], g.seid[i2]) == (0, 0, "6", 3)


# ----------------------------------------------------------------------------- frames
CHAIN = """\
$ frames listed before the frames they rest on: resolution must follow dependencies
CORD2S  3       2       0.      0.      0.      1.      0.      0.
        1.      90.     0.
CORD2C  2       1       0.      0.      0.      1.      0.      0.
        0.      0.      1.
CORD2R  1               1.      2.      3.      1.      2.      4.
        1.      3.      3.
GRID    10      2       2.      90.     3.      2
GRID    11      3       2.      90.     90.     3
GRID    12      1       1.      2.      3.      1
"""


def test_chained_cord2_frames():
    # Frame 1 (rectangular, basic ref): origin (1,2,3), x = (0,1,0), y = (-1,0,0), z = (0,0,1).
    # Frame 2 (cylindrical, ref 1): A, B, C in frame 1 -> basic (1,2,3), (1,3,3), (1,2,4):
    #   z = (0,1,0), x = (0,0,1), y = z x x = (1,0,0).
    # Frame 3 (spherical, ref 2 which is cylindrical): A=(r0,th0,z0) -> (1,2,3);
    #   B=(r1,th0,z0) -> (1,2,3)+x2 = (1,2,4); C=(r1,th90,z0) -> (1,2,3)+y2 = (2,2,3):
    #   z = (0,0,1), x = (1,0,0), y = (0,1,0).
    g = geo(CHAIN)
    np.testing.assert_allclose(g.frames[1].rotation, [[0, -1, 0], [1, 0, 0], [0, 0, 1]], atol=1e-15)
    np.testing.assert_allclose(g.frames[2].rotation, [[0, 1, 0], [0, 0, 1], [1, 0, 0]], atol=1e-15)
    np.testing.assert_allclose(g.frames[3].origin, [1, 2, 3], atol=1e-15)
    np.testing.assert_allclose(g.frames[3].rotation, np.eye(3), atol=1e-15)
    assert [g.frames[k].kind for k in (1, 2, 3)] == ["R", "C", "S"]
    # GRID 10: (r=2, th=90, z=3) in frame 2 -> local rect (0,2,3) -> (1,2,3)+2*y2+3*z2.
    np.testing.assert_allclose(pos(g, 10), [3, 5, 3], atol=1e-14)
    # GRID 11: (r=2, th=90, ph=90) in frame 3 -> local rect (0,2,0) -> (1,4,3).
    np.testing.assert_allclose(pos(g, 11), [1, 4, 3], atol=1e-14)
    # GRID 12: (1,2,3) in frame 1 -> (1-2, 2+1, 3+3).
    np.testing.assert_allclose(pos(g, 12), [-1, 3, 6], atol=1e-14)
    assert g.cd.tolist() == [2, 3, 1]


def test_cord1_frames_by_grids_including_a_chain_and_two_per_card():
    text = """\
GRID    21              1.      1.      1.
GRID    22              1.      1.      2.
GRID    23              1.      2.      1.
CORD1R  4       21      22      23      6       31      32      33
GRID    31      4       0.      0.      0.
GRID    32      4       0.      0.      1.
GRID    33      4       1.      0.      0.
CORD1C  5       21      23      22
GRID    24      4       1.      0.      0.
GRID    25      6       2.      0.      0.
GRID    26      5       1.      90.     0.
"""
    # Frame 4: origin (1,1,1), z = (0,0,1), x = (0,1,0), y = (-1,0,0).
    # Frame 6 rests on grids given in frame 4: same origin and axes as frame 4.
    # Frame 5 (cyl): origin (1,1,1), z toward grid 23 = (0,1,0), x toward 22 = (0,0,1),
    #   y = z x x = (1,0,0); GRID 26 (r=1, th=90) -> origin + y = (2,1,1).
    g = geo(text)
    np.testing.assert_allclose(pos(g, 24), [1, 2, 1], atol=1e-15)
    np.testing.assert_allclose(pos(g, 32), [1, 1, 2], atol=1e-15)
    np.testing.assert_allclose(pos(g, 25), [1, 3, 1], atol=1e-15)
    np.testing.assert_allclose(pos(g, 26), [2, 1, 1], atol=1e-15)
    assert g.frames[5].kind == "C" and g.frames[6].kind == "R"


def test_cord1_with_absent_grids_is_an_error_only_when_needed():
    text = "CORD1S  7       1       2       3\nGRID    1               0.      0.      0.\n"
    g = geo(text)
    assert 7 not in g.frames and 7 in g.unresolved_frames
    assert "absent" in g.unresolved_frames[7]
    with pytest.raises(
        ReadError,
        match=r"GRID 5: field 7 \(CD\): frame 7 is needed but it "
        r"cannot be resolved.*CORD1S 7.*grid\(s\) \[2, 3\]",
    ):
        geo(text + "GRID    5               1.      0.      0.      7\n")


def test_frame_cycle_is_named():
    text = (
        "CORD2R  1       2       0.      0.      0.      0.      0.      1.\n"
        "        1.      0.      0.\n"
        "CORD2C  2       1       0.      0.      0.      0.      0.      1.\n"
        "        1.      0.      0.\n"
    )
    with pytest.raises(
        ReadError,
        match=r"cycle: CORD2\w \d \(<stream>, line \d\) -> "
        r"CORD2\w \d \(<stream>, line \d\) -> CORD2\w \d",
    ):
        geo(text)


def test_cord1_through_its_own_frame_is_a_cycle():
    text = (
        "CORD1R  4       1       2       3\n"
        "GRID    1       4       0.      0.      0.\n"
        "GRID    2               0.      0.      1.\n"
        "GRID    3               1.      0.      0.\n"
    )
    with pytest.raises(ReadError, match=r"cycle: CORD1R 4 .* -> CORD1R 4"):
        geo(text)


def test_missing_reference_frame_and_degenerate_points():
    with pytest.raises(
        ReadError,
        match=r"line 1: CORD2C: frame 3: field 3 \(RID\): "
        r"reference frame 9 is needed",
    ):
        geo(
            "CORD2C  3       9       0.      0.      0.      0.      0.      1.\n"
            "        1.      0.      0.\n"
        )
    with pytest.raises(ReadError, match=r"CORD2R: frame 3: point C .* lies on the z axis"):
        geo(
            "CORD2R  3               0.      0.      0.      0.      0.      1.\n"
            "        0.      0.      5.\n"
        )
    with pytest.raises(ReadError, match=r"CORD2R: frame 3: points A .* and B .* coincide"):
        geo(
            "CORD2R  3               1.      1.      1.      1.      1.      1.\n"
            "        0.      0.      5.\n"
        )


def test_undefined_cp_cd_frames():
    with pytest.raises(
        ReadError,
        match=r"<stream>, line 2: GRID 1: field 3 \(CP\): frame 8 "
        r"is needed but no CORD",
    ):
        geo("$\nGRID    1       8       0.      0.      0.\n")
    with pytest.raises(ReadError, match=r"GRID 1: field 7 \(CD, from GRDSET\): frame 8"):
        geo(
            "GRDSET                                          8\n"
            "GRID    1               0.      0.      0.\n"
        )
    with pytest.raises(
        ReadError,
        match=r"frame 8 .*defined by CORD3G, which this reader "
        "does not support",
    ):
        geo("CORD3G  8       EULER   313     GRID\nGRID    1       8       0.      0.      0.\n")


def test_duplicate_definitions():
    line = "GRID    1               0.      0.      0.\n"
    assert geo(line + line).n_points == 1  # identical repeats are harmless
    with pytest.raises(
        ReadError,
        match=r"line 2: GRID: grid 1 is defined twice with "
        r"different data \(first at <stream>, line 1\)",
    ):
        geo(line + "GRID    1               0.      0.      1.\n")
    cord = "CORD2R  3               0.      0.      0.      0.      0.      1.\n        {}\n"
    assert sorted(geo(cord.format("1.") + cord.format("1.")).frames) == [0, 3]
    with pytest.raises(
        ReadError,
        match=r"line 3: CORD2R: frame 3 is defined twice with "
        r"different data \(first by CORD2R 3 \(<stream>, "
        r"line 1\)\)",
    ):
        geo(cord.format("1.") + cord.format("2."))
    with pytest.raises(ReadError, match="a second GRDSET"):
        geo(
            "GRDSET          1\nGRDSET          2\nCORD2R  1               0.      0.      0.  "
            "    0.      0.      1.\n        1.\nCORD2R  2               0.      0.      0."
            "      0.      0.      1.\n        1.\n"
        )


@pytest.mark.parametrize(
    "card,match",
    [
        (
            "GRID    1               0.      1.2.3   0.",
            r"line 1: GRID: field 5 \(X2\): expected a "
            r"real number, found '1\.2\.3'",
        ),
        (
            "GRID    x               0.      0.      0.",
            r"field 2 \(ID\): expected an integer, "
            "found 'x'",
        ),
        ("GRID    1       1.5     0.      0.      0.", r"field 3 \(CP\): expected an integer"),
        (
            "GRID    1               0.      0.      0.      -2",
            r"field 7 \(CD\): expected an "
            "integer >= -1, found -2",
        ),
        ("GRID    1               0.      0.      0.              12a", r"field 8 \(PS\)"),
        ("GRID,1,,0.,0.,0.,,,,,9,9", "more fields than a line can"),
        (
            "GRID    1               0.      0.      0.\n+       5",
            r"line 2: GRID: field 10: "
            "expected at most 8",
        ),
        (
            "CORD2R  1               0.      0.      0.      0.      0.      1.\n        1.e     0.",
            r"line 2: CORD2R: field 10 \(C1\): expected a real number, found '1\.e'",
        ),
    ],
)
def test_field_errors_name_line_field_and_text(card, match):
    with pytest.raises(ReadError, match=match):
        geo(card + "\n")


# ----------------------------------------------------------------------------- deck structure
def test_begin_bulk_skips_executive_and_case_control(tmp_path):
    deck = (
        "SOL 103\nINCLUDE 'not_there.dat'\nCEND\nTITLE = test\n"
        "GRID    99              0.      0.      0.\n"  # before BEGIN BULK: not bulk data
        "BEGIN BULK\nGRID    1               0.      0.      0.\nENDDATA\n"
        "GRID    98              0.      0.      0.\n"
    )
    p = tmp_path / "deck.bdf"
    p.write_text(deck)
    assert read_geometry(p).point_ids.tolist() == [1]
    with pytest.raises(ReadError, match=r"line 3: found CEND .* but no BEGIN BULK"):
        geo(deck.replace("BEGIN BULK", "$"))


def test_begin_sections_other_than_bulk_are_skipped():
    g = geo(
        "BEGIN BULK\nGRID    1               0.      0.      0.\n"
        "BEGIN AUXMODEL=1\nGRID    2               0.      0.      0.\n"
        "BEGIN SUPER=3\nGRID    3               0.      0.      0.\nENDDATA\n"
    )
    assert g.point_ids.tolist() == [1, 3]


def test_includes_relative_nested_and_split_names(tmp_path, monkeypatch):
    sub = tmp_path / "sub"
    sub.mkdir()
    (sub / "grids.inc").write_text(
        "GRID    2               2.      0.      0.\nINCLUDE 'more grids.blk' $ relative to sub/\n"
    )
    (sub / "more grids.blk").write_text(
        "GRID    3               3.      0.      0.\n"
        "ENDDATA\nGRID    4               4.      0.      0.\n"
    )
    top = tmp_path / "top.dat"
    top.write_text(
        "SOL 103\nCEND\nBEGIN BULK\nGRID    1               1.      0.      0.\n"
        "INCLUDE 'sub/\n   grids.inc'\nGRID    5               5.      0.      0.\n"
    )
    g = read_geometry(top)
    # ENDDATA in the nested include ends the bulk data: grids 4 and 5 are after it.
    assert g.point_ids.tolist() == [1, 2, 3]
    assert [Path(f).name for f in g.files] == ["top.dat", "grids.inc", "more grids.blk"]
    # The digest of each file's bytes, as read.
    assert g.sha256 == tuple(hashlib.sha256(Path(f).read_bytes()).hexdigest() for f in g.files)
    # A buffer resolves relative to the working directory.
    monkeypatch.chdir(tmp_path)
    g = geo("INCLUDE 'sub/grids.inc'\n")
    assert g.point_ids.tolist() == [2, 3]
    assert g.sha256[0] == ""
    assert g.sha256[1] == hashlib.sha256((sub / "grids.inc").read_bytes()).hexdigest()


def test_include_errors(tmp_path):
    top = tmp_path / "top.bdf"
    top.write_text("GRID    1               1.      0.      0.\nINCLUDE 'gone.bdf'\n")
    with pytest.raises(
        ReadError,
        match=r"top\.bdf, line 2: INCLUDE 'gone\.bdf': cannot read "
        r".*gone\.bdf",
    ):
        read_geometry(top)
    (tmp_path / "a.bdf").write_text("INCLUDE 'b.bdf'\n")
    (tmp_path / "b.bdf").write_text("$\nINCLUDE 'a.bdf'\n")
    with pytest.raises(ReadError, match=r"b\.bdf, line 2: INCLUDE 'a\.bdf': .* includes itself"):
        read_geometry(tmp_path / "a.bdf")
    with pytest.raises(ReadError, match="closing quote"):
        geo("INCLUDE 'never\n")
    with pytest.raises(ReadError, match="cannot read the deck"):
        read_geometry(tmp_path / "missing.bdf")


# ----------------------------------------------------------------------------- real decks
def _check_plain_small_field(g, lines):
    """All GRID lines are small-field in basic: compare with a direct column reading."""
    ids = [int(fixed_fields(ln)[1]) for ln in lines]
    assert sorted(ids) == g.point_ids.tolist()
    for ln in lines:
        f = fixed_fields(ln)
        want = [float(f[k]) if f[k] else 0.0 for k in (3, 4, 5)]
        np.testing.assert_array_equal(pos(g, int(f[1])), want)


def test_beam_modes_deck_with_include():
    deck = MODELS / "beam_modes/beam_modes.dat"
    g = read_geometry(deck)
    lines = grep_grids(deck, MODELS / "beam_modes/cbar_cbeam.blk")
    assert len(lines) == 12 == g.n_points
    _check_plain_small_field(g, lines)
    np.testing.assert_array_equal(pos(g, 12), [5.49607, 0.0, 0.0])
    assert [Path(f).name for f in g.files] == ["beam_modes.dat", "cbar_cbeam.blk"]
    assert set(g.cd.tolist()) == {0} and sorted(g.frames) == [0]


def test_mode_solid_shell_bar_deck():
    deck = MODELS / "sol_101_elements/mode_solid_shell_bar.bdf"
    g = read_geometry(deck)
    lines = grep_grids(deck, MODELS / "sol_101_elements/geom.inc")
    assert len(lines) == 25 == g.n_points
    _check_plain_small_field(g, lines)
    np.testing.assert_array_equal(pos(g, 13), [0.5, 0.5, 3.0])
    np.testing.assert_array_equal(pos(g, 25), [1.0, 0.0, -3.0])
    # The deck's implicit-exponent reals (MAT1 E and G) in the forms the parser must accept.
    mat1 = next(ln for ln in deck.read_text().splitlines() if ln.startswith("MAT1"))
    e, gmod = fixed_fields(mat1)[2:4]
    assert (e, gmod) == ("2.9+7", "1.1+7")
    assert parse_float(e) == 2.9e7 and parse_float(gmod) == 1.1e7


def test_sbuckl2a_tabs_grdset_and_spherical_frames():
    deck = MODELS / "other/sbuckl2a.bdf"
    g = read_geometry(deck)
    assert len(grep_grids(deck)) == 34 == g.n_points
    assert {c: g.frames[c].kind for c in (100, 200)} == {100: "S", 200: "S"}
    np.testing.assert_allclose(g.frames[200].origin, [0, 0, -0.32908])
    np.testing.assert_allclose(g.frames[100].rotation, np.eye(3), atol=1e-15)
    cd = dict(zip(g.point_ids.tolist(), g.cd.tolist(), strict=True))
    ps = dict(zip(g.point_ids.tolist(), g.ps.tolist(), strict=True))
    # GRDSET: CD 100 and PS 345 wherever the GRID leaves them blank.
    assert cd[100] == 0 and ps[100] == "12456"
    assert cd[1000] == 100 and ps[1000] == "123456"
    assert all(cd[k] == 100 and ps[k] == "345" for k in range(101, 133))
    # Hand-computed from the card text: GRID 100 (1.1506, 0, 0) and 102 (1.1506, .715, 5.) in
    # frame 200, GRID 119 (.8251, 10., -5.) and 132 (.8251, 18.8806, 5.) in frame 100.
    np.testing.assert_allclose(pos(g, 100), [0, 0, 1.1506 - 0.32908], atol=1e-15)
    np.testing.assert_allclose(pos(g, 102), sph(1.1506, 0.715, 5.0) + [0, 0, -0.32908], rtol=1e-14)
    np.testing.assert_allclose(pos(g, 119), sph(0.8251, 10.0, -5.0), rtol=1e-14)
    np.testing.assert_allclose(pos(g, 132), sph(0.8251, 18.8806, 5.0), rtol=1e-14)
    np.testing.assert_array_equal(pos(g, 1000), [0, 0, 0])
    # Output directions: e_r of frame 100 (origin 0) is the unit position vector.
    R = g.cd_rotations([119, 132])
    for k, gid in enumerate((119, 132)):
        p = pos(g, gid)
        np.testing.assert_allclose(R[k][:, 0], p / np.linalg.norm(p), atol=1e-15)
    assert g.on_axis([1000, 101]).tolist() == [True, False]


def test_dakota_cylinder_338_grids():
    g = read_geometry(CYLINDER)
    lines = grep_grids(CYLINDER)
    assert len(lines) == 338 == g.n_points
    _check_plain_small_field(g, lines)
    shell = g.point_ids < 500
    np.testing.assert_allclose(np.hypot(g.xyz[shell, 0], g.xyz[shell, 1]), 1.0, atol=2e-6)
    np.testing.assert_array_equal(pos(g, 502), [0.0, 0.0, 10.0])


def test_fsi_deck_fluid_grids():
    deck = MODELS / "fsi/fsi.bdf"
    g = read_geometry(deck)
    lines = grep_grids(deck)
    assert len(lines) == 36 == g.n_points
    _check_plain_small_field(g, lines)
    fluid = [int(fixed_fields(ln)[1]) for ln in lines if fixed_fields(ln)[6] == "-1"]
    assert len(fluid) == 27
    assert g.point_ids[g.cd == -1].tolist() == sorted(fluid)


# ----------------------------------------------------------------------------- the run's echo
# Nastran prints the bulk data it read, sorted, in 8-column fields ("ECHO = SORT"): for these
# decks the listing of the same run is an independent reading of every GRID.
ECHOED = {
    "nasa+NASTRAN-95/inp/t13022a.inp": "nasa+NASTRAN-95/demoout/t13022a.out",
    "nasa+NASTRAN-95/inp/t03121a.inp": "nasa+NASTRAN-95/demoout/t03121a.out",
    "nasa+NASTRAN-95/inp/d03041a.inp": "nasa+NASTRAN-95/demoout/d03041a.out",
    "nasa+NASTRAN-95/inp/d03081a.inp": "nasa+NASTRAN-95/demoout/d03081a.out",
    "models/aero/fmondsp.dat": "models/aero/fmondsp.f06",
    "models/beam_modes/beam_modes.dat": "models/beam_modes/beam_modes.f06",
}
_ECHO = re.compile(r"^\s+\d+-        (GRID .*?)\s*$")


def _echoed_grids(listing: Path) -> dict[int, tuple]:
    out = {}
    for ln in listing.read_text(encoding="latin-1").splitlines():
        m = _ECHO.match(ln)
        if m:
            f = fixed_fields(m.group(1).ljust(72))
            out[int(f[1])] = (
                int(f[2] or 0),
                tuple(parse_float(f[k]) if f[k] else 0.0 for k in (3, 4, 5)),
                int(f[6] or 0),
                f[7],
            )
    return out


@pytest.mark.parametrize("deck, listing", sorted(ECHOED.items()))
def test_grids_as_the_run_echoes_them(deck, listing):
    g = read_geometry(REAL / deck)
    echo = _echoed_grids(REAL / listing)
    assert echo and g.point_ids.tolist() == sorted(echo)
    local = np.array([echo[p][1] for p in g.point_ids.tolist()])
    assert g.cp.tolist() == [echo[p][0] for p in g.point_ids.tolist()]
    assert g.cd.tolist() == [echo[p][2] for p in g.point_ids.tolist()]
    assert g.ps.tolist() == [echo[p][3] for p in g.point_ids.tolist()]
    plain = g.cp == 0
    np.testing.assert_array_equal(g.xyz[plain], local[plain])


def test_cosmic_free_field_deck_t13022a():
    """Blank delimiters, ',,' blank fields, '==' and a ',' continuation, in a CORD2C."""
    g = read_geometry(REAL / "nasa+NASTRAN-95/inp/t13022a.inp")
    assert g.frames[1].kind == "C"
    np.testing.assert_array_equal(g.frames[1].origin, [0, 0, 0])
    np.testing.assert_allclose(g.frames[1].rotation, np.eye(3), atol=1e-15)
    echo = _echoed_grids(REAL / "nasa+NASTRAN-95/demoout/t13022a.out")
    assert set(g.ps.tolist()) == {"345"} and len(echo) == 18  # copied by '=='
    for p, (_, (r, th, z), _, _) in echo.items():
        t = math.radians(th)
        np.testing.assert_allclose(pos(g, p), [r * math.cos(t), r * math.sin(t), z], atol=1e-15)


# ----------------------------------------------------------------------------- free field
def test_free_field_blank_delimiters_and_blank_fields():
    from lsqi_prep.readers._freefield import split

    assert split("GRID,  1  1  5.0   0.0  0.5,, 345") == [
        "GRID",
        "1",
        "1",
        "5.0",
        "0.0",
        "0.5",
        "",
        "345",
    ]
    assert split(",      1. 0. 0.") == ["", "1.", "0.", "0."]
    assert split("SPC, 4, 1, 1, ,  2, 1") == ["SPC", "4", "1", "1", "", "2", "1"]
    assert split("=(11), *(1) *( 2 ),///, ==") == ["=(11)", "*(1)", "*(2)", "/", "/", "/", "=="]
    assert split("GRID,7,,1.25,-3.5-3,2.9+7") == ["GRID", "7", "", "1.25", "-3.5-3", "2.9+7"]


def _grids(text):
    g = geo(text)
    return {
        int(p): (int(cp), tuple(x), int(cd), ps)
        for p, cp, x, cd, ps in zip(g.point_ids, g.cp, g.xyz, g.cd, g.ps, strict=True)
    }


# NASTRAN-95 User's Manual 2.4.1.2.1, examples 1 to 3 and 9: what each generates.
MANUAL_EXAMPLE_1 = {p: (0, (1.0 + 0.2 * (p - 2), 2.0, 0.0), 4, "316") for p in range(2, 7)}
FRAME_4 = "CORD2R  4               0.      0.      0.      0.      0.      1.\n        1.\n"


@pytest.mark.parametrize(
    "text",
    [
        "GRID, 2, 0, 1.0 2.0,, 4,316\n=, *(1), =, *(.2), == $\n=(3)\n",
        "grid,2,0,1.0,2.0,,4,316\n=(4),*(1),=,%(1.8),==\n",
        "Grid, 2 0 1.0 2.0, 7) 4, 316\n=, *(1), =, *(.2), ==\n=(3)\n",
    ],
)
def test_cosmic_duplication_examples(text):
    got = _grids(FRAME_4 + text)
    assert sorted(got) == list(range(2, 7))
    for p, (cp, x, cd, ps) in MANUAL_EXAMPLE_1.items():
        assert got[p][0] == cp and got[p][2:] == (cd, ps)
        np.testing.assert_allclose(got[p][1], x, rtol=1e-15)


def test_cosmic_example_9_grids():
    got = _grids(
        "GRDSET, 8)2456\nGRID,1,,.0\n=(3),*(2),,*(.005)\nGRID,2,,.0,,.01\n=(3),*(2),,*(.005),==\n"
        "GRID,9,,.02\n=(8),*(2),,%(.10)\nGRID,10,,.02,,.01\n=(8),*(2),,%(.10),==\n"
    )
    assert sorted(got) == list(range(1, 27))
    assert {ps for _, _, _, ps in got.values()} == {"2456"}  # from GRDSET
    r = {p: x[0] for p, (_, x, _, _) in got.items()}
    z = {p: x[2] for p, (_, x, _, _) in got.items()}
    for p in range(1, 9):
        assert r[p] == pytest.approx(0.005 * ((p - 1) // 2), abs=1e-15)
        assert z[p] == (0.01 if p % 2 == 0 else 0.0)
    for p in range(9, 27):
        assert r[p] == pytest.approx(0.02 + 0.01 * ((p - 9) // 2), rel=1e-14)


def test_cosmic_shorthands_field_jumps_repeats_and_first_from_field_10():
    got = _grids("GRID, 5, , 1. 2. 3., 8)36\nGRID, 6, =, =, =, =\nGRID, 7, , 1., /, /\n")
    assert got[5] == (0, (1.0, 2.0, 3.0), 0, "36")
    assert got[6] == (0, (1.0, 2.0, 3.0), 0, "")  # '=' copies the fields of the card above
    assert got[7] == (0, (1.0, 1.0, 1.0), 0, "")  # '/' repeats the item before it
    # ')' first on a line: field 1 is field 10 of the card above (here its marker).
    g = geo("CORD2R, 3, 0, 0. 0. 0., 0. 0. 1., )+C-1\n), 0. 1. 0.\nGRID, 1, 3, 1. 0. 0.\n")
    np.testing.assert_allclose(pos(g, 1), [0, 1, 0], atol=1e-15)


def test_fixed_field_replication_keeps_blank_fields():
    """A line of shorthands in 8-column fields (MSC's replication) keeps its blank fields."""
    text = small("GRID", "1", "", "1.", "2.", "3.", "", "45") + "\n"
    text += small("=", "*1", "", "=", "*(.5)", "==") + "\n" + "=2\n"
    got = _grids(text)
    assert sorted(got) == [1, 2, 3, 4]
    assert got[2] == (0, (1.0, 2.5, 3.0), 0, "45")
    assert got[4] == (0, (1.0, 3.5, 3.0), 0, "45")


def test_cosmic_example_7_markers_count_up():
    """User's Manual example 7: generated continuation markers '+a-n' count up."""
    from lsqi_prep.readers._freefield import Cards

    cards = Cards(lambda name: True)
    lines = [
        "PBAR, 3, 4, 5.0 , 6.0, )+ABC-1",
        "= , *(1), =, *(2.)  ==",
        "=(2)",
        "+ABC-1, 7.7  8.8  9  )+DEF-22",
        "=(3),==",
    ]
    images = [img for k, ln in enumerate(lines) for img in cards.free(ln, "x", k + 1)]
    assert [(i[0], i[1], i[3], i[9]) for i in images[:4]] == [
        ("PBAR", "3", "5.0", "+ABC-1"),
        ("PBAR", "4", "7.0", "+ABC-2"),
        ("PBAR", "5", "9.0", "+ABC-3"),
        ("PBAR", "6", "11.0", "+ABC-4"),
    ]
    assert [(i[0], i[1], i[3], i[9]) for i in images[4:]] == [
        (f"+ABC-{k}", "7.7", "9", f"+DEF-{21 + k}") for k in range(1, 5)
    ]


@pytest.mark.parametrize(
    "text, match",
    [
        ("=, *(1)\n", r"line 1: expected a card above to copy fields from"),
        (
            "GRID, 1, , 1. 2. 3.\n=(3)\n",
            r"line 2: .*'=\(3\)' alone repeats the increments of "
            r"the card above, which has none",
        ),
        (
            "GRID, 1, , 1. 2. 3.\n=, =, =, *(1)\n",
            r"line 2: .*field 4 of the card above holds '1\.': "
            r"expected an integer for the integer increment",
        ),
        (
            "GRID, 1, , 1. 2. 3.\n=, *(1), %(2.)\n",
            r"line 2: .*expected '%\(end value\)' on a "
            r"line that starts with '=\(n\)'",
        ),
        (
            "GRID, 1, , 1. 2. 3.\n=(0), *(1)\n",
            r"line 2: .*'=\(0\)': expected a count of cards from 1 to 1000000, found 0",
        ),
        ("GRID, 1, , 1. 2. 3.\n=(5000000), *(1)\n", r"line 2: .*found 5000000"),
        ("GRID, 1, , 1. 2. 3.\n=, *(1), 12)x\n", r"line 2: .*expected a field number from 3 to 10"),
        ("GRID, 1, , 1. 2. 3., 1 2 3 4 5 6\n", r"line 1: GRID: free-field line holds more fields"),
    ],
)
def test_cosmic_shorthand_errors_name_the_line(text, match):
    with pytest.raises(ReadError, match=match):
        geo(text)


def test_shorthands_on_cards_not_read_do_not_matter():
    got = _grids(
        "CQUAD2, 1, 1, 1, 2, 4, 3\n=(7), *(1),=,*(2), ///\nPARAM, X, Y\n=, *(1)\n"
        "GRID, 1, , 1. 2. 3.\n"
    )
    assert sorted(got) == [1]


# ----------------------------------------------------------------------------- damaged decks
def test_deck_cut_before_enddata_is_refused(tmp_path):
    text = (REAL / "nasa+NASTRAN-95/inp/t13022a.inp").read_text()
    cut = tmp_path / "cut.inp"
    cut.write_text(text[: text.index("GRID, 10")])
    with pytest.raises(
        ReadError,
        match=r"cut\.inp, line 109: the bulk data \(BEGIN BULK on line 97\) ends with the "
        r"file, without ENDDATA",
    ):
        read_geometry(cut)
    # A bulk-data file without BEGIN BULK (an include file) has no ENDDATA to expect.
    assert geo(text[text.index("CORD2C") : text.index("GRID, 10")]).n_points == 9


def test_long_and_non_ascii_fields_are_clear_errors():
    with pytest.raises(
        ReadError,
        match=r"line 1: GRID: field 4 \(X1\): expected a real number, found '1{80}'"
        r"\.\.\. \(200001 characters\)",
    ):
        geo("GRID,1,," + "1" * 200_000 + ".,0.,0.")
    with pytest.raises(
        ReadError, match=r"GRID: field 2 \(ID\): expected an integer, found '1{80}'"
    ):
        geo("GRID," + "1" * 200_000 + ",,0.,0.,0.")
    with pytest.raises(ReadError, match=r"GRID: field 2 \(ID\): expected an integer, found '١'"):
        geo("GRID,١,,0.,0.,0.")


def test_latin1_comments_read(tmp_path):
    deck = tmp_path / "legacy.bdf"
    deck.write_bytes(b"$ mod\xe8le\nGRID    1               1.      2.      3.\n")
    assert read_geometry(deck).xyz.tolist() == [[1.0, 2.0, 3.0]]
