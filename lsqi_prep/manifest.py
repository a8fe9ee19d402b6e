"""The build manifest (YAML): which models, modes, gridpoints and transitions.

Layout (format ``lsqi-prep-manifest/1``; paths are relative to the manifest)::

    format: lsqi-prep-manifest/1
    models:                       # in any order; the table stores them by flight time
      - name: t000
        time: 0.0                 # s
        source: t000.f06          # any readable mode-set file
        geometry: t000.bdf        # optional: bulk data with GRIDs and coordinate systems
        label: liftoff            # optional
        subcase: 1                # optional; required where the file holds several
        format: f06               # optional; detected from the extension or content
        eigenvalues: t000.f06     # optional companion eigenvalue source (generalized masses)
        mass_normalized: false    # optional explicit statement (for punch files without one)
        modes: {count: 8}         # optional: this model's own mode selection
    modes:                        # one of count / ids, optionally band_hz
      count: 16                   # the lowest 16 elastic modes
      ids: [7, 8, 9]              # or explicit mode ids
      band_hz: [0.5, 30.0]        # or a frequency band (with or without count)
      rigid_threshold: 1.0e-3     # rigid-body: f < threshold x first elastic frequency
      keep_rigid: false           # keep rigid-body modes as unconstrained columns
      observed: 0.1               # leave out elastic modes the fit components do not observe
      track: true                 # follow the first model's modes along its segment (MAC)
    gridpoints:
      ids: [1, 2, 3]              # explicit ids ...
      ranges: [[101, 153]]        # ... inclusive ranges (never expanded) ...
      file: grids.txt             # ... and/or a file of ids (lsqi_prep.ids)
      method: explicit            # or "auto": chosen from these candidates, with the options
                                  #   count, cond_below, selection, candidates, share
                                  #   (documented in lsqi_prep/gridpoints/plan.py)
    components: [2, 3]            # per grid point: 1..3 translations, 4..6 rotations
    length_scale: 1.0             # required when rotations are selected (m per rad): the
                                  #   rotational rows are multiplied by it everywhere
    segments:                     # optional: the model set between events, with their own
      - name: core                #   modes and gridpoints (see below)
        from: t112                # its first model; it runs to the next segment
        event: booster separation # the event that starts it
        modes: {count: 10}        # optional, replaces the top-level modes
        gridpoints: {method: auto}  # optional, replaces the top-level gridpoints
    transitions: sequential       # or a list of {from, to, energy_retention}, or a mapping:
    #   sequential: true
    #   energy_retention: 1.0     # default for every transition: a number or
    #                             #   {potential: .., kinetic: ..}
    #   overrides: [{from: t120, to: u125, energy_retention: 0.3}]
    dispersions:                  # optional: a dispersed (Monte Carlo) set, one table per id
      range: [1, 200]             # inclusive; or ids: [1, 2, 5], or file: ids.txt (one a line)
      nominal: 0                  # optional; default the first id (built too)
      gridpoints: joint           # one set for all (default), or "each" (per dispersion)
      sample: 20                  # joint selection over the nominal and 20 dispersions
                                  #   spread over the list (default: all of them)
      table: "d{dispersion:03d}.h5"   # file name of each table (default "{dispersion}.h5")

With ``dispersions``, the ``source``, ``eigenvalues`` and ``geometry`` paths may hold
``{dispersion}`` with a Python format spec (``d{dispersion:03d}/t060.f06``); a dispersion id
is an integer or a name of letters, digits, ``_``, ``-`` and ``.``.  An id written as text
(quoted, a line of the id file, ``nominal: "7"``) is the integer exactly when the text is
canonical decimal (``-?(0|[1-9][0-9]*)``): ``"-1"`` is -1, ``"007"`` stays the name ``007``
(:func:`lsqi_prep.ids.dispersion_id`).  A set holds at most 1,000,000 ids.  Every template
(paths and ``table``) is formatted with every id when the manifest is loaded, so a spec that
does not fit one id (``{dispersion:03d}`` and the name ``mc0012``) is a manifest error; each
dispersion is the manifest with its id put in (:meth:`Manifest.for_dispersion`), and its
files are checked then.

Integers are YAML 1.1's, read by :mod:`lsqi_prep.yamlutil`, which refuses the ones that are
not plain decimal (``010``, octal 8; ``0x10``; ``1_000``; ``1:30``, base 60) rather than read
them as another number: quote them for text (``ids: ["010"]``).

Unknown or duplicate keys are errors naming the file and line.

Mode selection (``modes``)
--------------------------
Rigid-body modes are classified by ``rigid_threshold`` (MATH.md section 5); the ones kept
(``keep_rigid`` or listed in ``ids``) get ``omega = 0`` exactly (MATH.md section 1).  Elastic
modes are taken in ascending frequency, within ``band_hz`` and up to ``count``.  With
``observed: X`` an elastic mode enters only when the fit components observe it: over the
points the fit may use (the gridpoint list, or the automatic selection's candidate pool), the
share of its motion in the fit components,
``||phi at the fit components|| / ||phi at the translations and the fit components||``, must
be at least X (values below 1e-6 of the mode's largest component, print precision, counted as
0).  An axial or torsion mode seen through lateral components has a share of about 0.  Kept
rigid-body modes are judged the same way (the axial translation and the roll of a stick model
are invisible laterally); a rigid basis that mixes them with the lateral ones can still leave
the fit rank deficient, and ``ids`` then names the modes.  The modes left out are reported
(build output, the table's provenance, ``check``).  With
``track: true`` the first model of each segment selects as above and every later model of the
segment takes the modes that continue the previous model's selection (one-to-one MAC matching
on the shared fit DOFs, :mod:`lsqi_prep.tracking`), so a mode crossing the edge of a count
window or a band between neighbours does not swap one physical mode for another.

A model's own ``modes`` replaces its segment's, and a segment's replaces the top-level one
(the whole mapping: keys are not merged).

Segments and events
-------------------
A segment is a run of models between topology events (a separation, a jettison).  Segments are
detected where the set of points changes from one model to the next (among the points the
models are read for), and can be named with ``segments:``; a named segment may hold several
detected ones (they share its choices).  Automatic gridpoints are chosen per segment by default
(``gridpoints: {share: segment}``), and ``check`` judges a transition into a new segment as an
event.  A model before the first named segment belongs to the top-level choices.
"""

