"""Nastran bulk data: the grid geometry and coordinate frames of a model.

:func:`read_geometry` reads GRID, GRDSET, CORD1R/C/S and CORD2R/C/S entries from a deck
(``.bdf``, ``.dat``, ``.blk``, ``.inc``) and its INCLUDE files and returns a
:class:`~lsqi_prep.geometry.Geometry`.  It holds no modes, so it is not a mode-set reader and
is not in the reader registry.

What is understood
------------------
- Small-field (8-character), large-field (``GRID*``, 16-character fields, ``*`` continuation
  lines) and free-field (comma-separated) entries, mixed within one entry.
- Tabs, expanded to the next field boundary (every 8 columns in small field; columns 9, 25,
  41, 57, 73 in large field).
- Continuation lines: a line whose first field starts with ``+`` (small-field line) or ``*``
  (large-field line), or is blank, continues the entry above it.  Markers are not matched:
  out-of-order continuations (the old "unsorted" style) are not supported.
- Reals in every Nastran form: ``1.``, ``.5``, ``1.5E+3``, ``1.5D+3``, ``2.9+7``,
  ``-3.6-05`` (read by the one Fortran-real parser, :func:`._fortran.parse_float`); a real
  field that is not finite is an error.  An integer in a real field is taken as its value.
- Text that is not UTF-8 is read as Latin-1 (comments in legacy decks); a field of an entry
  read here that is not ASCII is an error naming its line.
- ``$`` comments; ``INCLUDE 'name'`` (relative to the including file, or the working directory
  for a text buffer; the quoted name may run over several lines, which are joined after their
  blanks are stripped); ``BEGIN BULK`` and ``ENDDATA``.  When the top file has a
  ``BEGIN BULK`` line, everything before it (executive and case control, and INCLUDEs there)
  is skipped, and the bulk data must end with ``ENDDATA`` (in it or an included file: a deck
  without one may have been cut short); a file without one is read as pure bulk data (an
  include file).  ``BEGIN SUPER=n`` sections are read as bulk data; other ``BEGIN`` sections
  (``AUXMODEL``, ...) are skipped.
- Free-field lines (:mod:`._freefield`): a comma anywhere, or an equal sign in the first 10
  columns, makes the line free field; items are separated by commas, blanks, or both (COSMIC
  NASTRAN-95's rule; ``,,`` leaves a blank field); a line holds at most 8 data fields (4 after
  a ``*`` name or marker) and a continuation marker; more is an error on the entries read
  here.  NASTRAN-95's shorthands that copy the card above are expanded: ``=``, ``==``,
  ``*(i)``, ``=(n)``, ``%(e)``, ``/``, ``k)x``.
- GRDSET defaults for blank CP, CD, PS and SEID fields of GRID entries.
- Frames chained through RID (CORD2x) or through the CP frames of their grids (CORD1x),
  resolved in dependency order; CORD1x whose grids are absent are kept aside and are an error
  only when a grid needs them.
"""

from __future__ import annotations

import bisect
import dataclasses
import hashlib
import io
import math
import os
import re
from collections import defaultdict
from collections.abc import Iterator
from pathlib import Path

import numpy as np

from ..errors import ReadError, shown
from ..geometry import BASIC, Frame, Geometry
from . import _freefield
from ._fortran import parse_float

__all__ = ["read_geometry"]

Source = str | os.PathLike | io.TextIOBase

_CORD2 = {"CORD2R": "R", "CORD2C": "C", "CORD2S": "S"}
_CORD1 = {"CORD1R": "R", "CORD1C": "C", "CORD1S": "S"}
_WANTED = {"GRID", "GRDSET", *_CORD2, *_CORD1}
# Frame entries this reader does not implement: named in the message when a grid needs them.
_UNSUPPORTED_FRAMES = {"CORD3G", "CORD3R", "CORD4R"}

_INT = re.compile(r"[+-]?[0-9]{1,18}")
_BEGIN = re.compile(r"[ \t]*BEGIN\b(.*)", re.IGNORECASE)
_BEGIN_BULK = re.compile(r"^[ \t]*BEGIN[ \t]+BULK\b", re.IGNORECASE | re.MULTILINE)
_CEND = re.compile(r"^[ \t]*CEND\b", re.IGNORECASE | re.MULTILINE)
_LARGE_STOPS = (8, 24, 40, 56, 72, 80)


