"""The stages in order, as pure functions: mission → model → plan → controls → schedule.

No I/O here: :func:`compile_mission` takes a validated mission and returns every
intermediate product in a :class:`CompiledMission`; the CLI writes and prints them.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from .dynamics import VehicleModel
from .errors import MissionError, Problem
from .mission import MAX_DURATION_S, Mission
from .planning import Plan, plan_mission
from .schedule import Schedule, discretise

if TYPE_CHECKING:
    from .survey import SurveyReport

STANDARD_GRAVITY_M_S2 = 9.80665


def vehicle_model(mission: Mission) -> VehicleModel:
    """The SI vehicle model of a mission (preset with overrides; spec 3.1)."""
    v = mission.vehicle.resolved()
    return VehicleModel(
        mass_kg=v["mass_kg"],
        added_mass_kg=v["added_mass_kg"],
        inertia_kg_m2=v["inertia_kg_m2"],
        added_inertia_kg_m2=v["added_inertia_kg_m2"],
        drag=v["drag"],
        weight_n=v["weight_n"],
        buoyancy_n=v["buoyancy_n"],
        cg_m=v["cg_m"],
        cb_m=v["cb_m"],
        restoring=mission.restoring == "compensate",
    )


def model_warnings(mission: Mission, model: VehicleModel) -> list[str]:
    """Plausibility notes on a valid model that a user may want to hear about."""
    notes = []
    expected = float(model.mass_kg) * STANDARD_GRAVITY_M_S2
    if abs(float(model.weight_n) - expected) > 0.05 * expected:
        notes.append(
            f"vehicle.weight_n = {float(model.weight_n):g} N differs by more than 5 % from "
            f"mass_kg · g = {expected:.1f} N; override both together"
        )
    net = float(model.buoyancy_n - model.weight_n)
    if abs(net) > 0.05 * float(model.weight_n):
        notes.append(f"net buoyancy {net:+.1f} N is over 5 % of the weight: check weight_n/buoyancy_n")
    return notes


@dataclass(frozen=True, eq=False)
class CompiledMission:
    """Everything odinc derives from a mission.

    Attributes
    ----------
    mission : Mission
    model : VehicleModel
    plan : Plan
    schedule : Schedule
    warnings : tuple of str
    survey : odinc.survey.SurveyReport or None
        Clearance and camera coverage around the mission's ``bulb:`` (None without one).
    """

    mission: Mission
    model: VehicleModel
    plan: Plan
    schedule: Schedule
    warnings: tuple
    survey: SurveyReport | None = None

    @property
    def breakpoints_s(self) -> np.ndarray:
        """Plan-time breakpoints of the schedule (plateau boundaries), (P + 1,)."""
        p = self.schedule.plateaus
        return np.array([p[0].t0_s] + [q.t1_s for q in p])


def compile_mission(mission: Mission) -> CompiledMission:
    """Plan, control and discretise a validated mission (Algorithm 1, steps 2–4).

    Raises
    ------
    odinc.errors.MissionError
        When the legs are inconsistent in sequence (with the field path of the leg), or
        the planned path comes closer to the mission's bulb than its clearance margin.
    """
    model = vehicle_model(mission)
    plan = plan_mission(mission)
    if plan.duration_s > MAX_DURATION_S:  # geometric legs are only sized once expanded
        raise MissionError(Problem(("legs",), f"the expanded legs last {plan.duration_s:g} s in all; "
                                   f"a mission may last at most {MAX_DURATION_S:g} s (one day): "
                                   "split it into several missions"))
    survey = None
    if mission.bulb is not None or mission.camera is not None:
        from .survey import survey_report  # only surveys need the geometry kernel

        survey = survey_report(mission, plan)  # clearance first: a path through the bulb is invalid
    schedule = discretise(model, plan, mission.discretise.ramp_s, mission.discretise.ramp_mode)
    return CompiledMission(mission, model, plan, schedule, tuple(model_warnings(mission, model)),
                           survey=survey)
