"""YAML with line numbers and without silent surprises.

PyYAML's safe loader keeps the last of two equal keys and forgets where anything was written.
Configuration and manifest files need both: a duplicate key is an error, and every error
message names the line.  :func:`load_yaml` returns the plain data (dicts, lists, scalars, as
``yaml.safe_load`` would) together with a map from each key's or item's *path* to its line::

    data, lines = load_yaml("config.yaml", name="check config")
    lines[("modes", "rigid_frequency_ratio")]   # -> 1-based line of that key
    lines[("models", 2)]                         # -> line of the third list item

Integers are YAML 1.1's, which reads ``010`` as the octal number 8, ``0x10`` as 16, ``0b11`` as
3, ``1_000`` as 1000 and ``1:30`` as 90 (base 60), all silently: an id ``010`` would become 8.
The loader refuses every such plain scalar, naming its line, the text, the number YAML would
read and what to write instead; integers are written in plain decimal (``[-+]?(0|[1-9][0-9]*)``)
or quoted to be text.

:func:`check_keys` then turns "unknown key" into a :class:`~lsqi_prep.errors.ManifestError`
naming the file, the line, the key and the keys that are allowed.
"""

from __future__ import annotations

import io
import os
import re
from collections.abc import Iterable, Mapping
from typing import Any

import yaml

from .errors import ManifestError
from .textio import read_text

__all__ = ["LineMap", "check_keys", "line_of", "load_yaml", "require_mapping"]

#: Path of a node: the keys (mapping) and indices (sequence) from the document root.
KeyPath = tuple
#: ``{path: 1-based line}`` for every mapping key and sequence item in a document.
LineMap = dict


class _Loader(yaml.SafeLoader):
    """Safe loader (no arbitrary objects); duplicates are caught while walking the nodes.

    Aliases (``*name``) are refused: a manifest or configuration is small and written out in
    full, and aliases are how a 1 KB document expands to gigabytes ("billion laughs") or
    refers to itself.
    """

    def compose_node(self, parent, index):
        if self.check_event(yaml.AliasEvent):
            event = self.peek_event()
            raise _AliasRefused(event.anchor, event.start_mark.line + 1)
        return super().compose_node(parent, index)


class _AliasRefused(Exception):
    def __init__(self, anchor, line):
        self.anchor, self.line = anchor, line


# YAML 1.1 (PyYAML) reads ``1e3`` and ``1.0e3`` as strings: its floats need a dot and a signed
# exponent.  Thresholds are written that way all the time, so accept YAML 1.2 floats too.
_Loader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^[-+]?(?:[0-9][0-9_]*(?:\.[0-9_]*)?|\.[0-9_]+)[eE][-+]?[0-9]+$"),
    list("-+0123456789."),
)


_INT_TAG = "tag:yaml.org,2002:int"
_DECIMAL = re.compile(r"[-+]?(?:0|[1-9][0-9]*)")


def _check_integer(loader: _Loader, node, name: str) -> None:
    """ManifestError for an integer scalar not written in plain decimal (see the module
    docstring): YAML 1.1 would read it as another number than its digits say."""
    text = node.value
    if node.tag != _INT_TAG or _DECIMAL.fullmatch(text):
        return
    number = loader.construct_object(node)
    digits = text.replace("_", "").lstrip("+-").lower()
    if ":" in text:
        what = f"the base-60 number {number}"
    elif digits.startswith("0x"):
        what = f"the hexadecimal number {number}"
    elif digits.startswith("0b"):
        what = f"the binary number {number}"
    elif digits.startswith("0") and digits != "0":
        what = f"the octal number {number}"
        number = int(text.replace("_", ""), 10)  # what the digits say in decimal
    else:
        what = f"the number {number} (the '_' dropped)"
    raise ManifestError(
        f"{text!r} is {what} in YAML 1.1; write {number}, or quote it ({text!r}) for an id "
        "or name of that text",
        path=name,
        line=node.start_mark.line + 1,
    )


def _read(source, name: str | None) -> tuple[str, str]:
    """``(text, name)`` from a path, a text buffer, or a YAML string holding a newline."""
    if isinstance(source, io.TextIOBase):
        return source.read(), name or getattr(source, "name", "<stream>")
    if isinstance(source, str) and "\n" in source:
        return source, name or "<text>"
    if isinstance(source, (str, os.PathLike)):
        return read_text(source, "YAML file", ManifestError, name), name or str(source)
    raise TypeError(
        f"source: expected a path, a text buffer or YAML text, found {type(source).__name__}"
    )


