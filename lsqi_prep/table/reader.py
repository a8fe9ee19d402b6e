"""Reading a table: one walk over the file against the schema, then the content checks.

:class:`Walk` visits every member the schema lists, checks its type, shape and storage (chunked,
fletcher32, only the allowed filters, an intact chunk index), reads it in full (so HDF5 verifies
every checksum) and records a :class:`~lsqi_prep.findings.Finding` for anything wrong, including
metadata that HDF5 cannot read (a damaged object header fails its own checksum).  It never
raises on a damaged file.  :func:`read_table` then applies
:func:`~lsqi_prep.table.content_findings` with probes (what is cheap and decisive) and refuses
the file on any error, naming the file and the dataset.
"""

from __future__ import annotations

import itertools
import json
import math
from pathlib import Path

import h5py
import numpy as np

from ..errors import TableError
from ..findings import ERROR, INFO, Finding, errors
from .integrity import LOAD_PROBES, content_findings, findings_message
from .layout import (
    DERIVED,
    FORMAT_ATTR,
    MISSING,
    VERSION_ATTR,
    bind_shape,
    holds_fill,
    instances,
    member_path,
    put_field,
    source_placeholder,
)
from .records import TableContent, TableModel, TableTransition
from .schema import Member, Schema, load_schema, parse_version

__all__ = ["Walk", "open_table", "read_table"]

_ALLOWED_FILTERS = {h5py.h5z.FILTER_SHUFFLE, h5py.h5z.FILTER_DEFLATE, h5py.h5z.FILTER_FLETCHER32}
#: What h5py raises for a damaged file (a metadata checksum, a broken link or chunk index).
_HDF5_ERRORS = (OSError, KeyError, RuntimeError, ValueError, TypeError)
#: From this format version on, dofs are stored in ascending (point, component) order.
_SORTED_ROWS_SINCE = (1, 1, 0)


def _damaged(exc: BaseException) -> str:
    text = str(exc).strip("'\"") or type(exc).__name__
    return f"cannot be read: the file's metadata is damaged or inconsistent (HDF5: {text})"