# --------------------------------------------------------------------------------- lines
@dataclasses.dataclass
class _State:
    files: list
    digests: list
    ended: bool = False


def _read_text(path: Path, digests: list) -> str:
    """The file's text; its SHA-256 is appended to ``digests``."""
    data = path.read_bytes()
    digests.append(hashlib.sha256(data).hexdigest())
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError:
        return data.decode("latin-1")  # comments in legacy decks; data fields are ASCII


def _include_name(first: str, lines, label: str, lineno: int) -> str:
    """The file name of an INCLUDE statement whose text after the keyword is ``first``."""
    rest = first.strip()
    if not rest.startswith("'"):
        name = rest.split("$", 1)[0].strip()
        if not name:
            raise ReadError(
                "INCLUDE: expected a file name in quotes, found nothing", path=label, line=lineno
            )
        return name
    parts, text = [], rest[1:]
    while True:
        end = text.find("'")
        if end >= 0:
            parts.append(text[:end].strip())
            break
        parts.append(text.strip())
        nxt = next(lines, None)
        if nxt is None:
            raise ReadError(
                "INCLUDE: expected the closing quote of the file name, found the end of the file",
                path=label,
                line=lineno,
            )
        text = nxt[1]
    return "".join(parts)


def _lines(
    text: str, label: str, base: Path, state: _State, stack: tuple, top: bool
) -> Iterator[tuple[str, int, str]]:
    """Yield ``(file, line number, text)`` of bulk-data lines, following INCLUDEs."""
    in_bulk = not (top and _BEGIN_BULK.search(text))
    skipping = False  # inside a BEGIN section that is not bulk data of the model
    lines = iter(enumerate(text.splitlines(), start=1))
    for lineno, raw in lines:
        if not in_bulk:
            if _BEGIN_BULK.match(raw):
                in_bulk = True
            continue
        head = raw[:7].upper()
        if head == "INCLUDE" and (len(raw) == 7 or raw[7] in " \t'"):
            name = _include_name(raw[7:], lines, label, lineno)
            if skipping:
                continue
            path = Path(name)
            if not path.is_absolute():
                path = base / path
            if not path.exists() and "\\" in name:
                path = base / Path(name.replace("\\", "/"))
            try:
                resolved = path.resolve()
                sub = _read_text(path, state.digests)
            except OSError as e:
                raise ReadError(
                    f"INCLUDE '{name}': cannot read {path}: {e.strerror or e}",
                    path=label,
                    line=lineno,
                ) from None
            if resolved in stack:
                raise ReadError(
                    f"INCLUDE '{name}': {path} includes itself (through "
                    f"{' -> '.join(str(p) for p in stack)})",
                    path=label,
                    line=lineno,
                )
            state.files.append(str(path))
            yield from _lines(sub, str(path), path.parent, state, (*stack, resolved), False)
            if state.ended:
                return
            continue
        m = _BEGIN.match(raw)
        if m:
            word = m.group(1).split("$", 1)[0].strip().upper()
            skipping = not (word.startswith("BULK") or word.startswith("SUPER"))
            continue
        if head[:7] == "ENDDATA":
            state.ended = True
            return
        if not skipping:
            yield label, lineno, raw


# --------------------------------------------------------------------------------- cards
@dataclasses.dataclass
class _Card:
    name: str
    path: str
    line: int
    large: bool
    fields: list = dataclasses.field(default_factory=list)
    starts: list = dataclasses.field(default_factory=list)  # (first field index, line number)
    extra: tuple | None = None  # (line, text) of free-field items beyond the line's width

    def add(self, data, lineno):
        self.starts.append((len(self.fields), lineno))
        self.fields += [d.strip() for d in data]

    def where(self, i: int | None = None) -> int:
        """Line number of data field ``i`` (of the first line when ``i`` is None)."""
        if i is None or i >= len(self.fields):
            return self.line
        k = bisect.bisect_right(self.starts, (i, float("inf"))) - 1
        return self.starts[k][1]

    def error(self, msg, i=None):
        return ReadError(f"{self.name}: {msg}", path=self.path, line=self.where(i))

    def get(self, i: int) -> str:
        return self.fields[i] if i < len(self.fields) else ""


