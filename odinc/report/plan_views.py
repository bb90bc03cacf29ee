"""JSON-able views of a compiled mission (plan.json and ``--format json``; spec 6.1–6.2)."""

from __future__ import annotations

import numpy as np

from odinc import FORMAT_VERSION, __version__
from odinc._numeric import SAME_INSTANT_S
from odinc.compiler.pipeline import CompiledMission
from odinc.compiler.thrusts.schedule import ThrustSchedule
from odinc.errors import format_path
from odinc.model.kinematics import euler_from_rotation
from odinc.model.thrusters import ThrusterLayout
from odinc.report.json_output import JsonNumbers, JsonRows
from odinc.report.numtext import num, nums


def _vec(a) -> list[float]:
    return nums(a)


def pose_json(rotation: np.ndarray, position_m: np.ndarray) -> dict:
    """``{"position_m": [3], "attitude_deg": [3]}`` of one pose."""
    return {
        "position_m": _vec(position_m),
        "attitude_deg": _vec(np.degrees(euler_from_rotation(rotation))),
    }


def legs_json(compiled: CompiledMission) -> list[dict]:
    """The expanded legs: timing, start and end pose, flows and breakpoints."""
    from odinc.compiler.plan.batch import legs_end_pose

    out = []
    bps = compiled.breakpoints_s
    legs = compiled.plan.legs
    # Each leg's breakpoints (those within SAME_INSTANT_S of it): a slice of the sorted
    # breakpoints, found for all legs at once.
    assert np.all(np.diff(bps) >= 0.0), "the plateaus follow each other in time"
    first = np.searchsorted(bps, [leg.t0_s - SAME_INSTANT_S for leg in legs], side="left")
    last = np.searchsorted(bps, [leg.t1_s + SAME_INSTANT_S for leg in legs], side="right")
    # The poses of all legs at once: positions and Euler angles (elementwise, so each the
    # value pose_json gives it), rounded by num in one pass.
    ends = legs_end_pose(legs)
    rotations = np.stack([leg.start_rotation for leg in legs] + [rot for rot, _ in ends], axis=2)
    positions = np.stack([leg.start_position_m for leg in legs] + [pos for _, pos in ends], axis=1)
    numbers = nums(np.concatenate([positions, np.degrees(euler_from_rotation(rotations))]).T)
    poses = [{"position_m": numbers[k:k + 3], "attitude_deg": numbers[k + 3:k + 6]}
             for k in range(0, len(numbers), 6)]
    n = len(legs)
    breakpoints = nums(bps)
    # The flows' vectors (a body twist with its rates in degrees, or an earth delta), all
    # rounded in one pass: the six numbers of the legs' flow number v are vectors[6v:6v + 6].
    flows = [f for leg in legs for f in leg.flows]
    vectors = nums(np.array([np.concatenate([f.vector[:3], np.degrees(f.vector[3:])]) for f in flows]
                            ).reshape(-1, 6)) if flows else []
    v = 0
    for j, (leg, a, b) in enumerate(zip(legs, first, last)):
        out.append(
            {
                "index": leg.index,
                "field": format_path(leg.path),
                "kind": leg.kind,
                "label": leg.label,
                "t0_s": num(leg.t0_s),
                "duration_s": num(leg.duration_s),
                "start": poses[j],
                "end": poses[n + j],
                "closed_form": leg.closed_form,
                "flows": [
                    {
                        "field": format_path(f.path),
                        "t0_s": num(f.t0_s),
                        "duration_s": num(f.duration_s),
                        "profile": f.profile,
                        "frame": f.frame,
                        **(
                            {"twist": vectors[6 * (v + i):6 * (v + i + 1)]}
                            if f.frame == "body"
                            else {"delta_m": vectors[6 * (v + i):6 * (v + i) + 3]}
                        ),
                    }
                    for i, f in enumerate(leg.flows)
                ],
                "breakpoints_s": breakpoints[a:b],
            }
        )
        v += len(leg.flows)
    return out


def knots_json(t_s: np.ndarray, wrench: np.ndarray) -> list[dict]:
    """The upload schedule's knots: ``t_s`` (K,), ``wrench`` (6, K)."""
    rows = np.vstack([np.asarray(t_s, dtype=float), np.asarray(wrench, dtype=float)])
    c = rows.shape[0]
    values = nums(rows.T)  # knot k: t_s[k], then wrench[:, k]
    return [{"t_s": values[k], "wrench": values[k + 1:k + c]} for k in range(0, len(values), c)]


