"""odinc.compiler.auto.duration: ``duration_s: auto``, the shortest duration for which no
thruster leaves (1 − margin) of its range (the paper's Remark 2), found by bisection.

The oracles: missions compiled with the chosen durations written out (and 0.99 of them),
the closed form of a pure surge, the bisection's own contract, and the texts the user
reads. Tolerances: durations to the module's 0.1 %, wrenches to 1 µN.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from conftest import mission
from hypothesis import given, settings
from hypothesis import strategies as st

from odinc.compiler.auto import duration as auto_duration
from odinc.compiler.build import mission_record, thruster_layout, vehicle_model
from odinc.compiler.pipeline import compile_mission
from odinc.compiler.thrusts.allocation import allocate_bounded, allocate_pinv, wrench_residual
from odinc.errors import InfeasibleError, MissionError
from odinc.model.thrusters import ThrusterCurve, odin8_layout

WRENCH_TOL = 1e-6  # N, and N·m for the moment rows


def surge(duration, **top):
    """A 5 m body surge named ``surge`` of the given duration (a number or ``"auto"``)."""
    return mission([{"kind": "translate", "name": "surge", "delta_m": [5, 0, 0],
                     "duration_s": duration}], **top)


def odin8_units_with(curve: dict) -> list[dict]:
    """odin8's eight thrusters written out as ``units``, each with the curve ``curve``."""
    layout = odin8_layout()
    return [{"name": name, "position_m": layout.position_m[:, i].tolist(),
             "direction": layout.direction[:, i].tolist(), "curve": curve}
            for i, name in enumerate(layout.names)]


def _resolve(m):
    """resolve_auto_durations of a validated mission, as the pipeline calls it."""
    return auto_duration.resolve_auto_durations(mission_record(m), vehicle_model(m), thruster_layout(m))


# --------------------------------------------------------------------------------------
# The chosen durations, on compiled missions
# --------------------------------------------------------------------------------------


def load_fraction(compiled) -> float:
    """Largest |thrust| / its limit in that direction over every sample, from the outputs."""
    th, layout = compiled.thrusts, compiled.layout
    hi, lo = layout.thrust_max_n[:, None], layout.thrust_min_n[:, None]
    f = th.thrust_n
    return float(np.max(np.where(f > 0, f / hi, np.where(f < 0, f / lo, 0.0))))


def test_auto_duration_is_minimal_and_keeps_the_margin():
    """The chosen T keeps every thruster within 90 % of its range (margin 0.1); 0.99 T
    does not. Checked on missions compiled with those durations written out."""
    auto = compile_mission(surge("auto"))
    (chosen,) = auto.auto_durations
    t = chosen.duration_s
    assert chosen.limited_by == "thrusters" and chosen.margin == 0.1
    assert auto.plan.legs[0].duration_s == t and auto.mission.legs[0].duration_s == t
    at_t = compile_mission(surge(t))
    shorter = compile_mission(surge(0.99 * t))
    assert load_fraction(at_t) <= 0.9 + 1e-12 < load_fraction(shorter)
    assert load_fraction(at_t) > 0.9 * (1 - 3e-3)  # not far above the minimum either
    assert np.array_equal(auto.thrusts.thrust_n, at_t.thrusts.thrust_n)


def test_auto_duration_closed_form_for_a_pure_surge():
    """For a body surge σ = X(u)/T² + the hold wrench (Z only for ODIN at level trim), so
    each X plateau scales as (T₀/T)². pinv gives H1–H4 ∓X/(2√2) each; the reverse limit
    40 N binds (both signs of X load two thrusters in reverse), so with margin m the
    shortest T is T₀ · √(max|X_k(T₀)| / (2√2 · (1 − m) · 40 N))."""
    ref = compile_mission(surge(30))
    peak_x = max(abs(p.wrench[0]) for p in ref.schedule.plateaus)
    for margin in (0.0, 0.1, 0.3):
        expected = 30.0 * math.sqrt(peak_x / (2 * math.sqrt(2) * (1 - margin) * 40.0))
        c = compile_mission(surge("auto", thrusters={"preset": "odin8", "margin": margin}))
        got = c.auto_durations[0].duration_s
        assert expected <= got <= expected * 1.001, (margin, expected, got)
        assert load_fraction(c) <= 1 - margin + 1e-12
        assert len(c.thrusts.saturation) == 0


