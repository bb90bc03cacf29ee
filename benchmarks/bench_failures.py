"""Failed thrusters (issue #27): every set of up to two failed thrusters of the layout × the
paper's four missions, re-planned with ``lost_dof: replan`` and flown through the
thrusters.

For each case it does in process what ``odinc check --method shooting --lost-dof replan``
and ``odinc simulate --method shooting --lost-dof replan --control thrusters --format json``
do (odinc.api; the same functions the commands call): the mission file with
``thrusters: {preset: odin8, failed: [...]}`` added, validated, compiled, its saturation
judged as ``check`` does, then flown. It prints one row per case:

* ``as planned`` / ``replanned N`` (exit 0): where the flight ends its last leg (the end
  of the schedule's last plateau, where simulate's ``leg_ends`` judge it) against the end
  of the ORIGINAL plan (the mission without failures, planned), mm and degrees, and the
  worst leg end; ``ok`` when ≤ 1 mm, 0.05° and every leg end ≤ 1 mm, 0.05°. Also the
  pose after the schedule's final ramp to zero (``simulated_final``: the release, which
  drifts with every thruster working too, 7.4 mm on Example 1);
* ``refused`` (exit 1): the first line of the reason and how many lines it has;
* ``INVALID`` (exit 2) or ``BUG`` (exit 3): never expected.

Then the counts. ``--method shooting``: the paper files use ``method: impulse`` (the
paper's Tables), whose Eq. 18 schedule is not meant to reach the leg ends (353 mm on
Example 1 with every thruster working); the must-show criterion (≤ 1 mm) is the fitted
schedule's.

Run: ``nice python benchmarks/bench_failures.py [--missions GLOB] [--sets H1+H3,...]``.
The bulb's full survey with each opposite horizontal pair failed (expensive):
``nice python benchmarks/bench_failures.py --missions missions/bulb/full-survey.yaml
--sets H1+H3,H2+H4`` (with a bulb, ``ok`` also needs the flown clearance to keep
``bulb.clearance_margin_m``).
"""

from __future__ import annotations

import argparse
import glob
import itertools
import math
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
NAMES = ("H1", "H2", "H3", "H4", "V1", "V2", "V3", "V4")


def failure_sets() -> list[tuple[str, ...]]:
    """The 36 sets of one or two failed thrusters of odin8."""
    return [(a,) for a in NAMES] + list(itertools.combinations(NAMES, 2))


def with_failed(text: str, failed: tuple[str, ...]) -> bytes:
    """The mission's YAML with a ``thrusters:`` line naming the failed ones (the paper
    missions have no ``thrusters:`` of their own)."""
    if "\nthrusters:" in text:
        raise SystemExit("bench_failures: the mission has a thrusters: section already")
    line = f"thrusters: {{preset: odin8, failed: [{', '.join(failed)}]}}\n"
    return text.replace("\nlegs:", "\n" + line + "legs:", 1).encode()


def original_end(mission):
    """The end pose of the mission as planned without failures: position (3,), Euler (3,)."""
    import numpy as np

    from odinc.compiler.auto.duration import with_durations
    from odinc.compiler.build import mission_record
    from odinc.compiler.plan.planner import plan_mission
    from odinc.mission.limits import auto_legs
    from odinc.model.kinematics import euler_from_rotation

    spec = mission_record(mission)
    least = {p: leg.least_duration_s() for p, leg in auto_legs(spec.legs)}
    plan = plan_mission(with_durations(spec, least) if least else spec)
    rot, pos = plan.legs[-1].end_pose()
    return np.asarray(pos), euler_from_rotation(rot[:, :, None])[:, 0]


