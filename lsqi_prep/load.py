"""Reading a manifest's input files, each once, and preparing its models.

:func:`read_model_files` opens a model's source, companion eigenvalue source and geometry once
each and keeps what they hold (:class:`ModelFiles`); :func:`load_models` does that for every
model of a manifest and prepares each one (:func:`lsqi_prep.prepare.prepare_model`).  build,
pick and check all load through here, so a file is never read twice by one command.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

import numpy as np

from .geometry import Geometry
from .manifest import GridpointSpec, Manifest, ModelSpec, ModeSelection
from .prepare import PreparedModel, prepare_model
from .readers import pick_subcase, read_eigenvalues, read_file
from .readers.bdf import read_geometry

#: ``progress(i, n, what)``: called before each step of a long job.
Progress = Callable[[int, int, str], None]


@dataclasses.dataclass(frozen=True, eq=False)
class ModelFiles:
    """What one model's input files hold, as read.

    Attributes
    ----------
    spec : ModelSpec
    format : str
        The source's reader.
    sets : tuple of ModeSet
        Every subcase of the source, as read (no normalization).
    tables : tuple of EigenTable
        The eigenvalue tables printed in the source.
    companion : tuple of EigenTable or None
        The tables of ``spec.eigenvalues`` (None when the spec names none).
    geometry : Geometry or None
        From ``spec.geometry``.
    """

    spec: ModelSpec
    format: str
    sets: tuple
    tables: tuple
    companion: tuple | None
    geometry: Geometry | None

    def modes(self):
        """The subcase the spec asks for (the only one when it names none)."""
        return pick_subcase(self.sets, self.spec.subcase, str(self.spec.source))

    def prepare(self, selection: ModeSelection, points=None) -> PreparedModel:
        """The prepared model (see :func:`lsqi_prep.prepare.prepare_model`).

        ``points`` keeps only those points of the source, as a reader filter would (so files
        read whole for checking prepare exactly as the build's filtered reads do).
        """
        ms = self.modes()
        if points is not None:
            ms = ms.restrict(ms.dofs[np.isin(ms.dofs[:, 0], np.asarray(points, np.int64))])
        return prepare_model(
            self.spec, ms, selection, companion=self.companion, geometry=self.geometry
        )


def read_model_files(spec: ModelSpec, points=None) -> ModelFiles:
    """Read a model's source, companion eigenvalues and geometry, each once.

    Parameters
    ----------
    spec : ModelSpec
    points : sequence of int, optional
        Keep only these points of the source (a reader filter bounding memory).

    Raises
    ------
    ReadError, SelectionError
        From the readers, naming the file and line.
    """
    contents = read_file(spec.source, format=spec.format, points=points)
    companion = None
    if spec.eigenvalues is not None:
        companion = tuple(read_eigenvalues(spec.eigenvalues))
    geometry = None if spec.geometry is None else read_geometry(spec.geometry)
    return ModelFiles(spec, contents.format, contents.sets, contents.tables, companion, geometry)


def load_model(spec: ModelSpec, selection: ModeSelection, points=None) -> PreparedModel:
    """Read one model's files and prepare it."""
    return read_model_files(spec, points).prepare(selection)


def load_models(
    man: Manifest, gridpoints: GridpointSpec | None = None, progress: Progress | None = None
) -> list[PreparedModel]:
    """Every model of ``man`` read and prepared, in flight-time order.

    Parameters
    ----------
    man : Manifest
    gridpoints : GridpointSpec, optional
        The gridpoints the models are read for (default: the manifest's): only the points
        they can use are kept (:meth:`~lsqi_prep.manifest.GridpointSpec.reader_filter`).
    progress : callable, optional
    """
    points = (man.gridpoints if gridpoints is None else gridpoints).reader_filter()
    out = []
    for i, spec in enumerate(man.models):
        if progress:
            progress(i + 1, len(man.models), f"reading {spec.name} ({spec.source.name})")
        out.append(load_model(spec, man.modes, points))
    return out
