"""Benchmark of ``odinc simulate`` (issue #4): figures only, no assertions.

Prints, for the paper's Strategy Three (missions/paper/strategy3-concatenated.yaml):

1. Whole process: ``python -m odinc simulate MISSION`` against the bare import time of
   its own dependencies, measured in the same run. The dependencies are found, not
   assumed: the third-party top-level packages in ``sys.modules`` after the command ran
   in a fresh interpreter (numpy, pydantic, typer, yaml, ... whatever the path imports).
   The sandbox sets PYTHONDONTWRITEBYTECODE=1; the subprocesses run without it, after
   one warm-up run each, so that the .pyc caches exist (as they do for an installed
   package). Best of ``--repeat`` runs.
2. In process: one simulation (``odinc.flight.fly.fly``, pwc control, 10 Hz samples:
   what the command computes) and its parts, best of several runs; the work (RHS
   evaluations) and the cost of a single tiny numpy operation on this machine, for scale.
3. The integrator's own error on every paper mission and control: the largest position
   difference over the samples from the same flight at rtol = atol = 1e-12.
4. A Monte Carlo of 1000 runs (``fly_monte_carlo``: the nominal flight plus the batch
   at 2 Hz samples, as the command does), in one process and with two worker processes,
   and the kernel's batch alone (final states only).

Run: ``python benchmarks/bench_simulate.py [--repeat N]``.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import timeit
from pathlib import Path

from timing import best_of, best_process_times, subprocess_env

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
MISSION = ROOT / "missions" / "paper" / "strategy3-concatenated.yaml"
PAPER = sorted((ROOT / "missions" / "paper").glob("*.yaml"))

_FIND_DEPENDENCIES = r"""
import sys, runpy
sys.argv = ["odinc", "simulate", sys.argv[1]]
import contextlib, io
with contextlib.redirect_stdout(io.StringIO()):
    try:
        runpy.run_module("odinc", run_name="__main__")
    except SystemExit:
        pass
