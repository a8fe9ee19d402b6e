"""ModeSet: validation, selection, restriction and mass normalization."""

import numpy as np
import pytest

from lsqi_prep.errors import NumericalError, SelectionError
from lsqi_prep.modeset import ModeSet


def _ms(gm=(4.0, 9.0), normalization="max"):
    return ModeSet(
        point_ids=[1, 2, 7],
        point_types=["G", "G", "S"],
        dofs=[(1, 2), (1, 3), (2, 2), (2, 3), (7, 0)],
        shapes=np.arange(10.0).reshape(5, 2),
        mode_ids=[3, 4],
        eigenvalues=[-1e-9, 100.0],
        generalized_mass=gm,
        normalization=normalization,
    )


def test_arrays_are_read_only_and_frequencies_clip_negative_eigenvalues():
    ms = _ms()
    with pytest.raises(ValueError):
        ms.shapes[0, 0] = 1.0
    np.testing.assert_array_equal(ms.omega, [0.0, 10.0])
    np.testing.assert_allclose(ms.frequencies_hz, [0.0, 10.0 / (2 * np.pi)])


def test_shape_mismatch_is_refused():
    with pytest.raises(ValueError, match="dofs: expected 5 rows"):
        ModeSet(
            point_ids=[1],
            point_types=["G"],
            dofs=[(1, 1)],
            shapes=np.ones((5, 2)),
            mode_ids=[1, 2],
            eigenvalues=[1, 2],
        )


def test_restrict_keeps_order_and_names_missing_dofs():
    ms = _ms()
    sub = ms.restrict([(2, 3), (1, 2)])
    np.testing.assert_array_equal(sub.shapes, [[6, 7], [0, 1]])
    assert sub.point_ids.tolist() == [2, 1]
    with pytest.raises(SelectionError, match=r"2 DOF\(s\).*1\.1, 9\.2"):
        ms.restrict([(1, 1), (9, 2), (1, 2)])


def test_point_types_follow_the_points_asked_for():
    ms = _ms()
    assert ms.types_of([7, 1, 7, 2]).tolist() == ["S", "G", "S", "G"]
    assert ms.point_type(7) == "S"
    assert ms.restrict([(7, 0), (2, 2)]).point_types.tolist() == ["S", "G"]
    with pytest.raises(SelectionError, match="point 5 is not in the mode set"):
        ms.types_of([1, 5, 9])


def test_mass_normalization_divides_by_sqrt_generalized_mass():
    ms = _ms()
    mn = ms.mass_normalized()
    np.testing.assert_allclose(mn.shapes, ms.shapes / np.sqrt([4.0, 9.0]))
    assert mn.normalization == "mass"
    np.testing.assert_array_equal(mn.generalized_mass, [1.0, 1.0])


def test_mass_normalization_never_guesses():
    with pytest.raises(NumericalError, match="generalized masses are unknown"):
        _ms(gm=None, normalization="unknown").mass_normalized()
    with pytest.raises(NumericalError, match=r"mode\(s\) \[4\]"):
        _ms(gm=(1.0, 0.0)).mass_normalized()


def test_select_modes():
    sub = _ms().select_modes([1])
    assert sub.mode_ids.tolist() == [4] and sub.generalized_mass.tolist() == [9.0]
