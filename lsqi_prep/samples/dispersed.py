"""Dispersed versions of the sample vehicle: a seeded Monte Carlo set of mass and stiffness.

Each dispersion scales, per element group, the structural mass (uniform within +-5 %) and the
stiffness (within +-3 %): every structural section of :data:`~.vehicle.SECTIONS` (its smeared
mass and torsional inertia; EA, EI and GJ) and every engine and payload oscillator (its mass;
its spring rates).  Propellant and slosh follow the flight profile as in the nominal vehicle.
Dispersion 0 is the nominal vehicle; the factors of dispersion ``i`` depend on the seed and
``i`` alone, so a set of 3 holds the first 3 of a set of 300.

``generate_dispersions(directory, n)`` writes, for dispersions 0..n, the f06 of every flight
time in ``d<id>/``, the bulk data once per flight time (the geometry does not change), the
factors (``dispersions.csv``) and ``manifest.yaml`` with ``dispersions:`` (the gridpoints,
transitions and mode selection of the sample set's manifest).
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np

from . import generate, nastran, vehicle

#: Half-widths of the uniform dispersions: structural mass and stiffness, per element group.
MASS_SPREAD = 0.05
STIFFNESS_SPREAD = 0.03
#: The default seed of ``lsqi-prep samples --dispersions``.
SEED = 2012


@dataclasses.dataclass(frozen=True)
class Dispersion:
    """Scale factors of one dispersion, by element group name.

    Attributes
    ----------
    id : int
    mass, stiffness : dict of str to float
        Per section and per engine/payload oscillator.
    """

    id: int
    mass: dict
    stiffness: dict


def groups() -> list[str]:
    """The element groups a dispersion scales: sections, then engine and payload masses."""
    return [s.name for s in vehicle.SECTIONS] + [p.name for p in vehicle.POINT_MASSES]


def dispersion(i: int, seed: int = SEED) -> Dispersion:
    """The factors of dispersion ``i`` (0: the nominal vehicle, every factor 1)."""
    names = groups()
    if i == 0:
        ones = dict.fromkeys(names, 1.0)
        return Dispersion(0, ones, dict(ones))
    rng = np.random.default_rng([seed, i])
    m = 1.0 + MASS_SPREAD * rng.uniform(-1.0, 1.0, len(names))
    k = 1.0 + STIFFNESS_SPREAD * rng.uniform(-1.0, 1.0, len(names))
    return Dispersion(
        i,
        dict(zip(names, m.tolist(), strict=True)),
        dict(zip(names, k.tolist(), strict=True)),
    )


def disperse(stick: vehicle.StickModel, d: Dispersion) -> vehicle.StickModel:
    """``stick`` with the factors of ``d`` applied."""
    elements = []
    for e in stick.elements:
        xm = 0.5 * (stick.node_x[e["i"]] + stick.node_x[e["j"]])
        s = next(s for s in vehicle.SECTIONS if s.x0 <= xm <= s.x1)
        fm, fk = d.mass[s.name], d.stiffness[s.name]
        structural = s.mass / s.length
        elements.append(
            {
                **e,
                "mu": e["mu"] + (fm - 1.0) * structural,
                "ip": e["ip"] * fm,
                **{key: e[key] * fk for key in ("EA", "EIy", "EIz", "GJ")},
            }
        )
    by_grid = {p.grid_id: p.name for p in vehicle.POINT_MASSES}
    osc = []
    for o in stick.oscillators:
        name = by_grid.get(o.grid_id)
        if name is not None:
            o = dataclasses.replace(
                o, mass=o.mass * d.mass[name], stiffness=o.stiffness * d.stiffness[name]
            )
        osc.append(o)
    return dataclasses.replace(stick, elements=elements, oscillators=tuple(osc))


def _manifest(ids: list[int], models: list[generate.SampleModel]) -> str:
    lines = [
        "# lsqi-prep sample dispersed set: the sample vehicle with seeded mass (+-5 %) and",
        "# stiffness (+-3 %) dispersions per element group (dispersions.csv); 0 is nominal.",
        "# Written by lsqi_prep.samples.dispersed; do not edit by hand.",
        "format: lsqi-prep-manifest/1",
        f"dispersions: {{range: [{ids[0]}, {ids[-1]}], nominal: 0, table: "
        '"d{dispersion:03d}.h5"}',
        "models:",
    ]
    for m in models:
        lines.append(
            f"  - {{name: {m.name}, time: {m.time:.1f}, source: "
            f'"d{{dispersion:03d}}/{m.name}.f06", geometry: {m.name}.bdf, '
            f'label: "{m.label}"}}'
        )
    first_us = int(vehicle.NODE_IDS[vehicle.STATIONS >= vehicle.SEPARATION_X - 1e-9][0])
    lines += [
        f"modes: {{count: {generate.MANIFEST_MODE_COUNT}, rigid_threshold: 1.0e-3}}",
        "# Centreline nodes of the full stack, the same for every dispersion; the upper-stage",
        f"# models have the ids from {first_us} up.  With method: auto the points would be",
        "# chosen once over the nominal and the dispersions (dispersions: gridpoints: joint).",
        f"gridpoints: {{ranges: [[{int(vehicle.NODE_IDS[0])}, {int(vehicle.NODE_IDS[-1])}]]}}",
        "components: [2, 3]",
        "transitions:",
    ]
    return "\n".join(lines + generate.transition_lines(models)) + "\n"


def generate_dispersions(
    directory: str | Path, n: int, seed: int = SEED, times=generate.TIMES
) -> list[Path]:
    """Write the nominal vehicle and dispersions 1..n into ``directory``; returns the files.

    Parameters
    ----------
    directory : path
        Created if missing.
    n : int
        Dispersions besides the nominal (>= 1).
    seed : int
    times : sequence of float
        Flight times, s (default: the sample set's).
    """
    if n < 1:
        raise ValueError(f"n: expected at least one dispersion, found {n}")
    d = Path(directory)
    d.mkdir(parents=True, exist_ok=True)
    written: list[Path] = []
    nominal = []
    ids = list(range(n + 1))
    for t in times:
        stick = vehicle.stick_model(t)
        nominal.append(generate.sample_model(t, stick=stick))
        path = d / f"{generate.model_name(t)}.bdf"
        nastran.write_bdf(stick.points_xyz(), path, comments=[f"{generate.TITLE}: {path.stem}"])
        written.append(path)
    rows = ["dispersion,group,mass_factor,stiffness_factor"]
    for i in ids:
        disp = dispersion(i, seed)
        rows += [f"{i},{g},{disp.mass[g]:.6f},{disp.stiffness[g]:.6f}" for g in groups()]
        sub = d / f"d{i:03d}"
        sub.mkdir(exist_ok=True)
        for t, nom in zip(times, nominal, strict=True):
            m = nom if i == 0 else generate.sample_model(t, stick=disperse(nom.stick, disp))
            path = sub / f"{m.name}.f06"
            nastran.write_f06(
                m.modeset,
                path,
                norm="max",
                title=generate.TITLE,
                subtitle=f"T = {t:g} S, DISPERSION {i}",
            )
            written.append(path)
    path = d / "dispersions.csv"
    path.write_text("\n".join(rows) + "\n", encoding="utf-8")
    written.append(path)
    path = d / "manifest.yaml"
    path.write_text(_manifest(ids, nominal), encoding="utf-8")
    written.append(path)
    return written
