"""Generate the sample model sets in ``sample_fems/``: mode sets, Nastran-style files, manifests.

The two-stage vehicle (:mod:`.vehicle`) is written here, into the directory itself; the
strap-on booster vehicle (:mod:`.strapon`) by :mod:`.strapon_files`, into ``boosters/``.

Every model is written four ways: lsqi-prep CSV (mass-normalized, ``CSV_DIGITS`` significant
digits), SOL 103 f06 (NORM=MAX vectors, generalized masses in the eigenvalue table), punch (the
same NORM=MAX vectors, no generalized masses) and bulk data (GRIDs).  Three manifests build the
same table from each route: ``manifest.yaml`` (f06, what ``make demo`` uses),
``manifest-csv.yaml`` and ``manifest-punch.yaml`` (punch vectors with the f06 as the companion
eigenvalue source).

``generate(directory)`` is deterministic: rerunning it writes byte-identical files (fixed dates,
fixed ordering, canonical rigid-body bases and mode signs), so a test compares a fresh run with
the committed files.
"""

from __future__ import annotations

import math
import textwrap
from pathlib import Path

import numpy as np

from ..readers import csv as csv_format
from . import fem, nastran, strapon_files, vehicle
from .model import CSV_DIGITS, SampleModel, model_name, size_rows, solve

__all__ = ["CSV_DIGITS", "STRAPON_DIR", "SampleModel", "generate", "sample_model"]

#: Flight times of the sample models, s: first stage every 15 s to burnout, then the upper stage.
TIMES = (0.0, 15.0, 30.0, 45.0, 60.0, 75.0, 90.0, 105.0, 120.0, 125.0, 150.0)
#: Modes kept per model (6 rigid-body + 12 elastic).
N_MODES = 18
#: Elastic modes the manifest selects.  With components [2, 3] (lateral) the selection must
#: avoid axial and torsion modes, which do not move the centreline laterally: the upper stage's
#: first axial mode is its 11th elastic mode.
MANIFEST_MODE_COUNT = 10
#: The manifests the generator writes: file name -> (vector source, companion eigenvalues).
MANIFESTS = {
    "manifest.yaml": ("f06", None),
    "manifest-csv.yaml": ("csv", None),
    "manifest-punch.yaml": ("pch", "f06"),
}
TITLE = "LSQI-PREP SAMPLE LAUNCH VEHICLE"
#: Where the strap-on booster vehicle goes, under the sample directory.
STRAPON_DIR = "boosters"


def model_label(t: float) -> str:
    if t == 0.0:
        return "liftoff"
    if t == vehicle.S1_BURNOUT:
        return "first-stage burnout"
    if vehicle.is_staged(t):
        return f"upper stage, t = {t:g} s"
    return f"first-stage ascent, t = {t:g} s"


def sample_model(
    t: float, n_modes: int = N_MODES, stick: vehicle.StickModel | None = None
) -> SampleModel:
    """Build and solve the sample model at flight time ``t`` (s) (``stick``: a stick model of
    that time other than the nominal one, e.g. a dispersed one)."""
    stick = vehicle.stick_model(t) if stick is None else stick
    return solve(stick, n_modes, name=model_name(t), label=model_label(t), time=t)


def centreline_share(sm: SampleModel) -> np.ndarray:
    """Fraction of each mode's kinetic energy (phi^T M phi) on centreline DOFs: (n_modes,)."""
    on = np.isin(sm.assembly.dofs[:, 0], sm.stick.node_ids)
    mphi = sm.assembly.M @ sm.shapes
    return np.einsum("ij,ij->j", sm.shapes[on], mphi[on])


def first_bending(sm: SampleModel) -> int:
    """Position of the first elastic mode that is mostly centreline lateral motion."""
    share = centreline_share(sm)
    lateral = np.isin(sm.assembly.dofs[:, 1], (2, 3))
    mphi = sm.assembly.M @ sm.shapes
    lat = np.einsum("ij,ij->j", sm.shapes[lateral], mphi[lateral])
    for j in range(fem.N_RIGID, sm.shapes.shape[1]):
        if share[j] > 0.5 and lat[j] > 0.5:
            return j
    raise ValueError(f"model {sm.name}: no bending mode among the first {sm.shapes.shape[1]}")


