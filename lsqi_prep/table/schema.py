"""The lookup-table layout as data: load and check ``schemas/table-1.yaml``, render its docs.

The YAML file is the one source of truth for the table format.  :mod:`lsqi_prep.table` writes,
reads and validates from the :class:`Schema` this module builds, and :func:`render_docs` turns it
(plus the hand-written ``schemas/runtime-guide.md``) into ``schemas/table-1.md``.  A test checks
that the committed documentation equals what :func:`render_docs` produces; regenerate it with::

    .venv/bin/python -m lsqi_prep.table
"""

from __future__ import annotations

import dataclasses
import functools
import re
from pathlib import Path

import yaml

from ..errors import TableError

#: Folder holding the format files (the repository's ``schemas/``).
SCHEMA_DIR = Path(__file__).resolve().parents[1] / "schemas"  # links to ../schemas; packaged
#: The format-1 layout.
SCHEMA_PATH = SCHEMA_DIR / "table-1.yaml"
#: The hand-written runtime section appended to the generated documentation.
GUIDE_PATH = SCHEMA_DIR / "runtime-guide.md"
#: The generated documentation.
DOCS_PATH = SCHEMA_DIR / "table-1.md"

#: dtype keys of the schema and how the documentation names them.
DTYPES = {
    "<f8": "float64 (`<f8`)",
    "<i8": "int64 (`<i8`)",
    "|u1": "uint8 (`|u1`)",
    "string": "ASCII string (fixed length)",
}
#: Text encodings a member may declare, with the dtype each requires.
ENCODINGS = {"json": "string", "utf-8": "|u1"}

_TOP_KEYS = {
    "format",
    "version",
    "title",
    "description",
    "conventions",
    "dimensions",
    "placeholders",
    "definitions",
    "groups",
}
_GROUP_KEYS = {"path", "description", "attributes", "datasets"}
_MEMBER_KEYS = {
    "name",
    "dtype",
    "shape",
    "units",
    "required",
    "meaning",
    "field",
    "value",
    "derived",
    "encoding",
}
_NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_]*\Z")
_VERSION = re.compile(r"(\d+)\.(\d+)\.(\d+)\Z")
_PLACEHOLDER = re.compile(r"\{([A-Za-z_]+)\}")


@dataclasses.dataclass(frozen=True)
class Member:
    """One attribute or dataset of a group.

    Attributes
    ----------
    name : str
        HDF5 name.
    kind : str
        ``"attribute"`` or ``"dataset"``.
    dtype : str
        A key of :data:`DTYPES`.
    shape : tuple of (str or int)
        Dimension symbols or fixed sizes, C order; ``()`` for an attribute.
    units, meaning : str
        Documentation.
    required : bool
        Whether a reader refuses a table without it.
    field : str or None
        Dotted path of the value in the table content (None for constants and derived values).
    value : str or None
        A constant the writer writes and the reader checks.
    derived : str or None
        Name of a value the writer computes from other content.
    encoding : str or None
        ``"json"`` or ``"utf-8"`` for text stored in another form.
    """

    name: str
    kind: str
    dtype: str
    shape: tuple
    units: str
    meaning: str
    required: bool
    field: str | None = None
    value: str | None = None
    derived: str | None = None
    encoding: str | None = None


@dataclasses.dataclass(frozen=True)
class Placeholder:
    """A ``{name}`` in a group path: one group per instance.

    ``values`` lists fixed instances; ``source`` names the root string dataset whose entries are
    the instances (the model names).
    """

    name: str
    meaning: str
    values: tuple[str, ...] | None = None
    source: str | None = None


@dataclasses.dataclass(frozen=True)
class Group:
    """One group path of the layout, possibly with placeholders (``/models/{model}``)."""

    path: str
    description: str
    attributes: tuple[Member, ...]
    datasets: tuple[Member, ...]

    @property
    def placeholders(self) -> tuple[str, ...]:
        """Placeholder names in the path, in order."""
        return tuple(_PLACEHOLDER.findall(self.path))

    @property
    def members(self) -> tuple[Member, ...]:
        """Attributes then datasets."""
        return self.attributes + self.datasets


@dataclasses.dataclass(frozen=True)
class Schema:
    """A loaded, checked table layout."""

    format: str
    version: str
    title: str
    description: str
    conventions: tuple[str, ...]
    dimensions: dict
    placeholders: dict
    groups: tuple[Group, ...]
    source: str

    @property
    def version_tuple(self) -> tuple[int, int, int]:
        """``(major, minor, patch)``."""
        return parse_version(self.version)

    def group(self, path: str) -> Group:
        """The group with this (template) path."""
        for g in self.groups:
            if g.path == path:
                return g
        raise KeyError(path)


