"""Make the README's images, one of each plot kind, under docs/images/ (re-runnable).

    python docs/make_images.py

Each image is drawn by the function the command line uses (odinc/report/plots.py), on a
shipped mission, at a small resolution so that the repository stays light. The Monte
Carlo uses a fixed seed, so the images change only when odinc's output does.
"""

from __future__ import annotations

import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
OUT = ROOT / "docs" / "images"
DPI = 60


def main() -> None:
    import numpy as np

    from odinc.compiler.pipeline import compile_mission
    from odinc.compiler.survey.clearance import sample_poses
    from odinc.flight.fly import fly
    from odinc.flight.montecarlo import fly_monte_carlo
    from odinc.mission.load import load_mission
    from odinc.report import plots

    OUT.mkdir(parents=True, exist_ok=True)

    def compiled(rel: str, **changes):
        mission = load_mission(ROOT / rel).mission
        if changes:
            mission = mission.model_copy(update=changes)
        return compile_mission(mission)

    def write(name: str, png: bytes) -> None:
        (OUT / name).write_bytes(png)
        print(f"wrote docs/images/{name} ({len(png) / 1024:.0f} KB)")

    bulb3 = compiled("missions/bulb/strategy3-concatenated.yaml")
    bulb = bulb3.survey.setup.bulb
    t, rot, pos, _ = sample_poses(bulb3.plan)
    write("plan.png", plots.figure_png(plots.plan_plot_figure(t, rot, pos, "bulb-strategy3-concatenated", bulb), DPI))
    s1 = compiled("missions/paper/strategy1-semicircle.yaml")
    sched = s1.schedule
    write("table.png", plots.figure_png(plots.schedule_plot_figure(
        sched.t_s, sched.wrench, "strategy1-semicircle", f", {s1.method}"), DPI))
    from odinc.mission.schema import ThrustersSpec

    failed = load_mission(ROOT / "missions/paper/example1-surge.yaml").mission.model_copy(
        update={"thrusters": ThrustersSpec.model_validate({"preset": "odin8", "failed": ["H2"]})})
    c = compile_mission(failed)
    th, layout = c.thrusts, c.layout
    write("table-thrusters.png", plots.figure_png(plots.thrusters_plot_figure(
        th.names, th.t_s, th.thrust_n, th.voltage_v,
        np.array([[u.thrust_min_n, u.thrust_max_n] for u in layout.curves]),
        np.array([[u.voltage_min_v, u.voltage_max_v] for u in layout.curves]),
        layout.failed, "example1-surge, H2 failed"), DPI))
    flight = fly(bulb3, "pwc")
    write("simulate.png", plots.figure_png(plots.flight_plot_figure(
        flight, "bulb-strategy3-concatenated", None, bulb), DPI))
    ex1 = compiled("missions/paper/example1-surge.yaml")
    mc = fly_monte_carlo(ex1, "pwc", runs=40, seed=1)
    write("simulate-monte-carlo.png", plots.envelope_plot_png(mc, "example1-surge"))
    write("coverage.png", plots.coverage_plot_png(bulb3.survey, "bulb-strategy3-concatenated"))


if __name__ == "__main__":
    main()
