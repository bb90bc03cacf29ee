"""odinc.compiler.build: the file boundary of the compiler, mission → records: the SI
vehicle model, the thruster layout, plausibility notes, the survey's bulb and camera, the
legs' records, the bounds of derived legs, and the durations written back.

Oracles: the preset tables (odinc.mission.presets), spec 3.2's words for odin8 (below,
independently of odinc.model.thrusters), and closed forms (m·g with g = 9.80665 m/s²).
"""

from __future__ import annotations

import math
import sys
from dataclasses import replace

import numpy as np
import pytest
from conftest import MM, mission

import odinc.compiler.survey
from odinc.compiler.build import (
    derived_leg_problems,
    leg_record,
    mission_record,
    model_warnings,
    survey_setup,
    thruster_layout,
    vehicle_model,
    with_durations,
)
from odinc.errors import MissionError
from odinc.mission.presets import ODIN
from odinc.mission.schema import ThrustersSpec
from odinc.model.bulb import ODIN_RADIUS_M

NAMES = ("H1", "H2", "H3", "H4", "V1", "V2", "V3", "V4")
G = 9.80665
HOLD = [{"kind": "hold", "duration_s": 1}]


def spec_odin8(**failed) -> tuple[list[dict], np.ndarray]:
    """odin8 from spec 3.2's words as ``units``, and its thrust control matrix: mounts at
    azimuths 45°, 135°, 225°, 315° (H1–H4, then V1–V4 again), radius 0.40 m, z = 0; H_i
    push along the tangent (−sin a, cos a, 0), V_i along +z; a column is (d, p × d)."""
    units, columns = [], []
    for i, name in enumerate(NAMES):
        a = math.radians(45.0 + 90.0 * (i % 4))
        p = np.array([0.40 * math.cos(a), 0.40 * math.sin(a), 0.0])
        d = np.array([0.0, 0.0, 1.0]) if name.startswith("V") else np.array([-math.sin(a), math.cos(a), 0.0])
        units.append({"name": name, "position_m": p.tolist(), "direction": d.tolist(), "failed": failed.get(name, False),
                      "curve": {"voltage_v": [-5.0, -0.4, 0.4, 5.0], "thrust_n": [-40.0, 0.0, 0.0, 55.0]}})
        columns.append(np.concatenate([d, np.cross(p, d)]))
    return units, np.array(columns).T


def test_thruster_layout_from_the_mission():
    units, matrix = spec_odin8(H2=True)
    layout = thruster_layout(mission(HOLD, thrusters={"units": units, "failed": ["V3"]}))
    assert layout.names == NAMES and layout.failed.tolist() == [n in ("H2", "V3") for n in NAMES]
    assert np.allclose(layout.thrust_matrix, matrix, atol=1e-12)
    preset = thruster_layout(mission(HOLD, thrusters={"preset": "odin8", "failed": ["H1"]}))
    assert np.allclose(preset.thrust_matrix, matrix, atol=1e-12)
    assert preset.failed.tolist() == [n == "H1" for n in NAMES]


def test_a_layout_the_kernel_refuses_is_a_mission_error_at_thrusters():
    """The schema refuses these first; built without it, the kernel's ValueError is told
    at ``thrusters`` (the last line of defence)."""
    m = mission(HOLD)
    for spec, text in ((ThrustersSpec.model_construct(preset=None, units=None), "give a preset or a list"),
                       (ThrustersSpec.model_construct(preset="odin8", units=None, failed=["H9"]),
                        r"failed thrusters \['H9'\] are not in the layout")):
        with pytest.raises(MissionError, match=text) as info:
            thruster_layout(m.model_copy(update={"thrusters": spec}))
        assert [p.path for p in info.value.problems] == [("thrusters",)]


def test_the_vehicle_model_is_the_preset_with_its_overrides():
    model = vehicle_model(mission(HOLD))
    for key, value in ODIN.items():
        np.testing.assert_array_equal(getattr(model, key), value, err_msg=key)
    assert model.restoring
    heavy = vehicle_model(mission(HOLD, vehicle={"preset": "odin", "mass_kg": 150}, restoring="ignore"))
    assert heavy.mass_kg == 150 and heavy.weight_n == ODIN["weight_n"] and not heavy.restoring


def test_plausibility_notes_at_five_percent():
    """ODIN: W = 1214.5 N against m·g = 123.8 kg · 9.80665 m/s² = 1214.06 N, and 1.3 N of net
    buoyancy: nothing to say. A weight (with the buoyancy equal to it) 4.9 % above m·g
    passes, 5.1 % does not; a net buoyancy over 5 % of the weight is noted with its sign."""
    assert model_warnings(mission(HOLD), vehicle_model(mission(HOLD))) == []
    mg = ODIN["mass_kg"] * G
    for factor, notes in ((1.049, 0), (1.051, 1)):
        w = factor * mg
        m = mission(HOLD, vehicle={"preset": "odin", "weight_n": w, "buoyancy_n": w})
        got = model_warnings(m, vehicle_model(m))
        assert len(got) == notes
    assert got == [(f"vehicle.weight_n = {w:g} N differs by more than 5 % from mass_kg · g = {mg:.1f} N; "
                   "override both together")]
    m = mission(HOLD, vehicle={"preset": "odin", "buoyancy_n": 1300})
    assert model_warnings(m, vehicle_model(m)) == [
        "net buoyancy +85.5 N is over 5 % of the weight: check weight_n/buoyancy_n"]


