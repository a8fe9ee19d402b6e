"""Write the strap-on booster vehicle's sample set (``sample_fems/boosters/``).

Every model is written as lsqi-prep CSV (mass-normalized, ``CSV_DIGITS`` significant digits),
SOL 103 f06 (NORM=MAX vectors, generalized masses in the eigenvalue table) and bulk data (the
boosters' CORD2R frames and every GRID; the boosters' grids positioned and output in their
frames).  The CSV and f06 hold the components in the grids' output frames, as Nastran prints
them, so a build needs the bulk data to rotate them into the basic frame.  Two manifests build
the same table: ``manifest.yaml`` (f06, what ``make demo`` uses) and ``manifest-csv.yaml``.

``generate(directory)`` is deterministic (see :mod:`.generate`).
"""

from __future__ import annotations

import math
import textwrap
from pathlib import Path

from ..readers import csv as csv_format
from . import fem, nastran, strapon
from .model import CSV_DIGITS, SampleModel, model_name, size_rows, solve

#: Flight times, s: boosters attached up to 100 s, the core to 200 s, then the upper stage.
TIMES = (0.0, 50.0, 100.0, 102.0, 150.0, 200.0, 202.0, 260.0)
#: Modes in every file (6 rigid-body + 14 elastic).
N_MODES = 20
#: Elastic modes the manifest selects: in the stack, after booster separation (the core's
#: modes near 10 Hz change shape with the propellant, so its window ends below them), and in
#: the upper stage.
MODE_COUNT = 12
CORE_MODE_COUNT = 10
UPPER_MODE_COUNT = 8
#: The manifests' ``observed`` share (lateral components): it leaves the upper stage's axial
#: and torsion modes out, and of its rigid-body modes (kept: after core separation most of
#: the motion is rigid) the axial translation and the roll.
OBSERVED = 0.1
#: The manifests the generator writes: file name -> vector source.
MANIFESTS = {"manifest.yaml": "f06", "manifest-csv.yaml": "csv"}
TITLE = "LSQI-PREP SAMPLE STRAP-ON BOOSTER VEHICLE"
#: Named segments: (name, first model time, event).
SEGMENTS = (
    ("stack", 0.0, None),
    ("core", 102.0, "booster separation"),
    ("upper stage", 202.0, "core separation"),
)


def model_label(t: float) -> str:
    if t == 0.0:
        return "liftoff"
    if t == strapon.BOOSTER_BURNOUT:
        return "booster burnout"
    if t == strapon.CORE_BURNOUT:
        return "core burnout"
    if strapon.boosters_attached(t):
        return f"boosters and core, t = {t:g} s"
    if strapon.core_attached(t):
        return f"core after booster separation, t = {t:g} s"
    return f"upper stage after core separation, t = {t:g} s"


def sample_model(t: float, n_modes: int = N_MODES) -> SampleModel:
    """Build and solve the model at flight time ``t`` (s); its ``modeset`` is in the basic
    frame (:func:`output_modeset` gives it as the files hold it)."""
    return solve(strapon.structure(t), n_modes, name=model_name(t), label=model_label(t), time=t)


def output_modeset(sm: SampleModel):
    """The mode set as the files hold it: the boosters' grids in their frames."""
    st = sm.stick
    return nastran.to_output_frames(sm.modeset, st.frames, st.grid_frames)


def separation_retention(t_before: float) -> float:
    """Share of the vehicle mass that stays at a separation just after ``t_before`` (3 digits)."""
    return round(strapon.total_mass(t_before + 1e-6) / strapon.total_mass(t_before), 3)


# ---------------------------------------------------------------------------- text outputs
_ROUTE_TEXT = {
    "f06": "the f06 files (NORM=MAX vectors; the build mass-normalizes them with the generalized "
    "masses of the eigenvalue table)",
    "csv": f"the CSV files (mass-normalized, {CSV_DIGITS} significant digits)",
}


