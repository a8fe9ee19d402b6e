"""The lookup table file: writer, reader and validator (the only module that touches HDF5).

Everything here is driven by the layout in ``schemas/table-1.yaml`` (see :mod:`lsqi_prep.schema`):
the writer walks the schema's groups and writes each member from the content field the schema
names; the reader and the validator walk the same schema over a file.  The content is plain
data (:class:`TableContent`, :class:`TableModel`, :class:`TableTransition`: numbers, strings,
numpy arrays and dicts), so this module depends on no other part of the package but the errors
and the schema.

Reading verifies every dataset's fletcher32 checksum (HDF5 refuses to return a chunk whose
checksum does not match); :func:`read_table` raises :class:`~lsqi_prep.errors.TableError` on any
problem, :func:`validate_table` lists every problem as a :class:`Finding`.
"""

from __future__ import annotations

import dataclasses
import datetime
import hashlib
import itertools
import json
import math
from collections.abc import Callable, Iterable, Mapping
from pathlib import Path

import h5py
import numpy as np

from .atomic import atomic_path
from .errors import TableError
from .schema import Group, Member, Schema, load_schema, parse_version

#: Root attributes that identify the format (checked before anything else is read).
FORMAT_ATTR = "format"
VERSION_ATTR = "format_version"
#: HDF5 file-format bounds: 1.8 object headers (with metadata checksums), readable by HDF5 >= 1.8.
LIBVER = ("v108", "v108")
#: Datasets up to this size are stored as a single chunk.
SINGLE_CHUNK_BYTES = 4 << 20
_GZIP_LEVEL = 4
_ALLOWED_FILTERS = {h5py.h5z.FILTER_SHUFFLE, h5py.h5z.FILTER_DEFLATE, h5py.h5z.FILTER_FLETCHER32}
_MISSING = object()


@dataclasses.dataclass(eq=False)
class TableModel:
    """One model (mode set) of a table, at its selected DOFs.

    Attributes
    ----------
    name : str
        ASCII, unique in the table, no ``/``; the HDF5 group name.
    time : float
        Flight time, s.
    label : str
        Free text (ASCII).
    dofs : (m, 2) int64
        ``(point_id, component)`` of each selected DOF.
    point_ids : (p,) int64
        Distinct points among ``dofs[:, 0]``.
    coordinates : (p, 3) float64
        Basic-frame coordinates of ``point_ids``; NaN when there is no geometry.
    shapes : (m, k) float64
        Mass-normalized mode shapes at ``dofs``.
    mode_ids : (k,) int64
    eigenvalues : (k,) float64, (rad/s)^2
    omega : (k,) float64, rad/s
    frequencies_hz : (k,) float64, Hz
    generalized_mass : (k,) float64
        As read; NaN when not known.
    displacement, velocity : dict of str to ndarray
        GSVD factors ``U (m, k), c (k,), s (k,), X (k, k), V (k, k), w (k,)``; ``w`` is
        ``omega`` for the displacement set and ones for the velocity set.
    checks : dict of str to dict of str to float
        ``checks[set][name]`` for set in ``displacement``, ``velocity`` and name in ``orth_U,
        orth_V, cs, resid_A, resid_B, cond_A, cond_X, rank, tau`` (MATH.md section 5).
    provenance : dict
        ``source_path, source_sha256, source_format, normalization`` (str) and ``subcase``
        (int or None).
    """

    name: str
    time: float
    label: str
    dofs: np.ndarray
    point_ids: np.ndarray
    coordinates: np.ndarray
    shapes: np.ndarray
    mode_ids: np.ndarray
    eigenvalues: np.ndarray
    omega: np.ndarray
    frequencies_hz: np.ndarray
    generalized_mass: np.ndarray
    displacement: dict
    velocity: dict
    checks: dict
    provenance: dict

    @property
    def n_modes(self) -> int:
        return self.shapes.shape[1]