def _expand_tabs(line: str, large: bool) -> str:
    if not large:
        return line.expandtabs(8)
    out = []
    col = 0
    for ch in line:
        if ch == "\t":
            stop = next((s for s in _LARGE_STOPS if s > col), col + 8 - col % 8)
            out.append(" " * (stop - col))
            col = stop
        else:
            out.append(ch)
            col += 1
    return "".join(out)


def _split(text: str, large: bool) -> list[str]:
    """The data fields of a fixed-field line (comment removed); markers are not kept."""
    if "\t" in text:
        text = _expand_tabs(text, large)
    if large:
        return [text[8:24], text[24:40], text[40:56], text[56:72]]
    return [text[k : k + 8] for k in range(8, 72, 8)]


def _fixed_fields(text: str) -> list[str]:
    """The ten fields of a fixed-field line, for a free-field line below that copies them."""
    large = _head(text).endswith("*") or text[:1] == "*"
    return [_head(text), *_split(text, large), text[72:80].strip()]


def _head(text: str) -> str:
    """Field 1 of a fixed-field line: the name, or a continuation marker."""
    head = text[:8]
    k = head.find("\t")
    return (head if k < 0 else head[:k]).strip()


def _wanted(name: str) -> bool:
    return name in _WANTED or name in _UNSUPPORTED_FRAMES


def _data(image: str | list[str], large: bool) -> tuple[list[str], list[str]]:
    """The data fields of a card image (a fixed-field line's text, or a free-field line's
    fields) and, for a free-field line, the items beyond the fields a line holds."""
    if isinstance(image, str):
        return _split(image, large), []
    width = 4 if large else 8
    data = image[1 : 1 + width]
    if len(data) < width:
        data += [""] * (width - len(data))
    return data, [f for f in image[2 + width :] if f]


def _cards(lines) -> list[_Card]:
    """The GRID, GRDSET and CORDxx entries among ``lines``, with their continuations."""
    cards: list[_Card] = []
    current: _Card | None = None
    images = _freefield.Cards(_wanted)
    for path, lineno, raw in lines:
        cut = raw.find("$")
        text = raw if cut < 0 else raw[:cut]
        if not text.strip():
            continue
        if _freefield.is_free(text):
            found = images.free(text, path, lineno)
        else:
            images.fixed(text, _fixed_fields)
            found = (text,)
        for image in found:
            head = _head(image) if isinstance(image, str) else image[0].strip()
            if not head or head[0] in "+*":  # a continuation line
                if current is not None:
                    data, extra = _data(image, head[:1] == "*" or (not head and current.large))
                    current.add(data, lineno)
                    if extra and current.extra is None:
                        current.extra = (lineno, ",".join(extra))
                continue
            name = head.upper()
            large = name.endswith("*")
            name = name.rstrip("*")
            if not _wanted(name):
                current = None
                continue
            current = _Card(name, path, lineno, large)
            data, extra = _data(image, large)
            current.add(data, lineno)
            if extra:
                current.extra = (lineno, ",".join(extra))
            cards.append(current)
    return cards


def _int(card: _Card, i: int, label: str, default=None, minimum=None):
    s = card.get(i)
    if not s:
        if default is None:
            raise card.error(f"field {i + 2} ({label}): expected an integer, found a blank", i)
        return default
    if not _INT.fullmatch(s):
        raise card.error(f"field {i + 2} ({label}): expected an integer, found {shown(s)}", i)
    v = int(s)
    if minimum is not None and v < minimum:
        raise card.error(f"field {i + 2} ({label}): expected an integer >= {minimum}, found {v}", i)
    return v


def _real(card: _Card, i: int, label: str, default: float = 0.0) -> float:
    """A real field, in any form Nastran reads (``1.``, ``.5``, ``2.9+7``, ``1.D-3``, ...)."""
    s = card.get(i)
    if not s:
        return default
    try:
        value = parse_float(s) if s.isascii() else None
    except ValueError:
        value = None
    if value is None or not math.isfinite(value):
        raise card.error(f"field {i + 2} ({label}): expected a real number, found {shown(s)}", i)
    return value


def _check_width(card: _Card, n: int):
    if card.extra is not None:
        line, text = card.extra
        raise ReadError(
            f"{card.name}: free-field line holds more fields than a line can "
            f"(expected at most 8, or 4 in large field), found extra {shown(text)}",
            path=card.path,
            line=line,
        )
    for i in range(n, len(card.fields)):
        if card.fields[i]:
            raise card.error(
                f"field {i + 2}: expected at most {n} data fields, found {shown(card.fields[i])}",
                i,
            )


