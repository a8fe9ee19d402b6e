"""Thresholds of the checks, from ``schemas/check-config.yaml`` and an optional user file.

The schema file holds the defaults with their sources; a user file (``--config``) has the same
layout and may set any subset.  Unknown or duplicate keys, wrong types and out-of-range values
are :class:`~lsqi_prep.errors.ManifestError` naming the file and line.
"""

from __future__ import annotations

import dataclasses
import math
import os
from collections.abc import Mapping
from pathlib import Path
from types import MappingProxyType

from ..errors import ManifestError
from ..yamlutil import check_keys, line_of, load_yaml, require_mapping
from .findings import CODES, SEVERITIES

__all__ = ["CheckConfig", "default_config_path", "load_config"]

#: Per key: (kind, lower bound, lower bound inclusive?, upper bound or None).  Kinds: "float"
#: or "int".  Every key of the schema file must be listed here and the other way round.
_RULES: dict[str, dict[str, tuple]] = {
    "modes": {
        "rigid_frequency_ratio": ("float", 0.0, False, 1.0),
        "max_rigid_modes": ("int", 0, True, None),
        "mass_normalization": ("float", 0.0, False, None),
        "printed_rtol": ("float", 0.0, False, None),
        "stiffness_rtol": ("float", 0.0, False, None),
        "eigenvalue_noise": ("float", 0.0, True, None),
    },
    "gridpoints": {
        "cond_warn": ("float", 1.0, True, None),
        "cond_fail": ("float", 1.0, True, None),
    },
    "modelset": {
        "mac_match": ("float", 0.0, False, 1.0),
        "repeated_rtol": ("float", 0.0, True, None),
        "subspace_angle_deg": ("float", 0.0, False, 90.0),
        "twang_ratio": ("float", 1.0, True, None),
        "residual_warn": ("float", 0.0, False, None),
        "random_states": ("int", 0, True, None),
        "seed": ("int", 0, True, None),
        "energy_retention": ("float", 0.0, False, 1.0),
        "event_leaving_share": ("float", 0.0, False, 1.0),
        "unexplained_share": ("float", 0.0, True, 1.0),
        "dispersion_outlier_sigma": ("float", 0.0, False, None),
    },
    "factors": {
        "tau_factor": ("float", 0.0, False, None),
        "orthonormality_tau": ("float", 0.0, False, None),
        "unit_circle_eps": ("float", 0.0, False, None),
        "residual_tau": ("float", 0.0, False, None),
        "cond_x_warn": ("float", 1.0, True, None),
    },
}
_TOP = ("version", *_RULES, "severity")
_VERSION = 1


@dataclasses.dataclass(frozen=True)
class CheckConfig:
    """Validated thresholds.

    Attributes
    ----------
    modes, gridpoints, modelset, factors : mapping of str to float or int
        The sections of ``schemas/check-config.yaml`` (read-only).
    severity : mapping of str to str
        ``{code: "error" | "warning" | "info" | "off"}`` overrides.
    source : str
        Where the non-default values came from (``"defaults"`` or the user file).
    """

    modes: Mapping
    gridpoints: Mapping
    modelset: Mapping
    factors: Mapping
    severity: Mapping
    source: str = "defaults"

    def __reduce__(self):
        # Picklable (a dispersed check's tasks carry it to worker processes): the read-only
        # sections travel as dicts and are made read-only again.
        parts = (self.modes, self.gridpoints, self.modelset, self.factors, self.severity)
        return _rebuild, (*map(dict, parts), self.source)

    def factor_thresholds(self) -> dict[str, float]:
        """The thresholds in the form :meth:`lsqi_prep.gsvd.FactorChecks.findings` takes."""
        th = dict(self.factors)
        th["cond_a_warn"] = self.gridpoints["cond_warn"]
        th["cond_a_fail"] = self.gridpoints["cond_fail"]
        return th


def default_config_path() -> Path:
    """``check-config.yaml``: in the installed package's ``schemas/``, else the source tree's."""
    here = Path(__file__).resolve().parent
    for cand in (
        here.parent / "schemas" / "check-config.yaml",
        here.parents[1] / "schemas" / "check-config.yaml",
    ):
        if cand.is_file():
            return cand
    raise FileNotFoundError(
        "schemas/check-config.yaml not found next to the package or in the source tree"
    )


