"""The Nastran punch reader: a real punch file, inline snippets, refusals, pieces, filter."""

from __future__ import annotations

import hashlib
import importlib.util
import io
import json
from pathlib import Path

import numpy as np
import pytest

from lsqi_prep.errors import ReadError
from lsqi_prep.readers import detect_format, punch
from tests.conftest import REAL_NASTRAN

SHARED = REAL_NASTRAN
MODAL = SHARED / "su2code+Tutorials/multiphysics/unsteady_fsi_python/Ma01/modal.pch"
MODAL_JSON = (
    SHARED / "expected/su2code+Tutorials/multiphysics/unsteady_fsi_python/Ma01/modal.pch.json"
)
FSI = SHARED / "models/fsi/fsi.pch"


def _bench():
    path = Path(__file__).parents[1] / "benchmarks" / "bench_punch.py"
    spec = importlib.util.spec_from_file_location("bench_punch", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


# ---------------------------------------------------------------------- snippet builders
def grid(pid, t1, t2, t3):
    return f"{pid:10d}       G{t1:18.6E}{t2:18.6E}{t3:18.6E}"


def cont(r1, r2, r3):
    return f"-CONT-            {r1:18.6E}{r2:18.6E}{r3:18.6E}"


def scalar(pid, t, v):
    return f"{pid:10d}       {t}{v:18.6E}"


def header(mode, eig, subcase=1, output="$REAL OUTPUT", kind="$EIGENVECTOR"):
    return [
        "$TITLE   = SNIPPET",
        "$SUBTITLE=",
        "$LABEL   =",
        kind,
        output,
        f"$SUBCASE ID = {subcase:11d}",
        f"$EIGENVALUE = {eig:14.7E}  MODE = {mode:5d}",
    ]


def pch(lines, eol="\n", counter=True) -> io.StringIO:
    body = [f"{ln:<72}{i + 1:8d}" if counter else ln for i, ln in enumerate(lines)]
    return io.StringIO(eol.join(body) + eol)


def two_modes(rng, pids=(1, 2, 3)):
    lines, vals = [], []
    for mode in (1, 2):
        lines += header(mode, 10.0 * mode**2)
        v = rng.standard_normal((len(pids), 6))
        vals.append(v)
        for p, r in zip(pids, v, strict=True):
            lines += [grid(p, *r[:3]), cont(*r[3:])]
    return lines, np.stack(vals)


def printed(v):
    return float(f"{v:.6E}")


# ---------------------------------------------------------------------- real files
def test_real_punch_agrees_with_independent_reading():
    expected = json.loads(MODAL_JSON.read_text())
    sets = punch.read(MODAL)
    assert [s.subcase for s in sets] == sorted({v["subcase"] for v in expected["vectors"]})
    ms = sets[0]
    assert ms.generalized_mass is None and ms.normalization == "unknown"
    assert ms.provenance.sha256 == expected["sha256"]
    assert ms.provenance.format == "punch"
    assert len(expected["vectors"]) == ms.n_modes
    for j, v in enumerate(expected["vectors"]):
        assert ms.mode_ids[j] == v["mode"]
        assert ms.eigenvalues[j] == pytest.approx(v["eigenvalue"], rel=1e-6)
        assert ms.point_ids.size == v["npoints"]
        assert (ms.point_ids[0], ms.point_ids[-1]) == (v["first_point"], v["last_point"])
        assert sorted(set(ms.point_types.tolist())) == sorted(v["types"])
        for c in range(6):
            col = ms.shapes[(ms.dofs[:, 1] == c + 1) | ((c == 0) & (ms.dofs[:, 1] == 0)), j]
            absum = np.abs(col).sum()
            assert absum == pytest.approx(v["abssum"][c], rel=1e-6, abs=1e-300)
            # Sums cancel; compare at the scale of the values summed.
            assert abs(col.sum() - v["sum"][c]) <= 1e-6 * max(v["abssum"][c], 1e-300)


def test_complex_punch_is_refused():
    with pytest.raises(
        ReadError,
        match=r"fsi\.pch, line 5: complex eigenvectors "
        r"\('\$REAL-IMAGINARY OUTPUT'\) are not supported",
    ):
        punch.read(FSI)


def test_registry_finds_punch_by_extension_and_content():
    assert detect_format(MODAL).name == "punch"
    assert detect_format(io.StringIO(MODAL.read_text(encoding="latin-1"))).name == "punch"


@pytest.mark.parametrize("chunk", [97, 250, 1000, 4096])
def test_small_pieces_give_the_same_result(monkeypatch, chunk):
    whole = punch.read(MODAL)[0]
    monkeypatch.setattr(punch, "_CHUNK_BYTES", chunk)
    part = punch.read(MODAL)[0]
    assert np.array_equal(part.shapes, whole.shapes)
    assert np.array_equal(part.dofs, whole.dofs)
    assert np.array_equal(part.eigenvalues, whole.eigenvalues)
    assert part.provenance.sha256 == whole.provenance.sha256
    filtered = punch.read(MODAL, points=[5, 1000])[0]
    assert np.array_equal(filtered.shapes, whole.restrict(filtered.dofs).shapes)


# ---------------------------------------------------------------------- layout
def test_snippet_values_dofs_and_eigenvalues():
    rng = np.random.default_rng(1)
    lines, vals = two_modes(rng)
    ms = punch.read(pch(lines))[0]
    assert ms.subcase == 1
    assert ms.mode_ids.tolist() == [1, 2]
    assert ms.eigenvalues.tolist() == [10.0, 40.0]
    assert ms.dofs.tolist() == [[p, c] for p in (1, 2, 3) for c in range(1, 7)]
    want = np.vectorize(printed)(vals).reshape(2, -1).T
    assert np.array_equal(ms.shapes, want)


def test_crlf_and_lf_read_the_same():
    lines, _ = two_modes(np.random.default_rng(2))
    lf = punch.read(pch(lines))[0]
    crlf = punch.read(pch(lines, eol="\r\n"))[0]
    bare = punch.read(pch(lines, counter=False))[0]
    assert np.array_equal(lf.shapes, crlf.shapes) and np.array_equal(lf.shapes, bare.shapes)


def test_card_counter_columns_are_not_data(tmp_path):
    lines, _ = two_modes(np.random.default_rng(3))
    # A counter filling columns 73-80 sits right against the T3 field.
    text = "\r\n".join(f"{ln:<72}{99999970 + i:8d}" for i, ln in enumerate(lines)) + "\r\n"
    path = tmp_path / "c.pch"
    path.write_bytes(text.encode())
    a = punch.read(path)[0]
    b = punch.read(pch(lines))[0]
    assert np.array_equal(a.shapes, b.shapes)
    assert a.provenance.sha256 == hashlib.sha256(text.encode()).hexdigest()


def test_scalar_and_extra_points():
    lines = []
    for mode in (1, 2):
        lines += header(mode, 5.0 * mode)
        lines += [
            grid(7, 1.0, 2.0, 3.0),
            cont(4.0, 5.0, 6.0),
            scalar(101, "S", 0.5 * mode),
            scalar(102, "E", -1.5e-3),
        ]
    ms = punch.read(pch(lines))[0]
    assert ms.point_types.tolist() == ["G", "S", "E"]
    assert ms.dofs[-2:].tolist() == [[101, 0], [102, 0]]
    assert ms.shapes[-2:].tolist() == [[0.5, 1.0], [-1.5e-3, -1.5e-3]]


def test_fortran_three_digit_exponent_and_tiny_values():
    lines = header(1, 1.0) + [
        f"{1:10d}       G{'1.234567-100':>18}{-4.336809e-19:18.6E}{0.0:18.6E}",
        cont(1e-30, -2.5e-25, 1.0),
    ]
    ms = punch.read(pch(lines))[0]
    assert ms.shapes[:, 0].tolist() == [1.234567e-100, -4.336809e-19, 0.0, 1e-30, -2.5e-25, 1.0]


def test_multiple_subcases():
    lines = []
    for sc, eigs in ((2, (1.0, 2.0)), (4, (3.0,))):
        for m, e in enumerate(eigs, start=1):
            lines += header(m, e, subcase=sc) + [grid(1, e, 0, 0), cont(0, 0, 0)]
    sets = punch.read(pch(lines))
    assert [s.subcase for s in sets] == [2, 4]
    assert [s.mode_ids.tolist() for s in sets] == [[1, 2], [1]]
    assert sets[1].shapes[0, 0] == 3.0


def test_other_output_blocks_are_passed_over():
    lines = header(1, 2.0) + [grid(1, 1, 2, 3), cont(4, 5, 6)]
    lines += header(1, 2.0, kind="$SPCF") + [grid(1, 9, 9, 9), cont(9, 9, 9)]
    ms = punch.read(pch(lines))[0]
    assert ms.n_modes == 1 and ms.shapes[:, 0].tolist() == [1, 2, 3, 4, 5, 6]


def test_points_filter_keeps_only_those_points():
    rng = np.random.default_rng(4)
    lines, _ = two_modes(rng, pids=(1, 2, 3, 4, 5))
    full = punch.read(pch(lines))[0]
    sub = punch.read(pch(lines), points=[4, 2])[0]
    assert sub.point_ids.tolist() == [2, 4]
    assert np.array_equal(sub.shapes, full.restrict(sub.dofs).shapes)


def test_points_filter_still_sees_modes_that_differ():
    lines = header(1, 1.0) + [grid(1, 1, 1, 1), cont(1, 1, 1), grid(2, 1, 1, 1), cont(1, 1, 1)]
    lines += header(2, 2.0) + [grid(1, 1, 1, 1), cont(1, 1, 1)]
    with pytest.raises(ReadError, match=r"mode 2: the points differ from mode 1.*1 points where"):
        punch.read(pch(lines), points=[1])


def test_agrees_with_line_by_line_reader(tmp_path):
    bench = _bench()
    path = tmp_path / "gen.pch"
    info = bench.generate(path, 0.3, n_grid=150, n_scalar=4, seed=5)
    ms = punch.read(path)[0]
    (base,) = bench.baseline_read(path)
    assert ms.n_modes == info["n_modes"] > 1
    assert np.array_equal(ms.dofs, base["dofs"])
    assert np.array_equal(ms.shapes, base["shapes"])
    assert np.array_equal(ms.eigenvalues, base["eigenvalues"])
    pick = info["point_ids"][[0, 7, -1]]
    sub = punch.read(path, points=pick)[0]
    (bsub,) = bench.baseline_read(path, points=pick)
    assert np.array_equal(sub.shapes, bsub["shapes"])


# ---------------------------------------------------------------------- errors
def test_missing_cont_line():
    lines = header(1, 1.0) + [grid(1, 1, 2, 3), grid(2, 1, 2, 3), cont(4, 5, 6)]
    with pytest.raises(
        ReadError,
        match=r"line 9: missing '-CONT-' line: expected R1 R2 R3 of "
        r"grid point 1 on the next line, found '         2       G",
    ):
        punch.read(pch(lines))


def test_missing_cont_line_at_end_of_file():
    lines = header(1, 1.0) + [grid(1, 1, 2, 3)]
    with pytest.raises(ReadError, match="missing '-CONT-' line.*found end of file"):
        punch.read(pch(lines))


def test_truncated_block_header_without_points():
    lines = header(1, 1.0) + [grid(1, 1, 2, 3), cont(4, 5, 6)] + header(2, 2.0)
    with pytest.raises(
        ReadError,
        match=r"truncated block: the header of mode 2 \(line 10\) is "
        "followed by no point lines.*found end of file",
    ):
        punch.read(pch(lines))


def test_truncated_last_line():
    lines = header(1, 1.0) + [grid(1, 1, 2, 3), cont(4, 5, 6)]
    text = pch(lines, counter=False).getvalue()
    with pytest.raises(
        ReadError,
        match=r"line 9: point 1, R2 in columns 37-54: expected a "
        r"number, found a blank field \(the line has only 30 characters",
    ):
        punch.read(io.StringIO(text[:-43]))
    # With a card counter, the counter is missing first.
    text = pch(lines).getvalue()
    with pytest.raises(
        ReadError,
        match=r"line 9: card counter \(columns 73-80\) expected 9 there \(one more than on "
        r"line 8\), found a line of only 30 characters \(truncated\?\)",
    ):
        punch.read(io.StringIO(text[:-51]))


def test_fewer_points_in_a_later_mode():
    lines, _ = two_modes(np.random.default_rng(6))
    with pytest.raises(
        ReadError,
        match=r"line 14: subcase 1, mode 2: the points differ from "
        r"mode 1 .*2 points where mode 1 has 3; missing 3",
    ):
        punch.read(pch(lines[:-2]))


def test_non_numeric_field():
    bad = grid(1, 1, 2, 3)
    bad = bad[:40] + "x" + bad[41:]
    lines = header(1, 1.0) + [bad, cont(4, 5, 6)]
    with pytest.raises(
        ReadError,
        match=r"line 8: point 1, T2 in columns 37-54: expected a "
        r"number, found '.*x",
    ):
        punch.read(pch(lines))


def test_non_numeric_point_id():
    lines = header(1, 1.0) + ["      12a        G" + grid(1, 1, 2, 3)[18:], cont(4, 5, 6)]
    with pytest.raises(ReadError, match=r"line 8: columns 1-10: expected a point id"):
        punch.read(pch(lines))


def test_sort2_is_refused():
    lines = header(1, 1.0)[:-1] + [
        "$POINT ID =           1  IDENTIFIED BY MODE",
        f"{1.0:16.6E} G" + grid(1, 1, 2, 3)[18:],
        cont(4, 5, 6),
    ]
    with pytest.raises(ReadError, match=r"line 7: SORT2 output .* is not supported"):
        punch.read(pch(lines))


def test_magnitude_phase_is_refused():
    lines = header(1, 1.0, output="$MAGNITUDE-PHASE OUTPUT") + [grid(1, 1, 2, 3), cont(4, 5, 6)]
    with pytest.raises(
        ReadError,
        match=r"line 5: complex eigenvectors "
        r"\('\$MAGNITUDE-PHASE OUTPUT'\)",
    ):
        punch.read(pch(lines))


def test_no_eigenvectors():
    lines = header(1, 1.0, kind="$SPCF") + [grid(1, 1, 2, 3), cont(4, 5, 6)]
    with pytest.raises(ReadError, match=r"no real eigenvectors found.*found '\$SPCF'"):
        punch.read(pch(lines))


def test_duplicate_point_in_a_mode():
    lines = header(1, 1.0) + [grid(1, 1, 2, 3), cont(4, 5, 6)] * 2
    with pytest.raises(ReadError, match=r"line 10: subcase 1, mode 1: point 1 given twice"):
        punch.read(pch(lines))


def test_benchmark_readers_agree(tmp_path):
    """The benchmark's generated file reads the same with both readers (speed: make bench)."""
    res = _bench().run(tmp_path, 2, rounds=1)
    assert res["agree"]


def test_parse_e18_words_fast_path_is_exact_and_refuses_other_layouts():
    """The punch fields' word-wise fast path: float(text) to the bit where it takes a field,
    and every field in another layout (or beyond its exponent range) left to the general
    parser; the three columns after a field (the next field, the card counter) are ignored."""
    from lsqi_prep.readers._fortran import parse_e18_words

    rng = np.random.default_rng(7)
    v = rng.standard_normal(20000) * 10.0 ** rng.integers(-25, 25, 20000)
    texts = [f"{x:18.6E}" for x in v]
    other = [
        "      1.234567-100",
        "    -1.234567E+00 ",
        "      1.234567D+01",
        "     +1.234567E+01",
        "x     1.234567E+01",
        "    x 1.234567E+01",
        " " * 18,
        "      1.2345X7E+01",
        "      1.234567E+1 ",
        "     -.2345678E+01",
        "      1.234567E 01",
        "     -1.234567E-17",
        "      1.000000E+17",
    ]
    texts += other
    after = [rng.choice(["   ", "123", "-CO", "\r\n "]) for _ in texts]
    chars = np.frombuffer(
        "".join(t + a for t, a in zip(texts, after, strict=True)).encode(), np.uint8
    )
    n = len(texts)
    words = [np.ndarray((n,), "<u8", buffer=chars, offset=off, strides=(21,)) for off in (0, 5, 13)]
    vals, ok = parse_e18_words(*words)
    exp = np.abs(np.array([int(t[-3:]) for t in texts[: v.size]]))
    assert ok[: v.size].tolist() == (exp <= 16).tolist()
    assert not ok[v.size :].any()
    want = np.array([float(t) for t in texts[: v.size]])
    np.testing.assert_array_equal(vals[: v.size][ok[: v.size]], want[ok[: v.size]])
    np.testing.assert_array_equal(
        np.signbit(vals[: v.size][ok[: v.size]]), np.signbit(want[ok[: v.size]])
    )


# ---------------------------------------------------------------------- damaged files
def _numbered(lines, start=1, eol="\n"):
    """Lines with the card counter in columns 73-80, counting from ``start``."""
    return [f"{ln:<72}{start + i:8d}" for i, ln in enumerate(lines)]


def _text(lines, eol="\n"):
    return io.StringIO(eol.join(lines) + eol)


def _three_modes():
    lines = []
    for mode in (1, 2, 3):
        lines += header(mode, 10.0 * mode) + [grid(1, mode, 0, 0), cont(0, 0, 0)]
        lines += [grid(2, 0, mode, 0), cont(0, 0, 0)]
    return lines  # 11 lines per mode


def test_deleted_header_line_is_a_counter_jump():
    lines = _numbered(_three_modes())
    del lines[14]  # mode 2's '$EIGENVECTOR': its block would be passed over
    with pytest.raises(
        ReadError,
        match=r"<stream>, line 15: card counter \(columns 73-80\) jumps from 14 on line 14 "
        r"to 16, expected 15: 1 card\(s\) missing or out of order \(a cut or edited file\?\)",
    ):
        punch.read(_text(lines))


def test_repeated_and_swapped_lines_are_refused_by_the_counter():
    lines = _numbered(_three_modes())
    twice = lines[:20] + lines[19:]
    with pytest.raises(
        ReadError, match=r"line 21: card counter .* goes from 20 on line 20 to 20, expected 21"
    ):
        punch.read(_text(twice))
    # Two grid lines swapped: each would take the other's rotations, with no other sign.
    swapped = list(lines)
    swapped[7], swapped[9] = swapped[9], swapped[7]
    with pytest.raises(ReadError, match=r"line 8: card counter .* jumps from 7 on line 7 to 10"):
        punch.read(_text(swapped))


def test_counter_checked_across_pieces(monkeypatch):
    lines = _numbered(_three_modes())
    monkeypatch.setattr(punch, "_CHUNK_BYTES", 300)
    assert punch.read(_text(lines))[0].n_modes == 3
    for k in range(1, len(lines) - 1):  # a line lost anywhere, whichever piece it ends
        with pytest.raises(ReadError, match=rf"line {k + 1}: card counter .* jumps from {k} "):
            punch.read(_text(lines[:k] + lines[k + 1 :]))


def test_start_of_file_missing():
    lines = _numbered(_three_modes())
    with pytest.raises(
        ReadError,
        match=r"line 1: card counter \(columns 73-80\) is 2 on the first line, expected 1 "
        r"\(or a '\$TITLE' line there\)",
    ):
        punch.read(_text(lines[1:]))
    # A file that starts at a block (split from a larger one) reads, whatever its counter.
    assert punch.read(_text(lines[11:]))[0].mode_ids.tolist() == [2, 3]


def test_counter_restarts_on_title_blank_lines_and_overflow():
    a, b = _numbered(_three_modes()[:22]), _numbered(_three_modes()[22:])
    assert punch.read(_text(a + b))[0].mode_ids.tolist() == [1, 2, 3]  # files appended
    blanks = a[:5] + [""] + a[5:] + ["   "]
    assert punch.read(_text(blanks))[0].n_modes == 2
    stars = a[:16] + [a[16][:72] + "********"] + [ln[:72] + "********" for ln in a[17:]]
    assert punch.read(_text(stars))[0].n_modes == 2
    restart = a[:3] + [a[3][:72] + f"{1:8d}"] + _numbered([ln[:72] for ln in a[4:]], start=2)
    with pytest.raises(ReadError, match=r"line 4: card counter .* goes from 3 on line 3 to 1"):
        punch.read(_text(restart))  # a restart must be at a '$TITLE' line
    with pytest.raises(
        ReadError, match=r"line 6: card counter .* expected 6 there .*found a line "
    ):
        punch.read(_text(a[:5] + [a[5][:72]] + a[6:]))  # every line has one


def test_unreadable_counter_is_named():
    lines = _numbered(_three_modes())
    lines[4] = lines[4][:75] + "x" + lines[4][76:]
    with pytest.raises(
        ReadError,
        match=r"line 5: card counter \(columns 73-80\) expected 5 \(one more than "
        r"on line 4\), found '   x   5'",
    ):
        punch.read(_text(lines))


def test_without_counter_a_header_without_output_type_is_refused():
    lines = _three_modes()
    del lines[14]  # mode 2's '$EIGENVECTOR'
    with pytest.raises(
        ReadError,
        match=r"line 18: the header at line 12 \(\$TITLE, \$SUBTITLE, \$LABEL, \$REAL OUTPUT, "
        r"\$SUBCASE ID, \$EIGENVALUE\) names no output: expected a line such as "
        r"'\$EIGENVECTOR'",
    ):
        punch.read(_text(lines))
    lines = _three_modes()
    lines[14] = "$" + lines[14]
    with pytest.raises(
        ReadError,
        match=r"line 15: expected a line naming the output .* after '\$LABEL', found "
        r"'\$\$EIGENVECTOR'",
    ):
        punch.read(_text(lines))


def test_without_counter_a_missing_subcase_line_is_refused():
    lines = _three_modes()
    del lines[16]  # mode 2's '$SUBCASE ID': mode 2 would land in a subcase of its own
    with pytest.raises(
        ReadError,
        match=r"line 12: the header of mode 2 has no '\$SUBCASE ID' line, but the header at "
        r"line 1 has one \(subcase 1\)",
    ):
        punch.read(_text(lines))
    # A file with none at all is one subcase without a number.
    lines = [ln for ln in _three_modes() if not ln.startswith("$SUBCASE")]
    assert [s.subcase for s in punch.read(_text(lines))] == [None]


def test_without_counter_a_field_cut_short_is_refused():
    lines = _three_modes()
    text = _text(lines).getvalue()
    cut = text[: text.rindex("E+00")] + "E+0"  # '0.000000E+0': Fortran would read it
    with pytest.raises(
        ReadError,
        match=r"line 33: point 2, R3 in columns 55-72: expected a number, found '0.000000E\+0' "
        r"\(the line has only 71 characters: truncated\?\)",
    ):
        punch.read(io.StringIO(cut))


def test_real_punch_with_a_deleted_line_is_refused(tmp_path):
    lines = MODAL.read_bytes().splitlines(keepends=True)
    k = next(i for i, ln in enumerate(lines) if ln.startswith(b"$EIGENVECTOR") and i > 10)
    damaged = tmp_path / "modal.pch"
    damaged.write_bytes(b"".join(lines[:k] + lines[k + 1 :]))
    with pytest.raises(ReadError, match=rf"modal\.pch, line {k + 1}: card counter .* jumps"):
        punch.read(damaged)


def test_long_line_is_cut_in_the_message():
    lines = _three_modes()
    lines[8] = lines[8][:30] + "7" * 300_000 + lines[8][30:]
    with pytest.raises(ReadError, match=r"line 9: .*\.\.\. \(300072 characters\)"):
        punch.read(_text(lines))


def test_file_ending_inside_a_line_is_refused():
    lines = _numbered(_three_modes())
    # Cut after the text of a line, before its line break: every remaining line looks whole,
    # and with one mode left nothing else would show that points are missing.
    with pytest.raises(
        ReadError,
        match=r"line 9: the file ends in this line, without a line break: expected every line "
        r"to end with one",
    ):
        punch.read(io.StringIO("\n".join(lines[:9])))
    with pytest.raises(ReadError, match=r"line 10: the file ends in this line, without a line"):
        punch.read(io.StringIO("\n".join(lines[:9]) + "\n      "))  # cut in the blanks of an id
    assert punch.read(io.StringIO("\n".join(lines[:9]) + "\n"))[0].n_modes == 1


def test_punch_cut_at_a_block_boundary_is_refused_against_its_companion(tmp_path):
    """Cut before a '$TITLE' line, a punch file looks complete (nothing marks its end): the
    run's eigenvalue table, which lists the generalized mass of every computed vector, shows
    the modes that are missing; build refuses the pair and check reports it."""
    from click.testing import CliRunner

    from lsqi_prep.cli import main

    samples = Path(__file__).parents[1] / "sample_fems"
    for f in samples.iterdir():
        if f.is_file():
            (tmp_path / f.name).write_bytes(f.read_bytes())
    lines = (tmp_path / "t015.pch").read_bytes().splitlines(keepends=True)
    titles = [i for i, ln in enumerate(lines) if ln.startswith(b"$TITLE")]
    (tmp_path / "t015.pch").write_bytes(b"".join(lines[: titles[9]]))  # modes 1-9 of 18
    assert punch.read(tmp_path / "t015.pch")[0].mode_ids.tolist() == list(range(1, 10))
    r = CliRunner().invoke(
        main, ["build", str(tmp_path / "manifest-punch.yaml"), "-o", str(tmp_path / "t.h5")]
    )
    assert r.exit_code == 2, r.output
    assert (
        "t015.f06: mode(s) 10, 11, 12, 13, 14, 15, 16, 17 (and 1 more) have a generalized mass "
        "in its eigenvalue table but no vector in"
    ) in r.output and "t015.pch (9 modes)" in r.output
    assert not (tmp_path / "t.h5").exists()
    r = CliRunner().invoke(main, ["check", "--manifest", str(tmp_path / "manifest-punch.yaml")])
    assert r.exit_code == 1
    assert any("MS004-printed" in ln and "no vector in" in ln for ln in r.output.splitlines())


def test_counter_step_words_are_exactly_the_steps_of_one():
    """A step of one is recognized from the difference of the two counters' 8-byte words
    (one of a few words, by how many nines the first ends in); a jump never matches one."""
    v = np.concatenate(
        [np.arange(1, 200_000)]
        + [np.arange(10**k - 50, 10**k + 50) for k in range(6, 8)]
        + [np.array([99_999_990 + k for k in range(9)])]
    )
    w = np.frombuffer(np.array([f"{x:8d}" for x in v.tolist()], dtype="S8").tobytes(), "<u8")
    steps = punch._COUNTER_STEPS
    one = np.diff(v) == 1
    d = (w[1:] - w[:-1])[one]
    assert all(int(x) in steps for x in np.unique(d))
    for k in (2, 3, 10, 11, 99, 100, 101, 1000):
        jump = w[k:] - w[:-k]
        assert not np.isin(jump, np.array(sorted(steps), dtype=np.uint64)).any(), k


def test_overlong_mode_and_subcase_numbers_are_refused():
    lines = _three_modes()
    lines[6] += "9" * 40
    with pytest.raises(ReadError, match=r"line 7: expected '\$EIGENVALUE = <real>  MODE = "):
        punch.read(_text(lines))
    lines = _three_modes()
    lines[5] = "$SUBCASE ID = " + "1" * 40
    with pytest.raises(ReadError, match=r"line 6: expected '\$SUBCASE ID = <integer>'"):
        punch.read(_text(lines))
