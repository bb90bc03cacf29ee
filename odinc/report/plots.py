"""The plots, and the only module that imports matplotlib (inside each function: Agg
canvas, no pyplot state): the flight and Monte-Carlo envelope in the layout of the paper's
Figs. 9–11, and the survey's coverage. Every function returns PNG bytes; the CLI writes them.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from odinc._numeric import euler_difference, wrap_angle

if TYPE_CHECKING:  # the flight views load the simulator; a coverage plot needs neither
    from odinc.compiler.survey.clearance import SurveyReport
    from odinc.flight.fly import Flight
    from odinc.flight.montecarlo import MonteCarloFlight

_POSE_LABELS = ("x (m)", "y (m)", "z (m, down)", "φ (deg)", "θ (deg)", "ψ (deg)")
# Smallest y-range of a panel, so that a flat line (or integrator noise) is drawn flat:
# 1 cm, 0.1 deg, 0.1 N or N m.
_MIN_SPAN = (0.01, 0.1, 0.1)


def png_bytes(fig, *, software_metadata: bool, dpi: float | None = None) -> bytes:
    """The figure as PNG bytes.

    ``software_metadata`` keeps matplotlib's default PNG ``Software`` text chunk (which
    names the matplotlib version, so the bytes change with it); False writes none. The
    flight plots write none, the coverage plot keeps it: each plot's bytes are as they
    were, and unifying them is a deliberate, visible change left for later.
    """
    import io

    buf = io.BytesIO()
    if software_metadata:
        fig.savefig(buf, format="png", dpi=dpi or "figure")
    else:
        fig.savefig(buf, format="png", metadata={"Software": None}, dpi=dpi or "figure")
    return buf.getvalue()


def _agg():
    """matplotlib's Agg canvas and Figure classes, matplotlib imported (once) so that the
    environment of a matplotlib user cannot fail a plot that needs none of it: the Agg
    canvas is used directly, so ``MPLBACKEND`` (``garbage`` ended in an internal error,
    exit 3, at the import's validation) is left out of the import, and the warnings of
    an unusable ``MPLCONFIGDIR`` (a temporary cache directory made instead) are not
    printed as unlocated stderr lines (found by an attack)."""
    import sys

    if "matplotlib" not in sys.modules:
        import logging
        import os

        logging.getLogger("matplotlib").setLevel(logging.ERROR)
        backend = os.environ.pop("MPLBACKEND", None)
        try:
            import matplotlib  # noqa: F401
        finally:
            if backend is not None:
                os.environ["MPLBACKEND"] = backend
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    return FigureCanvasAgg, Figure


def _figure(rows: int, scene: bool = False):
    """The Figs. 9-11 grid (rows x 3, shared time axis) and, with ``scene``, a 3-D axes to
    its right spanning every row (else None)."""
    FigureCanvasAgg, Figure = _agg()

    fig = Figure(figsize=(13 + (5.5 if scene else 0.0), 2.6 * rows + 0.9), dpi=100)
    FigureCanvasAgg(fig)
    if not scene:
        return fig, fig.subplots(rows, 3, sharex=True, squeeze=False), None
    grid = fig.add_gridspec(rows, 4, width_ratios=(1, 1, 1, 1.7))
    axes = np.empty((rows, 3), dtype=object)
    for r in range(rows):
        for c in range(3):
            axes[r, c] = fig.add_subplot(grid[r, c], sharex=axes[0, 0] if r or c else None)
            if r < rows - 1:
                axes[r, c].tick_params(labelbottom=False)
    return fig, axes, fig.add_subplot(grid[:, 3], projection="3d")




def _leg_ticks(axes, t_s) -> None:
    """The leg ends ``t_s`` as short light ticks rising from the time axis of each of
    ``axes`` (not lines across the data: a full survey has 89 of them)."""
    for ax in axes:
        ax.vlines(t_s, 0.0, 0.04, transform=ax.get_xaxis_transform(), color="0.55", lw=0.7,
                  zorder=0)


def _surface_line(ax) -> None:
    """The free surface, z = 0, in a depth panel (drawn whatever the data's range, so that
    a path near it shows how near)."""
    lo, hi = ax.get_ylim()
    ax.axhline(0.0, color="tab:cyan", lw=1.0, ls="--", label="surface z = 0", zorder=1)
    # The margin is of the span shown, surface included: of the data's alone, a hold at 1.5 m
    # (a span of millimetres) sat on the frame (found by an attack).
    top, bottom = min(lo, hi, 0.0), max(lo, hi, 0.0)
    pad = 0.05 * (bottom - top)
    ax.set_ylim(bottom + pad, top - pad)


def _legend_above(ax) -> None:
    """The legend of ``ax`` above its frame, in one row, out of the data."""
    ax.legend(loc="lower left", bbox_to_anchor=(0.0, 1.02), ncol=4, fontsize=7, frameon=False,
              borderaxespad=0.0, handlelength=1.8, columnspacing=1.0)


def _angles_deg(eta: np.ndarray) -> np.ndarray:
    """φ, θ, ψ (deg) unwrapped along time, so a yaw through ±180° draws as one line."""
    return np.degrees(np.unwrap(eta[3:], axis=1))


def _min_span(ax, span: float) -> None:
    lo, hi = ax.get_ylim()
    if hi - lo < span:
        mid = 0.5 * (lo + hi)
        ax.set_ylim(mid - 0.5 * span, mid + 0.5 * span)


def _label_axes(axes, controls, rows):
    from odinc.report.flight_views import CONTROL_NAMES, CONTROL_UNITS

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
    axes[2, 1].invert_yaxis()  # depth: down is down


def flight_plot_png(flight: Flight, name: str, controls: tuple[int, ...] | None = None,
                    bulb=None) -> bytes:
    """:func:`flight_plot_figure` as PNG bytes."""
    return png_bytes(flight_plot_figure(flight, name, controls, bulb), software_metadata=False)


def flight_plot_figure(flight: Flight, name: str, controls: tuple[int, ...] | None = None,
                       bulb=None):
    """The layout of the paper's Figs. 9–11: a column of applied controls, a column of
    x, y, z (depth down) and a column of φ, θ, ψ; planned dash-dot red, simulated solid
    blue; and to their right the flown path over the planned one in 3-D (equal aspect,
    depth down, the free surface and, with ``bulb``, the bulb and the hull plane).

    Parameters
    ----------
    controls : tuple of int, optional
        One to three components of σ for the first column (0 = X ... 5 = N); by default
        the three with the largest peak magnitude (:func:`relevant_controls`).
    """
    from odinc.report.flight_views import length_text, perturbation_text, relevant_controls

    chosen = relevant_controls(flight.control) if controls is None else tuple(controls)
    rows = 3
    fig, axes, ax3 = _figure(rows, scene=True)
    t = flight.t_s
    planned_deg, simulated_deg = _angles_deg(flight.planned), _angles_deg(flight.simulated)
    # The plan's control is not drawn: ODIN's "applied" control is what the paper plots.
    for r, i in enumerate(chosen):
        axes[r, 0].plot(t, flight.control[i], color="tab:blue", lw=1.2)
    c = flight.comparison
    mapped = None if c is None or flight.control_kind == "continuous" else c.planned_on_plan_clock
    # The plan is drawn on its own clock mapped through the schedule (where the flight
    # should be at each t); the plan at the same t (which the ramps delay) only as a
    # secondary dotted grey curve.
    for r in range(3):
        if mapped is not None:
            axes[r, 1].plot(t, mapped[r], "r-.", lw=1.2, label="planned (mapped clock)")
            axes[r, 2].plot(t, _angles_deg(mapped)[r], "r-.", lw=1.2)
            axes[r, 1].plot(t, flight.planned[r], ":", color="tab:gray", lw=1.0,
                            label="planned at the same t")
            axes[r, 2].plot(t, planned_deg[r], ":", color="tab:gray", lw=1.0)
        else:
            axes[r, 1].plot(t, flight.planned[r], "r-.", lw=1.2, label="planned")
            axes[r, 2].plot(t, planned_deg[r], "r-.", lw=1.2)
        axes[r, 1].plot(t, flight.simulated[r], color="tab:blue", lw=1.2, label="simulated")
        axes[r, 2].plot(t, simulated_deg[r], color="tab:blue", lw=1.2)
    if c is not None:  # the leg ends, where each leg is judged: light ticks on the time axis
        _leg_ticks(axes[:, 1:].ravel(), [end.t_s for end in c.leg_ends])
    for r in range(len(chosen), rows):
        axes[r, 0].set_visible(False)
    _label_axes(axes, chosen, rows)
    _surface_line(axes[2, 1])
    _legend_above(axes[0, 1])
    judged = "" if c is None else (
        f"; leg ends within {length_text(max(e.position_error_m for e in c.leg_ends))} "
        f"(ticks at the time axis), path deviation {length_text(c.tracking.path_deviation_m)}")
    fs = flight.flown_survey
    if fs is not None:
        judged += (f"; flown clearance {fs.clearance_min_m:.3f} m (margin "
                   f"{fs.clearance_margin_m:g} m), coverage {100.0 * fs.coverage:.1f} %")
    fig.suptitle(_wrap_title(
        f"{name}: {flight.control_kind} control, {flight.method} schedule "
        f"({perturbation_text(flight)})\n"
        f"final error {length_text(flight.final_position_error_m)}, "
        f"{math.degrees(flight.final_attitude_error_rad):.3g}°{judged}\n"
        "solid blue simulated, dash-dot red planned on the plan's clock mapped through the "
        "schedule, dotted grey planned at the same t (secondary)", 170), fontsize=10)
    from matplotlib.lines import Line2D

    _scene(ax3, [flight.planned[:3], flight.simulated[:3]], bulb)
    ax3.plot(*flight.planned[:3], "r-.", lw=1.2)
    ax3.plot(*flight.simulated[:3], color="tab:blue", lw=1.2)
    ax3.scatter(*flight.planned[:3, :1], color="black", s=25)
    _scene_legend(ax3, bulb, [Line2D([], [], color="tab:red", ls="-.", label="planned"),
                              Line2D([], [], color="tab:blue", label="simulated")])
    ax3.set_title("flown over planned, 3-D", fontsize=10)
    fig.tight_layout()
    return fig


def _mapped_plan(mc: MonteCarloFlight) -> np.ndarray:
    """The plan (6, S) at the Monte Carlo's sample times on the plan's clock mapped through
    the schedule, as the single flight's plot draws it (issue #22: where the vehicle should
    be at each t; the plan at the same t, which the ramps delay, is not); the plan at the
    same t for the continuous control (no ramps) or without the nominal's comparison."""
    nominal = mc.nominal
    c = nominal.comparison
    if c is None or nominal.control_kind == "continuous":
        return mc.planned
    mapped = np.asarray(c.planned_on_plan_clock, dtype=float)
    if mc.t_s.shape == nominal.t_s.shape and np.array_equal(mc.t_s, nominal.t_s):
        return mapped
    smooth = np.concatenate([mapped[:3], np.unwrap(mapped[3:], axis=1)])  # no ±π jump in between
    out = np.stack([np.interp(mc.t_s, nominal.t_s, row) for row in smooth])
    out[3:] = wrap_angle(out[3:])
    return out