from __future__ import annotations

import copy
import dataclasses
import functools
import hashlib
import io
import math
import string
from pathlib import Path

from .errors import ManifestError, SelectionError
from .gridpoints import SELECTION_METHODS
from .ids import MAX_DISPERSIONS, IdSet, dispersion_id, read_dispersion_ids, read_id_file
from .textio import read_text
from .yamlutil import check_keys, line_of, load_yaml, require_mapping

FORMAT = "lsqi-prep-manifest/1"

_MODEL_KEYS = (
    "name",
    "time",
    "source",
    "geometry",
    "label",
    "subcase",
    "format",
    "eigenvalues",
    "mass_normalized",
    "modes",
)
_TOP_KEYS = (
    "format",
    "models",
    "modes",
    "gridpoints",
    "components",
    "length_scale",
    "transitions",
    "segments",
    "description",
    "dispersions",
)
_MODE_KEYS = ("count", "ids", "band_hz", "rigid_threshold", "keep_rigid", "observed", "track")
_GRID_KEYS = (
    "ids",
    "ranges",
    "file",
    "method",
    "count",
    "cond_below",
    "selection",
    "candidates",
    "share",
)
_SEGMENT_KEYS = ("name", "from", "event", "modes", "gridpoints")
#: How models share automatically chosen gridpoints: one list per segment (default), per
#: model, or one list for all (the points every model has).
SHARE = ("segment", "model", "all")
_SELECTION_KEYS = ("method", "refine", "max_count")
_DISPERSION_KEYS = ("ids", "range", "file", "nominal", "gridpoints", "sample", "table")
#: The model paths that may hold ``{dispersion}``.
_TEMPLATED = ("source", "eigenvalues", "geometry")
_CANDIDATE_KEYS = ("radius", "axis_point", "axis_direction", "box", "load_path", "exclude", "force")


@dataclasses.dataclass(frozen=True)
class ModeSelection:
    """``modes:``: which modes of a model take part (see the module docstring).

    Attributes
    ----------
    count : int or None
        The lowest ``count`` elastic modes (after ``band_hz`` and ``observed``).
    ids : tuple of int or None
        Exactly these modes (rigid or not), in this order.
    band_hz : (float, float) or None
        Elastic modes with frequency in ``[low, high]`` Hz.
    rigid_threshold : float
        Rigid-body rule: frequency below this times the first elastic frequency.
    keep_rigid : bool
        Keep the rigid-body modes (unconstrained columns, omega = 0).
    observed : float or None
        Least share of an elastic mode's motion in the fit components (None: no such rule).
    track : bool
        Follow the segment's first model's selection by MAC along the segment.
    """

    count: int | None = None
    ids: tuple[int, ...] | None = None
    band_hz: tuple[float, float] | None = None
    rigid_threshold: float = 1e-3
    keep_rigid: bool = False
    observed: float | None = None
    track: bool = False


@dataclasses.dataclass(frozen=True)
class ModelSpec:
    name: str
    time: float
    source: Path
    geometry: Path | None = None
    label: str = ""
    subcase: int | None = None
    format: str | None = None
    eigenvalues: Path | None = None
    mass_normalized: bool = False
    line: int | None = None
    modes: ModeSelection | None = None

    def paths(self) -> tuple[Path, ...]:
        """Every input file of the model: source, companion, geometry (those given)."""
        return tuple(p for p in (self.source, self.eigenvalues, self.geometry) if p is not None)


@dataclasses.dataclass(frozen=True)
class AutoOptions:
    """The options of ``gridpoints: {method: auto}`` (see :mod:`lsqi_prep.gridpoints`).

    Attributes
    ----------
    method : str
        Selection engine: ``"dopt"``, ``"efi"`` or ``"qr"``.
    count : int or None
        Points to choose (None with ``cond_below``, or for the default ``ceil(1.5 k)`` rows).
    cond_below : float or None
        Choose the fewest points whose worst per-model condition number is <= this.
    max_count : int or None
        Upper bound on the points tried with ``cond_below``.
    refine : bool or "auto"
        Condition-number exchange pass after the greedy selection.
    share : str
        Which models share one list: ``"segment"`` (default), ``"model"`` or ``"all"``.
    radius, axis_point, axis_direction, box
        Geometric candidate filters (basic frame).
    load_path : tuple of int or None
        Named load-path grids, united with the pool.
    exclude, force : tuple of int
        Never / always chosen (forced points first).
    """

    method: str = "dopt"
    count: int | None = None
    cond_below: float | None = None
    max_count: int | None = None
    refine: bool | str = "auto"
    share: str = "segment"
    radius: float | None = None
    axis_point: tuple = (0.0, 0.0, 0.0)
    axis_direction: tuple = (1.0, 0.0, 0.0)
    box: tuple | None = None
    load_path: tuple | None = None
    exclude: tuple = ()
    force: tuple = ()

    def override(self, **changes) -> AutoOptions:
        """A copy with the non-None ``changes``; a count replaces cond_below and vice versa."""
        changes = {k: v for k, v in changes.items() if v is not None}
        if "count" in changes:
            changes.setdefault("cond_below", None)
        if "cond_below" in changes:
            changes.setdefault("count", None)
        if changes.get("method") is not None and changes["method"] not in SELECTION_METHODS:
            raise SelectionError(
                f"method: expected one of {SELECTION_METHODS}, found {changes['method']!r}"
            )
        if changes.get("share") is not None and changes["share"] not in SHARE:
            raise SelectionError(f"share: expected one of {SHARE}, found {changes['share']!r}")
        return dataclasses.replace(self, **changes)


