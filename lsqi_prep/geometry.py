"""Grid geometry and coordinate frames, and rotation of mode shapes into the basic frame.

A :class:`Geometry` is a frozen record of the grid points of a finite-element model: where each
grid is (in the basic frame), the frame its position was given in (CP) and the frame its
displacements are expressed in (CD), plus the coordinate frames themselves.  Readers (today
:mod:`lsqi_prep.readers.bdf`) build it; :func:`to_basic` uses it to express eigenvectors in the
basic frame, so that a component means the same direction on every grid of every model.

Frame conventions (Nastran's)
-----------------------------
A :class:`Frame` has an origin and a rotation whose columns are its local x, y, z axes in
basic.  Local coordinates are

- ``"R"`` rectangular: ``(x, y, z)``
- ``"C"`` cylindrical: ``(r, theta, z)``, ``x = r cos(theta)``, ``y = r sin(theta)``
- ``"S"`` spherical: ``(r, theta, phi)``, ``x = r sin(theta) cos(phi)``,
  ``y = r sin(theta) sin(phi)``, ``z = r cos(theta)``

with angles in degrees.  Displacement components in a cylindrical frame are along the local
unit vectors ``(e_r, e_theta, e_z)`` at the grid, in a spherical frame along
``(e_r, e_theta, e_phi)``; rotations (R1-R3) use the same triad.

On the axis (cylindrical ``r = 0``; spherical on the polar axis or at the origin) those unit
vectors are undefined, and solvers differ: NX/Simcenter documents that the basic rectangular
axes are used there, OptiStruct the frame's own rectangular axes.  :meth:`Frame.rotation_at`
therefore takes ``on_axis="frame"`` or ``"basic"``, and :func:`to_basic` refuses such grids
unless their motion is exactly zero or the caller chooses.
"""

from __future__ import annotations

import dataclasses
import types
from collections.abc import Mapping

import numpy as np

from .arrays import frozen
from .errors import RecordError, SelectionError, listed
from .modeset import ModeSet

#: Frame types: rectangular, cylindrical, spherical.
FRAME_KINDS = ("R", "C", "S")
#: Conventions for the output directions of a grid on a cylindrical or spherical axis.
ON_AXIS = ("frame", "basic")

# A point is "on the axis" when its distance from the axis is below this fraction of the
# length scale of the problem (its distance from the origin plus the origin's offset): the
# azimuth of such a point is round-off, not data.
_AXIS_RTOL = 1e-10
# Rotation matrices must be orthonormal to this tolerance (they come from normalized
# cross products, or from a caller).
_ORTHO_TOL = 1e-9