@dataclasses.dataclass
class _Grid:
    cp: int | None
    x: tuple
    cd: int | None
    ps: str | None
    seid: int | None
    card: _Card

    def data(self):
        return (self.cp, self.x, self.cd, self.ps, self.seid)


def _parse_grid(card: _Card) -> tuple[int, _Grid]:
    _check_width(card, 8)
    gid = _int(card, 0, "ID", minimum=1)
    cp = _int(card, 1, "CP", default=-99, minimum=0)
    x = tuple(_real(card, 2 + k, f"X{k + 1}") for k in range(3))
    cd = _int(card, 5, "CD", default=-99, minimum=-1)
    ps = card.get(6)
    if ps and not re.fullmatch(r"[0-6]+", ps):
        raise card.error(f"field 8 (PS): expected component digits 1-6, found {shown(ps)}", 6)
    seid = _int(card, 7, "SEID", default=-99, minimum=-1)
    return gid, _Grid(_blank(cp), x, _blank(cd), ps or None, _blank(seid), card)


def _blank(v):
    return None if v == -99 else v


@dataclasses.dataclass
class _FrameSpec:
    cid: int
    kind: str
    card: _Card
    rid: int = 0  # CORD2x
    points: tuple = ()  # CORD2x: A, B, C in RID coordinates
    grids: tuple = ()  # CORD1x: G1, G2, G3
    first: int = 0  # field index of the CID, for messages

    def label(self):
        return f"{self.card.name} {self.cid} ({self.card.path}, line {self.card.where(self.first)})"

    def data(self):
        return (self.kind, self.rid, self.points, self.grids, self.card.name)


def _parse_frames(card: _Card) -> list[_FrameSpec]:
    if card.name in _CORD2:
        _check_width(card, 11)
        cid = _int(card, 0, "CID", minimum=1)
        rid = _int(card, 1, "RID", default=0, minimum=0)
        labels = ("A1", "A2", "A3", "B1", "B2", "B3", "C1", "C2", "C3")
        v = [_real(card, 2 + k, lab) for k, lab in enumerate(labels)]
        pts = (tuple(v[0:3]), tuple(v[3:6]), tuple(v[6:9]))
        return [_FrameSpec(cid, _CORD2[card.name], card, rid=rid, points=pts)]
    _check_width(card, 8)
    out = []
    for first in (0, 4):
        if first == 4 and not any(card.get(4 + k) for k in range(4)):
            break
        suffix = "A" if first == 0 else "B"
        cid = _int(card, first, f"CID{suffix}", minimum=1)
        gs = tuple(_int(card, first + 1 + k, f"G{k + 1}{suffix}", minimum=1) for k in range(3))
        if len(set(gs)) < 3:
            raise card.error(
                f"field {first + 3}: expected three distinct grids, found {gs}", first + 1
            )
        out.append(_FrameSpec(cid, _CORD1[card.name], card, grids=gs, first=first))
    return out


# --------------------------------------------------------------------------------- assembly
def _collect(cards):
    grids: dict[int, _Grid] = {}
    specs: dict[int, _FrameSpec] = {}
    unsupported: dict[int, _Card] = {}
    grdset: _Grid | None = None
    for card in cards:
        if card.name == "GRID":
            gid, g = _parse_grid(card)
            old = grids.get(gid)
            if old is None:
                grids[gid] = g
            elif old.data() != g.data():
                raise card.error(
                    f"grid {gid} is defined twice with different data (first "
                    f"at {old.card.path}, line {old.card.line}): expected one "
                    "definition per grid id"
                )
        elif card.name == "GRDSET":
            _check_width(card, 8)
            g = _Grid(
                _int(card, 1, "CP", default=0, minimum=0),
                (),
                _int(card, 5, "CD", default=0, minimum=-1),
                card.get(6) or None,
                _int(card, 7, "SEID", default=0, minimum=-1),
                card,
            )
            if grdset is not None and grdset.data() != g.data():
                raise card.error(
                    "a second GRDSET with different data (first at "
                    f"{grdset.card.path}, line {grdset.card.line}): expected "
                    "at most one"
                )
            grdset = g
        elif card.name in _UNSUPPORTED_FRAMES:
            cid = _int(card, 0, "CID", minimum=1)
            unsupported[cid] = card
        else:
            for spec in _parse_frames(card):
                old = specs.get(spec.cid)
                if old is None:
                    specs[spec.cid] = spec
                elif old.data() != spec.data():
                    raise card.error(
                        f"frame {spec.cid} is defined twice with different data "
                        f"(first by {old.label()}): expected unique frame ids",
                        spec.first,
                    )
    if grdset is not None:
        for g in grids.values():
            g.cp = grdset.cp if g.cp is None else g.cp
            g.cd = grdset.cd if g.cd is None else g.cd
            g.ps = grdset.ps if g.ps is None else g.ps
            g.seid = grdset.seid if g.seid is None else g.seid
    for g in grids.values():
        g.cp = 0 if g.cp is None else g.cp
        g.cd = 0 if g.cd is None else g.cd
        g.seid = 0 if g.seid is None else g.seid
    return grids, specs, unsupported