def parse_version(text: str) -> tuple[int, int, int]:
    """Split ``"MAJOR.MINOR.PATCH"``; raises ValueError when it is not of that form."""
    m = _VERSION.match(str(text))
    if m is None:
        raise ValueError(f"expected a version 'MAJOR.MINOR.PATCH', found {text!r}")
    return tuple(int(x) for x in m.groups())


def load_schema(path: str | Path | None = None) -> Schema:
    """Load and check a table layout (the default one is parsed once per process: every
    table a long-lived worker writes or validates would otherwise parse it again).

    Parameters
    ----------
    path : str or Path, optional
        The YAML file; default :data:`SCHEMA_PATH` (read once per process: a Schema is
        immutable).

    Returns
    -------
    Schema

    Raises
    ------
    TableError
        When the file is not a valid layout (the message names the file, the group and the key).
    """
    if path is None:
        return _default_schema()
    return _load_schema(Path(path))


@functools.cache
def _default_schema() -> Schema:
    return _load_schema(Path(SCHEMA_PATH))


#: libyaml's parser when PyYAML has it (ten times faster, the same documents): every process
#: that writes or reads a table parses the schema first.
_LOADER = getattr(yaml, "CSafeLoader", yaml.SafeLoader)


def _load_schema(path: Path) -> Schema:
    try:
        raw = yaml.load(path.read_text(encoding="utf-8"), Loader=_LOADER)
    except (OSError, yaml.YAMLError) as exc:
        raise TableError(f"{path}: cannot read the table schema: {exc}") from exc
    return _parse(raw, str(path))


def _fail(src: str, where: str, msg: str):
    raise TableError(f"{src}: {where}: {msg}")


def _check_keys(d: dict, need: set, allowed: set, src: str, where: str) -> None:
    missing, unknown = sorted(need - d.keys()), sorted(d.keys() - allowed)
    if missing or unknown:
        _fail(
            src,
            where,
            "; ".join(
                ([f"missing keys {missing}"] if missing else [])
                + ([f"unknown keys {unknown} (allowed: {sorted(allowed)})"] if unknown else [])
            ),
        )


def _parse(raw, src: str) -> Schema:
    if not isinstance(raw, dict):
        _fail(src, "top level", f"expected a mapping, found {type(raw).__name__}")
    _check_keys(raw, _TOP_KEYS - {"definitions"}, _TOP_KEYS, src, "top level")
    try:
        parse_version(raw["version"])
    except ValueError as exc:
        _fail(src, "version", str(exc))
    dims = raw["dimensions"]
    if not isinstance(dims, dict) or not all(_NAME.match(str(k)) for k in dims):
        _fail(src, "dimensions", "expected a mapping of symbol -> meaning")
    placeholders = {}
    for name, spec in (raw["placeholders"] or {}).items():
        if not isinstance(spec, dict) or ("values" in spec) == ("from" in spec):
            _fail(
                src,
                f"placeholder {name!r}",
                "expected a mapping with 'meaning' and one of "
                "'values' (a list) or 'from' (a root dataset)",
            )
        values = spec.get("values")
        placeholders[name] = Placeholder(
            name,
            str(spec.get("meaning", "")),
            None if values is None else tuple(str(v) for v in values),
            spec.get("from"),
        )
    groups = []
    for i, g in enumerate(raw["groups"] or []):
        groups.append(_parse_group(g, i, src, dims, placeholders))
    paths = [g.path for g in groups]
    for g in groups:
        if paths.count(g.path) > 1:
            _fail(src, f"group {g.path!r}", "appears more than once")
        parent = g.path.rsplit("/", 1)[0] or "/"
        if g.path != "/" and parent not in paths[: paths.index(g.path)]:
            _fail(src, f"group {g.path!r}", f"its parent {parent!r} must be listed before it")
    schema = Schema(
        format=str(raw["format"]),
        version=str(raw["version"]),
        title=str(raw["title"]),
        description=str(raw["description"]).strip(),
        conventions=tuple(str(c).strip() for c in raw["conventions"]),
        dimensions={str(k): str(v) for k, v in dims.items()},
        placeholders=placeholders,
        groups=tuple(groups),
        source=src,
    )
    root_names = {m.name: m for m in schema.group("/").datasets} if "/" in paths else {}
    for p in placeholders.values():
        if p.source is not None and getattr(root_names.get(p.source), "dtype", None) != "string":
            _fail(
                src,
                f"placeholder {p.name!r}",
                f"'from' must name a root string dataset, found {p.source!r}",
            )
    return schema