@dataclasses.dataclass(frozen=True)
class GridpointSpec:
    """``gridpoints:``: the fit points, listed or chosen automatically.

    Attributes
    ----------
    method : str
        ``"explicit"`` (each model keeps the listed points it has) or ``"auto"``.
    points : IdSet
        The listed points (explicit), or the candidate pool (auto; empty: every point).
    auto : AutoOptions
        The automatic selection's options (defaults with ``method: explicit``).
    file : Path or None
        The id file the points were read from (``gridpoints: {file: ...}``).
    """

    method: str = "explicit"
    points: IdSet = IdSet()
    auto: AutoOptions = AutoOptions()
    file: Path | None = None

    def pool(self) -> IdSet | None:
        """The points a fit may use: the listed points (explicit), the candidate pool with
        the load-path and forced points (auto), or None for every point."""
        if self.method == "explicit":
            return self.points
        if not self.points and self.auto.load_path is None:
            return None
        extra = IdSet(tuple(self.auto.load_path or ()) + tuple(self.auto.force))
        return self.points | extra

    def reader_filter(self) -> list[int] | None:
        """The points worth reading (a reader's ``points=``), or None for every point."""
        pool = self.pool()
        return None if pool is None else pool.reader_filter()


@dataclasses.dataclass(frozen=True)
class SegmentSpec:
    """A named segment (``segments:``): models from ``first`` to the next segment's first.

    Attributes
    ----------
    name : str
    first : str
        Its first model.
    event : str
        The event that starts it ("" for a segment that starts with the first model).
    modes : ModeSelection or None
        Replaces the top-level ``modes`` for its models (None: the top-level one).
    gridpoints : GridpointSpec or None
        Replaces the top-level ``gridpoints`` (None: the top-level one).
    line : int or None
    """

    name: str
    first: str
    event: str = ""
    modes: ModeSelection | None = None
    gridpoints: GridpointSpec | None = None
    line: int | None = None


@dataclasses.dataclass(frozen=True)
class TransitionSpec:
    from_: str
    to: str
    energy_retention_v: float = 1.0
    energy_retention_t: float = 1.0


@dataclasses.dataclass(frozen=True)
class DispersionSpec:
    """``dispersions:``: the ids of a dispersed set and how it is built.

    Attributes
    ----------
    ids : tuple of int or str
        Every dispersion built, the nominal first, then in the order given.
    nominal : int or str
    gridpoints : str
        ``"joint"`` (one set chosen over the nominal and the sample) or ``"each"``.
    sample : int or None
        Dispersions besides the nominal that take part in a joint selection (None: all).
    table : str
        File name template of each table, relative to the output folder.
    line : int or None
    """

    ids: tuple
    nominal: int | str
    gridpoints: str = "joint"
    sample: int | None = None
    table: str = "{dispersion}.h5"
    line: int | None = None

    def table_name(self, dispersion) -> str:
        return _fill(self.table, dispersion)

    def selection_sample(self) -> tuple:
        """The ids a joint selection is made over: the nominal, then ``sample`` others spread
        evenly over the list (all of them when ``sample`` is None)."""
        rest = self.ids[1:]
        if self.sample is not None and self.sample < len(rest):
            pick = [
                round(i * (len(rest) - 1) / max(self.sample - 1, 1)) for i in range(self.sample)
            ]
            rest = tuple(rest[i] for i in dict.fromkeys(pick))
        return (self.nominal, *rest)


@dataclasses.dataclass(frozen=True)
class Manifest:
    path: Path
    text: str
    sha256: str
    models: tuple[ModelSpec, ...]
    modes: ModeSelection
    gridpoints: GridpointSpec
    components: tuple[int, ...]
    length_scale: float | None
    transitions: tuple[TransitionSpec, ...]
    #: A dispersed set's ids (None for a manifest of one table).
    dispersions: DispersionSpec | None = None
    #: The dispersion this manifest was expanded for (see :meth:`for_dispersion`).
    dispersion: int | str | None = None
    #: The absolute folder its paths are relative to (where it was loaded, so a worker
    #: process elsewhere expands it to the same files).
    folder: Path | None = None
    segments: tuple[SegmentSpec, ...] = ()

    def model(self, name: str) -> ModelSpec:
        return next(m for m in self.models if m.name == name)

    def inputs(self) -> tuple[Path, ...]:
        """Every file the manifest reads: itself, the models' files, the gridpoint id files
        (top-level and the segments')."""
        files = [self.path] + [p for m in self.models for p in m.paths()]
        files += [g.file for g in self.gridpoint_specs() if g.file is not None]
        return tuple(dict.fromkeys(files))

    def for_dispersion(self, dispersion) -> Manifest:
        """The manifest of one dispersion: ``{dispersion}`` filled in, every file checked.

        Raises
        ------
        ManifestError
            An id not in the set, or a file of the dispersion missing (naming the line).
        """
        if self.dispersions is None:
            raise ManifestError("has no 'dispersions'", path=str(self.path))
        try:
            dispersion = dispersion_id(dispersion)
        except SelectionError as e:
            raise ManifestError(
                f"dispersions: {e}", path=str(self.path), line=self.dispersions.line
            ) from None
        if dispersion not in self.dispersions.ids:
            raise ManifestError(
                f"dispersions: {dispersion!r} is not one of the set's ids",
                path=str(self.path),
                line=self.dispersions.line,
            )
        return _parse(self.path, self.text, dispersion, self.folder, self.dispersions)

    def named_segment(self, name: str) -> SegmentSpec | None:
        """The named segment model ``name`` belongs to (None before the first one)."""
        order = [m.name for m in self.models]
        pos = order.index(name)
        found = None
        for seg in self.segments:
            if order.index(seg.first) <= pos:
                found = seg
        return found

    def modes_for(self, name: str) -> ModeSelection:
        """Model ``name``'s mode selection: its own, else its segment's, else the top-level."""
        own = self.model(name).modes
        if own is not None:
            return own
        seg = self.named_segment(name)
        return seg.modes if seg is not None and seg.modes is not None else self.modes

    def gridpoints_for(self, name: str) -> GridpointSpec:
        """Model ``name``'s gridpoints: its segment's, else the top-level ``gridpoints``."""
        seg = self.named_segment(name)
        return seg.gridpoints if seg is not None and seg.gridpoints is not None else self.gridpoints

    def mode_selections(self) -> tuple[ModeSelection, ...]:
        """Every mode selection the models use (top-level, segments', models')."""
        out = [self.modes]
        out += [s.modes for s in self.segments if s.modes is not None]
        out += [m.modes for m in self.models if m.modes is not None]
        return tuple(out)

    def selection_reads_pool(self) -> bool:
        """Whether a mode selection looks at the whole gridpoint pool (``observed`` or
        ``track``), so the models must be read for all of it."""
        return any(m.observed is not None or m.track for m in self.mode_selections())

    def with_gridpoints(self, change) -> Manifest:
        """A copy whose gridpoint specifications (top-level and the segments') are
        ``change(spec)`` (how ``pick``'s command-line options apply to every one)."""
        segments = tuple(
            dataclasses.replace(s, gridpoints=change(s.gridpoints))
            if s.gridpoints is not None
            else s
            for s in self.segments
        )
        return dataclasses.replace(self, gridpoints=change(self.gridpoints), segments=segments)

    def gridpoint_specs(self) -> tuple[GridpointSpec, ...]:
        """Every gridpoint specification the models use (top-level first)."""
        specs = [self.gridpoints]
        specs += [s.gridpoints for s in self.segments if s.gridpoints is not None]
        return tuple(specs)

    def chooses_jointly(self) -> bool:
        """Whether a dispersed set's automatic gridpoints are chosen once, over the selection
        sample, for every dispersion (``dispersions.gridpoints: joint`` with ``method: auto``
        somewhere); False for a manifest without dispersions."""
        return (
            self.dispersions is not None
            and self.dispersions.gridpoints == "joint"
            and any(g.method == "auto" for g in self.gridpoint_specs())
        )

    def reader_filter(self) -> list[int] | None:
        """The points worth reading for any model (a reader's ``points=``), None for all."""
        filters = [g.reader_filter() for g in self.gridpoint_specs()]
        if any(f is None for f in filters):
            return None
        return list(dict.fromkeys(p for f in filters for p in f))

    def build_parameters(self) -> dict:
        """Every parameter the build used, resolved (for the table's provenance)."""
        return {
            "manifest": str(self.path),
            "manifest_sha256": self.sha256,
            "models": [
                {
                    **dataclasses.asdict(m),
                    "source": str(m.source),
                    "geometry": None if m.geometry is None else str(m.geometry),
                    "eigenvalues": None if m.eigenvalues is None else str(m.eigenvalues),
                    "modes": None if m.modes is None else dataclasses.asdict(m.modes),
                }
                for m in self.models
            ],
            "modes": dataclasses.asdict(self.modes),
            "gridpoints": _gridpoint_parameters(self.gridpoints),
            "components": list(self.components),
            "length_scale": self.length_scale,
            "transitions": [dataclasses.asdict(t) for t in self.transitions],
            **({} if self.dispersion is None else {"dispersion": self.dispersion}),
            "segments": [
                {
                    "name": s.name,
                    "from": s.first,
                    "event": s.event,
                    "modes": None if s.modes is None else dataclasses.asdict(s.modes),
                    "gridpoints": None
                    if s.gridpoints is None
                    else _gridpoint_parameters(s.gridpoints),
                }
                for s in self.segments
            ],
        }


