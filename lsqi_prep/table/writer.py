"""Writing a table: content checked against the schema and :mod:`.integrity`, then one file.

The writer walks the schema's groups and writes each member from the content field the schema
names.  It writes nothing that :func:`~lsqi_prep.table.validate_table` would reject: the
content's numbers get the same checks first (:func:`~lsqi_prep.table.content_findings`), and
an error there refuses the write.

The HDF5 file is built in memory and written with plain file writes, through
:func:`lsqi_prep.atomic.atomic_path` (a temporary file next to the target, renamed over it when
complete, under a lock on the target).  So the HDF5 library never writes to the disk itself:
a full disk is one clean ``OSError`` (no space left on device), not a failure deep inside
HDF5's cache.  The bytes depend only on the content: no object carries a modification time, so
two builds of one manifest with one ``created_utc`` (``build`` takes it from
``SOURCE_DATE_EPOCH``) are bit-identical.
"""

from __future__ import annotations

import dataclasses
import datetime
import io
import json
import math
from collections.abc import Iterable, Mapping
from pathlib import Path

import h5py
import numpy as np

from ..atomic import atomic_path
from ..errors import TableError
from ..findings import errors
from .integrity import content_findings, findings_message
from .layout import (
    DERIVED,
    FILL,
    MISSING,
    bind_shape,
    get_field,
    instances,
    member_path,
    model_fields,
    source_placeholder,
)
from .records import TableContent, TableModel, TableTransition
from .schema import Member, Schema, load_schema

__all__ = ["SINGLE_CHUNK_BYTES", "write_table"]

#: Datasets up to this size are stored as a single chunk.
SINGLE_CHUNK_BYTES = 4 << 20
_GZIP_LEVEL = 4


def write_table(
    path: str | Path,
    content: TableContent,
    *,
    schema: Schema | None = None,
    compress: bool = True,
    warnings: list | None = None,
    checked: Mapping | None = None,
) -> Path:
    """Write a lookup table, atomically.

    The rows of each model are stored in ascending ``(point, component)`` order: the writer
    sorts ``dofs`` and the rows of ``shapes`` and of both ``U`` with it (which leaves every
    factor identity as it was).  The table goes to a temporary file next to ``path``
    (``.<name>.<random>.tmp``), flushed to disk, then renamed over ``path``
    (:func:`lsqi_prep.atomic.atomic_path`, which also holds a lock on ``path`` meanwhile).  On
    any error or SIGINT, SIGTERM, SIGHUP the temporary file is removed and ``path`` is left as
    it was (absent, or the previous table).

    Parameters
    ----------
    path : str or Path
        Target file.
    content : TableContent
        What to write; checked against the schema (shapes, dtypes, names) and with
        :func:`~lsqi_prep.table.content_findings` (finite values, factor identities and
        thresholds) before anything is written.  ``created_utc`` None means now.
    schema : Schema, optional
        Default: the format-1 layout.
    compress : bool
        gzip + shuffle on the integer and text datasets (fletcher32 is always on).  The
        float64 datasets are stored with fletcher32 only: mode shapes and factors have
        full-precision mantissas that gzip shrinks by under 10 %, at more CPU than the rest of
        the write together, and a reader then has nothing to inflate.
    warnings : list, optional
        Receives the content's findings that are not errors (what ``validate`` would report
        as warnings), for the caller to show.
    checked : mapping, optional
        Model name -> factor set -> the :class:`~lsqi_prep.gsvd.FactorChecks` of exactly the
        arrays of that model as given (a build has them from factoring): judged as they are
        rather than computed again, for the models whose rows are already in stored order
        (reordered rows round the checks' sums differently, so those are computed afresh).

    Returns
    -------
    Path
        The target path.

    Raises
    ------
    TableError
        When the content does not fit the layout or fails a check that ``validate`` would
        report as an error; the message names the model and the field or dataset.
    OutputError
        When the file cannot be written (no space left on device, no permission, another
        process writing the same output).
    """
    schema = load_schema() if schema is None else schema
    if not isinstance(content, TableContent):
        raise TableError(f"content: expected a TableContent, found {type(content).__name__}")
    _check_content(content, schema)
    stored = [_rows_sorted(m) for m in content.models]
    checked = {
        m.name: checked[m.name]
        for m, s in zip(content.models, stored, strict=True)
        if s is m and checked is not None and m.name in checked
    }
    content = dataclasses.replace(
        content, models=stored, created_utc=content.created_utc or _now_utc()
    )
    image = _image(content, schema, compress)
    findings = content_findings(content, checked=checked)
    found = errors(findings)
    if warnings is not None:
        warnings.extend(f for f in findings if f.severity != "error")
    if found:
        raise TableError(
            f"{path}: not written, the table would fail validation: " + findings_message(found)
        )
    target = Path(path)
    with atomic_path(target) as tmp, open(tmp, "wb") as fh:
        fh.write(image)
    return target