std = set(sys.stdlib_module_names) | {"__main__", "_distutils_hack", "_virtualenv"}
tops = sorted({m.split(".")[0] for m in sys.modules} - std)
# Real packages only (Cython registers a "cython_runtime" module without a file).
tops = [t for t in tops if getattr(sys.modules.get(t), "__file__", None)]
print(",".join(t for t in tops if not t.startswith("_") and t != "odinc"))
"""





def whole_process(repeat: int) -> None:
    deps = subprocess.run([sys.executable, "-c", _FIND_DEPENDENCIES, str(MISSION)], check=True,
                          capture_output=True, text=True, cwd=ROOT, env=subprocess_env()).stdout.strip()
    rel = str(MISSION.relative_to(ROOT))
    bare, t, table = best_process_times([
        [sys.executable, "-c", f"import {deps}"],
        [sys.executable, "-m", "odinc", "simulate", rel],
        [sys.executable, "-m", "odinc", "table", rel],
    ], repeat)
    print(f"1. whole process (best of {repeat}, interleaved)")
    print(f"   bare import of its dependencies ({deps}): {bare * 1e3:7.1f} ms")
    print(f"   python -m odinc simulate {MISSION.name}: {t * 1e3:7.1f} ms   "
          f"ratio {t / bare:4.2f}  (target <= 1.30)")
    print(f"   for comparison, python -m odinc table (no simulation): {table * 1e3:7.1f} ms   "
          f"ratio {table / bare:4.2f}")


def in_process(repeat: int) -> None:
    import numpy as np

    from odinc.compiler.pipeline import compile_mission
    from odinc.flight.fly import fly, mission_controls, sample_times, start_pose
    from odinc.integrate.kernel import simulate
    from odinc.mission.load import load_mission
    from odinc.report.flight_views import flight_json, flight_text

    loaded = load_mission(MISSION)
    compiled = compile_mission(loaded.mission)
    fly(compiled, "pwc")
    n = max(repeat, 15)
    flight = fly(compiled, "pwc")
    control, duration = mission_controls(compiled, "pwc")
    t = sample_times(compiled, duration)
    p0, a0 = start_pose(compiled, flight.perturbation)
    x = np.ones((6, 1))
    jobs = {
        "fly": lambda: fly(compiled, "pwc"),
        "kernel": lambda: simulate(compiled.model, control, duration, p0, a0, t),
        "final": lambda: simulate(compiled.model, control, duration, p0, a0, [duration]),
        "compile": lambda: compile_mission(loaded.mission),
        "report": lambda: (flight_text(flight, "s3"), flight_json(flight, "s3")),
        "tiny": lambda: timeit.timeit(lambda: x * x, number=2000) / 2000,
    }
    best = dict.fromkeys(jobs, float("inf"))
    out = {}
    for _ in range(n):  # interleaved, as above
        for name, job in jobs.items():
            dt, out[name] = best_of(1, job)
            best[name] = min(best[name], out[name] if name == "tiny" else dt)
    t_fly, t_kernel, t_final = best["fly"], best["kernel"], best["final"]
    t_compile, t_report, tiny = best["compile"], best["report"], best["tiny"]
    run, run_final = out["kernel"], out["final"]
    st, sf = run.stats, run_final.stats
    print(f"\n2. in process, best of {n}, interleaved")
    print(f"   fly(strategy3, pwc), 10 Hz samples: {t_fly * 1e3:7.1f} ms   (target <= 10 ms)")
    print(f"     of which the kernel (simulate):   {t_kernel * 1e3:7.1f} ms   {st.steps} steps, "
          f"{st.rejected_steps} rejected/redone, {st.rhs_evaluations} RHS, "
          f"{t_kernel / st.rhs_evaluations * 1e6:.0f} us per RHS")
    print(f"     the kernel, final state only:     {t_final * 1e3:7.1f} ms   {sf.rhs_evaluations} RHS")
    print(f"   for scale: compile_mission {t_compile * 1e3:.1f} ms, text+json {t_report * 1e3:.2f} ms; "
          f"one numpy multiply of two (6, 1) arrays costs {tiny * 1e6:.2f} us on this machine")


def integrator_error() -> None:
    import numpy as np

    from odinc.compiler.pipeline import compile_mission
    from odinc.flight.fly import fly
    from odinc.mission.load import load_mission

    print("\n3. integrator error at the default tolerance, vs rtol = atol = 1e-12 (max over the samples)")
    for path in PAPER:
        compiled = compile_mission(load_mission(path).mission)
        cells = []
        for kind in ("continuous", "pwc", "thrusters"):
            a = fly(compiled, kind)
            b = fly(compiled, kind, rtol=1e-12, atol=1e-12)
            err = np.linalg.norm(a.simulated[:3] - b.simulated[:3], axis=0).max()
            cells.append(f"{kind} {err:.1e} m")
        print(f"   {path.stem:24s} " + ", ".join(cells))


def monte_carlo(repeat: int) -> None:
    import numpy as np

    from odinc.compiler.pipeline import compile_mission
    from odinc.flight.montecarlo import fly_monte_carlo
    from odinc.mission.load import load_mission

    compiled = compile_mission(load_mission(MISSION).mission)
    n = max(1, min(repeat, 3))
    print(f"\n4. Monte Carlo of 1000 runs of strategy3 (pwc), best of {n}  (target <= 1 s on 2 cores)")
    ref = fly_monte_carlo(compiled, "pwc", runs=1000, seed=1, rtol=1e-11, atol=1e-11)
    best, results = {1: float("inf"), 2: float("inf")}, {}
    for _ in range(n):
        for workers in (1, 2):
            dt, results[workers] = best_of(1, lambda w=workers: fly_monte_carlo(
                compiled, "pwc", runs=1000, seed=1, workers=w))
            best[workers] = min(best[workers], dt)
    for workers, mc in results.items():
        t = best[workers]
        err = np.linalg.norm(mc.simulated[:3, -1] - ref.simulated[:3, -1], axis=0)
        print(f"   fly_monte_carlo, workers={workers}: {t:6.3f} s   batch {mc.stats.steps} steps, "
              f"{mc.stats.rhs_evaluations} RHS; final position vs a 1e-11 batch: median "
              f"{np.median(err):.1e} m, max {err.max():.1e} m")
    p = np.percentile(ref.final_position_error_m, [5, 50, 95])
    print(f"   (the final position errors it reports: 5/50/95 % = {p[0]:.3f} / {p[1]:.3f} / {p[2]:.3f} m)")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=7)
    args = parser.parse_args()
    print(f"odinc simulate benchmark; {os.cpu_count()} CPUs, load average {os.getloadavg()[0]:.2f}")
    whole_process(args.repeat)
    in_process(args.repeat)
    integrator_error()
    monte_carlo(args.repeat)


if __name__ == "__main__":
    main()
