"""Views of a simulated flight: text summary, JSON (spec 6.2) and CSV.

Pure formatting: every function returns text; the CLI writes it. The plots of Figs. 9–11
are in :mod:`odinc.report.plots`.
"""

from __future__ import annotations

import math

import numpy as np

from odinc.flight.fly import Flight
from odinc.flight.montecarlo import PERCENTILES, MonteCarloFlight, percentiles
from odinc.report.numtext import num
from odinc.report.tables import WRENCH_COLUMNS

CONTROL_NAMES = ("X", "Y", "Z", "K", "M", "N")
CONTROL_UNITS = ("N", "N", "N", "N m", "N m", "N m")
POSE_NAMES = ("x", "y", "z", "phi", "theta", "psi")
_AXIS_NAMES = ("roll", "pitch", "yaw")


def _vec(a, digits: int = 9) -> list[float]:
    return [num(x, digits) for x in np.asarray(a, dtype=float).ravel()]


def _pose(eta: np.ndarray) -> dict:
    return {"position_m": _vec(eta[:3]), "attitude_deg": _vec(np.degrees(eta[3:]))}


def perturbation_json(flight: Flight) -> dict:
    p = flight.perturbation
    return {
        "drag_scale": _vec(p.drag_scale),
        "added_mass_scale": _vec(p.added_mass_scale),
        "yaw_offset_deg": num(math.degrees(p.yaw_offset_rad)),
        "current_m_s": _vec(p.current_earth_m_s),
        "yaw_pd": None if p.yaw_pd is None else {"kp_n_m_per_rad": num(p.yaw_pd[0]),
                                                 "kd_n_m_s_per_rad": num(p.yaw_pd[1])},
    }


def perturbation_text(flight: Flight) -> str:
    """One line: what differs from the nominal vehicle, or that nothing does."""
    p = flight.perturbation
    parts = []

    def factors(values, what):
        v = np.asarray(values)
        if np.all(v == 1.0):
            return
        parts.append(f"{what} x{v[0]:g}" if np.all(v == v[0]) else
                     f"{what} x({', '.join(f'{x:g}' for x in v)})")

    factors(p.drag_scale, "drag")
    factors(p.added_mass_scale, "added mass")
    if p.yaw_offset_rad:
        parts.append(f"initial yaw offset {math.degrees(p.yaw_offset_rad):+g} deg")
    if np.any(p.current_earth_m_s):
        parts.append("current (" + ", ".join(f"{c:g}" for c in p.current_earth_m_s) + ") m/s")
    if np.any(p.current_earth_m_s):
        parts.append("started at rest " + ("over the ground" if p.start_over_ground
                                           else "in the water"))
    vehicle = "nominal vehicle" if not parts else "vehicle perturbed: " + ", ".join(parts)
    loops = []
    if p.yaw_pd is not None:
        loops.append(f"yaw PD on (kp {p.yaw_pd[0]:g} N m/rad, kd {p.yaw_pd[1]:g} N m s/rad)")
    if p.feedback is not None:
        loops.append("on-board loops " + ", ".join(p.feedback.names) + " tracking the reference")
    return f"{vehicle}; {'; '.join(loops) if loops else 'open loop'}"


def flight_json(flight: Flight, name: str, rtol: float | None = None) -> dict:
    """``odinc simulate --format json`` (spec 6.2), plus the extra keys of the README."""
    planned, simulated = flight.planned[:, -1], flight.simulated[:, -1]
    max_pos, t_pos = flight.max_position_error
    max_att, t_att = flight.max_attitude_error
    data = {
        "mission": name,
        "control": flight.control_kind,
        "duration_s": num(flight.duration_s),
        "planned_final": _pose(planned),
        "simulated_final": {
            **_pose(simulated),
            "velocity_m_s": _vec(flight.velocity[:3, -1]),
            "angular_velocity_deg_s": _vec(np.degrees(flight.velocity[3:, -1])),
        },
        "final_error": {"position_m": num(flight.final_position_error_m),
                        "attitude_deg": num(math.degrees(flight.final_attitude_error_rad))},
        "max_error": {"position_m": num(max_pos), "attitude_deg": num(math.degrees(max_att))},
        "max_error_t_s": {"position_m": num(t_pos), "attitude_deg": num(t_att)},
        "final_error_components": {
            "position_m": _vec(simulated[:3] - planned[:3]),
            "attitude_deg": _vec(np.degrees(flight.attitude_error_rad[:, -1])),
        },
        "plan_duration_s": num(flight.plan_duration_s),
        "perturbation": perturbation_json(flight),
        "integrator": {
            "method": "DOP853",
            **({"rtol": num(rtol), "atol": num(rtol)} if rtol is not None else {}),
            "steps": flight.stats.steps,
            "rejected_steps": flight.stats.rejected_steps,
            "rhs_evaluations": flight.stats.rhs_evaluations,
        },
        "samples": int(flight.t_s.size),
        "notes": list(flight.notes),
        "method": flight.method,
    }
    data.update(comparison_json(flight))
    return data


