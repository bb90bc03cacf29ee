"""Shared test helpers: physical units for tolerances and mission builders."""

from __future__ import annotations

from pathlib import Path

import pytest

from odinc.spec.load import load_mission
from odinc.spec.schema import Mission

# Physical units for tolerances (SI inside odinc).
M = 1.0
MM = 1e-3
NEWTON = 1.0
SECOND = 1.0
DEG = 1.0  # tolerances on angles are written in degrees and compared in degrees

ROOT = Path(__file__).resolve().parent.parent
PAPER = ROOT / "missions" / "paper"


def mission(legs, **top) -> Mission:
    """A validated Mission from plain data, ODIN by default.

    The schedule is the Eq. 18 one (``discretise.method: impulse``) unless ``discretise``
    says otherwise: most tests check that stage's numbers; the shooting tests ask for
    ``shooting`` (the file format's default) themselves.
    """
    data = {"odinc": 1, "vehicle": "odin", "legs": legs}
    data.update(top)
    data["discretise"] = {"method": "impulse", **data.get("discretise", {})}
    return Mission.model_validate(data)


@pytest.fixture
def paper():
    """Load a paper mission by stem: ``paper("example1-surge")``."""

    def load(stem: str):
        return load_mission(PAPER / f"{stem}.yaml")

    return load