def fits_within(compiled, fraction: float) -> bool:
    """Whether thrusts within ``fraction`` of every range realise the compiled wrench at
    every sample (bounded allocation on the ranges scaled by ``fraction``)."""
    layout = compiled.layout
    box = replace(layout, curves=tuple(ThrusterCurve(c.voltage_v, c.thrust_n * fraction)
                                       for c in layout.curves))
    wrench = compiled.thrusts.wrench
    residual = wrench_residual(box, allocate_bounded(box, wrench), wrench)
    return bool(np.max(np.abs(residual)) <= WRENCH_TOL)


def test_auto_in_a_sequence_with_fixed_legs_and_the_bounded_criterion():
    """Two auto legs in a sequence. Under ``pinv`` the compiled thrusts keep within 90 %;
    under ``bounded`` thrusts within 90 % of the ranges exist for every sample (the
    least-norm bounded allocation compiled may use some of the margin; it never
    saturates). 0.99 of either duration breaks the criterion."""
    legs = [{"kind": "hold", "duration_s": 2},
            {"kind": "sequence", "legs": [
                {"kind": "rotate", "name": "turn", "axis": "yaw", "angle_deg": 180, "duration_s": "auto"},
                {"kind": "twist", "name": "screw", "linear_m": [2, 0, 0.5], "angular_deg": [0, 0, 45],
                 "duration_s": "auto", "profile": "quintic"}]}]
    for allocation in ("pinv", "bounded"):
        c = compile_mission(mission(legs, thrusters={"preset": "odin8", "allocation": allocation}))
        paths = [a.path for a in c.auto_durations]
        assert paths == [("legs", 1, "legs", 0), ("legs", 1, "legs", 1)]
        assert [leg.duration_s for leg in c.plan.legs[1:]] == [a.duration_s for a in c.auto_durations]
        assert len(c.thrusts.saturation) == 0
        if allocation == "pinv":
            assert load_fraction(c) <= 0.9 + 1e-9
        assert fits_within(c, 0.9)
        for a in c.auto_durations:
            fixed = [dict(x) for x in legs[1]["legs"]]
            for member in fixed:
                member["duration_s"] = a.duration_s * 0.99 if member["name"] in a.label else 100
            shorter = compile_mission(mission(fixed, thrusters={"preset": "odin8", "margin": 0.1,
                                                                "allocation": allocation}))
            if allocation == "pinv":
                assert load_fraction(shorter) > 0.9
            else:
                assert not fits_within(shorter, 0.9)
    # the end pose does not depend on the duration: the same as with any fixed duration
    fixed = [legs[0], {"kind": "sequence", "legs": [dict(x, duration_s=50) for x in legs[1]["legs"]]}]
    a, b = (compile_mission(mission(x)).plan.legs[-1].end_pose() for x in (legs, fixed))
    assert np.allclose(a[0], b[0], atol=1e-9) and np.allclose(a[1], b[1], atol=1e-9)


def test_auto_at_the_speed_limit_and_when_nothing_fits():
    strong = odin8_units_with({"voltage_v": [-5, 5], "thrust_n": [-1e5, 1e5]})
    c = compile_mission(mission([{"kind": "translate", "delta_m": [5, 0, 0], "duration_s": "auto"}],
                                thrusters={"units": strong}))
    assert c.auto_durations[0].limited_by == "speed" and c.auto_durations[0].duration_s == 0.5
    weak = odin8_units_with({"voltage_v": [-5, 5], "thrust_n": [-0.2, 0.2]})  # 1.3 N of buoyancy is too much
    with pytest.raises(InfeasibleError, match=r"no duration up to 86400 s") as info:
        compile_mission(mission([{"kind": "translate", "delta_m": [5, 0, 0], "duration_s": "auto"}],
                                thrusters={"units": weak}))
    assert info.value.details[0].path == ("legs", 0, "duration_s")


def test_auto_durations_are_held_to_the_mission_limits():
    """Slow thrusters (±2 µN) make two 'auto' surges of 10 m last more than half a day
    each: the planned mission is refused as longer than a day, at ``legs``; one of them at
    1000 Hz is refused as too many samples."""
    weak = odin8_units_with({"voltage_v": [-5, 5], "thrust_n": [-2e-6, 2e-6]})
    leg = {"kind": "translate", "delta_m": [10, 0, 0], "duration_s": "auto"}
    one = compile_mission(mission([leg], thrusters={"units": weak}, restoring="ignore"))
    assert 43_200 < one.auto_durations[0].duration_s < 86_400
    with pytest.raises(MissionError, match=r"the expanded legs last .* at most 86400 s") as info:
        compile_mission(mission([leg, leg], thrusters={"units": weak}, restoring="ignore"))
    assert info.value.problems[0].path == ("legs",)
    with pytest.raises(MissionError, match=r"thruster samples; at most 1000000") as info:
        compile_mission(mission([leg], thrusters={"units": weak}, restoring="ignore",
                                discretise={"sample_rate_hz": 1000}))
    assert info.value.problems[0].path == ("discretise", "sample_rate_hz")