def comparison_json(flight: Flight) -> dict:
    """The flight against the plan on the plan's clock (issue 9): ``leg_ends``, ``tracking``,
    ``release`` and, with a bulb, ``flown_clearance_min_m`` and ``flown_coverage``."""
    c = flight.comparison
    if c is None:
        return {}
    tr, rel = c.tracking, c.release
    data: dict = {
        "leg_ends": [
            {"leg": e.leg, "t_s": num(e.t_s), "position_error_m": num(e.position_error_m),
             "attitude_error_deg": num(e.attitude_error_deg), "speed_m_s": num(e.speed_m_s),
             "angular_speed_deg_s": num(e.angular_speed_deg_s)}
            for e in c.leg_ends
        ],
        "tracking": {
            "path_deviation_m": num(tr.path_deviation_m),
            "path_deviation_t_s": num(tr.path_deviation_t_s),
            "path_resolution_m": num(tr.path_resolution_m),
            "mapped_error": {"position_m": num(tr.mapped_position_error_m),
                             "attitude_deg": num(tr.mapped_attitude_error_deg)},
            "mapped_error_t_s": {"position_m": num(tr.mapped_position_t_s),
                                 "attitude_deg": num(tr.mapped_attitude_t_s)},
        },
        "release": {
            "t_s": num(rel.t_s),
            "duration_s": num(rel.duration_s),
            "position_drift_m": _vec(rel.position_drift_m),
            "attitude_change_deg": _vec(rel.attitude_change_deg),
            "speed_m_s": num(rel.speed_m_s),
            "angular_speed_deg_s": num(rel.angular_speed_deg_s),
        },
    }
    fs = flight.flown_survey
    if fs is not None:
        data["flown_clearance_min_m"] = num(fs.clearance_min_m)
        data["flown_clearance_t_s"] = num(fs.clearance_t_s)
        data["flown_clearance_position_m"] = _vec(fs.clearance_position_m)
        data["flown_clearance_to"] = "hull" if fs.clearance_to_hull else "bulb"
        data["flown_coverage"] = num(fs.coverage)
    return data


def comparison_text(flight: Flight) -> list[str]:
    """The summary lines of :func:`comparison_json`: the worst leg end, the tracking, the
    release and, with a bulb, the flown clearance and coverage."""
    c = flight.comparison
    if c is None:
        return []
    worst = max(c.leg_ends, key=lambda e: e.position_error_m)
    tr, rel = c.tracking, c.release
    count = len(c.leg_ends)
    lines = [
        (f"  leg ends    {count} leg{'s' if count != 1 else ''}: worst {length_text(worst.position_error_m)} "
         f"at {worst.leg} (t = {worst.t_s:g} s); at most "
         f"{max(e.attitude_error_deg for e in c.leg_ends):.3g} deg, "
         f"{max(e.speed_m_s for e in c.leg_ends):.3g} m/s, "
         f"{max(e.angular_speed_deg_s for e in c.leg_ends):.3g} deg/s"),
        (f"  tracking    path deviation {length_text(tr.path_deviation_m)} at t = "
         f"{tr.path_deviation_t_s:g} s; on the plan's clock {length_text(tr.mapped_position_error_m)}"
         f" at t = {tr.mapped_position_t_s:g} s, {tr.mapped_attitude_error_deg:.4g} deg at "
         f"t = {tr.mapped_attitude_t_s:g} s"),
        (f"  release     {rel.duration_s:g} s after the last leg end: drifts "
         f"{length_text(float(np.linalg.norm(rel.position_drift_m)))}, turns "
         f"{float(np.max(np.abs(rel.attitude_change_deg))):.3g} deg, ends at "
         f"{rel.speed_m_s:.3g} m/s, {rel.angular_speed_deg_s:.3g} deg/s"),
    ]
    fs = flight.flown_survey
    if fs is not None:
        to = " to the ship's hull" if fs.clearance_to_hull else ""
        lines.append(f"  flown       clearance min {fs.clearance_min_m:.3f} m{to} at t = "
                     f"{fs.clearance_t_s:g} s (margin {fs.clearance_margin_m:g} m); coverage "
                     f"{100.0 * fs.coverage:.1f} %")
    return lines