def _value(section: str, key: str, v, lines, name: str):
    kind, lo, lo_incl, hi = _RULES[section][key]
    line = line_of(lines, (section, key))
    where = f"{section}.{key}"
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise ManifestError(f"{where}: expected a number, found {v!r}", path=name, line=line)
    if kind == "int" and not (isinstance(v, int) or float(v).is_integer()):
        raise ManifestError(f"{where}: expected an integer, found {v!r}", path=name, line=line)
    if not math.isfinite(v):
        raise ManifestError(f"{where}: expected a finite number, found {v!r}", path=name, line=line)
    if (v < lo) if lo_incl else (v <= lo):
        rel = ">=" if lo_incl else ">"
        raise ManifestError(
            f"{where}: expected a value {rel} {lo}, found {v!r}", path=name, line=line
        )
    if hi is not None and v > hi:
        raise ManifestError(f"{where}: expected a value <= {hi}, found {v!r}", path=name, line=line)
    return int(v) if kind == "int" else float(v)


def _parse(data, lines, name: str, *, complete: bool) -> dict:
    """Validated ``{section: {key: value}}`` of one file; ``complete`` demands every key."""
    data = require_mapping(data, (), lines, name=name)
    check_keys(data, _TOP, (), lines, name=name, required=_TOP if complete else ())
    version = data.get("version", _VERSION)
    if version != _VERSION:
        raise ManifestError(
            f"version: expected {_VERSION}, found {version!r}",
            path=name,
            line=line_of(lines, ("version",)),
        )
    out: dict = {}
    for section, rules in _RULES.items():
        if section not in data:
            continue
        sec = require_mapping(data[section], (section,), lines, name=name)
        check_keys(sec, rules, (section,), lines, name=name, required=rules if complete else ())
        out[section] = {k: _value(section, k, v, lines, name) for k, v in sec.items()}
    sev = require_mapping(data.get("severity"), ("severity",), lines, name=name)
    for code, level in sev.items():
        line = line_of(lines, ("severity", code))
        if code not in CODES:
            raise ManifestError(
                f"severity: unknown code {code!r}; expected codes as listed "
                "in schemas/check-codes.md",
                path=name,
                line=line,
            )
        if level not in (*SEVERITIES, "off"):
            raise ManifestError(
                f"severity.{code}: expected one of {[*SEVERITIES, 'off']}, found {level!r}",
                path=name,
                line=line,
            )
    out["severity"] = dict(sev)
    return out


def _rebuild(modes, gridpoints, modelset, factors, severity, source) -> CheckConfig:
    parts = (modes, gridpoints, modelset, factors, severity)
    return CheckConfig(*map(MappingProxyType, parts), source=source)


def load_config(source: str | os.PathLike | None = None) -> CheckConfig:
    """The defaults of ``schemas/check-config.yaml``, overlaid with ``source`` if given.

    Parameters
    ----------
    source : path or YAML text, optional
        A user configuration with any subset of the schema's keys.

    Raises
    ------
    ManifestError
        Unknown or duplicate key, wrong type or range (naming the file and line), or
        ``gridpoints.cond_warn > gridpoints.cond_fail``.
    """
    path = default_config_path()
    data, lines = load_yaml(path, name=str(path))
    merged = _parse(data, lines, str(path), complete=True)
    origin = "defaults"
    if source is not None:
        name = "<config>" if isinstance(source, str) and "\n" in source else str(source)
        data, lines = load_yaml(source, name=name)
        user = _parse(data, lines, name, complete=False)
        for section, values in user.items():
            merged[section].update(values)
        origin = name
        if merged["gridpoints"]["cond_warn"] > merged["gridpoints"]["cond_fail"]:
            raise ManifestError(
                f"gridpoints: expected cond_warn <= cond_fail, found "
                f"{merged['gridpoints']['cond_warn']:g} > {merged['gridpoints']['cond_fail']:g}",
                path=name,
                line=line_of(lines, ("gridpoints",)),
            )
    return CheckConfig(**{k: MappingProxyType(v) for k, v in merged.items()}, source=origin)