def envelope_plot_png(mc: MonteCarloFlight, name: str, controls: tuple[int, ...] | None = None,
                      survey=None) -> bytes:
    """The Monte-Carlo envelope in the layout of :func:`flight_plot_png`: the 5–95 %
    band of the runs shaded, their median solid blue, the plan dash-dot red, the free
    surface on the depth axes, and the nominal flight's applied control in the first column;
    with a bulb (``survey``, a SurveyReport) the band of the runs' clearance to it with the
    margin takes the first column's last row."""
    from odinc.flight.montecarlo import PERCENTILES, percentiles
    from odinc.report.flight_views import length_text, perturbation_text, relevant_controls

    nominal = mc.nominal
    chosen = relevant_controls(nominal.control) if controls is None else tuple(controls)
    if survey is not None:
        chosen = chosen[:2]
    rows = 3
    fig, axes, _ = _figure(rows)
    t = mc.t_s
    planned = _mapped_plan(mc)
    planned_deg = _angles_deg(planned)
    # Attitudes as the plan plus each run's wrapped deviation: percentiles are then free of
    # the ±180° cut.
    deviation = euler_difference(mc.simulated[3:], planned[3:, :, None])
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
            ax.plot(t, plan, "r-.", lw=1.2, label="planned (mapped clock)"
                    if planned is not mc.planned else "planned")
    for r in range(len(chosen), rows):
        axes[r, 0].set_visible(survey is not None and r == 2)
    _label_axes(axes, chosen, rows)
    if survey is not None:
        from odinc.model.bulb import clearance

        setup = survey.setup
        gaps = np.array([clearance(setup.bulb, mc.simulated[:3, :, k], setup.vehicle_radius_m).clearance_m
                         for k in range(mc.simulated.shape[2])])  # (R, S)
        band = np.percentile(gaps, PERCENTILES, axis=0)
        ax = axes[2, 0]
        ax.fill_between(t, band[0], band[2], color="tab:blue", alpha=0.25, lw=0)
        ax.plot(t, band[1], color="tab:blue", lw=1.2)
        ax.axhline(setup.clearance_margin_m, color="tab:red", lw=1.0, ls="--", label="margin")
        ax.axhline(0.0, color="black", lw=0.8)
        ax.set_ylabel("Clearance to the ship (m)")
        ax.legend(loc="best", fontsize=8)
    _surface_line(axes[2, 1])
    _legend_above(axes[0, 1])
    p50 = percentiles(mc.final_position_error_m)
    a50 = np.degrees(percentiles(mc.final_attitude_error_rad))
    fig.suptitle(_wrap_title(
        f"{name}: {nominal.control_kind} control, Monte Carlo of {mc.runs} runs (seed {mc.seed}; "
        f"{perturbation_text(nominal)})\nfinal error median {length_text(p50[1])}, {a50[1]:.3g}°; "
        f"95 % {length_text(p50[2])}, {a50[2]:.3g}°; nominal control in the first column", 150),
        fontsize=11)
    fig.tight_layout()
    return png_bytes(fig, software_metadata=False)