def plateaus_json(plateaus) -> list[dict]:
    """The Eq. 18 plateaus: start, end, leg and wrench of each."""
    if not plateaus:
        return []
    values = nums(np.array([[p.t0_s, p.t1_s, *p.wrench] for p in plateaus], dtype=float))
    c = len(values) // len(plateaus)
    return [{"t0_s": values[k * c], "t1_s": values[k * c + 1], "leg": p.leg_index,
             "wrench": values[k * c + 2:(k + 1) * c]} for k, p in enumerate(plateaus)]


def shooting_json(compiled: CompiledMission) -> dict:
    """How the upload schedule was made: ``{"method": ...}`` and, with ``shooting``, the
    fit's record (spec 4.7): iterations, every leg end's residual before and after, how far
    every plateau moved from its Eq. 18 value, and what the release does."""
    r = compiled.shooting
    if r is None:
        return {"method": "impulse"}
    legs = compiled.plan.legs
    held = r.schedule.plateau_times_s
    rel = r.release
    return {
        "method": "shooting",
        "shooting": {
            "algorithm": r.method,
            "max_path_deviation_m": num(compiled.mission.discretise.max_path_deviation_m),
            "max_attitude_deviation_deg": num(
                compiled.mission.discretise.max_attitude_deviation_deg),
            "max_plateau_s": (None if compiled.mission.discretise.max_plateau_s is None
                              else num(compiled.mission.discretise.max_plateau_s)),
            "flights": r.flights,
            "batch_runs": r.batch_runs,
            "leg_ends": [
                {
                    "leg": leg.label,
                    "iterations": int(r.iterations[i]),
                    "jacobians": int(r.jacobians[i]),
                    "extra_knots": int(r.extra_knots[i]),
                    "held_end": bool(r.held_end[i]),
                    "position_error_m": num(r.position_error_m[i]),
                    "attitude_error_deg": num(r.attitude_error_deg[i]),
                    "speed_m_s": num(r.speed_m_s[i]),
                    "angular_speed_deg_s": num(r.angular_speed_deg_s[i]),
                    "path_deviation_m": num(r.path_deviation_m[i]),
                    "attitude_deviation_deg": num(r.attitude_deviation_deg[i]),
                    "eq18": {
                        "position_error_m": num(r.initial_position_error_m[i]),
                        "attitude_error_deg": num(r.initial_attitude_error_deg[i]),
                        "speed_m_s": num(r.initial_speed_m_s[i]),
                        "angular_speed_deg_s": num(r.initial_angular_speed_deg_s[i]),
                    },
                }
                for i, leg in enumerate(legs)
            ],
            "plateaus": [
                {"held_s": _vec(held[k]), "leg": int(r.plateau_leg[k]),
                 "wrench": _vec(p.wrench), "change_from_eq18": _vec(r.plateau_change[:, k])}
                for k, p in enumerate(r.schedule.plateaus)
            ],
            "release": {
                "duration_s": num(rel.duration_s),
                "position_drift_m": _vec(rel.position_drift_m),
                "attitude_change_deg": _vec(np.degrees(rel.attitude_change_rad)),
                "velocity": _vec(rel.velocity),
            },
        },
    }


def written_by(name: str) -> dict:
    """The keys NAME.plan.json and NAME.manifest.json share, in this order: the mission's
    ``name``, the version of odinc that wrote the file and the version of its format."""
    return {"mission": name, "odinc_version": __version__, "format_version": FORMAT_VERSION}


def plan_json(compiled: CompiledMission, name: str, sha256: str, extra: dict | None = None) -> dict:
    """Everything about a compiled mission (spec 6.1 ``NAME.plan.json``). ``plateaus`` are
    the Eq. 18 plateaus on the plan's clock; ``knots`` the upload schedule; with
    ``method: shooting``, ``shooting`` records the fit (:func:`shooting_json`)."""
    sched = compiled.schedule
    eq18 = compiled.eq18_schedule
    data = {
        **written_by(name),
        "mission_sha256": sha256,
        "description": compiled.mission.description,
        "restoring": compiled.mission.restoring,
        "duration_s": num(sched.duration_s),
        "plan_duration_s": num(compiled.plan.duration_s),
        "ramp_s": num(sched.ramp_s),
        "ramp_mode": sched.mode,
        "legs": legs_json(compiled),
        "breakpoints_s": _vec(compiled.breakpoints_s),
        "plateaus": plateaus_json(eq18.plateaus),
        **shooting_json(compiled),
        "knots": knots_json(sched.t_s, sched.wrench),
        "warnings": list(compiled.warnings),
    }
    if compiled.survey is not None:  # the bulb survey (odinc.compiler.survey.legs): coverage and clearance
        from odinc.report.survey import survey_json

        data.update(survey_json(compiled.survey, compiled.plan))
    if compiled.thrusts is not None:  # thrusters and voltages (issue #3)
        data.update(thrusters_json(compiled))
    data.update(replanned_json(compiled))
    if extra:
        data.update(extra)
    return data


