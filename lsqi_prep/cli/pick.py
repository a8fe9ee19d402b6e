"""``lsqi-prep pick``: choose the fit gridpoints of a manifest's model set and explain them.

A thin adapter over :func:`lsqi_prep.select_build.pick_for_manifest`: it prints the chosen
points with their basic coordinates and, per model, the conditioning of the fit matrix next to
the best of many random point sets and evenly spaced points; it can write the ids as a file
the manifest reads (``gridpoints: {file: ...}``) and a PNG of the selection.
"""

from __future__ import annotations

import dataclasses
import importlib.util
import json
import math

import click
import numpy as np

from ..errors import LsqiError
from ..select import METHODS, random_baseline
from ._common import guarded


def _num(v):
    v = float(v)
    return v if math.isfinite(v) else None


def pick_report(p, baseline, *, manifest: str, seed: int) -> dict:
    """The JSON document of ``pick``: points, per-model figures, comparisons.

    Parameters
    ----------
    p : select_build.ManifestPick
    baseline : select.RandomBaseline
        Random sets of the chosen size.
    """
    r = p.result
    best = int(np.argmin(baseline.worst_cond))
    xyz = p.coordinates(r.point_ids)
    models = []
    for j, name in enumerate(p.model_names):
        models.append(
            {
                "name": name,
                "modes": int(p.n_modes[j]),
                "cond": _num(r.chosen.cond[j]),
                "sigma_min": _num(r.chosen.sigma_min[j]),
                "cond_before_refinement": _num(r.before_refinement.cond[j]),
                "cond_best_random_set": _num(baseline.cond[best, j]),
                "cond_evenly_spaced": _num(r.evenly_spaced.cond[j]),
                "sigma_min_evenly_spaced": _num(r.evenly_spaced.sigma_min[j]),
                "cond_all_candidates": _num(r.all_candidates.cond[j]),
                "sigma_min_all_candidates": _num(r.all_candidates.sigma_min[j]),
            }
        )
    cands = p.candidates
    return {
        "manifest": manifest,
        "method": r.method,
        "refined": bool(r.refined),
        "stop": r.stop,
        "components": list(cands.components),
        "candidates": {
            "count": int(cands.point_ids.size),
            "dropped": {name: int(m.size) for name, m in cands.missing},
        },
        "points": [
            {
                "id": int(pid),
                "xyz": None if np.any(np.isnan(x)) else [float(v) for v in x],
                "forced": bool(int(pid) in set(r.forced.tolist())),
            }
            for pid, x in zip(r.point_ids, xyz, strict=True)
        ],
        "rows": int(r.chosen.n_rows),
        "models": models,
        "worst_cond": {
            "chosen": _num(r.chosen.worst_cond),
            "before_refinement": _num(r.before_refinement.worst_cond),
            "best_random_set": _num(baseline.best_worst_cond),
            "median_random_set": _num(baseline.median_worst_cond),
            "evenly_spaced": _num(r.evenly_spaced.worst_cond),
            "all_candidates": _num(r.all_candidates.worst_cond),
        },
        "random_sets": {"count": int(baseline.worst_cond.size), "seed": int(seed)},
        "evenly_spaced_ids": [int(i) for i in r.evenly_spaced_ids],
    }


def _g(v) -> str:
    return "-" if v is None else f"{v:.4g}"