def run_case(path: Path, failed: tuple[str, ...]) -> dict:
    """One case: its exit code, the outcome and the figures."""
    import numpy as np

    from odinc.api import compile_mission, fly, parse_mission_text
    from odinc.cli.refusals import infeasible_lines
    from odinc.compiler.thrusts.feasibility import saturation_error
    from odinc.errors import InfeasibleError, MissionError
    from odinc.integrate.defaults import DEFAULT_TOLERANCE
    from odinc.report.flight_views import flight_json

    text = path.read_text()
    out: dict = {"mission": path.stem, "failed": "+".join(failed)}
    t0 = time.perf_counter()
    try:
        loaded = parse_mission_text(with_failed(text, failed), str(path), path.stem)
        mission = loaded.mission.with_discretise(method="shooting").with_lost_dof("replan")
        compiled = compile_mission(mission)
        sat = saturation_error(compiled.thrust_summary, compiled.plan, compiled.schedule)
        if sat is not None:
            raise sat.located(str(path), loaded.source.locate)
        end_pos, end_att = original_end(loaded.mission)
        from odinc.model.kinematics import rotation_from_euler, rotation_log

        r1, p1 = compiled.plan.legs[-1].end_pose()
        plan_end_m = float(np.linalg.norm(p1 - end_pos))
        plan_end_deg = math.degrees(float(np.linalg.norm(rotation_log(rotation_from_euler(end_att).T @ r1))))
        flight = fly(compiled, "thrusters")
        js = flight_json(flight, path.stem, DEFAULT_TOLERANCE)
        last = js["leg_ends"][-1]
        sim_pos = np.array(js["simulated_final"]["position_m"])
        sim_att = np.radians(js["simulated_final"]["attitude_deg"])
        d_att = np.degrees(np.abs([math.remainder(a - b, 2 * math.pi) for a, b in zip(sim_att, end_att)]))
        out.update(
            code=0,
            outcome=("replanned " + str(len(compiled.replan.replaced))
                     if compiled.replan is not None and compiled.replan.replaced else "as planned"),
            plan_end_mm=plan_end_m * 1e3,
            end_mm=(plan_end_m + last["position_error_m"]) * 1e3,  # bound: plan end + flight error
            end_deg=plan_end_deg + last["attitude_error_deg"],  # bound, as end_mm
            leg_end_mm=max(e["position_error_m"] for e in js["leg_ends"]) * 1e3,
            leg_end_deg=max(e["attitude_error_deg"] for e in js["leg_ends"]),
            release_mm=float(np.linalg.norm(sim_pos - end_pos)) * 1e3,
            release_deg=float(d_att.max()),
            plan_s=compiled.plan.duration_s)
        out["ok"] = (out["end_mm"] <= 1.0 and out["end_deg"] <= 0.05 and out["leg_end_mm"] <= 1.0
                     and out["leg_end_deg"] <= 0.05)
        if "flown_clearance_min_m" in js:  # a bulb survey: the clearance kept when flown
            margin = loaded.mission.bulb.clearance_margin_m
            out["clearance"] = (js["flown_clearance_min_m"], margin)
            out["ok"] = out["ok"] and js["flown_clearance_min_m"] >= margin
    except InfeasibleError as exc:
        located = exc if str(exc).startswith(str(path)) else exc.located(str(path), loaded.source.locate)
        lines = infeasible_lines(located)
        out.update(code=1, outcome="refused", reason=lines[0], reason_lines=len(lines))
    except MissionError as exc:
        out.update(code=2, outcome="INVALID", reason=str(exc).splitlines()[0])
    except Exception as exc:  # noqa: BLE001 - a bug is what this benchmark must report
        out.update(code=3, outcome="BUG", reason=f"{type(exc).__name__}: {exc}")
    out["seconds"] = time.perf_counter() - t0
    return out


def allows_table() -> list[str]:
    """What each failure set allows (odinc.compiler.failures.capability on odin8 and ODIN's Table 1
    model): rank, the constraint on the wrenches, the translations and rotations that
    remain (conditions (i)–(ii)), whether a level pose and a 20° pitched pose can be held."""
    import numpy as np

    from odinc.compiler.failures.capability import (
        RANK_RTOL,
        constraint_text,
        motion_family,
        wrench_span,
    )
    from odinc.mission.presets import ODIN
    from odinc.model.dynamics import VehicleModel, hold_wrench
    from odinc.model.kinematics import rotation_from_euler
    from odinc.model.thrusters import odin8_layout

    model = VehicleModel(**ODIN)

    def fam(f) -> str:
        if f.subspace.shape[1] == 0:
            return "none"
        if f.subspace.shape[1] == 3 and f.all_forward:
            return "all"
        from odinc.compiler.failures.capability import _canonical, _vec

        base = " + ".join(_vec(c, 2) for c in _canonical(f.subspace).T)
        if f.all_forward:
            return base
        dirs = f.directions
        return f"{base}: only {dirs.shape[1]} ({', '.join(_vec(dirs[:, k], 2) for k in range(dirs.shape[1]))})"

    level = hold_wrench(model, rotation_from_euler(np.zeros(3))[:, :, None])
    pitched = hold_wrench(model, rotation_from_euler(np.radians([0.0, -20.0, 0.0]))[:, :, None])
    head = ("| failed | rank | every wrench has | translations (body) | rotation axes (body) "
            "| level held | pitch -20° held |")
    lines = [f"rank tolerance: singular values below {RANK_RTOL:g} of the largest", head,
             "|---|---|---|---|---|---|---|"]
    for failed in failure_sets():
        span = wrench_span(odin8_layout().with_failed(failed))
        t = motion_family(model, span, "translate")
        r = motion_family(model, span, "rotate")
        lines.append(f"| {'+'.join(failed)} | {span.rank} | "
                     f"{constraint_text(span.constraints) or 'anything'} | {fam(t)} | {fam(r)} | "
                     f"{'yes' if span.contains(level)[0] else 'no'} | "
                     f"{'yes' if span.contains(pitched)[0] else 'no'} |")
    return lines


