"""odinc/report/plots.py: every figure, drawn on an Agg canvas (no pyplot state).

The figures of each kind are drawn once per module (at half size for their PNGs); the
coverage map reuses the session's compile of the shipped bulb missions. The new checks
of the module's own helpers draw at most one tiny figure.
"""

from __future__ import annotations

import io
import zlib

import numpy as np
import pytest
from conftest import PAPER, ROOT, compiled_shipped, mission

from odinc.report import plots
from odinc.report.plots import MAX_TRIADS, _triad_marks, _wrap_title

#: The module reads the full survey's shooting fit: it is computed beside the tests
#: (tests/conftest.py, lane_fit).
pytestmark = pytest.mark.shipped_fits

NAMES = ("H1", "H2", "H3", "H4", "V1", "V2", "V3", "V4")


def _png_facts(png: bytes):
    import matplotlib.image

    image = matplotlib.image.imread(io.BytesIO(png), format="png")
    rgb = image[..., :3]
    return image.shape[1], image.shape[0], float(np.mean(np.any(rgb < 0.9, axis=2)))


@pytest.fixture(scope="module")
def figures():
    """Every plot kind, drawn once: name -> (Figure, PNG bytes). The bulb mission is the
    pool bulb's top pass: a settle to 20° of pitch and 4 m astern, Eq. 18 schedule."""
    from odinc.compiler.build import survey_setup
    from odinc.compiler.pipeline import compile_mission
    from odinc.compiler.survey.clearance import sample_poses
    from odinc.flight.fly import fly

    top_pass = mission([{"kind": "settle", "attitude_deg": [0, -20, 0], "duration_s": 4},
                        {"kind": "translate", "delta_m": [-4, 0, 0], "duration_s": 12}],
                       name="bulbpass", bulb="pool_scale", start={"position_m": [0, 0, 1.5]})
    bulb_compiled = compile_mission(top_pass, coverage=False)  # the plot needs no coverage
    ex1 = compiled_shipped(ROOT / "missions" / "paper" / "example1-surge.yaml")
    bulb = survey_setup(top_pass).bulb
    out = {}
    t, rot, pos, _ = sample_poses(bulb_compiled.plan)
    out["plan-bulb"] = plots.plan_plot_figure(t, rot, pos, "pass", bulb)
    s = ex1.schedule
    out["schedule"] = plots.schedule_plot_figure(s.t_s, s.wrench, "example1-surge")
    th, layout = ex1.thrusts, ex1.layout
    failed = layout.failed.copy()
    failed[1] = True
    thrust = th.thrust_n.copy()
    thrust[0, 5:9] = 100.0  # beyond H1's 55 N: saturation to shade
    out["thrusters"] = plots.thrusters_plot_figure(
        th.names, th.t_s, thrust, th.voltage_v,
        np.array([[c.thrust_min_n, c.thrust_max_n] for c in layout.curves]),
        np.array([[c.voltage_min_v, c.voltage_max_v] for c in layout.curves]), failed, "ex1")
    # Example 1 flown: a scene without a bulb (the plan plot has one)
    out["flight"] = plots.flight_plot_figure(fly(ex1, "pwc"), "example1-surge")
    return {k: (fig, plots.figure_png(fig, dpi=50)) for k, fig in out.items()}  # half size: faster


def _check_scene(ax, with_bulb: bool) -> None:
    assert ax.name == "3d" and ax.get_zlabel() == "depth z (m, down)"
    lo, hi = ax.get_zlim()
    assert lo > hi  # depth down
    spans = [abs(np.diff(f())[0]) for f in (ax.get_xlim, ax.get_ylim, ax.get_zlim)]
    assert spans == pytest.approx([spans[0]] * 3)  # equal aspect
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert "free surface z = 0" in labels
    assert ("bulb" in labels) == with_bulb and ("hull plane" in labels) == with_bulb


def test_plan_plot_is_3d_equal_aspect_depth_down(figures):
    for key in ("plan-bulb",):
        fig, png = figures[key]
        (ax,) = fig.axes
        _check_scene(ax, with_bulb=True)
        assert len(ax.lines) == 1 and "planned path" in ax.get_title()
        width, height, ink = _png_facts(png)
        assert (width, height) == (375, 325) and 0.05 < ink < 0.9