def _grid_frame_error(g: _Grid, gid: int, field: str, cid: int, unres, unsupported):
    i = 1 if field == "CP" else 5
    if cid in unres:
        why = f"it cannot be resolved: {unres[cid]}"
    elif cid in unsupported:
        why = f"it is defined by {unsupported[cid].name}, which this reader does not support"
    else:
        why = "no CORD1R/C/S or CORD2R/C/S entry defines it"
    if g.card.get(i) == "":
        field += ", from GRDSET"
    return ReadError(
        f"GRID {gid}: field {i + 2} ({field}): frame {cid} is needed but {why}",
        path=g.card.path,
        line=g.card.where(i),
    )


def _resolve(specs: dict[int, _FrameSpec], grids: dict[int, _Grid], unsupported):
    """Frames in dependency order: ``(frames, unresolved reasons)``."""
    deps: dict[int, set] = {}
    unres: dict[int, str] = {}
    for cid, s in specs.items():
        if s.grids:
            missing = [g for g in s.grids if g not in grids]
            if missing:
                unres[cid] = f"{s.label()} refers to grid(s) {missing}, absent from the deck"
                deps[cid] = set()
                continue
            deps[cid] = {grids[g].cp for g in s.grids} - {0}
            for g in s.grids:
                cp = grids[g].cp
                if cp and cp not in specs:
                    raise _grid_frame_error(grids[g], g, "CP", cp, unres, unsupported)
        else:
            if s.rid and s.rid not in specs:
                why = (
                    f"it is defined by {unsupported[s.rid].name}, which this reader does "
                    "not support"
                    if s.rid in unsupported
                    else "no entry defines it"
                )
                raise s.card.error(
                    f"frame {cid}: field 3 (RID): reference frame {s.rid} is needed but {why}",
                    s.first + 1,
                )
            deps[cid] = {s.rid} - {0}
    users = defaultdict(list)
    for cid, d in deps.items():
        for r in d:
            users[r].append(cid)
    # A frame built on an unresolvable one is unresolvable too.
    todo = list(unres)
    while todo:
        bad = todo.pop()
        for u in users[bad]:
            if u not in unres:
                unres[u] = f"{specs[u].label()} depends on frame {bad}: {unres[bad]}"
                todo.append(u)
    indeg = {c: len(d) for c, d in deps.items() if c not in unres}
    ready = [c for c, k in indeg.items() if k == 0]
    frames: dict[int, Frame] = {}
    positions: dict[int, np.ndarray] = {}

    def grid_xyz(gid):
        if gid not in positions:
            g = grids[gid]
            positions[gid] = frames[g.cp].to_basic(g.x) if g.cp else np.array(g.x)
        return positions[gid]

    frames[0] = BASIC
    while ready:
        cid = ready.pop()
        s = specs[cid]
        try:
            if s.grids:
                pts = [grid_xyz(g) for g in s.grids]
            else:
                pts = [frames[s.rid].to_basic(p) for p in s.points]
            frames[cid] = Frame.from_points(cid, s.kind, *pts)
        except ValueError as e:
            raise s.card.error(f"frame {cid}: {e}", s.first) from None
        for u in users[cid]:
            if u in indeg:
                indeg[u] -= 1
                if indeg[u] == 0:
                    ready.append(u)
    left = [c for c in indeg if c not in frames]
    if left:
        # Walk dependencies inside the unresolved set until a frame repeats: that is a cycle.
        path, seen, c = [], {}, left[0]
        while c not in seen:
            seen[c] = len(path)
            path.append(c)
            c = next(d for d in deps[c] if d in indeg and d not in frames)
        cycle = path[seen[c] :] + [c]
        raise ReadError(
            "coordinate frames refer to each other in a cycle: "
            + " -> ".join(specs[k].label() for k in cycle)
            + "; expected every frame to rest on the basic frame",
            path=specs[cycle[0]].card.path,
            line=specs[cycle[0]].card.where(specs[cycle[0]].first),
        )
    return frames, unres