def row(r: dict) -> str:
    head = f"{r['mission']:<24} {r['failed']:<7} exit {r['code']}  {r['outcome']:<12}"
    if r["code"] == 0:
        return (head + f" end {r['end_mm']:.4f} mm {r['end_deg']:.5f} deg, legs ≤ "
                f"{r['leg_end_mm']:.4f} mm {r['leg_end_deg']:.5f} deg "
                f"{'ok' if r['ok'] else 'NOT MET'}; after the release {r['release_mm']:.1f} mm "
                f"{r['release_deg']:.3f} deg; plan {r['plan_s']:.1f} s"
                + (f"; flown clearance {r['clearance'][0]:.3f} m (margin {r['clearance'][1]:g} m)"
                   if "clearance" in r else "") + f" ({r['seconds']:.0f} s)")
    return head + f" {r.get('reason', '')[:400]} [{r.get('reason_lines', 1)} line(s)] ({r['seconds']:.0f} s)"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--missions", default=str(ROOT / "missions" / "paper" / "*.yaml"))
    ap.add_argument("--sets", default=None, help="comma-separated, e.g. H1+H3,V1")
    ap.add_argument("--table", action="store_true", help="print what each set allows and stop")
    args = ap.parse_args(argv)
    if args.table:
        print(f"# bench_failures --table, {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}")
        print("\n".join(allows_table()))
        return 0
    sets = failure_sets() if args.sets is None else [tuple(s.split("+")) for s in args.sets.split(",")]
    files = sorted(Path(p) for p in glob.glob(args.missions))
    print(f"# bench_failures: {len(sets)} failure sets x {len(files)} missions, "
          f"{time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}", flush=True)
    results = []
    for path in files:
        for failed in sets:
            r = run_case(path, failed)
            results.append(r)
            print(row(r), flush=True)
    print("# counts (mission: as planned / replanned / refused / other)")
    for path in files:
        mine = [r for r in results if r["mission"] == path.stem]
        count = {k: sum(1 for r in mine if r["outcome"].startswith(k))
                 for k in ("as planned", "replanned", "refused")}
        other = len(mine) - sum(count.values())
        bad = sum(1 for r in mine if r["code"] == 0 and not r["ok"])
        print(f"{path.stem:<24} {count['as planned']:>3} / {count['replanned']:>3} / "
              f"{count['refused']:>3} / {other:>3}   flown beyond 1 mm or 0.05 deg: {bad}")
    worst = [r for r in results if r["code"] == 0]
    if worst:
        print(f"# worst end error of a flown case (last leg end against the original plan's "
              f"end): {max(r['end_mm'] for r in worst):.4f} mm, "
              f"{max(r['end_deg'] for r in worst):.5f} deg; worst leg end "
              f"{max(r['leg_end_mm'] for r in worst):.4f} mm; after the final ramp to zero "
              f"(the release) at most {max(r['release_mm'] for r in worst):.1f} mm, "
              f"{max(r['release_deg'] for r in worst):.3f} deg")
    multi = [r for r in results if r["code"] == 1 and r.get("reason_lines", 1) > 1]
    print(f"# refusals with more than one line: {len(multi)}; exit 2 or 3: "
          f"{sum(1 for r in results if r['code'] in (2, 3))}")
    print(f"# {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
