"""The main job on a sample set: one transition with each method across its switches.

Run as ``python -m lsqi_prep.demo TABLE`` (``make demo`` builds the table first).  The state
is a static lateral deflection (a distributed side load, as from wind shear, resolved in the
source model's modes) plus free vibration in the first bending modes.  The switches are a
mid-ascent one and every separation (staging, booster or core separation).  For each method the
table shows the energy ratios V1/V0 and T1/T0 and the relative displacement and velocity fit
errors at the gridpoints: what the paper shows is pinv's jump in strain energy and LSQI's
continuity.
"""

from __future__ import annotations

import sys

import numpy as np

from .runtime import METHODS, Model, Table, load


def demo_state(model: Model, *, load_n: float = 2.0e4, amplitude: float = 0.02):
    """``(eta, eta_dot)`` in ``model``'s basis: static deflection plus vibration.

    The static part is the modal response ``eta_i = phi_i^T F / omega_i^2`` to a lateral load
    ``F`` of ``load_n`` newtons per gridpoint in both lateral directions, growing linearly
    along the vehicle; the vibration puts ``amplitude`` (in generalized coordinates) into the
    four lowest modes with staggered phases.
    """
    dofs, S, w = model.dofs, model.shapes, model.omega
    pids = np.unique(dofs[:, 0], return_inverse=True)[1]
    ramp = 0.5 + pids / max(pids.max(), 1)
    F = np.where(np.isin(dofs[:, 1], (2, 3)), load_n * ramp, 0.0)
    F = F * np.where(dofs[:, 1] == 3, 0.6, 1.0)
    elastic = w > 0
    eta = np.zeros(model.n_modes)
    eta[elastic] = (S[:, elastic].T @ F) / w[elastic] ** 2
    phase = np.linspace(0.3, 2.0, min(4, model.n_modes))
    scale = amplitude * np.linalg.norm(eta) / max(np.linalg.norm(eta[:4]), 1e-300)
    vib = np.zeros(model.n_modes)
    vib[: phase.size] = scale * np.sin(phase)
    eta_dot = np.zeros(model.n_modes)
    eta_dot[: phase.size] = scale * w[: phase.size] * np.cos(phase) * 10
    return eta + vib, eta_dot


def switches(table: Table) -> list[tuple[str, str, str]]:
    """A mid-ascent switch, then every separation (a switch into another segment; in a table
    without segments one where the grid count drops), named as the manifest names the event
    (``segments:``), else "staging"."""
    plan = [(a, b) for a, b, _ in table.transitions]

    def segment(name):
        return table.model(name).provenance.get("build_info", {}).get("segment")

    def separates(a, b):
        if segment(a) is not None and segment(b) is not None:
            return segment(a) != segment(b)
        return len(table.model(b).point_ids) < len(table.model(a).point_ids)

    staging = [(a, b) for a, b in plan if separates(a, b)]
    before = [(a, b) for a, b in plan if (a, b) not in staging]
    if staging:
        before = [p for p in before if plan.index(p) < plan.index(staging[0])]
    events = {
        s["from"]: s["event"]
        for s in table.content.build_parameters.get("segments", [])
        if s.get("event")
    }
    out = []
    if before:
        a, b = before[len(before) // 2]
        out.append(("mid-ascent", a, b))
    out.extend((events.get(b, "staging"), a, b) for a, b in staging)
    return out


def run(path: str, out=sys.stdout) -> list[dict]:
    table = load(path)
    rows = []
    print(
        f"table {path}: {len(table.models)} models ({table.models[0]} .. {table.models[-1]})",
        file=out,
    )
    for what, a, b in switches(table):
        src, dst = table.model(a), table.model(b)
        eta, eta_dot = demo_state(src)
        rho = table.planned_retention(a, b) or (1.0, 1.0)
        print(
            f"\n{what} switch {a} (t={src.time:g} s, {src.n_modes} modes, "
            f"{len(src.point_ids)} gridpoints) -> {b} (t={dst.time:g} s, {dst.n_modes} modes, "
            f"{len(dst.point_ids)} gridpoints); energy retention V {rho[0]:g}, T {rho[1]:g}",
            file=out,
        )
        print(
            f"  {'method':<8} {'V1/V0':>12} {'T1/T0':>12} {'disp fit err':>13} "
            f"{'vel fit err':>12} {'iter':>5}",
            file=out,
        )
        for method in METHODS:
            if method == "direct" and src.n_modes != dst.n_modes:
                print(f"  {method:<8} {'(needs the same number of modes)':>56}", file=out)
                continue
            res = table.transition(a, b, method=method).apply(eta, eta_dot)
            d = res.diagnostics
            it = d.displacement_iterations + d.velocity_iterations
            print(
                f"  {method:<8} {d.potential_ratio:>12.4g} {d.kinetic_ratio:>12.4g} "
                f"{d.displacement_residual:>13.3e} {d.velocity_residual:>12.3e} {it:>5}",
                file=out,
            )
            rows.append({"switch": what, "from": a, "to": b, **d.as_dict()})
    print(
        "\nV1/V0, T1/T0: potential and kinetic energy after/before the switch (the planned "
        "retention is the target).\nfit err: ||A x - b|| / ||b|| at the gridpoints.",
        file=out,
    )
    return rows


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if len(argv) != 1:
        print("usage: python -m lsqi_prep.demo TABLE.h5", file=sys.stderr)
        return 2
    run(argv[0])
    return 0


if __name__ == "__main__":
    sys.exit(main())
