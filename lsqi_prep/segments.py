"""Segments of a model set: runs of models between topology events (separations, jettisons).

A topology event is where the set of points changes from one model to the next in flight
order (among the points the models were read for), or where the manifest names one
(``segments:`` with ``from`` and ``event``).  Between events the models describe the same
structure, so they can share fit gridpoints and their modes can be followed from one model to
the next; across an event part of the structure leaves (or arrives), and a transition there is
judged as an event (:mod:`lsqi_prep.check.modelset`).

:func:`plan_segments` turns a manifest and its models' point sets into :class:`Segment`
records; :func:`starts_segment` is the same rule for one model at a time (used while the
models are read, for ``modes: {track: true}``).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

import numpy as np

from .arrays import frozen
from .manifest import Manifest, SegmentSpec

__all__ = ["Event", "Segment", "event_between", "plan_segments", "segment_of", "starts_segment"]


@dataclasses.dataclass(frozen=True, eq=False)
class Event:
    """What happens between two consecutive models of different segments.

    Attributes
    ----------
    before, after : str
        The last model before the event and the first after it.
    label : str
        The manifest's name for it (``event:``), else ``"separation"`` (points leave, none
        arrive) or ``"topology change"``.
    named : bool
        Whether the manifest names it.
    leaving, arriving : (n,) int64
        Points of ``before`` that ``after`` lacks, and the other way round (sorted).
    """

    before: str
    after: str
    label: str
    named: bool
    leaving: np.ndarray
    arriving: np.ndarray

    @property
    def topology_changed(self) -> bool:
        return bool(self.leaving.size or self.arriving.size)

    def describe(self) -> str:
        """``"booster separation at t112: 104 grids leave"``."""
        parts = []
        if self.leaving.size:
            parts.append(f"{self.leaving.size} grids leave")
        if self.arriving.size:
            parts.append(f"{self.arriving.size} grids arrive")
        what = ", ".join(parts) if parts else "the grids stay"
        return f"{self.label} at {self.after}: {what}"


@dataclasses.dataclass(frozen=True, eq=False)
class Segment:
    """A run of consecutive models between events.

    Attributes
    ----------
    name : str
        The named segment's name (with its first and last model when a detected event splits
        it), or ``"<first>..<last>"``.
    models : tuple of str
        In flight order.
    event : Event or None
        The event that starts it (None for the first segment).
    spec : SegmentSpec or None
        The named segment it belongs to (its modes and gridpoints), None for the models
        before the first named one.
    """

    name: str
    models: tuple
    event: Event | None
    spec: SegmentSpec | None


def _changed(before: np.ndarray, after: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    return np.setdiff1d(before, after), np.setdiff1d(after, before)


def starts_segment(man: Manifest, position: int, before, after) -> bool:
    """Whether model ``man.models[position]`` starts a segment, given the point ids of the
    model before it (``before``) and its own (``after``)."""
    if position == 0:
        return True
    name = man.models[position].name
    if any(s.first == name for s in man.segments):
        return True
    leaving, arriving = _changed(np.asarray(before), np.asarray(after))
    return bool(leaving.size or arriving.size)


def plan_segments(man: Manifest, point_ids: Sequence) -> tuple[Segment, ...]:
    """The segments of ``man``'s models.

    Parameters
    ----------
    man : Manifest
    point_ids : sequence of (n_j,) int
        Each model's points, in the manifest's (flight) order.

    Returns
    -------
    tuple of Segment
        In flight order; every model in exactly one.
    """
    names = [m.name for m in man.models]
    pts = [np.unique(np.asarray(p, dtype=np.int64)) for p in point_ids]
    firsts = {s.first: s for s in man.segments}
    pieces: list[tuple[list[str], Event | None, SegmentSpec | None]] = []
    spec = None
    for i, name in enumerate(names):
        named = firsts.get(name)
        if named is not None:
            spec = named
        if i > 0 and (named is not None or starts_segment(man, i, pts[i - 1], pts[i])):
            leaving, arriving = _changed(pts[i - 1], pts[i])
            if named is not None:
                label = named.event
            else:
                label = "separation" if leaving.size and not arriving.size else "topology change"
            event = Event(
                names[i - 1], name, label, named is not None, frozen(leaving), frozen(arriving)
            )
            pieces.append(([name], event, spec))
        elif i == 0:
            pieces.append(([name], None, spec))
        else:
            pieces[-1][0].append(name)
    split = {}
    for _, _, sp in pieces:
        if sp is not None:
            split[sp.name] = split.get(sp.name, 0) + 1
    out = []
    for models, event, sp in pieces:
        span = f"{models[0]}..{models[-1]}" if len(models) > 1 else models[0]
        if sp is None:
            name = span
        else:
            name = sp.name if split[sp.name] == 1 else f"{sp.name} {span}"
        out.append(Segment(name, tuple(models), event, sp))
    return tuple(out)


def segment_of(segments: Sequence[Segment], model: str) -> Segment:
    """The segment that holds ``model``."""
    return next(s for s in segments if model in s.models)


def event_between(segments: Sequence[Segment], a: str, b: str, points: dict) -> Event | None:
    """The event a transition ``a -> b`` crosses (None within one segment).

    Parameters
    ----------
    segments : sequence of Segment
    a, b : str
        Source and target model.
    points : dict of str to (n,) int
        Each model's point ids.

    Returns
    -------
    Event or None
        Labelled as the event that starts ``b``'s segment when ``b`` is its first model, else
        as detected; its points are those of ``a`` and ``b`` themselves.
    """
    sa, sb = segment_of(segments, a), segment_of(segments, b)
    if sa is sb:
        return None
    leaving, arriving = _changed(
        np.unique(np.asarray(points[a], dtype=np.int64)),
        np.unique(np.asarray(points[b], dtype=np.int64)),
    )
    ev = sb.event if sb.models[0] == b else None
    if ev is not None:
        label, named = ev.label, ev.named
    else:
        label = "separation" if leaving.size and not arriving.size else "topology change"
        named = False
    return Event(a, b, label, named, frozen(leaving), frozen(arriving))