def _now_utc() -> str:
    return datetime.datetime.now(datetime.UTC).strftime("%Y-%m-%dT%H:%M:%SZ")


def _rows_sorted(model: TableModel) -> TableModel:
    """The model with its DOF rows in ascending (point, component) order (as stored)."""
    dofs = np.asarray(model.dofs)
    if dofs.ndim != 2 or dofs.shape[1] != 2 or dofs.dtype.kind not in "iu":
        return model  # the schema checks report it
    order = np.lexsort((dofs[:, 1], dofs[:, 0]))
    if np.array_equal(order, np.arange(order.size)):
        return model
    m = order.size

    def rows(a):
        a = np.asarray(a)
        return a[order] if a.ndim >= 1 and a.shape[0] == m else a

    sets = {
        name: {**getattr(model, name), "U": rows(getattr(model, name).get("U"))}
        if isinstance(getattr(model, name), Mapping) and "U" in getattr(model, name)
        else getattr(model, name)
        for name in ("displacement", "velocity")
    }
    return dataclasses.replace(model, dofs=dofs[order], shapes=rows(model.shapes), **sets)


def _check_content(content: TableContent, schema: Schema) -> None:
    names = []
    leaves = model_fields(schema)
    previous = -math.inf
    for i, model in enumerate(content.models):
        if not isinstance(model, TableModel):
            raise TableError(f"models[{i}]: expected a TableModel, found {type(model).__name__}")
        where = f"models[{i}] ({model.name!r})"
        name = model.name
        if (
            not isinstance(name, str)
            or not name
            or "/" in name
            or name in (".", "..")
            or not name.isascii()
            or len(name) > 255
        ):
            raise TableError(
                f"{where}: name must be a non-empty ASCII string of at most 255 "
                "characters without '/', other than '.' and '..'"
            )
        if name in names:
            raise TableError(f"{where}: name appears more than once")
        names.append(name)
        try:
            time = float(model.time)
        except (TypeError, ValueError):
            raise TableError(f"{where}: time must be a number, found {model.time!r}") from None
        if not math.isfinite(time) or time < previous:
            raise TableError(
                f"{where}: models must be in flight-time order with finite times; "
                f"time {model.time!r} follows {previous!r}"
            )
        previous = time
        for top, value in vars(model).items():
            if isinstance(value, Mapping):
                for leaf in _leaves(value, top, leaves):
                    if leaf not in leaves:
                        parent = leaf.rsplit(".", 1)[0] + "."
                        known = sorted(x[len(parent) :] for x in leaves if x.startswith(parent))
                        raise TableError(
                            f"{where}: field {leaf!r} is not part of the table "
                            f"format; {parent[:-1]} holds {known}"
                        )
    for i, t in enumerate(content.transitions):
        if not isinstance(t, TableTransition):
            raise TableError(
                f"transitions[{i}]: expected a TableTransition, found {type(t).__name__}"
            )
        for end in (t.from_, t.to):
            if end not in names:
                raise TableError(
                    f"transitions[{i}]: model {end!r} is not in the table (models: {names})"
                )


def _leaves(d: Mapping, prefix: str, known: set[str]) -> Iterable[str]:
    """Paths of the values in nested dicts, not descending into a known field (a JSON value)."""
    for key, value in d.items():
        path = f"{prefix}.{key}"
        if isinstance(value, Mapping) and path not in known:
            yield from _leaves(value, path, known)
        else:
            yield path


# ---------------------------------------------------------------- the HDF5 image


def _image(content: TableContent, schema: Schema, compress: bool) -> bytes:
    """The table file's bytes, built in memory with HDF5 1.8 objects and no timestamps."""
    buf = io.BytesIO()
    fapl = h5py.h5p.create(h5py.h5p.FILE_ACCESS)
    fapl.set_libver_bounds(h5py.h5f.LIBVER_V18, h5py.h5f.LIBVER_V18)
    fapl.set_fclose_degree(h5py.h5f.CLOSE_STRONG)
    fapl.set_fileobj_driver(h5py.h5fd.fileobj_driver, buf)
    fcpl = h5py.h5p.create(h5py.h5p.FILE_CREATE)
    fcpl.set_obj_track_times(False)  # the root group's header; _Objects does the others
    fid = h5py.h5f.create(f"table-{id(buf)}".encode(), h5py.h5f.ACC_TRUNC, fcpl=fcpl, fapl=fapl)
    with h5py.File(fid) as f:
        _write_all(_Objects(f, compress), content, schema)
    return buf.getvalue()


