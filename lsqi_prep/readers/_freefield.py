"""Free-field bulk data: a line's fields, and the card images its shorthands stand for.

A bulk-data line is free field when it holds a comma (MSC, NX) or an equal sign in its first
10 columns (COSMIC NASTRAN-95).  Its items are separated by a comma, by blanks, or by a comma
with blanks around it; two commas with nothing (or blanks) between them leave a blank field.
So ``GRID,  1  1  5.0   0.0  0.5,, 345`` is GRID 1, CP 1, X 5.0 0.0 0.5, a blank CD, PS 345.

COSMIC NASTRAN-95 (User's Manual section 2.4.1.2) also generates cards from the one above:

- ``=`` in a field copies that field of the card above; ``==`` copies it and every field after;
- ``*(i)`` (or ``*i``) is the field of the card above plus ``i`` (integer or real);
- ``=(n)`` (or ``=n``) first on a line generates ``n`` cards: each is the one before it plus the
  increments of the ``*(i)`` fields, those on the line or, on a line of ``=(n)`` alone, those of
  the card above; ``%(e)`` on such a line makes the field reach ``e`` on the last card;
- ``/`` repeats the item before it (``*(1),///`` is ``*(1),*(1),*(1),*(1)``);
- ``k)x`` puts ``x`` in field ``k`` (the fields skipped are blank); ``)+abc`` is ``10)+abc``;
  ``)`` first on a line puts field 10 of the card above in field 1;
- a continuation marker ``+a-n`` in field 1 or 10 counts up by one per generated card.

MSC's replication writes ``*i`` and ``=n`` without brackets, in 8-column fields: a line of
shorthands without commas whose items each lie within one 8-column field is split by columns,
so that its blank fields stay fields.

Fields are strings, as written; a generated real is written with full precision (NASTRAN-95
rounds it into 8 characters).  The card above is the one before in the file, whatever its name,
so every line is remembered; only lines that need it are split.
"""

from __future__ import annotations

import re
from collections.abc import Callable

from ..errors import ReadError, shown
from ._fortran import parse_float

#: Fields of a small-field card image: the name (or continuation marker), 8 data, field 10.
WIDTH = 10

_SEPARATORS = re.compile(r"[ ,]+")
_BRACKETED = re.compile(r"\(([^()]*)\)")
_INT = re.compile(r"[+-]?[0-9]{1,18}")
_REPEAT = re.compile(r"=\(?([0-9]{1,18})\)?")
#: Cards one '=(n)' may generate: more is taken for a damaged count, not a model.
MAX_REPEAT = 1_000_000
_INCREMENT = re.compile(r"\*\(?([^()]+?)\)?")
_END = re.compile(r"%\(([^()]+)\)")
_INDEXED = re.compile(r"([0-9]+)?\)(.*)")
_MARKER = re.compile(r"(\+[^-]*-)([0-9]+)")


def is_free(text: str) -> bool:
    """Whether a bulk-data line (comment removed) is free field."""
    return "," in text or "=" in text[:10]


def has_shorthand(text: str) -> bool:
    """Whether a free-field line may refer to the card above (``=``, ``*(``, ``/``, ...)."""
    return "=" in text or "/" in text or "%" in text or ")" in text or "*(" in text


def split(text: str) -> list[str]:
    """The items of a free-field line, a blank field where two commas enclose nothing."""
    text = text.replace("\t", " ").strip()
    items = [s.strip() for s in text.split(",")]
    if "//" not in text and not any(" " in s for s in items):
        return items  # commas only (MSC's free field): the common case, kept fast
    # Blanks inside brackets belong to the item: '*( 1 )' is '*(1)'.
    text = _BRACKETED.sub(lambda m: "(" + m.group(1).strip() + ")", text)
    items, pos = [], 0
    for m in _SEPARATORS.finditer(text):
        items.append(text[pos : m.start()])
        items += [""] * max(m.group().count(",") - 1, 0)
        pos = m.end()
    items.append(text[pos:])
    out = []
    for item in items:
        if len(item) > 1 and set(item) == {"/"}:
            out += ["/"] * len(item)  # '///' is three repeats
        else:
            out.append(item)
    return out