# --- `odinc plan`: the expanded legs (issue #5) -------------------------------------------
def plan_view_json(compiled: CompiledMission, name: str) -> dict:
    """What ``odinc plan --format json`` prints: each expanded leg (as in plan.json, with
    ``"origin"``, the kind of the mission leg it comes from: a geometric leg's kind for its
    children), and the survey's coverage and clearance when the mission has a bulb."""
    from odinc.report.survey import origin_kind, survey_json

    legs = legs_json(compiled)
    for leg, planned in zip(legs, compiled.plan.legs):
        leg["origin"] = origin_kind(compiled.mission, planned.path)
    data = {
        "mission": name,
        "plan_duration_s": num(compiled.plan.duration_s),
        "duration_s": num(compiled.schedule.duration_s),
        "knots": int(compiled.schedule.t_s.size),
        "legs": legs,
        **shooting_json(compiled),
    }
    if compiled.survey is not None:
        data.update(survey_json(compiled.survey, compiled.plan))
    if compiled.auto_durations:  # duration_s: auto (issue #3)
        from odinc.compiler.auto.duration import chosen_durations_json

        data["auto_durations"] = chosen_durations_json(compiled.auto_durations)
    data.update(replanned_json(compiled))
    return data


def replanned_json(compiled: CompiledMission) -> dict:
    """``"lost_dof"`` and, when it re-planned (issue #27), ``"replanned"``: which legs were
    replaced, by what, why (:func:`odinc.compiler.failures.replan.replan_json`)."""
    out: dict = {"lost_dof": compiled.mission.lost_dof}
    if compiled.replan is not None:
        from odinc.compiler.failures.replan import replan_json

        out["replanned"] = replan_json(compiled.replan)
    return out


def _pose_text(pose: dict) -> str:
    # Rounded first, + 0.0: no "-0.0" from a yaw of -1e-15 degrees.
    x, y, z = (round(v, 3) + 0.0 for v in pose["position_m"])
    r, p, w = (round(v, 1) + 0.0 for v in pose["attitude_deg"])
    return f"({x:8.3f} {y:8.3f} {z:7.3f}) ({r:6.1f} {p:6.1f} {w:6.1f})"


def plan_view_text(view: dict, summary: str | None) -> str:
    """The table ``odinc plan`` prints, at most 100 columns wide: the start pose, then two
    rows per expanded leg, the leg (index, field, origin, kind, start time, duration, name)
    and its end pose as (x y z) in m and (roll pitch yaw) in degrees (the planned legs are
    continuous: each starts at the previous one's end); then the survey's summary."""
    legs = view["legs"]
    fw = max([5] + [len(leg["field"]) for leg in legs])
    ow = max([6] + [len(leg["origin"]) for leg in legs])
    n = len(legs)
    lines = [(f"{view['mission']}: {n} leg{'' if n == 1 else 's'}, plan "
              f"{view['plan_duration_s']:g} s (schedule {view['duration_s']:g} s)")]
    if view.get("method") == "shooting":  # the fitted schedule (issue #9)
        ends = view["shooting"]["leg_ends"]
        lines.append(f"shooting schedule of {view['knots']} knots: leg ends within "
                     f"{max(e['position_error_m'] for e in ends):.1e} m, "
                     f"{max(e['attitude_error_deg'] for e in ends):.1e} deg")
    head = f"{'#':>4}  {'field':<{fw}}  {'origin':<{ow}}  {'kind':<9}  {'t0_s':>8}  {'dur_s':>7}  "
    lines.append(head + "name")
    lines.append(f"{'':>4}  poses: x y z (m) | roll pitch yaw (deg); each leg starts where the last ended")
    if legs:
        lines.append(f"{'':>4}  start {_pose_text(legs[0]['start'])}")
    for leg in legs:
        row = (f"{leg['index']:>4}  {leg['field']:<{fw}}  {leg['origin']:<{ow}}  {leg['kind']:<9}  "
               f"{leg['t0_s']:8.2f}  {leg['duration_s']:7.2f}  ")
        label = leg["label"].removesuffix(f" ({leg['field']})")  # the field is in its column
        room = max(12, 100 - len(row))
        lines.append(row + (label if len(label) <= room else label[:room - 1] + "…"))
        lines.append(f"{'':>4}  end   {_pose_text(leg['end'])}")
    if view.get("auto_durations"):  # duration_s: auto (issue #3)
        from odinc.compiler.auto.duration import chosen_duration_line

        lines += [chosen_duration_line(entry) for entry in view["auto_durations"]]
    if view.get("replanned") is not None:  # lost_dof: replan (issue #27)
        from odinc.compiler.failures.replan import replan_view_lines

        lines += replan_view_lines(view["replanned"])
    if summary:
        lines.append(summary)
    return "\n".join(lines) + "\n"


