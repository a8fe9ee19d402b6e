"""Table faults: every damage to a table is refused on load and reported by validate.

Four kinds, as a reliability engineer would try them: bit flips in chunk data, in metadata
(object headers, heaps, B-trees) and in chunk indexes; truncations; datasets rewritten with
valid checksums (the slips of another writer: scaled or swapped rows, a transposed X, NaN,
reordered DOFs, swapped groups); and attribute edits.  Each must be refused by
``read_table`` and ``runtime.load`` with a message naming the file and the member, and be
an error of ``validate_table``; a flip that HDF5 ignores must leave the content as it was.
"""

from __future__ import annotations

import dataclasses
import os
import re

import h5py
import numpy as np
import pytest

from lsqi_prep import runtime
from lsqi_prep.errors import TableError
from lsqi_prep.findings import errors
from lsqi_prep.gsvd import gsvd_factors
from lsqi_prep.table import read_table, validate_table, write_table

from .test_table import assert_same, make_content, set_factors


@pytest.fixture(scope="module")
def pristine(tmp_path_factory):
    path = tmp_path_factory.mktemp("pristine") / "t.h5"
    write_table(path, make_content())
    return path.read_bytes()


@pytest.fixture
def table(tmp_path, pristine):
    path = tmp_path / "t.h5"
    path.write_bytes(pristine)
    return path


def assert_refused(path, where: str, code: str | None = None) -> None:
    """read_table and runtime.load refuse ``path`` naming ``where``; validate reports it."""
    pattern = rf"{re.escape(str(path))}: .*{re.escape(where)}"
    with pytest.raises(TableError, match=pattern):
        read_table(path)
    with pytest.raises(TableError, match=pattern):
        runtime.load(path)
    try:
        found = errors(validate_table(path))
    except TableError as exc:  # too damaged to open: validate exits 2
        assert str(path) in str(exc)
        return
    assert any(where in (f.path or "") for f in found), found
    if code is not None:
        assert any(f.code == code and where in (f.path or "") for f in found), found


def _flip(path, offset: int, mask: int = 0x10) -> None:
    with open(path, "r+b") as fh:
        fh.seek(offset)
        byte = fh.read(1)
        fh.seek(offset)
        fh.write(bytes([byte[0] ^ mask]))


def _datasets(path) -> list[str]:
    names = []
    with h5py.File(path, "r") as f:
        f.visititems(lambda n, o: names.append(n) if isinstance(o, h5py.Dataset) else None)
    return names


# ---------------------------------------------------------------- bit flips


