"""Segments between topology events: the manifest's ``segments``, detection from the point
sets, per-segment gridpoints against the common-points rule, and the rows a source carries for
its targets (transfer rows)."""

from __future__ import annotations

import numpy as np
import pytest

from lsqi_prep.build import build_table
from lsqi_prep.errors import ManifestError, SelectionError
from lsqi_prep.gridpoints.plan import pick_for_manifest
from lsqi_prep.load import load_models
from lsqi_prep.manifest import load_manifest
from lsqi_prep.runtime import load, source_dofs
from lsqi_prep.segments import event_between, plan_segments, starts_segment

from .variants import BOOSTERS, SAMPLES, booster_data, variant


def _segments(man, loaded):
    return plan_segments(man, [lm.modes.point_ids for lm in loaded])


@pytest.fixture(scope="module")
def two_stage():
    man = load_manifest(SAMPLES / "manifest.yaml")
    return man, load_models(man)


@pytest.fixture(scope="module")
def boosters():
    man = load_manifest(BOOSTERS / "manifest.yaml")
    return man, load_models(man)


# ---------------------------------------------------------------------------- detection
def test_staging_detected_from_the_point_sets(two_stage):
    man, loaded = two_stage
    segs = _segments(man, loaded)
    names = [m.name for m in man.models]
    first_upper = next(lm.spec.name for lm in loaded if lm.modes.point_ids.min() > 101)
    i = names.index(first_upper)
    assert [s.models for s in segs] == [tuple(names[:i]), tuple(names[i:])]
    assert segs[0].event is None and segs[0].name == f"{names[0]}..{names[i - 1]}"
    ev = segs[1].event
    assert (ev.before, ev.after, ev.label, ev.named) == (
        names[i - 1],
        names[i],
        "separation",
        False,
    )
    # The manifest reads the centreline 101..155: the lower stage's nodes leave.
    lost = set(loaded[i - 1].modes.point_ids) - set(loaded[i].modes.point_ids)
    assert ev.leaving.tolist() == sorted(lost) and ev.arriving.size == 0
    assert ev.describe() == f"separation at {names[i]}: {len(lost)} grids leave"
    pts = [lm.modes.point_ids for lm in loaded]
    assert [starts_segment(man, j, pts[j - 1] if j else [], pts[j]) for j in range(len(pts))] == [
        j in (0, i) for j in range(len(pts))
    ]


