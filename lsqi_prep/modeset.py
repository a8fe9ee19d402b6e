"""The in-memory mode set: one finite-element eigensolution at one mass state.

A :class:`ModeSet` is a frozen record of arrays.  Readers build them, the build step selects
modes and DOFs from them, and nothing mutates them: every operation returns a new record.

DOF convention
--------------
``dofs`` is an ``(n_dof, 2)`` int64 array of ``(point_id, component)``.  Grid points carry
components 1..6 (T1 T2 T3 R1 R2 R3 in Nastran's numbering); scalar and extra points carry
component 0, as in Nastran's DOF notation.  Rows of ``shapes`` follow ``dofs``.
"""

from __future__ import annotations

import dataclasses
import hashlib
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from .arrays import frozen
from .errors import NumericalError, RecordError, SelectionError, listed

#: Point types as Nastran prints them: grid, scalar, extra point.
POINT_TYPES = ("G", "S", "E")
#: Component names in order 1..6.
COMPONENTS = ("t1", "t2", "t3", "r1", "r2", "r3")
#: Normalization states a mode set can be in.
NORMALIZATIONS = ("mass", "max", "unknown")


@dataclasses.dataclass(frozen=True)
class Provenance:
    """Where a mode set came from.

    Attributes
    ----------
    path : str
        The file as given (not resolved), or ``"<stream>"`` for a text buffer.
    sha256 : str
        Hex digest of the file's bytes ("" when read from a text buffer).
    format : str
        Reader name (``"csv"``, ``"f06"``, ``"punch"``, ...).
    """

    path: str
    sha256: str
    format: str