def coverage_plot_figure(report: SurveyReport, title: str):
    """A figure: the bulb's samples coloured seen/unseen with the planned path (3-D view), and
    the surface unrolled (station along the waterline outline × azimuth about the axis).
    """
    FigureCanvasAgg, Figure = _agg()

    from odinc.compiler.survey.clearance import unrolled_surface

    setup, samples, seen = report.setup, report.samples, report.coverage.seen
    unrolled = unrolled_surface(setup, samples)
    outline, azimuth, r = unrolled.outline_m, unrolled.azimuth_deg, unrolled.radius_m

    fig = Figure(figsize=(13, 5.6), dpi=110)
    FigureCanvasAgg(fig)
    fig.suptitle(_wrap_title(f"{title}: coverage {100 * report.coverage.fraction:.1f} % of "
                             f"{setup.bulb.surface_area_m2:.3g} m², clearance min "
                             f"{report.clearance_min_m:.2f} m", 150))
    ax = fig.add_subplot(1, 2, 1, projection="3d")
    pts, path = samples.points_m, report.position_m
    # One collection, so that matplotlib sorts the samples by depth (two would overlap).
    colours = np.where(seen[:, None], [[0.17, 0.63, 0.17, 1.0]], [[0.84, 0.15, 0.16, 1.0]])
    ax.scatter(pts[0], pts[1], pts[2], s=3, c=colours, depthshade=False)
    ax.plot(path[0], path[1], path[2], color="tab:blue", lw=1.0)
    ax.scatter(*path[:, :1], color="black", s=25)
    _scene(ax, [pts, path], setup.bulb, mesh=False)
    from matplotlib.lines import Line2D

    _scene_legend(ax, setup.bulb, [
        Line2D([], [], ls="", marker="o", color="tab:green", label="seen"),
        Line2D([], [], ls="", marker="o", color="tab:red", label="not seen"),
        Line2D([], [], color="tab:blue", label="planned path"),
    ])

    ax2 = fig.add_subplot(1, 2, 2)
    # The seen fraction (by area) of the samples in cells about two sample spacings wide
    # (one spacing aliases with the staggered rings). Towards the tip the rings are short:
    # a column's azimuth is cut into fewer, wider cells there (about four samples each),
    # drawn across the fine cells they span, so that no cell with surface is left blank.
    spacing = 2.0 * setup.sample_spacing_m
    x_edges = np.linspace(0.0, float(outline.max()) + 1e-9,
                          max(2, math.ceil(outline.max() / spacing)) + 1)
    y_edges = np.linspace(-180.0, 180.0, max(4, math.ceil(2.0 * math.pi * r / spacing)) + 1)
    y_mid = 0.5 * (y_edges[:-1] + y_edges[1:])
    column = np.clip(np.searchsorted(x_edges, outline, side="right") - 1, 0, x_edges.size - 2)
    area = np.zeros((x_edges.size - 1, y_edges.size - 1))
    seen_area = np.zeros_like(area)
    for c in range(area.shape[0]):
        here = column == c
        cells = int(np.clip(np.count_nonzero(here) // 4, 1, y_mid.size))
        coarse = np.linspace(-180.0, 180.0, cells + 1)
        a, _ = np.histogram(azimuth[here], coarse, weights=samples.area_m2[here])
        b, _ = np.histogram(azimuth[here & seen], coarse, weights=samples.area_m2[here & seen])
        k = np.clip(np.searchsorted(coarse, y_mid, side="right") - 1, 0, cells - 1)
        area[c], seen_area[c] = a[k], b[k]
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
    return fig


def coverage_plot_png(report: SurveyReport, title: str) -> bytes:
    """The PNG of :func:`coverage_plot_figure`."""
    return png_bytes(coverage_plot_figure(report, title), software_metadata=True)


# --- 3-D scenes, the schedule and the thrusters (issue #11) ---------------------------------
def _wrap_title(text: str, width: int = 120) -> str:
    """A suptitle whose lines fit the figure: each longer line broken at spaces."""
    import textwrap

    return "\n".join(part for line in text.split("\n")
                     for part in (textwrap.wrap(line, width) or [""]))


def _bulb_mesh(bulb, n: int = 24):
    """(x, y, z) grids of the bulb's hemisphere and cylinder side, earth frame (m)."""
    axis = bulb.axis
    up = np.array([0.0, 0.0, -1.0])
    side = np.cross(axis, up)
    phi = np.linspace(0.0, 2.0 * math.pi, 2 * n)
    ring = np.cos(phi)[None, :, None] * up + np.sin(phi)[None, :, None] * side  # (1, P, 3)
    polar = np.linspace(0.0, 0.5 * math.pi, n // 2)[:, None, None]
    nose = bulb.nose_m + bulb.radius_m * (np.cos(polar) * axis + np.sin(polar) * ring)
    a = np.linspace(-bulb.length_m, 0.0, 2)[:, None, None]
    cylinder = bulb.nose_m + a * axis + bulb.radius_m * ring
    return [tuple(m[..., i] for i in range(3)) for m in (nose, cylinder)]


def _scene(ax, paths, bulb=None, mesh: bool = True) -> None:
    """A 3-D axes with equal aspect, depth down: the free surface (z = 0) and, with a bulb,
    the bulb (unless not ``mesh``) and the hull plane it joins. ``paths`` are (3, N) arrays
    that must show."""
    pts = np.concatenate([np.asarray(p, dtype=float) for p in paths], axis=1)
    if bulb is not None:
        for grid in _bulb_mesh(bulb) if mesh else ():
            ax.plot_surface(*grid, color="0.55", alpha=0.35, linewidth=0, shade=True)
        ends = bulb.nose_m[:, None] + np.array([[-bulb.length_m, bulb.radius_m]]) * bulb.axis[:, None]
        pts = np.concatenate([pts, ends, bulb.nose_m[:, None] + bulb.radius_m * np.eye(3),
                              bulb.nose_m[:, None] - bulb.radius_m * np.eye(3)], axis=1)
    lo, hi = pts.min(axis=1), pts.max(axis=1)
    lo[2], hi[2] = min(lo[2], 0.0), max(hi[2], 0.0)  # the surface is always in view
    half = 0.5 * max(float(np.max(hi - lo)), 0.5) * 1.1
    mid = 0.5 * (lo + hi)
    u = np.linspace(-half, half, 2)
    gx, gy = np.meshgrid(mid[0] + u, mid[1] + u)
    ax.plot_surface(gx, gy, np.zeros_like(gx), color="tab:cyan", alpha=0.15, linewidth=0)
    if bulb is not None:  # the hull plane: vertical, ⟂ the axis, where the cylinder joins the hull
        base = bulb.nose_m - bulb.length_m * bulb.axis
        side = np.array([-bulb.axis[1], bulb.axis[0], 0.0])
        s, z = np.meshgrid(u, np.array([0.0, mid[2] + half]))
        ax.plot_surface(base[0] + s * side[0], base[1] + s * side[1], z, color="tab:brown",
                        alpha=0.2, linewidth=0)
    ax.set_xlim(mid[0] - half, mid[0] + half)
    ax.set_ylim(mid[1] - half, mid[1] + half)
    ax.set_zlim(mid[2] + half, mid[2] - half)  # z down: deeper is lower on the page
    ax.set_box_aspect((1.0, 1.0, 1.0))
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_zlabel("depth z (m, down)")
    ax.view_init(elev=22, azim=-125)


def _scene_legend(ax, bulb, extra) -> None:
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    handles = list(extra) + [Patch(color="tab:cyan", alpha=0.3, label="free surface z = 0")]
    if bulb is not None:
        handles += [Patch(color="0.55", alpha=0.5, label="bulb"),
                    Patch(color="tab:brown", alpha=0.4, label="hull plane")]
    handles.append(Line2D([], [], ls="", marker="o", color="black", label="start"))
    ax.legend(handles=handles, loc="upper left", fontsize=8)


def plan_plot_figure(t_s: np.ndarray, rotation: np.ndarray, position_m: np.ndarray, name: str,
                     bulb=None, every_s: float = 5.0):
    """The planned path in 3-D (equal aspect, depth down) with ODIN's body axes every
    ``every_s`` seconds (x red, y green, z blue), the free surface and, with a bulb, the
    bulb and the hull plane. Returns the matplotlib Figure (:func:`plan_plot_png` saves it).

    Parameters
    ----------
    t_s : (K,)
    rotation : (3, 3, K)
    position_m : (3, K)
    bulb : odinc.model.bulb.Bulb, optional
    """
    FigureCanvasAgg, Figure = _agg()
    from matplotlib.lines import Line2D

    fig = Figure(figsize=(7.5, 6.5), dpi=100)
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(1, 1, 1, projection="3d")
    _scene(ax, [position_m], bulb)
    ax.plot(*position_m, color="tab:blue", lw=1.2)
    ax.scatter(*position_m[:, :1], color="black", s=25)
    span = float(np.ptp(position_m, axis=1).max()) if position_m.shape[1] > 1 else 0.0
    arrow = max(0.3, 0.08 * span)
    marks, spacing = _triad_marks(t_s, position_m, every_s, arrow)
    for column, colour in enumerate(("tab:red", "tab:green", "tab:blue")):
        d = rotation[:, column, marks] * arrow
        ax.quiver(*position_m[:, marks], *d, color=colour, lw=0.9, arrow_length_ratio=0.25)
    _scene_legend(ax, bulb, [Line2D([], [], color="tab:blue", label="planned path"),
                             Line2D([], [], color="tab:red", label=f"body x {spacing}")])
    ax.set_title(_wrap_title(f"{name}: planned path, {t_s[-1] - t_s[0]:g} s "
                             f"(body axes x red, y green, z blue)", 70), fontsize=10)
    fig.tight_layout()
    return fig


#: At most this many body-axis triads on a plan plot (a full survey had about 220).
MAX_TRIADS = 30


def _triad_marks(t_s: np.ndarray, position_m: np.ndarray, every_s: float, arrow_m: float):
    """The samples where the plan plot draws body axes, and how they are spaced (for the
    legend): along the path, at least two arrow lengths apart and at most
    :data:`MAX_TRIADS` in all, so that a long survey is not a thicket of arrows; a mission
    that barely moves (rotations in place) gets them every ``every_s`` seconds instead.

    Returns (marks, text): indices into ``t_s`` (increasing, the start included) and e.g.
    ``"every 1.5 m along the path"``."""
    steps = np.linalg.norm(np.diff(position_m, axis=1), axis=0)
    arc = np.concatenate([[0.0], np.cumsum(steps)])
    length = float(arc[-1])
    if length < 2.0 * arrow_m:
        marks = np.unique(np.searchsorted(t_s, np.arange(t_s[0], t_s[-1] + 1e-9, every_s)))
        marks = marks[marks < t_s.size]
        stride = max(1, -(-marks.size // MAX_TRIADS))
        return marks[::stride], f"every {every_s * stride:g} s"
    spacing = max(2.0 * arrow_m, length / (MAX_TRIADS - 1))  # the start and the end included
    marks = np.unique(np.searchsorted(arc, np.arange(0.0, length + 1e-9, spacing)))
    return marks[marks < t_s.size], f"every {spacing:.2g} m along the path"


def plan_plot_png(*args, **kwargs) -> bytes:
    """:func:`plan_plot_figure` as PNG bytes."""
    return png_bytes(plan_plot_figure(*args, **kwargs), software_metadata=False)


def schedule_plot_figure(t_s: np.ndarray, wrench: np.ndarray, name: str, note: str = ""):
    """The upload schedule (6-D, ODIN interpolates linearly between knots): one panel per
    component of σ, the knots marked. Returns the Figure."""
    FigureCanvasAgg, Figure = _agg()

    from odinc.report.flight_views import CONTROL_NAMES, CONTROL_UNITS

    fig = Figure(figsize=(11, 6), dpi=100)
    FigureCanvasAgg(fig)
    axes = fig.subplots(2, 3, sharex=True)
    for i, ax in enumerate(axes.ravel()):
        ax.plot(t_s, wrench[i], color="tab:blue", lw=1.2, marker="o", ms=2.5)
        ax.axhline(0.0, color="0.6", lw=0.6)
        ax.set_ylabel(f"{CONTROL_NAMES[i]} ({CONTROL_UNITS[i]})")
        ax.grid(True, lw=0.3, alpha=0.6)
        _min_span(ax, _MIN_SPAN[2])
    for ax in axes[1]:
        ax.set_xlabel("Time (s)")
    fig.suptitle(_wrap_title(f"{name}: upload schedule, {t_s.size} knots over {t_s[-1]:g} s"
                             f"{note} (linear between knots)", 110), fontsize=11)
    fig.tight_layout()
    return fig


def thrusters_plot_figure(names, t_s: np.ndarray, thrust_n: np.ndarray, voltage_v: np.ndarray,
                          thrust_range_n: np.ndarray, voltage_range_v: np.ndarray,
                          failed: np.ndarray, name: str):
    """Each thruster's thrust and voltage against its range: one row per thruster, the
    range's ends dashed, the samples outside the thrust range (saturation) shaded red, a
    failed thruster greyed and labelled FAILED. Returns the Figure.

    Parameters
    ----------
    names : length n
    t_s : (S,)
    thrust_n, voltage_v : (n, S)
    thrust_range_n, voltage_range_v : (n, 2)
        Each curve's ends.
    failed : (n,) bool
    """
    FigureCanvasAgg, Figure = _agg()

    n = len(names)
    fig = Figure(figsize=(11, 1.35 * n + 1.0), dpi=100)
    FigureCanvasAgg(fig)
    axes = fig.subplots(n, 2, sharex=True, squeeze=False)
    for i, label in enumerate(names):
        lo, hi = thrust_range_n[i]
        outside = (thrust_n[i] < lo - 1e-9) | (thrust_n[i] > hi + 1e-9)
        for col, (values, (vlo, vhi), unit) in enumerate(
                ((thrust_n[i], (lo, hi), "N"), (voltage_v[i], voltage_range_v[i], "V"))):
            ax = axes[i, col]
            ax.plot(t_s, values, color="0.6" if failed[i] else "tab:blue", lw=1.0)
            for bound in (vlo, vhi):
                ax.axhline(bound, color="tab:red", lw=0.7, ls="--")
            if outside.any():
                ax.fill_between(t_s, 0, 1, where=outside, color="tab:red", alpha=0.2, lw=0,
                                transform=ax.get_xaxis_transform(), step="mid")
            ax.set_ylabel(f"{label} ({unit})")
            ax.grid(True, lw=0.3, alpha=0.6)
            if failed[i]:
                ax.set_facecolor("0.93")
                ax.text(0.5, 0.5, "FAILED", transform=ax.transAxes, ha="center", va="center",
                        color="tab:red", fontsize=12, fontweight="bold")
    axes[0, 0].set_title("thrust (N); dashed: the curve's range", fontsize=9)
    axes[0, 1].set_title("voltage (V); red shading: saturated", fontsize=9)
    for ax in axes[-1]:
        ax.set_xlabel("Time (s)")
    down = [str(x) for x, f in zip(names, failed) if f]
    fig.suptitle(_wrap_title(f"{name}: thrust and voltage per thruster; failed: "
                             f"{', '.join(down) if down else 'none'}", 110), fontsize=11)
    fig.tight_layout()
    return fig


def figure_png(fig, dpi: float | None = None) -> bytes:
    """A figure of this module as PNG bytes (no matplotlib version in them), at the
    figure's resolution or ``dpi`` (the README's images are smaller)."""
    return png_bytes(fig, software_metadata=False, dpi=dpi)
