"""A manifest model's input files, read once and checked as they come.

:func:`check_model_files` reads a model's source, companion eigenvalue source and geometry
once each, runs the per-file checks on them (:mod:`.modes`: MS002..MS014, the printed
eigenvalues, the geometry and output frames) with what the manifest says about the model, and
keeps what they hold (:class:`~lsqi_prep.load.ModelFiles`) for the model to be prepared from.
The nominal's models and every dispersion's (in the dispersion view's tasks) go through here,
so every file of a set gets the same checks.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ..errors import LsqiError
from ..load import ModelFiles, read_deck
from ..manifest import Manifest, ModelSpec
from ..prepare import attach_companion
from ..readers import pick_subcase, read_eigenvalues
from .config import CheckConfig
from .findings import Collector
from .modes import Unreadable, check_geometry, check_sets, open_for_check

__all__ = ["CheckedFiles", "check_model_files", "with_companion"]


@dataclasses.dataclass(frozen=True, eq=False)
class CheckedFiles:
    """What :func:`check_model_files` read.

    Attributes
    ----------
    files : ModelFiles or None
        None when the source cannot be read (or lacks the subcase the manifest names).
    unread : tuple of str
        Why a file of the model could not be read (the source, the companion eigenvalue
        source, the geometry), each naming the file: a build fails the model for any of them.
    """

    files: ModelFiles | None
    unread: tuple = ()

    @property
    def finite(self) -> bool:
        """Whether the mode set the model is prepared from holds only finite values (the
        per-file checks report the others as MS002; a model is not prepared from them)."""
        if self.files is None:
            return False
        try:
            ms = self.files.modes()
        except LsqiError:
            return True  # no subcase to prepare: preparing the model says so
        values = [ms.shapes, ms.eigenvalues]
        if ms.generalized_mass is not None:
            values.append(ms.generalized_mass)
        return all(bool(np.isfinite(v).all()) for v in values)


def check_model_files(
    spec: ModelSpec,
    man: Manifest,
    out: Collector,
    cfg: CheckConfig,
    *,
    label: str | None = None,
) -> CheckedFiles:
    """Read a model's source, companion and geometry once, checking each as it comes.

    Parameters
    ----------
    spec : ModelSpec
    man : Manifest
        The manifest the spec is of (its gridpoints, for the geometry checks).
    out : Collector
    cfg : CheckConfig
    label : str, optional
        How findings name the model (default ``spec.name``).

    Returns
    -------
    CheckedFiles
    """
    src = str(spec.source)
    label = spec.name if label is None else label
    contents = open_for_check(spec.source, out, format=spec.format, label=label)
    if isinstance(contents, Unreadable):
        why = contents.message if src in contents.message else f"{src}: {contents.message}"
        return CheckedFiles(None, (why,))
    sets = contents.sets
    if spec.subcase is not None:
        try:
            sets = (pick_subcase(sets, spec.subcase, src),)
        except LsqiError as e:
            out.add("MS001-read", str(e), file=src, model=label)
            return CheckedFiles(None, (str(e),))
    unread = []
    companion = None
    checked = sets
    if spec.eigenvalues is not None:
        try:
            companion = tuple(read_eigenvalues(spec.eigenvalues))
        except LsqiError as e:
            out.add("MS004-printed", f"companion eigenvalue source: {e}", file=src, model=label)
            unread.append(str(e))
        else:
            checked = tuple(with_companion(ms, companion, spec, out, label) for ms in sets)
    res = check_sets(
        src,
        checked,
        contents.tables,
        out,
        cfg,
        declared_mass_normalized=spec.mass_normalized,
        label=label,
    )
    geometry = None
    if spec.geometry is not None:
        out.ran_on(src, ["GP005-geometry", "MS013-frame"])
        try:
            geometry = read_deck(spec.geometry)
        except LsqiError as e:
            out.add(
                "MS013-frame",
                f"the geometry cannot be read, so the output frames of model "
                f"{spec.name}'s grids are unknown: {e}",
                file=src,
                model=label,
            )
            unread.append(str(e))
        else:
            grids = man.gridpoints_for(spec.name)
            points = grids.points if grids.method == "explicit" else None
            for ms, name in zip(res.sets, res.labels, strict=True):
                check_geometry(ms, geometry, points, out, file=src, model=name)
    files = ModelFiles(spec, contents.format, sets, contents.tables, companion, geometry)
    return CheckedFiles(files, tuple(unread))


def with_companion(ms, tables, spec: ModelSpec, out: Collector, label: str | None = None):
    """``ms`` with the generalized masses of its companion eigenvalue ``tables``, or as it is
    with an MS004 finding when they do not belong to it."""
    try:
        return attach_companion(ms, tables, spec)
    except LsqiError as e:
        out.add(
            "MS004-printed",
            f"companion eigenvalue source: {e}",
            file=str(spec.source),
            model=spec.name if label is None else label,
        )
        return ms