def test_a_repeated_auto_leg_gets_the_duration_it_gets_alone():
    """Resolved once per distinct leg and start attitude: the copies get the same duration,
    each with its own path and label."""
    there = {"kind": "translate", "delta_m": [2, 0, 0], "duration_s": "auto"}
    back = {"kind": "translate", "name": "back", "delta_m": [-2, 0, 0], "duration_s": "auto"}
    turn = {"kind": "rotate", "axis": "yaw", "angle_deg": 90, "duration_s": "auto"}
    c = compile_mission(mission([there, back, there, turn, there]))
    alone = compile_mission(mission([there])).auto_durations[0]
    turned = compile_mission(mission([{"kind": "rotate", "axis": "yaw", "angle_deg": 90, "duration_s": 9},
                                      there])).auto_durations[0]
    got = c.auto_durations
    assert [a.path for a in got] == [("legs", i) for i in range(5)]
    assert got[0].duration_s == got[2].duration_s == alone.duration_s and got[0].load == alone.load
    assert got[4].duration_s == turned.duration_s  # from the turned attitude: its own
    assert got[1].label.startswith("back") and got[2].label != got[0].label


# --------------------------------------------------------------------------------------
# The search's parts and the texts
# --------------------------------------------------------------------------------------


def test_round_up_never_rounds_below_its_input():
    """Floats just above a four-digit number whose quotient t / q rounds down to it (the
    next float after 9.413 among them) go to the next unit, not an ulp below t."""
    below = []
    for digits4 in (9.413, 1.001, 0.1235, 2.5, 1234.0, 7.777e-4):
        t = digits4
        for _ in range(8):
            t = math.nextafter(t, math.inf)
            r = auto_duration._round_up(t)
            if r < t:
                below.append((t, r))
    assert below == []
    # And one that has four digits already stays, whichever way t / q rounds.
    assert [auto_duration._round_up(t) for t in (0.001, 4.001, 0.1235, 1234.0)] == [
        0.001, 4.001, 0.1235, 1234.0]


def test_round_up_to_four_significant_digits():
    """9.41234 → 9.413, 0.000123456 → 0.0001235, 12345.1 → 12350; a number that has four
    digits already stays."""
    assert [auto_duration._round_up(t) for t in (9.41234, 9.413, 0.000123456, 12345.1, 1.0)] == [
        9.413, 9.413, 0.0001235, 12350.0, 1.0]


@settings(max_examples=60)
@given(st.floats(1e-3, 1e5))
def test_round_up_stays_within_one_unit_of_the_fourth_digit(t):
    """At most one unit q = 10^(⌊log₁₀ t⌋ − 3) above t, never below it, and four
    significant digits."""
    r = auto_duration._round_up(t)
    q = 10.0 ** (math.floor(math.log10(t)) - 3)
    assert t <= r <= t + q * (1 + 1e-9)
    assert float(f"{r:.4g}") == r
    four = float(f"{t:.4g}")  # a number of four digits stays
    assert auto_duration._round_up(four) == four


def test_bisect_brackets_the_threshold_to_the_stated_precision():
    """fits(T) ⇔ T ≥ √2 on [1, 2]: the bracket holds √2, hi ≤ lo (1 + AUTO_REL_TOL)."""
    lo, hi = auto_duration._bisect(lambda t: t >= math.sqrt(2.0), 1.0, 2.0)
    assert lo < math.sqrt(2.0) <= hi <= lo * (1 + auto_duration.AUTO_REL_TOL)


