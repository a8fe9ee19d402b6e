"""Dispersion ids as manifests write them: YAML 1.1 integers that are not plain decimal, and
the one rule for an id given as text, the size of a set, and templates checked for every id."""

from __future__ import annotations

from pathlib import Path

import pytest
from click.testing import CliRunner

from lsqi_prep import ids, manifest
from lsqi_prep.check.config import load_config
from lsqi_prep.cli import main
from lsqi_prep.errors import ManifestError, SelectionError
from lsqi_prep.ids import dispersion_id, read_dispersion_ids
from lsqi_prep.manifest import load_manifest
from lsqi_prep.yamlutil import load_yaml

ROOT = Path(__file__).parents[1]

BASE = """format: lsqi-prep-manifest/1
dispersions: {dispersions}
models:
  - {{name: a, time: 0.0, source: "{source}"}}
gridpoints: [101]
"""


def _manifest(tmp_path, dispersions, source="x.f06", **files) -> Path:
    (tmp_path / "x.f06").write_text("")
    for name, text in files.items():
        (tmp_path / name).write_text(text)
    p = tmp_path / "m.yaml"
    p.write_text(BASE.format(dispersions=dispersions, source=source))
    return p


# ------------------------------------------------------- YAML 1.1 integers
@pytest.mark.parametrize(
    ("text", "message"),
    [
        (
            "[001, 010, 0x3]",
            r"'001' is the octal number 1 in YAML 1.1; write 1, or quote it \('001'\)",
        ),
        ("[0, 010]", r"'010' is the octal number 8 in YAML 1.1; write 10, or quote it \('010'\)"),
        ("0_10", r"'0_10' is the octal number 8 in YAML 1.1; write 10"),
        ("0x10", r"'0x10' is the hexadecimal number 16 in YAML 1.1; write 16"),
        ("-0b11", r"'-0b11' is the binary number -3 in YAML 1.1; write -3"),
        ("1_000", r"'1_000' is the number 1000 \(the '_' dropped\) in YAML 1.1; write 1000"),
        ("1:30", r"'1:30' is the base-60 number 90 in YAML 1.1; write 90"),
        ("00", r"'00' is the octal number 0 in YAML 1.1; write 0"),
        ("!!int 010", r"'010' is the octal number 8"),
    ],
)
def test_integers_that_are_not_plain_decimal_are_refused(text, message):
    with pytest.raises(ManifestError, match=r"^c.yaml, line 3: " + message):
        load_yaml(f"top:\n  ok: 1\n  value: {text}\n", name="c.yaml")


def test_a_mapping_key_is_checked_too():
    with pytest.raises(ManifestError, match=r"line 2: '010' is the octal number 8"):
        load_yaml("a: 1\n010: x\n", name="c.yaml")


def test_plain_decimal_quoted_and_other_scalars_are_read_as_before():
    data, _ = load_yaml(
        "a: [0, -0, +5, -12, 10, \"010\", '0x3', 08, 0o10, 1.5, 1.0e3, 1e3, x010, true]\n"
    )
    assert data["a"] == [0, 0, 5, -12, 10, "010", "0x3", "08", "0o10", 1.5, 1e3, 1e3, "x010", True]
    assert [type(v) for v in data["a"][:5]] == [int] * 5


@pytest.mark.parametrize(
    "path",
    [ROOT / "schemas" / "check-config.yaml", *sorted((ROOT / "sample_fems").rglob("*.yaml"))],
    ids=lambda p: str(p.relative_to(ROOT)),
)
def test_the_repository_yaml_read_through_the_loader_still_loads(path):
    assert load_yaml(path)[0]


def test_a_dispersed_manifest_names_file_and_line_of_an_octal_id(tmp_path):
    p = _manifest(tmp_path, "{ids: [001, 010, 0x3]}")
    with pytest.raises(ManifestError, match=r"m.yaml, line 2: '001' is the octal number 1"):
        load_manifest(p)
    p = _manifest(tmp_path, "{range: [0, 010]}")
    with pytest.raises(
        ManifestError, match=r"m.yaml, line 2: '010' is the octal number 8.*write 10"
    ):
        load_manifest(p)