def _parse_group(g, index: int, src: str, dims: dict, placeholders: dict) -> Group:
    where = f"groups[{index}]"
    if not isinstance(g, dict) or "path" not in g:
        _fail(src, where, "expected a mapping with a 'path'")
    path = str(g["path"])
    where = f"group {path!r}"
    if set(g) - _GROUP_KEYS:
        _fail(src, where, f"unknown keys {sorted(set(g) - _GROUP_KEYS)}")
    if not path.startswith("/") or (path != "/" and path.endswith("/")):
        _fail(src, where, "a path starts with '/' and does not end with one")
    names = _PLACEHOLDER.findall(path)
    for n in names:
        if n not in placeholders:
            _fail(src, where, f"unknown placeholder {{{n}}}; known: {sorted(placeholders)}")
    members = {}
    for kind in ("attribute", "dataset"):
        seen = []
        for j, m in enumerate(g.get(kind + "s") or []):
            member = _parse_member(m, kind, f"{where} {kind}s[{j}]", src, dims, names)
            if member.name in seen:
                _fail(src, where, f"{kind} {member.name!r} appears more than once")
            seen.append(member.name)
            members.setdefault(kind, []).append(member)
    return Group(
        path,
        str(g.get("description", "")).strip(),
        tuple(members.get("attribute", ())),
        tuple(members.get("dataset", ())),
    )


def _parse_member(m, kind: str, where: str, src: str, dims: dict, placeholders) -> Member:
    if not isinstance(m, dict):
        _fail(src, where, f"expected a mapping, found {type(m).__name__}")
    name = str(m.get("name", "?"))
    where = f"{where} ({name})"
    _check_keys(
        m, {"name", "dtype", "shape", "units", "required", "meaning"}, _MEMBER_KEYS, src, where
    )
    if not _NAME.match(name):
        _fail(src, where, "a name is a letter or '_' followed by letters, digits or '_'")
    if m["dtype"] not in DTYPES:
        _fail(src, where, f"dtype must be one of {sorted(DTYPES)}, found {m['dtype']!r}")
    shape = tuple(m["shape"] or ())
    for d in shape:
        if not ((isinstance(d, int) and d > 0) or (isinstance(d, str) and d in dims)):
            _fail(
                src,
                where,
                f"shape entry {d!r} is neither a positive integer nor a dimension "
                f"symbol {sorted(dims)}",
            )
    if (kind == "attribute") != (shape == ()):
        _fail(src, where, "attributes are scalars (shape []), datasets have a shape")
    if not isinstance(m["required"], bool):
        _fail(src, where, f"'required' must be true or false, found {m['required']!r}")
    sources = [k for k in ("field", "value", "derived") if k in m]
    if len(sources) > 1:
        _fail(src, where, f"give at most one of field, value, derived; found {sources}")
    value, derived = m.get("value"), m.get("derived")
    field = None if value is not None or derived is not None else str(m.get("field", name))
    if value is not None and m["dtype"] != "string":
        _fail(src, where, "a constant 'value' is supported for string attributes only")
    if field is not None:
        used = _PLACEHOLDER.findall(field)
        if any(u not in placeholders for u in used):
            _fail(src, where, f"field {field!r} uses a placeholder its group path lacks")
        if "[]" in field and placeholders:
            _fail(src, where, "a list field 'a[].b' belongs in a group without placeholders")
    enc = m.get("encoding")
    if enc is not None and ENCODINGS.get(enc) != m["dtype"]:
        _fail(
            src,
            where,
            f"encoding must be one of {ENCODINGS} (encoding: dtype), found "
            f"{enc!r} with dtype {m['dtype']!r}",
        )
    return Member(
        name=name,
        kind=kind,
        dtype=m["dtype"],
        shape=shape,
        units=str(m["units"]),
        meaning=str(m["meaning"]).strip(),
        required=m["required"],
        field=field,
        value=None if value is None else str(value),
        derived=derived,
        encoding=enc,
    )


# ---------------------------------------------------------------- documentation


def _cell(text: str) -> str:
    return str(text).replace("|", "\\|").replace("\n", " ") or " "


def _shape_text(shape: tuple) -> str:
    return "(" + ", ".join(str(d) for d in shape) + ")" if shape else "scalar"


def _matlab_size(shape: tuple) -> str:
    if not shape:
        return "1 x 1"
    if len(shape) == 1:
        return f"{shape[0]} x 1"
    return " x ".join(str(d) for d in reversed(shape))