@dataclasses.dataclass(frozen=True, eq=False)
class Frame:
    """One coordinate frame.

    Attributes
    ----------
    cid : int
        Frame id (0 is the basic frame).
    kind : str
        ``"R"``, ``"C"`` or ``"S"``.
    origin : (3,) float64
        Origin in basic coordinates, model length units.
    rotation : (3, 3) float64
        Columns are the local rectangular x, y, z axes in basic, so that
        ``basic = origin + rotation @ local_rectangular``.
    """

    cid: int
    kind: str
    origin: np.ndarray
    rotation: np.ndarray

    def __post_init__(self):
        if self.kind not in FRAME_KINDS:
            raise RecordError(
                f"frame {self.cid}: kind: expected one of {FRAME_KINDS}, found {self.kind!r}"
            )
        origin = np.array(self.origin, dtype=np.float64).reshape(-1)
        rot = np.array(self.rotation, dtype=np.float64)
        if origin.shape != (3,) or rot.shape != (3, 3):
            raise RecordError(
                f"frame {self.cid}: expected origin (3,) and rotation (3, 3), "
                f"found {origin.shape} and {rot.shape}"
            )
        if not (np.all(np.isfinite(origin)) and np.all(np.isfinite(rot))):
            raise RecordError(f"frame {self.cid}: origin and rotation must be finite")
        err = np.abs(rot.T @ rot - np.eye(3)).max()
        if err > _ORTHO_TOL or np.linalg.det(rot) < 0:
            raise RecordError(
                f"frame {self.cid}: rotation must be a proper orthonormal matrix "
                f"(found |R^T R - I| = {err:.3g}, det = {np.linalg.det(rot):.6g})"
            )
        object.__setattr__(self, "cid", int(self.cid))
        object.__setattr__(self, "origin", frozen(origin))
        object.__setattr__(self, "rotation", frozen(rot))

    @classmethod
    def from_points(cls, cid: int, kind: str, a, b, c) -> Frame:
        """The frame with origin ``a``, z axis towards ``b`` and ``c`` in its x-z plane.

        Parameters
        ----------
        a, b, c : (3,) array_like
            Basic coordinates of the three points (as on CORD1x / CORD2x cards).

        Raises
        ------
        ValueError
            When ``b`` coincides with ``a`` or ``c`` lies on the line ``a-b``.
        """
        a, b, c = (np.asarray(p, dtype=np.float64).reshape(3) for p in (a, b, c))
        z, w = b - a, c - a
        nz = np.linalg.norm(z)
        scale = max(nz, np.linalg.norm(w))
        if not nz > 1e-12 * max(np.abs(a).max(), scale):
            raise RecordError(
                f"points A {a.tolist()} and B {b.tolist()} coincide: expected a nonzero z axis A->B"
            )
        z = z / nz
        y = np.cross(z, w)
        ny = np.linalg.norm(y)
        if not ny > 1e-12 * scale:
            raise RecordError(
                f"point C {c.tolist()} lies on the z axis through A {a.tolist()} "
                f"and B {b.tolist()}: expected three non-collinear points"
            )
        y = y / ny
        x = np.cross(y, z)
        return cls(cid, kind, a, np.column_stack([x, y, z]))

    # ----------------------------------------------------------------- positions
    def to_basic(self, coords) -> np.ndarray:
        """Basic positions of points given in this frame's own coordinates.

        Parameters
        ----------
        coords : (n, 3) or (3,) array_like
            ``(x, y, z)``, ``(r, theta, z)`` or ``(r, theta, phi)``; angles in degrees.

        Returns
        -------
        (n, 3) or (3,) float64
        """
        q = np.asarray(coords, dtype=np.float64)
        flat = q.ndim == 1
        q = q.reshape(-1, 3)
        if self.kind == "C":
            t = np.radians(q[:, 1])
            q = np.column_stack([q[:, 0] * np.cos(t), q[:, 0] * np.sin(t), q[:, 2]])
        elif self.kind == "S":
            t, p = np.radians(q[:, 1]), np.radians(q[:, 2])
            st = np.sin(t)
            q = q[:, :1] * np.column_stack([st * np.cos(p), st * np.sin(p), np.cos(t)])
        out = self.origin + q @ self.rotation.T
        return out[0] if flat else out

    def from_basic(self, xyz) -> np.ndarray:
        """This frame's coordinates (angles in degrees) of basic positions: (n, 3) or (3,)."""
        p = np.asarray(xyz, dtype=np.float64)
        flat = p.ndim == 1
        q = (p.reshape(-1, 3) - self.origin) @ self.rotation
        if self.kind == "C":
            q = np.column_stack(
                [np.hypot(q[:, 0], q[:, 1]), np.degrees(np.arctan2(q[:, 1], q[:, 0])), q[:, 2]]
            )
        elif self.kind == "S":
            rho = np.hypot(q[:, 0], q[:, 1])
            q = np.column_stack(
                [
                    np.hypot(rho, q[:, 2]),
                    np.degrees(np.arctan2(rho, q[:, 2])),
                    np.degrees(np.arctan2(q[:, 1], q[:, 0])),
                ]
            )
        return q[0] if flat else q

    # ----------------------------------------------------------------- directions
    def on_axis(self, xyz) -> np.ndarray:
        """Whether each basic position lies where this frame's directions are undefined.

        Always false for a rectangular frame; for a cylindrical or spherical frame, true on
        its z (polar) axis, to a relative tolerance.  ``xyz`` : (n, 3); returns (n,) bool.
        """
        p = np.asarray(xyz, dtype=np.float64).reshape(-1, 3)
        if self.kind == "R":
            return np.zeros(len(p), dtype=bool)
        q = (p - self.origin) @ self.rotation
        rho = np.hypot(q[:, 0], q[:, 1])
        scale = np.linalg.norm(q, axis=1) + np.linalg.norm(self.origin)
        return rho <= _AXIS_RTOL * scale

    def rotation_at(self, xyz, on_axis: str = "frame") -> np.ndarray:
        """Rotation from this frame's displacement components into basic, at each position.

        Parameters
        ----------
        xyz : (n, 3) array_like
            Basic positions of the grids.
        on_axis : {"frame", "basic"}
            Directions for grids on a cylindrical/spherical axis (see the module notes):
            this frame's rectangular axes, or the basic axes.

        Returns
        -------
        (n, 3, 3) float64
            ``R[i] @ u_local = u_basic``; columns are the local unit vectors in basic.
        """
        if on_axis not in ON_AXIS:
            raise SelectionError(f"on_axis: expected one of {ON_AXIS}, found {on_axis!r}")
        p = np.asarray(xyz, dtype=np.float64).reshape(-1, 3)
        n = len(p)
        if self.kind == "R":
            return np.broadcast_to(self.rotation, (n, 3, 3)).copy()
        q = (p - self.origin) @ self.rotation
        phi = np.arctan2(q[:, 1], q[:, 0])  # azimuth in the local x-y plane
        cp, sp = np.cos(phi), np.sin(phi)
        zero, one = np.zeros(n), np.ones(n)
        if self.kind == "C":
            cols = [(cp, sp, zero), (-sp, cp, zero), (zero, zero, one)]
        else:
            th = np.arctan2(np.hypot(q[:, 0], q[:, 1]), q[:, 2])  # polar angle from local z
            ct, st = np.cos(th), np.sin(th)
            cols = [(st * cp, st * sp, ct), (ct * cp, ct * sp, -st), (-sp, cp, zero)]
        local = np.stack([np.stack(c, axis=1) for c in cols], axis=2)  # (n, 3 rows, 3 cols)
        out = self.rotation @ local
        axis = self.on_axis(p)
        if np.any(axis):
            out[axis] = self.rotation if on_axis == "frame" else np.eye(3)
        return out


