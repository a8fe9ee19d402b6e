"""``lsqi-prep pick``: choose the fit gridpoints of a manifest's model set and explain them.

A thin adapter over :func:`lsqi_prep.gridpoints.plan.pick_for_manifest`: per segment (each
group of models sharing a list) it prints the chosen points with their basic coordinates and,
per model, the conditioning of the fit matrix next to the best of many random point sets and
evenly spaced points, then what one list for all models would give; it can write the ids as
files the manifest reads (``gridpoints: {file: ...}``) and PNGs of the selections.
"""

from __future__ import annotations

import dataclasses
import importlib.util
import re
import sys
from pathlib import Path

import click
import numpy as np

from ..atomic import atomic_path
from ..errors import LsqiError, SelectionError
from ..gridpoints import SELECTION_METHODS
from ..gridpoints.baselines import random_baseline
from ..gridpoints.plan import gridpoint_groups, pick_for_manifest
from ..gridpoints.plot import plot_selection
from ..ids import IdSet, parse_id_list, read_id_file, write_id_file
from ..load import load_models
from ..manifest import SHARE, load_manifest
from ..plotting import png_path
from ..segments import plan_segments
from ._common import dumps, guarded, refuse_overwriting_inputs, refuse_stdout


def _g(v) -> str:
    return "-" if v is None else f"{v:.4g}"


def _segment_text(seg: dict, n_rand: int) -> list[str]:
    how = seg["method"] + (" + condition exchange" if seg["refined"] else "")
    c = seg["candidates"]
    names = [m["name"] for m in seg["models"]]
    span = names[0] if len(names) == 1 else f"{names[0]}..{names[-1]}"
    ev = seg["event"]
    after = ""
    if ev is not None:
        moved = [f"{ev['leaving']} grids leave"] if ev["leaving"] else []
        moved += [f"{ev['arriving']} grids arrive"] if ev["arriving"] else []
        after = f", after {ev['label']} at {ev['after']}" + (
            f" ({', '.join(moved)})" if moved else ""
        )
    dropped = ", ".join(f"{n} lacks {k}" for n, k in c["dropped"].items())
    where = f"{len(names)} model(s)" if seg["name"] == span else f"{span}, {len(names)} model(s)"
    lines = [
        f"segment {seg['name']} ({where}{after}):",
        f"  {c['count']} candidate points (components {seg['components']}"
        + (f"; dropped where {dropped}" if dropped else "")
        + ")",
        f"  chose {len(seg['points'])} points, {seg['rows']} rows ({how}, stop: {seg['stop']}):",
        f"    {'#':>3} {'point':>8} {'x':>10} {'y':>10} {'z':>10}",
    ]
    for i, pt in enumerate(seg["points"], start=1):
        xyz = pt["xyz"] or [None] * 3
        coords = " ".join(f"{'-' if v is None else f'{v:.4g}':>10}" for v in xyz)
        lines.append(f"    {i:>3} {pt['id']:>8} {coords}" + ("  (forced)" if pt["forced"] else ""))
    lines.append("  fit matrix per model (condition number, smallest singular value):")
    lines.append(
        f"    {'model':<12} {'modes':>5} {'cond':>10} {'sigma_min':>10} "
        f"{'best rand':>10} {'even':>10} {'even smin':>10} {'all cand':>10}"
    )
    for m in seg["models"]:
        lines.append(
            f"    {m['name']:<12} {m['modes']:>5} {_g(m['cond']):>10} {_g(m['sigma_min']):>10} "
            f"{_g(m['cond_best_random_set']):>10} {_g(m['cond_evenly_spaced']):>10} "
            f"{_g(m['sigma_min_evenly_spaced']):>10} {_g(m['cond_all_candidates']):>10}"
        )
    w = seg["worst_cond"]
    lines.append(
        f"  worst condition number: chosen {_g(w['chosen'])}"
        + (f" (before exchange {_g(w['before_refinement'])})" if seg["refined"] else "")
        + f"; best of {n_rand} random sets {_g(w['best_random_set'])} (median "
        f"{_g(w['median_random_set'])}); evenly spaced {_g(w['evenly_spaced'])}; all "
        f"candidates {_g(w['all_candidates'])}"
    )
    return lines


def _text(doc: dict) -> str:
    segs = doc["segments"]
    n_models = sum(len(s["models"]) for s in segs)
    lines = [
        f"{doc['manifest']}: {n_models} models, {len(segs)} gridpoint list(s) "
        f"(worst condition number {_g(doc['worst_cond'])})"
    ]
    for seg in segs:
        lines.extend(_segment_text(seg, doc["random_sets"]["count"]))
    common = doc["common_points_rule"]
    if common is not None and "error" in common:
        lines.append(f"one list for all models (the points all of them have): {common['error']}")
    elif common is not None:
        per = ", ".join(f"{n} {_g(c)}" for n, c in common["cond"].items())
        lines.append(
            f"one list for all models instead ({common['points']} of the {common['candidates']} "
            f"points all of them have): worst condition number {_g(common['worst_cond'])} "
            f"({per})"
        )
    return "\n".join(lines)


def _group_path(path: str, name: str, n_groups: int) -> Path:
    """``path`` itself for one group, else ``<stem>-<group><suffix>`` beside it."""
    p = Path(path)
    if n_groups == 1:
        return p
    slug = re.sub(r"[^A-Za-z0-9_.]+", "-", name).strip("-") or "group"
    return p.with_name(f"{p.stem}-{slug}{p.suffix}")


