"""The sample launch vehicle: geometry, structure, propellant and flight-time mass states.

A two-stage vehicle of 88 m along the basic x axis (x = 0 at the first-stage aft end, x up the
vehicle).  The first stage (kerosene/LOX, 4.6 m diameter) burns out at 120 s, the upper stage
(hydrogen/LOX, 4.2 m diameter, with the payload and fairing) ignites at 123 s.  All quantities
are SI: m, kg, s, N, Pa.

Modelling choices
-----------------
* Structure: thin-walled cylinders (or cones) with an equivalent wall thickness for stiffness
  (``A = 2 pi r t``, ``I = pi r^3 t``, ``J = 2 pi r^3 t``) and a smeared structural mass per
  section.  The bending stiffness about the y axis is 4 % above the one about z (stringer layout)
  so that the two bending planes have distinct eigenvalues and the eigenvectors are unique.
* Propellant: settled at the aft end of its tank by the axial acceleration; the liquid column
  height follows the mass left.  Propellant adds translational mass only (no torsional inertia).
* Slosh: the first lateral slosh mode of a flat-bottomed cylindrical tank (the classical
  equivalent mechanical model): slosh mass fraction ``2 R tanh(xi h / R) / (xi (xi^2 - 1) h)``
  and frequency ``omega^2 = xi a tanh(xi h / R) / R`` with ``xi = 1.8412`` and ``a`` the axial
  acceleration; the rest of the liquid is attached rigidly.
* Oscillators (engines, payload, slosh masses) are point masses with three translational DOFs,
  connected to one centreline node by a spring with a rigid offset (so rigid-body motion costs
  no strain energy).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

#: Standard gravity, m/s^2.
G0 = 9.80665
#: First root of J1'(x) = 0: the first antisymmetric slosh mode of a cylindrical tank.
XI_SLOSH = 1.8412
#: Target element length of the stick model, m.
ELEMENT_LENGTH = 1.8
#: Bending stiffness ratio EI_y / EI_z (bending in the x-z plane over the x-y plane).
BENDING_ANISOTROPY = 1.04
#: First-stage burnout and upper-stage ignition / burnout times, s.
S1_BURNOUT = 120.0
US_IGNITION = 123.0
US_BURNOUT = 543.0
#: Propellant left in the tanks at burnout (fraction of the load).
RESIDUAL = 0.02
#: Ids of the first centreline node; nodes are numbered upward from the aft end.
FIRST_NODE_ID = 101


@dataclasses.dataclass(frozen=True)
class Section:
    """One structural section (a cylinder or cone) of the stick model.

    Attributes
    ----------
    name : str
    stage : int
        1 for the first stage (jettisoned at staging), 2 for the upper stage and everything above.
    x0, x1 : float
        Aft and forward stations, m.
    r0, r1 : float
        Radius at ``x0`` and ``x1``, m (linear taper).
    thickness : float
        Equivalent wall thickness for stiffness, m.
    modulus : float
        Young's modulus, Pa.
    mass : float
        Structural mass of the section, kg, smeared uniformly along it.
    """

    name: str
    stage: int
    x0: float
    x1: float
    r0: float
    r1: float
    thickness: float
    modulus: float
    mass: float

    @property
    def length(self) -> float:
        return self.x1 - self.x0


@dataclasses.dataclass(frozen=True)
class Tank:
    """A propellant tank; the liquid settles at its aft end (``x0``)."""

    name: str
    stage: int
    x0: float
    x1: float
    radius: float
    density: float  # kg/m^3
    load: float  # kg at liftoff (first stage) or at ignition (upper stage)
    slosh_id: int  # grid id of its slosh mass


@dataclasses.dataclass(frozen=True)
class PointMass:
    """An engine or the payload: a point mass on springs, fixed over the flight."""

    name: str
    stage: int
    grid_id: int
    mass: float  # kg
    x: float  # station of the mass centre, m (on the axis)
    attach_x: float  # station of the centreline node it hangs on, m
    lateral_hz: float  # uncoupled lateral frequency (y), Hz
    anisotropy: float  # z stiffness over y stiffness
    axial_hz: float


POISSON = 0.33

SECTIONS = (
    Section("S1 aft skirt and thrust structure", 1, 0.0, 5.0, 2.3, 2.3, 9.0e-3, 71e9, 3500.0),
    Section("S1 RP-1 tank", 1, 5.0, 13.0, 2.3, 2.3, 6.5e-3, 71e9, 3000.0),
    Section("S1 intertank", 1, 13.0, 16.5, 2.3, 2.3, 6.0e-3, 71e9, 1500.0),
    Section("S1 LOX tank", 1, 16.5, 31.5, 2.3, 2.3, 7.0e-3, 71e9, 5000.0),
    Section("interstage", 1, 31.5, 40.5, 2.3, 2.1, 5.5e-3, 71e9, 2000.0),
    Section("US engine section", 2, 40.5, 44.0, 2.1, 2.1, 5.0e-3, 71e9, 1000.0),
    Section("US LOX tank", 2, 44.0, 49.0, 2.1, 2.1, 5.0e-3, 71e9, 1000.0),
    Section("US intertank", 2, 49.0, 51.0, 2.1, 2.1, 4.5e-3, 71e9, 500.0),
    Section("US LH2 tank", 2, 51.0, 66.0, 2.1, 2.1, 4.5e-3, 71e9, 2500.0),
    Section("US forward skirt and avionics", 2, 66.0, 68.0, 2.1, 2.1, 4.5e-3, 71e9, 1000.0),
    Section("payload adapter", 2, 68.0, 70.0, 2.1, 2.1, 4.0e-3, 71e9, 500.0),
    Section("payload fairing", 2, 70.0, 88.0, 2.1, 1.2, 3.5e-3, 50e9, 2000.0),
)

TANKS = (
    Tank("S1 RP-1", 1, 5.0, 13.0, 2.3, 810.0, 104_000.0, 911),
    Tank("S1 LOX", 1, 16.5, 31.5, 2.3, 1141.0, 272_000.0, 912),
    Tank("US LOX", 2, 44.0, 49.0, 2.1, 1141.0, 69_000.0, 931),
    Tank("US LH2", 2, 51.0, 66.0, 2.1, 70.8, 12_500.0, 932),
)

POINT_MASSES = (
    PointMass("S1 engines", 1, 901, 9000.0, -1.5, 0.0, 6.0, 1.08, 35.0),
    PointMass("US engine", 2, 921, 2000.0, 39.0, 40.5, 8.0, 1.06, 40.0),
    PointMass("payload", 2, 941, 8000.0, 72.5, 70.0, 9.0, 1.05, 40.0),
)
#: Slosh masses: z stiffness over y stiffness (baffles), axial frequency (stiff), Hz.
SLOSH_ANISOTROPY = 1.05
SLOSH_AXIAL_HZ = 60.0
#: Separation plane (first-stage / upper-stage interface), m.
SEPARATION_X = 40.5


# ---------------------------------------------------------------------------- flight profile
def propellant_mass(tank: Tank, t: float) -> float:
    """Propellant left in ``tank`` at flight time ``t`` (s), kg (linear burn, 2 % residual)."""
    if tank.stage == 1:
        frac = min(max(t, 0.0), S1_BURNOUT) / S1_BURNOUT
    else:
        frac = min(max(t - US_IGNITION, 0.0), US_BURNOUT - US_IGNITION) / (US_BURNOUT - US_IGNITION)
    return tank.load * (1.0 - (1.0 - RESIDUAL) * frac)


def is_staged(t: float) -> bool:
    """True once the first stage has separated (after burnout)."""
    return t > S1_BURNOUT


def thrust(t: float) -> float:
    """Thrust in N: the first-stage engines up to burnout, the upper-stage engine after."""
    if not is_staged(t):
        return 6.6e6 + 0.8e6 * min(max(t, 0.0), S1_BURNOUT) / S1_BURNOUT
    return 1.1e6


def stages_present(t: float) -> tuple[int, ...]:
    return (2,) if is_staged(t) else (1, 2)


def total_mass(t: float) -> float:
    """Vehicle mass at time ``t``, kg, summed from the parts list (independent of the FE model)."""
    stages = stages_present(t)
    m = sum(s.mass for s in SECTIONS if s.stage in stages)
    m += sum(p.mass for p in POINT_MASSES if p.stage in stages)
    m += sum(propellant_mass(k, t) for k in TANKS if k.stage in stages)
    return m


def axial_acceleration(t: float) -> float:
    """Thrust acceleration felt by the propellant, m/s^2 (throttled to at most 4.5 g)."""
    return min(thrust(t) / total_mass(t), 4.5 * G0)


def slosh_parameters(tank: Tank, t: float) -> tuple[float, float, float, float]:
    """``(liquid mass kg, slosh mass kg, slosh circular frequency rad/s, liquid height m)``."""
    return settled_slosh(tank, propellant_mass(tank, t), axial_acceleration(t))


def settled_slosh(tank: Tank, m_liq: float, accel: float) -> tuple[float, float, float, float]:
    """The first slosh mode of ``m_liq`` kg settled in ``tank`` under an axial acceleration
    ``accel`` (m/s^2): ``(liquid mass, slosh mass, slosh circular frequency, liquid height)``."""
    area = math.pi * tank.radius**2
    h = m_liq / (tank.density * area)
    if h > tank.x1 - tank.x0:
        raise ValueError(f"tank {tank.name}: {m_liq:.0f} kg does not fit (height {h:.2f} m)")
    xi, r = XI_SLOSH, tank.radius
    th = math.tanh(xi * h / r)
    frac = 2.0 * r * th / (xi * (xi**2 - 1.0) * h)
    omega = math.sqrt(xi * accel * th / r)
    return m_liq, frac * m_liq, omega, h


# ---------------------------------------------------------------------------- the stick model
@dataclasses.dataclass(frozen=True)
class Oscillator:
    """A point mass on a 3-D spring, hung on a centreline node with a rigid offset.

    Attributes
    ----------
    grid_id : int
    name : str
    node_id : int
        The centreline node it is connected to.
    position : (3,) float64
        Where the mass sits, m, basic frame.
    mass : float
        kg.
    stiffness : (3,) float64
        Spring rates along basic x, y, z, N/m.
    """

    grid_id: int
    name: str
    node_id: int
    position: np.ndarray
    mass: float
    stiffness: np.ndarray


@dataclasses.dataclass(frozen=True)
class StickModel:
    """A beam stick model at one mass state.

    Attributes
    ----------
    time : float
        Flight time, s.
    node_ids : (n_nodes,) int64
    node_x : (n_nodes,) float64
        Node stations, m; nodes lie on the x axis.
    elements : list of dict
        Per element: ``i, j`` (node positions), ``EA, EIy, EIz, GJ`` (N, N m^2),
        ``mu`` (translational mass per length, kg/m), ``ip`` (torsional inertia per length,
        kg m).
    oscillators : tuple of Oscillator
    """

    time: float
    node_ids: np.ndarray
    node_x: np.ndarray
    elements: list
    oscillators: tuple
    #: Node-to-node springs (none: one beam).
    links: tuple = ()

    @property
    def staged(self) -> bool:
        return is_staged(self.time)

    @property
    def node_xyz(self) -> np.ndarray:
        """(n_nodes, 3) basic positions: on the x axis."""
        return np.column_stack([self.node_x, np.zeros((self.node_x.size, 2))])

    def points_xyz(self) -> dict[int, tuple[float, float, float]]:
        """Every grid (centreline then oscillators) with its basic coordinates, m."""
        pts = {
            int(i): (float(x), 0.0, 0.0) for i, x in zip(self.node_ids, self.node_x, strict=True)
        }
        for o in self.oscillators:
            pts[o.grid_id] = tuple(float(v) for v in o.position)
        return pts


def _stations() -> np.ndarray:
    xs = [SECTIONS[0].x0]
    for s in SECTIONS:
        n = math.ceil(s.length / ELEMENT_LENGTH - 1e-9)
        xs.extend(s.x0 + s.length * np.arange(1, n + 1) / n)
    return np.array(xs)


#: Stations of the full-stack nodes (m) and their ids.
STATIONS = _stations()
NODE_IDS = FIRST_NODE_ID + np.arange(STATIONS.size, dtype=np.int64)


def section_at(sections, xm: float) -> Section:
    """The section of ``sections`` that holds station ``xm`` (m)."""
    for s in sections:
        if s.x0 <= xm <= s.x1:
            return s
    raise ValueError(f"station {xm} m is outside the beam")


def attached_liquid(x0: float, x1: float, settled) -> float:
    """Rigidly attached liquid mass between stations x0 and x1, kg (slosh masses excluded).

    ``settled``: ``(tank, settled_slosh(...))`` of every tank on the beam."""
    m = 0.0
    for k, (m_liq, m_s, _, h) in settled:
        lo, hi = k.x0, k.x0 + h
        overlap = max(0.0, min(x1, hi) - max(x0, lo))
        m += (m_liq - m_s) * overlap / h
    return m


def section_element(s: Section, x0: float, x1: float, mu_extra: float, i: int, j: int) -> dict:
    """The properties of a beam element of section ``s`` from station ``x0`` to ``x1`` between
    node positions ``i`` and ``j`` (see :func:`lsqi_prep.samples.fem.beam_element`):
    thin-walled at the radius of its midpoint, the section's smeared mass plus ``mu_extra``
    (kg/m, propellant) per length, torsional inertia from the structure only."""
    xm, le = 0.5 * (x0 + x1), x1 - x0
    r = s.r0 + (s.r1 - s.r0) * (xm - s.x0) / s.length
    a, inertia = 2 * math.pi * r * s.thickness, math.pi * r**3 * s.thickness
    polar = 2.0 * inertia
    g = s.modulus / (2.0 * (1.0 + POISSON))
    mu_s = s.mass / s.length
    return dict(
        i=i,
        j=j,
        L=le,
        EA=s.modulus * a,
        EIz=s.modulus * inertia,
        EIy=BENDING_ANISOTROPY * s.modulus * inertia,
        GJ=g * polar,
        mu=mu_s + mu_extra,
        ip=mu_s * r**2,
    )


def _node_near(xs: np.ndarray, ids: np.ndarray, x: float) -> int:
    return int(ids[int(np.argmin(np.abs(xs - x)))])


def stick_model(t: float) -> StickModel:
    """The stick model at flight time ``t`` (s): the full stack up to burnout, then the upper
    stage alone (its node ids as in the full stack)."""
    stages = stages_present(t)
    keep = STATIONS >= SEPARATION_X - 1e-9 if is_staged(t) else np.ones(STATIONS.size, bool)
    xs, ids = STATIONS[keep], NODE_IDS[keep]
    settled = [(k, slosh_parameters(k, t)) for k in TANKS if k.stage in stages]
    elements = []
    for e in range(xs.size - 1):
        x0, x1 = xs[e], xs[e + 1]
        s = section_at(SECTIONS, 0.5 * (x0 + x1))
        elements.append(
            section_element(s, x0, x1, attached_liquid(x0, x1, settled) / (x1 - x0), e, e + 1)
        )
    osc = []
    for p in POINT_MASSES:
        if p.stage not in stages:
            continue
        ky = p.mass * (2 * math.pi * p.lateral_hz) ** 2
        kx = p.mass * (2 * math.pi * p.axial_hz) ** 2
        osc.append(
            Oscillator(
                p.grid_id,
                p.name,
                _node_near(xs, ids, p.attach_x),
                np.array([p.x, 0.0, 0.0]),
                p.mass,
                np.array([kx, ky, p.anisotropy * ky]),
            )
        )
    for k in TANKS:
        if k.stage not in stages:
            continue
        _, m_s, omega, h = slosh_parameters(k, t)
        xs_s = k.x0 + h - (k.radius / XI_SLOSH) * math.tanh(XI_SLOSH * h / (2 * k.radius))
        ky = m_s * omega**2
        kx = m_s * (2 * math.pi * SLOSH_AXIAL_HZ) ** 2
        osc.append(
            Oscillator(
                k.slosh_id,
                f"{k.name} slosh",
                _node_near(xs, ids, xs_s),
                np.array([xs_s, 0.0, 0.0]),
                m_s,
                np.array([kx, ky, SLOSH_ANISOTROPY * ky]),
            )
        )
    osc.sort(key=lambda o: o.grid_id)
    return StickModel(float(t), ids, xs, elements, tuple(osc))