def test_the_survey_setup_and_its_defaults():
    """No bulb: no setup. The pool bulb: the default margin 0.1 m, a minimum depth of
    ODIN's radius plus the margin, cells of r/10 = 0.05 m, the default camera."""
    assert survey_setup(mission(HOLD)) is None
    setup = survey_setup(mission(HOLD, bulb="pool_scale"))
    assert setup.clearance_margin_m == 0.1
    assert setup.min_depth_m == pytest.approx(ODIN_RADIUS_M + 0.1, abs=1e-15)
    assert setup.sample_spacing_m == pytest.approx(0.05, abs=1e-15)
    np.testing.assert_array_equal(setup.camera.direction_body, [1.0, 0.0, 0.0])
    with pytest.raises(MissionError) as info:
        survey_setup(mission(HOLD, camera={}))
    assert info.value.problems[0].path == ("camera",)


def test_a_camera_without_a_bulb_is_kept_for_later():
    spec = mission_record(mission([{"kind": "hold", "duration_s": 1}], camera={}))
    assert spec.survey is None and spec.survey_problem.path == ("camera",)


def test_leg_records_hold_tuples_and_their_members_records():
    m = mission([{"kind": "sequence", "legs": [{"kind": "translate", "delta_m": [1, 2, 3], "duration_s": 5},
                                               {"kind": "hold", "duration_s": 1}]}])
    record = leg_record(m.legs[0])
    assert record.legs == (leg_record(m.legs[0].legs[0]), leg_record(m.legs[0].legs[1]))
    assert record.legs[0].delta_m == (1.0, 2.0, 3.0) and isinstance(record.legs, tuple)


def test_geometric_records_are_created_for_the_first_geometric_leg(monkeypatch):
    """A mission of motion legs does not import odinc.compiler.survey.geometric (its record
    classes); the first geometric leg does (the module is put back as it was after)."""
    monkeypatch.delitem(sys.modules, "odinc.compiler.survey.geometric")
    monkeypatch.delattr(odinc.compiler.survey, "geometric", raising=False)
    mission_record(mission(HOLD))
    assert "odinc.compiler.survey.geometric" not in sys.modules
    record = mission_record(mission([{"kind": "front-arc"}], bulb="pool_scale")).legs[0]
    assert "odinc.compiler.survey.geometric" in sys.modules
    assert type(record) is sys.modules["odinc.compiler.survey.geometric"].FrontArcLeg


def test_derived_legs_are_held_to_the_formats_bounds():
    """``(location in the leg, message)`` from the leg's own model: too fast (the whole
    leg, ``()``), a delta over 10 km, a duration over a day; in a sequence the first member
    out of bounds answers."""
    translate, sequence = mission_record(mission([
        {"kind": "translate", "delta_m": [1, 0, 0], "duration_s": 10},
        {"kind": "sequence", "legs": [{"kind": "hold", "duration_s": 1},
                                      {"kind": "translate", "delta_m": [1, 0, 0], "duration_s": 10}]}])).legs
    assert derived_leg_problems(translate) == [] and derived_leg_problems(sequence) == []
    assert derived_leg_problems(replace(translate, delta_m=(200.0, 0.0, 0.0))) == [(
        (), ("200 m in 10 s is 20 m/s on average; at most 10 m/s is physically sensible: make duration_s "
            "at least 20 s"))]
    assert derived_leg_problems(replace(translate, delta_m=(2e4, 0.0, 0.0), duration_s=1e4)) == [
        (("delta_m", 0), "20000.0 is out of range: must be <= 10000.0")]
    day = [(("duration_s",), "1000000.0 is out of range: must be <= 86400.0")]
    hold, last = sequence.legs
    both = replace(sequence, legs=(replace(hold, duration_s=1e6), replace(last, delta_m=(200.0, 0.0, 0.0))))
    assert derived_leg_problems(both) == day
    with pytest.raises(TypeError, match="not a leg kind: 'spin'"):
        derived_leg_problems(replace(translate, kind="spin"))


