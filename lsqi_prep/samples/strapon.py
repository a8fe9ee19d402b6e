"""The second sample vehicle: a core stage with two strap-on boosters, an upper stage, payload
and fairing, with booster separation and core separation.

A 56 m vehicle along the basic x axis (x = 0 at the core's aft end).  Two solid boosters of
24 m sit beside the core at y = +-3.2 m, each held by an aft and a forward attachment strut
(springs with rigid offsets); they burn out at 100 s and separate.  The liquid core burns to
200 s and separates from the upper stage, which carries the payload under its fairing.  SI units
(m, kg, s, N, Pa).

Each booster's grids (its beam nodes and its nozzle) are given and output in its own CORD2R
frame, ``z`` along the booster axis and ``x`` pointing away from the core, as a booster model
delivered by its supplier would be: the mode shapes of those grids are printed in that frame.

Modelling choices are those of :mod:`.vehicle` (thin-walled sections, settled liquid with the
first slosh mode of each tank as an oscillator, engines and payload as point masses on springs);
the solid propellant is bonded to the motor case and drains uniformly along it.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from ..geometry import Frame
from .fem import Link
from .vehicle import (
    SLOSH_ANISOTROPY,
    SLOSH_AXIAL_HZ,
    XI_SLOSH,
    Oscillator,
    PointMass,
    Section,
    Tank,
    attached_liquid,
    section_at,
    section_element,
    settled_slosh,
)

#: Target element length, m.
ELEMENT_LENGTH = 2.0
#: Booster burnout (they separate right after), core burnout (the core separates right after),
#: upper-stage ignition and burnout, s.
BOOSTER_BURNOUT = 100.0
CORE_BURNOUT = 200.0
US_IGNITION = 203.0
US_BURNOUT = 600.0
#: Propellant left at burnout (fraction of the load).
RESIDUAL = 0.02
#: Core / upper-stage separation plane, m.
CORE_SEPARATION_X = 34.0
#: Booster axes: y = +-BOOSTER_Y, from x = BOOSTER_X0 to BOOSTER_X1.
BOOSTER_Y = 3.2
BOOSTER_X0, BOOSTER_X1 = 2.0, 26.0
#: First node id of the core (and upper stage) beam and of each booster's beam.
CORE_FIRST_ID = 1001
BOOSTER_FIRST_IDS = (2001, 3001)
#: The CORD2R frame of each booster.
BOOSTER_FRAMES = (10, 20)
#: Thrust, N: per booster, core, upper stage.
BOOSTER_THRUST = 1.7e6
CORE_THRUST = 1.3e6
US_THRUST = 1.1e5
#: The thrust acceleration felt by the propellant is at most this many g.
MAX_G = 5.0
G0 = 9.80665

# Sections of the core / upper-stage beam ("core" or "upper") and of one booster ("booster").
CORE_SECTIONS = (
    Section("core aft skirt", 1, 0.0, 4.0, 1.8, 1.8, 8.0e-3, 71e9, 2500.0),
    Section("core LH2 tank", 1, 4.0, 20.0, 1.8, 1.8, 5.0e-3, 71e9, 4000.0),
    Section("core intertank", 1, 20.0, 22.0, 1.8, 1.8, 6.0e-3, 71e9, 800.0),
    Section("core LOX tank", 1, 22.0, 30.0, 1.8, 1.8, 6.0e-3, 71e9, 2500.0),
    Section("core forward skirt", 1, 30.0, 34.0, 1.8, 1.8, 5.0e-3, 71e9, 1000.0),
    Section("US engine section", 2, 34.0, 36.0, 1.8, 1.8, 4.0e-3, 71e9, 500.0),
    Section("US tank", 2, 36.0, 44.0, 1.8, 1.8, 4.0e-3, 71e9, 1500.0),
    Section("US forward skirt", 2, 44.0, 46.0, 1.8, 1.8, 4.0e-3, 71e9, 300.0),
    Section("payload adapter", 2, 46.0, 47.0, 1.8, 1.8, 3.5e-3, 71e9, 200.0),
    Section("payload fairing", 2, 47.0, 56.0, 1.8, 0.9, 3.0e-3, 50e9, 1200.0),
)
BOOSTER_SECTIONS = (
    Section("booster aft skirt", 0, 2.0, 5.0, 1.1, 1.1, 8.0e-3, 71e9, 800.0),
    Section("booster motor case", 0, 5.0, 23.0, 1.1, 1.1, 9.0e-3, 200e9, 4000.0),
    Section("booster nose", 0, 23.0, 26.0, 1.1, 0.4, 3.0e-3, 71e9, 300.0),
)
#: Solid propellant per booster, kg, bonded along the motor case.
BOOSTER_PROPELLANT = 45_000.0
CORE_TANKS = (
    Tank("core LH2", 1, 4.0, 20.0, 1.8, 70.8, 11_000.0, 9011),
    Tank("core LOX", 1, 22.0, 30.0, 1.8, 1141.0, 66_000.0, 9012),
    Tank("US propellant", 2, 36.0, 44.0, 1.8, 1000.0, 16_000.0, 9051),
)
CORE_MASSES = (
    PointMass("core engine", 1, 9001, 3000.0, -1.0, 0.0, 7.0, 1.05, 35.0),
    PointMass("US engine", 2, 9041, 800.0, 33.0, 34.0, 10.0, 1.04, 40.0),
    PointMass("payload", 2, 9061, 5000.0, 50.0, 47.0, 8.0, 1.05, 40.0),
)
#: Each booster's nozzle: (grid id per booster), mass kg, station m, lateral and axial Hz.
NOZZLE_IDS = (9021, 9031)
NOZZLE = PointMass("booster nozzle", 0, 0, 1500.0, 1.0, BOOSTER_X0, 9.0, 1.03, 45.0)
#: Where the attachment struts act: between the core's and the booster's skins, |y| (m).
STRUT_Y = 1.95
#: Attachment struts: station x and offset z (m), spring rates along basic x, radial,
#: tangential (N/m).  One aft ball joint and a forward pair of struts (two struts side by
#: side, so that the booster cannot roll about the line through its attachments).
ATTACHMENTS = (
    (4.0, 0.0, (6.0e8, 3.0e8, 1.5e8)),
    (22.0, 0.6, (0.5e8, 2.0e8, 1.0e8)),
    (22.0, -0.6, (0.5e8, 2.0e8, 1.0e8)),
)


# ---------------------------------------------------------------------------- flight profile
def boosters_attached(t: float) -> bool:
    return t <= BOOSTER_BURNOUT


def core_attached(t: float) -> bool:
    return t <= CORE_BURNOUT


def _burn(t: float, t0: float, t1: float) -> float:
    """Fraction of the load left at ``t`` for a linear burn from ``t0`` to ``t1``."""
    frac = min(max(t - t0, 0.0), t1 - t0) / (t1 - t0)
    return 1.0 - (1.0 - RESIDUAL) * frac


def booster_propellant(t: float) -> float:
    """Solid propellant left in one booster, kg."""
    return BOOSTER_PROPELLANT * _burn(t, 0.0, BOOSTER_BURNOUT)


def tank_propellant(tank: Tank, t: float) -> float:
    """Liquid left in a core or upper-stage tank, kg."""
    if tank.stage == 1:
        return tank.load * _burn(t, 0.0, CORE_BURNOUT)
    return tank.load * _burn(t, US_IGNITION, US_BURNOUT)


def _stages(t: float) -> tuple[int, ...]:
    return (1, 2) if core_attached(t) else (2,)


def total_mass(t: float) -> float:
    """Vehicle mass at ``t``, kg, from the parts list (independent of the FE model)."""
    stages = _stages(t)
    m = sum(s.mass for s in CORE_SECTIONS if s.stage in stages)
    m += sum(p.mass for p in CORE_MASSES if p.stage in stages)
    m += sum(tank_propellant(k, t) for k in CORE_TANKS if k.stage in stages)
    if boosters_attached(t):
        per = sum(s.mass for s in BOOSTER_SECTIONS) + NOZZLE.mass + booster_propellant(t)
        m += 2 * per
    return m


def thrust(t: float) -> float:
    if boosters_attached(t):
        return 2 * BOOSTER_THRUST + CORE_THRUST
    return CORE_THRUST if core_attached(t) else US_THRUST


def axial_acceleration(t: float) -> float:
    return min(thrust(t) / total_mass(t), MAX_G * G0)


# ---------------------------------------------------------------------------- the structure
@dataclasses.dataclass(frozen=True)
class Structure:
    """The stick model at one mass state: parallel beams joined by struts.

    Attributes
    ----------
    time : float
    node_ids : (n,) int64
        The core (and upper-stage) beam's nodes, then each booster's.
    node_xyz : (n, 3) float64
        Basic positions, m.
    elements : list of dict
        Beam elements along +x (see :func:`lsqi_prep.samples.fem.beam_element`): ``i, j``
        node positions, ``L, EA, EIy, EIz, GJ, mu, ip``.
    oscillators : tuple of Oscillator
    links : tuple of fem.Link
        The booster attachment struts (core node -> booster node).
    frames : dict of int to Frame
        The boosters' CORD2R frames.
    grid_frames : dict of int to int
        Grid id -> the frame its position is given in and its motion is output in (the
        boosters' grids); the others are in the basic frame.
    """

    time: float
    node_ids: np.ndarray
    node_xyz: np.ndarray
    elements: list
    oscillators: tuple
    links: tuple
    frames: dict
    grid_frames: dict

    def points_xyz(self) -> dict[int, tuple[float, float, float]]:
        """Every grid (beam nodes, then oscillators) with its basic coordinates, m."""
        pts = {
            int(i): tuple(float(v) for v in p)
            for i, p in zip(self.node_ids, self.node_xyz, strict=True)
        }
        for o in self.oscillators:
            pts[o.grid_id] = tuple(float(v) for v in o.position)
        return pts


def booster_frame(b: int) -> Frame:
    """Booster ``b``'s frame (b = 0 at +y, 1 at -y): origin at its aft end on its axis, z along
    basic x, x away from the core."""
    side = 1.0 if b == 0 else -1.0
    z = np.array([1.0, 0.0, 0.0])
    x = np.array([0.0, side, 0.0])
    return Frame(
        BOOSTER_FRAMES[b],
        "R",
        np.array([BOOSTER_X0, side * BOOSTER_Y, 0.0]),
        np.column_stack([x, np.cross(z, x), z]),
    )


def _stations(sections, x_from: float) -> np.ndarray:
    xs = [max(sections[0].x0, x_from)]
    for s in sections:
        if s.x1 <= x_from + 1e-9:
            continue
        x0 = max(s.x0, x_from)
        n = math.ceil((s.x1 - x0) / ELEMENT_LENGTH - 1e-9)
        xs.extend(x0 + (s.x1 - x0) * np.arange(1, n + 1) / n)
    return np.array(xs)


CORE_STATIONS = _stations(CORE_SECTIONS, 0.0)
CORE_NODE_IDS = CORE_FIRST_ID + np.arange(CORE_STATIONS.size, dtype=np.int64)
BOOSTER_STATIONS = _stations(BOOSTER_SECTIONS, BOOSTER_X0)


def _point_mass(p: PointMass, grid_id: int, node_id: int, position) -> Oscillator:
    ky = p.mass * (2 * math.pi * p.lateral_hz) ** 2
    kx = p.mass * (2 * math.pi * p.axial_hz) ** 2
    stiffness = np.array([kx, ky, p.anisotropy * ky])
    return Oscillator(grid_id, p.name, node_id, np.asarray(position, float), p.mass, stiffness)


def structure(t: float) -> Structure:
    """The stick model at flight time ``t`` (s): core, upper stage and boosters up to booster
    burnout, then core and upper stage up to core burnout, then the upper stage alone (node
    ids as in the full vehicle)."""
    stages = _stages(t)
    keep = CORE_STATIONS >= CORE_SEPARATION_X - 1e-9 if not core_attached(t) else slice(None)
    xs, ids = CORE_STATIONS[keep], CORE_NODE_IDS[keep]
    node_ids = [ids]
    node_xyz = [np.column_stack([xs, np.zeros((xs.size, 2))])]
    accel = axial_acceleration(t)
    settled = [
        (k, settled_slosh(k, tank_propellant(k, t), accel)) for k in CORE_TANKS if k.stage in stages
    ]
    elements = []
    for e in range(xs.size - 1):
        x0, x1 = xs[e], xs[e + 1]
        s = section_at(CORE_SECTIONS, 0.5 * (x0 + x1))
        elements.append(
            section_element(s, x0, x1, attached_liquid(x0, x1, settled) / (x1 - x0), e, e + 1)
        )
    oscillators = [
        _point_mass(p, p.grid_id, int(ids[np.argmin(np.abs(xs - p.attach_x))]), [p.x, 0.0, 0.0])
        for p in CORE_MASSES
        if p.stage in stages
    ]
    for k, (_, m_s, omega, h) in settled:
        xs_s = k.x0 + h - (k.radius / XI_SLOSH) * math.tanh(XI_SLOSH * h / (2 * k.radius))
        ky = m_s * omega**2
        kx = m_s * (2 * math.pi * SLOSH_AXIAL_HZ) ** 2
        node = int(ids[np.argmin(np.abs(xs - xs_s))])
        stiffness = np.array([kx, ky, SLOSH_ANISOTROPY * ky])
        position = np.array([xs_s, 0.0, 0.0])
        oscillators.append(
            Oscillator(k.slosh_id, f"{k.name} slosh", node, position, m_s, stiffness)
        )
    links, frames, grid_frames = [], {}, {}
    if boosters_attached(t):
        case = next(s for s in BOOSTER_SECTIONS if s.name == "booster motor case")
        for b in (0, 1):
            side = 1.0 if b == 0 else -1.0
            frame = booster_frame(b)
            frames[frame.cid] = frame
            first = sum(a.size for a in node_ids)
            bx = BOOSTER_STATIONS
            bids = BOOSTER_FIRST_IDS[b] + np.arange(bx.size, dtype=np.int64)
            node_ids.append(bids)
            node_xyz.append(
                np.column_stack([bx, np.full(bx.size, side * BOOSTER_Y), np.zeros(bx.size)])
            )
            for e in range(bx.size - 1):
                x0, x1 = bx[e], bx[e + 1]
                s = section_at(BOOSTER_SECTIONS, 0.5 * (x0 + x1))
                overlap = max(0.0, min(x1, case.x1) - max(x0, case.x0))
                extra = booster_propellant(t) * overlap / case.length / (x1 - x0)
                elements.append(section_element(s, x0, x1, extra, first + e, first + e + 1))
            for x, z, (ka, kr, kt) in ATTACHMENTS:
                core = int(np.argmin(np.abs(xs - x)))
                boost = first + int(np.argmin(np.abs(bx - x)))
                point = np.array([x, side * STRUT_Y, z])
                links.append(Link(core, boost, point, np.array([ka, kr, kt])))
            nozzle = _point_mass(
                NOZZLE, NOZZLE_IDS[b], int(bids[0]), [NOZZLE.x, side * BOOSTER_Y, 0.0]
            )
            oscillators.append(nozzle)
            grid_frames.update({int(g): frame.cid for g in (*bids, NOZZLE_IDS[b])})
    oscillators.sort(key=lambda o: o.grid_id)
    return Structure(
        float(t),
        np.concatenate(node_ids),
        np.vstack(node_xyz),
        elements,
        tuple(oscillators),
        tuple(links),
        frames,
        grid_frames,
    )