def test_schedule_plot(figures):
    fig, png = figures["schedule"]
    assert len(fig.axes) == 6
    assert [ax.get_ylabel() for ax in fig.axes] == ["X (N)", "Y (N)", "Z (N)", "K (N m)", "M (N m)", "N (N m)"]
    x, _ = fig.axes[0].lines[0].get_data()
    assert len(x) == 6  # the knots
    assert _png_facts(png)[:2] == (550, 300) and _png_facts(png)[2] > 0.02


def test_thrusters_plot_marks_failed_and_shades_saturation(figures):
    fig, png = figures["thrusters"]
    assert len(fig.axes) == 16
    assert [fig.axes[2 * i].get_ylabel() for i in range(8)] == [f"{n} (N)" for n in NAMES]
    h2 = fig.axes[2]
    assert any(t.get_text() == "FAILED" for t in h2.texts) and not any(t.get_text() == "FAILED" for t in fig.axes[0].texts)
    assert len(fig.axes[0].collections) == 1 and len(fig.axes[4].collections) == 0  # H1 shaded, H3 not
    assert "failed: H2" in fig._suptitle.get_text()
    width, _, ink = _png_facts(png)
    assert width == 550 and ink > 0.05


def test_flight_plot_has_the_grid_and_the_3d_overlay(figures):
    fig, png = figures["flight"]
    grid = [ax for ax in fig.axes if ax.name != "3d"]
    (scene,) = [ax for ax in fig.axes if ax.name == "3d"]
    assert len(grid) == 9
    z_panel = next(ax for ax in grid if ax.get_ylabel() == "z (m, down)")
    assert z_panel.yaxis_inverted()
    assert len(scene.lines) == 2
    _check_scene(scene, with_bulb=False)
    title = fig._suptitle.get_text()
    assert max(len(line) for line in title.splitlines()) <= 170
    width, height, ink = _png_facts(png)
    assert (width, height) == (925, 435) and ink > 0.05


@pytest.mark.parametrize("stem", ["strategy3-concatenated", "full-survey"])
def test_the_unrolled_coverage_map_has_no_blank_cell(stem):
    """Issue 11: the tip columns of the unrolled map had empty cells (the rings there are
    shorter than the map's fine azimuth cells). Each column is now cut into as many azimuth
    cells as its samples fill (about four each), so every drawn cell holds surface: the
    colour mesh has no masked value, and every value is a fraction in [0, 1]."""
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib import pyplot as plt

    from odinc.report.plots import coverage_plot_figure

    compiled = compiled_shipped(ROOT / "missions" / "bulb" / f"{stem}.yaml")
    fig = coverage_plot_figure(compiled.survey, stem)
    try:
        mesh = fig.axes[1].collections[0]
        values = mesh.get_array()
        assert np.ma.count_masked(values) == 0
        assert float(values.min()) >= 0.0 and float(values.max()) <= 1.0 + 1e-12
    finally:
        plt.close(fig)


# --- the module's own helpers --------------------------------------------------------------------
def _straight(length_m: float, duration_s: float = 20.0, samples: int = 201):
    t = np.linspace(0.0, duration_s, samples)
    position = np.zeros((3, samples))
    position[0] = np.linspace(0.0, length_m, samples)
    return t, position


def test_body_axes_are_marked_along_the_path_two_arrow_lengths_apart():
    """10 m in 200 steps of 5 cm with 0.3 m arrows: every max(2 × 0.3, 10 / 29) = 0.6 m,
    so at 0, 0.6, ..., 9.6 m: 17 marks, every 12th sample, the start included."""
    marks, text = _triad_marks(*_straight(10.0), every_s=5.0, arrow_m=0.3)
    assert marks.tolist() == list(range(0, 193, 12)) and text == "every 0.6 m along the path"


@pytest.mark.parametrize("length_m", [100.0, 37.0, 1234.5])
def test_a_long_path_gets_at_most_max_triads(length_m):
    """100 m with 0.3 m arrows: spacing 100 / 29 m, so that the marks at 0 and at the end
    are 30 = MAX_TRIADS in all (100 / 30 m gave 31: the end counted one too many)."""
    marks, text = _triad_marks(*_straight(length_m, samples=2001), every_s=5.0, arrow_m=0.3)
    assert marks.size == MAX_TRIADS and marks[0] == 0 and marks[-1] == 2000
    assert text == f"every {length_m / (MAX_TRIADS - 1):.2g} m along the path"