def _tree(schema: Schema) -> list[str]:
    lines = []
    for g in schema.groups:
        segments = [s for s in g.path.split("/") if s]
        indent = "    " * (len(segments) + 1)
        head = "    " * len(segments) + (segments[-1] + "/" if segments else "/")
        note = ""
        if segments and _PLACEHOLDER.fullmatch(segments[-1]):
            ph = schema.placeholders[segments[-1][1:-1]]
            note = f"(one per entry of /{ph.source})" if ph.source else f"({', '.join(ph.values)})"
        lines.append(f"{head:<44}{note}".rstrip())
        for m in g.members:
            label = indent + ("@" if m.kind == "attribute" else "") + m.name
            kind = "string" if m.dtype == "string" else m.dtype
            shape = _shape_text(m.shape) if m.shape else ""
            lines.append(f"{label:<44}{kind:<8}{shape}".rstrip())
    return lines


def render_docs(schema: Schema | None = None, guide: str | Path | None = None) -> str:
    """The format documentation: the reference generated from the schema, then the runtime guide.

    Parameters
    ----------
    schema : Schema, optional
        Default: :func:`load_schema` of :data:`SCHEMA_PATH`.
    guide : str or Path, optional
        The hand-written runtime guide (Markdown); default :data:`GUIDE_PATH`.

    Returns
    -------
    str
        Markdown text, the content of ``schemas/table-1.md``.
    """
    schema = load_schema() if schema is None else schema
    guide_path = Path(GUIDE_PATH if guide is None else guide)
    try:
        guide_text = guide_path.read_text(encoding="utf-8")
    except OSError as exc:
        raise TableError(f"{guide_path}: cannot read the runtime guide: {exc}") from exc
    out = [
        f"# {schema.title}",
        "",
        f"<!-- Generated by lsqi_prep.table.schema from {Path(schema.source).name} and "
        f"{guide_path.name}; do not edit. -->",
        "",
        f"Format name `{schema.format}`, version `{schema.version}`.",
        "",
        schema.description,
        "",
        "## Conventions",
        "",
    ]
    out += [f"- {c}" for c in schema.conventions]
    out += ["", "## Dimensions", "", "| symbol | meaning |", "|---|---|"]
    out += [f"| `{k}` | {_cell(v)} |" for k, v in schema.dimensions.items()]
    out += ["", "## Placeholders", "", "| placeholder | instances | meaning |", "|---|---|---|"]
    for p in schema.placeholders.values():
        inst = f"entries of `/{p.source}`" if p.source else ", ".join(f"`{v}`" for v in p.values)
        out.append(f"| `{{{p.name}}}` | {inst} | {_cell(p.meaning)} |")
    out += ["", "## Layout", "", "`@` marks an attribute.", "", "```"] + _tree(schema) + ["```"]
    for g in schema.groups:
        out += ["", f"## `{g.path}`", ""]
        if g.description:
            out += [g.description, ""]
        if g.attributes:
            out += [
                "Attributes:",
                "",
                "| name | type | required | units | meaning |",
                "|---|---|---|---|---|",
            ]
            for m in g.attributes:
                meaning = m.meaning + (f" (constant `{m.value}`)" if m.value is not None else "")
                out.append(
                    f"| `{m.name}` | {_cell(DTYPES[m.dtype])} | "
                    f"{'yes' if m.required else 'no'} | {_cell(m.units)} | "
                    f"{_cell(meaning)} |"
                )
            out.append("")
        if g.datasets:
            out += [
                "Datasets:",
                "",
                "| name | type | shape (C order) | MATLAB size | required | units | meaning |",
                "|---|---|---|---|---|---|---|",
            ]
            for m in g.datasets:
                out.append(
                    f"| `{m.name}` | {_cell(DTYPES[m.dtype])} | `{_shape_text(m.shape)}` "
                    f"| `{_matlab_size(m.shape)}` | {'yes' if m.required else 'no'} | "
                    f"{_cell(m.units)} | {_cell(m.meaning)} |"
                )
            out.append("")
        if not g.members:
            out.append("No members of its own.")
    while out and out[-1] == "":
        out.pop()
    return "\n".join(out) + "\n\n" + guide_text.rstrip("\n") + "\n"


def write_docs(target: str | Path | None = None) -> Path:
    """Write :func:`render_docs` to ``target`` (default :data:`DOCS_PATH`); returns the path."""
    target = Path(DOCS_PATH if target is None else target)
    target.write_text(render_docs(), encoding="utf-8")
    return target