def staging_energy_retention(before: SampleModel) -> float:
    """Upper-stage share of the vehicle mass just before staging (rounded to 3 digits)."""
    m_us = vehicle.total_mass(vehicle.S1_BURNOUT + 1e-6)
    return round(m_us / vehicle.total_mass(before.time), 3)


# ---------------------------------------------------------------------------- text outputs
_ROUTE_TEXT = {
    "f06": "the f06 files (NORM=MAX vectors; the build mass-normalizes them with the generalized "
    "masses of the eigenvalue table)",
    "csv": f"the CSV files (mass-normalized, {CSV_DIGITS} significant digits)",
    "pch": "the punch files (NORM=MAX vectors, no generalized masses: each model names its f06 "
    "as the companion eigenvalue source)",
}


def _manifest(models: list[SampleModel], source: str = "f06", companion: str | None = None) -> str:
    node_ids = vehicle.NODE_IDS
    lines = [
        "# lsqi-prep sample model set: two-stage launch vehicle, first-stage ascent and staging.",
        "# Written by lsqi_prep.samples.generate; do not edit by hand.",
        *(f"# {line}" for line in textwrap.wrap(f"Builds from {_ROUTE_TEXT[source]}.", 94)),
        "format: lsqi-prep-manifest/1",
        "models:",
    ]
    for m in models:
        extra = f", eigenvalues: {m.name}.{companion}" if companion else ""
        lines.append(
            f"  - {{name: {m.name}, time: {m.time:.1f}, source: {m.name}.{source}{extra}, "
            f'geometry: {m.name}.bdf, label: "{m.label}"}}'
        )
    lines += [
        f"modes: {{count: {MANIFEST_MODE_COUNT}, rigid_threshold: 1.0e-3}}",
        "# Centreline nodes of the full stack; the upper-stage models have the ids from "
        f"{int(node_ids[vehicle.STATIONS >= vehicle.SEPARATION_X - 1e-9][0])} up.",
        f"gridpoints: {{ids: [], ranges: [[{int(node_ids[0])}, {int(node_ids[-1])}]]}}",
        "components: [2, 3]",
        "# Sequential; at staging only the upper stage's share of the energy is kept.",
        "transitions:",
    ]
    return "\n".join(lines + transition_lines(models)) + "\n"


def transition_lines(models: list[SampleModel]) -> list[str]:
    """The manifest's ``transitions:`` items: sequential, and at staging only the upper
    stage's share of the energy kept (:func:`staging_energy_retention`); times that do not
    span the staging have no such transition."""
    i_stage = next((i for i, m in enumerate(models) if m.stick.staged), None)
    out = []
    for i in range(len(models) - 1):
        a, b = models[i], models[i + 1]
        extra = ""
        if i + 1 == i_stage:
            extra = f", energy_retention: {staging_energy_retention(a)}"
        out.append(f"  - {{from: {a.name}, to: {b.name}{extra}}}")
    return out


def _fmt_hz(f: float) -> str:
    return f"{f:.3f}"