class Cards:
    """Card images of the lines of a bulk-data section, in order.

    Parameters
    ----------
    needed : callable
        ``needed(name)`` tells whether cards of that name (field 1, upper case) are read; of
        the others only the name is returned, and their fields are split only when a later
        line refers to them.
    """

    def __init__(self, needed: Callable[[str], bool]):
        self.needed = needed
        self._above: list[str] | None = None  # the image of the card above
        # or the line it comes from and how to split it, when not split yet
        self._above_line: tuple[str, Callable[[str], list[str]]] | None = None
        self._steps: dict[int, float | int] = {}  # increments set by the card above

    def fixed(self, text: str, fields: Callable[[str], list[str]]) -> None:
        """A fixed-field line was read (``fields(text)`` splits it): it is the card above for
        the next line."""
        self._above, self._above_line, self._steps = None, (text, fields), {}

    def free(self, text: str, path: str, line: int) -> list[list[str]]:
        """The card images of a free-field line (comment removed); several for ``=(n)``."""
        if not has_shorthand(text):
            head = text.replace("\t", " ").lstrip().split(",", 1)[0].split(" ", 1)[0]
            self._steps = {}
            if head and head[0] not in "+*" and not self.needed(head.upper().rstrip("*")):
                self._above, self._above_line = None, (text, split)
                return [[head]]
            self._above, self._above_line = split(text), None
            return [self._above]
        items = split(text) if "," in text or not _aligned(text) else _columns(text)
        name = items[0]
        if name.startswith("=") or name == ")":
            try:
                above = self._card_above()
            except ValueError as e:
                raise ReadError(str(e), path=path, line=line) from None
            name = above[WIDTH - 1] if name == ")" else above[0]
        wanted = not name or name[0] in "+*" or self.needed(name.upper().rstrip("*"))
        try:
            images = self._expand(items)
        except ValueError as e:
            if wanted:
                raise ReadError(
                    f"free-field shorthand in {shown(text.strip())}: {e}", path=path, line=line
                ) from None
            images = [[name]]  # a card that is not read: what it would hold does not matter
        self._above, self._above_line = images[-1], None
        return images

    def _card_above(self) -> list[str]:
        if self._above_line is not None:
            text, fields = self._above_line
            self._above, self._above_line = fields(text), None
        if self._above is None:
            raise ValueError("expected a card above to copy fields from, found none")
        return (self._above + [""] * WIDTH)[:WIDTH]

    # ------------------------------------------------------------------ shorthands
    def _expand(self, items: list[str]) -> list[list[str]]:
        first = items[0]
        own = not (first.startswith("=") or first == ")")
        if own:
            self._steps = {}  # a card of its own: the increments of the card above are dropped
            if not any(map(_special, items[1:])):
                return [items]
        if own and not any(i in ("=", "==") or i.startswith(("*", "%")) for i in items[1:]):
            above = [""] * WIDTH  # only '/' and 'k)x': nothing is taken from the card above
        else:
            above = self._card_above()
        if first == "==":
            return [list(above)]
        repeat = _REPEAT.fullmatch(first)
        card = list(above)
        if own:
            card[0] = first
        elif first == ")":
            card[0] = above[WIDTH - 1]
        steps: dict[int, float | int] = {}
        ends: dict[int, float] = {}
        k, last, rest, i = 1, None, items[1:], 0
        while i < len(rest):
            item, i = rest[i], i + 1
            if item == "/":
                if last is None:
                    raise ValueError("'/' repeats the item before it, found none")
                item = last
            last = item
            if item == "==":
                k = WIDTH
                break
            if k >= WIDTH:
                if item:
                    raise ValueError(f"expected at most {WIDTH} fields, found more")
                continue
            indexed = _INDEXED.fullmatch(item) if ")" in item else None
            if indexed is not None:
                to = int(indexed.group(1)) if indexed.group(1) else WIDTH
                value = indexed.group(2)
                if not value and i < len(rest):
                    value, i = rest[i], i + 1
                if not k + 1 <= to <= WIDTH:
                    raise ValueError(f"{shown(item)}: expected a field number from {k + 1} to 10")
                card[k : to - 1] = [""] * (to - 1 - k)
                card[to - 1] = value
                k = to
                continue
            if item.startswith("*"):
                m = _INCREMENT.fullmatch(item)
                if m is None:
                    raise ValueError(f"expected '*(increment)', found {shown(item)}")
                steps[k] = _number(m.group(1), item)
                if repeat is None:
                    card[k] = _add(above[k], steps[k], k)
            elif item.startswith("%"):
                m = _END.fullmatch(item)
                if m is None or repeat is None:
                    raise ValueError(
                        "expected '%(end value)' on a line that starts with '=(n)', found "
                        f"{shown(item)}"
                    )
                ends[k] = _number(m.group(1), item)
            elif item != "=":  # '=': the field of the card above, already in place
                card[k] = item
            k += 1
        card[k:] = [""] * (WIDTH - k)
        if repeat is None:
            self._steps = steps
            return [_count_markers(card, above, 1) if steps else card]
        count = int(repeat.group(1))
        if not 1 <= count <= MAX_REPEAT:
            raise ValueError(
                f"{shown(first)}: expected a count of cards from 1 to {MAX_REPEAT}, found {count}"
            )
        if len(items) == 1:  # '=(n)' alone: the increments of the card above
            steps, card = dict(self._steps), list(above)
            if not steps:
                raise ValueError(
                    f"{shown(first)} alone repeats the increments of the card above, which has none"
                )
        for j, e in ends.items():
            steps[j] = (e - _number(above[j] or "0", above[j])) / count
        out = []
        for n in range(1, count + 1):
            img = list(card)
            for j, step in steps.items():
                img[j] = _add(above[j], step * n, j)
            out.append(_count_markers(img, above, n))
        self._steps = {}
        return out


