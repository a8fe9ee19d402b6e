"""Candidate point sets: pools, geometric filters, exclusions, forcing, intersection."""

from __future__ import annotations

import numpy as np
import pytest

from lsqi_prep.errors import SelectionError
from lsqi_prep.gridpoints.candidates import (
    build_candidates,
    radial_distance,
    within_box,
    within_radius,
)
from lsqi_prep.ids import IdSet
from lsqi_prep.modeset import ModeSet


def _ms(pids, comps=(1, 2, 3, 4, 5, 6), k=3, extra=None):
    rows = [(p, c) for p in pids for c in comps]
    if extra:
        rows += extra
    dofs = np.array(rows, dtype=np.int64)
    seen = []
    for p in dofs[:, 0]:
        if p not in seen:
            seen.append(int(p))
    return ModeSet(
        point_ids=np.array(seen),
        point_types=np.array(["G"] * len(seen)),
        dofs=dofs,
        shapes=np.ones((len(rows), k)),
        mode_ids=np.arange(1, k + 1),
        eigenvalues=np.zeros(k),
    )


# Hand-made vehicle: points along x at radius 0 (axis), 1 (skin) and 3 (a booster).
PIDS = np.array([1, 2, 3, 4, 5, 6, 7, 8, 9])
XYZ = np.array(
    [
        [0, 0, 0],
        [10, 0, 0],
        [20, 0, 0],
        [0, 1, 0],
        [10, 0, 1],
        [20, -1, 0],
        [5, 3, 0],
        [15, 0, -3],
        [25, 0, 0],
    ],
    dtype=float,
)


def test_radial_distance_and_radius_filter():
    r = radial_distance(XYZ, (0, 0, 0), (2, 0, 0))
    np.testing.assert_allclose(r, [0, 0, 0, 1, 1, 1, 3, 3, 0])
    assert within_radius(PIDS, XYZ, 1.0, (0, 0, 0), (1, 0, 0)).tolist() == [1, 2, 3, 4, 5, 6, 9]
    # An offset, tilted axis: through (0, 3, 0) along x picks point 7 only within 0.5.
    assert within_radius(PIDS, XYZ, 0.5, (0, 3, 0), (1, 0, 0)).tolist() == [7]
    with pytest.raises(SelectionError, match="axis_direction"):
        within_radius(PIDS, XYZ, 1.0, (0, 0, 0), (0, 0, 0))


def test_box_filter():
    assert within_box(PIDS, XYZ, [5, 20, -1, 3, -3, 0]).tolist() == [2, 3, 6, 7, 8]
    with pytest.raises(SelectionError, match="box: expected"):
        within_box(PIDS, XYZ, [5, 1, 0, 0, 0, 0])
    with pytest.raises(SelectionError, match=r"xyz: expected shape \(9, 3\)"):
        within_box(PIDS, XYZ[:5], [0, 1, 0, 1, 0, 1])


def test_union_of_sources_filters_exclusions_and_forcing():
    ms = _ms(range(1, 10))
    cs = build_candidates(
        [ms],
        pool=IdSet((1, 2, 8, 9), ((3, 5),)),
        load_path=[7],
        point_ids=PIDS,
        xyz=XYZ,
        radius=1.0,
        exclude=[2],
        force=[8],
        model_names=["liftoff"],
    )
    # Pool 1..9; radius 1 drops 7, 8; exclude 2; force 8 back in.
    assert cs.point_ids.tolist() == [1, 3, 4, 5, 8, 9]
    assert cs.forced.tolist() == [8]
    np.testing.assert_array_equal(cs.xyz, XYZ[[0, 2, 3, 4, 7, 8]])


def test_default_pool_is_every_point_and_box():
    ms = _ms(range(1, 10))
    cs = build_candidates([ms], point_ids=PIDS, xyz=XYZ, box=[0, 12, -1, 1, -1, 1])
    assert cs.point_ids.tolist() == [1, 2, 4, 5]


def test_intersection_across_staging_and_components():
    lower = _ms(range(1, 10))
    # Upper stage: points 4..9 only; point 6 lacks T3.
    upper = _ms([4, 5, 7, 8, 9], extra=[(6, 1), (6, 2)])
    cs = build_candidates([lower, upper], model_names=["stage1", "stage2"])
    assert cs.point_ids.tolist() == [4, 5, 7, 8, 9]
    assert cs.missing[0][0] == "stage2"
    assert cs.missing[0][1].tolist() == [1, 2, 3, 6]
    cs1 = build_candidates([lower, upper], components=(1, 2), model_names=["s1", "s2"])
    assert cs1.point_ids.tolist() == [4, 5, 6, 7, 8, 9]


def test_too_few_candidates_names_models_and_points():
    lower = _ms(range(1, 10))
    upper = _ms([4, 5])
    with pytest.raises(
        SelectionError,
        match=r"2 point\(s\) left, 6 needed.*stage2 lacks 7: "
        r"\[1, 2, 3, 6, 7, 8, 9\]",
    ):
        build_candidates([lower, upper], min_points=6, model_names=["stage1", "stage2"])
    with pytest.raises(SelectionError, match=r"0 point\(s\) left"):
        build_candidates([lower], pool=IdSet((50, 51)), model_names=["stage1"])


def test_forced_errors():
    lower = _ms(range(1, 10))
    upper = _ms([4, 5])
    with pytest.raises(
        SelectionError,
        match=r"force: up lacks component\(s\) \[2, 3\] at forced "
        r"point\(s\) \[7\]",
    ):
        build_candidates([lower, upper], force=[7], model_names=["low", "up"])
    with pytest.raises(SelectionError, match="force and exclude"):
        build_candidates([lower], force=[3], exclude=[3])


def test_bad_ids_and_missing_geometry():
    ms = _ms(range(1, 4))
    with pytest.raises(SelectionError, match="exclude: expected positive integer"):
        build_candidates([ms], exclude=[1, 2.5])
    with pytest.raises(SelectionError, match="geometric filters need point_ids and xyz"):
        build_candidates([ms], radius=2.0)