def test_load_is_the_thrust_over_the_limit_in_its_direction():
    """odin8 ranges −40..55 N: 27.5 N is half of 55, −30 N three quarters of −40; a thrust
    in a direction whose limit is 0 N (a forward-only thruster asked to reverse, a
    reverse-only one to push forwards) is an infinite load."""
    thrust = np.zeros((8, 2))
    thrust[0] = [27.5, 0.0]
    thrust[5] = [0.0, -30.0]
    assert auto_duration._load(odin8_layout(), thrust) == (0.75, 5)
    assert auto_duration._load(odin8_layout(), thrust[:, :1]) == (0.5, 0)
    forward = ThrusterCurve(np.array([0.0, 5.0]), np.array([0.0, 55.0]))
    one_way = replace(odin8_layout(), curves=(forward,) * 8)
    assert auto_duration._load(one_way, -thrust) == (math.inf, 0)
    reverse = ThrusterCurve(np.array([-5.0, 0.0]), np.array([-40.0, 0.0]))
    assert auto_duration._load(replace(odin8_layout(), curves=(reverse,) * 8), thrust) == (math.inf, 0)


def test_shrunk_scales_every_range_and_keeps_shared_curves_shared():
    layout = odin8_layout()
    assert auto_duration._shrunk(layout, 0.0) is layout
    box = auto_duration._shrunk(layout, 0.25)
    np.testing.assert_array_equal(box.thrust_max_n, 0.75 * layout.thrust_max_n)
    np.testing.assert_array_equal(box.thrust_min_n, 0.75 * layout.thrust_min_n)
    assert len({id(c) for c in box.curves}) == len({id(c) for c in layout.curves})
    np.testing.assert_array_equal(box.thrust_matrix, layout.thrust_matrix)


def test_with_durations_replaces_top_level_legs_and_sequence_members():
    legs = [{"kind": "hold", "duration_s": 2},
            {"kind": "sequence", "legs": [{"kind": "translate", "delta_m": [1, 0, 0], "duration_s": "auto"},
                                          {"kind": "hold", "duration_s": 1}]}]
    m = mission_record(mission(legs))
    out = auto_duration.with_durations(m, {("legs", 0): 3, ("legs", 1, "legs", 0): 4.5})
    assert out.legs[0].duration_s == 3.0 and out.legs[1].legs[0].duration_s == 4.5
    assert out.legs[1].legs[1] == m.legs[1].legs[1] and m.legs[1].legs[0].duration_s == "auto"


def test_without_auto_legs_the_mission_is_returned_as_it_is():
    m = mission_record(surge(9))
    assert auto_duration.resolve_auto_durations(m, vehicle_model(surge(9)), odin8_layout()) == (m, ())


def test_a_lost_degree_of_freedom_is_refused_at_the_leg_whatever_the_duration():
    """H1 + H3 failed: a surge needs X ≠ Y at any duration, so no search is made; the detail
    names what it needs at its least duration, 0.5 s (10 m/s)."""
    with pytest.raises(InfeasibleError, match=r"X = Y; duration_s: auto cannot help:$") as info:
        _resolve(surge("auto", thrusters={"preset": "odin8", "failed": ["H1", "H3"]}))
    (detail,) = info.value.details
    assert detail.path == ("legs", 0)
    assert detail.message.startswith("surge (legs[0]): it needs X up to ")
    assert detail.message.endswith(" N (at 0.5 s, and at any duration)") and "Y up to" not in detail.message


def test_the_chosen_durations_as_json_and_as_lines():
    """One line per limit: the margin's thruster, the schema's fastest, the shooting fit."""
    _, (chosen,) = _resolve(surge("auto"))
    (entry,) = auto_duration.chosen_durations_json([chosen])
    assert entry == {"field": "legs[0].duration_s", "label": "surge (legs[0])",
                     "duration_s": chosen.duration_s, "margin": 0.1, "limited_by": "thrusters",
                     "thruster": chosen.thruster, "load": round(chosen.load, 6)}
    head = f"legs[0].duration_s: auto = {chosen.duration_s:g} s (surge (legs[0])): "
    load = f"{chosen.thruster} at {chosen.load:.1%} of its range"
    assert auto_duration.chosen_duration_line(entry) == head + load + " (thrusters.margin 0.1)"
    assert auto_duration.chosen_duration_line(dict(entry, limited_by="speed")) == (
        head + "the fastest the schema allows for this leg; " + load)
    assert auto_duration.chosen_duration_line(dict(entry, limited_by="shooting")) == (
        head + "long enough for the shooting fit in the working thrusters' span; " + load)


# --------------------------------------------------------------------------------------
# Under the shooting fit
# --------------------------------------------------------------------------------------