def _gridpoint_parameters(g: GridpointSpec) -> dict:
    out = {
        "method": g.method,
        "ids": list(g.points.ids),
        "ranges": [list(r) for r in g.points.ranges],
    }
    if g.method == "auto":
        out.update(
            {
                k: list(v) if isinstance(v, tuple) else v
                for k, v in dataclasses.asdict(g.auto).items()
            }
        )
    return out


class _Ctx:
    """Where we are in the document, for messages."""

    def __init__(self, name, lines):
        self.name, self.lines = name, lines
        #: ``{dispersion}`` in paths: the value put in, whether the manifest allows it, and
        #: whether the files are checked (not for the set as a whole, only per dispersion).
        self.dispersion, self.dispersed, self.check_files = None, False, True

    def fail(self, path, message):
        where = ".".join(str(p) if not isinstance(p, int) else f"[{p}]" for p in path)
        raise ManifestError(
            f"{where.replace('.[', '[')}: {message}", path=self.name, line=line_of(self.lines, path)
        )

    def number(self, value, path, *, integer=False, positive=False, minimum=None):
        ok = isinstance(value, int) if integer else isinstance(value, (int, float))
        if isinstance(value, bool) or not ok or (not integer and not math.isfinite(value)):
            self.fail(path, f"expected {'an integer' if integer else 'a number'}, found {value!r}")
        if positive and not value > 0:
            self.fail(path, f"expected a value > 0, found {value!r}")
        if minimum is not None and value < minimum:
            self.fail(path, f"expected a value >= {minimum}, found {value!r}")
        return value

    def int_list(self, value, path):
        if not isinstance(value, list):
            self.fail(path, f"expected a list of integers, found {value!r}")
        return [self.number(v, (*path, i), integer=True) for i, v in enumerate(value)]

    def point_ids(self, value, path) -> tuple[int, ...]:
        """Point ids: positive integers (the one rule of :mod:`lsqi_prep.ids`)."""
        if not isinstance(value, list):
            self.fail(path, f"expected a list of point ids, found {value!r}")
        return tuple(
            int(self.number(v, (*path, i), integer=True, minimum=1)) for i, v in enumerate(value)
        )

    def numbers(self, value, path, n) -> tuple[float, ...]:
        if not isinstance(value, list) or len(value) != n:
            self.fail(path, f"expected a list of {n} numbers, found {value!r}")
        return tuple(float(self.number(x, (*path, i))) for i, x in enumerate(value))

    def mapping(self, value, path, keys) -> dict:
        value = require_mapping(value, path, self.lines, name=self.name)
        check_keys(value, keys, path, self.lines, name=self.name)
        return value

    def string(self, value, path):
        if not isinstance(value, str) or not value.strip():
            self.fail(path, f"expected a non-empty string, found {value!r}")
        return value

    def flag(self, value, path):
        if not isinstance(value, bool):
            self.fail(path, f"expected true or false, found {value!r}")
        return value