# --- thrusters and voltages (issue #3; spec 5, 6.1) ------------------------------------------
def _allocated(compiled: CompiledMission) -> tuple[ThrusterLayout, ThrustSchedule]:
    """The compiled mission's layout and thrust schedule (``compile_mission`` builds both)."""
    if compiled.layout is None or compiled.thrusts is None:
        raise ValueError("the compiled mission has no thrust schedule: build it with compile_mission")
    return compiled.layout, compiled.thrusts


def thrusters_json(compiled: CompiledMission) -> dict:
    """plan.json's ``"thrusters"`` (the layout, its T matrix, rank, per-thruster peaks,
    margins and energy, and every sample's thrusts and voltages), ``"saturation"`` (every
    saturated thruster and sample; empty when none) and ``"auto_durations"``."""
    from odinc.compiler.auto.duration import chosen_durations_json
    from odinc.compiler.thrusts.schedule import PROVISIONAL_DISK_DIAMETER_M, SEAWATER_DENSITY_KG_M3
    from odinc.model.thrusters import lost_dofs

    layout, th = _allocated(compiled)
    spec = compiled.mission.thrusters
    usage = th.usage
    rep = th.saturation
    return {
        "thrusters": {
            "preset": spec.preset if spec.units is None else None,
            "names": list(layout.names),
            "allocation": th.method,
            "failed": [n for n, f in zip(layout.names, layout.failed) if f],
            "margin": num(spec.margin),
            "thrust_matrix": [_vec(row) for row in layout.thrust_matrix],
            "rank": layout.rank,
            "null_space_dim": layout.null_space_dim,
            "lost_dofs": list(lost_dofs(layout)),
            **_motions_json(compiled, layout),
            "curves": [{"voltage_v": _vec(c.voltage_v), "thrust_n": _vec(c.thrust_n)}
                       for c in layout.curves],
            "per_thruster": [
                {"name": name, "peak_thrust_n": num(usage.peak_thrust_n[i]),
                 "peak_voltage_v": num(usage.peak_voltage_v[i]),
                 "voltage_margin_v": num(usage.margin_v[i]),
                 "voltage_margin_fraction": num(usage.margin_fraction[i]),
                 "energy_j": num(th.energy_j[i])}
                for i, name in enumerate(layout.names)
            ],
            "energy_total_j": num(th.energy_total_j),
            "energy_model": {
                "formula": "E_i = integral of |F_i(t)|^(3/2) / sqrt(2 rho A) dt, A = pi D^2 / 4 "
                           "(ideal actuator disk at zero advance speed; trapezoid rule over the samples)",
                "disk_diameter_m": PROVISIONAL_DISK_DIAMETER_M,
                "water_density_kg_m3": SEAWATER_DENSITY_KG_M3,
                "provisional": True,
            },
            # Arrays written compactly and in blocks by report.json_output.write_json (to_json
            # makes them lists): a one-day leg has 864 000 samples.
            "samples": {
                "t_s": JsonNumbers(th.t_s),
                "knot": JsonNumbers(th.is_knot),
                "saturated": JsonNumbers(th.saturated),
                "thrust_n": [JsonNumbers(row) for row in th.thrust_n],
                "voltage_v": [JsonNumbers(row) for row in th.voltage_v],
            },
        },
        # Streamed in blocks by report.json_output.write_json: one row per saturated thruster and
        # sample, millions with --allow-saturation on a long saturating mission.
        "saturation": JsonRows(len(rep), lambda start, stop: [
            {"thruster": rep.thruster_name[e], "t_s": num(th.t_s[rep.sample_index[e]]),
             "sample": int(rep.sample_index[e]), "requested_n": num(rep.thrust_n[e]),
             "thrust_min_n": num(rep.thrust_min_n[e]), "thrust_max_n": num(rep.thrust_max_n[e])}
            for e in range(start, stop)]),
        "auto_durations": chosen_durations_json(compiled.auto_durations),
    }


