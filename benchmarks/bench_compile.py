"""Benchmark the compiler core; prints figures, asserts nothing.

1. `odinc table` on each paper mission, whole process, against the bare import time of
   numpy + pydantic + yaml + typer measured in the same run (target: ratio <= 1.3).
2. Compiling Strategy Three in process (target: <= 20 ms).

Times are the best of several runs (the minimum is the least noisy estimate of the cost
on an otherwise busy machine). Subprocesses run with Python's default bytecode caching
(PYTHONDONTWRITEBYTECODE removed from their environment, one warm-up run first): a
sandbox that disables .pyc files would otherwise recompile odinc's sources on every run,
which no installed copy does, while numpy and the others use their installed caches.

    python benchmarks/bench_compile.py [--repeat N]
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
PAPER = sorted((ROOT / "missions" / "paper").glob("*.yaml"))


ENV = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}


def best_process_time(argv: list[str], repeat: int) -> float:
    subprocess.run(argv, check=True, stdout=subprocess.DEVNULL, cwd=ROOT, env=ENV)  # warm-up
    best = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        subprocess.run(argv, check=True, stdout=subprocess.DEVNULL, cwd=ROOT, env=ENV)
        best = min(best, time.perf_counter() - t0)
    return best


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=7)
    args = parser.parse_args()

    bare = best_process_time([sys.executable, "-c", "import numpy, pydantic, yaml, typer"], args.repeat)
    print(f"bare import numpy+pydantic+yaml+typer: {bare * 1e3:8.1f} ms")
    # For scale: the smallest Typer program with one Path argument, run (Typer 0.2x coerces
    # parameters through pydantic, so running any Typer command loads pydantic's models).
    tiny = ("import sys, pathlib, numpy, pydantic, yaml, typer\n"
            "app = typer.Typer()\n"
            "@app.command()\n"
            "def table(mission: pathlib.Path):\n    print(mission)\n"
            "@app.command()\n"
            "def other():\n    pass\n"
            "sys.argv = ['x', 'table', 'm.yaml']\napp()\n")
    t = best_process_time([sys.executable, "-c", tiny], args.repeat)
    print(f"a minimal Typer app (one command, run):  {t * 1e3:8.1f} ms  ratio {t / bare:5.2f}")
    for path in PAPER:
        t = best_process_time([sys.executable, "-m", "odinc", "table", str(path)], args.repeat)
        print(f"odinc table {path.name:32s} {t * 1e3:8.1f} ms  ratio {t / bare:5.2f}  (target <= 1.30)")

    sys.path.insert(0, str(ROOT))
    from odinc.mission import load_mission
    from odinc.pipeline import compile_mission

    m = load_mission(ROOT / "missions" / "paper" / "strategy3-concatenated.yaml").mission
    compile_mission(m)
    best = float("inf")
    for _ in range(max(30, args.repeat)):
        t0 = time.perf_counter()
        compile_mission(m)
        best = min(best, time.perf_counter() - t0)
    print(f"compile strategy3-concatenated in process: {best * 1e3:6.2f} ms  (target <= 20 ms)")


if __name__ == "__main__":
    main()