class _IdList(click.ParamType):
    """Point ids on the command line: ``101,105,110-120``."""

    name = "IDS"

    def convert(self, value, param, ctx):
        if isinstance(value, IdSet):
            return value
        try:
            return parse_id_list(value)
        except SelectionError as e:
            self.fail(str(e), param, ctx)


def _united(ids: tuple, more: IdSet) -> tuple:
    return tuple(dict.fromkeys(ids + tuple(more.listed())))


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
    type=click.Choice(SELECTION_METHODS),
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
@click.option(
    "--share",
    type=click.Choice(SHARE),
    default=None,
    help="Which models share one list (default: the manifest's, else segment).",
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
    help="Write the chosen ids as a file for 'gridpoints: {file: ...}' (- for stdout).",
)
@click.option(
    "--plot",
    type=click.Path(dir_okay=False),
    default=None,
    help="Write a PNG (the name must end in .png) of the points and the conditioning "
    "(needs matplotlib).",
)
@guarded
def pick(
    manifest,
    count,
    cond_below,
    method,
    all_points,
    ids_file,
    share,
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
    """Choose well-conditioned fit gridpoints for the models of MANIFEST, per segment.

    Candidates are the manifest's gridpoint ids/ranges/file (or every point with
    --all-points), filtered by its 'gridpoints: candidates:' options, restricted to the points
    every model of the segment (and the source of every transition into it) has with the
    manifest's components.  The command-line options replace the manifest's in every segment
    (--exclude and --force add to them).  With several segments -o and --plot write one file
    per segment (NAME-SEGMENT.EXT).
    """
    if count is not None and cond_below is not None:
        raise click.UsageError("give --count or --cond-below, not both")
    if all_points and ids_file is not None:
        raise click.UsageError("give --all-points or --ids-file, not both")
    if plot is not None:
        png_path(plot)  # before any work: the plot is a PNG
    if plot is not None and importlib.util.find_spec("matplotlib") is None:
        raise LsqiError(
            "--plot needs matplotlib, which is not installed (pip install 'lsqi-prep[plot]')"
        )
    man = load_manifest(manifest)
    inputs = list(man.inputs()) + ([] if ids_file is None else [ids_file])
    refuse_overwriting_inputs(output, inputs, "-o")
    refuse_overwriting_inputs(plot, inputs, "--plot")
    refuse_stdout(plot, "--plot", "the plot")
    pool = IdSet(read_id_file(ids_file)) if ids_file is not None else None

    def with_options(spec):
        opts = spec.auto.override(count=count, cond_below=cond_below, method=method, share=share)
        if exclude:
            opts = dataclasses.replace(opts, exclude=_united(opts.exclude, exclude))
        if force:
            opts = dataclasses.replace(opts, force=_united(opts.force, force))
        opts = opts.override(radius=radius, box=box)
        points = IdSet() if all_points else (spec.points if pool is None else pool)
        return dataclasses.replace(spec, method="auto", points=points, auto=opts)

    man = man.with_gridpoints(with_options)
    prepared = load_models(man)
    segments = plan_segments(man, [pm.modes.point_ids for pm in prepared])
    groups = gridpoint_groups(man, segments)
    n = len(groups)
    if output == "-" and n > 1:
        raise LsqiError(
            f"-o -: the {n} segments each have their own list; give a file name (one file per "
            "segment is written, NAME-SEGMENT.EXT)"
        )
    for g in groups if n > 1 else ():  # one file per segment: none may be an input either
        refuse_overwriting_inputs(
            None if output is None else _group_path(output, g.name, n), inputs, "-o"
        )
        refuse_overwriting_inputs(
            None if plot is None else _group_path(plot, g.name, n), inputs, "--plot"
        )
    p = pick_for_manifest(man, prepared, segments)
    geo = p.geometry
    if plot is not None and geo is None:
        raise LsqiError(
            "--plot needs point coordinates: no model of the manifest gives a 'geometry' file"
        )
    rng = np.random.default_rng(seed)
    baselines = [
        random_baseline(g.blocks, g.result.point_ids.size, random_sets, rng) for g in p.groups
    ]
    doc = p.report(baselines, manifest=str(manifest), seed=seed)
    if plot is not None:
        for g in p.groups:
            with atomic_path(_group_path(plot, g.group.name, n), suffix=".png") as tmp:
                plot_selection(
                    g.result,
                    geo[0],
                    geo[1],
                    tmp,
                    axis_direction=g.group.spec.auto.axis_direction,
                    title=f"{man.path.name} ({g.group.name}): {g.result.chosen.n_points} "
                    f"points, worst cond {g.result.chosen.worst_cond:.3g}",
                )
    if output is not None:
        for g, seg in zip(p.groups, doc["segments"], strict=True):
            path = "-" if output == "-" else _group_path(output, g.group.name, n)
            write_id_file(
                sys.stdout if path == "-" else path,
                g.result.point_ids,
                [
                    f"gridpoints chosen by lsqi-prep pick from {man.path.name} "
                    f"(sha256 {man.sha256[:12]}) for {g.group.name} "
                    f"({', '.join(g.group.models)})",
                    f"method {seg['method']}{' + exchange' if seg['refined'] else ''}, "
                    f"{len(seg['points'])} points x components {seg['components']}, "
                    f"worst condition number {_g(seg['worst_cond']['chosen'])}",
                    "use as: gridpoints: {file: " + click.format_filename(str(path)) + "}",
                ],
            )
    # With the ids on stdout (-o -), the report goes to stderr.
    click.echo(dumps(doc, indent=True) if as_json else _text(doc), err=output == "-")
