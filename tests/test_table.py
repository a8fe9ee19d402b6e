"""Lookup-table file: round trip, schema conformance, versions, corruption, atomic writes."""

from __future__ import annotations

import dataclasses
import hashlib
import json
import os
import re

import h5py
import numpy as np
import pytest

from lsqi_prep.errors import TableError
from lsqi_prep.gsvd import factor_checks, gsvd_factors
from lsqi_prep.table import (
    TableContent,
    TableModel,
    TableTransition,
    read_table,
    validate_table,
    write_table,
    writer,
)
from lsqi_prep.table.layout import get_field
from lsqi_prep.table.schema import load_schema

MANIFEST = "# manifest\nmodels:\n  - name: liftoff  # départ\n"


def set_factors(model: TableModel) -> None:
    """Give ``model`` the GSVD factors and checks of its shapes (what a build stores)."""
    for name, w in (("displacement", model.omega), ("velocity", np.ones(len(model.omega)))):
        f = gsvd_factors(model.shapes, w)
        setattr(model, name, {"U": f.U, "c": f.c, "s": f.s, "X": f.X, "V": f.V, "w": f.w})
        model.checks[name] = f.checks.to_table()


def make_model(rng, name, time, k, *, geometry=True, subcase=1, transfer=False) -> TableModel:
    dofs = np.array([(10, 1), (10, 2), (10, 3), (20, 1), (20, 2), (30, 1), (30, 3)], np.int64)
    m = len(dofs)
    point_ids = np.array([10, 20, 30], np.int64)
    omega = np.concatenate([[0.0], np.sort(rng.random(k - 1)) * 50 + 1])
    coords = rng.standard_normal((3, 3)) if geometry else np.full((3, 3), np.nan)
    gmass = rng.random(k)
    gmass[1] = np.nan
    model = TableModel(
        name=name,
        time=time,
        label=f"{name} label, 60 % propellant",
        dofs=dofs,
        point_ids=point_ids,
        coordinates=coords,
        shapes=rng.standard_normal((m, k)),
        mode_ids=np.arange(1, k + 1, dtype=np.int64) * 7,
        eigenvalues=omega**2 - 1e-9,
        omega=omega,
        frequencies_hz=omega / (2 * np.pi),
        generalized_mass=gmass,
        displacement={},
        velocity={},
        checks={},
        provenance={
            "source_path": f"models/{name}.f06",
            "source_sha256": "ab" * 32,
            "source_format": "f06",
            "subcase": subcase,
            "normalization": "mass",
            "geometry_path": "models/vehicle.bdf" if geometry else None,
            "build_info": {"rigid_modes": [1], "rows": int(m)},
        },
        rigid=(omega == 0).astype(np.uint8),
        transfer_dofs=np.array([(40, 2), (40, 3)], np.int64) if transfer else None,
        transfer_shapes=rng.standard_normal((2, k)) if transfer else None,
    )
    set_factors(model)
    return model


def make_content(seed=0, **kw) -> TableContent:
    rng = np.random.default_rng(seed)
    models = [
        make_model(rng, "liftoff", 0.0, 3, transfer=True),
        make_model(rng, "maxq", 62.5, 4, geometry=False, subcase=None),
        make_model(rng, "BECO", 140.25, 2),
    ]
    transitions = [
        TableTransition("liftoff", "maxq", 1.0, 1.0),
        TableTransition("maxq", "BECO", 0.75, 0.5),
    ]
    args = {
        "models": models,
        "transitions": transitions,
        "build_parameters": {"selection": {"rows": 7, "method": "dopt"}, "rho": [1, 0.75]},
        "manifest_text": MANIFEST,
        "tool_version": "0.1.0",
        "created_utc": "2024-05-01T12:00:00Z",
        "length_scale": 2.5,
    }
    args.update(kw)
    return TableContent(**args)