@dataclasses.dataclass(eq=False)
class TableTransition:
    """A transition the manifest plans: from model ``from_`` to model ``to``.

    ``energy_retention_v`` (rho_V) and ``energy_retention_t`` (rho_T) are the fractions of the
    potential and kinetic energy the target may keep (1 keeps all).
    """

    from_: str
    to: str
    energy_retention_v: float = 1.0
    energy_retention_t: float = 1.0


@dataclasses.dataclass(eq=False)
class TableContent:
    """Everything a table holds.

    Attributes
    ----------
    models : list of TableModel
        In flight-time order (non-decreasing ``time``).
    transitions : list of TableTransition
    build_parameters : dict
        JSON-serializable build parameters.
    manifest_text : str
        The manifest file's text.
    tool_version : str
    created_utc : str or None
        ISO 8601 UTC time; the writer fills in the current time when None.
    """

    models: list
    transitions: list
    build_parameters: dict
    manifest_text: str
    tool_version: str
    created_utc: str | None = None


@dataclasses.dataclass(frozen=True)
class Finding:
    """One problem (or note) about a table file.

    Attributes
    ----------
    code : str
        Stable identifier, e.g. ``"checksum"``, ``"member.missing"``, ``"dtype"``.
    severity : str
        ``"error"``, ``"warning"`` or ``"info"``.
    path : str
        Where in the file: ``/models/A/shapes`` for a dataset, ``/models/A/velocity@cs`` for an
        attribute.
    message : str
    """

    code: str
    severity: str
    path: str
    message: str


def _derived_manifest_sha256(content: TableContent) -> str:
    return hashlib.sha256(content.manifest_text.encode("utf-8")).hexdigest()


#: Values the writer derives from the content, by the schema's ``derived`` name.
DERIVED: dict[str, Callable[[TableContent], object]] = {
    "manifest_sha256": _derived_manifest_sha256,
}


# ---------------------------------------------------------------- schema expansion


def _member_path(group_path: str, m: Member) -> str:
    if m.kind == "attribute":
        return f"{group_path}@{m.name}"
    return ("" if group_path == "/" else group_path) + "/" + m.name


def _source_placeholder(schema: Schema) -> str | None:
    for p in schema.placeholders.values():
        if p.source is not None:
            return p.name
    return None


def _instances(schema: Schema, group: Group, model_names: list[str]) -> list[tuple[str, dict]]:
    """Concrete paths of a (template) group, with the placeholder values of each."""
    choices = []
    for name in group.placeholders:
        p = schema.placeholders[name]
        choices.append([(name, v) for v in (model_names if p.source else p.values)])
    out = []
    for combo in itertools.product(*choices):
        subst = dict(combo)
        out.append((group.path.format(**subst), subst))
    return out


def _get(obj, dotted: str):
    """Follow a dotted field path through attributes and mapping keys; _MISSING if absent."""
    for part in dotted.split("."):
        if isinstance(obj, Mapping):
            obj = obj.get(part, _MISSING)
        else:
            obj = getattr(obj, part, _MISSING)
        if obj is _MISSING:
            return _MISSING
    return obj


def _put(tree: dict, dotted: str, value) -> None:
    parts = dotted.split(".")
    for part in parts[:-1]:
        tree = tree.setdefault(part, {})
    tree[parts[-1]] = value


def _field_leaves(schema: Schema) -> set[str]:
    """Field paths of model-context members (placeholders expanded), for the unknown-key check."""
    src = _source_placeholder(schema)
    leaves = set()
    for g in schema.groups:
        if src not in g.placeholders:
            continue
        for _, subst in _instances(schema, g, ["_"]):
            leaves.update(m.field.format(**subst) for m in g.members if m.field)
    return leaves


# ---------------------------------------------------------------- writer