def _manifest(models: list[SampleModel], source: str) -> str:
    lines = [
        "# lsqi-prep sample model set: a core stage with two strap-on boosters, booster separation",
        "# and core separation.  Written by lsqi_prep.samples.strapon_files; do not edit by hand.",
        *(f"# {line}" for line in textwrap.wrap(f"Builds from {_ROUTE_TEXT[source]}.", 94)),
        "# The boosters' grids are output in their own CORD2R frames: the bulk data rotates them.",
        "format: lsqi-prep-manifest/1",
        "models:",
    ]
    for m in models:
        lines.append(
            f"  - {{name: {m.name}, time: {m.time:.1f}, source: {m.name}.{source}, "
            f'geometry: {m.name}.bdf, label: "{m.label}"}}'
        )
    lines += [
        "# Elastic modes the lateral components observe (share >= "
        f"{OBSERVED:g}), followed by MAC from",
        "# model to model within each segment.",
        f"modes: {{count: {MODE_COUNT}, observed: {OBSERVED:g}, track: true}}",
        "# Chosen per segment among the grids its models (and the source of the transition into",
        "# it) have.",
        "gridpoints: {method: auto}",
        "components: [2, 3]",
        "segments:",
    ]
    for name, t, event in SEGMENTS:
        lines.append(f"  - name: {name}")
        lines.append(f"    from: {model_name(t)}")
        if event:
            lines.append(f"    event: {event}")
        if name == "core":
            lines.append(
                f"    modes: {{count: {CORE_MODE_COUNT}, observed: {OBSERVED:g}, track: true}}"
            )
        if name == "upper stage":
            lines.append(
                f"    modes: {{count: {UPPER_MODE_COUNT}, observed: {OBSERVED:g}, track: true, "
                "keep_rigid: true}"
            )
            lines.append("    gridpoints: {method: auto, count: 10}")
    lines += [
        "# Sequential; at each separation only the share of the mass that stays keeps its energy.",
        "transitions:",
        "  sequential: true",
        "  overrides:",
    ]
    for _, t, event in SEGMENTS:
        if event is None:
            continue
        before = models[[m.time for m in models].index(t) - 1]
        lines.append(
            f"    - {{from: {before.name}, to: {model_name(t)}, "
            f"energy_retention: {separation_retention(before.time)}}}"
        )
    return "\n".join(lines) + "\n"


def _section_rows(sections, part: str) -> list[str]:
    rows = []
    for s in sections:
        r = 0.5 * (s.r0 + s.r1)
        ei = s.modulus * math.pi * r**3 * s.thickness
        rad = f"{s.r0:g}" if s.r0 == s.r1 else f"{s.r0:g}-{s.r1:g}"
        rows.append(
            f"| {s.name} | {part} | {s.x0:g} | {s.x1:g} | {rad} | {s.thickness * 1e3:g} | "
            f"{s.modulus / 1e9:g} | {ei:.2e} | {s.mass:g} |"
        )
    return rows