def assert_same(a, b, where="content"):
    """Exact equality of plain data: same types, bit-equal arrays (NaN where NaN)."""
    if dataclasses.is_dataclass(a):
        assert type(a) is type(b), where
        for f in dataclasses.fields(a):
            assert_same(getattr(a, f.name), getattr(b, f.name), f"{where}.{f.name}")
    elif isinstance(a, dict):
        assert isinstance(b, dict) and a.keys() == b.keys(), where
        for k in a:
            assert_same(a[k], b[k], f"{where}.{k}")
    elif isinstance(a, list):
        assert isinstance(b, list) and len(a) == len(b), where
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            assert_same(x, y, f"{where}[{i}]")
    elif isinstance(a, np.ndarray):
        assert isinstance(b, np.ndarray), where
        assert b.dtype == a.dtype and b.shape == a.shape, where
        assert np.array_equal(a, b, equal_nan=a.dtype.kind == "f"), where
    else:
        assert type(a) is type(b) and a == b, f"{where}: {a!r} != {b!r}"


@pytest.fixture
def written(tmp_path):
    content = make_content()
    path = write_table(tmp_path / "t.h5", content)
    return path, content


# ---------------------------------------------------------------- round trip and layout


def test_round_trip_is_exact(written):
    path, content = written
    back = read_table(path)
    assert_same(content, back)
    assert [m.name for m in back.models] == ["liftoff", "maxq", "BECO"]  # not alphabetical
    assert back.models[1].provenance["subcase"] is None


def test_round_trip_without_compression_empty_manifest_and_no_transitions(tmp_path):
    content = make_content(seed=3, transitions=[], manifest_text="")
    path = write_table(tmp_path / "t.h5", content, compress=False)
    assert_same(content, read_table(path))
    assert validate_table(path) == []


def test_writer_fills_creation_time_in_utc(tmp_path):
    path = write_table(tmp_path / "t.h5", make_content(created_utc=None))
    stamp = read_table(path).created_utc
    assert re.fullmatch(r"\d{4}-\d\d-\d\dT\d\d:\d\d:\d\dZ", stamp), stamp


def _expected_members(schema, content):
    """Every (kind, path) the schema asks for, expanded by hand for this content."""
    names = [m.name for m in content.models]
    out = set()
    for g in schema.groups:
        paths = [g.path]
        for ph in g.placeholders:
            spec = schema.placeholders[ph]
            values = names if spec.source else spec.values
            paths = [p.replace("{" + ph + "}", v) for p in paths for v in values]
        for p in paths:
            if p != "/":
                out.add(("group", p))
            for m in g.members:
                if m.kind == "attribute":
                    model = next((x for x in content.models if f"/{x.name}/" in p + "/"), None)
                    if not m.required and model is not None and get_field(model, m.field) is None:
                        continue  # an optional attribute without a value is not written
                    out.add(("attribute", f"{p}@{m.name}"))
                else:
                    model = next((x for x in content.models if p.endswith(f"/{x.name}")), None)
                    if not m.required and model is not None and getattr(model, m.name) is None:
                        continue  # an optional dataset without a value is not written
                    out.add(("dataset", ("" if p == "/" else p) + "/" + m.name))
    return out


def _file_members(f):
    out = {("attribute", f"/@{a}") for a in f.attrs}

    def visit(name, obj):
        kind = "group" if isinstance(obj, h5py.Group) else "dataset"
        out.add((kind, "/" + name))
        out.update(("attribute", f"/{name}@{a}") for a in obj.attrs)

    f.visititems(visit)
    return out


def test_writer_writes_exactly_what_the_schema_lists(written):
    path, content = written
    expected = _expected_members(load_schema(), content)
    with h5py.File(path, "r") as f:
        found = _file_members(f)
    assert found - expected == set(), "written but not in the schema"
    assert expected - found == set(), "in the schema but not written"
    assert ("attribute", "/models/maxq/provenance@subcase") not in found
    assert ("attribute", "/models/liftoff/provenance@subcase") in found
    assert ("dataset", "/models/liftoff/transfer_shapes") in found
    assert ("dataset", "/models/maxq/transfer_shapes") not in found


def test_model_order_and_values_stored_explicitly(written):
    path, content = written
    with h5py.File(path, "r") as f:
        assert [x.decode() for x in f["model_names"][()]] == ["liftoff", "maxq", "BECO"]
        assert f["model_times"][()].tolist() == [0.0, 62.5, 140.25]
        assert sorted(f["models"]) == ["BECO", "liftoff", "maxq"]
        assert f.attrs["format"] == b"lsqi-prep-table"
        assert f.attrs["format_version"] == b"1.1.0"
        assert f["models/maxq"].attrs["name"] == b"maxq"
        assert f["models/maxq"].attrs["time"] == 62.5
        assert f.attrs["length_scale"] == 2.5
        assert f["models/liftoff/rigid"][()].tolist() == [1, 0, 0]
        assert "transfer_dofs" in f["models/liftoff"] and "transfer_dofs" not in f["models/maxq"]
        assert json.loads(f.attrs["build_parameters"]) == content.build_parameters
        raw = f["provenance/manifest_text"][()].tobytes()
        assert raw == MANIFEST.encode("utf-8")
        assert f["provenance"].attrs["manifest_sha256"].decode() == hashlib.sha256(raw).hexdigest()
        np.testing.assert_array_equal(f["transitions/energy_retention_t"][()], [1.0, 0.5])


