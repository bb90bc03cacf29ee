"""Issue #12's "Must show" figures in one run; prints figures, asserts nothing.

Every timing line carries the load average (the machine is shared): a figure taken under
load is slower than on an idle machine, the ratios much less so. CPU times (this process,
or a child's user + sys from ``/usr/bin/time -v``) are printed beside wall times; they move
less with the load.

1. Per leg: ``compile`` of generated 1000- and 10-leg missions (``method: impulse``, the
   compiler this issue speeds up), in process (the CLI through Typer's runner, files
   written) and as a whole process; ms per leg and the two ratios 1000-leg / 10-leg. The
   same for ``method: shooting`` as it stands (10 and ``--shooting-legs`` legs; the
   shooting fit is being reworked separately, so it is reported, not targeted).
2. One-day leg: ``compile`` and ``check`` of one 86 400 s leg (impulse) under
   ``/usr/bin/time -v``: wall time and peak resident memory.
3. Monte Carlo: ``simulate --monte-carlo N`` of Strategy Three for N = 10^4 and 10^5 under
   ``/usr/bin/time -v``: per-run cost and peak memory.
4. Workers: 10^4 runs with ``--workers 2`` against ``--workers 1``, the load printed.
5. Dask: the same Monte Carlo through ``--executor dask://`` to a local 2-worker cluster
   (skipped without ``odinc[dask]``), compared byte for byte with the local run.
6. Start-up: ``odinc table`` on each paper mission against the minimal Typer + pydantic +
   numpy + yaml app of ``bench_compile.py`` (c), interleaved in the same run; then
   (``startup-instructions``, ~1 min under valgrind, skipped without it) the same as
   instructions executed, which a loaded machine hardly changes.

    python benchmarks/bench_scale.py [--only legs,day,mc,workers,dask,startup,startup-instructions]
        [--mc-runs 10000,100000] [--shooting-legs 100] [--repeat 3]
"""

from __future__ import annotations

import argparse
import os
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from bench_compile import TYPER_APP_MODEL
from generated import many_legs, one_day
from timing import ROOT, best_process_times, subprocess_env

STRATEGY3 = ROOT / "missions" / "paper" / "strategy3-concatenated.yaml"
TIME_V = "/usr/bin/time"


def load() -> str:
    one, five, fifteen = os.getloadavg()
    return f"load {one:.2f} {five:.2f} {fifteen:.2f} on {os.cpu_count()} CPUs"


def timed_v(argv: list[str], out: Path | None = None) -> dict:
    """Run ``argv`` under ``/usr/bin/time -v``: wall s, CPU s (user + sys), peak RSS MB."""
    with open(out if out is not None else os.devnull, "wb") as stdout:
        proc = subprocess.run([TIME_V, "-v", *argv], stdout=stdout, stderr=subprocess.PIPE,
                              cwd=ROOT, env=subprocess_env(), text=True, check=False)
    text = proc.stderr

    def field(name: str) -> str:
        m = re.search(rf"{re.escape(name)}: (.+)", text)
        return m.group(1).strip() if m else "nan"

    wall = field("Elapsed (wall clock) time (h:mm:ss or m:ss)")
    parts = [float(p) for p in wall.split(":")]
    seconds = sum(p * 60 ** i for i, p in enumerate(reversed(parts)))
    return {"rc": proc.returncode, "wall_s": seconds,
            "cpu_s": float(field("User time (seconds)")) + float(field("System time (seconds)")),
            "peak_mb": float(field("Maximum resident set size (kbytes)")) / 1024.0}


def in_process_compile(path: Path, repeat: int) -> tuple[float, float]:
    """Best wall and CPU time of ``odinc compile PATH`` in this process (Typer's runner)."""
    from typer.testing import CliRunner

    from odinc.cli.app import app

    runner = CliRunner()
    with tempfile.TemporaryDirectory() as out:
        best_wall = best_cpu = float("inf")
        for _ in range(repeat + 1):  # the first run warms the imports and caches
            w, c = time.perf_counter(), time.process_time()
            r = runner.invoke(app, ["compile", str(path), "-o", out])
            w, c = time.perf_counter() - w, time.process_time() - c
            if r.exit_code != 0:
                raise SystemExit(f"compile {path} failed: {r.output}")
            best_wall, best_cpu = min(best_wall, w), min(best_cpu, c)
    return best_wall, best_cpu