def _motions_json(compiled: CompiledMission, layout: ThrusterLayout) -> dict:
    """``"motions"`` (issue #27) when a thruster has failed: what remains of the wrenches,
    the decoupling fields and the poses of the plan flown
    (:func:`odinc.compiler.failures.capability.report_json`)."""
    if not layout.failed.any():
        return {}
    from odinc.compiler.failures.capability import analyse, report_json

    return {"motions": report_json(analyse(compiled.model, layout, compiled.plan))}


def thruster_summary(compiled: CompiledMission) -> dict:
    """The compile summary's ``"thrusters"`` and ``"auto_durations"`` (``--format json``)."""
    from odinc.compiler.auto.duration import chosen_durations_json

    layout, th = compiled.layout, compiled.thrust_summary  # the summary: no samples needed
    if layout is None or th is None:
        raise ValueError("the compiled mission has no thrust summary: build it with compile_mission")
    return {
        "thrusters": {
            "names": list(layout.names),
            "allocation": th.method,
            "failed": [n for n, f in zip(layout.names, layout.failed) if f],
            "rank": layout.rank,
            "null_space_dim": layout.null_space_dim,
            "samples": th.sample_count,
            "saturated_samples": th.saturated_sample_count,
            "peak_thrust_n": _vec(th.usage.peak_thrust_n),
            "voltage_margin_v": _vec(th.usage.margin_v),
            "energy_j": _vec(th.energy_j),
            "energy_total_j": num(th.energy_total_j),
        },
        "auto_durations": chosen_durations_json(compiled.auto_durations),
    }


def layout_line(compiled: CompiledMission) -> str:
    """``8 thrusters (H1..V4), none failed: rank 6, null space 2; allocation pinv``."""
    from odinc.model.thrusters import lost_dofs

    layout, th = compiled.layout, compiled.thrust_summary  # no samples needed (odinc check)
    if layout is None or th is None:
        raise ValueError("the compiled mission has no thrust summary: build it with compile_mission")
    failed = [n for n, f in zip(layout.names, layout.failed) if f]
    lost = lost_dofs(layout)
    return (f"{layout.count} thrusters ({', '.join(layout.names)}), "
            f"{'failed: ' + ', '.join(failed) if failed else 'none failed'}: rank {layout.rank}, "
            f"null space {layout.null_space_dim}"
            f"{'; lost: ' + ', '.join(lost) if lost else ''}; allocation {th.method}")


def thruster_summary_text(summary: dict) -> list[str]:
    """The compile summary's thruster lines: the layout, then peak thrust, voltage margin
    and energy per thruster in columns, and the total energy."""
    t = summary["thrusters"]
    width = max(8, *(len(n) + 1 for n in t["names"]))
    failed = f", failed: {', '.join(t['failed'])}" if t["failed"] else ""
    lines = [(f"thrusters ({t['allocation']}, rank {t['rank']}, null space "
              f"{t['null_space_dim']}{failed}):")]
    # The table in blocks of as many thrusters as 100 columns hold (eight of odin8 in one),
    # its lines never prefixed by the mission's name, so that any name and layout fit.
    per_block = max(1, (TABLE_WIDTH - 12) // width)
    for first in range(0, len(t["names"]), per_block):
        cut = slice(first, first + per_block)
        lines.append(f"  {'thruster':<10}" + "".join(f"{n:>{width}}" for n in t["names"][cut]))
        for label, key, fmt in (("peak N", "peak_thrust_n", ".2f"),
                                ("margin V", "voltage_margin_v", ".2f"),
                                ("energy J", "energy_j", ".1f")):
            lines.append(f"  {label:<10}" + "".join(f"{v:>{width}{fmt}}" for v in t[key][cut]))
    lines.append(f"  energy in all {t['energy_total_j']:.1f} J (actuator-disk proxy)")
    return lines


#: The widest line of a text table (the width of every human output, odinc.cli.text).
TABLE_WIDTH = 100