def write_table(
    path: str | Path, content: TableContent, *, schema: Schema | None = None, compress: bool = True
) -> Path:
    """Write a lookup table, atomically.

    The table is written to a temporary file next to ``path`` (``.<name>.<random>.tmp``),
    flushed to disk, then renamed over ``path`` (:func:`lsqi_prep.atomic.atomic_path`).  On
    any error the temporary file is removed and ``path`` is left as it was (absent, or the
    previous table).

    Parameters
    ----------
    path : str or Path
        Target file.
    content : TableContent
        What to write; checked against the schema (shapes, dtypes, names) before and while
        writing.
    schema : Schema, optional
        Default: the format-1 layout.
    compress : bool
        gzip + shuffle on every dataset (fletcher32 is always on).

    Returns
    -------
    Path
        The target path.

    Raises
    ------
    TableError
        When the content does not fit the layout; the message names the model and field.
    """
    schema = load_schema() if schema is None else schema
    if not isinstance(content, TableContent):
        raise TableError(f"content: expected a TableContent, found {type(content).__name__}")
    _check_content(content, schema)
    if content.created_utc is None:
        now = datetime.datetime.now(datetime.UTC).strftime("%Y-%m-%dT%H:%M:%SZ")
        content = dataclasses.replace(content, created_utc=now)
    target = Path(path)
    with atomic_path(target) as tmp, h5py.File(tmp, "w", libver=LIBVER) as f:
        _write_all(f, content, schema, compress)
    return target


def _check_content(content: TableContent, schema: Schema) -> None:
    names = []
    leaves = _field_leaves(schema)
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


def _write_all(f: h5py.File, content: TableContent, schema: Schema, compress: bool) -> None:
    src = _source_placeholder(schema)
    models = {m.name: m for m in content.models}
    scopes: dict = {}
    for g in schema.groups:
        for path, subst in _instances(schema, g, list(models)):
            ctx = models[subst[src]] if src in subst else content
            dims = scopes.setdefault(subst.get(src), {})
            grp = f.require_group(path)
            for m in g.members:
                value = _writer_value(m, ctx, subst, content)
                where = _member_path(path, m)
                if value is None or value is _MISSING:
                    if m.required:
                        field = m.field.format(**subst)
                        raise TableError(
                            f"{where}: required, but the content has no value (field {field})"
                        )
                    continue
                arr = _to_array(m, value, where)
                _bind_shape(m.shape, arr.shape, dims, where, TableError)
                if m.kind == "attribute":
                    grp.attrs.create(m.name, arr)
                else:
                    _create_dataset(grp, m.name, arr, compress)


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
        return [_get(x, rest) for x in _get(ctx, items)]
    return _get(ctx, field)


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


def _bind_shape(spec: tuple, shape: tuple, dims: dict, where: str, error) -> str | None:
    """Check ``shape`` against the symbolic ``spec``, binding symbols in ``dims``.

    ``dims`` maps a symbol to ``(size, member that set it)``.  Raises ``error`` (an exception
    class) with the message, or returns the message (None when the shape fits) if ``error`` is
    None.
    """
    text = "(" + ", ".join(map(str, spec)) + ("," if len(spec) == 1 else "") + ")"
    problem = None
    if len(shape) != len(spec):
        problem = f"expected {len(spec)} dimensions {text}, found shape {shape}"
    for sym, n in zip(spec, shape, strict=False):
        if problem:
            break
        if isinstance(sym, int):
            if n != sym:
                problem = f"expected shape {text}, found {shape}"
            continue
        want, origin = dims.setdefault(sym, (n, where))
        if n != want:
            problem = f"expected shape {text} with {sym} = {want} (from {origin}), found {shape}"
    if problem and error is not None:
        raise error(f"{where}: {problem}")
    return problem


def _create_dataset(grp: h5py.Group, name: str, arr: np.ndarray, compress: bool) -> None:
    # Every dataset is chunked, because fletcher32 (and the filters) exist only for chunked
    # layout; a small dataset is one chunk covering all of it.
    if arr.nbytes <= SINGLE_CHUNK_BYTES and arr.size:
        chunks = arr.shape
    else:
        chunks = True  # h5py's choice; it also handles empty datasets
    opts = {"compression": "gzip", "compression_opts": _GZIP_LEVEL, "shuffle": True}
    grp.create_dataset(name, data=arr, chunks=chunks, fletcher32=True, **(opts if compress else {}))


# ---------------------------------------------------------------- walking a file