def test_a_check_configuration_refuses_an_octal_count_with_its_line():
    with pytest.raises(ManifestError, match=r"<config>, line 3: '010' is the octal number 8"):
        load_config("version: 1\nmodes:\n  max_rigid_modes: 010\n")
    assert load_config("version: 1\nmodes:\n  max_rigid_modes: 10\n").modes["max_rigid_modes"] == 10


def test_build_of_an_octal_id_exits_2_without_a_traceback(tmp_path):
    p = _manifest(tmp_path, "{ids: [1, 010]}")
    r = CliRunner().invoke(main, ["build", str(p), "-o", str(tmp_path / "out")])
    assert r.exit_code == 2, r.output
    assert "line 2: '010' is the octal number 8" in r.output and "Traceback" not in r.output
    assert not (tmp_path / "out").exists()


# ------------------------------------------------------ the one id rule
@pytest.mark.parametrize(
    ("value", "expected"),
    [
        (7, 7),
        (-1, -1),
        ("7", 7),
        ("-1", -1),
        ("0", 0),
        ("-0", 0),
        ("007", "007"),
        ("00", "00"),
        ("-01", "-01"),
        ("mc0012", "mc0012"),
        ("1.5", "1.5"),
        ("7x", "7x"),
    ],
)
def test_an_id_is_an_integer_exactly_when_its_text_is_canonical_decimal(value, expected):
    got = dispersion_id(value)
    assert got == expected and type(got) is type(expected)


@pytest.mark.parametrize("value", [True, 1.0, "a b", "+3", "", "d/1", None])
def test_what_is_no_dispersion_id(value):
    with pytest.raises(SelectionError, match="expected a dispersion id"):
        dispersion_id(value)


def test_ids_list_file_and_nominal_follow_one_rule(tmp_path):
    listed = load_manifest(
        _manifest(tmp_path, '{ids: ["007", "-1", "12", 5, mc1], nominal: "007"}')
    )
    assert listed.dispersions.ids == ("007", -1, 12, 5, "mc1")
    assert listed.dispersions.nominal == "007"
    filed = load_manifest(_manifest(tmp_path, "{file: ids.txt}", **{"ids.txt": "007\n-1\n12\n"}))
    assert filed.dispersions.ids == ("007", -1, 12)
    ranged = load_manifest(_manifest(tmp_path, "{range: [-1, 1], nominal: '-1'}"))
    assert ranged.dispersions.ids == (-1, 0, 1) and ranged.dispersions.nominal == -1


def test_a_quoted_zero_padded_id_finds_its_own_folder(tmp_path):
    (tmp_path / "d007").mkdir()
    (tmp_path / "d007" / "t.f06").write_text("")
    man = load_manifest(_manifest(tmp_path, '{ids: ["007"]}', source="d{dispersion}/t.f06"))
    one = man.for_dispersion("007")
    assert one.models[0].source == (tmp_path / "d007" / "t.f06").absolute()
    assert one.dispersion == "007" and man.dispersions.table_name("007") == "007.h5"


def test_for_dispersion_reads_an_id_given_as_text_by_the_rule(tmp_path):
    man = load_manifest(_manifest(tmp_path, "{ids: [7, -1, '007']}"))
    assert man.for_dispersion("7").dispersion == 7
    assert man.for_dispersion("-1").dispersion == -1
    assert man.for_dispersion("007").dispersion == "007"
    with pytest.raises(
        ManifestError, match="line 2: dispersions: '07' is not one of the set's ids"
    ):
        man.for_dispersion("07")
    with pytest.raises(ManifestError, match="line 2: dispersions: expected a dispersion id"):
        man.for_dispersion("a b")


def test_an_id_file_names_its_line_of_a_bad_id(tmp_path):
    f = tmp_path / "ids.txt"
    f.write_text("1\n# c\n a b \n")
    with pytest.raises(
        ManifestError, match=r"ids.txt, line 3: one id a line: expected a dispersion id"
    ):
        read_dispersion_ids(f)


# ------------------------------------------------------------ set size
def test_a_huge_range_is_a_manifest_error_with_its_count(tmp_path):
    p = _manifest(tmp_path, "{range: [0, 100000000000]}")
    with pytest.raises(
        ManifestError,
        match=r"m.yaml, line 2: dispersions.range: 100000000001 dispersion ids, "
        r"more than a set may hold \(1000000\)",
    ):
        load_manifest(p)
    r = CliRunner().invoke(main, ["build", str(p), "-o", str(tmp_path / "out")])
    assert r.exit_code == 2 and "100000000001 dispersion ids" in r.output, r.output


