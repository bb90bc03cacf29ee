"""The plots, and the only module that imports matplotlib (inside each function: Agg
canvas, no pyplot state): the flight and Monte-Carlo envelope in the layout of the paper's
Figs. 9–11, and the survey's coverage. Every function returns PNG bytes; the CLI writes them.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from odinc._numeric import wrap_angle

if TYPE_CHECKING:  # the flight views load the simulator; a coverage plot needs neither
    from odinc.compiler.clearance import SurveyReport
    from odinc.sim.flight import Flight
    from odinc.sim.montecarlo import MonteCarloFlight

_POSE_LABELS = ("x (m)", "y (m)", "z (m, down)", "φ (deg)", "θ (deg)", "ψ (deg)")
# Smallest y-range of a panel, so that a flat line (or integrator noise) is drawn flat:
# 1 cm, 0.1 deg, 0.1 N or N m.
_MIN_SPAN = (0.01, 0.1, 0.1)


def png_bytes(fig, *, software_metadata: bool) -> bytes:
    """The figure as PNG bytes.

    ``software_metadata`` keeps matplotlib's default PNG ``Software`` text chunk (which
    names the matplotlib version, so the bytes change with it); False writes none. The
    flight plots write none, the coverage plot keeps it: each plot's bytes are as they
    were, and unifying them is a deliberate, visible change left for later.
    """
    import io

    buf = io.BytesIO()
    if software_metadata:
        fig.savefig(buf, format="png")
    else:
        fig.savefig(buf, format="png", metadata={"Software": None})
    return buf.getvalue()


def _figure(rows: int):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(13, 2.6 * rows + 0.9), dpi=100)
    FigureCanvasAgg(fig)
    axes = fig.subplots(rows, 3, sharex=True, squeeze=False)
    return fig, axes




def _angles_deg(eta: np.ndarray) -> np.ndarray:
    """φ, θ, ψ (deg) unwrapped along time, so a yaw through ±180° draws as one line."""
    return np.degrees(np.unwrap(eta[3:], axis=1))


def _min_span(ax, span: float) -> None:
    lo, hi = ax.get_ylim()
    if hi - lo < span:
        mid = 0.5 * (lo + hi)
        ax.set_ylim(mid - 0.5 * span, mid + 0.5 * span)


def _label_axes(axes, controls, rows):
    from odinc.report.flight import CONTROL_NAMES, CONTROL_UNITS

    for r in range(rows):
        for c, span in zip(range(3), (_MIN_SPAN[2], _MIN_SPAN[0], _MIN_SPAN[1])):
            _min_span(axes[r, c], span)
    for r, i in enumerate(controls):
        axes[r, 0].set_ylabel(f"{CONTROL_NAMES[i]} ({CONTROL_UNITS[i]})")
    for r in range(rows):
        axes[r, 1].set_ylabel(_POSE_LABELS[r])
        axes[r, 2].set_ylabel(_POSE_LABELS[3 + r])
        for c in range(3):
            axes[r, c].grid(True, lw=0.3, alpha=0.6)
    for c in range(3):
        axes[rows - 1, c].set_xlabel("Time (s)")


def flight_plot_png(flight: Flight, name: str, controls: tuple[int, ...] | None = None) -> bytes:
    """The layout of the paper's Figs. 9–11: a column of applied controls, a column of
    x, y, z and a column of φ, θ, ψ; planned dash-dot red, simulated solid blue.

    Parameters
    ----------
    controls : tuple of int, optional
        One to three components of σ for the first column (0 = X ... 5 = N); by default
        the three with the largest peak magnitude (:func:`relevant_controls`).
    """
    from odinc.report.flight import length_text, perturbation_text, relevant_controls

    chosen = relevant_controls(flight.control) if controls is None else tuple(controls)
    rows = 3
    fig, axes = _figure(rows)
    t = flight.t_s
    planned_deg, simulated_deg = _angles_deg(flight.planned), _angles_deg(flight.simulated)
    # The plan's control is not drawn: ODIN's "applied" control is what the paper plots.
    for r, i in enumerate(chosen):
        axes[r, 0].plot(t, flight.control[i], color="tab:blue", lw=1.2)
    c = flight.comparison
    mapped = None if c is None or flight.control_kind == "continuous" else c.planned_on_plan_clock
    for r in range(3):
        axes[r, 1].plot(t, flight.planned[r], "r-.", lw=1.2, label="planned")
        if mapped is not None:  # the plan on its own clock, mapped through the schedule
            axes[r, 1].plot(t, mapped[r], ":", color="tab:gray", lw=1.2, label="planned, plan's clock")
            axes[r, 2].plot(t, _angles_deg(mapped)[r], ":", color="tab:gray", lw=1.2)
        axes[r, 1].plot(t, flight.simulated[r], color="tab:blue", lw=1.2, label="simulated")
        axes[r, 2].plot(t, planned_deg[r], "r-.", lw=1.2)
        axes[r, 2].plot(t, simulated_deg[r], color="tab:blue", lw=1.2)
    if c is not None:  # the leg ends, where each leg is judged
        for end in c.leg_ends:
            for ax in axes[:, 1:].ravel():
                ax.axvline(end.t_s, color="0.6", lw=0.6, zorder=0)
    for r in range(len(chosen), rows):
        axes[r, 0].set_visible(False)
    _label_axes(axes, chosen, rows)
    axes[0, 1].legend(loc="best", fontsize=8)
    judged = "" if c is None else (
        f"; leg ends within {length_text(max(e.position_error_m for e in c.leg_ends))} "
        f"(grey lines), path deviation {length_text(c.tracking.path_deviation_m)}")
    fs = flight.flown_survey
    if fs is not None:
        judged += (f"; flown clearance {fs.clearance_min_m:.3f} m (margin "
                   f"{fs.clearance_margin_m:g} m), coverage {100.0 * fs.coverage:.1f} %")
    fig.suptitle(
        f"{name}: {flight.control_kind} control, {flight.method} schedule "
        f"({perturbation_text(flight)})\n"
        f"final error {length_text(flight.final_position_error_m)}, "
        f"{math.degrees(flight.final_attitude_error_rad):.3g}°{judged}\n"
        "solid blue simulated, dash-dot red planned at the same t, dotted grey planned on the "
        "plan's clock", fontsize=10)
    fig.tight_layout()
    return png_bytes(fig, software_metadata=False)


def envelope_plot_png(mc: MonteCarloFlight, name: str, controls: tuple[int, ...] | None = None) -> bytes:
    """The Monte-Carlo envelope in the layout of :func:`flight_plot_png`: the 5–95 %
    band of the runs shaded, their median solid blue, the plan dash-dot red, and the
    nominal flight's applied control in the first column."""
    from odinc.report.flight import length_text, perturbation_text, relevant_controls
    from odinc.sim.montecarlo import PERCENTILES, percentiles

    nominal = mc.nominal
    chosen = relevant_controls(nominal.control) if controls is None else tuple(controls)
    rows = 3
    fig, axes = _figure(rows)
    t = mc.t_s
    planned = mc.planned
    planned_deg = _angles_deg(planned)
    # Attitudes as the plan plus each run's wrapped deviation: percentiles are then free of
    # the ±180° cut.
    deviation = wrap_angle(mc.simulated[3:] - planned[3:, :, None])
    angles = planned_deg[:, :, None] + np.degrees(deviation)
    band_pos = np.percentile(mc.simulated[:3], PERCENTILES, axis=2)  # (3 pct, 3, S)
    band_att = np.percentile(angles, PERCENTILES, axis=2)
    for r, i in enumerate(chosen):
        axes[r, 0].plot(nominal.t_s, nominal.control[i], color="tab:blue", lw=1.2)
    for r in range(3):
        for col, band, plan in ((1, band_pos, planned[r]), (2, band_att, planned_deg[r])):
            ax = axes[r, col]
            ax.fill_between(t, band[0, r], band[2, r], color="tab:blue", alpha=0.25, lw=0,
                            label="5–95 %")
            ax.plot(t, band[1, r], color="tab:blue", lw=1.2, label="median")
            ax.plot(t, plan, "r-.", lw=1.2, label="planned")
    for r in range(len(chosen), rows):
        axes[r, 0].set_visible(False)
    _label_axes(axes, chosen, rows)
    axes[0, 1].legend(loc="best", fontsize=8)
    p50 = percentiles(mc.final_position_error_m)
    a50 = np.degrees(percentiles(mc.final_attitude_error_rad))
    fig.suptitle(
        f"{name}: {nominal.control_kind} control, Monte Carlo of {mc.runs} runs (seed {mc.seed}; "
        f"{perturbation_text(nominal)})\nfinal error median {length_text(p50[1])}, {a50[1]:.3g}°; "
        f"95 % {length_text(p50[2])}, {a50[2]:.3g}°; nominal control in the first column", fontsize=11)
    fig.tight_layout()
    return png_bytes(fig, software_metadata=False)