def per_leg(work: Path, repeat: int, shooting_legs: int) -> None:
    print(f"\n== 1. per leg: odinc compile of generated missions ({load()})")
    for method, big in (("impulse", 1000), ("shooting", shooting_legs)):
        small = 10
        paths = {}
        for n in (small, big):
            paths[n] = work / f"legs{n}-{method}.yaml"
            paths[n].write_text(many_legs(n, method=method))
        reps = repeat if method == "impulse" else 1
        ip = {n: in_process_compile(p, reps if n == big else 3 * reps) for n, p in paths.items()}
        whole = best_process_times(
            [[sys.executable, "-m", "odinc", "compile", str(paths[n]), "-o", str(work / "out")]
             for n in (small, big)], reps)
        label = "method: impulse" if method == "impulse" else "method: shooting (as it stands)"
        print(f"{label}: {big} legs vs {small} legs ({load()})")
        print(f"  in process   {small:5d} legs {ip[small][0] * 1e3:9.1f} ms wall {ip[small][1] * 1e3:9.1f} ms CPU")
        print(f"  in process   {big:5d} legs {ip[big][0] * 1e3:9.1f} ms wall {ip[big][1] * 1e3:9.1f} ms CPU"
              f"  = {ip[big][0] / big * 1e3:.2f} ms/leg wall, {ip[big][1] / big * 1e3:.2f} ms/leg CPU")
        print(f"  ratio in process {big}/{small}: {ip[big][0] / ip[small][0]:.1f} wall, "
              f"{ip[big][1] / ip[small][1]:.1f} CPU")
        print(f"  whole process {small:4d} legs {whole[0] * 1e3:9.1f} ms, {big} legs {whole[1] * 1e3:9.1f} ms;"
              f" ratio {whole[1] / whole[0]:.1f}")


def one_day_leg(work: Path) -> None:
    print(f"\n== 2. one-day leg (a 86 400 s schedule, 10 Hz samples, method: impulse) ({load()})")
    path = work / "oneday.yaml"
    path.write_text(one_day())
    out = work / "oneday-out"
    for cmd in (["compile", str(path), "-o", str(out)], ["check", str(path)]):
        r = timed_v([sys.executable, "-m", "odinc", *cmd])
        print(f"  odinc {cmd[0]:8s} wall {r['wall_s']:7.2f} s  CPU {r['cpu_s']:7.2f} s  "
              f"peak {r['peak_mb']:7.1f} MB  (exit {r['rc']}; {load()})")
    sizes = {p.name: p.stat().st_size / 1e6 for p in sorted(out.iterdir())}
    print("  files: " + ", ".join(f"{k} {v:.1f} MB" for k, v in sizes.items()))


def monte_carlo(work: Path, runs_list: list[int]) -> None:
    print(f"\n== 3. Monte Carlo of Strategy Three, one process ({load()})")
    per_run = {}
    for runs in runs_list:
        r = timed_v([sys.executable, "-m", "odinc", "simulate", str(STRATEGY3), "--monte-carlo",
                     str(runs), "--seed", "1", "--format", "json"], work / f"mc{runs}.json")
        per_run[runs] = r
        print(f"  {runs:7d} runs: wall {r['wall_s']:8.2f} s  CPU {r['cpu_s']:8.2f} s  "
              f"= {r['wall_s'] / runs * 1e3:.3f} ms/run wall, {r['cpu_s'] / runs * 1e3:.3f} ms/run CPU;"
              f"  peak {r['peak_mb']:7.1f} MB  (exit {r['rc']}; {load()})")
    if len(runs_list) >= 2:
        a, b = runs_list[0], runs_list[-1]
        print(f"  per-run cost at {b} / at {a}: {(per_run[b]['wall_s'] / b) / (per_run[a]['wall_s'] / a):.3f} "
              f"wall, {(per_run[b]['cpu_s'] / b) / (per_run[a]['cpu_s'] / a):.3f} CPU")


def workers(work: Path, runs: int) -> None:
    print(f"\n== 4. --workers 2 against --workers 1, {runs} runs of Strategy Three")
    walls = {}
    for w in (1, 2, 1, 2):  # interleaved: a slow spell of the shared machine hits both
        before = load()
        r = timed_v([sys.executable, "-m", "odinc", "simulate", str(STRATEGY3), "--monte-carlo",
                     str(runs), "--seed", "1", "--workers", str(w), "--format", "json"],
                    work / f"w{w}.json")
        walls[w] = min(walls.get(w, float("inf")), r["wall_s"])
        print(f"  --workers {w}: wall {r['wall_s']:7.2f} s  CPU {r['cpu_s']:7.2f} s (parent + children)  "
              f"peak {r['peak_mb']:6.1f} MB  ({before} before, {load()} after)")
    same = (work / "w1.json").read_bytes() == (work / "w2.json").read_bytes()
    print(f"  best wall, workers 2 / workers 1: {walls[2] / walls[1]:.3f}; outputs identical: {same}")


