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

With ``--base REV``, the odinc of that git revision (``git archive`` into a temporary
directory, on ``PYTHONPATH``) runs the same (d) commands, interleaved with this tree's
within each round, and the in-process compile; both are printed with their ratio
(this tree / base).

Times are the best of several runs (the minimum is the least noisy estimate of the cost
on an otherwise busy machine). Subprocesses run with Python's default bytecode caching
(PYTHONDONTWRITEBYTECODE removed from their environment, one warm-up run first): a
sandbox that disables .pyc files would otherwise recompile odinc's sources on every run,
which no installed copy does, while numpy and the others use their installed caches.

    python benchmarks/bench_compile.py [--repeat N] [--base REV]
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from timing import best_process_times, subprocess_env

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




def whole_process(repeat: int, base: Path | None = None) -> None:
    labels = ["(a) bare import numpy+pydantic+yaml+typer",
              "(b) minimal Typer app, one Path command",
              "(c) (b) + validating one tiny BaseModel"]
    commands = [[sys.executable, "-c", BARE],
                [sys.executable, "-c", TYPER_APP],
                [sys.executable, "-c", TYPER_APP_MODEL]]
    envs = [subprocess_env()] * len(commands)
    odinc_rows = []  # (index in this tree, index in base or None)
    for path in PAPER:
        argv = [sys.executable, "-m", "odinc", "table", str(path.relative_to(ROOT))]
        labels.append(f"(d) odinc table {path.name}")
        commands.append(argv)
        envs.append(subprocess_env())
        if base is not None:  # the base reads its own copy of the mission (its format)
            commands.append([*argv[:-1], str(base / path.relative_to(ROOT))])
            envs.append(subprocess_env(base))
        odinc_rows.append((len(commands) - (2 if base else 1), len(commands) - 1 if base else None))
    times = best_process_times(commands, repeat, envs)
    bare = times[0]
    print(f"whole process, best of {repeat}, interleaved; {os.cpu_count()} CPUs, "
          f"load average {os.getloadavg()[0]:.2f}; target for (d): ratio <= 1.30")
    for label, t in zip(labels[:3], times[:3], strict=True):
        print(f"{label:48s} {t * 1e3:7.1f} ms  ratio {t / bare:5.2f}")
    for label, (i, j) in zip(labels[3:], odinc_rows, strict=True):
        line = f"{label:48s} {times[i] * 1e3:7.1f} ms  ratio {times[i] / bare:5.2f}"
        if j is not None:
            line += f"   base {times[j] * 1e3:7.1f} ms  this/base {times[i] / times[j]:5.3f}"
        print(line)


def in_process(repeat: int, root: Path = ROOT) -> float:
    """Best time of compiling Strategy Three (``root``'s copy) with the odinc first on
    ``sys.path``, s."""
    from odinc.compiler.pipeline import compile_mission

    try:
        from odinc.mission.load import load_mission
    except ImportError:  # a base revision from before the loader left the schema (8f40516)
        from odinc.mission.schema import load_mission

    m = load_mission(root / "missions" / "paper" / "strategy3-concatenated.yaml").mission
    compile_mission(m)
    best = float("inf")
    for _ in range(max(30, repeat)):
        t0 = time.perf_counter()
        compile_mission(m)
        best = min(best, time.perf_counter() - t0)
    return best


def in_process_of(odinc_root: Path, repeat: int) -> float:
    """:func:`in_process` in a subprocess with the odinc of ``odinc_root``, s."""
    out = subprocess.run([sys.executable, __file__, "--in-process-only", "--repeat", str(repeat),
                          "--root", str(odinc_root)],
                         check=True, capture_output=True, text=True, cwd=ROOT,
                         env=subprocess_env(odinc_root)).stdout
    return float(out.strip())


def exported(rev: str, into: str) -> Path:
    """The odinc package and missions of git revision ``rev``, extracted under ``into``."""
    archive = subprocess.run(["git", "-C", str(ROOT), "archive", rev, "odinc", "missions"], check=True,
                             capture_output=True).stdout
    subprocess.run(["tar", "-x", "-C", into], input=archive, check=True)
    return Path(into)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=7)
    parser.add_argument("--base", metavar="REV", help="also time the odinc of this git revision")
    parser.add_argument("--in-process-only", action="store_true", help=argparse.SUPPRESS)
    parser.add_argument("--root", type=Path, default=ROOT, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.in_process_only:  # the odinc on PYTHONPATH, for in_process_of
        print(repr(in_process(args.repeat, args.root)))
        return
    with tempfile.TemporaryDirectory(prefix="odinc-base-") as tmp:
        base = exported(args.base, tmp) if args.base else None
        if base is not None:
            print(f"base: odinc of {args.base} in {base}")
        whole_process(args.repeat, base)
        runs = [in_process_of(ROOT, args.repeat)] + ([in_process_of(base, args.repeat)] if base else [])
    line = f"compile strategy3-concatenated in process: {runs[0] * 1e3:6.2f} ms  (target <= 20 ms)"
    if base is not None:
        line += f"   base {runs[1] * 1e3:6.2f} ms  this/base {runs[0] / runs[1]:5.3f}"
    print(line)


if __name__ == "__main__":
    main()
