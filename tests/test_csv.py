"""Mode-set CSV: reading, writing, exact round trips, and errors that name the line."""

import io

import numpy as np
import pytest
from click.testing import CliRunner

from lsqi_prep.cli import main
from lsqi_prep.errors import ReadError, SelectionError
from lsqi_prep.modeset import ModeSet
from lsqi_prep.readers import read, read_all
from lsqi_prep.readers.csv import write

SNIPPET = """\
# two points, two modes
mode,eigenvalue,point,t1,t2,t3
1,4.0,10,1,2,3
1,4.0,11,4,5,6
2,9.0,10,0.5,0.1,0
2,9.0,11,1,1,1
"""


def test_minimal_snippet():
    ms = read(io.StringIO(SNIPPET))
    assert ms.dofs.tolist() == [[10, 1], [10, 2], [10, 3], [11, 1], [11, 2], [11, 3]]
    np.testing.assert_array_equal(ms.shapes[:, 1], [0.5, 0.1, 0, 1, 1, 1])
    np.testing.assert_array_equal(ms.omega, [2.0, 3.0])
    assert ms.generalized_mass is None and ms.subcase is None
    assert ms.normalization == "unknown"


def _random_set(rng, subcase=None, rotations=True, scalar=True):
    n_grid, k = 7, 5
    comps = 6 if rotations else 3
    dofs = [(100 + i, c) for i in range(n_grid) for c in range(1, comps + 1)]
    types = ["G"] * n_grid
    pids = [100 + i for i in range(n_grid)]
    if scalar:
        dofs.append((900, 0))
        types.append("S")
        pids.append(900)
    shapes = rng.standard_normal((len(dofs), k)) * 10.0 ** rng.uniform(-300, 300, (len(dofs), k))
    return ModeSet(
        point_ids=pids,
        point_types=types,
        dofs=dofs,
        shapes=shapes,
        mode_ids=np.arange(1, k + 1),
        eigenvalues=np.sort(rng.uniform(-1e-9, 1e6, k)),
        generalized_mass=rng.uniform(0.1, 10, k),
        subcase=subcase,
        normalization="max",
    )


@pytest.mark.parametrize("rotations", [True, False])
def test_round_trip_is_exact(rng, rotations):
    sets = [_random_set(rng, subcase=sc, rotations=rotations) for sc in (2, 4)]
    buf = io.StringIO()
    write(sets, buf)
    back = read_all(io.StringIO(buf.getvalue()))
    assert [b.subcase for b in back] == [2, 4]
    for a, b in zip(sets, back, strict=True):
        np.testing.assert_array_equal(a.shapes, b.shapes)
        np.testing.assert_array_equal(a.dofs, b.dofs)
        np.testing.assert_array_equal(a.eigenvalues, b.eigenvalues)
        np.testing.assert_array_equal(a.generalized_mass, b.generalized_mass)
        np.testing.assert_array_equal(a.point_types, b.point_types)
        assert b.normalization == "max"


def test_round_trip_through_a_file(tmp_path, rng):
    ms = _random_set(rng)
    write(ms, tmp_path / "m.csv")
    back = read(tmp_path / "m.csv")
    np.testing.assert_array_equal(ms.shapes, back.shapes)
    assert back.provenance.format == "csv" and len(back.provenance.sha256) == 64


def test_frequency_column_and_subcase_selection():
    text = "subcase,mode,frequency_hz,point,t1\n3,1,1.0,5,0.1\n4,1,2.0,5,0.2\n"
    ms = read(io.StringIO(text), subcase=4)
    np.testing.assert_allclose(ms.frequencies_hz, [2.0])
    with pytest.raises(SelectionError, match=r"2 subcases \(3, 4\).*--subcase"):
        read(io.StringIO(text))
    with pytest.raises(SelectionError, match="subcase 7 not found"):
        read(io.StringIO(text), subcase=7)


def test_points_filter_keeps_only_those_points():
    ms = read(io.StringIO(SNIPPET), points=[11])
    assert ms.point_ids.tolist() == [11]
    assert ms.shapes.shape == (3, 2)


@pytest.mark.parametrize(
    "text, match",
    [
        (
            "mode,eigenvalue,point,t1\n1,4.0,10,abc\n",
            r"line 2: field 't1': expected a number, found 'abc'",
        ),
        ("mode,eigenvalue,point,t1\n1,4.0,10\n", r"line 2: expected 4 fields"),
        ("mode,eigenvalue,pnt,t1\n", r"line 1: header: unknown column\(s\) .pnt.;"),
        ("mode,eigenvalue,t1\n", r"missing required column\(s\) \['point'\]"),
        (
            "mode,eigenvalue,point,t1\n1,4.0,10,1\n1,5.0,11,1\n",
            r"line 3: mode 1: eigenvalue 5.0 differs",
        ),
        ("mode,eigenvalue,point,t1\n1,4,10,1\n1,4,10,2\n", r"line 3: .*point 10 given twice"),
        (
            "mode,eigenvalue,point,t1\n1,4,10,1\n1,4,11,1\n2,9,10,1\n",
            r"mode 2: points differ .*missing \[11\]",
        ),
        ("mode,eigenvalue,point,type,t1,t2\n1,4,10,S,1,2\n", r"type S: expected only t1"),
        ("mode,eigenvalue,point,type,t1\n1,4,10,Q,1\n", r"expected G, S or E, found 'Q'"),
        ("# nothing\n", r"no header line"),
    ],
)
def test_errors_name_the_line(text, match):
    with pytest.raises(ReadError, match=match):
        read(io.StringIO(text), format="csv")


