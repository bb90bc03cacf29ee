"""Benchmark the compiler core; prints figures, asserts nothing.

1. Whole process, best of ``--repeat`` rounds, the commands interleaved within a round (so
   that a slow spell of a shared machine slows all of them alike), each with its ratio to
   (a), the issue's yardstick (target: ``odinc table`` <= 1.3 x (a)):

   a. the bare import of numpy + pydantic + yaml + typer;
   b. a minimal Typer app with one ``Path`` command, run (Typer 0.2x coerces parameters
      through pydantic, so running any Typer command loads pydantic's model machinery,
      which ``import pydantic`` alone does not: its imports are lazy);
   c. the same app, whose command also validates one tiny pydantic ``BaseModel`` (pydantic
      at its defaults): the floor of any Typer program that validates its input with
      pydantic, before it does anything of its own;
   d. ``odinc table`` on each paper mission.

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
import sys
import time
from pathlib import Path

from timing import best_process_times

ROOT = Path(__file__).resolve().parent.parent
PAPER = sorted((ROOT / "missions" / "paper").glob("*.yaml"))

BARE = "import numpy, pydantic, yaml, typer"

_TYPER_APP = """\
import sys, pathlib, numpy, pydantic, yaml, typer
app = typer.Typer()
@app.command()
def table(mission: pathlib.Path):
{body}
@app.command()
def other():
    pass
sys.argv = ["x", "table", "m.yaml"]
app()
"""
TYPER_APP = _TYPER_APP.format(body="    print(mission)")
TYPER_APP_MODEL = _TYPER_APP.format(body="""\
    class Leg(pydantic.BaseModel):
        model_config = pydantic.ConfigDict(extra="forbid")
        kind: str
        duration_s: float
    print(mission, Leg.model_validate({"kind": "hold", "duration_s": 1.0}))""")




def whole_process(repeat: int) -> None:
    labels = ["(a) bare import numpy+pydantic+yaml+typer",
              "(b) minimal Typer app, one Path command",
              "(c) (b) + validating one tiny BaseModel"]
    commands = [[sys.executable, "-c", BARE],
                [sys.executable, "-c", TYPER_APP],
                [sys.executable, "-c", TYPER_APP_MODEL]]
    for path in PAPER:
        labels.append(f"(d) odinc table {path.name}")
        commands.append([sys.executable, "-m", "odinc", "table", str(path.relative_to(ROOT))])
    times = best_process_times(commands, repeat)
    bare = times[0]
    print(f"whole process, best of {repeat}, interleaved; {os.cpu_count()} CPUs, "
          f"load average {os.getloadavg()[0]:.2f}; target for (d): ratio <= 1.30")
    for label, t in zip(labels, times, strict=True):
        print(f"{label:48s} {t * 1e3:7.1f} ms  ratio {t / bare:5.2f}")


def in_process(repeat: int) -> None:
    sys.path.insert(0, str(ROOT))
    from odinc.compiler.pipeline import compile_mission
    from odinc.spec.load import load_mission

    m = load_mission(ROOT / "missions" / "paper" / "strategy3-concatenated.yaml").mission
    compile_mission(m)
    best = float("inf")
    for _ in range(max(30, repeat)):
        t0 = time.perf_counter()
        compile_mission(m)
        best = min(best, time.perf_counter() - t0)
    print(f"compile strategy3-concatenated in process: {best * 1e3:6.2f} ms  (target <= 20 ms)")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=7)
    args = parser.parse_args()
    whole_process(args.repeat)
    in_process(args.repeat)


if __name__ == "__main__":
    main()
