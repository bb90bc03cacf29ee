"""Time thruster allocation and voltage conversion for one mission's worth of wrenches.

Strategy Three lasts about 48 s; sampled at 10 Hz plus its knots that is about 500
wrenches. This script allocates that many synthetic wrenches of realistic size
(forces uniform in ±40 N, moments in ±3 N·m) with ``pinv`` on the odin8 layout and
converts the thrusts to voltages, and reports the best of several repeats measured with
``time.perf_counter`` (target: ≤ 5 ms in process). The bounded allocator is timed too,
for information (it solves a small constrained problem for every sample whose pinv
solution leaves a thrust range, so its time depends on the wrenches).

Run from the repository root::

    python benchmarks/bench_thrusters.py [--samples 500] [--repeat 200] [--check]

``--check`` exits with status 1 when the pinv figure misses the target.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

TARGET_MS = 5.0


def synthetic_wrenches(samples: int, seed: int = 0):
    """(6, samples) wrenches: forces uniform in ±40 N, moments uniform in ±3 N·m."""
    import numpy as np

    rng = np.random.default_rng(seed)
    scale = np.array([40.0, 40.0, 40.0, 3.0, 3.0, 3.0])[:, None]
    return scale * rng.uniform(-1.0, 1.0, size=(6, samples))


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
    parser.add_argument("--samples", type=int, default=500, help="wrenches (default 500)")
    parser.add_argument("--repeat", type=int, default=200, help="repeats (default 200)")
    parser.add_argument("--check", action="store_true", help=f"exit 1 above {TARGET_MS} ms")
    args = parser.parse_args(argv)

    from odinc.thrusters import (
        allocate_bounded,
        allocate_pinv,
        odin8_layout,
        saturation,
        voltages,
    )

    layout = odin8_layout()
    wrench = synthetic_wrenches(args.samples)

    def pinv_pipeline():
        thrust = allocate_pinv(layout, wrench)
        return voltages(layout, thrust), saturation(layout, thrust)

    def bounded_pipeline(w):
        thrust = allocate_bounded(layout, w)
        return voltages(layout, thrust), saturation(layout, thrust)

    # Four times stronger wrenches leave the thrust ranges often: the bounded solver's cost.
    strong = 4.0 * wrench
    pinv_pipeline()  # warm up: imports, caches
    bounded_pipeline(strong)
    pinv_ms = best_of(args.repeat, pinv_pipeline)
    few = max(1, args.repeat // 20)
    bounded_ms = best_of(few, lambda: bounded_pipeline(wrench))
    strong_ms = best_of(few, lambda: bounded_pipeline(strong))

    def outside(w) -> int:
        return len(set(saturation(layout, allocate_pinv(layout, w)).sample_index.tolist()))

    print(
        f"pinv allocation + voltages + saturation, {args.samples} wrenches: "
        f"{pinv_ms:.3f} ms (best of {args.repeat}; target ≤ {TARGET_MS:g} ms)"
    )
    print(
        f"bounded, same wrenches ({outside(wrench)} samples outside the ranges under pinv): "
        f"{bounded_ms:.3f} ms (best of {few})"
    )
    print(
        f"bounded, wrenches ×4 ({outside(strong)} samples outside the ranges under pinv): "
        f"{strong_ms:.3f} ms (best of {few})"
    )
    if args.check and pinv_ms > TARGET_MS:
        print(f"pinv figure {pinv_ms:.3f} ms exceeds the target {TARGET_MS:g} ms", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    # Benchmark the working tree, not whatever odinc happens to be installed.
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
    sys.exit(main())