def _build(cards, files, digests) -> Geometry:
    grids, specs, unsupported = _collect(cards)
    frames, unres = _resolve(specs, grids, unsupported)
    ids = np.array(sorted(grids), dtype=np.int64)
    n = ids.size
    local = np.empty((n, 3))
    cp = np.empty(n, dtype=np.int64)
    cd = np.empty(n, dtype=np.int64)
    seid = np.empty(n, dtype=np.int64)
    ps = []
    for k, gid in enumerate(ids.tolist()):
        g = grids[gid]
        for field, cid in (("CP", g.cp), ("CD", g.cd)):
            if cid not in frames and not (field == "CD" and cid == -1):
                raise _grid_frame_error(g, gid, field, cid, unres, unsupported)
        local[k] = g.x
        cp[k], cd[k], seid[k] = g.cp, g.cd, g.seid
        ps.append(g.ps or "")
    xyz = local.copy()
    for cid in np.unique(cp).tolist():
        if cid:
            sel = cp == cid
            xyz[sel] = frames[cid].to_basic(local[sel])
    needed = set(cp.tolist()) | set(cd.tolist())
    skipped = {c: why for c, why in unres.items() if c not in needed}
    return Geometry(
        ids,
        xyz,
        cp,
        cd,
        frames,
        ps=np.array(ps, dtype=str),
        seid=seid,
        files=tuple(files),
        unresolved_frames=skipped,
        sha256=tuple(digests),
    )


def read_geometry(source: Source) -> Geometry:
    """The grids and frames of a Nastran deck.

    Parameters
    ----------
    source : path or text buffer
        The top file (a full deck with executive and case control, or pure bulk data).
        INCLUDE names are resolved relative to the including file; for a text buffer, relative
        to the working directory.

    Returns
    -------
    Geometry
        Grids by ascending id, positions in basic, every resolvable frame.

    Raises
    ------
    ReadError
        Naming the file, line, entry and field: a field that is not a number, a grid defined
        twice with different data, an undefined or unresolvable CP/CD/RID frame, a cycle of
        frame references, degenerate frame points, an unreadable INCLUDE, or a deck with
        case control but no BEGIN BULK.
    """
    digests: list = []
    if isinstance(source, io.TextIOBase):
        label = getattr(source, "name", "<stream>")
        text, base = source.read(), Path.cwd()
        digests.append("")
    else:
        path = Path(source)
        label = str(source)
        try:
            text = _read_text(path, digests)
        except OSError as e:
            raise ReadError(f"cannot read the deck: {e.strerror or e}", path=label) from None
        base = path.parent
    bulk = _BEGIN_BULK.search(text)
    if not bulk:
        m = _CEND.search(text)
        if m:
            line = text.count("\n", 0, m.start()) + 1
            raise ReadError(
                "found CEND (case control) but no BEGIN BULK: expected a BEGIN "
                "BULK line before the bulk data",
                path=label,
                line=line,
            )
    state = _State(files=[label], digests=digests)
    stack = () if isinstance(source, io.TextIOBase) else (Path(source).resolve(),)
    cards = _cards(_lines(text, label, base, state, stack, True))
    if bulk and not state.ended:
        # A deck ends its bulk data with ENDDATA; without one, the end of the file may be a
        # cut (grids and frames lost with no other sign).
        raise ReadError(
            f"the bulk data (BEGIN BULK on line {text.count(chr(10), 0, bulk.start()) + 1}) "
            "ends with the file, without ENDDATA: expected an ENDDATA line after it (the file "
            "was cut short? add ENDDATA if the deck is complete)",
            path=label,
            line=text.count("\n") + (not text.endswith("\n")),
        )
    return _build(cards, state.files, state.digests)
