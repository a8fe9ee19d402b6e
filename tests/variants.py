"""Variants of the bundled sample manifests, written to a test's folder with absolute paths."""

from __future__ import annotations

from pathlib import Path

import yaml

SAMPLES = Path(__file__).resolve().parents[1] / "sample_fems"
BOOSTERS = SAMPLES / "boosters"


def variant(tmp: Path, source: Path, name: str = "variant.yaml", **changes) -> Path:
    """``source`` (a sample manifest) with its model paths made absolute and the top-level
    keys in ``changes`` replaced (a value None removes the key)."""
    data = yaml.safe_load(source.read_text())
    for key, value in changes.items():
        if value is None:
            data.pop(key, None)
        else:
            data[key] = value
    for m in data["models"]:
        for key in ("source", "geometry", "eigenvalues"):
            if m.get(key) is not None:
                m[key] = str(source.parent / m[key])
    path = tmp / name
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


def booster_data() -> dict:
    """The strap-on booster set's f06 manifest as data."""
    return yaml.safe_load((BOOSTERS / "manifest.yaml").read_text())