def test_named_segments_and_events(boosters):
    man, loaded = boosters
    segs = _segments(man, loaded)
    assert [s.name for s in segs] == ["stack", "core", "upper stage"]
    assert [s.event.label if s.event else None for s in segs] == [
        None,
        "booster separation",
        "core separation",
    ]
    assert all(s.event.named for s in segs[1:])
    # 2 boosters: their beam nodes and nozzles leave at booster separation.
    leaving = segs[1].event.leaving
    assert leaving.size == 30 and np.all(
        (leaving // 1000 == 2) | (leaving // 1000 == 3) | (leaving > 9000)
    )
    # A transition across a segment boundary is an event; within one it is not.
    pts = {lm.spec.name: lm.modes.point_ids for lm in loaded}
    assert event_between(segs, "t000", "t050", pts) is None
    ev = event_between(segs, "t100", "t102", pts)
    assert ev.label == "booster separation" and ev.leaving.size == 30


def test_a_named_segment_split_by_a_detected_event(tmp_path, two_stage):
    _, loaded = two_stage
    first = loaded[0].spec.name
    man = load_manifest(
        variant(tmp_path, SAMPLES / "manifest.yaml", segments=[{"name": "all", "from": first}])
    )
    segs = _segments(man, loaded)
    assert len(segs) == 2 and all(s.spec.name == "all" for s in segs)
    assert segs[0].name == f"all {segs[0].models[0]}..{segs[0].models[-1]}"
    assert segs[1].event.label == "separation" and not segs[1].event.named


@pytest.mark.parametrize(
    ("segments", "match"),
    [
        ([{"name": "a", "from": "t999"}], r"segments\[0\]\.from: expected a model name"),
        (
            [{"name": "a", "from": "t060"}, {"name": "b", "from": "t030"}],
            r"segments\[1\]\.from: segments must follow flight order",
        ),
        ([{"name": "a", "from": "t000", "event": "x"}], r"segments\[0\]\.event: no event"),
        (
            [{"name": "a", "from": "t000"}, {"name": "a", "from": "t060"}],
            r"segments\[1\]\.name: segment name 'a' given twice",
        ),
        ([{"name": "a", "from": "t000", "speed": 1}], r"segments\[0\]: unknown key .speed."),
        (
            [{"name": "a", "from": "t060", "gridpoints": {"ids": [101], "count": 3}}],
            r"segments\[0\]\.gridpoints\.count: only with method: auto",
        ),
        (
            [{"name": "a", "from": "t060", "modes": {"ids": [7], "track": True}}],
            r"segments\[0\]\.modes\.track: 'ids' names the modes",
        ),
        (
            [{"name": "a", "from": "t060", "modes": {"count": 3, "observed": 1.5}}],
            r"segments\[0\]\.modes\.observed: expected a share in \(0, 1\)",
        ),
        (
            [{"name": "a", "from": "t060", "gridpoints": {"method": "auto", "share": "x"}}],
            r"segments\[0\]\.gridpoints\.share: expected one of",
        ),
        ("stack", r"segments: expected a non-empty list"),
    ],
)
def test_segment_errors_name_the_line_and_key(tmp_path, segments, match):
    path = variant(tmp_path, SAMPLES / "manifest.yaml", segments=segments)
    with pytest.raises(ManifestError, match=match) as exc:
        load_manifest(path)
    assert exc.value.line is not None and exc.value.path == str(path)


def test_per_model_and_per_segment_choices(tmp_path):
    data = booster_data()
    data["models"][1]["modes"] = {"count": 9}
    path = variant(tmp_path, BOOSTERS / "manifest.yaml", models=data["models"])
    man = load_manifest(path)
    assert man.modes_for("t050").count == 9 and man.modes_for("t000").count == 12
    assert man.modes_for("t150").count == 10  # the core segment's own
    assert man.modes_for("t260").keep_rigid and man.gridpoints_for("t260").auto.count == 10
    assert man.gridpoints_for("t102") is man.gridpoints  # the core segment gives none
    params = man.build_parameters()
    assert [s["name"] for s in params["segments"]] == ["stack", "core", "upper stage"]
    assert params["models"][1]["modes"]["count"] == 9
    loaded = load_models(man)
    # t050's own rule; t100 tracks t000's selection again, not t050's.
    assert [lm.modes.n_modes for lm in loaded[:3]] == [12, 9, 12]
    assert "tracked" not in loaded[1].info
    assert [t["follows"] for t in loaded[2].info["tracked"]] == loaded[0].modes.mode_ids.tolist()


# ---------------------------------------------------------------------------- gridpoints
def test_per_segment_gridpoints_beat_the_common_points_rule(boosters):
    """The issue's vehicle: one list for every model leaves the liftoff models only the
    upper-stage grids; per segment they keep their own."""
    man, loaded = boosters
    p = pick_for_manifest(man, loaded, _segments(man, loaded))
    per = {
        name: float(c)
        for g in p.groups
        for name, c in zip(g.model_names, g.result.chosen.cond, strict=True)
    }
    common = dict(zip(p.common.model_names, p.common.result.chosen.cond, strict=True))
    assert set(per) == set(common) == {m.name for m in man.models}
    # The common rule chooses among the points every model has: upper-stage grids only.
    upper = set(loaded[-1].modes.point_ids.tolist())
    assert set(p.common.candidates.point_ids.tolist()) <= upper
    for name in ("t000", "t050", "t100"):
        assert common[name] > 1e3 * per[name], (name, common[name], per[name])
    assert max(per.values()) < 10
    # The upper stage itself is no worse off with its own list.
    assert per["t260"] <= 2 * common["t260"]


def test_build_conditioning_is_what_pick_reports(tmp_path, boosters):
    man, loaded = boosters
    p = pick_for_manifest(man, loaded, _segments(man, loaded))
    out = tmp_path / "b.h5"
    build_table(man, out)
    tab = load(out)
    for g in p.groups:
        for name, cond, pid in zip(
            g.model_names,
            g.result.chosen.cond,
            [g.result.point_ids] * len(g.model_names),
            strict=True,
        ):
            m = tab.model(name)
            assert m.checks["displacement"]["cond_A"] == pytest.approx(cond, rel=1e-9)
            assert m.point_ids.tolist() == [int(x) for x in pid]
            info = m.provenance["build_info"]
            assert info["gridpoint_group"] == g.group.name and info["segment"] == g.group.name


def test_sources_carry_their_targets_fit_rows(tmp_path, boosters):
    man, loaded = boosters
    out = tmp_path / "b.h5"
    build_table(man, out)
    tab = load(out)
    by = {lm.spec.name: lm for lm in loaded}
    for a, b, _ in tab.transitions:
        src, dst = tab.model(a), tab.model(b)
        dofs, shapes = source_dofs(src)
        have = {tuple(r): i for i, r in enumerate(dofs.tolist())}
        need = [tuple(r) for r in dst.dofs.tolist()]
        assert all(r in have for r in need), (a, b)
        # The rows are the source's own shapes there, as prepared (mass-normalized, basic).
        ref = by[a].modes.restrict(dst.dofs).shapes
        np.testing.assert_array_equal(shapes[[have[r] for r in need]], ref)
    # Within a segment the models share a list: no transfer rows; across an event the source
    # carries the target's points it does not fit on.
    assert tab.model("t050").transfer_dofs is None
    t100, t102 = tab.model("t100"), tab.model("t102")
    extra = {tuple(r) for r in t102.dofs.tolist()} - {tuple(r) for r in t100.dofs.tolist()}
    assert {tuple(r) for r in t100.transfer_dofs.tolist()} == extra and extra


def test_the_constraint_is_per_transition(tmp_path, two_stage):
    """A transition into the full stack from the upper stage (its fit points are not all in
    the source): an explicit list cannot be formed, an automatic one is chosen among the
    source's points."""
    _, loaded = two_stage
    upper = next(lm for lm in loaded if lm.modes.point_ids.min() > 101).spec.name
    stack = loaded[0].spec.name
    back = [{"from": upper, "to": stack}]
    path = variant(tmp_path, SAMPLES / "manifest.yaml", transitions=back)
    with pytest.raises(
        SelectionError, match=rf"transition {upper} -> {stack}: model '{upper}' lacks"
    ):
        build_table(load_manifest(path), tmp_path / "x.h5")
    auto = {"method": "auto"}
    path = variant(
        tmp_path, SAMPLES / "manifest.yaml", "auto.yaml", transitions=back, gridpoints=auto
    )
    man = load_manifest(path)
    build_table(man, tmp_path / "auto.h5")
    tab = load(tmp_path / "auto.h5")
    readable = set(source_dofs(tab.model(upper))[0][:, 0].tolist())
    assert set(tab.model(stack).point_ids.tolist()) <= readable
    auto_loaded = {lm.spec.name: lm for lm in load_models(man)}
    assert readable <= set(auto_loaded[upper].modes.point_ids.tolist())
    tab.transition(upper, stack)
