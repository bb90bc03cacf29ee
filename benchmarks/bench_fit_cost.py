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
   0.01 s (≤ about 1 s after planning).

``--workers`` (issue #23, item 3) is not implemented on this branch; nothing is printed for it.

    PYTHONPATH=. python benchmarks/bench_fit_cost.py [--repeat 2] [--legs 1000] [--only 1,2,3,4]
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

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
    ap.add_argument("--only", default="1,2,3,4")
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


if __name__ == "__main__":
    main()