def _readme(models: list[SampleModel], sizes: dict[str, int]) -> str:
    v = strapon
    core_parts = {1: "core", 2: "upper stage"}
    out = [
        "# Sample model set: core stage with two strap-on boosters",
        "",
        'Generated by `lsqi_prep.samples.strapon_files.generate("sample_fems/boosters")` (run',
        "by `lsqi-prep samples sample_fems`); do not edit: rerun the generator (a test checks",
        "that a fresh run reproduces these files byte for byte).",
        "",
        "## Vehicle",
        "",
        f"A {v.CORE_SECTIONS[-1].x1:g} m vehicle along the basic x axis (x = 0 at the core's aft "
        "end). A liquid core",
        "stage carries the upper stage, the payload and the fairing; two solid boosters of "
        f"{v.BOOSTER_X1 - v.BOOSTER_X0:g} m",
        f"sit beside it at y = +-{v.BOOSTER_Y:g} m. 3-D beam stick models (Euler-Bernoulli, "
        "consistent mass,",
        f"6 DOF per node, elements of at most {v.ELEMENT_LENGTH:g} m), as for the first sample "
        "vehicle. SI units.",
        "",
        "| section | part | x0 (m) | x1 (m) | radius (m) | t_eq (mm) | E (GPa) | EI_z (N m^2) |"
        " mass (kg) |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for s in v.CORE_SECTIONS:
        out += _section_rows([s], core_parts[s.stage])
    out += _section_rows(v.BOOSTER_SECTIONS, "each booster")
    out += [
        "",
        f"Propellant: each booster holds {v.BOOSTER_PROPELLANT:g} kg of solid propellant bonded "
        "along its motor case",
        f"(burning out at {v.BOOSTER_BURNOUT:g} s, {v.RESIDUAL:.0%} residual); the core's "
        f"liquids drain to {v.RESIDUAL:.0%} by {v.CORE_BURNOUT:g} s,",
        f"the upper stage's from {v.US_IGNITION:g} s; liquids are settled at the aft end of "
        "their tank, with the first",
        f"slosh mode of each tank as an oscillator (a = thrust / mass, at most {v.MAX_G:g} g):",
        "",
        "| tank | x0 (m) | x1 (m) | radius (m) | density (kg/m^3) | load (kg) | slosh grid |",
        "|---|---|---|---|---|---|---|",
    ]
    for k in v.CORE_TANKS:
        out.append(
            f"| {k.name} | {k.x0:g} | {k.x1:g} | {k.radius:g} | {k.density:g} | {k.load:g} | "
            f"{k.slosh_id} |"
        )
    out += [
        "",
        "Point masses on springs (3 translational DOFs, rotations exactly 0 in the files):",
        "",
        "| grid | mass | kg | x (m) | lateral / axial (Hz, uncoupled) |",
        "|---|---|---|---|---|",
    ]
    for p in v.CORE_MASSES:
        out.append(
            f"| {p.grid_id} | {p.name} | {p.mass:g} | {p.x:g} | {p.lateral_hz:g} / {p.axial_hz:g} |"
        )
    n = v.NOZZLE
    out.append(
        f"| {', '.join(map(str, v.NOZZLE_IDS))} | booster nozzles | {n.mass:g} | {n.x:g} | "
        f"{n.lateral_hz:g} / {n.axial_hz:g} |"
    )
    out += [
        "",
        "Each booster hangs on the core by struts acting between the two skins (|y| = "
        f"{v.STRUT_Y:g} m),",
        "reached from both beams through rigid offsets: an aft ball joint and a forward pair "
        "of struts.",
        "",
        "| x (m) | z (m) | axial / radial / tangential (N/m) |",
        "|---|---|---|",
    ]
    for x, z, (ka, kr, kt) in v.ATTACHMENTS:
        out.append(f"| {x:g} | {z:g} | {ka:.3g} / {kr:.3g} / {kt:.3g} |")
    b0, b1 = (v.booster_frame(b) for b in (0, 1))
    out += [
        "",
        f"Grids: core and upper-stage nodes {int(v.CORE_NODE_IDS[0])}..{int(v.CORE_NODE_IDS[-1])}"
        f" (the upper stage keeps its ids after core separation), booster nodes "
        f"{v.BOOSTER_FIRST_IDS[0]}.. and {v.BOOSTER_FIRST_IDS[1]}.. . Each booster's grids "
        f"(nodes and nozzle) are positioned (CP) and output (CD) in its CORD2R frame "
        f"({b0.cid} at +y, {b1.cid} at -y): origin at the booster's aft end on its axis, z "
        "along the booster, x away from the core; the f06 and CSV print their components in "
        "that frame.",
        "",
        "## Models",
        "",
        f"Each model: {N_MODES} modes (6 rigid-body modes, eigenvalues at round-off level and "
        "possibly negative, left as computed; then elastic modes), mode ids 1..n, subcase 1.",
        "",
        "| model | time (s) | label | mass (kg) | grids | first 4 elastic (Hz) |",
        "|---|---|---|---|---|---|",
    ]
    for m in models:
        f = m.modeset.frequencies_hz
        el = ", ".join(f"{x:.3f}" for x in f[fem.N_RIGID : fem.N_RIGID + 4])
        out.append(
            f"| {m.name} | {m.time:g} | {m.label} | {v.total_mass(m.time):.0f} | "
            f"{m.modeset.point_ids.size} | {el} |"
        )
    out += [
        "",
        "## Files",
        "",
        "- `<model>.csv`: lsqi-prep mode-set CSV, mass-normalized, "
        f"{CSV_DIGITS} significant digits, components in the grids' output frames.",
        "- `<model>.f06`: the same modes in SOL 103 f06 layout, NORM=MAX, generalized masses in "
        "the eigenvalue table.",
        "- `<model>.bdf`: the boosters' CORD2R cards and every GRID.",
        "- `manifest.yaml`: the model set built from the f06 files, with automatic gridpoints "
        "chosen per segment (stack, core after booster separation, upper stage after core "
        "separation), modes the lateral components observe followed by MAC, a smaller "
        "selection for the upper stage, and the mass share that stays as the energy retention "
        "at each separation; `make demo` builds it.",
        "- `manifest-csv.yaml`: the same set from the CSV files.",
        "",
        "The f06 files say in their headers that lsqi-prep wrote them; they are not output of a "
        "Nastran run.",
        "",
        "| file | bytes |",
        "|---|---|",
    ]
    return "\n".join(out + size_rows(sizes)) + "\n"


def generate(directory: str | Path) -> list[Path]:
    """Write the strap-on booster set into ``directory`` (created if missing).

    Returns
    -------
    list of Path
        Every file written, the manifests and README last.
    """
    d = Path(directory)
    d.mkdir(parents=True, exist_ok=True)
    models = [sample_model(t) for t in TIMES]
    written: list[Path] = []
    for m in models:
        subtitle = f"T = {m.time:g} S, {m.label}"
        ms = output_modeset(m)
        path = d / f"{m.name}.csv"
        csv_format.write(ms, path)
        written.append(path)
        path = d / f"{m.name}.f06"
        nastran.write_f06(ms, path, norm="max", title=TITLE, subtitle=subtitle)
        written.append(path)
        path = d / f"{m.name}.bdf"
        st = m.stick
        nastran.write_bdf(
            st.points_xyz(),
            path,
            frames=st.frames,
            grid_frames=st.grid_frames,
            comments=[
                f"{TITLE}: model {m.name}, {subtitle.lower()}",
                "Basic frame, m; the boosters' grids in their CORD2R frames. Point masses: "
                + ", ".join(f"{o.grid_id} {o.name}" for o in st.oscillators),
            ],
        )
        written.append(path)
    for name, source in MANIFESTS.items():
        path = d / name
        path.write_text(_manifest(models, source), encoding="utf-8")
        written.append(path)
    sizes = {p.name: p.stat().st_size for p in written}
    path = d / "README.md"
    path.write_text(_readme(models, sizes), encoding="utf-8")
    written.append(path)
    return written