class _Objects:
    """One image's HDF5 objects and the property lists, types and dataspaces they are made
    with.  A table has some twenty datasets and thirty attributes a model, of a handful of
    types and shapes: each list, type and dataspace is made once here (HDF5 copies them into
    every object it creates) and the groups made so far are remembered, which halves the
    image's cost against making them per object through h5py's high-level calls."""

    def __init__(self, f: h5py.File, compress: bool):
        self.f, self.compress = f, compress
        self.gcpl = h5py.h5p.create(h5py.h5p.GROUP_CREATE)
        self.gcpl.set_obj_track_times(False)
        self.groups = {"/"}
        self._dcpl: dict = {}
        self._types: dict = {}
        self._spaces: dict = {}

    def group(self, path: str) -> h5py.h5g.GroupID:
        """The group at ``path``, opened or created untimed (parents first, as the schema
        lists them).  The caller closes it before it opens the next object."""
        if path in self.groups:
            return h5py.h5g.open(self.f.id, path.encode("ascii"))
        parent, name = path.rsplit("/", 1)
        pid = h5py.h5g.open(self.f.id, (parent or "/").encode("ascii"))
        try:
            gid = h5py.h5g.create(pid, name.encode("ascii"), gcpl=self.gcpl)
        finally:
            pid.close()
        self.groups.add(path)
        return gid

    def space(self, shape: tuple) -> h5py.h5s.SpaceID:
        space = self._spaces.get(shape)
        if space is None:
            if shape == ():
                space = h5py.h5s.create(h5py.h5s.SCALAR)
            else:
                space = h5py.h5s.create_simple(shape)
            self._spaces[shape] = space
        return space

    def type(self, dtype: np.dtype, logical: int) -> h5py.h5t.TypeID:
        key = (dtype.str, logical)
        tid = self._types.get(key)
        if tid is None:
            tid = self._types[key] = h5py.h5t.py_create(dtype, logical=logical)
        return tid

    def attribute(self, gid: h5py.h5g.GroupID, name: str, arr: np.ndarray) -> None:
        """Write an attribute through an id closed here, at once (see :func:`_write_all`)."""
        tid = self.type(arr.dtype, 0)
        aid = h5py.h5a.create(gid, name.encode("ascii"), tid, self.space(arr.shape))
        try:
            aid.write(np.ascontiguousarray(arr))
        finally:
            aid.close()

    def dataset(self, gid: h5py.h5g.GroupID, name: str, arr: np.ndarray, fill) -> None:
        # Every dataset is chunked, because fletcher32 (and the filters) exist only for
        # chunked layout; a small dataset is one chunk covering all of it.  The fill value is
        # one no data can take, so that a chunk HDF5 cannot find shows (layout.FILL).
        if arr.size and arr.nbytes <= SINGLE_CHUNK_BYTES and arr.dtype.kind in "iuf":
            self._single_chunk(gid, name, arr, fill)
            return
        # Text, empty and large datasets: h5py's choices (its chunk guess for the latter two).
        opts = {"compression": "gzip", "compression_opts": _GZIP_LEVEL, "shuffle": True}
        ds = h5py.Group(gid).create_dataset(
            name,
            data=arr,
            chunks=arr.shape if arr.size and arr.nbytes <= SINGLE_CHUNK_BYTES else True,
            fletcher32=True,
            fillvalue=fill,
            track_times=False,
            **(opts if self.compress and arr.dtype.kind != "f" else {}),
        )
        ds.id.close()

    def _single_chunk(self, gid, name: str, arr: np.ndarray, fill) -> None:
        """A numeric dataset of one chunk, through HDF5's own calls: the objects and the
        bytes ``create_dataset`` makes with the options above, without its argument
        handling."""
        gzip = self.compress and arr.dtype.kind != "f"
        key = (arr.dtype.str, gzip)
        dcpl = self._dcpl.get(key)
        if dcpl is None:
            dcpl = h5py.h5p.create(h5py.h5p.DATASET_CREATE)
            dcpl.set_chunk(arr.shape)
            if gzip:
                dcpl.set_shuffle()
                dcpl.set_deflate(_GZIP_LEVEL)
            dcpl.set_fletcher32()
            dcpl.set_fill_value(np.array(fill))
            dcpl.set_obj_track_times(False)
            self._dcpl[key] = dcpl
        else:
            dcpl.set_chunk(arr.shape)  # the filters and the fill value stay as set
        tid = self.type(arr.dtype, 1)
        dsid = h5py.h5d.create(gid, name.encode("ascii"), tid, self.space(arr.shape), dcpl=dcpl)
        try:
            dsid.write(h5py.h5s.ALL, h5py.h5s.ALL, arr)
        finally:
            dsid.close()