def test_the_limit_itself_is_accepted(tmp_path):
    man = load_manifest(_manifest(tmp_path, "{range: [1, 1000000]}"))
    assert len(man.dispersions.ids) == ids.MAX_DISPERSIONS == 1_000_000


def test_an_id_file_over_the_limit_names_the_line_and_the_count(tmp_path):
    f = tmp_path / "ids.txt"
    f.write_text("# a comment\n" + "".join(f"{i}\n" for i in range(ids.MAX_DISPERSIONS + 2)))
    with pytest.raises(
        ManifestError,
        match=r"ids.txt, line 1000002: 1000002 dispersion ids, more than a set may hold "
        r"\(1000000\); the first one over is on this line",
    ):
        read_dispersion_ids(f)


def test_an_ids_list_over_the_limit_names_its_line(tmp_path, monkeypatch):
    monkeypatch.setattr(manifest, "MAX_DISPERSIONS", 3)
    with pytest.raises(
        ManifestError,
        match=r"line 2: dispersions.ids: 4 dispersion ids, more than a set may hold \(3\)",
    ):
        load_manifest(_manifest(tmp_path, "{ids: [1, 2, 3, 4]}"))
    assert len(load_manifest(_manifest(tmp_path, "{ids: [1, 2, 3]}")).dispersions.ids) == 3


# ----------------------------------------------- templates, every id up front
@pytest.mark.parametrize("key", ["source", "eigenvalues", "geometry"])
def test_a_path_template_that_does_not_fit_a_later_id_is_a_manifest_error(tmp_path, key):
    (tmp_path / "x.f06").write_text("")
    p = tmp_path / "m.yaml"
    extra = "" if key == "source" else f', {key}: "d{{dispersion:03d}}/t.f06"'
    source = "d{dispersion:03d}/t.f06" if key == "source" else "x.f06"
    p.write_text(
        "dispersions: {ids: [1, 2, mc0012, mc0013]}\n"
        "models:\n"
        "  - {name: a, time: 0.0, source: x.f06}\n"
        f'  - {{name: b, time: 1.0, source: "{source}"{extra}}}\n'
        "gridpoints: [101]\n"
    )
    with pytest.raises(
        ManifestError,
        match=rf"m.yaml, line 4: models\[1\].{key}: expected a path with \{{dispersion\}} "
        r"\(and a format spec fitting the id 'mc0012'\), found 'd\{dispersion:03d\}/t.f06': "
        r"a format spec that does not fit dispersion 'mc0012' \(a str\)",
    ):
        load_manifest(p)


def test_templates_are_checked_for_formatting_only_not_for_files(tmp_path):
    for d in (1, 3):
        (tmp_path / f"d{d:03d}.f06").write_text("")
    man = load_manifest(_manifest(tmp_path, "{range: [1, 3]}", source="d{dispersion:03d}.f06"))
    assert man.dispersions.ids == (1, 2, 3)
    with pytest.raises(ManifestError, match=r"found no file at .*d002.f06"):
        man.for_dispersion(2)
    assert man.for_dispersion(3).models[0].source.name == "d003.f06"


@pytest.mark.parametrize(
    ("source", "message"),
    [
        ("d{dispersion[0]}.f06", r"unknown field \{dispersion\[0\]\}"),
        ("d{dispersion.real}.f06", r"unknown field \{dispersion.real\}"),
        ("d{dispersion:{dispersion[0]}}.f06", r"fitting the id 1\)"),
    ],
)
def test_a_field_that_indexes_into_the_id_is_a_manifest_error(tmp_path, source, message):
    with pytest.raises(ManifestError, match=r"line 4: models\[0\].source: .*" + message):
        load_manifest(_manifest(tmp_path, "{ids: [1, a]}", source=source))


def test_a_dispersion_expands_without_reading_the_id_list_again(tmp_path):
    p = _manifest(tmp_path, "{file: ids.txt}", **{"ids.txt": "4\n5\n"})
    man = load_manifest(p)
    (tmp_path / "ids.txt").unlink()
    one = man.for_dispersion(5)
    assert one.dispersion == 5 and one.dispersions is man.dispersions
