"""The public way into odinc for a program: load, compile and fly a mission.

Each name is a re-export of the function or result type of the stage that owns it
(docs/design/layout.md); the stages are imported on first use, so ``import odinc.api`` is
cheap.

Examples
--------
A mission from its text (or :func:`load_mission` from its file), compiled:

>>> from odinc.api import compile_mission, fly, fly_monte_carlo, parse_mission_text
>>> text = b'''
... odinc: 1
... vehicle: {preset: odin, mass_kg: 126.0}
... restoring: ignore
... profile: cubic
... discretise: {method: impulse}
... legs:
...   - {kind: translate, delta_m: [5, 0, 0], duration_s: 30}
... '''
>>> loaded = parse_mission_text(text, "surge.yaml", "surge")
>>> compiled = compile_mission(loaded.mission)
>>> compiled.schedule.t_s.size, round(float(compiled.schedule.plateaus[0].wrench[0]), 2)
(6, 9.98)

The knots and the first plateau of the paper's Table 2 (the Eq. 18 impulse means). Flown
on that piecewise-constant schedule, the vehicle ends this far from the planned end, mm:

>>> flight = fly(compiled, "pwc")
>>> round(flight.final_position_error_m * 1000)
353

The default ``method: shooting`` splits plateaus longer than ``max_plateau_s`` (2 s), starts
each part from the mean of σ over its own interval and fits them so that the flight
reaches the leg's end at rest (within 1e-6 m here); on the plan's clock it stays within
69 mm of the plan, and the final ramp to zero then lets it drift 7.4 mm:

>>> shot = compile_mission(parse_mission_text(text.replace(b"impulse", b"shooting"),
...                                           "surge.yaml", "surge").mission)
>>> shot.schedule.t_s.size, round(float(shot.schedule.plateaus[0].wrench[0]), 2)
(26, 5.62)
>>> flown = fly(shot, "pwc")
>>> flown.comparison.leg_ends[0].position_error_m < 1e-6
True
>>> tracking = flown.comparison.tracking
>>> round(tracking.mapped_position_error_m * 1000), round(flown.final_position_error_m * 1000, 1)
(69, 7.4)

The Eq. 18 schedule again, with 20 % more drag than the model, and a few randomly perturbed
vehicles:

>>> from odinc.api import MonteCarloSpread, Perturbation
>>> round(fly(compiled, "pwc", Perturbation(drag_scale=1.2)).final_position_error_m * 1000)
108
>>> spread = fly_monte_carlo(compiled, "pwc", runs=4, seed=1, spread=MonteCarloSpread())
>>> spread.final_position_error_m.shape
(4,)

What goes wrong is one of odinc's error types: a file that is not a valid mission is a
:class:`MissionError` whose problems are located in it (the CLI's exit 2); a valid mission
the vehicle cannot fly is an :class:`InfeasibleError` (exit 1). Both are
:class:`OdincError`:

>>> from odinc.api import InfeasibleError, MissionError, OdincError
>>> try:
...     parse_mission_text(text.replace(b"duration_s: 30", b"duraton_s: 30"), "surge.yaml", "surge")
... except MissionError as exc:
...     print(isinstance(exc, OdincError), str(exc.problems[1]).split(": did you")[0])
True surge.yaml:8:43: legs[0].duraton_s: unknown key 'duraton_s'

The stages' records are exported too: the compiled plan and schedule are a
:class:`Plan` and a :class:`Schedule`:

>>> from odinc.api import Plan, Schedule
>>> isinstance(compiled.plan, Plan), isinstance(compiled.schedule, Schedule)
(True, True)

Every default, limit and tuning constant, with the reason for its value, one table per
layer (the mission file, the integrator, the compiler's schedule and shooting fit), by
dotted name as in python-control's ``config.defaults``:

>>> from odinc.api import defaults
>>> table = defaults()
>>> table["mission.discretise.ramp_s"].value, table["integrate.defaults.DEFAULT_TOLERANCE"].value
(0.9, 3e-08)
>>> print(defaults("compiler.shooting.tracking.TRACKING_ENOUGH_M"))
compiler.shooting.tracking.TRACKING_ENOUGH_M = 0.01
    A leg whose checkpoints are all within this of the planned path (m) is left as it is.
>>> len(defaults("mission.")) > 30 and all(d.reason for d in defaults("compiler.").values())
True
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from odinc._defaults import Defaults
    from odinc.compiler.pipeline import CompiledMission, compile_mission
    from odinc.compiler.plan.flows import Plan
    from odinc.compiler.schedule.plateaus import Schedule
    from odinc.errors import InfeasibleError, MissionError, OdincError
    from odinc.flight.fly import Flight, Perturbation, fly
    from odinc.flight.montecarlo import MonteCarloFlight, MonteCarloSpread, fly_monte_carlo
    from odinc.mission.load import LoadedMission, load_mission, parse_mission_text

__all__ = [
    "CompiledMission",
    "Flight",
    "InfeasibleError",
    "LoadedMission",
    "MissionError",
    "MonteCarloFlight",
    "MonteCarloSpread",
    "OdincError",
    "Perturbation",
    "Plan",
    "Schedule",
    "compile_mission",
    "defaults",
    "fly",
    "fly_monte_carlo",
    "load_mission",
    "parse_mission_text",
]

#: Where each name lives: the stage's module, imported when the name is first used.
_HOME = {
    "OdincError": "odinc.errors",
    "MissionError": "odinc.errors",
    "InfeasibleError": "odinc.errors",
    "defaults": "odinc.api",  # every layer's table: defined here
    "LoadedMission": "odinc.mission.load",
    "load_mission": "odinc.mission.load",
    "parse_mission_text": "odinc.mission.load",
    "CompiledMission": "odinc.compiler.pipeline",
    "Plan": "odinc.compiler.plan.flows",
    "Schedule": "odinc.compiler.schedule.plateaus",
    "compile_mission": "odinc.compiler.pipeline",
    "Flight": "odinc.flight.fly",
    "Perturbation": "odinc.flight.fly",
    "fly": "odinc.flight.fly",
    "MonteCarloFlight": "odinc.flight.montecarlo",
    "MonteCarloSpread": "odinc.flight.montecarlo",
    "fly_monte_carlo": "odinc.flight.montecarlo",
}


def defaults(prefix: str = "") -> Defaults:
    """The defaults of every layer whose name starts with ``prefix``: the mission file's
    section keys with a fixed default and its limits (``mission.``; not the legs' own keys,
    which docs/mission-format.md and ``odinc schema`` give, nor the values of a vehicle
    preset or those derived from other keys: :mod:`odinc.mission.defaults`), the
    integrator's (``integrate.``), the schedule's and the shooting fit's constants
    (``compiler.``). Each is a :class:`~odinc._defaults.Default`
    (name, value, reason); ``print`` the result for the readable table. The values are
    the ones the code uses: each is read from the module that uses it."""
    from odinc._defaults import Defaults
    from odinc.compiler.defaults import compiler_defaults
    from odinc.integrate.defaults import integrate_defaults
    from odinc.mission.defaults import mission_defaults

    tables = {**mission_defaults(), **integrate_defaults(), **compiler_defaults()}
    return Defaults(d for name, d in tables.items() if name.startswith(prefix))


def __getattr__(name: str) -> object:
    home = _HOME.get(name)
    if home is None:
        raise AttributeError(f"module 'odinc.api' has no attribute {name!r}")
    value = getattr(importlib.import_module(home), name)
    globals()[name] = value  # later look-ups skip this function
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
