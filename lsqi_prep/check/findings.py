"""The list of check codes, the collector of findings, and the exit-code decision.

Every check has a stable code ``<group><number>-<slug>`` (``MS002-nonfinite``); the list below
is the one source of truth, and ``schemas/check-codes.md`` documents it (a test keeps the two
in step).  A finding is the package's one record, :class:`lsqi_prep.findings.Finding`; a
:class:`Collector` gathers them (only under registered codes) and remembers which checks ran on
which file, so a JUnit report can show the passing ones too.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterable, Mapping, Sequence

from ..findings import ERROR, INFO, SEVERITIES, WARNING, Finding

__all__ = [
    "CODES",
    "ERROR",
    "EXIT_ERRORS",
    "EXIT_INPUT",
    "EXIT_OK",
    "INFO",
    "SEVERITIES",
    "WARNING",
    "CheckCode",
    "Collector",
    "Finding",
    "exit_code",
]

EXIT_OK, EXIT_ERRORS, EXIT_INPUT = 0, 1, 2


@dataclasses.dataclass(frozen=True)
class CheckCode:
    """One check: its code, default severity, the input that makes it exit 2, and a summary."""

    code: str
    severity: str
    summary: str
    #: A finding of this code means the input could not be read at all (exit code 2).
    unreadable: bool = False


def _codes(*rows) -> dict[str, CheckCode]:
    return {r[0]: CheckCode(*r) for r in rows}


#: Every check code, by code.  Group prefixes: IO input files, MS mode-set files, GP selected
#: gridpoints, MX model sets (transitions), MD dispersed sets, TB tables.
CODES: Mapping[str, CheckCode] = _codes(
    ("IO001-missing", ERROR, "an input file does not exist or is a directory", True),
    ("IO002-format", ERROR, "an input file is of no known format", True),
    (
        "MS001-read",
        ERROR,
        "the reader refused the file (malformed, points missing from some modes, duplicate points)",
    ),
    ("MS002-nonfinite", ERROR, "NaN or infinite values in shapes, eigenvalues or masses"),
    ("MS003-order", ERROR, "eigenvalues decrease within a subcase"),
    (
        "MS004-printed",
        ERROR,
        "eigenvalues disagree with the file's eigenvalue table or printed frequencies",
    ),
    ("MS005-rigid", INFO, "rigid-body modes counted (frequency below ratio x first elastic)"),
    (
        "MS006-rigid-count",
        WARNING,
        "more rigid-body modes than a free body has (mechanism or unconnected parts)",
    ),
    (
        "MS007-mass-unknown",
        ERROR,
        "generalized masses unknown and the modes not declared mass-normalized",
    ),
    ("MS008-mass-unit", ERROR, "declared mass-normalized, but a generalized mass is not 1"),
    (
        "MS009-mass-scaled",
        INFO,
        "generalized masses known and not 1 (e.g. NORM=MAX): the modes will be scaled",
    ),
    ("MS010-mass-nonpositive", ERROR, "a generalized mass is zero or negative"),
    ("MS011-stiffness", ERROR, "generalized stiffness differs from eigenvalue x generalized mass"),
    ("MS012-duplicate", ERROR, "a DOF, point or mode id appears twice"),
    (
        "MS013-frame",
        ERROR,
        "output frames (CD) unknown: the geometry cannot be read or lacks grids of the mode set",
    ),
    (
        "MS014-max-unit-mass",
        ERROR,
        "NORM=MAX vectors (largest component 1) beside generalized masses that are all exactly 1",
    ),
    ("GP001-missing", ERROR, "selected DOFs are not in the mode set"),
    ("GP002-rows", ERROR, "fewer selected DOFs than modes"),
    ("GP003-rank", ERROR, "mode shapes at the selected DOFs are rank deficient"),
    (
        "GP004-cond",
        WARNING,
        "condition number of the shapes at the selected DOFs (warning above cond_warn, error "
        "above cond_fail)",
    ),
    ("GP005-geometry", WARNING, "selected points have no geometry"),
    (
        "GP006-unobserved",
        INFO,
        "modes left out of the selection because the fit components do not observe them",
    ),
    ("MX001-common", ERROR, "the models share too few DOFs to compare or fit"),
    ("MX002-lost", INFO, "a mode of one model has no match in the next"),
    ("MX003-new", INFO, "a mode of the next model matches none of the previous one"),
    ("MX004-swapped", WARNING, "matched modes change order from one model to the next"),
    (
        "MX005-subspace",
        INFO,
        "near-repeated modes matched as a subspace (principal angles), not one by one",
    ),
    ("MX006-energy", INFO, "energy ratios V1/V0, T1/T0 of the pinv and LSQI fits (worst states)"),
    ("MX007-twang", WARNING, "the pinv fit would multiply the energy (a 'twang' at transition)"),
    ("MX008-residual", WARNING, "the LSQI fit leaves a large relative residual"),
    ("MX009-skipped", WARNING, "transition checks could not run (masses unknown, rank deficient)"),
    (
        "MX010-event",
        INFO,
        "a transition across an event (separation): grids leaving, modes lost and new, "
        "retention planned",
    ),
    (
        "MX011-event-retention",
        WARNING,
        "grids leave at an event but the planned energy retention keeps all the energy",
    ),
    (
        "MX012-unexplained",
        WARNING,
        "consecutive mode sets span different motions although no topology change happens",
    ),
    (
        "MD001-spread",
        INFO,
        "dispersed set: frequency spread of a nominal mode over the dispersions",
    ),
    (
        "MD002-swapped",
        WARNING,
        "dispersed set: a dispersion's modes come in another order than the nominal's",
    ),
    (
        "MD003-outlier",
        WARNING,
        "dispersed set: a mode's frequency lies beyond the stated number of standard deviations",
    ),
    (
        "MD004-unmatched",
        WARNING,
        "dispersed set: a nominal mode's best MAC in a dispersion is below the match threshold",
    ),
    (
        "MD005-twang",
        WARNING,
        "dispersed set: the pinv fit multiplies the energy at a transition of some dispersion",
    ),
    (
        "MD006-energy",
        INFO,
        "dispersed set: worst energy ratios and LSQI residual of a transition over the dispersions",
    ),
    ("MD007-failed", ERROR, "dispersed set: a dispersion's models cannot be read or prepared"),
    (
        "MD008-uncompared",
        WARNING,
        "dispersed set: the nominal cannot be read, so no dispersion is compared with it (their "
        "files are checked)",
    ),
    ("TB001-invalid", ERROR, "the table fails schema or checksum validation"),
    ("TB002-factors", ERROR, "stored GSVD factors fail their identities (MATH.md section 5)"),
    ("TB003-version", ERROR, "the table's format version is not supported"),
    ("TB004-unreadable", ERROR, "the table cannot be opened (truncated or not HDF5)"),
)


class Collector:
    """Gathers findings and the checks that ran, applying severity overrides.

    Parameters
    ----------
    severity : mapping, optional
        ``{code: "error" | "warning" | "info" | "off"}`` overriding :data:`CODES`' defaults
        (from the ``severity:`` section of the check configuration).
    """

    def __init__(self, severity: Mapping[str, str] | None = None):
        self._override = dict(severity or {})
        self.findings: list[Finding] = []
        self._ran: dict[tuple[str | None, str], None] = {}  # an ordered set

    @property
    def ran(self) -> list[tuple[str | None, str]]:
        """``(file, code)`` pairs in the order the checks ran; ``file`` may be None."""
        return list(self._ran)

    def enabled(self, code: str) -> bool:
        return self._override.get(code) != "off"

    def ran_on(self, file: str | None, codes: Iterable[str]) -> None:
        """Record that the checks ``codes`` ran on ``file`` (found something or not)."""
        for code in codes:
            if code not in CODES:
                raise ValueError(f"code: expected a registered code, found {code!r}")
            if self.enabled(code):
                self._ran.setdefault((file, code), None)

    def absorb(self, findings: Iterable[Finding], ran: Iterable[tuple]) -> None:
        """Take the findings and checks that ran of another collector with the same
        severities (one a worker process filled), in their order."""
        for file, code in ran:
            self.ran_on(file, [code])
        for f in findings:
            self.ran_on(f.file, [f.code])
            self.findings.append(f)

    def add(self, code: str, message: str, *, severity: str | None = None, **fields) -> None:
        """Record a finding; ``severity`` defaults to the code's, then the override applies."""
        if code not in CODES:
            raise ValueError(f"code: expected one of the registered codes, found {code!r}")
        sev = self._override.get(code, severity or CODES[code].severity)
        if sev == "off":
            return
        f = Finding(code, sev, message, **fields)
        self.ran_on(f.file, [code])
        self.findings.append(f)


def exit_code(findings: Sequence[Finding], *, strict: bool = False) -> int:
    """The process exit status a CI gate should return for ``findings``.

    Returns
    -------
    int
        2 when an input could not be read at all (a code marked ``unreadable``), else 1 when
        there is an error (or, with ``strict``, a warning), else 0.  Info never fails.
        Bad usage (a bad configuration, an unknown option) is raised as an exception before any
        finding exists; the CLI maps :class:`~lsqi_prep.errors.LsqiError` to 2 itself.
    """
    if any(CODES[f.code].unreadable for f in findings):
        return EXIT_INPUT
    failing = {ERROR, WARNING} if strict else {ERROR}
    return EXIT_ERRORS if any(f.severity in failing for f in findings) else EXIT_OK
