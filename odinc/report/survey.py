"""Views of a survey: the coverage and clearance of a planned mission around its bulb, as
plan.json's ``survey`` entry and its one-line summary.
"""

from __future__ import annotations

import math
from typing import Any

from odinc.compiler.survey.clearance import POSE_STEP_S, SurveyReport
from odinc.errors import format_path
from odinc.mission.schema import Mission
from odinc.report.numtext import num


def survey_json(report: SurveyReport, plan) -> dict:
    """``{"coverage": {...}, "clearance_min_m": g, "clearance": {...}}`` for plan.json and
    the summaries."""
    cam = report.setup.camera
    leg = plan.legs[report.clearance_leg]
    return {
        "coverage": {
            "fraction": num(report.coverage.fraction),
            "sampled_points": int(report.samples.count),
            "spacing_m": num(report.setup.sample_spacing_m),
            "seen_area_m2": num(report.coverage.seen_area_m2),
            "surface_area_m2": num(report.setup.bulb.surface_area_m2),
            "poses": int(report.t_s.size),
            "pose_step_s": POSE_STEP_S,
            "camera": {
                "position_m": [num(x) for x in cam.position_body_m],
                "direction": [num(x) for x in cam.direction_body],
                "fov_deg": [num(math.degrees(x)) for x in cam.fov_rad],
                "range_m": [num(x) for x in cam.range_m],
            },
        },
        "clearance_min_m": num(report.clearance_min_m),
        "clearance": {
            "min_m": num(report.clearance_min_m),
            "t_s": num(report.clearance_t_s),
            "leg": report.clearance_leg,
            "field": format_path(leg.path),
            "label": leg.label,
            "position_m": [num(x) for x in report.clearance_position_m],
            "to": "hull" if report.clearance_to_hull else "bulb",
            "margin_m": num(report.setup.clearance_margin_m),
            "vehicle_radius_m": num(report.setup.vehicle_radius_m),
        },
    }


def survey_summary_text(report: SurveyReport, plan) -> str:
    """One line: coverage and clearance."""
    return coverage_line(survey_json(report, plan))


#: What the smallest gap is to, as the summary says it ("bulb" is said by the numbers).
_TO = {"bulb": "", "hull": " to the ship's hull"}


def coverage_line(data: dict) -> str:
    """The one-line summary of :func:`survey_json`'s output."""
    cov, gap = data["coverage"], data["clearance"]
    return (f"coverage {100.0 * cov['fraction']:.1f} % of {cov['surface_area_m2']:.4g} m² "
            f"({cov['sampled_points']} samples at {cov['spacing_m']:g} m, {cov['poses']} poses); "
            f"clearance min {gap['min_m']:.3f} m{_TO[gap.get('to', 'bulb')]} at t = "
            f"{gap['t_s']:.2f} s in {gap['label']} "
            f"(margin {gap['margin_m']:g} m)")


def origin_kind(mission: Mission, path: tuple) -> str:
    """The kind of the mission leg at ``path`` (a geometric leg's kind for its children)."""
    node: Any = mission
    for part in path:
        node = getattr(node, part) if isinstance(part, str) else node[part]
    return node.kind