def load_manifest(path, text: str | None = None) -> Manifest:
    """Parse and check a manifest file.

    Parameters
    ----------
    path : path
    text : str, optional
        The file's text, when the caller has read it (the file is then not read again).

    Raises
    ------
    ManifestError
        Naming the file, the line, the key, what was expected and what was found.
    """
    path = Path(path)
    return _parse(path, read_text(path, "manifest", ManifestError) if text is None else text)


@functools.lru_cache(maxsize=8)
def _parsed_yaml(name: str, text: str) -> tuple:
    return load_yaml(io.StringIO(text), name=name)


def _yaml(name: str, text: str) -> tuple:
    """``load_yaml`` of the text, parsed once per process: every dispersion of a set expands
    the same text (a copy each, so no expansion sees another's values)."""
    data, lines = _parsed_yaml(name, text)
    return copy.deepcopy(data), dict(lines)


def _parse(
    path: Path,
    text: str,
    dispersion=None,
    folder: Path | None = None,
    spec: DispersionSpec | None = None,
) -> Manifest:
    """The manifest in ``text``; with ``dispersion``, that dispersion's files.  Paths are
    relative to ``folder`` (default: the manifest's own).  ``spec`` is the set's
    ``dispersions`` as parsed before (a dispersion's expansion does not read and check the
    whole id list again: that would make a set of n dispersions cost n**2)."""
    name = str(path)
    data, lines = _yaml(name, text)
    ctx = _Ctx(name, lines)
    # Absolute, so that every model path means the same in a worker process on another
    # folder and a table's provenance does not depend on where the build ran.
    base = path.absolute().parent if folder is None else folder
    data = require_mapping(data, (), lines, name=name)
    check_keys(data, _TOP_KEYS, (), lines, name=name, required=("models", "gridpoints"))
    if "format" in data and data["format"] != FORMAT:
        ctx.fail(("format",), f"expected {FORMAT!r}, found {data['format']!r}")
    dispersions = None
    if data.get("dispersions") is not None:
        dispersions = spec if spec is not None else _dispersions(data["dispersions"], ctx, base)
        ctx.dispersed = True
        ctx.dispersion = dispersions.nominal if dispersion is None else dispersion
        ctx.check_files = dispersion is not None

    models = _models(data["models"], ctx, base)
    if dispersions is not None and dispersion is None:
        _check_templates(data["models"], dispersions.ids, ctx)
    modes = _modes(data.get("modes"), ctx, ("modes",))
    grids = _gridpoints(data["gridpoints"], ctx, base, ("gridpoints",))
    comps = data.get("components", [2, 3])
    comps = tuple(ctx.int_list(comps, ("components",)))
    if not comps or any(c < 1 or c > 6 for c in comps) or len(set(comps)) != len(comps):
        ctx.fail(("components",), f"expected distinct components 1..6, found {list(comps)}")
    length_scale = data.get("length_scale")
    if length_scale is not None:
        length_scale = float(ctx.number(length_scale, ("length_scale",), positive=True))
    if any(c > 3 for c in comps) and length_scale is None:
        ctx.fail(
            ("components",),
            "rotations (4..6) are in other units than translations: "
            "give 'length_scale' (length per radian) to scale them",
        )
    trans = _transitions(data.get("transitions", "sequential"), ctx, models)
    segments = _segments(data.get("segments"), ctx, base, models)
    return Manifest(
        path,
        text,
        hashlib.sha256(text.encode()).hexdigest(),
        models,
        modes,
        grids,
        comps,
        length_scale,
        trans,
        dispersions,
        dispersion,
        base,
        segments,
    )


#: What ``str.format`` raises for a template that does not fit an id (TypeError and
#: AttributeError from a field nested in a format spec, ``{dispersion:{dispersion[0]}}``).
_MISFITS = (KeyError, IndexError, ValueError, TypeError, AttributeError)


def _fill(template: str, dispersion) -> str:
    """``template`` with ``dispersion`` put in; one of ``_MISFITS`` (for
    :func:`_template_problem`) when it does not fit."""
    for _, field, _, _ in string.Formatter().parse(template):
        if field is not None and field != "dispersion":
            # ``{dispersion[0]}`` or ``{dispersion.real}`` would index into the id.
            raise (IndexError() if field == "" else KeyError(field))
    return template.format(dispersion=dispersion)


def _template_problem(e: Exception, dispersion) -> str:
    """What is wrong with a ``{dispersion}`` template that :func:`_fill` refused."""
    if isinstance(e, KeyError):
        return f"unknown field {{{e.args[0]}}} (the one field is {{dispersion}})"
    if isinstance(e, IndexError):
        return "a field without a name (write {dispersion})"
    if "format code" in str(e) or "format specifier" in str(e):
        kind = type(dispersion).__name__
        return f"a format spec that does not fit dispersion {dispersion!r} (a {kind}): {e}"
    return str(e)  # unbalanced braces, say


def _misfit(value: str, dispersion, e: Exception) -> str:
    return (
        f"expected a path with {{dispersion}} (and a format spec fitting the id "
        f"{dispersion!r}), found {value!r}: {_template_problem(e, dispersion)}"
    )


def _path(value, p, ctx, base) -> Path:
    ctx.string(value, p)
    if ctx.dispersed:
        try:
            value = _fill(value, ctx.dispersion)
        except _MISFITS as e:
            ctx.fail(p, _misfit(value, ctx.dispersion, e))
    elif "{dispersion" in value:
        ctx.fail(p, f"{value!r} uses {{dispersion}}, but the manifest has no 'dispersions'")
    return base / value


def _check_templates(models, ids, ctx) -> None:
    """Every model path template formats with every id (only the formatting: a missing file
    stays its dispersion's failure).  ``models`` is the document's list, in file order, as
    :func:`_models` accepted it for the nominal.

    Only the fields of a template can fail, so templates are told apart by their fields
    (``d{dispersion:03d}/t060.f06`` and ``.../t075.f06`` are formatted once per id).
    """
    first_misfit: dict[str, tuple | None] = {}
    for i, item in enumerate(models):
        for key in _TEMPLATED:
            value = item.get(key)
            if not isinstance(value, str):
                continue
            fields = "".join(
                "{" + f + (f"!{conv}" if conv else "") + (f":{spec}" if spec else "") + "}"
                for _, f, spec, conv in string.Formatter().parse(value)
                if f is not None
            )
            if fields not in first_misfit:
                first_misfit[fields] = _first_misfit(fields, ids)
            if first_misfit[fields] is not None:
                dispersion, e = first_misfit[fields]
                ctx.fail(("models", i, key), _misfit(value, dispersion, e))