def dask_path(work: Path, runs: int) -> None:
    print(f"\n== 5. --executor dask:// against the local run, {runs} runs ({load()})")
    try:
        from distributed import LocalCluster
    except ImportError:
        print("  skipped: dask.distributed is not installed (pip install 'odinc[dask]')")
        return
    with LocalCluster(n_workers=2, threads_per_worker=1, host="127.0.0.1",
                      dashboard_address=None, protocol="tcp://") as cluster:
        address = cluster.scheduler_address.replace("tcp://", "dask://")
        base = [sys.executable, "-m", "odinc", "simulate", str(STRATEGY3), "--monte-carlo", str(runs),
                "--seed", "7", "--format", "json"]
        t0 = time.perf_counter()
        local = subprocess.run(base, capture_output=True, cwd=ROOT, env=subprocess_env(), check=True).stdout
        t1 = time.perf_counter()
        remote = subprocess.run([*base, "--executor", address], capture_output=True, cwd=ROOT,
                                env=subprocess_env(), check=True).stdout
        t2 = time.perf_counter()
    print(f"  local {t1 - t0:.2f} s, dask ({address}, 2 workers) {t2 - t1:.2f} s; "
          f"outputs bit-identical: {local == remote} ({len(local)} bytes of JSON)")


def startup(repeat: int) -> None:
    paper = sorted((ROOT / "missions" / "paper").glob("*.yaml"))
    commands = [[sys.executable, "-c", TYPER_APP_MODEL]] + [
        [sys.executable, "-m", "odinc", "table", str(p.relative_to(ROOT))] for p in paper]
    times = best_process_times(commands, max(repeat, 5))
    print(f"\n== 6. start-up, best of {max(repeat, 5)}, interleaved ({load()})")
    print(f"  (c) Typer app + one tiny BaseModel (numpy, pydantic, yaml): {times[0] * 1e3:7.1f} ms")
    for p, t in zip(paper, times[1:]):
        print(f"  odinc table {p.name:32s} {t * 1e3:7.1f} ms  ratio to (c) {t / times[0]:5.2f}")


def startup_instructions() -> None:
    """Start-up 6 again as instructions executed (``valgrind --tool=cachegrind``, one run
    each, OpenBLAS on one thread, PYTHONHASHSEED=0): unlike wall time, the count hardly
    moves with the load of a shared machine, so it can compare two trees measured hours
    apart. Each run takes ~10 s under valgrind."""
    import shutil

    if shutil.which("valgrind") is None:
        print("\n== 6b. start-up in instructions: skipped (no valgrind)")
        return
    paper = sorted((ROOT / "missions" / "paper").glob("*.yaml"))
    commands = [[sys.executable, "-c", TYPER_APP_MODEL]] + [
        [sys.executable, "-m", "odinc", "table", str(p.relative_to(ROOT))] for p in paper]
    env = {**subprocess_env(), "OPENBLAS_NUM_THREADS": "1", "PYTHONHASHSEED": "0"}
    counts = []
    for argv in commands:
        subprocess.run(argv, check=True, stdout=subprocess.DEVNULL, cwd=ROOT, env=env)  # .pyc
        proc = subprocess.run(["valgrind", "--tool=cachegrind", "--cache-sim=no",
                               "--cachegrind-out-file=/dev/null", *argv], check=True,
                              stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                              cwd=ROOT, env=env)
        m = re.search(r"I\s+refs:\s+([\d,]+)", proc.stderr)
        counts.append(int(m.group(1).replace(",", "")) if m else float("nan"))
    print(f"\n== 6b. start-up in instructions (cachegrind, one run each; {load()})")
    print(f"  (c) Typer app + one tiny BaseModel (numpy, pydantic, yaml): {counts[0] / 1e6:7.0f} M")
    for p, n in zip(paper, counts[1:]):
        print(f"  odinc table {p.name:32s} {n / 1e6:7.0f} M  ratio to (c) {n / counts[0]:5.3f}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--only", default="legs,day,mc,workers,dask,startup,startup-instructions")
    ap.add_argument("--mc-runs", default="10000,100000")
    ap.add_argument("--workers-runs", type=int, default=10000)
    ap.add_argument("--dask-runs", type=int, default=2000)
    ap.add_argument("--shooting-legs", type=int, default=100)
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    parts = set(args.only.split(","))
    print(f"bench_scale: {sys.version.split()[0]}, {load()}")
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        # Start-up first, on a machine not yet loaded by the Monte Carlo and Dask parts:
        # measured right after them, one run gave 1.17-1.29 x (c), separate runs of the
        # same code 1.09-1.16.
        if "startup" in parts:
            startup(args.repeat)
        if "startup-instructions" in parts:
            startup_instructions()
        if "legs" in parts:
            per_leg(work, args.repeat, args.shooting_legs)
        if "day" in parts:
            one_day_leg(work)
        if "mc" in parts:
            monte_carlo(work, [int(x) for x in args.mc_runs.split(",")])
        if "workers" in parts:
            workers(work, args.workers_runs)
        if "dask" in parts:
            dask_path(work, args.dask_runs)


if __name__ == "__main__":
    main()