def monte_carlo_json(mc: MonteCarloFlight, rtol: float | None = None) -> dict:
    """The ``"monte_carlo"`` key: draws' distributions and the error percentiles."""
    p, s = mc.nominal.perturbation, mc.spread

    def pct(values, scale=1.0):
        return _vec(percentiles(values) * scale)

    deg = math.degrees(1.0)
    return {
        "runs": mc.runs,
        "seed": mc.seed,
        "distributions": {
            "drag_scale": {"distribution": "lognormal, each of the six coefficients",
                           "median": _vec(p.drag_scale), "log_sd": num(s.drag_log_sd)},
            "added_mass_scale": {"distribution": "normal, each of the six, clipped at 0",
                                 "mean": _vec(p.added_mass_scale), "sd": num(s.added_mass_sd)},
            "yaw_offset_deg": {"distribution": "normal", "mean": num(math.degrees(p.yaw_offset_rad)),
                               "sd": num(math.degrees(s.yaw_sd_rad))},
            "current_m_s": {"distribution": "normal on x and y; z as given",
                            "mean": _vec(p.current_earth_m_s), "sd": num(s.current_sd_m_s)},
        },
        "percentiles": list(PERCENTILES),
        "final_t_s": num(mc.final_t_s),
        "final_error": {"position_m": pct(mc.final_position_error_m),
                        "attitude_deg": pct(mc.final_attitude_error_rad, deg),
                        "depth_m": pct(mc.final_depth_error_m),
                        "horizontal_m": pct(mc.final_horizontal_error_m)},
        "path_deviation_m": pct(mc.path_deviation_m),
        **_bulb_json(mc),
        **({} if mc.saturated_fraction is None
           else {"saturated_fraction": pct(mc.saturated_fraction)}),
        "max_error": {"position_m": pct(mc.max_position_error_m),
                      "attitude_deg": pct(mc.max_attitude_error_rad, deg)},
        "samples": int(mc.t_s.size),
        "integrator": {**({"rtol": num(rtol), "atol": num(rtol)} if rtol is not None else {}),
                       "steps": mc.stats.steps, "rejected_steps": mc.stats.rejected_steps,
                       "rhs_evaluations": mc.stats.rhs_evaluations},
    }


def _closest_leg(mc: MonteCarloFlight) -> tuple[str, int] | None:
    """The leg where the closest approach happens most often, and in how many runs."""
    if mc.clearance_leg is None or not mc.leg_labels:
        return None
    counts = np.bincount(mc.clearance_leg.astype(int), minlength=len(mc.leg_labels))
    i = int(np.argmax(counts))
    return mc.leg_labels[i], int(counts[i])


def _bulb_json(mc: MonteCarloFlight) -> dict:
    bound = mc.contact_probability_upper95
    if mc.clearance_min_m is None or mc.clearance_margin_m is None or bound is None:
        return {}
    leg = _closest_leg(mc)
    return {"clearance_min_m": _vec(percentiles(mc.clearance_min_m)),
            "clearance_margin_m": num(mc.clearance_margin_m),
            "contact_runs": mc.contact_runs,
            "contact_probability_upper95": num(bound),
            "closest_approach_leg": None if leg is None else {"leg": leg[0], "runs": leg[1]}}


def monte_carlo_verdict(mc: MonteCarloFlight) -> str:
    """One line: does the survey keep clear of the ship (the bulb and its hull), and how close
    does it get."""
    dev = percentiles(mc.path_deviation_m)[2]
    if mc.clearance_min_m is None:
        return (f"verdict: 95 % of the {mc.runs} runs keep within {dev:.3f} m of the planned path "
                "(no bulb)")
    low = percentiles(mc.clearance_min_m)[0]
    leg = _closest_leg(mc)
    where = "" if leg is None else f", closest most often on {leg[0]}"
    n, bound = mc.contact_runs, mc.contact_probability_upper95
    head = ("CONTACT" if n else "clear") + f": {n} of {mc.runs} runs closer than the "
    return (f"verdict: {head}{mc.clearance_margin_m:g} m margin (contact probability <= "
            f"{bound:.3g} at 95 %); 5th-percentile clearance {low:.3f} m{where}; 95th-percentile "
            f"path deviation {dev:.3f} m")


