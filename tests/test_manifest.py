"""Manifest parsing: what it resolves, and errors that name the file, line and key."""

import textwrap

import pytest

from lsqi_prep.errors import ManifestError, ReadError
from lsqi_prep.manifest import load_manifest

HEAD = """\
format: lsqi-prep-manifest/1
models:
  - {name: b, time: 10.0, source: b.csv}
  - {name: a, time: 0.0, source: a.csv, label: liftoff}
  - {name: c, time: 20.0, source: c.csv}
"""


def _write(tmp_path, body):
    for n in "abc":
        (tmp_path / f"{n}.csv").write_text("mode,eigenvalue,point,t1\n1,1,1,1\n")
    p = tmp_path / "m.yaml"
    p.write_text(textwrap.dedent(body))
    return p


def test_resolves_models_in_time_order_and_sequential_transitions(tmp_path):
    man = load_manifest(
        _write(tmp_path, HEAD + "modes: {count: 4}\ngridpoints: {ranges: [[1, 3]], ids: [9]}\n")
    )
    assert [m.name for m in man.models] == ["a", "b", "c"]
    assert man.models[0].source == tmp_path / "a.csv"
    assert man.gridpoints.points.ids == (9,) and man.gridpoints.points.ranges == ((1, 3),)
    assert man.gridpoints.points.listed() == [9, 1, 2, 3]
    assert man.components == (2, 3)
    assert [(t.from_, t.to) for t in man.transitions] == [("a", "b"), ("b", "c")]
    assert man.modes.count == 4 and man.modes.rigid_threshold == 1e-3


def test_transition_overrides_and_lists(tmp_path):
    body = HEAD + textwrap.dedent("""\
        gridpoints: [1, 2]
        transitions:
          energy_retention: 0.9
          overrides:
            - {from: b, to: c, energy_retention: {potential: 0.3, kinetic: 0.4}}
        """)
    man = load_manifest(_write(tmp_path, body))
    rho = {(t.from_, t.to): (t.energy_retention_v, t.energy_retention_t) for t in man.transitions}
    assert rho == {("a", "b"): (0.9, 0.9), ("b", "c"): (0.3, 0.4)}
    man = load_manifest(
        _write(tmp_path, HEAD + "gridpoints: [1]\ntransitions: [{from: c, to: a}]\n")
    )
    assert [(t.from_, t.to) for t in man.transitions] == [("c", "a")]


@pytest.mark.parametrize(
    "extra, match",
    [
        ("gridpoints: [1]\nmodez: {count: 3}\n", r"m.yaml, line 7: .*unknown key 'modez'"),
        (
            "gridpoints: [1]\ngridpoints: [2]\n",
            r"line 7: key 'gridpoints' given twice in one mapping \(first on line 6\)",
        ),
        ("gridpoints: [1]\nmodes: {count: -3}\n", r"line 7: modes.count: expected a value > 0"),
        ("gridpoints: [1]\nmodes: {ids: [1], count: 2}\n", r"either 'ids' or 'count'"),
        (
            "gridpoints: {ranges: [[5, 1]]}\n",
            r"line 6: gridpoints.ranges\[0\]: expected first <= last",
        ),
        ("gridpoints: [1]\ncomponents: [2, 5]\n", r"length_scale"),
        ("gridpoints: [1]\ncomponents: [0]\n", r"expected distinct components 1..6"),
        ("gridpoints: [1]\ntransitions: [{from: a, to: z}]\n", r"expected a model name from"),
        (
            "gridpoints: [1]\ntransitions: {energy_retention: 1.5}\n",
            r"expected a fraction in \[0, 1\]",
        ),
        (
            "gridpoints: {file: missing.txt}\n",
            r"gridpoints.file: expected an existing file|cannot read",
        ),
        ("gridpoints: [1]\ntransitions: sideways\n", r"expected 'sequential', a list"),
    ],
)
def test_errors_name_line_and_key(tmp_path, extra, match):
    with pytest.raises(ManifestError, match=match):
        load_manifest(_write(tmp_path, HEAD + extra))


def test_missing_source_and_duplicate_names(tmp_path):
    body = "models:\n  - {name: a, time: 0, source: nowhere.csv}\ngridpoints: [1]\n"
    with pytest.raises(
        ManifestError, match=r"line 2: models\[0\].source: expected an existing file"
    ):
        load_manifest(_write(tmp_path, body))
    body = "models:\n  - {name: a, time: 0, source: a.csv}\n  - {name: a, time: 1, source: b.csv}\ngridpoints: [1]\n"
    with pytest.raises(ManifestError, match=r"line 3: .*model name 'a' given twice"):
        load_manifest(_write(tmp_path, body))


def test_id_file_errors_name_its_line(tmp_path):
    (tmp_path / "ids.txt").write_text("# ids\n1, 2\n3 x4\n")
    with pytest.raises(
        ReadError, match=r"ids.txt, line 3: expected a point id \(positive integer\), found 'x4'"
    ):
        load_manifest(_write(tmp_path, HEAD + "gridpoints: {file: ids.txt}\n"))


@pytest.mark.parametrize(
    "body, line",
    [
        ("models: &m [*m]\ngridpoints: [1]\n", 1),
        (
            "x: &a [1, 2, 3]\ny: &b [*a, *a, *a]\nz: [*b, *b, *b]\n"
            + HEAD.split("\n", 1)[1]
            + "gridpoints: [1]\n",
            2,
        ),
    ],
)
def test_yaml_aliases_are_refused_before_anything_expands(tmp_path, body, line):
    with pytest.raises(ManifestError, match=rf"line {line}: YAML aliases are not accepted"):
        load_manifest(_write(tmp_path, body))


def test_a_huge_range_is_kept_as_a_range(tmp_path):
    man = load_manifest(_write(tmp_path, HEAD + "gridpoints: {ranges: [[1, 100000000]]}\n"))
    assert man.gridpoints.points.ranges == ((1, 100_000_000),)
    assert man.gridpoints.reader_filter() is None  # read every point, then intersect