def _all_types(f):
    """(where, HDF5 type) of every attribute and dataset in the file."""
    out = [(f"/@{a}", f.attrs.get_id(a).get_type()) for a in f.attrs]

    def visit(name, obj):
        if isinstance(obj, h5py.Dataset):
            out.append(("/" + name, obj.id.get_type()))
        out.extend((f"/{name}@{a}", obj.attrs.get_id(a).get_type()) for a in obj.attrs)

    f.visititems(visit)
    return out


def test_only_fixed_length_ascii_strings(written):
    with h5py.File(written[0], "r") as f:
        types = _all_types(f)
    strings = [(w, t) for w, t in types if t.get_class() == h5py.h5t.STRING]
    assert len(strings) > 10
    for where, t in strings:
        assert not t.is_variable_str(), where
        assert t.get_cset() == h5py.h5t.CSET_ASCII, where
    for where, t in types:  # no variable-length type of any other kind either
        assert t.get_class() not in (h5py.h5t.VLEN, h5py.h5t.REFERENCE), where


def test_numbers_are_little_endian_64_bit_or_bytes(written):
    with h5py.File(written[0], "r") as f:
        numeric = [(w, t) for w, t in _all_types(f) if t.get_class() != h5py.h5t.STRING]
    assert len(numeric) > 20
    for where, t in numeric:
        assert t.get_class() in (h5py.h5t.FLOAT, h5py.h5t.INTEGER), where
        assert t.get_order() == h5py.h5t.ORDER_LE or t.get_size() == 1, where
        one_byte = where.endswith(("manifest_text", "/rigid"))
        assert t.get_size() == (1 if one_byte else 8), where


def test_every_dataset_chunked_with_checksum_and_allowed_filters(written):
    seen = []
    with h5py.File(written[0], "r") as f:

        def visit(name, obj):
            if isinstance(obj, h5py.Dataset):
                seen.append(name)
                assert obj.chunks is not None, name
                assert obj.fletcher32, name
                assert obj.compression in ("gzip", None), name
                assert set(obj._filters) <= {"gzip", "shuffle", "fletcher32"}, name

        f.visititems(visit)
    # root, provenance, transitions, models (each with rigid flags; one with transfer rows)
    assert len(seen) == 3 + 1 + 4 + 3 * (10 + 2 * 6) + 2


# ---------------------------------------------------------------- versions and unknown members


def test_unknown_members_are_ignored(written):
    path, content = written
    with h5py.File(path, "a") as f:
        f.create_dataset("models/maxq/damping", data=np.ones(4), chunks=True, fletcher32=True)
        f.create_group("future")
        f.attrs.create("new_root_attribute", np.bytes_("x"))
        f["models/BECO/velocity"].attrs.create("orth_W", 1.0)
    assert_same(content, read_table(path))
    findings = validate_table(path)
    assert {x.severity for x in findings} == {"info"}
    assert {x.path for x in findings} == {
        "/models/maxq/damping",
        "/future",
        "/@new_root_attribute",
        "/models/BECO/velocity@orth_W",
    }


def _set_version(path, version):
    with h5py.File(path, "a") as f:
        f.attrs.create("format_version", np.bytes_(version))


def test_later_minor_version_is_read(written):
    path, content = written
    _set_version(path, "1.7.0")
    assert_same(content, read_table(path))
    assert validate_table(path) == []


@pytest.mark.parametrize("version", ["2.0.0", "0.9.1"])
def test_other_major_version_is_refused(written, version):
    path, _ = written
    _set_version(path, version)
    pattern = rf"{re.escape(str(path))}.*format version {version} is not supported.*supports 1\.x"
    with pytest.raises(TableError, match=pattern):
        read_table(path)
    assert [x.code for x in validate_table(path)] == ["format.version"]