def test_a_flip_in_any_chunk_is_refused(table, pristine):
    names = _datasets(table)
    # 71 members of format 1.0, and 1.1's rigid flags (3 models) and one model's transfer rows.
    assert len(names) == 76
    # Every member of the format once: the root, provenance and transition datasets and
    # those of one model (the other models' are the same members).
    for name in [n for n in names if not n.startswith("models/") or "/maxq/" in n]:
        table.write_bytes(pristine)
        with h5py.File(table, "r") as f:
            info = f[name].id.get_chunk_info(0)
        _flip(table, info.byte_offset + info.size // 2)
        assert_refused(table, "/" + name, "checksum")


def _structures(data: bytes, signature: bytes) -> list[int]:
    out, i = [], data.find(signature)
    while i >= 0:
        out.append(i)
        i = data.find(signature, i + 1)
    return out


@pytest.mark.parametrize(
    "signature",
    [b"OHDR", b"OCHK", b"FRHP", b"FHDB", b"BTLF"],
    ids=["object header", "header continuation", "fractal heap", "heap block", "B-tree leaf"],
)
def test_a_flip_in_checksummed_metadata_is_refused(table, pristine, signature):
    """Object headers (groups, datasets, attributes) and the dense link and attribute storage
    carry HDF5 metadata checksums: any flip in them makes the object unreadable."""
    offsets = _structures(pristine, signature)
    assert offsets
    for i, offset in enumerate(offsets[:: max(1, len(offsets) // 12)]):
        table.write_bytes(pristine)
        _flip(table, offset + (5, 11, 23)[i % 3])
        with pytest.raises(TableError, match=re.escape(str(table))):
            read_table(table)
        try:
            found = errors(validate_table(table))
        except TableError:
            continue  # the root group itself: cannot be opened, validate exits 2
        assert found, (signature, offset)


def test_a_flip_in_a_chunk_index_is_refused_or_changes_nothing(table, pristine):
    """HDF5 1.8 chunk indexes (v1 B-tree nodes) carry no checksum.  A flip in the keys or
    child pointers of a node must be refused (a chunk not found, a filter marked as skipped,
    a checksum); a flip in a part HDF5 does not use must leave the content as it was."""
    reference = read_table(table)
    nodes = _structures(pristine, b"TREE")
    assert len(nodes) == 76  # one node per dataset
    refused = 0
    # After the 24-byte node header: key 0 (chunk size, filter mask, one offset per dimension
    # and one for the element), child 0's address, key 1; a byte of each field.
    for node in nodes[::10]:
        for delta in (24, 26, 28, 32, 39, 40, 47, 48, 55, 56, 63, 64, 72):
            table.write_bytes(pristine)
            _flip(table, node + delta, 0x04)
            try:
                content = read_table(table)
            except TableError:
                refused += 1
                continue
            assert_same(reference, content, f"flip at {node}+{delta}")
    assert refused > 0


def test_a_flip_in_the_superblock_is_refused(table, pristine):
    for offset in (9, 13, 30, 40):
        table.write_bytes(pristine)
        _flip(table, offset)
        with pytest.raises(TableError, match=re.escape(str(table))):
            read_table(table)


@pytest.mark.parametrize("keep", [0, 8, 100, 2048, 0.25, 0.5, 0.9, -1])
def test_a_truncated_table_is_refused(table, pristine, keep):
    n = int(len(pristine) * keep) if isinstance(keep, float) else keep % len(pristine)
    table.write_bytes(pristine[:n])
    with pytest.raises(TableError, match=re.escape(str(table))):
        read_table(table)
    with pytest.raises(TableError, match=re.escape(str(table))):
        runtime.load(table)
    try:
        assert errors(validate_table(table))
    except TableError as exc:
        assert "cannot open as an HDF5 file" in str(exc)


# ---------------------------------------------------------------- rewritten datasets


def _rewrite(f, name: str, change) -> None:
    """Replace a dataset by ``change(old)``, stored as the writer stores it (valid checksum)."""
    old = f[name][()]
    new = change(np.array(old))
    del f[name]
    f.create_dataset(name, data=new, chunks=new.shape or None, fletcher32=True)


def _swap_rows(a):
    a[[0, 1]] = a[[1, 0]]
    return a


def _set(index, value):
    def change(a):
        a[index] = value
        return a

    return change


def _swap_groups(f):
    f.move("models/liftoff", "models/tmp")
    f.move("models/BECO", "models/liftoff")
    f.move("models/tmp", "models/BECO")


def _consistent_but_stale_checks(f):
    """New shapes with factors that belong to them, but the stored checks of the old ones."""
    shapes = f["models/maxq/shapes"][()] * np.array([1.0, 1.0, 1.0, 30.0])
    _rewrite(f, "models/maxq/shapes", lambda a: shapes)
    omega = f["models/maxq/omega"][()]
    for fs, w in (("displacement", omega), ("velocity", np.ones(4))):
        g = gsvd_factors(shapes, w)
        for key, value in (("U", g.U), ("c", g.c), ("s", g.s), ("X", g.X), ("V", g.V)):
            _rewrite(f, f"models/maxq/{fs}/{key}", lambda a, v=value: v)


REWRITES = {
    "shapes scaled by 1.01": (
        lambda f: _rewrite(f, "models/maxq/shapes", lambda a: a * 1.01),
        "/models/maxq/displacement",
        "factors.a_residual",
    ),
    "two rows of shapes swapped": (
        lambda f: _rewrite(f, "models/maxq/shapes", _swap_rows),
        "/models/maxq/displacement",
        "factors.a_residual",
    ),
    "X transposed": (
        lambda f: _rewrite(f, "models/maxq/displacement/X", lambda a: a.T.copy()),
        "/models/maxq/displacement",
        "factors.a_residual",
    ),
    "U perturbed": (
        lambda f: _rewrite(f, "models/liftoff/velocity/U", lambda a: a + 1e-7 * (a == a.max())),
        "/models/liftoff/velocity",
        None,
    ),
    "c perturbed": (
        lambda f: _rewrite(f, "models/BECO/velocity/c", lambda a: a * (1 + 1e-9)),
        "/models/BECO/velocity",
        "factors.unit_circle",
    ),
    "s perturbed": (
        lambda f: _rewrite(f, "models/maxq/displacement/s", lambda a: a * (1 + 1e-9)),
        "/models/maxq/displacement",
        "factors.unit_circle",
    ),
    "V perturbed": (
        lambda f: _rewrite(f, "models/maxq/velocity/V", lambda a: a * (1 + 1e-6)),
        "/models/maxq/velocity",
        "factors.v_orthonormality",
    ),
    "NaN in shapes": (
        lambda f: _rewrite(f, "models/maxq/shapes", _set((2, 1), np.nan)),
        "/models/maxq/shapes",
        "content.nonfinite",
    ),
    "NaN in X": (
        lambda f: _rewrite(f, "models/BECO/displacement/X", _set((0, 0), np.nan)),
        "/models/BECO/displacement/X",
        "content.nonfinite",
    ),
    "infinite coordinates": (
        lambda f: _rewrite(f, "models/liftoff/coordinates", _set((0, 0), np.inf)),
        "/models/liftoff/coordinates",
        "content.nonfinite",
    ),
    "dofs reordered": (
        lambda f: _rewrite(f, "models/maxq/dofs", _swap_rows),
        "/models/maxq/dofs",
        "content.dofs",
    ),
    "a dof twice": (
        lambda f: _rewrite(f, "models/maxq/dofs", _set(1, [10, 1])),
        "/models/maxq/dofs",
        "content.dofs",
    ),
    "component 9": (
        lambda f: _rewrite(f, "models/maxq/dofs", _set((6, 1), 9)),
        "/models/maxq/dofs",
        "content.dofs",
    ),
    "a point of the dofs not listed": (
        lambda f: _rewrite(f, "models/maxq/point_ids", _set(0, 11)),
        "/models/maxq/point_ids",
        "content.points",
    ),
    "omega changed": (
        lambda f: _rewrite(f, "models/maxq/omega", lambda a: a * 1.1),
        "/models/maxq/displacement/w",
        "content.weights",
    ),
    "omega and w changed alike": (
        lambda f: [
            _rewrite(f, n, lambda a: a * 1.1)
            for n in ("models/maxq/omega", "models/maxq/displacement/w")
        ],
        "/models/maxq/displacement",
        "factors.b_residual",
    ),
    "energy retention 7": (
        lambda f: _rewrite(f, "transitions/energy_retention_v", _set(0, 7.0)),
        "/transitions/energy_retention_v",
        "content.retention",
    ),
    "energy retention negative": (
        lambda f: _rewrite(f, "transitions/energy_retention_t", _set(1, -0.1)),
        "/transitions/energy_retention_t",
        "content.retention",
    ),
    "model groups swapped": (_swap_groups, "/models/BECO@name", "content.models"),
    "model names swapped": (
        lambda f: _rewrite(f, "model_names", lambda a: a[[1, 0, 2]]),
        "/models/maxq@time",
        "content.models",
    ),
    "model times out of order": (
        lambda f: _rewrite(f, "model_times", _set(2, 1.0)),
        "/model_times",
        "content.order",
    ),
    "a model group renamed": (
        lambda f: f.move("models/maxq", "models/maxQ"),
        "/models/maxQ",
        "content.models",
    ),
    "a transition to a model not in the table": (
        lambda f: _rewrite(f, "transitions/to_model", _set(0, b"nowhere")),
        "/transitions",
        "content.transition",
    ),
    "factors rewritten to fit new shapes, stored checks stale": (
        _consistent_but_stale_checks,
        "/models/maxq/displacement@cond_A",
        "content.checks",
    ),
}


@pytest.mark.parametrize("fault", list(REWRITES))
def test_a_rewritten_dataset_with_a_valid_checksum_is_refused(table, fault):
    damage, where, code = REWRITES[fault]
    with h5py.File(table, "a") as f:
        damage(f)
    assert_refused(table, where, code)


# ---------------------------------------------------------------- attribute edits


def _attr(path, name, value):
    return lambda f: f[path].attrs.create(name, value)


ATTRIBUTES = {
    "stored cond(A) changed": (
        _attr("models/maxq/velocity", "cond_A", 1.0),
        "/models/maxq/velocity@cond_A",
        "content.checks",
    ),
    "stored rank changed": (
        _attr("models/maxq/displacement", "rank", 3.0),
        "/models/maxq/displacement@rank",
        "content.checks",
    ),
    "stored tau changed": (
        _attr("models/BECO/velocity", "tau", 1e-3),
        "/models/BECO/velocity@tau",
        "content.checks",
    ),
    "stored residual a failure": (
        _attr("models/liftoff/displacement", "resid_A", 0.5),
        "/models/liftoff/displacement@resid_A",
        "content.checks",
    ),
    "stored orthonormality NaN": (
        _attr("models/liftoff/velocity", "orth_U", np.nan),
        "/models/liftoff/velocity@orth_U",
        "content.checks",
    ),
    "a group's own name": (
        _attr("models/maxq", "name", np.bytes_("BECO")),
        "/models/maxq@name",
        "content.models",
    ),
    "a group's own time": (
        _attr("models/maxq", "time", 61.0),
        "/models/maxq@time",
        "content.models",
    ),
    "format version 2": (
        _attr("/", "format_version", np.bytes_("2.0.0")),
        "/@format_version",
        None,
    ),
    "format version text": (
        _attr("/", "format_version", np.bytes_("one")),
        "/@format_version",
        None,
    ),
    "format name": (_attr("/", "format", np.bytes_("other")), "/@format", "format.name"),
    "manifest digest": (
        _attr("provenance", "manifest_sha256", np.bytes_("0" * 64)),
        "/provenance@manifest_sha256",
        "content.derived",
    ),
    "subcase as text": (
        _attr("models/liftoff/provenance", "subcase", np.bytes_("1")),
        "/models/liftoff/provenance@subcase",
        "dtype",
    ),
    "a check as an array": (
        _attr("models/liftoff/velocity", "cs", np.zeros(2)),
        "/models/liftoff/velocity@cs",
        "shape",
    ),
    "build parameters not JSON": (
        _attr("/", "build_parameters", np.bytes_("{not json")),
        "/@build_parameters",
        "string.encoding",
    ),
    "a required attribute deleted": (
        lambda f: f["models/BECO/displacement"].attrs.__delitem__("cond_X"),
        "/models/BECO/displacement@cond_X",
        "member.missing",
    ),
}


@pytest.mark.parametrize("fault", list(ATTRIBUTES))
def test_an_attribute_edit_is_refused(table, fault):
    damage, where, code = ATTRIBUTES[fault]
    with h5py.File(table, "a") as f:
        damage(f)
    assert_refused(table, where, code)


def test_edits_that_change_no_number_are_accepted(table):
    """Free text the format does not tie to anything (a label, provenance notes) may be
    edited; the table still loads and validates, with the edit."""
    with h5py.File(table, "a") as f:
        f["models/maxq/provenance"].attrs.create("source_path", np.bytes_("elsewhere.f06"))
    assert validate_table(table) == []
    back = read_table(table)
    expected = make_content()
    expected.models[1] = dataclasses.replace(
        expected.models[1],
        provenance={**expected.models[1].provenance, "source_path": "elsewhere.f06"},
    )
    assert_same(expected, back)


def test_the_faults_leave_the_file_as_it_was(table, pristine):
    """Refusing reads nothing into the file."""
    with h5py.File(table, "a") as f:
        _rewrite(f, "models/maxq/shapes", lambda a: a * 1.01)
    before = table.read_bytes()
    with pytest.raises(TableError):
        read_table(table)
    validate_table(table)
    assert table.read_bytes() == before
    assert os.path.getsize(table) == len(before)


def test_a_large_model_is_checked_on_random_vectors_and_still_refused(tmp_path):
    """Models with m k^2 >= 1e6 get the factor identities on four random vectors on load
    (validate checks them in full); a slip in their shapes is refused all the same."""
    rng = np.random.default_rng(21)
    m, k = 2600, 20
    assert m * k**2 >= 1e6
    pts = np.arange(1, m // 2 + 1)
    omega = np.concatenate([[0.0], np.sort(rng.random(k - 1)) * 50 + 1])
    content = make_content()
    big = dataclasses.replace(
        content.models[1],
        dofs=np.array([(p, c) for p in pts for c in (1, 2)], np.int64),
        point_ids=pts,
        coordinates=np.zeros((pts.size, 3)),
        shapes=rng.standard_normal((m, k)),
        mode_ids=np.arange(1, k + 1),
        eigenvalues=omega**2,
        omega=omega,
        frequencies_hz=omega / (2 * np.pi),
        generalized_mass=np.ones(k),
        checks={},
        rigid=(omega == 0).astype(np.uint8),
    )
    set_factors(big)
    content.models[1] = big
    path = write_table(tmp_path / "t.h5", content)
    read_table(path)
    with h5py.File(path, "a") as f:
        _rewrite(f, "models/maxq/shapes", _swap_rows)
    with pytest.raises(TableError, match=r"/models/maxq/displacement: .*random vectors"):
        read_table(path)
    assert "factors.a_residual" in {f.code for f in errors(validate_table(path))}