def flight_text(flight: Flight, name: str) -> str:
    """The summary ``odinc simulate`` prints."""
    planned, simulated = flight.planned[:, -1], flight.simulated[:, -1]
    flown = ("" if flight.control_kind == "continuous" else f" ({flight.method} schedule)")
    # The head line short (a status line is never wrapped); the vehicle on the next one.
    head = (f"{name}: {flight.control_kind} control{flown}, {flight.duration_s:g} s flown "
            f"(plan {flight.plan_duration_s:g} s)")
    cols = ("x (m)", "y (m)", "z (m)", "roll (deg)", "pitch (deg)", "yaw (deg)")
    widths = [9, 9, 9, 11, 12, 10]

    def row(label, eta):
        vals = [f"{v + 0.0:.4f}" for v in np.round(eta[:3], 4)]
        vals += [f"{v + 0.0:.3f}" for v in np.round(np.degrees(eta[3:]), 3)]
        return f"  {label:<11}" + "".join(f"{v:>{w}}" for v, w in zip(vals, widths))

    max_pos, t_pos = flight.max_position_error
    max_att, t_att = flight.max_attitude_error
    final_att = np.abs(flight.attitude_error_rad[:, -1])
    att_axis = f" ({_AXIS_NAMES[int(np.argmax(final_att))]})" if np.any(final_att > 0.0) else ""
    st = flight.stats
    # The headline is the leg ends and the path deviation on the plan's clock mapped through
    # the schedule (issue 22): the same-clock error mixes the schedule's ramps into it.
    lines = [
        head,
        f"  vehicle     {perturbation_text(flight).removeprefix('vehicle ')}",
        *comparison_text(flight),
        "  " + " " * 11 + "".join(f"{c:>{w}}" for c, w in zip(cols, widths)),
        row("planned", planned),
        row("simulated", simulated),
        (f"  final error {length_text(flight.final_position_error_m)}, "
         f"{math.degrees(flight.final_attitude_error_rad):.4g} deg{att_axis} (after the release)"),
        (f"  same clock  {length_text(max_pos)} at t = {t_pos:g} s, "
         f"{math.degrees(max_att):.4g} deg at t = {t_att:g} s (the plan at the same t)"),
    ]
    if flight.saturated_fraction is not None:
        lines.append(f"  loops       thrusters saturated {100.0 * flight.saturated_fraction:.2f} % "
                     "of the flight")
    lines.append(f"  integrator  DOP853, {st.steps} steps ({st.rejected_steps} rejected or redone), "
                 f"{st.rhs_evaluations} evaluations of the dynamics")
    lines += [f"  note: {n}" for n in flight.notes]
    return "\n".join(_aligned(lines)) + "\n"


#: The widest line of the summaries (odinc's human output is at most 100 columns).
_WIDTH = 100
#: Where a summary line's value starts (``  leg ends    ...``): its continuations align there.
_VALUE_COLUMN = 14


def _split_outside_parentheses(text: str, sep: str) -> list[str]:
    """``text.split(sep)``, except where ``sep`` is inside parentheses: ``(0, 0.05, 0)``
    stays whole.

    >>> _split_outside_parentheses("a, current (0, 1) m/s, b", ", ")
    ['a', 'current (0, 1) m/s', 'b']
    """
    parts, depth, start, i = [], 0, 0, 0
    while i < len(text):
        c = text[i]
        depth += (c == "(") - (c == ")")
        if depth == 0 and text.startswith(sep, i):
            parts.append(text[start:i])
            i += len(sep)
            start = i
            continue
        i += 1
    return parts + [text[start:]]