def _text(doc: dict) -> str:
    how = doc["method"] + (" + condition exchange" if doc["refined"] else "")
    c = doc["candidates"]
    dropped = ", ".join(f"{n} lacks {k}" for n, k in c["dropped"].items())
    lines = [
        f"{doc['manifest']}: {len(doc['models'])} models, {c['count']} shared candidate points "
        f"(components {doc['components']}"
        + (f"; dropped where {dropped}" if dropped else "")
        + ")",
        f"chose {len(doc['points'])} points, {doc['rows']} rows ({how}, stop: {doc['stop']}):",
        f"  {'#':>3} {'point':>8} {'x':>10} {'y':>10} {'z':>10}",
    ]
    for i, pt in enumerate(doc["points"], start=1):
        xyz = pt["xyz"] or [None] * 3
        coords = " ".join(f"{'-' if v is None else f'{v:.4g}':>10}" for v in xyz)
        lines.append(f"  {i:>3} {pt['id']:>8} {coords}" + ("  (forced)" if pt["forced"] else ""))
    n_rand = doc["random_sets"]["count"]
    lines.append("fit matrix per model (condition number, smallest singular value):")
    lines.append(
        f"  {'model':<12} {'modes':>5} {'cond':>10} {'sigma_min':>10} "
        f"{'best rand':>10} {'even':>10} {'even smin':>10} {'all cand':>10}"
    )
    for m in doc["models"]:
        lines.append(
            f"  {m['name']:<12} {m['modes']:>5} {_g(m['cond']):>10} {_g(m['sigma_min']):>10} "
            f"{_g(m['cond_best_random_set']):>10} {_g(m['cond_evenly_spaced']):>10} "
            f"{_g(m['sigma_min_evenly_spaced']):>10} {_g(m['cond_all_candidates']):>10}"
        )
    w = doc["worst_cond"]
    lines.append(
        f"worst condition number: chosen {_g(w['chosen'])}"
        + (f" (before exchange {_g(w['before_refinement'])})" if doc["refined"] else "")
        + f"; best of {n_rand} random sets {_g(w['best_random_set'])} (median "
        f"{_g(w['median_random_set'])}); evenly spaced {_g(w['evenly_spaced'])}; all "
        f"candidates {_g(w['all_candidates'])}"
    )
    return "\n".join(lines)


def write_id_file(path, point_ids, header: list[str]) -> None:
    """Write ids one per line after ``#`` comment lines (the format of ``gridpoints.file``)."""
    from ..atomic import atomic_text

    with atomic_text(path) as f:
        for h in header:
            f.write(f"# {h}\n")
        for pid in point_ids:
            f.write(f"{int(pid)}\n")


class _IdList(click.ParamType):
    """Point ids on the command line: ``101,105,110-120``."""

    name = "IDS"

    def convert(self, value, param, ctx):
        if isinstance(value, tuple):
            return value
        out: list[int] = []
        for tok in str(value).replace(" ", "").split(","):
            a, dash, b = tok.partition("-")
            try:
                lo, hi = int(a), int(b) if dash else int(a)
            except ValueError:
                self.fail(f"expected ids like 101,105,110-120, found {tok!r}", param, ctx)
            if lo < 1 or hi < lo:
                self.fail(f"expected positive ids and ranges first-last, found {tok!r}", param, ctx)
            out.extend(range(lo, hi + 1))
        return tuple(dict.fromkeys(out))


class _Box(click.ParamType):
    name = "XMIN,XMAX,YMIN,YMAX,ZMIN,ZMAX"

    def convert(self, value, param, ctx):
        if isinstance(value, tuple):
            return value
        try:
            box = tuple(float(v) for v in str(value).split(","))
        except ValueError:
            box = ()
        if len(box) != 6 or any(hi < lo for lo, hi in zip(box[0::2], box[1::2], strict=True)):
            self.fail(
                f"expected six numbers xmin,xmax,ymin,ymax,zmin,zmax with min <= max, "
                f"found {value!r}",
                param,
                ctx,
            )
        return box