class Walk:
    """One pass over an open file against the schema: findings, and the values it could read.

    Call :meth:`run` once; then :attr:`findings` lists every problem and, when none is an
    error, :meth:`content` assembles the table content.
    """

    def __init__(self, f: h5py.File, schema: Schema):
        self.f, self.schema = f, schema
        self.findings: list[Finding] = []
        self.version: tuple[int, int, int] | None = None
        self.root: dict = {}
        self.models: dict[str, dict] = {}
        self.values: dict[str, object] = {}
        self.derived: dict[str, tuple[str, object]] = {}

    def add(self, code: str, severity: str, path: str, message: str) -> None:
        self.findings.append(Finding(code, severity, message, path=path))

    @property
    def sorted_rows(self) -> bool:
        """Whether this file's version stores dofs sorted (format 1.1 and later)."""
        return self.version is not None and self.version >= _SORTED_ROWS_SINCE

    def run(self) -> None:
        try:
            if not self._identity():
                return
        except _HDF5_ERRORS as exc:
            self.add("metadata", ERROR, "/", f"the root group {_damaged(exc)}")
            return
        src = source_placeholder(self.schema)
        names: list[str] = []
        scopes: dict = {}
        known: dict[str, set] = {}
        for g in self.schema.groups:
            if src in g.placeholders and not names:
                names = self._model_names(src)
                if names is None:
                    break
            for path, subst in instances(self.schema, g, names):
                parent = path.rsplit("/", 1)[0] or "/"
                if path != "/":
                    known.setdefault(parent, set()).add(path.rsplit("/", 1)[1])
                known.setdefault(path, set()).update(m.name for m in g.datasets)
                known.setdefault(path + "@", set()).update(m.name for m in g.attributes)
                try:
                    obj = _get(self.f, path)
                except _HDF5_ERRORS as exc:
                    self.add("metadata", ERROR, path, f"group {path} {_damaged(exc)}")
                    continue
                if not isinstance(obj, h5py.Group):
                    if any(m.required for m in g.members) or obj is not None:
                        found = "nothing" if obj is None else "a dataset"
                        self.add("member.missing", ERROR, path, f"expected a group, found {found}")
                    continue
                dims = scopes.setdefault(subst.get(src), {})
                for m in g.members:
                    where = member_path(path, m)
                    try:
                        value = self._member(obj, path, m, dims)
                    except _HDF5_ERRORS as exc:
                        self.add("metadata", ERROR, where, f"{where} {_damaged(exc)}")
                        continue
                    if value is MISSING:
                        continue
                    self._keep(m, where, subst, src, value)
        self._unknown(known)
        if names:
            self._model_identity(names)

    def _keep(self, m: Member, where: str, subst: dict, src: str, value) -> None:
        self.values[where] = value
        if m.derived is not None:
            self.derived[where] = (m.derived, value)
        if m.field is None:
            return
        field = m.field.format(**subst)
        if src in subst:
            put_field(self.models.setdefault(subst[src], {}), field, value)
        elif "[]." in field:
            items, rest = field.split("[].", 1)
            if isinstance(value, np.ndarray):
                value = value.tolist()  # Python floats, as the content holds them
            rows = self.root.setdefault(items, [])
            rows.extend({} for _ in range(len(value) - len(rows)))
            for row, v in zip(rows, value, strict=False):
                put_field(row, rest, v)
        else:
            put_field(self.root, field, value)

    def _identity(self) -> bool:
        """Check the format name and version; False when the rest cannot be interpreted."""
        attrs = self.f.attrs
        fmt = attrs.get(FORMAT_ATTR)
        fmt = fmt.decode("ascii", "replace") if isinstance(fmt, bytes) else fmt
        if fmt != self.schema.format:
            self.add(
                "format.name",
                ERROR,
                f"/@{FORMAT_ATTR}",
                f"not a {self.schema.format} file (root attribute {FORMAT_ATTR!r} is {fmt!r})",
            )
            return False
        found = attrs.get(VERSION_ATTR)
        found = found.decode("ascii", "replace") if isinstance(found, bytes) else found
        supported = self.schema.version_tuple[0]
        try:
            version = parse_version(found)
        except ValueError:
            self.add(
                "format.version",
                ERROR,
                f"/@{VERSION_ATTR}",
                f"format version {found!r} is not of the form "
                f"MAJOR.MINOR.PATCH (this reader supports {supported}.x.y)",
            )
            return False
        if version[0] != supported:
            self.add(
                "format.version",
                ERROR,
                f"/@{VERSION_ATTR}",
                f"format version {found} is not supported; this reader "
                f"supports {supported}.x.y (written for {self.schema.version})",
            )
            return False
        self.version = version
        return True

    def _model_names(self, src: str) -> list[str] | None:
        """The instances of the model placeholder, as read from the root; None if unusable."""
        where = "/" + self.schema.placeholders[src].source
        names = self.values.get(where)
        if names is None:
            return None  # already reported as missing or unreadable
        duplicates = sorted({n for n in names if names.count(n) > 1})
        bad = [n for n in names if not n or "/" in n or n in (".", "..")]
        if duplicates or bad:
            self.add(
                "content.names",
                ERROR,
                where,
                f"model names must be unique group names; duplicates {duplicates}, invalid {bad}",
            )
            return None
        return names

    def _model_identity(self, names: list[str]) -> None:
        """Each model group's own name and time (format 1.1) against /model_names and times."""
        rows = self.root.get("models", [])
        for i, name in enumerate(names):
            own = self.models.get(name, {})
            row = rows[i] if i < len(rows) else {}
            for field in ("name", "time"):
                mine, listed = own.get(field), row.get(field)
                if mine is None or listed is None:
                    continue  # a table before format 1.1, or already reported
                if mine != listed:
                    root = "/model_names" if field == "name" else "/model_times"
                    self.add(
                        "content.models",
                        ERROR,
                        f"/models/{name}@{field}",
                        f"group /models/{name} holds the model {field} {mine!r}, but entry "
                        f"{i} of {root} is {listed!r}: the groups do not match {root}",
                    )

    def _member(self, grp: h5py.Group, path: str, m: Member, dims: dict):
        """Check and read one member; MISSING when absent or unreadable."""
        where = member_path(path, m)
        if m.kind == "attribute":
            if m.name not in grp.attrs:
                if m.required:
                    self.add("member.missing", ERROR, where, "required attribute is missing")
                return None if not m.required and m.field else MISSING
            aid = grp.attrs.get_id(m.name)
            shape = aid.shape
            if shape != ():
                self.add("shape", ERROR, where, f"expected a scalar attribute, found {shape}")
                return MISSING
            if not self._type_ok(aid.get_type(), m, where):
                return MISSING
            raw = grp.attrs[m.name]
        else:
            ds = _get(grp, m.name)
            if not isinstance(ds, h5py.Dataset):
                if m.required or ds is not None:
                    self.add(
                        "member.missing",
                        ERROR,
                        where,
                        f"expected a dataset, found {'nothing' if ds is None else 'a group'}",
                    )
                return MISSING
            ok = self._type_ok(ds.id.get_type(), m, where)
            stored = self._storage(ds, where)
            problem = bind_shape(m.shape, ds.shape, dims, where)
            if problem:
                self.add("shape", ERROR, where, problem)
            if not ok or problem or not stored:
                return MISSING
            try:
                raw = ds[()]
            except OSError as exc:
                self.add(
                    "checksum",
                    ERROR,
                    where,
                    f"dataset {where} cannot be read: its fletcher32 checksum does not "
                    f"match or a filter failed (corrupted file?): {exc}",
                )
                return MISSING
            if holds_fill(np.asarray(raw), m.dtype):
                self.add(
                    "storage.chunks",
                    ERROR,
                    where,
                    f"dataset {where} reads as the fill value, so a chunk of it was not found: "
                    "the file's chunk index is damaged",
                )
                return MISSING
        return self._decode(raw, m, where)

    def _type_ok(self, tid, m: Member, where: str) -> bool:
        cls = tid.get_class()
        found = _describe_type(tid)
        if m.dtype == "string":
            if cls != h5py.h5t.STRING:
                problem = f"expected a fixed-length ASCII string, found {found}"
            elif tid.is_variable_str():
                self.add(
                    "string.vlen",
                    ERROR,
                    where,
                    "variable-length string; format 1 stores fixed-length ASCII strings only",
                )
                return False
            elif tid.get_cset() != h5py.h5t.CSET_ASCII:
                problem = "expected character set ASCII, found UTF-8"
            else:
                return True
        else:
            want_cls = h5py.h5t.FLOAT if m.dtype == "<f8" else h5py.h5t.INTEGER
            size = 1 if m.dtype == "|u1" else 8
            ok = cls == want_cls and tid.get_size() == size
            if ok and m.dtype != "|u1":
                ok = tid.get_order() == h5py.h5t.ORDER_LE
            if ok and cls == h5py.h5t.INTEGER:
                ok = tid.get_sign() == (h5py.h5t.SGN_NONE if m.dtype == "|u1" else h5py.h5t.SGN_2)
            if ok:
                return True
            problem = f"expected {m.dtype}, found {found}"
        self.add("dtype", ERROR, where, problem)
        return False

    def _storage(self, ds: h5py.Dataset, where: str) -> bool:
        """Layout and filters; False when the chunk index cannot be trusted to read the data."""
        dcpl = ds.id.get_create_plist()
        if dcpl.get_layout() != h5py.h5d.CHUNKED:
            self.add(
                "storage.checksum",
                ERROR,
                where,
                "not chunked, so it carries no fletcher32 checksum",
            )
            return True
        codes = [dcpl.get_filter(i)[0] for i in range(dcpl.get_nfilters())]
        bad = sorted(set(codes) - _ALLOWED_FILTERS)
        if bad:
            self.add(
                "storage.filter",
                ERROR,
                where,
                f"uses HDF5 filter(s) {bad}; allowed: shuffle (2), deflate (1), fletcher32 (3)",
            )
        if h5py.h5z.FILTER_FLETCHER32 not in codes:
            self.add("storage.checksum", ERROR, where, "has no fletcher32 checksum filter")
        return self._chunk_index(ds.id, dcpl.get_chunk(), where)

    def _chunk_index(self, dsid, chunks: tuple, where: str) -> bool:
        """Every chunk present once, with every filter applied.

        HDF5 1.8 chunk indexes carry no checksum: a damaged one can hide a chunk (which then
        reads as fill values) or mark a filter as skipped (which then returns the bytes still
        shuffled).  Both show here, before the data are read.
        """
        shape = dsid.shape
        if 0 in shape:
            return True
        grid = [-(-n // c) for n, c in zip(shape, chunks, strict=True)]
        expected = math.prod(grid)
        n = dsid.get_num_chunks()
        problem = None
        if n != expected:
            problem = f"its chunk index lists {n} chunk(s), expected {expected}"
        positions = set()
        for i in range(n if problem is None else 0):
            info = dsid.get_chunk_info(i)
            if info.filter_mask != 0:
                problem = f"chunk {i} is marked as stored without filters (mask {info.filter_mask})"
                break
            pos = [divmod(o, c) for o, c in zip(info.chunk_offset, chunks, strict=True)]
            positions.add(tuple(q if r == 0 else -1 for q, r in pos))
        if problem is None and positions != set(itertools.product(*map(range, grid))):
            problem = "its chunk index lists a chunk twice or at a position outside the dataset"
        if problem is None:
            return True
        self.add(
            "storage.chunks",
            ERROR,
            where,
            f"dataset {where}: {problem}; the file's chunk index is damaged",
        )
        return False

    def _decode(self, raw, m: Member, where: str):
        try:
            if m.encoding == "utf-8":
                return np.asarray(raw, dtype=np.uint8).tobytes().decode("utf-8")
            if m.dtype == "string":
                if m.kind == "dataset":
                    return [bytes(x).decode("ascii") for x in np.asarray(raw).reshape(-1)]
                text = bytes(raw).decode("ascii")
                return json.loads(text) if m.encoding == "json" else text
        except (UnicodeDecodeError, json.JSONDecodeError) as exc:
            self.add("string.encoding", ERROR, where, f"cannot decode the text: {exc}")
            return MISSING
        if m.kind == "attribute":
            return int(raw) if m.dtype == "<i8" else float(raw)
        return np.asarray(raw, dtype=np.dtype(m.dtype).newbyteorder("="))

    def _unknown(self, known: dict[str, set]) -> None:
        for path, names in known.items():
            attrs = path.endswith("@")
            base = path[:-1] if attrs else path
            try:
                grp = _get(self.f, base)
                if not isinstance(grp, h5py.Group):
                    continue
                extra = set(grp.attrs if attrs else grp) - names
            except _HDF5_ERRORS as exc:
                self.add("metadata", ERROR, base, f"the members of {base} {_damaged(exc)}")
                continue
            kind, sep = ("attribute", "@") if attrs else ("member", "/")
            prefix = "" if base == "/" and not attrs else base
            for name in sorted(extra):
                where = f"{prefix}{sep}{name}"
                if base == "/models" and not attrs:
                    self.add(
                        "content.models",
                        ERROR,
                        where,
                        f"group {where} is not listed in /model_names",
                    )
                else:
                    self.add(
                        "unknown",
                        INFO,
                        where,
                        f"{kind} not in format {self.schema.version}; ignored",
                    )

    def derived_findings(self, content: TableContent) -> list[Finding]:
        """The values the writer derives (the manifest digest) against the content."""
        out = []
        for where, (derived, found) in self.derived.items():
            expected = DERIVED[derived](content)
            if found != expected:
                out.append(
                    Finding(
                        "content.derived",
                        ERROR,
                        f"is {found!r}, but the content gives {expected!r}",
                        path=where,
                    )
                )
        return out

    def content(self) -> TableContent:
        """Assemble the content from what was read (call only when there are no errors)."""
        root = dict(self.root)
        models = []
        for row in root.pop("models", []):
            # The root's lists (names, times, labels) over the group's own copies, which
            # _model_identity compared with them.
            kw = {**self.models.get(row["name"], {}), **row}
            models.append(TableModel(**kw))
        transitions = [TableTransition(**row) for row in root.pop("transitions", [])]
        return TableContent(models=models, transitions=transitions, **root)


def _get(group: h5py.Group, name: str):
    """The object at ``name``, or None when there is no such link.

    h5py's ``get`` also answers None for a link whose object cannot be opened (a damaged
    object header); that is raised here, so it is reported as damage, not as absence.
    """
    try:
        return group[name]
    except KeyError:
        try:
            linked = group.id.links.exists(name.encode("utf-8"))
        except RuntimeError:  # a group on the way is missing
            linked = False
        if linked:
            raise
        return None


def _describe_type(tid) -> str:
    try:
        dt = tid.dtype
    except (TypeError, ValueError):
        return f"HDF5 type class {tid.get_class()}"
    if tid.get_class() == h5py.h5t.STRING:
        return "variable-length string" if tid.is_variable_str() else f"string {dt.str}"
    return dt.str


def open_table(path: str | Path) -> h5py.File:
    """Open a table file for reading.

    Raises
    ------
    TableError
        The file does not exist, is not a file, or is not HDF5 (or too damaged to open);
        the message names the file.
    """
    p = Path(path)
    if not p.exists():
        raise TableError(f"{path}: no such file")
    if not p.is_file():
        raise TableError(f"{path}: expected a table file, found a directory or special file")
    try:
        return h5py.File(p, "r")
    except _HDF5_ERRORS as exc:
        raise TableError(f"{path}: cannot open as an HDF5 file: {exc}") from None


def walk_file(path: str | Path, schema: Schema) -> Walk:
    """Open ``path``, walk it against ``schema`` and close it (TableError if it cannot open)."""
    with open_table(path) as f:
        walk = Walk(f, schema)
        walk.run()
    return walk


def read_table(path: str | Path, *, schema: Schema | None = None) -> TableContent:
    """Read a lookup table, refusing one that is damaged or whose numbers do not hold together.

    Accepts any table of the schema's major version and ignores members it does not know.
    Every dataset is read in full, so HDF5 verifies its fletcher32 checksum, and every object
    header its metadata checksum.  Then the content gets the checks of
    :func:`~lsqi_prep.table.content_findings` with the factor identities on
    :data:`~lsqi_prep.table.integrity.LOAD_PROBES` random vectors: finite values, DOFs as
    the writer stores them, energy retention in [0, 1], the factors against the shapes, the
    stored checks against the data, the model groups against ``/model_names``.

    Parameters
    ----------
    path : str or Path
    schema : Schema, optional
        Default: the format-1 layout.

    Returns
    -------
    TableContent
        Arrays come back as native-order float64/int64, strings as ``str``, the models in
        flight-time order (the order of ``/model_names``).

    Raises
    ------
    TableError
        When the file cannot be opened, is not a table, has another major version, lacks a
        required member, has a wrong type or shape, fails a checksum, or fails a content
        check; the message names the file and the dataset or attribute.
    """
    schema = load_schema() if schema is None else schema
    walk = walk_file(path, schema)
    found = errors(walk.findings)
    content = None if found else walk.content()
    if content is not None:
        found = walk.derived_findings(content) + errors(
            content_findings(content, probes=LOAD_PROBES, sorted_rows=walk.sorted_rows)
        )
    if found:
        raise TableError(f"{path}: {findings_message(found)}")
    return content