class _Walk:
    """One pass over a file against the schema: findings, and the values it could read."""

    def __init__(self, f: h5py.File, schema: Schema):
        self.f, self.schema = f, schema
        self.findings: list[Finding] = []
        self.root: dict = {}
        self.models: dict[str, dict] = {}
        self.values: dict[str, object] = {}
        self.derived: dict[str, tuple[str, object]] = {}

    def add(self, code: str, severity: str, path: str, message: str) -> None:
        self.findings.append(Finding(code, severity, path, message))

    def run(self) -> None:
        if not self._identity():
            return
        src = _source_placeholder(self.schema)
        names: list[str] = []
        scopes: dict = {}
        known: dict[str, set] = {}
        for g in self.schema.groups:
            if src in g.placeholders and not names:
                names = self._model_names(src)
                if names is None:
                    break
            for path, subst in _instances(self.schema, g, names):
                parent = path.rsplit("/", 1)[0] or "/"
                if path != "/":
                    known.setdefault(parent, set()).add(path.rsplit("/", 1)[1])
                known.setdefault(path, set()).update(m.name for m in g.datasets)
                known.setdefault(path + "@", set()).update(m.name for m in g.attributes)
                obj = self.f.get(path)
                if not isinstance(obj, h5py.Group):
                    if any(m.required for m in g.members) or obj is not None:
                        found = "nothing" if obj is None else "a dataset"
                        self.add(
                            "member.missing", "error", path, f"expected a group, found {found}"
                        )
                    continue
                dims = scopes.setdefault(subst.get(src), {})
                for m in g.members:
                    value = self._member(obj, path, m, dims)
                    if value is _MISSING:
                        continue
                    self.values[_member_path(path, m)] = value
                    if m.derived is not None:
                        self.derived[_member_path(path, m)] = (m.derived, value)
                    if m.field is None:
                        continue
                    field = m.field.format(**subst)
                    if src in subst:
                        _put(self.models.setdefault(subst[src], {}), field, value)
                    elif "[]." in field:
                        items, rest = field.split("[].", 1)
                        if isinstance(value, np.ndarray):
                            value = value.tolist()  # Python floats, as the content holds them
                        rows = self.root.setdefault(items, [])
                        rows.extend({} for _ in range(len(value) - len(rows)))
                        for row, v in zip(rows, value, strict=False):
                            _put(row, rest, v)
                    else:
                        _put(self.root, field, value)
        self._unknown(known)

    def _identity(self) -> bool:
        """Check the format name and version; False when the rest cannot be interpreted."""
        attrs = self.f.attrs
        fmt = attrs.get(FORMAT_ATTR)
        fmt = fmt.decode("ascii", "replace") if isinstance(fmt, bytes) else fmt
        if fmt != self.schema.format:
            self.add(
                "format.name",
                "error",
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
                "error",
                f"/@{VERSION_ATTR}",
                f"format version {found!r} is not of the form "
                f"MAJOR.MINOR.PATCH (this reader supports {supported}.x.y)",
            )
            return False
        if version[0] != supported:
            self.add(
                "format.version",
                "error",
                f"/@{VERSION_ATTR}",
                f"format version {found} is not supported; this reader "
                f"supports {supported}.x.y (written for {self.schema.version})",
            )
            return False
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
                "error",
                where,
                f"model names must be unique group names; duplicates {duplicates}, invalid {bad}",
            )
            return None
        return names

    def _member(self, grp: h5py.Group, path: str, m: Member, dims: dict):
        """Check and read one member; _MISSING when absent or unreadable."""
        where = _member_path(path, m)
        if m.kind == "attribute":
            if m.name not in grp.attrs:
                if m.required:
                    self.add("member.missing", "error", where, "required attribute is missing")
                return None if not m.required and m.field else _MISSING
            aid = grp.attrs.get_id(m.name)
            shape = aid.shape
            if shape != ():
                self.add("shape", "error", where, f"expected a scalar attribute, found {shape}")
                return _MISSING
            if not self._type_ok(aid.get_type(), m, where):
                return _MISSING
            raw = grp.attrs[m.name]
        else:
            ds = grp.get(m.name)
            if not isinstance(ds, h5py.Dataset):
                if m.required or ds is not None:
                    self.add(
                        "member.missing",
                        "error",
                        where,
                        f"expected a dataset, found {'nothing' if ds is None else 'a group'}",
                    )
                return _MISSING
            ok = self._type_ok(ds.id.get_type(), m, where)
            self._storage(ds, where)
            problem = _bind_shape(m.shape, ds.shape, dims, where, None)
            if problem:
                self.add("shape", "error", where, problem)
            if not ok or problem:
                return _MISSING
            try:
                raw = ds[()]
            except OSError as exc:
                self.add(
                    "checksum",
                    "error",
                    where,
                    f"dataset {where} cannot be read: its fletcher32 checksum does not "
                    f"match or a filter failed (corrupted file?): {exc}",
                )
                return _MISSING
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
                    "error",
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
        self.add("dtype", "error", where, problem)
        return False

    def _storage(self, ds: h5py.Dataset, where: str) -> None:
        dcpl = ds.id.get_create_plist()
        if dcpl.get_layout() != h5py.h5d.CHUNKED:
            self.add(
                "storage.checksum",
                "error",
                where,
                "not chunked, so it carries no fletcher32 checksum",
            )
            return
        codes = [dcpl.get_filter(i)[0] for i in range(dcpl.get_nfilters())]
        bad = sorted(set(codes) - _ALLOWED_FILTERS)
        if bad:
            self.add(
                "storage.filter",
                "error",
                where,
                f"uses HDF5 filter(s) {bad}; allowed: shuffle (2), deflate (1), fletcher32 (3)",
            )
        if h5py.h5z.FILTER_FLETCHER32 not in codes:
            self.add("storage.checksum", "error", where, "has no fletcher32 checksum filter")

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
            self.add("string.encoding", "error", where, f"cannot decode the text: {exc}")
            return _MISSING
        if m.kind == "attribute":
            return int(raw) if m.dtype == "<i8" else float(raw)
        return np.asarray(raw, dtype=np.dtype(m.dtype).newbyteorder("="))

    def _unknown(self, known: dict[str, set]) -> None:
        for path, names in known.items():
            if path.endswith("@"):
                grp = self.f.get(path[:-1])
                extra = set(grp.attrs) - names if isinstance(grp, h5py.Group) else set()
                kind, sep = "attribute", "@"
                base = path[:-1]
            else:
                grp = self.f.get(path)
                extra = set(grp) - names if isinstance(grp, h5py.Group) else set()
                kind, sep = "member", "/"
                base = "" if path == "/" else path
            for name in sorted(extra):
                self.add(
                    "unknown",
                    "info",
                    f"{base}{sep}{name}",
                    f"{kind} not in format {self.schema.version}; ignored",
                )

    def content(self) -> TableContent:
        """Assemble the content from what was read (call only when there are no errors)."""
        root = dict(self.root)
        models = []
        for row in root.pop("models", []):
            kw = {**row, **self.models.get(row["name"], {})}
            models.append(TableModel(**kw))
        transitions = [TableTransition(**row) for row in root.pop("transitions", [])]
        return TableContent(models=models, transitions=transitions, **root)