def test_durations_written_back_into_the_mission():
    legs = [{"kind": "translate", "delta_m": [1, 0, 0], "duration_s": "auto"},
            {"kind": "sequence", "legs": [{"kind": "hold", "duration_s": 1},
                                          {"kind": "translate", "delta_m": [1, 0, 0], "duration_s": "auto"}]}]
    m = mission(legs)
    out = with_durations(m, {("legs", 0): 3, ("legs", 1, "legs", 1): 4.5})
    assert out.legs[0].duration_s == 3.0 and out.legs[1].legs[1].duration_s == 4.5
    assert out.legs[1].legs[0] == m.legs[1].legs[0]
    assert m.legs[0].duration_s == "auto" and m.legs[1].legs[1].duration_s == "auto"  # a copy


def test_a_plan_that_rises_above_the_free_surface_is_noted():
    """The earth frame's origin is on the free surface, z down (spec 1). A 3 m climb from
    1 m down (a sign slip for "3 m down") passed check, compile and simulate without a word
    (found by an attack): the plan's centre ends at z = 1 − 3 = −2 m, 2 m out of the water,
    where the model (buoyancy, added mass, drag) does not hold. A plan that stays at the
    surface (z = 0, the default start), goes down, or rises to within 1 cm of it says
    nothing."""
    from odinc.compiler.build import SURFACE_TOLERANCE_M, surface_warnings
    from odinc.compiler.pipeline import compile_mission

    up = [{"kind": "translate", "delta_m": [0, 0, -3], "duration_s": 20}]
    compiled = compile_mission(mission(up, start={"position_m": [0, 0, 1]}))
    expected = ("the plan rises 2 m above the free surface (z = -2 m at t = 20 s; z is down "
                "from the surface): the model holds only under water")
    assert surface_warnings(compiled.plan) == [expected]
    assert compiled.warnings[-1] == surface_warnings(compiled.plan)[0]
    assert SURFACE_TOLERANCE_M == 0.01
    for start_z, delta_z in ((1.0, -1.005), (0.0, 0.0), (0.0, 2.0)):
        legs = [{"kind": "translate", "delta_m": [1, 0, delta_z], "duration_s": 20}]
        plan = compile_mission(mission(legs, start={"position_m": [0, 0, start_z]})).plan
        assert surface_warnings(plan) == []


def test_a_flight_that_rises_above_the_free_surface_is_noted():
    """A hold 2 m down in an upward current of 0.5 m/s, started at rest in the water: the
    current is a moving frame, so the flight over the ground is the still-water flight
    carried up with it, z(t) = z_still(t) − 0.5 t, and leaves the water after about 4 s;
    the note names the highest flown point (the flight's end). In still water (the hold's
    open-loop schedule strays a few cm from 2 m down) it says nothing."""
    from odinc.compiler.pipeline import compile_mission
    from odinc.flight.fly import Perturbation, fly

    compiled = compile_mission(mission([{"kind": "hold", "duration_s": 20}],
                                       start={"position_m": [0, 0, 2]}))
    still = fly(compiled, "pwc", Perturbation())
    assert not any("free surface" in n for n in still.notes)
    carried = fly(compiled, "pwc", Perturbation(current_earth_m_s=(0.0, 0.0, -0.5)))
    (note,) = [n for n in carried.notes if "free surface" in n]
    i = int(np.argmin(carried.simulated[2]))
    z_min, t_min = float(carried.simulated[2, i]), float(carried.t_s[i])
    assert t_min == carried.t_s[-1]
    np.testing.assert_allclose(carried.simulated[2], still.simulated[2] - 0.5 * still.t_s,
                               atol=1e-6 * MM)
    assert note == (f"the flight rises {-z_min:.3g} m above the free surface (z = {z_min:.3g} m "
                    f"at t = {t_min:.4g} s): the model flew it as if under water")


def test_keys_that_nothing_reads_get_a_warning():
    """The shooting fit's keys under ``method: impulse`` and ``thrusters.margin`` without an
    ``auto`` leg were accepted without a word (found by an attack): a warning each, naming
    the keys; the defaults (not given) and keys that are read get none."""
    from odinc.compiler.build import idle_key_warnings

    leg = [{"kind": "translate", "delta_m": [1, 0, 0], "duration_s": 10}]
    idle = mission(leg, discretise={"max_plateau_s": 0.5, "track_path": False},
                   thrusters={"preset": "odin8", "margin": 0.5})
    assert idle_key_warnings(idle) == [
        ("discretise.max_plateau_s, discretise.track_path: read by the shooting fit only; with "
        "method impulse they do nothing"),
        ("thrusters.margin bounds the durations of duration_s: auto legs only, and this "
        "mission has none: it does nothing")]
    assert idle_key_warnings(mission(leg)) == []  # impulse, nothing given
    read = mission([{**leg[0], "duration_s": "auto"}], thrusters={"preset": "odin8", "margin": 0.5},
                   discretise={"method": "shooting", "max_plateau_s": 0.5})
    assert idle_key_warnings(read) == []
    replan = mission(leg, thrusters={"preset": "odin8", "margin": 0.5, "failed": ["H1"]},
                     lost_dof="replan")
    assert idle_key_warnings(replan) == []