def _first_misfit(fields: str, ids) -> tuple | None:
    """``(id, error)`` of the first id ``fields`` does not format with, or None."""
    if not fields:
        return None
    for d in ids:
        try:
            fields.format(dispersion=d)
        except _MISFITS as e:
            return d, e
    return None


def _dispersion_id(value, p, ctx):
    try:
        return dispersion_id(value)
    except SelectionError as e:
        ctx.fail(p, str(e))


def _too_many(count: int, p, ctx) -> None:
    if count > MAX_DISPERSIONS:
        ctx.fail(p, f"{count} dispersion ids, more than a set may hold ({MAX_DISPERSIONS})")


def _dispersions(value, ctx, base) -> DispersionSpec:
    p = ("dispersions",)
    value = ctx.mapping(value, p, _DISPERSION_KEYS)
    given = [k for k in ("ids", "range", "file") if k in value]
    if len(given) != 1:
        ctx.fail(p, f"expected one of ids, range or file, found {given or 'none'}")
    if "ids" in value:
        items = value["ids"]
        if not isinstance(items, list) or not items:
            ctx.fail((*p, "ids"), f"expected a non-empty list of ids, found {items!r}")
        _too_many(len(items), (*p, "ids"), ctx)
        ids = [_dispersion_id(v, (*p, "ids", i), ctx) for i, v in enumerate(items)]
    elif "range" in value:
        r = value["range"]
        if not isinstance(r, list) or len(r) != 2:
            ctx.fail((*p, "range"), f"expected [first, last], found {r!r}")
        a, b = (ctx.number(v, (*p, "range", j), integer=True) for j, v in enumerate(r))
        if b < a:
            ctx.fail((*p, "range"), f"expected first <= last, found {r!r}")
        _too_many(b - a + 1, (*p, "range"), ctx)
        ids = list(range(a, b + 1))
    else:
        f = _path(value["file"], (*p, "file"), ctx, base)
        ids = list(read_dispersion_ids(f))
        if not ids:
            ctx.fail((*p, "file"), f"expected dispersion ids in {f}, found none")
    seen = set()
    for v in ids:
        if v in seen:
            ctx.fail(p, f"dispersion id {v!r} given twice")
        seen.add(v)
    nominal = ids[0]
    if value.get("nominal") is not None:
        nominal = _dispersion_id(value["nominal"], (*p, "nominal"), ctx)
    mode = value.get("gridpoints", "joint")
    if mode not in ("joint", "each"):
        ctx.fail((*p, "gridpoints"), f"expected 'joint' or 'each', found {mode!r}")
    sample = value.get("sample")
    if sample is not None:
        sample = int(ctx.number(sample, (*p, "sample"), integer=True, minimum=0))
    spec = DispersionSpec(
        (nominal, *(v for v in ids if v != nominal)),
        nominal,
        mode,
        sample,
        ctx.string(value.get("table", "{dispersion}.h5"), (*p, "table")),
        line_of(ctx.lines, p),
    )
    names = {}
    for v in spec.ids:
        try:
            # The fields are checked with the nominal (the first id); then str.format.
            t = spec.table_name(v) if not names else spec.table.format(dispersion=v)
        except _MISFITS as e:
            ctx.fail(
                (*p, "table"),
                f"cannot name the table of dispersion {v!r}: {_template_problem(e, v)}",
            )
        # An id holds no '/', so only the nominal's name or one with '..' can leave the folder.
        if (not names or ".." in t or not t.endswith(".h5")) and (
            Path(t).is_absolute() or ".." in Path(t).parts or not t.endswith(".h5")
        ):
            ctx.fail((*p, "table"), f"expected a relative name ending in .h5, found {t!r}")
        if t in names:
            ctx.fail((*p, "table"), f"dispersions {names[t]!r} and {v!r} both get table {t!r}")
        names[t] = v
    return spec


def _models(value, ctx, base) -> tuple[ModelSpec, ...]:
    if not isinstance(value, list) or not value:
        ctx.fail(("models",), f"expected a non-empty list of models, found {value!r}")
    out = []
    seen = {}
    for i, item in enumerate(value):
        p = ("models", i)
        item = require_mapping(item, p, ctx.lines, name=ctx.name)
        check_keys(
            item, _MODEL_KEYS, p, ctx.lines, name=ctx.name, required=("name", "time", "source")
        )
        nm = ctx.string(item["name"], (*p, "name"))
        if nm in seen:
            ctx.fail((*p, "name"), f"model name {nm!r} given twice (first as models[{seen[nm]}])")
        seen[nm] = i
        spec = ModelSpec(
            name=nm,
            time=float(ctx.number(item["time"], (*p, "time"))),
            source=_path(item["source"], (*p, "source"), ctx, base),
            geometry=(
                _path(item["geometry"], (*p, "geometry"), ctx, base)
                if item.get("geometry") is not None
                else None
            ),
            label=str(item.get("label", "")),
            subcase=(
                ctx.number(item["subcase"], (*p, "subcase"), integer=True)
                if item.get("subcase") is not None
                else None
            ),
            format=(
                ctx.string(item["format"], (*p, "format"))
                if item.get("format") is not None
                else None
            ),
            eigenvalues=(
                _path(item["eigenvalues"], (*p, "eigenvalues"), ctx, base)
                if item.get("eigenvalues") is not None
                else None
            ),
            mass_normalized=ctx.flag(item.get("mass_normalized", False), (*p, "mass_normalized")),
            line=line_of(ctx.lines, p),
            modes=_modes(item["modes"], ctx, (*p, "modes")) if "modes" in item else None,
        )
        for key in ("source", "geometry", "eigenvalues"):
            f = getattr(spec, key)
            if f is not None and ctx.check_files and not f.is_file():
                ctx.fail((*p, key), f"expected an existing file, found no file at {f}")
        out.append(spec)
    times = [m.time for m in out]
    order = sorted(range(len(out)), key=lambda j: times[j])
    for a, b in zip(order, order[1:], strict=False):
        if times[a] == times[b]:
            ctx.fail(
                ("models", b, "time"),
                f"flight time {times[b]} is also that of model {out[a].name!r}",
            )
    return tuple(out[j] for j in order)