def _aligned(text: str) -> bool:
    """Whether each item of a line without commas lies within an 8-column field of its own:
    then it is a fixed-field line with shorthands (MSC replication), blank fields included."""
    fields = [(m.start() // 8, (m.end() - 1) // 8) for m in re.finditer(r"\S+", text.expandtabs(8))]
    return all(a == b for a, b in fields) and len({a for a, _ in fields}) == len(fields)


def _columns(text: str) -> list[str]:
    items = [text.expandtabs(8)[k : k + 8].strip() for k in range(0, 80, 8)]
    while len(items) > 1 and not items[-1]:
        items.pop()
    return items


def _special(item: str) -> bool:
    return item in ("=", "==", "/") or item.startswith(("*", "%")) or ")" in item


def _number(text: str, item: str) -> float | int:
    t = text.strip()
    if _INT.fullmatch(t):
        return int(t)
    try:
        return parse_float(t)
    except ValueError:
        raise ValueError(f"{shown(item)}: expected a number, found {shown(text)}") from None


def _add(base: str, step, k: int) -> str:
    """Field ``k`` of the card above plus ``step``, written back as a field (a blank field
    counts as zero, as Nastran reads it)."""
    b = base.strip()
    if isinstance(step, int):
        if not b or _INT.fullmatch(b):
            return str(int(b or 0) + step)
        raise ValueError(
            f"field {k + 1} of the card above holds {shown(b)}: expected an integer for the "
            "integer increment (write a real increment with a decimal point)"
        )
    try:
        value = parse_float(b) if b else 0.0
    except ValueError:
        raise ValueError(
            f"field {k + 1} of the card above holds {shown(b)}: expected a number to increment"
        ) from None
    return repr(value + step)


def _count_markers(card: list[str], above: list[str], n: int) -> list[str]:
    """Continuation markers ``+a-k`` copied into fields 1 and 10 count up by ``n``; other
    text copied into field 10 is dropped, as NASTRAN-95 does when it generates cards."""
    for j in (0, WIDTH - 1):
        if card[j] != above[j]:
            continue
        m = _MARKER.fullmatch(above[j].strip())
        if m is not None:
            card[j] = f"{m.group(1)}{int(m.group(2)) + n}"
        elif j == WIDTH - 1:
            card[j] = ""
    return card
