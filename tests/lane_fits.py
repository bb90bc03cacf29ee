"""The shooting fits of the shipped missions that take seconds each and that several test
modules read, as one function (:func:`compute`) for the test process and for the process of
their own that computes them beside the tests (``python tests/lane_fits.py DIRECTORY``:
tests/conftest.py, :func:`conftest.lane_fit`).

A fit is named by a key: ``("compiled", PATH, METHOD)`` is the mission file at PATH (from
the repository root) compiled with coverage and ``discretise.method: METHOD``;
``("refined", PATH, MODE)`` the shooting fit of its Eq. 18 schedule in ramp mode MODE with
the leg ends alone (``max_plateau_s`` None, no tracking pass), what
tests/paper/test_shooting.py's ``refined`` checks.
"""

from __future__ import annotations

import functools
import os
import pickle
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

#: The fits computed beside the tests, in the order the test modules first read them
#: (tests/paper/test_shooting.py's refined fits, then the compiled mission that
#: test_shooting, test_tracking, test_thruster_chain and others fly).
LANE_FITS = (
    ("refined", "missions/bulb/full-survey.yaml", "insert"),
    ("refined", "missions/bulb/full-survey.yaml", "centred"),
    ("compiled", "missions/bulb/full-survey.yaml", "shooting"),
)


def compute(key: tuple, impulse=None):
    """The fit named ``key``: a CompiledMission (``compiled``) or a ShootingResult
    (``refined``); ``impulse(path)`` gives the Eq. 18 compile a refined fit starts from
    (:func:`impulse_compiled` by default; the test modules pass their cached one)."""
    from odinc.compiler.pipeline import compile_mission
    from odinc.mission.load import load_mission

    kind, path, how = key
    mission = load_mission(ROOT / path).mission
    if kind == "compiled":
        return compile_mission(mission.with_discretise(method=how))
    if kind != "refined":
        raise ValueError(f"lane_fits: no fit of kind {kind!r}")
    from odinc.compiler.schedule.plateaus import discretise
    from odinc.compiler.shooting.fit import refine_schedule

    c = (impulse or impulse_compiled)(path)
    schedule = c.schedule
    if how != schedule.mode:
        schedule = discretise(c.model, c.plan, schedule.ramp_s, how)
    return refine_schedule(c.model, c.plan, schedule, track=False)


@functools.cache
def impulse_compiled(path: str, mode: str | None = None):
    """A shipped mission compiled with its Eq. 18 schedule (``method: impulse``), in its
    own ramp mode or ``mode``, without coverage; once per process (both refined fits start
    from it)."""
    from odinc.compiler.pipeline import compile_mission
    from odinc.mission.load import load_mission

    m = load_mission(ROOT / path).mission
    update = {"method": "impulse", **({} if mode is None else {"ramp_mode": mode})}
    return compile_mission(m.with_discretise(**update), coverage=False)


def file_of(directory: Path, key: tuple) -> Path:
    """Where the process writes the fit ``key`` (one of :data:`LANE_FITS`)."""
    return directory / f"fit-{LANE_FITS.index(key)}.pickle"


def main(directory: Path) -> None:
    """Every fit of :data:`LANE_FITS`, in order, each pickled into ``directory`` as soon as
    it is computed (written whole, then renamed: a reader never sees half a file)."""
    for key in LANE_FITS:
        target = file_of(directory, key)
        part = target.with_suffix(".part")
        part.write_bytes(pickle.dumps(compute(key), protocol=pickle.HIGHEST_PROTOCOL))
        os.replace(part, target)


if __name__ == "__main__":
    main(Path(sys.argv[1]))
