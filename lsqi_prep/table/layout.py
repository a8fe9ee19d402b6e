"""The schema applied to one table: concrete member paths, content fields, dimension binding.

:mod:`.schema` describes the layout with placeholders (``/models/{model}``); the writer and the
reader both need it expanded for one table's model names, its members mapped to fields of the
content records, and the dimension symbols (``m``, ``k``) bound to sizes as members are met.
Those shared steps live here, so the two walk the schema in exactly the same way.
"""

from __future__ import annotations

import hashlib
import itertools
from collections.abc import Callable, Mapping

import numpy as np

from .records import TableContent
from .schema import Group, Member, Schema

#: Root attributes that identify the format (checked before anything else is read).
FORMAT_ATTR = "format"
VERSION_ATTR = "format_version"
#: A field the content does not have (distinct from a field whose value is None).
MISSING = object()
#: The fill value of every dataset, by schema dtype: what HDF5 returns for a chunk it cannot
#: find (a damaged chunk index can hide one without any error).  None is ever a legitimate
#: value: a NaN with its own payload (numpy's NaN has another), the smallest int64, and 0xFF
#: (neither ASCII nor the start of any UTF-8 character).
FILL = {
    "<f8": np.frombuffer((0x7FF8_0000_4C53_5146).to_bytes(8, "little"), "<f8")[0],
    "<i8": np.iinfo(np.int64).min,
    "|u1": 0xFF,
    "string": b"\xff",
}


def holds_fill(arr: np.ndarray, dtype: str) -> bool:
    """Whether a dataset read back holds the writer's fill value anywhere (a lost chunk)."""
    if dtype == "<f8":
        return bool(np.any(arr.view(np.uint64) == FILL["<f8"].view(np.uint64)))
    if dtype in ("<i8", "|u1"):
        return bool(np.any(arr == FILL[dtype]))
    return False  # strings: a lost chunk reads as 0xFF, which fails the ASCII decoding


def _derived_manifest_sha256(content: TableContent) -> str:
    return hashlib.sha256(content.manifest_text.encode("utf-8")).hexdigest()


#: Values the writer derives from the content, by the schema's ``derived`` name.
DERIVED: dict[str, Callable[[TableContent], object]] = {
    "manifest_sha256": _derived_manifest_sha256,
}


def member_path(group_path: str, m: Member) -> str:
    """``/g/name`` for a dataset, ``/g@name`` for an attribute."""
    if m.kind == "attribute":
        return f"{group_path}@{m.name}"
    return ("" if group_path == "/" else group_path) + "/" + m.name


def source_placeholder(schema: Schema) -> str | None:
    """The placeholder whose instances are the model names (``model``), if any."""
    for p in schema.placeholders.values():
        if p.source is not None:
            return p.name
    return None


def instances(schema: Schema, group: Group, model_names: list[str]) -> list[tuple[str, dict]]:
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


def get_field(obj, dotted: str):
    """Follow a dotted field path through attributes and mapping keys; MISSING if absent."""
    for part in dotted.split("."):
        if isinstance(obj, Mapping):
            obj = obj.get(part, MISSING)
        else:
            obj = getattr(obj, part, MISSING)
        if obj is MISSING:
            return MISSING
    return obj


def put_field(tree: dict, dotted: str, value) -> None:
    """Set ``tree[a][b] = value`` for ``dotted = "a.b"``, creating the inner dicts."""
    parts = dotted.split(".")
    for part in parts[:-1]:
        tree = tree.setdefault(part, {})
    tree[parts[-1]] = value


def model_fields(schema: Schema) -> set[str]:
    """Field paths of model-context members (placeholders expanded), for the unknown-key check."""
    src = source_placeholder(schema)
    leaves = set()
    for g in schema.groups:
        if src not in g.placeholders:
            continue
        for _, subst in instances(schema, g, ["_"]):
            leaves.update(m.field.format(**subst) for m in g.members if m.field)
    return leaves


def bind_shape(spec: tuple, shape: tuple, dims: dict, where: str) -> str | None:
    """Check ``shape`` against the symbolic ``spec``, binding symbols in ``dims``.

    ``dims`` maps a symbol to ``(size, member that set it)``.  Returns what is wrong (None when
    the shape fits).
    """
    text = "(" + ", ".join(map(str, spec)) + ("," if len(spec) == 1 else "") + ")"
    if len(shape) != len(spec):
        return f"expected {len(spec)} dimensions {text}, found shape {shape}"
    for sym, n in zip(spec, shape, strict=True):
        if isinstance(sym, int):
            if n != sym:
                return f"expected shape {text}, found {shape}"
            continue
        want, origin = dims.setdefault(sym, (n, where))
        if n != want:
            return f"expected shape {text} with {sym} = {want} (from {origin}), found {shape}"
    return None