def _readme(models: list[SampleModel], sizes: dict[str, int]) -> str:
    v = vehicle
    out = [
        "# Sample model set: two-stage launch vehicle",
        "",
        'Generated by `lsqi_prep.samples.generate.generate("sample_fems")`; do not edit: rerun',
        "the generator (a test checks that a fresh run reproduces these files byte for byte).",
        "",
        "## Vehicle",
        "",
        f"A {v.SECTIONS[-1].x1:g} m two-stage launch vehicle as a 3-D beam stick model along the",
        "basic x axis (x = 0 at the first-stage aft end, x up the vehicle). SI units (m, kg, s).",
        "Euler-Bernoulli 3-D beam elements with consistent mass, 6 DOF per node, element length",
        f"at most {v.ELEMENT_LENGTH} m; thin-walled sections (A = 2 pi r t, I = pi r^3 t,",
        f"J = 2 pi r^3 t); EI about y is {v.BENDING_ANISOTROPY:g} x EI about z so the two bending",
        "planes have distinct frequencies.",
        "",
        "| section | stage | x0 (m) | x1 (m) | radius (m) | t_eq (mm) | E (GPa) | EI_z (N m^2) |"
        " mass (kg) |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for s in v.SECTIONS:
        r = 0.5 * (s.r0 + s.r1)
        ei = s.modulus * math.pi * r**3 * s.thickness
        rad = f"{s.r0:g}" if s.r0 == s.r1 else f"{s.r0:g}-{s.r1:g}"
        out.append(
            f"| {s.name} | {s.stage} | {s.x0:g} | {s.x1:g} | {rad} | "
            f"{s.thickness * 1e3:g} | {s.modulus / 1e9:g} | {ei:.2e} | {s.mass:g} |"
        )
    out += [
        "",
        "Propellant (settled at the aft end of each tank, draining linearly to a "
        f"{v.RESIDUAL:.0%} residual; first stage burns out at {v.S1_BURNOUT:g} s, the upper stage",
        f"ignites at {v.US_IGNITION:g} s):",
        "",
        "| tank | x0 (m) | x1 (m) | radius (m) | density (kg/m^3) | load (kg) | slosh grid |",
        "|---|---|---|---|---|---|---|",
    ]
    for k in v.TANKS:
        out.append(
            f"| {k.name} | {k.x0:g} | {k.x1:g} | {k.radius:g} | {k.density:g} | "
            f"{k.load:g} | {k.slosh_id} |"
        )
    out += [
        "",
        "Oscillators: point masses with 3 translational DOFs on springs (with a rigid offset to",
        "the centreline node they hang on). In the files they are grids with 6 components whose",
        "rotations are exactly 0 (as a Nastran grid with PS=456).",
        "",
        "| grid | oscillator | mass (kg) | x (m) | lateral / axial (Hz, uncoupled) |",
        "|---|---|---|---|---|",
    ]
    for p in v.POINT_MASSES:
        out.append(
            f"| {p.grid_id} | {p.name} | {p.mass:g} | {p.x:g} | "
            f"{p.lateral_hz:g} (z x{p.anisotropy:g} stiffer) / {p.axial_hz:g} |"
        )
    out.append(
        f"| 911, 912, 931, 932 | slosh masses | from the liquid height | upper liquid | "
        f"first slosh mode, a = thrust / mass (z x{v.SLOSH_ANISOTROPY:g}) / "
        f"{v.SLOSH_AXIAL_HZ:g} |"
    )
    out += [
        "",
        f"Centreline nodes {int(v.NODE_IDS[0])}..{int(v.NODE_IDS[-1])} ({v.NODE_IDS.size} nodes); "
        "after staging the upper stage keeps its own nodes with the same ids.",
        "",
        "## Models",
        "",
        f"Each model: {N_MODES} modes (6 rigid-body modes, eigenvalues at round-off level and",
        "possibly negative, left as computed; then elastic modes), mode ids 1..n, subcase 1.",
        "The rigid-body modes are the basis of the rigid subspace closest to the mass-",
        "orthonormalized translations/rotations (Tx Ty Tz Rx Ry Rz); each elastic mode is",
        "signed so its largest component is positive.",
        "",
        "| model | time (s) | label | mass (kg) | grids | first 3 elastic (Hz) |"
        " first bending (Hz) |",
        "|---|---|---|---|---|---|---|",
    ]
    for m in models:
        f = m.modeset.frequencies_hz
        el = ", ".join(_fmt_hz(x) for x in f[fem.N_RIGID : fem.N_RIGID + 3])
        out.append(
            f"| {m.name} | {m.time:g} | {m.label} | {vehicle.total_mass(m.time):.0f} | "
            f"{m.modeset.point_ids.size} | {el} | {_fmt_hz(f[first_bending(m)])} |"
        )
    out += [
        "",
        "## Files",
        "",
        "- `<model>.csv`: lsqi-prep mode-set CSV, mass-normalized (generalized mass 1),",
        f"  {CSV_DIGITS} significant digits.",
        "- `<model>.f06`: the same modes in SOL 103 f06 layout, NORM=MAX (each vector scaled",
        "  so its largest component is +1; the eigenvalue table gives the matching generalized",
        "  masses, so a reader must mass-normalize). 13.6E, 7 significant digits.",
        "- `<model>.pch`: punch file of the same run: the same NORM=MAX vectors (18.6E); as in",
        "  any punch file there are no generalized masses, so a build takes them from the f06.",
        "- `<model>.bdf`: GRID cards in the basic frame (CP/CD blank or 0); centreline nodes",
        "  of the first stage small-field, upper-stage nodes large-field (`GRID*`), oscillator",
        "  grids small-field.",
        "- `manifest.yaml`: the model set for lsqi-prep, built from the f06 files (models in",
        "  flight-time order, mode selection, gridpoints, components, transitions with the",
        "  staging energy retention = upper-stage share of the mass at burnout); `make demo`",
        "  builds it.",
        "- `manifest-csv.yaml`, `manifest-punch.yaml`: the same set from the CSV files and from",
        "  the punch files (with `eigenvalues: <model>.f06` for the generalized masses). The",
        "  three routes give the same table to print precision (tests/test_routes.py).",
        "",
        "The f06 and punch files say in their headers that lsqi-prep wrote them; they are",
        "not output of a Nastran run.",
        "",
        "| file | bytes |",
        "|---|---|",
    ]
    return "\n".join(out + size_rows(sizes)) + "\n"


def generate(directory: str | Path) -> list[Path]:
    """Write both sample sets: the two-stage vehicle into ``directory`` (created if missing)
    and the strap-on booster vehicle into ``directory/boosters``
    (:func:`lsqi_prep.samples.strapon_files.generate`).

    Returns
    -------
    list of Path
        Every file written: the two-stage vehicle's (its manifests and README last), then the
        other's.
    """
    d = Path(directory)
    d.mkdir(parents=True, exist_ok=True)
    models = [sample_model(t) for t in TIMES]
    written: list[Path] = []
    for m in models:
        subtitle = f"T = {m.time:g} S, {m.label}"
        path = d / f"{m.name}.csv"
        csv_format.write(m.modeset, path)
        written.append(path)
        path = d / f"{m.name}.f06"
        nastran.write_f06(m.modeset, path, norm="max", title=TITLE, subtitle=subtitle)
        written.append(path)
        path = d / f"{m.name}.pch"
        nastran.write_punch(m.modeset, path, norm="max", title=TITLE, subtitle=subtitle)
        written.append(path)
        path = d / f"{m.name}.bdf"
        upper = [
            int(g)
            for g, x in zip(m.stick.node_ids, m.stick.node_x, strict=True)
            if x >= vehicle.SEPARATION_X - 1e-9
        ]
        nastran.write_bdf(
            m.stick.points_xyz(),
            path,
            large_field=upper,
            comments=[
                f"{TITLE}: model {m.name}, {subtitle.lower()}",
                "GRIDs in the basic frame, m. Oscillator grids: "
                + ", ".join(f"{o.grid_id} {o.name}" for o in m.stick.oscillators),
            ],
        )
        written.append(path)
    for name, (source, companion) in MANIFESTS.items():
        path = d / name
        path.write_text(_manifest(models, source, companion), encoding="utf-8")
        written.append(path)
    sizes = {p.name: p.stat().st_size for p in written}
    path = d / "README.md"
    path.write_text(_readme(models, sizes), encoding="utf-8")
    written.append(path)
    written += strapon_files.generate(d / STRAPON_DIR)
    return written
