"""What the on-board loops buy in real water (issue #22): figures only, never assertions.

``python benchmarks/bench_uncertainty.py table`` prints docs/uncertainty.md's table: the
95th percentiles of the final depth, horizontal and attitude errors (at the last leg end) and
of the path deviation, the contact runs and the 95 % upper bound on the contact probability,
for open loop, the attitude + depth loops, and those plus a position fix, on Strategy Three
(``--uncertainty pool --monte-carlo 300 --seed 7``) and on the full survey (``--uncertainty
harbour --monte-carlo 200 --seed 3``), each one ``odinc simulate --format json`` run (the
full survey's take minutes each: run it once, with ``nice``).

``python benchmarks/bench_uncertainty.py cost`` prints the Monte Carlo's per-run cost with
the loops against open loop, (CPU time of N = 2n runs − of N = n runs) / n, so the nominal
flight, the reference and start-up cancel, alternated open/loops in one run; and the peak
memory (ru_maxrss of a fresh process) for N = 256 and N = 1024 (1 and 4 chunks): flat in N.

Both print the date and the machine's load (``os.getloadavg``).
"""

from __future__ import annotations

import datetime
import json
import os
import subprocess
import sys

from timing import ROOT, subprocess_env

STRATEGY3 = "missions/bulb/strategy3-concatenated.yaml"
FULL = "missions/bulb/full-survey.yaml"
CONFIGS = (("open loop", ["--feedback", "none"]),
           ("depth, roll, pitch, yaw", ["--feedback", "depth,roll,pitch,yaw"]),
           ("+ position fix 2 Hz", ["--feedback", "depth,roll,pitch,yaw,position",
                                    "--position-fix-hz", "2"]))
HARBOUR = ["--uncertainty", "harbour", "--monte-carlo", "200", "--seed", "3"]
#: (mission, options, top-level keys replaced in a copy of the mission or None, label).
CASES = ((STRATEGY3, ["--uncertainty", "pool", "--monte-carlo", "300", "--seed", "7"], None,
          "strategy3-concatenated.yaml"),
         (FULL, HARBOUR, None, "full-survey.yaml"),
         # The same survey kept 0.4 m from the ship's hull (bulb.hull_standoff_m), for water
         # with a current: the legs nearest the hull otherwise pass 0.15 m from it.
         (FULL, HARBOUR, {"bulb": {"preset": "full_scale", "hull_standoff_m": 0.4}},
          "full-survey.yaml, bulb.hull_standoff_m 0.4"))


def _header() -> None:
    now = datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M UTC")
    load = ", ".join(f"{x:.2f}" for x in os.getloadavg())
    print(f"# {now}; load average {load}; {os.cpu_count()} CPUs")


def _odinc(args: list[str]) -> tuple[dict, int]:
    argv = [sys.executable, "-m", "odinc", "simulate", *args, "--format", "json",
            "--allow-contact"]
    done = subprocess.run(argv, cwd=ROOT, env=subprocess_env(), capture_output=True, text=True,
                          check=False)
    if done.returncode not in (0, 1):
        raise SystemExit(f"{' '.join(argv)}: exit {done.returncode}: {done.stderr}")
    return json.loads(done.stdout), done.returncode


def _variant(mission: str, keys: dict | None, where: str) -> str:
    """The mission, or a copy of it with the top-level ``keys`` replaced, written in ``where``."""
    if keys is None:
        return mission
    import yaml

    data = {**yaml.safe_load((ROOT / mission).read_text()), **keys}
    path = os.path.join(where, os.path.basename(mission))
    with open(path, "w") as fh:
        yaml.safe_dump(data, fh, sort_keys=False)
    return path


def table(missions: list[str]) -> None:
    """``missions``: the cases whose mission or label is among them (all if empty)."""
    import tempfile

    _header()
    print("| mission | loops | depth 95 % (m) | horizontal 95 % (m) | attitude 95 % (deg) "
          "| path deviation 95 % (m) | contact runs | contact p, 95 % upper |")
    print("|---|---|---|---|---|---|---|---|")
    for mission, base, keys, name in CASES:
        if missions and mission not in missions and name not in missions:
            continue
        with tempfile.TemporaryDirectory() as where:
            path = _variant(mission, keys, where)
            for label, extra in CONFIGS:
                _row(name, base, label, _odinc([path, *base, *extra])[0])


def _row(name: str, base: list[str], label: str, data: dict) -> None:
    mc = data["monte_carlo"]
    fe = mc["final_error"]
    print(f"| {name} ({' '.join(base)}) | {label} "
          f"| {fe['depth_m'][2]:.4f} | {fe['horizontal_m'][2]:.4f} "
          f"| {fe['attitude_deg'][2]:.3f} | {mc['path_deviation_m'][2]:.4f} "
          f"| {mc.get('contact_runs', '-')} of {mc['runs']} "
          f"| {mc.get('contact_probability_upper95', float('nan')):.4f} |", flush=True)


_CHILD = """
import resource, sys, time
sys.path.insert(0, {root!r})
from odinc.cli.loading import load_and_compile
from odinc.flight.montecarlo import fly_monte_carlo, MonteCarloSpread
from odinc.flight.fly import Perturbation
from odinc.integrate.feedback import Feedback, Loop, design_gains
from odinc.mission.feedback import DEFAULT_NOISE
from pathlib import Path
_, c = load_and_compile(Path({mission!r}))
loops = None
if {loops!r}:
    loops = Feedback(tuple((n, Loop(*design_gains(c.model, n, 2.0, c.layout), 2.0, *DEFAULT_NOISE[n]))
                           for n in ("depth", "roll", "pitch", "yaw")))
spread = MonteCarloSpread(0.2, 0.1, 0.01, 0.005)
t0 = time.process_time()
fly_monte_carlo(c, "pwc", Perturbation(feedback=loops), runs={runs}, seed=7, spread=spread)
print(time.process_time() - t0, resource.getrusage(resource.RUSAGE_SELF).ru_maxrss)
"""


def _child(mission: str, runs: int, loops: bool) -> tuple[float, int]:
    code = _CHILD.format(root=str(ROOT), mission=str(ROOT / mission), loops=loops, runs=runs)
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, env=subprocess_env(),
                         capture_output=True, text=True, check=True).stdout.split()
    return float(out[0]), int(out[1])


def cost(mission: str, n: int, rounds: int) -> None:
    _header()
    print(f"{mission}: per-run CPU cost (CPU(2n) - CPU(n)) / n, n = {n}, best of {rounds}, "
          "alternated")
    best = {False: float("inf"), True: float("inf")}
    for _ in range(rounds):
        for loops in (False, True):
            small, _ = _child(mission, n, loops)
            large, _ = _child(mission, 2 * n, loops)
            best[loops] = min(best[loops], (large - small) / n)
    print(f"  open loop {1e3 * best[False]:.2f} ms/run; depth, roll, pitch, yaw loops "
          f"{1e3 * best[True]:.2f} ms/run; ratio {best[True] / best[False]:.2f}")
    for runs in (256, 1024):
        _, rss = _child(mission, runs, True)
        print(f"  peak memory with the loops, N = {runs}: {rss / 1024:.0f} MB")


if __name__ == "__main__":
    what = sys.argv[1] if len(sys.argv) > 1 else "table"
    if what == "table":
        table(sys.argv[2:])
    elif what == "cost":
        cost(sys.argv[2] if len(sys.argv) > 2 else STRATEGY3,
             int(sys.argv[3]) if len(sys.argv) > 3 else 128, 2)
    else:
        raise SystemExit("usage: bench_uncertainty.py table [MISSION...] | cost [MISSION [N]]")