def load_yaml(source: str | os.PathLike | io.TextIOBase, *, name: str | None = None):
    """Parse one YAML document, refusing duplicate keys, and record line numbers.

    Parameters
    ----------
    source : path, text buffer, or str
        A ``str`` containing a newline is YAML text; any other ``str`` or path-like is a file.
    name : str, optional
        How messages call the source (default: the path, or ``"<text>"``).

    Returns
    -------
    data : object
        What ``yaml.safe_load`` returns (``None`` for an empty document).
    lines : dict
        ``{path: line}`` (1-based) for every mapping key and sequence item, where ``path`` is
        the tuple of keys and indices from the root; ``lines[()]`` is the document's first line.

    Raises
    ------
    ManifestError
        Not YAML, several documents, or a key given twice in one mapping (with both lines).
    """
    text, name = _read(source, name)
    loader = _Loader(text)
    try:
        node = loader.get_single_node()
        lines: LineMap = {}
        if node is not None:
            lines[()] = node.start_mark.line + 1
            _walk(loader, node, (), lines, name)
            data = loader.construct_document(node)
        else:
            data = None
    except _AliasRefused as e:
        raise ManifestError(
            f"YAML aliases are not accepted (found *{e.anchor}); write the value out in full",
            path=name,
            line=e.line,
        ) from None
    except yaml.MarkedYAMLError as e:
        mark = e.problem_mark or e.context_mark
        what = " ".join(str(p) for p in (e.context, e.problem) if p)
        raise ManifestError(
            f"invalid YAML: {what}", path=name, line=None if mark is None else mark.line + 1
        ) from None
    except yaml.YAMLError as e:
        raise ManifestError(f"invalid YAML: {e}", path=name) from None
    finally:
        loader.dispose()
    return data, lines


def _walk(loader: _Loader, node, path: KeyPath, lines: LineMap, name: str) -> None:
    if isinstance(node, yaml.ScalarNode):
        _check_integer(loader, node, name)
    elif isinstance(node, yaml.MappingNode):
        seen: dict[Any, int] = {}
        for key_node, value_node in node.value:
            if key_node.tag == "tag:yaml.org,2002:merge":
                continue
            _walk(loader, key_node, path, {}, name)
            key = loader.construct_object(key_node, deep=True)
            try:
                hash(key)
            except TypeError:
                raise ManifestError(
                    "expected a plain key (string or number), found a collection",
                    path=name,
                    line=key_node.start_mark.line + 1,
                ) from None
            line = key_node.start_mark.line + 1
            if key in seen:
                raise ManifestError(
                    f"key {key!r} given twice in one mapping (first on line {seen[key]})",
                    path=name,
                    line=line,
                )
            seen[key] = line
            lines[(*path, key)] = line
            _walk(loader, value_node, (*path, key), lines, name)
    elif isinstance(node, yaml.SequenceNode):
        for i, item in enumerate(node.value):
            lines[(*path, i)] = item.start_mark.line + 1
            _walk(loader, item, (*path, i), lines, name)


def line_of(lines: Mapping, path: Iterable) -> int | None:
    """Line of ``path``, or of its nearest recorded ancestor; ``None`` if nothing is known."""
    path = tuple(path)
    while True:
        if path in lines:
            return lines[path]
        if not path:
            return None
        path = path[:-1]


def _where(path: KeyPath) -> str:
    if not path:
        return "the document"
    out = ""
    for p in path:
        out += f"[{p}]" if isinstance(p, int) else (f".{p}" if out else str(p))
    return out


def require_mapping(value, path: Iterable, lines: Mapping, *, name: str) -> dict:
    """``value`` if it is a mapping (``None`` counts as empty), else a ManifestError."""
    path = tuple(path)
    if value is None:
        return {}
    if not isinstance(value, dict):
        raise ManifestError(
            f"{_where(path)}: expected a mapping of keys, found {type(value).__name__}",
            path=name,
            line=line_of(lines, path),
        )
    return value


def check_keys(
    mapping: Mapping,
    allowed: Iterable[str],
    path: Iterable,
    lines: Mapping,
    *,
    name: str,
    required: Iterable[str] = (),
) -> None:
    """Raise ManifestError on the first unknown key of ``mapping`` or a missing required one.

    Parameters
    ----------
    mapping : mapping
        The parsed mapping found at ``path``.
    allowed : iterable of str
        Keys that may appear.
    path : tuple
        Where ``mapping`` is in the document (as in :func:`load_yaml`'s ``lines``).
    lines : dict
        From :func:`load_yaml`.
    name : str
        The file, as messages should name it.
    required : iterable of str
        Keys that must appear.
    """
    path = tuple(path)
    allowed = list(allowed)
    for key in mapping:
        if key not in allowed:
            raise ManifestError(
                f"{_where(path)}: unknown key {key!r}; expected one of {sorted(allowed)}",
                path=name,
                line=line_of(lines, (*path, key)),
            )
    for key in required:
        if key not in mapping:
            raise ManifestError(
                f"{_where(path)}: missing required key {key!r}",
                path=name,
                line=line_of(lines, path),
            )
