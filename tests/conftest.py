import os
from pathlib import Path

import numpy as np
import pytest

_HERE = Path(__file__).resolve().parent


def _real_nastran() -> Path:
    """Where the shared real Nastran files are (read in place, never copied into the repo).

    ``LSQI_REAL_NASTRAN`` names the folder; otherwise ``../shared/real_nastran`` beside the
    checkout, as the project's workspace lays it out.
    """
    env = os.environ.get("LSQI_REAL_NASTRAN")
    if env:
        return Path(env)
    return _HERE.parents[1] / "shared" / "real_nastran"


#: Real Nastran output shared with the project (never copied into the repo).
REAL_NASTRAN = _real_nastran()


def pytest_report_header(config):
    found = "" if REAL_NASTRAN.is_dir() else "  (MISSING: set LSQI_REAL_NASTRAN)"
    return f"real Nastran files: {REAL_NASTRAN}{found}"


@pytest.fixture
def rng():
    return np.random.default_rng(20121213)


@pytest.fixture
def check_files(tmp_path):
    """Three CSV mode sets of the check tests: clean, one with an inf (an error), one with
    four more near-zero modes (too many rigid-body modes: a warning)."""
    from lsqi_prep.readers.csv import write
    from tests.test_check_beam import beam_modeset

    ms = beam_modeset(ei_y=2.2e6)
    clean = tmp_path / "clean.csv"
    write(ms, clean)
    shapes = ms.shapes.copy()
    shapes[0, 5] = np.inf
    bad = tmp_path / "bad.csv"
    write(ms.replace(shapes=shapes), bad)
    lam = ms.eigenvalues.copy()
    lam[4:8] = [1e-7, 2e-7, 3e-7, 4e-7]
    warn = tmp_path / "warn.csv"
    write(ms.replace(eigenvalues=lam), warn)
    return clean, bad, warn