def _aligned(lines: list[str]) -> list[str]:
    """The summary lines with each longer than :data:`_WIDTH` broken after its ``"; "`` (or
    else ``", "``) separators, the rest aligned under the value column, so that the
    command line's generic wrapping (odinc.cli.text.fit) has nothing left to break.
    The first line, the head, is left as it is.

    >>> _aligned(["head", "  label       " + "a" * 60 + "; " + "b" * 60])[1:] == [
    ...     "  label       " + "a" * 60 + ";", " " * 14 + "b" * 60]
    True
    """
    out = lines[:1]
    indent = " " * _VALUE_COLUMN
    for line in lines[1:]:
        if len(line) <= _WIDTH or line[_VALUE_COLUMN - 2:_VALUE_COLUMN] != "  ":
            out.append(line)  # short, or no label column (a note): the generic wrapping's
            continue
        # Pieces ending in their separator: "; " first; a piece too long for a line of its
        # own is cut again after its ", ".
        pieces: list[str] = []
        groups = line.split("; ")
        for g, group in enumerate(groups):
            group += ";" if g < len(groups) - 1 else ""
            if len(indent) + len(group) <= _WIDTH:
                pieces.append(group)
                continue
            parts = _split_outside_parentheses(group, ", ")
            pieces += [p + ("," if i < len(parts) - 1 else "") for i, p in enumerate(parts)]
        current = pieces[0]
        for piece in pieces[1:]:
            if len(current) + 1 + len(piece) <= _WIDTH:
                current += " " + piece
            else:
                out.append(current)
                current = indent + piece
        out.append(current)
    return out


def length_text(metres: float) -> str:
    """A distance readable from metres down to the integrator's nanometres (a zero as 0 m:
    the release of a flight that ends with its last leg moves it by nothing)."""
    if metres == 0.0:
        return "0 m"
    if metres >= 0.1:
        return f"{metres:.3f} m"
    if metres >= 1e-4:
        return f"{metres * 1e3:.3f} mm"
    return f"{metres:.2e} m"


def monte_carlo_text(mc: MonteCarloFlight) -> str:
    s = mc.spread
    deg = math.degrees(1.0)
    lines = [
        f"monte carlo: {mc.runs} runs, seed {mc.seed}",
        (f"  per run: drag x lognormal, log sd {s.drag_log_sd:g}; added mass x normal, sd "
         f"{s.added_mass_sd:g}; initial yaw normal, sd {math.degrees(s.yaw_sd_rad):g} deg; "
         f"horizontal current normal, sd {s.current_sd_m_s:g} m/s"),
        f"  {'':<24}" + "".join(f"{f'{p:g} %':>10}" for p in PERCENTILES),
    ]
    rows = [
        ("final position (m)", mc.final_position_error_m, 1.0, "{:.4f}"),
        ("  depth (m)", mc.final_depth_error_m, 1.0, "{:.4f}"),
        ("  horizontal (m)", mc.final_horizontal_error_m, 1.0, "{:.4f}"),
        ("final attitude (deg)", mc.final_attitude_error_rad, deg, "{:.3f}"),
        ("path deviation (m)", mc.path_deviation_m, 1.0, "{:.4f}"),
    ]
    if mc.clearance_min_m is not None:
        rows.append(("clearance min (m)", mc.clearance_min_m, 1.0, "{:.4f}"))
    if mc.saturated_fraction is not None:
        rows.append(("time saturated (%)", mc.saturated_fraction, 100.0, "{:.2f}"))
    rows += [
        ("same-clock max pos (m)", mc.max_position_error_m, 1.0, "{:.4f}"),
        ("same-clock max att (deg)", mc.max_attitude_error_rad, deg, "{:.3f}"),
    ]
    lines.insert(1, f"  (final: at the last leg end, t = {mc.final_t_s:g} s; uncertainty "
                    f"{mc.uncertainty}; same-clock maxima compare with the plan at the same t, "
                    "secondary)")
    for label, values, scale, fmt in rows:
        lines.append(f"  {label:<24}" + "".join(f"{fmt.format(v):>10}" for v in percentiles(values) * scale))
    return "\n".join(lines) + "\n"


def flight_csv(flight: Flight) -> str:
    """The planned and simulated time series: ``t_s``, planned and simulated x, y, z (m)
    and φ, θ, ψ (deg), the applied control (N, N·m) and both errors, one row per sample."""
    header = (["t_s"] + [f"planned_{n}_{'m' if i < 3 else 'deg'}" for i, n in enumerate(POSE_NAMES)]
              + [f"simulated_{n}_{'m' if i < 3 else 'deg'}" for i, n in enumerate(POSE_NAMES)]
              + list(WRENCH_COLUMNS) + ["position_error_m", "attitude_error_deg"])
    def degrees(eta):
        return np.concatenate([eta[:3], np.degrees(eta[3:])])

    columns = np.vstack([
        flight.t_s[None, :],
        degrees(flight.planned),
        degrees(flight.simulated),
        flight.control,
        flight.position_error_m[None, :],
        np.degrees(flight.attitude_error_max_abs_rad)[None, :],
    ])
    lines = [",".join(header)]
    for k in range(columns.shape[1]):
        lines.append(",".join(_csv_number(v) for v in columns[:, k]))
    return "\n".join(lines) + "\n"