def fitted_plateau_load(compiled) -> float:
    """Largest pinv thrust / its limit in that direction over the fitted schedule's
    plateaus (the criterion's thrusts), from the compiled schedule itself."""
    layout = compiled.layout
    thrust = allocate_pinv(layout, np.stack([p.wrench for p in compiled.schedule.plateaus], axis=1))
    hi, lo = layout.thrust_max_n[:, None], layout.thrust_min_n[:, None]
    return float(np.max(np.where(thrust > 0, thrust / hi, np.where(thrust < 0, thrust / lo, 0.0))))


def test_under_the_shooting_fit_an_auto_leg_keeps_the_margin_on_the_fitted_plateaus():
    """docs/thrusters.md's 5 m surge at its Eq. 18 ``auto`` duration (9.382 s): the fit
    splits its 7.8 s plateau into pieces that follow the Eq. 15 control's rise and fall,
    the largest at 111 % of H1's reverse range, and the compile was refused for saturation.
    Under the fit the leg is lengthened until the fitted plateaus keep the margin
    (``limited_by: "fit"``), and nothing saturates; the Eq. 18 duration stays the floor."""
    eq18 = compile_mission(surge("auto"))
    fitted = compile_mission(surge("auto", discretise={"method": "shooting"}))
    (c,), (e,) = fitted.auto_durations, eq18.auto_durations
    assert e.limited_by == "thrusters" and e.duration_s == 9.382
    assert c.limited_by == "fit" and c.duration_s > e.duration_s
    assert fitted.plan.legs[0].duration_s == c.duration_s == fitted.mission.legs[0].duration_s
    load = fitted_plateau_load(fitted)
    assert load <= 0.9 + 1e-12 and math.isclose(c.load, load, rel_tol=1e-12)
    assert len(fitted.thrusts.saturation) == 0 and load_fraction(fitted) <= 0.9 + 1e-12
    at_eq18 = compile_mission(surge(e.duration_s, discretise={"method": "shooting"}))
    assert fitted_plateau_load(at_eq18) > 1.0  # the case under test: the fit broke the margin
    line = auto_duration.chosen_duration_line(auto_duration.chosen_durations_json((c,))[0])
    assert "lengthened until the shooting fit's plateaus keep thrusters.margin 0.1" in line


def test_lengthened_for_the_fit_scales_each_leg_by_the_load_it_asks_for():
    """On given plateaus: a leg whose fitted plateaus load H1 to 1.2 (over 0.9) gets
    T √(1.2 / 0.9) rounded up to four digits, and its record says ``fit`` with that load,
    not within the margin; a leg within the margin is left as it is; one already lengthened
    keeps ``fit`` with its new load and asks for nothing. Under ``bounded`` the growth is
    pinv's load's too (thrusts within the margin cannot say how far off a wrench is). Left
    alone: pieces that share a path (``lost_dof: replan``'s, which the duration does not
    reach), and a load no duration lowers (a thruster with no thrust that way)."""
    from types import SimpleNamespace

    layout = odin8_layout()
    unit = allocate_pinv(layout, np.array([[1.0], [0], [0], [0], [0], [0]]))[:, 0]
    reverse = np.max(np.where(unit < 0, unit / layout.thrust_min_n, 0.0))  # load per N of X

    def x_for(load):  # the surge force that loads the reverse-thrusting units to ``load``
        return load / reverse

    paths = [("legs", 0), ("legs", 1), ("legs", 2), ("legs", 3), ("legs", 3)]
    plan = SimpleNamespace(legs=[SimpleNamespace(path=p, duration_s=10.0) for p in paths])
    wrench = np.zeros((6, 5))
    wrench[0] = [x_for(1.2), x_for(0.5), x_for(0.8), x_for(1.5), x_for(1.5)]
    base = auto_duration.ChosenDuration(("legs", 0), "a", 10.0, 0.1, "thrusters", "H1", 0.9)
    chosen = (base, replace(base, path=("legs", 1), label="b"),
              replace(base, path=("legs", 2), label="c", limited_by="fit"),
              replace(base, path=("legs", 3), label="pieces"))
    longer_s = auto_duration._round_up(10.0 * math.sqrt(1.2 / 0.9))
    for method in ("pinv", "bounded"):
        records, longer = auto_duration.lengthened_for_the_fit(
            chosen, plan, wrench, np.arange(5), layout, 0.1, method)
        assert longer == {("legs", 0): longer_s}, method
        assert records[0].limited_by == "fit" and not records[0].within_margin
        assert math.isclose(records[0].load, 1.2, rel_tol=1e-9), method
        assert records[1] == chosen[1] and records[3] == chosen[3]
        assert records[2].limited_by == "fit" and records[2].within_margin
        assert math.isclose(records[2].load, 0.8, rel_tol=1e-9) or method == "bounded"
    one_way = replace(layout, curves=tuple(ThrusterCurve(c.voltage_v, np.maximum(c.thrust_n, 0.0))
                                           for c in layout.curves))
    records, longer = auto_duration.lengthened_for_the_fit(
        chosen[:1], plan, wrench, np.arange(5), one_way, 0.1, "pinv")
    assert longer == {} and records[0].load == math.inf and not records[0].within_margin
    entry = auto_duration.chosen_durations_json(records)[0]
    assert entry["within_margin"] is False
    assert "whose plateaus still leave thrusters.margin 0.1" in auto_duration.chosen_duration_line(entry)