def coverage_plot_png(report: SurveyReport, title: str) -> bytes:
    """A PNG: the bulb's samples coloured seen/unseen with the planned path (3-D view), and
    the surface unrolled (station along the waterline outline × azimuth about the axis).
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    from odinc.compiler.clearance import unrolled_surface

    setup, samples, seen = report.setup, report.samples, report.coverage.seen
    unrolled = unrolled_surface(setup, samples)
    outline, azimuth, r = unrolled.outline_m, unrolled.azimuth_deg, unrolled.radius_m

    fig = Figure(figsize=(13, 5.6), dpi=110)
    FigureCanvasAgg(fig)
    fig.suptitle(f"{title}: coverage {100 * report.coverage.fraction:.1f} % of "
                 f"{setup.bulb.surface_area_m2:.3g} m², clearance min {report.clearance_min_m:.2f} m")
    ax = fig.add_subplot(1, 2, 1, projection="3d")
    pts, path = samples.points_m, report.position_m
    # One collection, so that matplotlib sorts the samples by depth (two would overlap).
    colours = np.where(seen[:, None], [[0.17, 0.63, 0.17, 1.0]], [[0.84, 0.15, 0.16, 1.0]])
    ax.scatter(pts[0], pts[1], pts[2], s=3, c=colours, depthshade=False)
    ax.plot(path[0], path[1], path[2], color="tab:blue", lw=1.0)
    ax.scatter(*path[:, :1], color="black", s=25)
    everything = np.concatenate([pts, path], axis=1)
    lo, hi = everything.min(axis=1), everything.max(axis=1)
    half = 0.5 * float(np.max(hi - lo))
    mid = 0.5 * (lo + hi)
    ax.set_xlim(mid[0] - half, mid[0] + half)
    ax.set_ylim(mid[1] - half, mid[1] + half)
    ax.set_zlim(mid[2] + half, mid[2] - half)  # z down: deeper is lower on the page
    ax.set_box_aspect((1.0, 1.0, 1.0))
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_zlabel("depth z (m)")
    ax.view_init(elev=25, azim=-125)
    from matplotlib.lines import Line2D

    ax.legend(handles=[
        Line2D([], [], ls="", marker="o", color="tab:green", label="seen"),
        Line2D([], [], ls="", marker="o", color="tab:red", label="not seen"),
        Line2D([], [], color="tab:blue", label="planned path"),
        Line2D([], [], ls="", marker="o", color="black", label="start"),
    ], loc="upper left", fontsize=8)

    ax2 = fig.add_subplot(1, 2, 2)
    # The seen fraction (by area) of the samples in cells about two sample spacings wide
    # (one spacing aliases with the staggered rings); cells without a sample (near the tip,
    # where the rings are short) stay blank.
    spacing = 2.0 * setup.sample_spacing_m
    x_edges = np.linspace(0.0, float(outline.max()) + 1e-9,
                          max(2, math.ceil(outline.max() / spacing)) + 1)
    y_edges = np.linspace(-180.0, 180.0, max(4, math.ceil(2.0 * math.pi * r / spacing)) + 1)
    area, _, _ = np.histogram2d(outline, azimuth, [x_edges, y_edges], weights=samples.area_m2)
    seen_area, _, _ = np.histogram2d(outline[seen], azimuth[seen], [x_edges, y_edges],
                                     weights=samples.area_m2[seen])
    fraction = np.ma.masked_where(area <= 0.0, seen_area / np.where(area > 0.0, area, 1.0))
    mesh = ax2.pcolormesh(x_edges, y_edges, fraction.T, cmap="RdYlGn", vmin=0.0, vmax=1.0)
    fig.colorbar(mesh, ax=ax2, label="fraction of the cell seen", fraction=0.05, pad=0.02)
    ax2.axvline(unrolled.nose_join_m, color="black", lw=0.8, ls="--")
    ax2.text(unrolled.nose_join_m, 0.98, " nose | cylinder ", fontsize=8, ha="center", va="top",
             transform=ax2.get_xaxis_transform(),
             bbox={"facecolor": "white", "edgecolor": "none", "pad": 1.0})
    ax2.set_xlabel("distance from the nose tip along the surface (m); the hull is at the right")
    ax2.set_ylabel("azimuth about the bulb's axis (°)")
    ax2.set_yticks([-180, -90, 0, 90, 180], ["-180 bottom", "-90 port", "0 top", "90 starboard",
                                             "180 bottom"])
    ax2.set_title("the surface unrolled", fontsize=10)
    fig.tight_layout()
    return png_bytes(fig, software_metadata=True)