def _write_all(objects: _Objects, content: TableContent, schema: Schema) -> None:
    # Every HDF5 object is closed explicitly before the next one is made.  Where objects are
    # left to the garbage collector, something else holding a Python reference for a moment
    # (a profiler sampling stack frames, as Dask workers run) delays a close, and the order in
    # which objects get file space, hence the bytes of the file, changes.
    src = source_placeholder(schema)
    models = {m.name: m for m in content.models}
    scopes: dict = {}
    for g in schema.groups:
        for path, subst in instances(schema, g, list(models)):
            ctx = models[subst[src]] if src in subst else content
            dims = scopes.setdefault(subst.get(src), {})
            gid = objects.group(path)
            try:
                _write_members(objects, gid, g, path, ctx, subst, content, dims)
            finally:
                gid.close()


def _write_members(objects: _Objects, gid, g, path, ctx, subst, content, dims) -> None:
    """The members of one schema group instance ``path`` into the open group ``gid``."""
    for m in g.members:
        value = _writer_value(m, ctx, subst, content)
        where = member_path(path, m)
        if value is None or value is MISSING:
            if m.required:
                field = m.field.format(**subst)
                raise TableError(f"{where}: required, but the content has no value (field {field})")
            continue
        arr = _to_array(m, value, where)
        problem = bind_shape(m.shape, arr.shape, dims, where)
        if problem:
            raise TableError(f"{where}: {problem}")
        if m.kind == "attribute":
            objects.attribute(gid, m.name, arr)
        else:
            objects.dataset(gid, m.name, arr, FILL[m.dtype])


def _writer_value(m: Member, ctx, subst: dict, content: TableContent):
    if m.value is not None:
        return m.value
    if m.derived is not None:
        if m.derived not in DERIVED:
            raise TableError(
                f"schema: member {m.name!r} is derived from {m.derived!r}, which "
                f"the writer does not know ({sorted(DERIVED)})"
            )
        return DERIVED[m.derived](content)
    field = m.field.format(**subst)
    if "[]." in field:
        items, rest = field.split("[].", 1)
        return [get_field(x, rest) for x in get_field(ctx, items)]
    return get_field(ctx, field)


def _ascii(text, where: str) -> bytes:
    if not isinstance(text, str):
        raise TableError(f"{where}: expected a string, found {type(text).__name__}")
    try:
        return text.encode("ascii")
    except UnicodeEncodeError:
        raise TableError(f"{where}: expected ASCII text, found {text!r}") from None


def _to_array(m: Member, value, where: str) -> np.ndarray:
    """Convert a content value to the exact array the file stores."""
    if m.encoding == "json":
        try:
            value = json.dumps(value, sort_keys=True, allow_nan=False)
        except (TypeError, ValueError) as exc:
            raise TableError(f"{where}: expected JSON-serializable data: {exc}") from None
    if m.encoding == "utf-8":
        if not isinstance(value, str):
            raise TableError(f"{where}: expected a string, found {type(value).__name__}")
        return np.frombuffer(value.encode("utf-8"), dtype="|u1").copy()
    if m.dtype == "string":
        if m.kind == "attribute":
            b = _ascii(value, where)
            return np.array(b, dtype=f"S{max(1, len(b))}")
        items = [_ascii(v, where) for v in value]
        return np.array(items, dtype=f"S{max([1, *map(len, items)])}").reshape(len(items))
    if m.kind == "attribute":
        if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
            raise TableError(f"{where}: expected a number, found {value!r}")
        if m.dtype == "<i8" and int(value) != value:
            raise TableError(f"{where}: expected an integer, found {value!r}")
        return np.array(int(value) if m.dtype == "<i8" else float(value), dtype=m.dtype)
    arr = np.asarray(value)
    kinds = "iu" if m.dtype == "<i8" else "iuf"
    if arr.dtype.kind not in kinds:
        raise TableError(
            f"{where}: expected {'integer' if kinds == 'iu' else 'real'} numbers, "
            f"found dtype {arr.dtype}"
        )
    return np.ascontiguousarray(arr, dtype=m.dtype)
