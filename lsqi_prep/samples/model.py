"""One sample model solved: a stick structure's eigensolution as a rounded ModeSet.

Both sample vehicles (:mod:`.vehicle` and :mod:`.strapon`) are solved here, so their files are
written from the same kind of record: :func:`solve` assembles a structure (:func:`fem.assemble`),
takes its lowest modes (:func:`fem.normal_modes`) and rounds them to :data:`CSV_DIGITS`
significant digits, what every file is written from.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ..modeset import ModeSet
from . import fem

#: Significant digits of the CSV values (eigenvalues and shapes).  The mode sets are rounded to
#: this before anything is written, so the CSV reads back exactly as ``SampleModel.modeset``;
#: the f06 and punch files print the same values in 13.6E / 18.6E as Nastran does.
CSV_DIGITS = 9


@dataclasses.dataclass(frozen=True)
class SampleModel:
    """One sample model and its eigensolution.

    Attributes
    ----------
    name, label : str
    time : float
        Flight time, s.
    stick : structure
        The stick model (``node_ids``, ``node_xyz``, ``elements``, ``oscillators``, ``links``).
    assembly : fem.Assembly
        K, M and the model DOFs (oscillators with translations only).
    eigenvalues : (n_modes,) float64
        (rad/s)^2.
    shapes : (n_model_dof, n_modes) float64
        Mass-normalized over ``assembly.dofs``.
    modeset : ModeSet
        The same modes over 6 components per grid (oscillator rotations exactly 0) in the basic
        frame, eigenvalues and shapes rounded to ``CSV_DIGITS`` significant digits,
        ``normalization="mass"``, generalized mass 1, subcase 1, mode ids 1..n.
    """

    name: str
    label: str
    time: float
    stick: object
    assembly: fem.Assembly
    eigenvalues: np.ndarray
    shapes: np.ndarray
    modeset: ModeSet


def round_significant(a: np.ndarray, digits: int = CSV_DIGITS) -> np.ndarray:
    """``a`` rounded to ``digits`` significant digits (as decimal text would hold it)."""
    a = np.asarray(a, dtype=np.float64)
    flat = [float(f"{v:.{digits - 1}e}") for v in a.ravel().tolist()]
    return np.array(flat, dtype=np.float64).reshape(a.shape)


def solve(stick, n_modes: int, *, name: str, label: str, time: float) -> SampleModel:
    """Assemble ``stick``, take its lowest ``n_modes`` modes and round them (see
    :class:`SampleModel`)."""
    asm = fem.assemble(stick)
    lam, phi = fem.normal_modes(asm, n_modes)
    dofs, shapes6 = fem.expand_to_six(asm, phi)
    pids = np.array(list(dict.fromkeys(dofs[:, 0].tolist())), dtype=np.int64)
    lam_r = round_significant(lam)
    ms = ModeSet(
        point_ids=pids,
        point_types=np.full(pids.size, "G"),
        dofs=dofs,
        shapes=round_significant(shapes6),
        mode_ids=np.arange(1, n_modes + 1),
        eigenvalues=lam_r,
        generalized_mass=np.ones(n_modes),
        generalized_stiffness=lam_r.copy(),
        subcase=1,
        normalization="mass",
    )
    return SampleModel(name, label, float(time), stick, asm, lam, phi, ms)


def model_name(t: float) -> str:
    """A sample model's name from its flight time: ``t060``."""
    return f"t{int(round(t)):03d}"


def size_rows(sizes: dict[str, int]) -> list[str]:
    """The rows of a sample README's table of file sizes, and its total."""
    rows = [f"| {name} | {sizes[name]} |" for name in sorted(sizes)]
    return rows + [f"| total (without this README) | {sum(sizes.values())} |"]
