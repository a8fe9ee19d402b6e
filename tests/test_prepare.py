"""Preparing one model: companion eigenvalue tables from the same run, and a wrong one refused."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from lsqi_prep.errors import SelectionError
from lsqi_prep.manifest import ModelSpec, ModeSelection
from lsqi_prep.prepare import attach_companion, prepare_model, rigid_body_mass, rigid_mask
from lsqi_prep.readers import read, read_eigenvalues
from tests.conftest import REAL_NASTRAN

JOINED = REAL_NASTRAN / "vtpasquale+NASTRAN_CoFE" / "CoFE_examples"
A6 = JOINED / "a6_joinedwing" / "NASTRAN_comparisons"
A5 = JOINED / "a5_fullScaleJoinedWing"


def test_punch_subcase_1_pairs_with_its_runs_unlabelled_f06():
    # The punch says $SUBCASE ID = 1; the same run's f06 prints no SUBCASE (Nastran's 1).
    ms = read(A6 / "modes.pch")
    tables = read_eigenvalues(A6 / "modes.f06")
    assert ms.subcase == 1 and [t.subcase for t in tables] == [None]
    spec = ModelSpec("a6", 0.0, A6 / "modes.pch", eigenvalues=A6 / "modes.f06")
    with_masses = attach_companion(ms, tables, spec)
    assert with_masses.generalized_mass is not None
    pm = prepare_model(spec, ms, ModeSelection(count=6), companion=tables)
    assert pm.modes.normalization == "mass" and pm.modes.n_modes == 6


def test_a_different_run_is_refused_by_its_eigenvalues():
    # Same joined wing, another run: eigenvalues up to 1.3 % apart.
    ms = read(A5 / "modes.pch")
    tables = read_eigenvalues(A5 / "nastran_comp" / "modes.f06")
    spec = ModelSpec("a5", 0.0, A5 / "modes.pch", eigenvalues=A5 / "nastran_comp" / "modes.f06")
    with pytest.raises(
        SelectionError, match=r"modes.f06: mode \d+ has eigenvalue .* not the same run"
    ):
        attach_companion(ms, tables, spec)


def test_rigid_body_mass_of_values_that_are_not_finite_is_no_answer():
    """A NaN in a rigid-body mode is a damaged file for the checks to name, not a crash of
    the mass estimate (numpy's least squares does not converge on it)."""
    root = Path(__file__).resolve().parents[1] / "sample_fems"
    ms = read(root / "t060.f06")
    ms = ms.mass_normalized()
    rigid = rigid_mask(ms.frequencies_hz)
    assert rigid.sum() == 6 and rigid_body_mass(ms, rigid) > 0
    shapes = ms.shapes.copy()
    shapes[3, int(np.flatnonzero(rigid)[0])] = np.nan
    assert rigid_body_mass(ms.replace(shapes=shapes), rigid) is None
