"""Cost of the shooting refinement (odinc.compiler.shooting.fit) against one nominal flight.

For each paper mission and the full bulb survey: the best wall time of
``refine_schedule`` and of one nominal ``pwc`` flight of the same mission
(``odinc.flight.fly.fly``, which samples at 10 Hz, and the bare ``simulate`` to the
schedule's end), interleaved in one process, their ratios, and the solver's figures:
the leg-end errors of the whole schedule flown before and after, iterations (largest
per leg / total), Jacobians, extra knots, the release. Figures only, no assertions.

    PYTHONPATH=. python benchmarks/bench_shooting.py [--repeat N] [--centred] [MISSION ...]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from timing import ROOT

from odinc.compiler.pipeline import compile_mission
from odinc.compiler.schedule.plateaus import discretise
from odinc.compiler.shooting.fit import refine_schedule
from odinc.flight.fly import Perturbation, fly, start_pose
from odinc.integrate.kernel import PiecewiseLinearControl, simulate
from odinc.mission.load import load_mission
from odinc.model.kinematics import rotation_from_euler, rotation_log

MISSIONS = [
    "missions/paper/example1-surge.yaml",
    "missions/paper/strategy1-semicircle.yaml",
    "missions/paper/strategy2-top-survey.yaml",
    "missions/paper/strategy3-concatenated.yaml",
    "missions/bulb/full-survey.yaml",
]


def whole_flight_leg_ends(compiled, schedule, result):
    """fly(pwc) of ``schedule`` as a whole: the largest position (m) and attitude (deg)
    error over the leg ends (where each leg's last plateau ends: knots of both schedules)."""
    flight = fly(type(compiled)(**{**compiled.__dict__, "schedule": schedule}), "pwc")
    held = result.schedule.plateau_times_s
    worst_m = worst_deg = 0.0
    for i, leg in enumerate(compiled.plan.legs):
        t = held[np.flatnonzero(result.plateau_leg == i)[-1], 1]
        k = int(np.argmin(np.abs(flight.t_s - t)))
        rot, pos = leg.end_pose()
        sim = rotation_from_euler(flight.simulated[3:, k])
        worst_m = max(worst_m, float(np.linalg.norm(flight.simulated[:3, k] - pos)))
        worst_deg = max(worst_deg, float(np.degrees(np.linalg.norm(rotation_log(rot.T @ sim)))))
    return worst_m, worst_deg


def measure(name: str, repeat: int, centred: bool, split: bool) -> None:
    m = load_mission(ROOT / name).mission  # compiled with its Eq. 18 schedule, refined here
    m = m.with_discretise(method="impulse")
    compiled = compile_mission(m, coverage=False)
    schedule = compiled.schedule
    if centred and schedule.mode != "centred":
        schedule = discretise(compiled.model, compiled.plan, schedule.ramp_s, "centred")
        compiled = type(compiled)(**{**compiled.__dict__, "schedule": schedule})
    max_plateau_s = m.discretise.max_plateau_s if split else None
    position, attitude = start_pose(compiled, Perturbation())
    control = PiecewiseLinearControl(schedule.t_s, schedule.wrench)
    end = np.array([schedule.duration_s])
    runs = {
        "sim": lambda: simulate(compiled.model, control, schedule.duration_s, position,
                                attitude, end),
        "fly": lambda: fly(compiled, "pwc"),
        "refine": lambda: refine_schedule(compiled.model, compiled.plan, schedule,
                                          max_plateau_s=max_plateau_s),
    }
    best = dict.fromkeys(runs, np.inf)
    result = None
    for _ in range(repeat):  # interleaved: a slow spell slows all three alike
        for key, fn in runs.items():
            t0 = time.perf_counter()
            out = fn()
            best[key] = min(best[key], time.perf_counter() - t0)
            if key == "refine":
                result = out
    r = result
    before = whole_flight_leg_ends(compiled, schedule, r)
    after = whole_flight_leg_ends(compiled, r.schedule, r)
    print(f"{Path(name).stem:<24} {schedule.mode:<8} {best['refine']:8.3f} {best['fly']:7.3f} "
          f"{best['sim']:7.3f} {best['refine'] / best['fly']:5.1f} "
          f"{best['refine'] / best['sim']:5.1f} "
          f"{int(r.iterations.max()):>3}/{int(r.iterations.sum()):<4} "
          f"{int(r.jacobians.sum()):>4} {int(r.extra_knots.sum()):>5} "
          f"{before[0]:8.3g} {before[1]:7.3g} {after[0]:8.2g} {after[1]:8.2g} "
          f"{r.speed_m_s.max():8.2g} {r.angular_speed_deg_s.max():8.2g}")
    rel = r.release
    print(f"{'':<24} legs alone: Eq. 18 worst {r.initial_position_error_m.max():.3g} m, "
          f"refined {r.position_error_m.max():.2g} m; release over {rel.duration_s:g} s: "
          f"drift {np.linalg.norm(rel.position_drift_m):.3g} m, "
          f"{np.degrees(np.abs(rel.attitude_change_rad)).max():.3g} deg, "
          f"{np.linalg.norm(rel.velocity[:3]):.3g} m/s, "
          f"{np.degrees(np.linalg.norm(rel.velocity[3:])):.3g} deg/s; largest plateau change "
          f"{np.abs(r.plateau_change).max():.3g} N or N·m; {r.flights} leg flights, "
          f"{r.batch_runs} batch runs")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("missions", nargs="*", default=MISSIONS)
    parser.add_argument("--repeat", type=int, default=3, help="best of N (default 3)")
    parser.add_argument("--centred", action="store_true", help="refine the centred-ramp schedule")
    parser.add_argument("--no-split", action="store_true",
                        help="max_plateau_s none (default: the mission's, 2 s unless it says)")
    args = parser.parse_args()
    print("Times: best of the interleaved runs, s. Errors: the whole schedule flown by fly(pwc),")
    print("worst leg end, before (Eq. 18) and after refinement; speeds: the solver's own leg ends.")
    print("max_plateau_s: " + ("none" if args.no_split else "the mission's (default 2 s)"))
    print(f"{'mission':<24} {'mode':<8} {'refine':>8} {'fly':>7} {'sim':>7} {'/fly':>5} "
          f"{'/sim':>5} {'iters':>8} {'jac':>4} {'+knot':>5} {'Eq18 m':>8} {'deg':>7} "
          f"{'after m':>8} {'deg':>8} {'m/s':>8} {'deg/s':>8}")
    for name in args.missions:
        measure(name, args.repeat, args.centred, not args.no_split)


if __name__ == "__main__":
    main()
