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
    return f"real Nastran files: {REAL_NASTRAN}"


def pytest_configure(config):
    # Without them a third of the suite's cases would be collected empty or fail one by one
    # on a missing file: say once what is missing instead of passing without them.
    if not (REAL_NASTRAN / "expected").is_dir():
        raise pytest.UsageError(
            f"the real Nastran files are not at {REAL_NASTRAN} (expected a folder with "
            "'expected/' in it): clone the repository beside shared/, or set "
            "LSQI_REAL_NASTRAN to the shared real_nastran folder"
        )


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
