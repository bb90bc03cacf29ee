"""Mission → records: the SI vehicle model (spec 3.1, the paper's Table 1 with overrides),
the thruster layout (spec 3.2) and plausibility notes on them, and the resolved bulb and
camera of a survey, built from a validated mission. The compiler's stages get these records,
not the mission's pydantic models (docs/design/layout.md).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from odinc.errors import MissionError, Problem
from odinc.mission.presets import THRUSTER_PRESETS
from odinc.mission.schema import Mission
from odinc.model.dynamics import VehicleModel
from odinc.model.thrusters import ThrusterCurve, ThrusterLayout

if TYPE_CHECKING:
    from odinc.compiler.survey.legs import SurveySetup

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


#: Thruster layouts by preset name (spec 3.2); names and builders in odinc.mission.presets.
THRUSTER_LAYOUTS = {name: preset.layout for name, preset in THRUSTER_PRESETS.items()}


def thruster_layout(mission: Mission) -> ThrusterLayout:
    """The mission's thrusters (spec 3.2): the preset's list, or ``units`` in its place,
    with the thrusters named in ``failed:`` and those with ``failed: true`` failed.

    The allocation method and the ``auto`` margin stay in ``mission.thrusters``.

    Raises
    ------
    odinc.errors.MissionError
        At ``thrusters`` (or ``thrusters.units``) if the kernel refuses the layout; the
        schema checks what it can first, so this is a last line of defence.
    """
    spec = mission.thrusters
    where = ("thrusters",) if spec.units is None else ("thrusters", "units")
    try:
        if spec.units is None:
            if spec.preset is None:  # refused by ThrustersSpec: a preset or units
                raise ValueError("thrusters: give a preset or a list of units")
            layout = THRUSTER_LAYOUTS[spec.preset]()
        else:
            units = spec.units
            layout = ThrusterLayout(
                names=tuple(u.name for u in units),
                position_m=np.array([u.position_m for u in units], dtype=float).T,
                direction=np.array([u.direction for u in units], dtype=float).T,
                curves=tuple(ThrusterCurve(np.array(u.curve.voltage_v, dtype=float),
                                           np.array(u.curve.thrust_n, dtype=float)) for u in units),
                failed=np.array([u.failed for u in units], dtype=bool),
            )
        return layout.with_failed(spec.failed) if spec.failed else layout
    except ValueError as exc:
        raise MissionError(Problem(where, str(exc))) from None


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


def survey_setup(mission: Mission) -> SurveySetup | None:
    """The mission's bulb and camera, or None without a ``bulb:`` section.

    Raises
    ------
    MissionError
        A ``camera:`` without a ``bulb:`` (there would be nothing to see).
    """
    from odinc.compiler.survey.legs import SurveySetup  # surveys only: not at start-up
    from odinc.model.bulb import ODIN_RADIUS_M
    from odinc.model.camera import Camera

    if mission.bulb is None:
        if mission.camera is not None:
            raise MissionError(Problem(("camera",), "a camera is given but no 'bulb:': coverage is "
                                       "measured on a bulb; add a bulb or remove the camera"))
        return None
    spec = mission.bulb
    bulb = spec.resolved()
    margin = spec.clearance_margin_m
    return SurveySetup(
        bulb=bulb,
        camera=mission.camera.resolved() if mission.camera is not None else Camera(),
        clearance_margin_m=margin,
        min_depth_m=spec.min_depth_m if spec.min_depth_m is not None else ODIN_RADIUS_M + margin,
        sample_spacing_m=spec.spacing_or_default(bulb),
    )