def test_a_mission_that_barely_moves_is_marked_in_time():
    """A rotation in place (no path two arrows long): every 5 s of 20 s, 5 marks; a
    thousand seconds at every 5 s would be 201 marks: every 7th (35 s), 29 of them."""
    t, still = _straight(0.0)
    marks, text = _triad_marks(t, still, every_s=5.0, arrow_m=0.3)
    assert marks.tolist() == [0, 50, 100, 150, 200] and text == "every 5 s"
    long_t = np.arange(0.0, 1000.0 + 1e-9, 0.5)
    marks, text = _triad_marks(long_t, np.zeros((3, long_t.size)), every_s=5.0, arrow_m=0.3)
    assert marks.size == 29 <= MAX_TRIADS and text == "every 35 s" and marks[0] == 0


def test_a_suptitle_is_wrapped_at_spaces_and_keeps_its_lines():
    text = "first line\n" + " ".join(["word"] * 40) + "\n\nlast"
    wrapped = _wrap_title(text, 30)
    lines = wrapped.split("\n")
    assert lines[0] == "first line" and lines[-2:] == ["", "last"]
    assert all(len(line) <= 30 for line in lines)
    assert " ".join(lines[1:-2]) == " ".join(["word"] * 40)


def _text_chunks(png: bytes) -> dict[bytes, bytes]:
    """The PNG's tEXt chunks, keyword -> text."""
    out, at = {}, 8
    while at < len(png):
        size = int.from_bytes(png[at:at + 4], "big")
        kind, data = png[at + 4:at + 8], png[at + 8:at + 8 + size]
        if kind == b"tEXt":
            key, _, value = data.partition(b"\0")
            out[key] = value
        assert zlib.crc32(kind + data) == int.from_bytes(png[at + 8 + size:at + 12 + size], "big")
        at += 12 + size
    return out


def test_the_png_names_matplotlib_only_when_asked_and_takes_the_dpi():
    """One tiny figure: ``software_metadata`` keeps matplotlib's Software chunk (with its
    version), without it there is none; ``dpi`` scales the pixels (1 × 0.5 in at 40 dpi
    is 40 × 20)."""
    import matplotlib
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(1.0, 0.5), dpi=20)
    FigureCanvasAgg(fig)
    fig.add_subplot(1, 1, 1).plot([0, 1], [1, 0])
    named = plots.png_bytes(fig, software_metadata=True)
    assert matplotlib.__version__.encode() in _text_chunks(named)[b"Software"]
    plain = plots.figure_png(fig, dpi=40)
    assert b"Software" not in _text_chunks(plain)
    assert (int.from_bytes(plain[16:20], "big"), int.from_bytes(plain[20:24], "big")) == (40, 20)
    assert plots.figure_png(fig) == plots.png_bytes(fig, software_metadata=False)


def test_a_matplotlib_users_environment_cannot_fail_a_plot(tmp_path):
    """The plots draw on the Agg canvas directly: ``MPLBACKEND=garbage`` (matplotlib's import
    refuses it: exit 3 before) and an unusable ``MPLCONFIGDIR`` (matplotlib's own warnings
    on stderr before) give the same plot, exit 0, nothing on stderr (found by an attack).
    In a process of its own: this one has imported matplotlib already."""
    import os
    import subprocess
    import sys

    env = dict(os.environ, MPLBACKEND="garbage", MPLCONFIGDIR="/proc/odinc-no-such-dir")
    plots = []
    for name, extra in (("bad.png", env), ("good.png", dict(os.environ))):
        r = subprocess.run([sys.executable, "-m", "odinc", "table",
                            str(PAPER / "example1-surge.yaml"), "--plot", str(tmp_path / name)],
                           env=extra, capture_output=True, text=True, timeout=120, check=False)
        assert r.returncode == 0 and r.stderr == "", r.stderr
        plots.append((tmp_path / name).read_bytes())
    assert plots[0] == plots[1]


def test_the_depth_panel_shows_the_surface_and_a_hold_off_the_frame():
    """A hold at 1.5 m spans millimetres: the panel, widened to show the surface at 0, pads
    5 % of what it shows (0 .. 1.5 m: 0.075 m), so the trace is off the frame (the pad was
    5 % of the data's span and the trace sat on the edge; found by an attack)."""
    from matplotlib.figure import Figure

    ax = Figure().add_subplot()
    ax.plot([0.0, 10.0], [1.5, 1.5001])
    ax.invert_yaxis()
    plots._surface_line(ax)
    bottom, top = ax.get_ylim()
    assert top < 0.0 and bottom > 1.5001
    assert bottom - 1.5001 >= 0.05 * 1.5 - 1e-3
    assert -top >= 0.05 * 1.5 - 1e-3