def test_under_the_shooting_fit_a_bounded_auto_leg_is_lengthened_until_realisable():
    """The same surge under ``allocation: bounded``: at its Eq. 18 ``auto`` duration its
    fitted plateaus cannot be realised within the margin (refused for saturation); judged
    on them and lengthened by pinv's load, it compiles, within the margin, none saturating."""
    bounded = {"preset": "odin8", "allocation": "bounded"}
    c = compile_mission(surge("auto", discretise={"method": "shooting"}, thrusters=bounded))
    (eq18,) = compile_mission(surge("auto", thrusters=bounded)).auto_durations
    (chosen,) = c.auto_durations
    assert eq18.limited_by == "thrusters" and chosen.limited_by == "fit" and chosen.within_margin
    assert chosen.duration_s > 1.05 * eq18.duration_s  # more than four 1 % steps
    assert len(c.thrusts.saturation) == 0 and fits_within(c, 1.0)


@pytest.mark.parametrize("angle_deg", [90.0, 180.0])
def test_an_auto_leg_whose_fit_strays_is_lengthened_until_it_keeps_the_limits(angle_deg):
    """A yaw at its thrust-bound duration (0.8422 s for 90°) was fitted as a 133° swing
    (180°: 88°) and refused by the attitude limit, with the advice to lengthen a leg the
    user had left to ``auto`` (found by an attack). The deviation now lengthens it too, by
    DEVIATION_LENGTHENING a refit: compiled, within both limits, said so in its record."""
    m = mission([{"kind": "rotate", "axis": "yaw", "angle_deg": angle_deg, "duration_s": "auto"}],
                discretise={"method": "shooting"})
    c = compile_mission(m)
    (chosen,) = c.auto_durations
    assert chosen.limited_by == "deviation"
    assert c.shooting.attitude_deviation_deg.max() <= m.discretise.max_attitude_deviation_deg
    assert c.shooting.path_deviation_m.max() <= m.discretise.max_path_deviation_m
    line = auto_duration.chosen_duration_line(auto_duration.chosen_durations_json(c.auto_durations)[0])
    assert "lengthened for the shooting fit's path and attitude limits" in line


def test_auto_says_a_thruster_lacks_the_direction_pinv_asks_of_it():
    """H1 without reverse thrust (0 to 10 N) under pinv: every duration asks it for some,
    and the message said "H1 needs inf% of its range: the hold wrench ... is too much"
    (found by an attack); it now names the missing direction and bounded, which compiles
    the same leg."""
    layout = odin8_layout()
    curve = {"voltage_v": [-5, -0.4, 0.4, 5], "thrust_n": [-40, 0, 0, 55]}
    units = [{"name": n, "position_m": layout.position_m[:, i].tolist(),
              "direction": layout.direction[:, i].tolist(), "curve": curve}
             for i, n in enumerate(layout.names)]
    units[0] = {**units[0], "curve": {"voltage_v": [-5, 0, 5], "thrust_n": [0, 0, 10]}}
    leg = [{"kind": "translate", "delta_m": [1, 0, 0], "duration_s": "auto"}]
    with pytest.raises(InfeasibleError) as info:
        compile_mission(mission(leg, thrusters={"allocation": "pinv", "units": units}))
    (detail,) = info.value.details
    assert "H1 has no reverse thrust (its curve gives 0 to 10 N)" in detail.message
    assert "allocation: bounded" in detail.message and "inf" not in detail.message
    compile_mission(mission(leg, thrusters={"allocation": "bounded", "units": units}))