@click.command()
@click.argument("manifest", type=click.Path(dir_okay=False))
@click.option(
    "--count",
    type=click.IntRange(min=1),
    default=None,
    help="Points to choose (default: the manifest's, else ceil(1.5 k) rows).",
)
@click.option(
    "--cond-below",
    type=click.FloatRange(min=1.0),
    default=None,
    help="Instead of a count: fewest points with worst condition number <= X.",
)
@click.option(
    "--method",
    type=click.Choice(METHODS),
    default=None,
    help="Selection method (default: the manifest's, else dopt).",
)
@click.option(
    "--all-points",
    is_flag=True,
    help="Candidates from every point of the models, not the manifest's ids, ranges and file.",
)
@click.option(
    "--ids-file",
    type=click.Path(dir_okay=False),
    default=None,
    help="Candidates from this id file instead of the manifest's ids, ranges and file.",
)
@click.option("--exclude", type=_IdList(), default=None, help="Never choose these ids.")
@click.option("--force", type=_IdList(), default=None, help="Always choose these ids (first).")
@click.option(
    "--radius",
    type=click.FloatRange(min=0.0),
    default=None,
    help="Only points within this distance of the vehicle axis (basic frame).",
)
@click.option("--box", type=_Box(), default=None, help="Only points inside this basic box.")
@click.option(
    "--random-sets",
    type=click.IntRange(min=1),
    default=1000,
    show_default=True,
    help="Random point sets of the same size to compare with.",
)
@click.option("--seed", type=int, default=0, show_default=True, help="Seed of the random sets.")
@click.option("--json", "as_json", is_flag=True, help="One JSON document on stdout.")
@click.option(
    "-o",
    "--output",
    type=click.Path(dir_okay=False),
    default=None,
    help="Write the chosen ids as a file for 'gridpoints: {file: ...}'.",
)
@click.option(
    "--plot",
    type=click.Path(dir_okay=False),
    default=None,
    help="Write a PNG of the points and the conditioning (needs matplotlib).",
)
@guarded
def pick(
    manifest,
    count,
    cond_below,
    method,
    all_points,
    ids_file,
    exclude,
    force,
    radius,
    box,
    random_sets,
    seed,
    as_json,
    output,
    plot,
):
    """Choose well-conditioned fit gridpoints shared by every model of MANIFEST.

    Candidates are the manifest's gridpoint ids/ranges/file (or every point with
    --all-points), filtered by its 'gridpoints: candidates:' options, restricted to the points
    every model has with the manifest's components.  The command-line candidate options
    replace the manifest's (--exclude and --force add to them).
    """
    from ..manifest import load_manifest
    from ..select_build import auto_options, load_models, pick_for_manifest

    if count is not None and cond_below is not None:
        raise click.UsageError("give --count or --cond-below, not both")
    if plot is not None and importlib.util.find_spec("matplotlib") is None:
        raise LsqiError(
            "--plot needs matplotlib, which is not installed (pip install 'lsqi-prep[plot]')"
        )
    man = load_manifest(manifest)
    opts = auto_options(man).override(count=count, cond_below=cond_below, method=method)
    if all_points and ids_file is not None:
        raise click.UsageError("give --all-points or --ids-file, not both")
    if all_points:
        opts = dataclasses.replace(opts, pool=None)
    if ids_file is not None:
        from ..candidates import read_id_file

        opts = dataclasses.replace(opts, pool=tuple(int(i) for i in read_id_file(ids_file)))
    if exclude:
        opts = dataclasses.replace(opts, exclude=tuple(dict.fromkeys(opts.exclude + exclude)))
    if force:
        opts = dataclasses.replace(opts, force=tuple(dict.fromkeys(opts.force + force)))
    opts = opts.override(radius=radius, box=box)
    loaded = load_models(man, opts)
    p = pick_for_manifest(man, loaded, opts)
    geo = p.geometry
    if plot is not None and geo is None:
        raise LsqiError(
            "--plot needs point coordinates: no model of the manifest gives a 'geometry' file"
        )
    base = random_baseline(
        p.blocks, p.result.point_ids.size, random_sets, np.random.default_rng(seed)
    )
    doc = pick_report(p, base, manifest=str(manifest), seed=seed)
    if plot is not None:
        from ..atomic import atomic_path
        from ..select_plot import plot_selection

        with atomic_path(plot, suffix=".png") as tmp:
            plot_selection(
                p.result,
                geo[0],
                geo[1],
                tmp,
                axis_direction=opts.axis_direction,
                title=f"{man.path.name}: {p.result.chosen.n_points} points, worst "
                f"cond {p.result.chosen.worst_cond:.3g}",
            )
    if output is not None:
        w = doc["worst_cond"]
        write_id_file(
            output,
            p.result.point_ids,
            [
                f"gridpoints chosen by lsqi-prep pick from {man.path.name} "
                f"(sha256 {man.sha256[:12]})",
                f"method {doc['method']}{' + exchange' if doc['refined'] else ''}, "
                f"{len(doc['points'])} points x components {doc['components']}, "
                f"worst condition number {_g(w['chosen'])}",
                "use as: gridpoints: {file: " + click.format_filename(output) + "}",
            ],
        )
    click.echo(json.dumps(doc, indent=2) if as_json else _text(doc))
