"""Time the allocation stage on Strategy Three's real schedule, sampled at 10 Hz.

Issue #3's target: allocation and voltages for Strategy Three sampled at 10 Hz in at most
5 ms in process. ``missions/paper/strategy3-concatenated.yaml`` is compiled once; then
:func:`odinc.compiler.thrusts.schedule.thrust_schedule` — the whole stage ``compile`` runs: sample
times (knots and every 0.1 s), the wrench there, ``pinv`` allocation, voltages through
the inverse curves, saturation, peaks and margins, the energy proxy — is timed, best of
several repeats with ``time.perf_counter``. The allocation and voltages alone, and the
``bounded`` allocator on the same schedule and on a synthetic one that leaves the thrust
ranges often (its cost grows with every sample whose pinv thrust is outside), are
printed for information.

Run from the repository root::

    python benchmarks/bench_thrusters.py [--repeat 200] [--check]

``--check`` exits with status 1 when the stage misses the target.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
TARGET_MS = 5.0
MISSION = ROOT / "missions" / "paper" / "strategy3-concatenated.yaml"


def best_of(repeats: int, work) -> float:
    """Best wall time of ``repeats`` calls of ``work()``, in ms."""
    best = float("inf")
    for _ in range(repeats):
        start = time.perf_counter()
        work()
        best = min(best, time.perf_counter() - start)
    return best * 1e3


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=200, help="repeats (default 200)")
    parser.add_argument("--check", action="store_true", help=f"exit 1 above {TARGET_MS} ms")
    args = parser.parse_args(argv)

    import numpy as np

    from odinc.compiler.build import thruster_layout
    from odinc.compiler.pipeline import compile_mission
    from odinc.compiler.thrusts.allocation import allocate_bounded, allocate_pinv, saturation
    from odinc.compiler.thrusts.schedule import sample_times, thrust_schedule
    from odinc.mission.load import load_mission
    from odinc.model.thrusters import voltages

    mission = load_mission(MISSION).mission
    compiled = compile_mission(mission)
    layout, schedule = thruster_layout(mission), compiled.schedule
    rate = mission.discretise.sample_rate_hz
    t, _ = sample_times(schedule, rate)
    wrench = schedule.at(t)

    def stage():
        return thrust_schedule(layout, schedule, rate, "pinv")

    def pinv_and_voltages():
        return voltages(layout, allocate_pinv(layout, wrench))

    # Four times Strategy Three's wrenches leave the thrust ranges often: bounded's cost.
    strong = 4.0 * wrench
    stage()  # warm up: imports, caches
    allocate_bounded(layout, strong)
    stage_ms = best_of(args.repeat, stage)
    core_ms = best_of(args.repeat, pinv_and_voltages)
    few = max(1, args.repeat // 20)
    bounded_ms = best_of(few, lambda: thrust_schedule(layout, schedule, rate, "bounded"))
    strong_ms = best_of(few, lambda: voltages(layout, allocate_bounded(layout, strong)))
    outside = np.unique(saturation(layout, allocate_pinv(layout, strong)).sample_index).size

    print(f"Strategy Three: {schedule.duration_s:g} s, {schedule.t_s.size} knots, {t.size} times "
          f"at {rate:g} Hz and the knots")
    print(f"thrust_schedule (pinv: samples, allocation, voltages, saturation, peaks, energy): "
          f"{stage_ms:.3f} ms (best of {args.repeat}; target <= {TARGET_MS:g} ms)")
    print(f"pinv allocation + voltages alone: {core_ms:.3f} ms (best of {args.repeat})")
    print(f"thrust_schedule with bounded allocation (pinv within range, so bounded = pinv): "
          f"{bounded_ms:.3f} ms (best of {few})")
    print(f"bounded allocation + voltages, wrenches x4 ({outside} of {t.size} samples outside the "
          f"ranges under pinv): {strong_ms:.3f} ms (best of {few})")
    if args.check and stage_ms > TARGET_MS:
        print(f"thrust_schedule {stage_ms:.3f} ms exceeds the target {TARGET_MS:g} ms", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    # Benchmark the working tree, not whatever odinc happens to be installed.
    sys.path.insert(0, str(ROOT))
    sys.exit(main())
