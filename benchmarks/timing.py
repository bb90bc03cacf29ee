"""Timing helpers shared by the benchmark scripts (figures only, never assertions).

Subprocesses run this tree's odinc (``PYTHONPATH``) with Python's default bytecode
caching: the sandbox sets PYTHONDONTWRITEBYTECODE=1, which would make every run recompile
odinc's sources, as no installed copy does; one warm-up run writes the caches.
"""

from __future__ import annotations

import os
import subprocess
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def subprocess_env(odinc_root: Path = ROOT) -> dict:
    """The environment of a timed subprocess: bytecode caching on, the odinc found in
    ``odinc_root`` (this tree's by default), whatever is installed."""
    env = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
    env["PYTHONPATH"] = str(odinc_root)
    return env


def best_process_times(commands: list[list[str]], repeat: int,
                       envs: list[dict] | None = None) -> list[float]:
    """Best wall time of each command over ``repeat`` rounds. The commands alternate within
    a round, so that a slow spell of a shared machine slows all of them alike. ``envs``:
    one environment per command (default: :func:`subprocess_env` for all)."""
    envs = envs if envs is not None else [subprocess_env()] * len(commands)
    for argv, env in zip(commands, envs, strict=True):  # warm-up: .pyc caches, disk cache
        subprocess.run(argv, check=True, stdout=subprocess.DEVNULL, cwd=ROOT, env=env)
    best = [float("inf")] * len(commands)
    for _ in range(repeat):
        for i, (argv, env) in enumerate(zip(commands, envs, strict=True)):
            t0 = time.perf_counter()
            subprocess.run(argv, check=True, stdout=subprocess.DEVNULL, cwd=ROOT, env=env)
            best[i] = min(best[i], time.perf_counter() - t0)
    return best


def best_of(n: int, fn):
    """The best wall time of ``n`` calls of ``fn`` and the last call's result."""
    times, out = [], None
    for _ in range(n):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return min(times), out
