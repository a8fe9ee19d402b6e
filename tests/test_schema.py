"""The table schema: loading and checking the YAML, and the generated documentation."""

from __future__ import annotations

import copy

import pytest
import yaml

from lsqi_prep.errors import TableError
from lsqi_prep.table import schema as sch


def test_committed_docs_equal_the_renderer():
    # Regenerate with: .venv/bin/python -m lsqi_prep.table
    assert sch.DOCS_PATH.read_text(encoding="utf-8") == sch.render_docs()


def test_docs_hold_every_member_and_the_runtime_guide():
    schema = sch.load_schema()
    text = sch.render_docs(schema)
    for g in schema.groups:
        assert f"## `{g.path}`" in text
        for m in g.members:
            assert f"| `{m.name}` |" in text, (g.path, m.name)
    guide = sch.GUIDE_PATH.read_text(encoding="utf-8")
    assert text.endswith(guide)
    assert "| `(m, k)` | `k x m` |" in text  # the MATLAB transposition column


def test_schema_facts():
    schema = sch.load_schema()
    assert (schema.format, schema.version, schema.version_tuple) == (
        "lsqi-prep-table",
        "1.1.0",
        (1, 1, 0),
    )
    root = {m.name: m for m in schema.group("/").attributes}
    assert root["format"].value == "lsqi-prep-table" and root["format_version"].value == "1.1.0"
    assert schema.placeholders["factor_set"].values == ("displacement", "velocity")
    fs = schema.group("/models/{model}/{factor_set}")
    assert [m.name for m in fs.datasets] == ["U", "c", "s", "X", "V", "w"]
    assert [m.name for m in fs.attributes] == [
        "orth_U",
        "orth_V",
        "cs",
        "resid_A",
        "resid_B",
        "cond_A",
        "cond_X",
        "rank",
        "tau",
    ]
    dtypes = {m.dtype for g in schema.groups for m in g.members}
    assert dtypes == {"<f8", "<i8", "|u1", "string"}


def _raw():
    return yaml.safe_load(sch.SCHEMA_PATH.read_text(encoding="utf-8"))


def _model_group(raw):
    return next(g for g in raw["groups"] if g["path"] == "/models/{model}")


def _edit(change):
    raw = copy.deepcopy(_raw())
    change(raw)
    return raw


@pytest.mark.parametrize(
    ("raw", "message"),
    [
        (
            _edit(lambda r: _model_group(r)["datasets"][0].update(dtype="<f4")),
            r"group '/models/\{model\}' datasets\[0\] \(dofs\): dtype must be one of",
        ),
        (
            _edit(lambda r: _model_group(r)["datasets"][0].update(shape=["m", "q"])),
            r"\(dofs\): shape entry 'q' is neither",
        ),
        (
            _edit(lambda r: _model_group(r)["datasets"][0].update(shape=[])),
            r"\(dofs\): attributes are scalars",
        ),
        (
            _edit(lambda r: _model_group(r)["datasets"][0].update(colour="red")),
            r"\(dofs\).*unknown keys \['colour'\]",
        ),
        (
            _edit(lambda r: _model_group(r)["datasets"][0].pop("meaning")),
            r"\(dofs\).*missing keys \['meaning'\]",
        ),
        (
            _edit(lambda r: _model_group(r)["datasets"].append(_model_group(r)["datasets"][0])),
            r"dataset 'dofs' appears more than once",
        ),
        (
            _edit(lambda r: _model_group(r).update(path="/models/{vehicle}")),
            r"unknown placeholder \{vehicle\}",
        ),
        (_edit(lambda r: r["groups"].pop(2)), r"group '/models/\{model\}'.*parent '/models'"),
        (_edit(lambda r: r.update(version="1.0")), r"version.*MAJOR.MINOR.PATCH"),
        (_edit(lambda r: r.pop("dimensions")), r"missing keys \['dimensions'\]"),
        (
            _edit(lambda r: _model_group(r)["datasets"][0].update(encoding="json")),
            r"\(dofs\): encoding must be one of",
        ),
        (
            _edit(lambda r: r["placeholders"]["model"].update(**{"from": "model_times"})),
            r"placeholder 'model'.*root string dataset",
        ),
    ],
)
def test_invalid_schema_is_refused(tmp_path, raw, message):
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(raw), encoding="utf-8")
    with pytest.raises(TableError, match=rf"bad\.yaml: .*{message}"):
        sch.load_schema(path)


def test_unreadable_schema_is_refused(tmp_path):
    with pytest.raises(TableError, match="nothing.yaml: cannot read the table schema"):
        sch.load_schema(tmp_path / "nothing.yaml")


def test_the_unedited_copy_loads(tmp_path):
    path = tmp_path / "same.yaml"
    path.write_text(yaml.safe_dump(_raw()), encoding="utf-8")
    assert sch.load_schema(path).groups == sch.load_schema().groups