def monte_carlo_csv(mc: MonteCarloFlight) -> str:
    """One row per run: its draws and its errors, every per-run figure the report's
    percentiles and contact count are taken from: the final errors (where the last leg
    ends; depth and horizontal too), the path deviation, the largest errors on the plan's
    clock; with a bulb the smallest clearance, the leg it falls in and whether the run is a
    contact (the report's ``contact_runs`` counts the 1s); with the loops the fraction of the
    flight with a thruster clipped."""
    header = (["run"] + [f"drag_scale_{i}" for i in range(1, 7)]
              + [f"added_mass_scale_{n}" for n in ("u", "v", "w", "p", "q", "r")]
              + ["yaw_offset_deg", "current_x_m_s", "current_y_m_s", "current_z_m_s",
                 "final_position_error_m", "final_attitude_error_deg",
                 "max_position_error_m", "max_attitude_error_deg",
                 "final_depth_error_m", "final_horizontal_error_m", "path_deviation_m"])
    rows = [
        mc.drag_factor, mc.added_mass_factor, np.degrees(mc.yaw_offset_rad)[None, :],
        mc.current_earth_m_s, mc.final_position_error_m[None, :],
        np.degrees(mc.final_attitude_error_rad)[None, :], mc.max_position_error_m[None, :],
        np.degrees(mc.max_attitude_error_rad)[None, :], mc.final_depth_error_m[None, :],
        mc.final_horizontal_error_m[None, :], mc.path_deviation_m[None, :],
    ]
    labels: list[str] | None = None
    contact = mc.contacts
    if mc.clearance_min_m is not None and contact is not None:
        header += ["clearance_min_m"]
        rows.append(mc.clearance_min_m[None, :])
        if mc.clearance_leg is not None and mc.leg_labels:
            labels = [mc.leg_labels[int(i)] for i in mc.clearance_leg]
    if mc.saturated_fraction is not None:
        header += ["saturated_fraction"]
        rows.append(mc.saturated_fraction[None, :])
    header += (["closest_leg"] if labels is not None else []) + (["contact"] if contact is not None else [])
    columns = np.vstack(rows)
    lines = [",".join(header)]
    for k in range(mc.runs):
        cells = [str(k)] + [_csv_number(v) for v in columns[:, k]]
        if labels is not None:
            cells.append(_csv_text(labels[k]))
        if contact is not None:
            cells.append("1" if contact[k] else "0")
        lines.append(",".join(cells))
    return "\n".join(lines) + "\n"


def _csv_text(text: str) -> str:
    """A text cell of a CSV (RFC 4180): quoted, with quotes doubled, where it holds a comma,
    a quote or a line break (a leg's name is the mission's)."""
    if any(c in text for c in ',"\r\n'):
        return '"' + text.replace('"', '""') + '"'
    return text


def _csv_number(v: float) -> str:
    v = float(v)
    return "0" if v == 0.0 else f"{v:.10g}"


# --- plots ----------------------------------------------------------------------------------


def parse_control_names(text: str) -> tuple[int, ...]:
    """``"X,Z,M"`` → component indices (0, 2, 4); raises ValueError with the allowed names."""
    names = [t.strip().upper() for t in text.split(",")]
    if not 1 <= len(names) <= 3 or any(n not in CONTROL_NAMES for n in names) or len(set(names)) != len(names):
        raise ValueError(f"expected 1 to 3 distinct names from {','.join(CONTROL_NAMES)} "
                         f"separated by commas, got {text!r}")
    return tuple(CONTROL_NAMES.index(n) for n in names)


def relevant_controls(control: np.ndarray, count: int = 3) -> tuple[int, ...]:
    """The ``count`` components of σ (6, S) with the largest peak magnitude (N or N·m as
    numbers), in SNAME order; components that stay within 1e-9 of zero only fill up."""
    peak = np.max(np.abs(control), axis=1)
    order = sorted(range(6), key=lambda i: (not peak[i] > 1e-9, -float(peak[i]), i))
    return tuple(sorted(order[:count]))