def _modes(value, ctx, p) -> ModeSelection:
    value = require_mapping(value, p, ctx.lines, name=ctx.name)
    check_keys(value, _MODE_KEYS, p, ctx.lines, name=ctx.name)
    if "ids" in value and ("count" in value or "band_hz" in value):
        ctx.fail(p, "give either 'ids' or 'count'/'band_hz', not both")
    count = value.get("count")
    if count is not None:
        count = ctx.number(count, (*p, "count"), integer=True, positive=True)
    ids = value.get("ids")
    if ids is not None:
        ids = tuple(ctx.int_list(ids, (*p, "ids")))
        if len(set(ids)) != len(ids):
            ctx.fail((*p, "ids"), f"expected distinct mode ids, found {list(ids)}")
    band = value.get("band_hz")
    if band is not None:
        if not isinstance(band, list) or len(band) != 2:
            ctx.fail((*p, "band_hz"), f"expected [low, high] in Hz, found {band!r}")
        lo = ctx.number(band[0], (*p, "band_hz", 0), minimum=0)
        hi = ctx.number(band[1], (*p, "band_hz", 1))
        if not hi > lo:
            ctx.fail((*p, "band_hz"), f"expected low < high, found {band!r}")
        band = (float(lo), float(hi))
    thr = float(
        ctx.number(value.get("rigid_threshold", 1e-3), (*p, "rigid_threshold"), positive=True)
    )
    keep = ctx.flag(value.get("keep_rigid", False), (*p, "keep_rigid"))
    observed = value.get("observed")
    if observed is not None:
        observed = float(ctx.number(observed, (*p, "observed"), positive=True))
        if observed >= 1:
            ctx.fail((*p, "observed"), f"expected a share in (0, 1), found {observed!r}")
    track = ctx.flag(value.get("track", False), (*p, "track"))
    if track and ids is not None:
        ctx.fail((*p, "track"), "'ids' names the modes of every model: give 'count' or 'band_hz'")
    return ModeSelection(count, ids, band, thr, keep, observed, track)


def _segments(value, ctx, base, models) -> tuple[SegmentSpec, ...]:
    if value is None:
        return ()
    p = ("segments",)
    if not isinstance(value, list) or not value:
        ctx.fail(p, f"expected a non-empty list of segments, found {value!r}")
    order = [m.name for m in models]
    out: list[SegmentSpec] = []
    for i, item in enumerate(value):
        sp = (*p, i)
        item = require_mapping(item, sp, ctx.lines, name=ctx.name)
        check_keys(item, _SEGMENT_KEYS, sp, ctx.lines, name=ctx.name, required=("name", "from"))
        name = ctx.string(item["name"], (*sp, "name"))
        if any(s.name == name for s in out):
            ctx.fail((*sp, "name"), f"segment name {name!r} given twice")
        first = item["from"]
        if first not in order:
            ctx.fail((*sp, "from"), f"expected a model name from {order}, found {first!r}")
        if out and order.index(first) <= order.index(out[-1].first):
            ctx.fail(
                (*sp, "from"),
                f"segments must follow flight order: {first!r} does not come after "
                f"{out[-1].first!r} (segment {out[-1].name!r})",
            )
        event = item.get("event")
        if event is not None:
            event = ctx.string(event, (*sp, "event"))
            if first == order[0]:
                ctx.fail((*sp, "event"), f"no event can start the first model {first!r}")
        else:
            event = "" if first == order[0] else "event"
        out.append(
            SegmentSpec(
                name=name,
                first=first,
                event=event,
                modes=_modes(item["modes"], ctx, (*sp, "modes")) if "modes" in item else None,
                gridpoints=_gridpoints(item["gridpoints"], ctx, base, (*sp, "gridpoints"))
                if "gridpoints" in item
                else None,
                line=line_of(ctx.lines, sp),
            )
        )
    return tuple(out)


def _gridpoints(value, ctx, base, p) -> GridpointSpec:
    if isinstance(value, list):  # shorthand: a plain list of ids
        return GridpointSpec("explicit", IdSet(tuple(dict.fromkeys(ctx.point_ids(value, p)))))
    value = ctx.mapping(value, p, _GRID_KEYS)
    method = value.get("method", "explicit")
    if method not in ("explicit", "auto"):
        ctx.fail((*p, "method"), f"expected 'explicit' or 'auto', found {method!r}")
    ids = list(ctx.point_ids(value.get("ids", []), (*p, "ids")))
    id_file = None
    ranges = []
    for i, r in enumerate(value.get("ranges", []) or []):
        rp = (*p, "ranges", i)
        if not isinstance(r, list) or len(r) != 2:
            ctx.fail(rp, f"expected [first, last], found {r!r}")
        a, b = (ctx.number(v, (*rp, j), integer=True, minimum=1) for j, v in enumerate(r))
        if b < a:
            ctx.fail(rp, f"expected first <= last, found {r!r}")
        ranges.append((int(a), int(b)))
    if value.get("file") is not None:
        fp = (*p, "file")
        f = _path(value["file"], fp, ctx, base)
        if not f.is_file():
            ctx.fail(fp, f"expected an existing file, found no file at {f}")
        ids.extend(read_id_file(f))
        id_file = f
    points = IdSet(tuple(dict.fromkeys(ids)), tuple(ranges))
    options = [k for k in value if k not in ("ids", "ranges", "file", "method")]
    if method == "explicit":
        if options:
            ctx.fail((*p, options[0]), "only with method: auto")
        if not points:
            ctx.fail(p, "expected gridpoint ids (ids, ranges or file), found none")
        return GridpointSpec("explicit", points, file=id_file)
    return GridpointSpec("auto", points, _auto_options(value, ctx, p), id_file)