def test_not_a_table_is_refused(tmp_path):
    path = tmp_path / "other.h5"
    with h5py.File(path, "w") as f:
        f.attrs["format"] = np.bytes_("something-else")
    with pytest.raises(TableError, match="not a lsqi-prep-table file.*something-else"):
        read_table(path)
    text = tmp_path / "text.h5"
    text.write_text("not hdf5")
    for read in (read_table, validate_table):
        with pytest.raises(TableError, match="text.h5: cannot open as an HDF5 file"):
            read(text)
        with pytest.raises(TableError, match="nothing.h5: no such file"):
            read(tmp_path / "nothing.h5")
        with pytest.raises(TableError, match="expected a table file, found a directory"):
            read(tmp_path)


# ---------------------------------------------------------------- corruption


@pytest.mark.parametrize(
    "compress, name, filters",
    [
        (True, "shapes", ["fletcher32"]),  # float64: gzip would shrink it by under 10 %
        (True, "dofs", ["shuffle", "gzip", "fletcher32"]),
        (False, "dofs", ["fletcher32"]),
    ],
)
def test_flipped_bytes_are_detected(tmp_path, compress, name, filters):
    path = write_table(tmp_path / "t.h5", make_content(), compress=compress)
    with h5py.File(path, "r") as f:
        ds = f[f"models/maxq/{name}"]
        assert list(ds._filters) == filters
        info = ds.id.get_chunk_info(0)
    with open(path, "r+b") as fh:
        fh.seek(info.byte_offset + info.size // 2)
        byte = fh.read(1)
        fh.seek(-1, os.SEEK_CUR)
        fh.write(bytes([byte[0] ^ 0xFF]))
    with pytest.raises(TableError, match=rf"/models/maxq/{name}.*fletcher32 checksum"):
        read_table(path)
    findings = [x for x in validate_table(path) if x.severity == "error"]
    assert [(x.code, x.path) for x in findings] == [("checksum", f"/models/maxq/{name}")]


# ---------------------------------------------------------------- atomic writes


SETS = ("displacement", "velocity")


def _checks(model: TableModel) -> dict:
    """The factor checks of the model's arrays, as a build has them from factoring."""
    return {
        fs: factor_checks(model.shapes, **{n: getattr(model, fs)[n] for n in "wUcsXV"})
        for fs in ("displacement", "velocity")
    }


def test_checks_computed_already_are_judged_not_computed_again(tmp_path):
    content = make_content()
    found, again = [], []
    plain = write_table(tmp_path / "a.h5", content, warnings=found).read_bytes()
    checked = {m.name: _checks(m) for m in content.models}
    given = write_table(tmp_path / "b.h5", content, warnings=again, checked=checked)
    assert given.read_bytes() == plain and again == found
    # What is given is what is judged: a residual the factors do not have refuses the write.
    name = content.models[0].name
    checked[name]["velocity"] = dataclasses.replace(checked[name]["velocity"], a_residual=1.0)
    with pytest.raises(TableError, match=rf"not written.*/models/{name}/velocity: "):
        write_table(tmp_path / "c.h5", content, checked=checked)
    assert not (tmp_path / "c.h5").exists()


def test_checks_of_rows_the_writer_reorders_are_computed_afresh(tmp_path):
    content = make_content()
    model = content.models[0]
    checked = {model.name: _checks(model)}
    checked[model.name]["velocity"] = dataclasses.replace(
        checked[model.name]["velocity"], a_residual=1.0
    )
    order = np.arange(len(model.dofs))[::-1]  # stored ascending: the writer sorts them back
    turned = dataclasses.replace(
        model,
        dofs=model.dofs[order],
        shapes=model.shapes[order],
        **{fs: {**getattr(model, fs), "U": getattr(model, fs)["U"][order]} for fs in SETS},
    )
    content = dataclasses.replace(content, models=[turned, *content.models[1:]])
    write_table(tmp_path / "t.h5", content, checked=checked)  # the bad residual is not used
    assert validate_table(tmp_path / "t.h5") == []


def test_failed_write_leaves_nothing(tmp_path, monkeypatch):
    calls = []
    original = writer._Objects.dataset

    def failing(*args, **kw):
        calls.append(args[2])  # (objects, group id, name, ...)
        if len(calls) == 6:
            raise RuntimeError("disk full")
        return original(*args, **kw)

    monkeypatch.setattr(writer._Objects, "dataset", failing)
    with pytest.raises(RuntimeError, match="disk full"):
        write_table(tmp_path / "t.h5", make_content())
    assert len(calls) == 6
    assert list(tmp_path.iterdir()) == []


def test_failed_write_keeps_the_previous_table(tmp_path, monkeypatch):
    path = write_table(tmp_path / "t.h5", make_content(seed=1))
    before = path.read_bytes()
    bad = make_content(seed=2)
    bad.models[2].velocity["X"] = np.ones((5, 5))  # k = 2 for this model
    with pytest.raises(
        TableError,
        match=r"/models/BECO/velocity/X.*\(k, k\) with k = 2 \(from /models/BECO/shapes\), found \(5, 5\)",
    ):
        write_table(path, bad)
    assert path.read_bytes() == before
    assert [p.name for p in tmp_path.iterdir()] == ["t.h5"]


# ---------------------------------------------------------------- writer input checks


def _with_model(change):
    content = make_content()
    change(content.models[1])
    return content


@pytest.mark.parametrize(
    ("content", "message"),
    [
        (
            _with_model(lambda m: setattr(m, "shapes", np.ones((7, 5)))),
            r"/models/maxq/mode_ids.*\(k,\) with k = 5 \(from /models/maxq/shapes\), found \(4,\)",
        ),
        (_with_model(lambda m: setattr(m, "name", "max/q")), r"models\[1\].*without '/'"),
        (_with_model(lambda m: setattr(m, "name", "liftoff")), "more than once"),
        (_with_model(lambda m: setattr(m, "time", -1.0)), "flight-time order"),
        (_with_model(lambda m: setattr(m, "label", "Mach 1 ± 0.1")), "expected ASCII text"),
        (
            _with_model(lambda m: m.displacement.update(Q=np.ones(3))),
            r"'displacement.Q' is not part.*displacement holds \['U', 'V', 'X', 'c', 's', 'w'\]",
        ),
        (_with_model(lambda m: m.provenance.pop("source_sha256")), "source_sha256.*required"),
        (_with_model(lambda m: setattr(m, "dofs", m.dofs.astype(float))), "dofs.*integer"),
        (_with_model(lambda m: m.checks["velocity"].update(rank="4")), "velocity@rank.*number"),
        (make_content(transitions=[TableTransition("liftoff", "nowhere")]), "'nowhere' is not in"),
        (make_content(build_parameters={"x": float("nan")}), "build_parameters.*JSON"),
    ],
)
def test_writer_rejects_content_that_does_not_fit(tmp_path, content, message):
    with pytest.raises(TableError, match=message):
        write_table(tmp_path / "t.h5", content)
    assert list(tmp_path.iterdir()) == []


# ---------------------------------------------------------------- validator


def test_validator_accepts_a_good_table_and_takes_thresholds(written):
    path, _ = written
    assert validate_table(path) == []
    findings = validate_table(path, thresholds={"cond_a_warn": 1.0})
    assert {(x.code, x.severity) for x in findings} == {("factors.cond_a", "warning")}
    assert [x.path for x in findings] == [
        f"/models/{m}/{s}"
        for m in ("liftoff", "maxq", "BECO")
        for s in ("displacement", "velocity")
    ]
    assert [x.model for x in findings[::2]] == ["liftoff", "maxq", "BECO"]
    assert all(x.value > 1.0 and x.threshold == 1.0 for x in findings)


def _set_vlen_attribute(group, name):
    group.attrs[name] = "text"  # h5py stores a Python str as a variable-length string
    assert group.attrs.get_id(name).get_type().is_variable_str()


def _replace_dataset(f, name, data, **kw):
    del f[name]
    f.create_dataset(name, data=data, **kw)


@pytest.mark.parametrize(
    ("damage", "code", "where"),
    [
        (
            lambda f: _set_vlen_attribute(f["models/liftoff/provenance"], "source_format"),
            "string.vlen",
            "/models/liftoff/provenance@source_format",
        ),
        (
            lambda f: _replace_dataset(
                f,
                "models/maxq/omega",
                f["models/maxq/omega"][()].astype(">f8"),
                chunks=True,
                fletcher32=True,
            ),
            "dtype",
            "/models/maxq/omega",
        ),
        (
            lambda f: _replace_dataset(
                f,
                "models/maxq/omega",
                f["models/maxq/omega"][()].astype("<f4"),
                chunks=True,
                fletcher32=True,
            ),
            "dtype",
            "/models/maxq/omega",
        ),
        (
            lambda f: _replace_dataset(f, "models/maxq/omega", f["models/maxq/omega"][()]),
            "storage.checksum",
            "/models/maxq/omega",
        ),
        (
            lambda f: _replace_dataset(
                f,
                "models/maxq/omega",
                f["models/maxq/omega"][()],
                chunks=True,
                compression="lzf",
                fletcher32=True,
            ),
            "storage.filter",
            "/models/maxq/omega",
        ),
        (
            lambda f: _replace_dataset(
                f, "models/maxq/omega", np.ones(5), chunks=True, fletcher32=True
            ),
            "shape",
            "/models/maxq/omega",
        ),
        (
            lambda f: f.__delitem__("models/BECO/velocity/V"),
            "member.missing",
            "/models/BECO/velocity/V",
        ),
        (
            lambda f: f["models/BECO/velocity"].attrs.__delitem__("cs"),
            "member.missing",
            "/models/BECO/velocity@cs",
        ),
        (lambda f: f.__delitem__("transitions"), "member.missing", "/transitions"),
    ],
)
def test_validator_reports_and_reader_refuses(written, damage, code, where):
    path, _ = written
    with h5py.File(path, "a") as f:
        damage(f)
    errors = [(x.code, x.path) for x in validate_table(path) if x.severity == "error"]
    assert (code, where) in errors
    with pytest.raises(TableError, match=re.escape(where)):
        read_table(path)


def test_validator_checks_the_content(written):
    path, _ = written
    with h5py.File(path, "a") as f:
        f["provenance"].attrs.create("manifest_sha256", np.bytes_("0" * 64))
        f["models/maxq/displacement/w"][0] = 3.0
        f["model_times"][2] = 1.0
        f["models/liftoff/point_ids"][0] = 11
    found = {(x.code, x.path) for x in validate_table(path)}
    assert found == {
        ("content.derived", "/provenance@manifest_sha256"),
        ("content.weights", "/models/maxq/displacement/w"),
        ("factors.b_residual", "/models/maxq/displacement"),  # V^T diag(w) X = diag(s) fails
        ("content.order", "/model_times"),
        ("content.models", "/models/BECO@time"),  # the group's own time is still 140.25
        ("content.points", "/models/liftoff/point_ids"),
    }


# ---------------------------------------------------------------- reproducible output


def test_the_bytes_depend_on_the_content_only(tmp_path):
    """No object carries a modification time (HDF5 would stamp each with the second it was
    written): two writes a second apart are bit-identical."""
    import time

    a = write_table(tmp_path / "a.h5", make_content()).read_bytes()
    time.sleep(1.1)
    b = write_table(tmp_path / "b.h5", make_content()).read_bytes()
    assert a == b


def test_rows_are_stored_in_point_component_order(tmp_path):
    content = make_content()
    model = content.models[0]
    order = np.array([6, 0, 3, 1, 5, 2, 4])
    model.dofs = model.dofs[order]
    model.shapes = model.shapes[order]
    for fs in ("displacement", "velocity"):
        getattr(model, fs)["U"] = getattr(model, fs)["U"][order]
    back = read_table(write_table(tmp_path / "t.h5", content)).models[0]
    keys = back.dofs[:, 0] * 10 + back.dofs[:, 1]
    assert np.all(np.diff(keys) > 0)
    rows = {tuple(d): i for i, d in enumerate(model.dofs.tolist())}
    perm = [rows[tuple(d)] for d in back.dofs.tolist()]
    np.testing.assert_array_equal(back.shapes, model.shapes[perm])
    np.testing.assert_array_equal(back.velocity["U"], model.velocity["U"][perm])
    assert validate_table(tmp_path / "t.h5") == []


def test_validator_checks_rigid_modes_have_zero_omega(written):
    path, _ = written
    with h5py.File(path, "a") as f:
        f["models/liftoff/omega"][0] = 1e-3  # as sqrt of a printed round-off eigenvalue
    found = {(x.code, x.path) for x in validate_table(path) if x.severity == "error"}
    assert ("content.rigid", "/models/liftoff/rigid") in found