#: The basic frame.
BASIC = Frame(0, "R", np.zeros(3), np.eye(3))


def sorted_lookup(sorted_ids: np.ndarray, point_ids) -> tuple[np.ndarray, np.ndarray]:
    """Positions of ``point_ids`` in the ascending ``sorted_ids``: ``(pos, found)``, ``pos``
    valid where ``found``."""
    want = np.asarray(point_ids, dtype=np.int64).reshape(-1)
    if sorted_ids.size == 0:
        return np.zeros(want.size, dtype=np.int64), np.zeros(want.size, dtype=bool)
    pos = np.clip(np.searchsorted(sorted_ids, want), 0, sorted_ids.size - 1)
    return pos, sorted_ids[pos] == want


def positions(sorted_ids: np.ndarray, xyz: np.ndarray, point_ids) -> np.ndarray:
    """Rows of ``xyz`` ((n, 3), aligned with the ascending ``sorted_ids``) for ``point_ids``:
    (m, 3) float64, NaN where a point is not listed."""
    pos, found = sorted_lookup(sorted_ids, point_ids)
    out = np.full((pos.size, 3), np.nan)
    out[found] = xyz[pos[found]]
    return out


@dataclasses.dataclass(frozen=True, eq=False)
class Geometry:
    """The grid points of a model and its coordinate frames.

    Attributes
    ----------
    point_ids : (n,) int64
        Grid ids, ascending, unique.
    xyz : (n, 3) float64
        Positions in the basic frame, model length units.
    cp : (n,) int64
        Frame each position was given in.
    cd : (n,) int64
        Frame the grid's displacements are expressed in (0 basic; -1 a fluid grid point, whose
        single DOF is a scalar).
    frames : mapping int -> Frame
        Every resolved frame, including 0 (basic).
    ps : (n,) str
        Permanent single-point constraint digits ("" for none).
    seid : (n,) int64
        Superelement ids (0 for the residual).
    files : tuple of str
        The files read (the top file first, then includes), ``"<stream>"`` for a buffer.
    sha256 : tuple of str
        Hex digest of each of ``files``' bytes as read ("" for a buffer); empty when not
        known.
    unresolved_frames : mapping int -> str
        Frames defined in the source but not resolvable and not needed by any grid (a CORD1x
        whose grids are absent), with the reason.
    """

    point_ids: np.ndarray
    xyz: np.ndarray
    cp: np.ndarray
    cd: np.ndarray
    frames: Mapping[int, Frame]
    ps: np.ndarray | None = None
    seid: np.ndarray | None = None
    files: tuple[str, ...] = ()
    unresolved_frames: Mapping[int, str] = dataclasses.field(default_factory=dict)
    sha256: tuple[str, ...] = ()

    def __post_init__(self):
        set_ = object.__setattr__
        ids = np.ascontiguousarray(self.point_ids, dtype=np.int64).reshape(-1)
        n = ids.size
        xyz = np.ascontiguousarray(self.xyz, dtype=np.float64).reshape(n, 3)
        cp = np.ascontiguousarray(self.cp, dtype=np.int64).reshape(-1)
        cd = np.ascontiguousarray(self.cd, dtype=np.int64).reshape(-1)
        ps = np.asarray([""] * n if self.ps is None else self.ps, dtype=str).reshape(-1)
        seid = np.ascontiguousarray(
            np.zeros(n) if self.seid is None else self.seid, dtype=np.int64
        ).reshape(-1)
        for name, v in (("cp", cp), ("cd", cd), ("ps", ps), ("seid", seid)):
            if v.size != n:
                raise RecordError(f"{name}: expected {n} entries (point_ids), found {v.size}")
        if n and np.any(np.diff(ids) <= 0):
            raise RecordError("point_ids: expected ascending unique ids")
        frames = dict(self.frames)
        frames.setdefault(0, BASIC)
        for cid, f in frames.items():
            if not isinstance(f, Frame) or f.cid != cid:
                raise RecordError(f"frames[{cid}]: expected a Frame with cid {cid}")
        undefined = sorted(set(cp.tolist()) - set(frames)) + sorted(
            set(cd[cd != -1].tolist()) - set(frames)
        )
        if undefined:
            raise RecordError(f"cp/cd: frame(s) {sorted(set(undefined))} not in frames")
        for name, v in (
            ("point_ids", ids),
            ("xyz", xyz),
            ("cp", cp),
            ("cd", cd),
            ("ps", ps),
            ("seid", seid),
        ):
            set_(self, name, frozen(v))
        set_(self, "frames", types.MappingProxyType(frames))
        set_(self, "files", tuple(str(f) for f in self.files))
        set_(self, "sha256", tuple(str(d) for d in self.sha256))
        if self.sha256 and len(self.sha256) != len(self.files):
            raise RecordError(
                f"sha256: expected one digest per file ({len(self.files)}), "
                f"found {len(self.sha256)}"
            )
        set_(self, "unresolved_frames", types.MappingProxyType(dict(self.unresolved_frames)))

    def __reduce__(self):
        # Read-only mappings do not pickle: rebuild from plain dicts, so a prepared model
        # goes to and from a worker process as it is.
        values = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}
        values["frames"] = dict(self.frames)
        values["unresolved_frames"] = dict(self.unresolved_frames)
        return type(self), tuple(values.values())

    @property
    def n_points(self) -> int:
        return self.point_ids.size

    def lookup(self, point_ids) -> tuple[np.ndarray, np.ndarray]:
        """Rows of ``point_ids`` ((m,) int): ``(rows, found)``, rows valid where found."""
        return sorted_lookup(self.point_ids, point_ids)

    def positions(self, point_ids) -> np.ndarray:
        """Basic-frame positions (m, 3) of ``point_ids``; NaN rows for grids not here."""
        return positions(self.point_ids, self.xyz, point_ids)

    def index(self, point_ids) -> np.ndarray:
        """Rows of ``point_ids`` ((m,) int) in this geometry.

        Raises
        ------
        SelectionError
            Naming the first missing grids.
        """
        want = np.asarray(point_ids, dtype=np.int64).reshape(-1)
        rows, found = self.lookup(want)
        if not np.all(found):
            raise SelectionError(
                f"{_list(want[~found])} not in the geometry ({', '.join(self.files) or '<memory>'})"
            )
        return rows

    def cd_rotations(self, point_ids=None, on_axis: str = "frame") -> np.ndarray:
        """For each grid, the rotation from its CD components into basic at its position.

        Parameters
        ----------
        point_ids : (m,) int, optional
            Grids to give (default: all, in ``point_ids`` order).
        on_axis : {"frame", "basic"}
            See :meth:`Frame.rotation_at`.

        Returns
        -------
        (m, 3, 3) float64
            ``R[i] @ u_cd = u_basic``.  Identity for CD 0 and for fluid points (CD -1).
        """
        rows = np.arange(self.n_points) if point_ids is None else self.index(point_ids)
        out = np.broadcast_to(np.eye(3), (rows.size, 3, 3)).copy()
        cds = self.cd[rows]
        for cid in np.unique(cds):
            if cid <= 0:
                continue
            sel = cds == cid
            out[sel] = self.frames[int(cid)].rotation_at(self.xyz[rows[sel]], on_axis)
        return out

    def on_axis(self, point_ids=None) -> np.ndarray:
        """Whether each grid lies on the axis of its cylindrical/spherical CD frame: (m,) bool."""
        rows = np.arange(self.n_points) if point_ids is None else self.index(point_ids)
        out = np.zeros(rows.size, dtype=bool)
        cds = self.cd[rows]
        for cid in np.unique(cds):
            if cid > 0:
                sel = cds == cid
                out[sel] = self.frames[int(cid)].on_axis(self.xyz[rows[sel]])
        return out