# ---------------------------------------------------------------------- damaged files
def _written(tmp_path, rng, name="m.csv"):
    path = tmp_path / name
    write(_random_set(rng), path)
    return path


def test_writer_counts_rows_and_a_file_cut_at_a_row_boundary_is_refused(tmp_path, rng):
    path = _written(tmp_path, rng)
    lines = path.read_text().splitlines(keepends=True)
    assert lines[2] == "# rows: 40\n"  # 8 points x 5 modes
    cut = tmp_path / "cut.csv"
    cut.write_text("".join(lines[:-8]))  # the last mode's rows gone: still a valid-looking file
    with pytest.raises(
        ReadError,
        match=r"cut\.csv, line 36: expected 40 data rows \(as '# rows:' on line 3 says\), "
        r"found 32: rows were lost or added",
    ):
        read(cut)
    # Without the count, a cut at a row boundary cannot be seen: the file reads (4 modes).
    cut.write_text("".join(lines[:2] + lines[3:-8]))
    assert read(cut).n_modes == 4


def test_written_file_cut_inside_its_last_line_is_refused(tmp_path, rng):
    ms = _random_set(rng, scalar=False)
    shapes = ms.shapes.copy()
    shapes[-1, -1] = 0.125
    write(ms.replace(shapes=shapes), tmp_path / "m.csv")
    text = (tmp_path / "m.csv").read_text()
    assert text.endswith(",0.125\n")
    cut = tmp_path / "cut.csv"
    cut.write_text(text[:-2])  # '0.12': still a number, and every row is there
    with pytest.raises(ReadError, match=r"cut\.csv, line 39: the file ends in this line, without"):
        read(cut)
    # A file without the row count (not from the writer) may end without a line break.
    cut.write_text(text.replace("# rows: 35\n", "")[:-1])
    assert read(cut).shapes[-1, -1] == 0.125


def test_row_count_must_be_a_number(tmp_path, rng):
    path = _written(tmp_path, rng)
    path.write_text(path.read_text().replace("# rows: 40", "# rows: forty"))
    with pytest.raises(ReadError, match=r"line 3: '# rows:' expected the number of data rows"):
        read(path)


def test_non_utf8_byte_names_file_line_and_column(tmp_path):
    path = tmp_path / "latin.csv"
    path.write_bytes(b"mode,eigenvalue,point,t1\n1,4.0,10,1\n1,4.0,1\xe91,2\n")
    with pytest.raises(
        ReadError,
        match=r"latin\.csv, line 3: column 8: byte 0xe9 is not UTF-8 text",
    ):
        read(path)
    r = CliRunner().invoke(main, ["inspect", str(path)])
    assert r.exit_code == 2 and "line 3: column 8: byte 0xe9" in r.output
    assert "Traceback" not in r.output


def test_utf8_comments_are_text(tmp_path):
    path = tmp_path / "utf8.csv"
    path.write_text("# modèle été\nmode,eigenvalue,point,t1\n1,4.0,10,1\n", encoding="utf-8")
    assert read(path).n_modes == 1


def test_field_over_the_csv_field_limit_is_a_clear_error(tmp_path):
    path = tmp_path / "long.csv"
    path.write_text("mode,eigenvalue,point,t1\n1,4.0,10,1\n1,4.0,11," + "9" * 200_000 + "\n")
    with pytest.raises(
        ReadError, match=r"long\.csv, line 3: not CSV text: a field holds more than 131072"
    ):
        read(path)
    r = CliRunner().invoke(main, ["inspect", str(path)])
    assert r.exit_code == 2 and "a field holds more than" in r.output


def test_long_texts_are_cut_in_messages():
    text = "mode,eigenvalue,point,t1\n1,4.0," + "1" * 5000 + ",1\n"
    with pytest.raises(
        ReadError, match=r"expected an integer, found '1{80}'\.\.\. \(5000 characters\)"
    ):
        read(io.StringIO(text))


def test_quoted_field_with_a_line_break_keeps_line_numbers():
    text = 'mode,eigenvalue,point,t1\n1,4.0,10,"1\n2"\n1,4.0,11,x\n'
    with pytest.raises(ReadError, match=r"line 2: field 't1': expected a number, found '1\\n2'"):
        read(io.StringIO(text))
    text = 'mode,eigenvalue,point,t1\n1,4.0,10,"1"\n1,"4.0",11,x\n'
    with pytest.raises(ReadError, match=r"line 3: field 't1'"):
        read(io.StringIO(text))
