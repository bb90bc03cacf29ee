"""Whole-process cost of the shooting fit against its baselines (issues #23 and #25), the
pairs alternated in one run (A B A B ...), the best of each, their ratios; figures only.

1. ``odinc compile missions/bulb/full-survey.yaml`` vs ``odinc simulate ... --method impulse``
   (issue #23: ≤ 2×; the baseline includes planning);
2. ``odinc plan missions/bulb/full-survey.yaml`` vs ``plan --method impulse`` (≤ 1.2×; plan
   previews without fitting);
3. shooting ``compile`` of a generated N-leg mission vs a 10-leg one, per leg (≤ 1.2×;
   ``--legs``, default 1000);
4. a 1 h hold then a 1 m translate, ``compile --allow-deviation``: wall time and peak RSS
   (issue #25: ≤ 10 s, ≤ 400 MB), and the refusals of a 12 h hold and of 5000 holds of
   0.01 s (≤ about 1 s after planning);
5. ``odinc compile missions/bulb/full-survey.yaml --workers 2`` vs ``--workers 1`` (issue #23,
   item 3: ≤ 0.6×), and whether the two wrote the same bytes; with ``--profile``, where the
   fit's time goes: the batches that ``--workers`` sends out against the solves leg by leg
   that stay in order (Amdahl's bound on what two workers can give).

    PYTHONPATH=. python benchmarks/bench_fit_cost.py [--repeat 2] [--legs 1000] [--only 1,2,3,4,5]
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # as the odinc command (odinc/cli/__init__.py)
sys.path.insert(0, str(Path(__file__).resolve().parent))
from generated import many_legs

ROOT = Path(__file__).resolve().parent.parent
SURVEY = str(ROOT / "missions" / "bulb" / "full-survey.yaml")


def run(args: list[str], cwd: Path) -> tuple[float, float, int]:
    """Wall seconds, peak RSS (MB) and exit code of ``odinc ARGS`` in its own process."""
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1")
    start = time.perf_counter()
    proc = subprocess.Popen([sys.executable, "-m", "odinc", *args], cwd=cwd, env=env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    _, status, usage = os.wait4(proc.pid, 0)
    wall = time.perf_counter() - start
    proc.returncode = os.waitstatus_to_exitcode(status)
    return wall, usage.ru_maxrss / 1024.0, proc.returncode


def alternated(a: list[str], b: list[str], repeat: int, cwd: Path) -> tuple[float, float]:
    best_a = best_b = float("inf")
    for _ in range(repeat):
        best_a = min(best_a, run(a, cwd)[0])
        best_b = min(best_b, run(b, cwd)[0])
    return best_a, best_b


def load() -> str:
    return " ".join(f"{x:.2f}" for x in os.getloadavg())


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n", 1)[0])
    ap.add_argument("--repeat", type=int, default=2)
    ap.add_argument("--legs", type=int, default=1000)
    ap.add_argument("--only", default="1,2,3,4,5")
    args = ap.parse_args()
    parts = {int(x) for x in args.only.split(",")}
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        print(f"load average at start: {load()} (2 cores)")
        if 1 in parts:
            c, s = alternated(["compile", SURVEY, "-o", "out"],
                              ["simulate", SURVEY, "--method", "impulse"], args.repeat, work)
            print(f"1. full survey: compile {c:.1f} s, simulate --method impulse {s:.1f} s: "
                  f"ratio {c / s:.2f} (target <= 2)  [load {load()}]")
        if 2 in parts:
            p, i = alternated(["plan", SURVEY], ["plan", SURVEY, "--method", "impulse"],
                              args.repeat, work)
            print(f"2. full survey: plan {p:.2f} s, plan --method impulse {i:.2f} s: "
                  f"ratio {p / i:.2f} (target <= 1.2)  [load {load()}]")
        if 3 in parts:
            (work / "big.yaml").write_text(many_legs(args.legs, "shooting"))
            (work / "small.yaml").write_text(many_legs(10, "shooting"))
            big, small = alternated(["compile", "big.yaml", "-o", "out"],
                                    ["compile", "small.yaml", "-o", "out"], 1, work)
            per_big, per_small = big / args.legs, small / 10
            print(f"3. shooting compile: {args.legs} legs {big:.1f} s ({1000 * per_big:.0f} "
                  f"ms/leg), 10 legs {small:.2f} s ({1000 * per_small:.0f} ms/leg): ratio "
                  f"{per_big / per_small:.2f} (target <= 1.2)  [load {load()}]")
        if 4 in parts:
            hold = ("odinc: 1\nname: hold\nvehicle: {preset: odin}\n"
                    "start: {position_m: [0, 0, 0], attitude_deg: [0, 0, 0]}\nlegs:\n"
                    "  - {kind: hold, duration_s: %g}\n"
                    "  - {kind: translate, delta_m: [1, 0, 0], frame: body, duration_s: 20}\n")
            (work / "h1.yaml").write_text(hold % 3600)
            (work / "h12.yaml").write_text(hold % 43200)
            tiny = ("odinc: 1\nname: tiny\nvehicle: {preset: odin}\n"
                    "start: {position_m: [0, 0, 0], attitude_deg: [0, 0, 0]}\nlegs:\n"
                    + "  - {kind: hold, duration_s: 0.01}\n" * 5000)
            (work / "tiny.yaml").write_text(tiny)
            for label, argv in (("1 h hold, compile --allow-deviation",
                                 ["compile", "h1.yaml", "-o", "out", "--allow-deviation"]),
                                ("12 h hold, compile (refused)", ["compile", "h12.yaml", "-o", "out"]),
                                ("5000 holds of 0.01 s, check (refused)", ["check", "tiny.yaml"]),
                                ("5000 holds of 0.01 s, check --method impulse",
                                 ["check", "tiny.yaml", "--method", "impulse"])):
                wall, rss, code = run(argv, work)
                print(f"4. {label}: {wall:.1f} s, peak RSS {rss:.0f} MB, exit {code}  "
                      f"[load {load()}]")

        if 5 in parts:
            one, two = alternated(["compile", SURVEY, "-o", "w1", "--workers", "1"],
                                  ["compile", SURVEY, "-o", "w2", "--workers", "2"], args.repeat, work)
            same = all((work / "w1" / f.name).read_bytes() == f.read_bytes()
                       for f in (work / "w2").iterdir())
            print(f"5. full survey compile: --workers 2 {two:.1f} s, --workers 1 {one:.1f} s: "
                  f"ratio {two / one:.2f} (target <= 0.6); outputs identical: {same}  "
                  f"[load {load()}]")
            _fit_phases()


def _fit_phases() -> None:
    """The full survey's fit in this process, timed by part: what ``--workers`` sends out
    (the first flights and Jacobians, the tracking of each chunk of legs, the deviation
    flights) and the solves leg by leg, which stay in order; Amdahl's bound for two workers
    (the tracking overlaps the solves, the rest waits for its batches)."""
    from odinc.compiler.pipeline import compile_mission
    from odinc.compiler.shooting import deviation, fit, order
    from odinc.mission.load import load_mission

    spent: dict[str, float] = {}

    def timing(module, name: str) -> None:
        f = getattr(module, name)

        def timed(*a, **k):
            t = time.perf_counter()
            try:
                return f(*a, **k)
            finally:
                spent[name] = spent.get(name, 0.0) + time.perf_counter() - t
        setattr(module, name, timed)
    for name in ("_start", "solve_legs"):
        timing(fit, name)
    timing(order, "_track_job")
    timing(order, "_deviation_job")  # a chunk's deviations, flown within solve_legs
    timing(deviation, "leg_deviations")  # imported where it is called: the patch is seen
    compile_mission(load_mission(SURVEY).mission)
    ordered = spent["solve_legs"] - spent["_track_job"] - spent.get("_deviation_job", 0.0)
    batched = spent["_start"] + spent["_track_job"] + spent["leg_deviations"]
    # The chunks' deviation jobs overlap the solves as their tracking does; the rest of the
    # deviations (the repair pass's, or all legs' without tracking) wait for their batches.
    beside = spent["_track_job"] + spent.get("_deviation_job", 0.0)
    waited = spent["_start"] + spent["leg_deviations"] - spent.get("_deviation_job", 0.0)
    two = max(ordered, beside / 2) + waited / 2
    print(f"   the fit in this process: batched {batched:.2f} s (first flights and Jacobians "
          f"{spent['_start']:.2f}, tracking {spent['_track_job']:.2f}, deviations "
          f"{spent['leg_deviations']:.2f}), solves in order {ordered:.2f} s: two workers at best "
          f"{two / (ordered + batched):.2f} of the fit")


if __name__ == "__main__":
    main()