def file_sha256(path: str | Path, chunk: int = 1 << 22) -> str:
    """SHA-256 hex digest of a file, read in chunks."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        while block := f.read(chunk):
            h.update(block)
    return h.hexdigest()


@dataclasses.dataclass(frozen=True, eq=False)
class ModeSet:
    """One eigensolution.

    Attributes
    ----------
    point_ids : (n_points,) int64
        Points in the order they first appear in ``dofs``.
    point_types : (n_points,) str
        ``"G"`` grid, ``"S"`` scalar, ``"E"`` extra point.
    dofs : (n_dof, 2) int64
        ``(point_id, component)`` per row of ``shapes``.
    shapes : (n_dof, n_modes) float64
        Eigenvectors, one column per mode, in the units of the source model.
    mode_ids : (n_modes,) int64
        Mode numbers as the source numbers them.
    eigenvalues : (n_modes,) float64
        ``omega**2`` in (rad/s)**2; rigid-body modes may be slightly negative.
    generalized_mass : (n_modes,) float64 or None
        ``phi^T M phi`` per mode; ``None`` when the source does not give it.
    generalized_stiffness : (n_modes,) float64 or None
        ``phi^T K phi`` per mode where the source prints it.
    subcase : int or None
        Subcase id, ``None`` where the source prints none (Nastran then calls it 1).
    normalization : str
        ``"mass"`` (``phi^T M phi = 1``), ``"max"`` (Nastran NORM=MAX) or ``"unknown"``.
    provenance : Provenance or None
    rigid : (n_modes,) bool or None
        Modes a rigid-body rule classified as rigid (``None``: not classified).  A rigid mode
        has ``omega`` exactly 0 whatever eigenvalue was printed (MATH.md section 1), so it is
        an unconstrained column of the fit and carries no strain energy.
    """

    point_ids: np.ndarray
    point_types: np.ndarray
    dofs: np.ndarray
    shapes: np.ndarray
    mode_ids: np.ndarray
    eigenvalues: np.ndarray
    generalized_mass: np.ndarray | None = None
    generalized_stiffness: np.ndarray | None = None
    subcase: int | None = None
    normalization: str = "unknown"
    provenance: Provenance | None = None
    rigid: np.ndarray | None = None

    def __post_init__(self):
        set_ = object.__setattr__
        point_ids = np.ascontiguousarray(self.point_ids, dtype=np.int64).reshape(-1)
        point_types = np.asarray(self.point_types, dtype="<U1").reshape(-1)
        dofs = np.ascontiguousarray(self.dofs, dtype=np.int64).reshape(-1, 2)
        shapes = np.ascontiguousarray(self.shapes, dtype=np.float64)
        mode_ids = np.ascontiguousarray(self.mode_ids, dtype=np.int64).reshape(-1)
        eigenvalues = np.ascontiguousarray(self.eigenvalues, dtype=np.float64).reshape(-1)
        if shapes.ndim != 2:
            raise RecordError(f"shapes: expected a 2-D array, found {shapes.ndim}-D")
        n_dof, n_modes = shapes.shape
        if dofs.shape[0] != n_dof:
            raise RecordError(f"dofs: expected {n_dof} rows (shapes rows), found {dofs.shape[0]}")
        if mode_ids.size != n_modes or eigenvalues.size != n_modes:
            raise RecordError(
                f"mode_ids/eigenvalues: expected {n_modes} entries (shapes columns), "
                f"found {mode_ids.size}/{eigenvalues.size}"
            )
        if point_ids.size != point_types.size:
            raise RecordError("point_ids and point_types differ in length")
        bad = set(point_types.tolist()) - set(POINT_TYPES)
        if bad:
            raise RecordError(f"point_types: expected G, S or E, found {sorted(bad)}")
        if self.normalization not in NORMALIZATIONS:
            raise RecordError(
                f"normalization: expected one of {NORMALIZATIONS}, found {self.normalization!r}"
            )
        for name in ("generalized_mass", "generalized_stiffness"):
            v = getattr(self, name)
            if v is not None:
                v = np.ascontiguousarray(v, dtype=np.float64).reshape(-1)
                if v.size != n_modes:
                    raise RecordError(f"{name}: expected {n_modes} entries, found {v.size}")
                set_(self, name, frozen(v))
        if self.rigid is not None:
            r = np.asarray(self.rigid).reshape(-1)
            if r.size != n_modes or r.dtype.kind not in "bui":
                raise RecordError(
                    f"rigid: expected {n_modes} true/false flags, found {r.size} of {r.dtype}"
                )
            set_(self, "rigid", frozen(r.astype(bool)))
        for name, v in (
            ("point_ids", point_ids),
            ("point_types", point_types),
            ("dofs", dofs),
            ("shapes", shapes),
            ("mode_ids", mode_ids),
            ("eigenvalues", eigenvalues),
        ):
            set_(self, name, frozen(v))

    # ------------------------------------------------------------------ derived quantities
    @property
    def n_dof(self) -> int:
        return self.shapes.shape[0]

    @property
    def n_modes(self) -> int:
        return self.shapes.shape[1]

    @property
    def omega(self) -> np.ndarray:
        """Circular frequencies in rad/s, ``sqrt(max(eigenvalue, 0))``, exactly 0 for the modes
        classified rigid (``rigid``): (n_modes,) float64."""
        w = np.sqrt(np.clip(self.eigenvalues, 0.0, None))
        return w if self.rigid is None else np.where(self.rigid, 0.0, w)

    @property
    def frequencies_hz(self) -> np.ndarray:
        """Cyclic frequencies in Hz: (n_modes,) float64."""
        return self.omega / (2.0 * np.pi)

    def point_type(self, point_id: int) -> str:
        (i,) = np.nonzero(self.point_ids == point_id)
        if i.size == 0:
            raise SelectionError(f"point {point_id} is not in the mode set")
        return str(self.point_types[i[0]])

    def types_of(self, point_ids) -> np.ndarray:
        """The types (``G``, ``S``, ``E``) of ``point_ids`` ((n,) int): (n,) <U1.

        Raises
        ------
        SelectionError
            Naming the first point that is not in the mode set.
        """
        want = np.asarray(point_ids, dtype=np.int64).reshape(-1)
        have = self.point_ids
        order = np.argsort(have, kind="stable")  # the first of repeated ids, as listed
        pos = np.clip(np.searchsorted(have, want, sorter=order), 0, max(have.size - 1, 0))
        rows = order[pos] if have.size else np.zeros(want.size, dtype=np.int64)
        ok = have[rows] == want if have.size else np.zeros(want.size, dtype=bool)
        if not np.all(ok):
            raise SelectionError(f"point {int(want[~ok][0])} is not in the mode set")
        return self.point_types[rows]

    def describe(self) -> str:
        src = self.provenance.path if self.provenance else "<memory>"
        sc = "" if self.subcase is None else f" subcase {self.subcase}"
        return f"{src}{sc}"

    # ------------------------------------------------------------------ operations
    def replace(self, **changes) -> ModeSet:
        return dataclasses.replace(self, **changes)

    def select_modes(self, index: Sequence[int] | np.ndarray) -> ModeSet:
        """A mode set with only the modes at positions ``index`` (in that order)."""
        idx = np.asarray(index, dtype=np.int64)

        def pick(v):
            return None if v is None else v[idx]

        return self.replace(
            shapes=self.shapes[:, idx],
            mode_ids=self.mode_ids[idx],
            eigenvalues=self.eigenvalues[idx],
            generalized_mass=pick(self.generalized_mass),
            generalized_stiffness=pick(self.generalized_stiffness),
            rigid=pick(self.rigid),
        )

    def classify_rigid(self, mask) -> ModeSet:
        """The same modes with ``rigid`` set to ``mask`` ((n_modes,) bool)."""
        return self.replace(rigid=np.asarray(mask, dtype=bool))

    def scale_rotations(self, length_scale: float) -> ModeSet:
        """Rotational rows (components 4..6) multiplied by ``length_scale``.

        A characteristic length (model length units per radian) turns rotations into
        displacements, so that rows of both kinds can be fitted and conditioned together
        (MATH.md section 6).  Translations, scalar and extra points are left as they are.
        """
        scale = float(length_scale)
        if not (np.isfinite(scale) and scale > 0):
            raise SelectionError(f"length_scale: expected a finite length > 0, found {scale!r}")
        rot = self.dofs[:, 1] >= 4
        if scale == 1.0 or not np.any(rot):
            return self
        shapes = self.shapes.copy()
        shapes[rot] *= scale
        return self.replace(shapes=shapes)

    def dof_index(self, dofs: np.ndarray) -> np.ndarray:
        """Row positions of ``dofs`` ((n, 2) int) in this mode set.

        Raises
        ------
        SelectionError
            Naming the first missing DOFs.
        """
        dofs = np.asarray(dofs, dtype=np.int64).reshape(-1, 2)
        # Encode (point, component) as one int64 key; components are 0..6.
        keys = self.dofs[:, 0] * 8 + self.dofs[:, 1]
        want = dofs[:, 0] * 8 + dofs[:, 1]
        order = np.argsort(keys, kind="stable")
        pos = np.searchsorted(keys, want, sorter=order)
        pos = np.clip(pos, 0, max(keys.size - 1, 0))
        found = keys.size > 0
        rows = order[pos] if found else np.zeros(want.size, dtype=np.int64)
        ok = found & (keys[rows] == want) if found else np.zeros(want.size, bool)
        if not np.all(ok):
            missing = dofs[~ok]
            raise SelectionError(
                f"{self.describe()}: {len(missing)} DOF(s) (point.component) not in the mode set: "
                + listed(f"{p}.{c}" for p, c in missing)
            )
        return rows

    def restrict(self, dofs: np.ndarray) -> ModeSet:
        """A mode set with only the rows at ``dofs`` ((n, 2) int), in that order."""
        rows = self.dof_index(dofs)
        kept = self.dofs[rows]
        pids, first = np.unique(kept[:, 0], return_index=True)
        pids = kept[np.sort(first), 0]
        return self.replace(
            dofs=kept, shapes=self.shapes[rows], point_ids=pids, point_types=self.types_of(pids)
        )

    def mass_normalized(self) -> ModeSet:
        """Modes scaled to unit generalized mass.

        ``NORM=MAX`` vectors are divided by ``sqrt(generalized_mass)``; an already mass-
        normalized set is returned as is.

        Raises
        ------
        NumericalError
            When the generalized masses are unknown or not positive.
        """
        if self.normalization == "mass":
            return self
        gm = self.generalized_mass
        if gm is None or not np.all(np.isfinite(gm)):
            raise NumericalError(
                f"{self.describe()}: the generalized masses are unknown, so the modes cannot be "
                "mass-normalized; give a companion eigenvalue table (the run's f06 or a CSV) or "
                "state in the manifest that the vectors are mass-normalized"
            )
        if np.any(gm <= 0):
            bad = self.mode_ids[gm <= 0]
            raise NumericalError(
                f"{self.describe()}: generalized mass must be > 0 to mass-normalize; "
                f"found <= 0 for mode(s) {bad.tolist()}"
            )
        scale = 1.0 / np.sqrt(gm)
        gk = None if self.generalized_stiffness is None else self.generalized_stiffness * scale**2
        return self.replace(
            shapes=self.shapes * scale,
            generalized_mass=np.ones_like(gm),
            generalized_stiffness=gk,
            normalization="mass",
        )


def dof_label(point: int, component: int) -> str:
    """``"101 T3"`` for a grid point's component, ``"7"`` for a scalar or extra point."""
    return f"{point} {COMPONENTS[component - 1].upper()}" if component else f"{point}"


def points_from_dofs(dofs: np.ndarray, types_by_point: dict[int, str]) -> tuple:
    """``(point_ids, point_types)`` in first-appearance order of ``dofs``."""
    dofs = np.asarray(dofs, dtype=np.int64).reshape(-1, 2)
    _, first = np.unique(dofs[:, 0], return_index=True)
    pids = dofs[np.sort(first), 0]
    types = np.array([types_by_point[int(p)] for p in pids], dtype="<U1")
    return pids, types