def _auto_options(value, ctx, g) -> AutoOptions:
    out: dict = {}
    if value.get("count") is not None and value.get("cond_below") is not None:
        ctx.fail((*g, "cond_below"), "give count or cond_below, not both")
    if value.get("count") is not None:
        out["count"] = int(ctx.number(value["count"], (*g, "count"), integer=True, minimum=1))
    if value.get("cond_below") is not None:
        out["cond_below"] = float(ctx.number(value["cond_below"], (*g, "cond_below"), minimum=1))
    sel, sp = value.get("selection"), (*g, "selection")
    if isinstance(sel, str) or sel is None:
        sel, method_path = ({} if sel is None else {"method": sel}), sp
    else:
        sel, method_path = ctx.mapping(sel, sp, _SELECTION_KEYS), (*sp, "method")
    if "method" in sel:
        if sel["method"] not in SELECTION_METHODS:
            ctx.fail(
                method_path, f"expected one of {list(SELECTION_METHODS)}, found {sel['method']!r}"
            )
        out["method"] = sel["method"]
    if "refine" in sel:
        if sel["refine"] not in (True, False, "auto"):
            ctx.fail((*sp, "refine"), f"expected true, false or auto, found {sel['refine']!r}")
        out["refine"] = sel["refine"]
    if sel.get("max_count") is not None:
        out["max_count"] = int(
            ctx.number(sel["max_count"], (*sp, "max_count"), integer=True, minimum=1)
        )
    if value.get("share") is not None:
        if value["share"] not in SHARE:
            ctx.fail((*g, "share"), f"expected one of {list(SHARE)}, found {value['share']!r}")
        out["share"] = value["share"]
    if value.get("candidates") is None:
        return AutoOptions(**out)
    cp = (*g, "candidates")
    cand = ctx.mapping(value["candidates"], cp, _CANDIDATE_KEYS)
    if cand.get("radius") is not None:
        out["radius"] = float(ctx.number(cand["radius"], (*cp, "radius"), minimum=0))
    for key in ("axis_point", "axis_direction"):
        if cand.get(key) is not None:
            out[key] = ctx.numbers(cand[key], (*cp, key), 3)
    if out.get("axis_direction") is not None and not any(out["axis_direction"]):
        ctx.fail((*cp, "axis_direction"), "expected a nonzero direction, found [0, 0, 0]")
    if cand.get("box") is not None:
        box = ctx.numbers(cand["box"], (*cp, "box"), 6)
        if any(hi < lo for lo, hi in zip(box[0::2], box[1::2], strict=True)):
            ctx.fail(
                (*cp, "box"),
                f"expected [xmin, xmax, ymin, ymax, zmin, zmax] with min <= max, found {list(box)}",
            )
        out["box"] = box
    for key in ("load_path", "exclude", "force"):
        if cand.get(key) is not None:
            out[key] = ctx.point_ids(cand[key], (*cp, key))
    if out.get("force") and len(set(out["force"])) != len(out["force"]):
        ctx.fail((*cp, "force"), f"expected distinct ids, found {list(out['force'])}")
    return AutoOptions(**out)


def _retention(value, p, ctx) -> tuple[float, float]:
    if isinstance(value, dict):
        check_keys(
            value,
            ("potential", "kinetic"),
            p,
            ctx.lines,
            name=ctx.name,
            required=("potential", "kinetic"),
        )
        pair = (value["potential"], value["kinetic"])
        paths = ((*p, "potential"), (*p, "kinetic"))
    else:
        pair, paths = (value, value), (p, p)
    out = []
    for v, vp in zip(pair, paths, strict=True):
        v = ctx.number(v, vp, minimum=0)
        if v > 1:
            ctx.fail(vp, f"expected a fraction in [0, 1], found {v!r}")
        out.append(float(v))
    return out[0], out[1]


def _transitions(value, ctx, models) -> tuple[TransitionSpec, ...]:
    p = ("transitions",)
    names = [m.name for m in models]
    seq = [(a.name, b.name) for a, b in zip(models, models[1:], strict=False)]
    default = (1.0, 1.0)
    if value == "sequential":
        return tuple(TransitionSpec(a, b) for a, b in seq)
    if isinstance(value, dict):
        check_keys(
            value, ("sequential", "energy_retention", "overrides"), p, ctx.lines, name=ctx.name
        )
        if "energy_retention" in value:
            default = _retention(value["energy_retention"], (*p, "energy_retention"), ctx)
        planned = seq if ctx.flag(value.get("sequential", True), (*p, "sequential")) else []
        plan = {pair: default for pair in planned}
        for pair, rho in _transition_list(
            value.get("overrides", []), (*p, "overrides"), ctx, names, default
        ):
            plan[pair] = rho
        return tuple(TransitionSpec(a, b, *rho) for (a, b), rho in plan.items())
    if isinstance(value, list):
        return tuple(
            TransitionSpec(a, b, *rho)
            for (a, b), rho in _transition_list(value, p, ctx, names, default)
        )
    ctx.fail(p, f"expected 'sequential', a list of transitions or a mapping, found {value!r}")


def _transition_list(items, p, ctx, names, default):
    if not isinstance(items, list):
        ctx.fail(p, f"expected a list of {{from, to, energy_retention}}, found {items!r}")
    seen = {}
    for i, t in enumerate(items):
        tp = (*p, i)
        t = require_mapping(t, tp, ctx.lines, name=ctx.name)
        check_keys(
            t,
            ("from", "to", "energy_retention"),
            tp,
            ctx.lines,
            name=ctx.name,
            required=("from", "to"),
        )
        for key in ("from", "to"):
            if t[key] not in names:
                ctx.fail((*tp, key), f"expected a model name from {names}, found {t[key]!r}")
        if t["from"] == t["to"]:
            ctx.fail(tp, f"a transition needs two different models, found {t['from']!r} twice")
        pair = (t["from"], t["to"])
        if pair in seen:
            ctx.fail(
                tp, f"transition {pair[0]} -> {pair[1]} given twice (first as item {seen[pair]})"
            )
        seen[pair] = i
        rho = default
        if "energy_retention" in t:
            rho = _retention(t["energy_retention"], (*tp, "energy_retention"), ctx)
        yield pair, rho