def _describe_type(tid) -> str:
    try:
        dt = tid.dtype
    except (TypeError, ValueError):
        return f"HDF5 type class {tid.get_class()}"
    if tid.get_class() == h5py.h5t.STRING:
        return "variable-length string" if tid.is_variable_str() else f"string {dt.str}"
    return dt.str


def _open(path: str | Path):
    try:
        return h5py.File(path, "r")
    except (OSError, ValueError) as exc:
        raise TableError(f"{path}: cannot open as an HDF5 file: {exc}") from exc


def _errors_message(path, findings: list[Finding]) -> str:
    errors = [x for x in findings if x.severity == "error"]
    shown = "; ".join(f"{x.path}: {x.message}" for x in errors[:5])
    more = f" (and {len(errors) - 5} more)" if len(errors) > 5 else ""
    return f"{path}: {shown}{more}"


def read_table(path: str | Path, *, schema: Schema | None = None) -> TableContent:
    """Read a lookup table.

    Accepts any table of the schema's major version and ignores members it does not know.
    Every dataset is read in full, so HDF5 verifies its fletcher32 checksum.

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
        required member, has a wrong type or shape, or fails a checksum; the message names
        the file and the member.
    """
    schema = load_schema() if schema is None else schema
    with _open(path) as f:
        walk = _Walk(f, schema)
        walk.run()
    if any(x.severity == "error" for x in walk.findings):
        raise TableError(_errors_message(path, walk.findings))
    return walk.content()