def _list(ids, limit: int = 10) -> str:
    ids = [int(i) for i in ids]
    return f"{len(ids)} grid(s) {listed(ids, limit)}"


_MISSING = ("error", "assume-basic")
_ON_AXIS_CHOICES = ("error", *ON_AXIS)


def to_basic(
    modeset: ModeSet, geometry: Geometry, *, on_missing: str = "error", on_axis: str = "error"
) -> ModeSet:
    """The mode set with every grid's components expressed in the basic frame.

    Translations (components 1-3) and rotations (4-6) of each grid whose output frame CD is
    not basic are rotated as 3-vectors by :meth:`Geometry.cd_rotations`.  Scalar and extra
    points, fluid grids (CD -1) and grids in the basic frame are left untouched.

    Parameters
    ----------
    modeset : ModeSet
    geometry : Geometry
        Must hold the mode set's grids.
    on_missing : {"error", "assume-basic"}
        What to do with grids of the mode set that the geometry lacks: raise naming them, or
        leave their components as they are (declaring them already in basic).
    on_axis : {"error", "frame", "basic"}
        Grids on the axis of their cylindrical/spherical CD frame have solver-dependent
        directions: raise (unless all their components in the mode set are exactly zero, as
        for a fully constrained grid), or use the frame's or the basic rectangular axes.

    Returns
    -------
    ModeSet
        Same DOFs, modes and metadata; ``shapes`` rotated.

    Raises
    ------
    SelectionError
        Grids missing from the geometry (with ``on_missing="error"``); a grid with CD not basic
        that carries only some of its three translations (or rotations), which cannot be
        rotated; an on-axis grid with nonzero motion (with ``on_axis="error"``).
    """
    if on_missing not in _MISSING:
        raise SelectionError(f"on_missing: expected one of {_MISSING}, found {on_missing!r}")
    if on_axis not in _ON_AXIS_CHOICES:
        raise SelectionError(f"on_axis: expected one of {_ON_AXIS_CHOICES}, found {on_axis!r}")
    grids = modeset.point_ids[modeset.point_types == "G"]
    rows, found = geometry.lookup(grids)
    if not np.all(found) and on_missing == "error":
        raise SelectionError(
            f"{modeset.describe()}: {_list(grids[~found])} of the mode set not in the geometry "
            f"({', '.join(geometry.files) or '<memory>'}); their output frames are unknown. "
            "Give the deck that defines them, or on_missing='assume-basic' if their "
            "components are known to be in the basic frame"
        )
    cd = np.where(found, geometry.cd[rows], 0)
    need = cd > 0
    gids, grows = grids[need], rows[need]
    if gids.size == 0:
        return modeset

    # Row of every (grid, component 1..6) in the shapes, -1 where absent.
    keys = modeset.dofs[:, 0] * 8 + modeset.dofs[:, 1]
    order = np.argsort(keys, kind="stable")
    want = gids[:, None] * 8 + np.arange(1, 7)[None, :]
    pos = np.clip(np.searchsorted(keys, want, sorter=order), 0, keys.size - 1)
    dof_rows = order[pos]
    dof_rows = np.where(keys[dof_rows] == want, dof_rows, -1)  # (m, 6)

    shapes = modeset.shapes
    axis = np.zeros(gids.size, dtype=bool)
    if on_axis == "error":
        axis = geometry.on_axis(gids)
        if np.any(axis):
            r = dof_rows[axis]
            moving = np.array([np.any(shapes[rr[rr >= 0]] != 0) for rr in r])
            if np.any(moving):
                bad = gids[axis][moving]
                raise SelectionError(
                    f"{modeset.describe()}: {_list(bad)} lie on the axis of their cylindrical "
                    "or spherical output frame, where the displacement directions are not "
                    "defined and solvers differ; choose on_axis='basic' (NX/Simcenter) or "
                    "on_axis='frame' (the frame's rectangular axes)"
                )
    R = geometry.cd_rotations(gids, on_axis="frame" if on_axis == "error" else on_axis)
    new = shapes.copy()
    for first, label in ((0, "translations T1-T3"), (3, "rotations R1-R3")):
        r = dof_rows[:, first : first + 3]
        present = r >= 0
        partial = present.any(axis=1) & ~present.all(axis=1)
        if np.any(partial):
            raise SelectionError(
                f"{modeset.describe()}: {_list(gids[partial])} carry only some of their "
                f"{label} and their output frame is not basic, so they cannot be rotated "
                f"(first: grid {int(gids[partial][0])}, CD "
                f"{int(geometry.cd[grows[partial][0]])})"
            )
        full = present.all(axis=1) & ~axis
        if np.any(full):
            rr = r[full]
            new[rr] = np.einsum("gij,gjm->gim", R[full], shapes[rr])
    return modeset.replace(shapes=new)