def validate_table(
    path: str | Path,
    *,
    extra_checks: Callable[[TableModel], Iterable[Finding]] | None = None,
    schema: Schema | None = None,
) -> list[Finding]:
    """Check a table file against the schema and list every problem.

    Checks the format name and version, that every required member is present with the right
    type (little-endian numbers, fixed-length ASCII strings) and consistent shapes, that every
    dataset is chunked with fletcher32 and only shuffle/gzip besides, and re-reads every dataset
    (so checksums are verified).  When the structure is sound it also checks the content: model
    times non-decreasing, transitions naming existing models, ``dofs`` points listed in
    ``point_ids``, ``m >= k``, the manifest digest, and the factor weights (``w = omega`` for
    displacement, ones for velocity).

    Parameters
    ----------
    path : str or Path
    extra_checks : callable, optional
        Called with each :class:`TableModel`; returns further findings (e.g. numerical
        re-checks of the factor identities).
    schema : Schema, optional

    Returns
    -------
    list of Finding
        Empty for a perfect table; ``info`` findings note unknown members.
    """
    schema = load_schema() if schema is None else schema
    try:
        f = _open(path)
    except TableError as exc:
        return [Finding("file.open", "error", "/", str(exc))]
    with f:
        walk = _Walk(f, schema)
        walk.run()
    findings = list(walk.findings)
    if any(x.severity == "error" for x in findings):
        return findings
    content = walk.content()
    for where, (derived, found) in walk.derived.items():
        expected = DERIVED[derived](content)
        if found != expected:
            findings.append(
                Finding(
                    "content.derived",
                    "error",
                    where,
                    f"is {found!r}, but the content gives {expected!r}",
                )
            )
    findings += _content_findings(content)
    if extra_checks is not None:
        for model in content.models:
            findings += list(extra_checks(model))
    return findings


def _content_findings(content: TableContent) -> list[Finding]:
    out = []
    names = [m.name for m in content.models]
    times = [m.time for m in content.models]
    if any(b < a for a, b in itertools.pairwise(times)):
        out.append(
            Finding(
                "content.order",
                "error",
                "/model_times",
                f"models are not in flight-time order: {times}",
            )
        )
    for i, t in enumerate(content.transitions):
        for end in (t.from_, t.to):
            if end not in names:
                out.append(
                    Finding(
                        "content.transition",
                        "error",
                        "/transitions",
                        f"transition {i} names model {end!r}, not in /model_names",
                    )
                )
    for model in content.models:
        base = f"/models/{model.name}"
        missing = np.setdiff1d(model.dofs[:, 0], model.point_ids)
        if missing.size:
            out.append(
                Finding(
                    "content.points",
                    "error",
                    f"{base}/point_ids",
                    f"points of dofs not listed: {missing.tolist()}",
                )
            )
        m, k = model.shapes.shape
        if m < k:
            out.append(
                Finding(
                    "content.rows",
                    "error",
                    f"{base}/shapes",
                    f"fewer DOFs than modes: m = {m} < k = {k}",
                )
            )
        for fset, want in (("displacement", model.omega), ("velocity", np.ones(k))):
            w = getattr(model, fset)["w"]
            if not np.array_equal(w, want):
                what = "omega" if fset == "displacement" else "ones"
                out.append(
                    Finding(
                        "content.weights",
                        "error",
                        f"{base}/{fset}/w",
                        f"expected w = {what}, found {w.tolist()}",
                    )
                )
    return out
