"""The fuzz campaign of issue #13: >= 10 000 mutants of the shipped missions through
``odinc compile``; prints the figures, asserts nothing.

Each mutant (tests/fuzz/mutants.py, the engine the test suite uses, here on a seeded
``random.Random``) runs in a child forked from this warmed-up process, so that a crash or a
hang cannot take the campaign down and ``os.wait4`` gives the child's own peak memory
(``ru_maxrss``; it includes the ~60 MB the interpreter and odinc hold before the mutant).
The child runs ``compile MUTANT -o DIR --method impulse`` through the Typer app (one
mutant in ten, among the small ones, with ``--method shooting``) into a DIR holding what
odinc must never touch (:func:`mutants.run_mutant_with_hazards`: a FIFO or a device node at
one of the outputs' names half the time, else beside them, a user's ``.thesis.20240101.tmp``,
``notes.txt`` and a temporary-looking ``.NAME.plan.json.ab12cd34.tmp``), and checks the
contract (:func:`mutants.contract_violations`): exit 0, 1 or 2, no traceback, every stderr
line located, nothing written on failure, within the bound; no planted file touched; a FIFO
or device at an output's name refused; after exit 0, every manifest's set whole (each output
has the digest its manifest lists).

Printed: the mutants run, the outcomes by exit code, the slowest refusal and the slowest
run, the largest peak memory, and every violation (the mutant's bytes are kept under
``--keep DIR`` for a regression case).

    python benchmarks/fuzz_campaign.py [--mutants 10000] [--seed 1] [--bound-s 60] [--keep DIR]
"""

from __future__ import annotations

import argparse
import collections
import json
import os
import random
import shutil
import signal
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests" / "fuzz"))
sys.path.insert(0, str(ROOT))

import mutants


def _small(raw: bytes) -> bool:
    from odinc.errors import MissionError
    from odinc.mission.limits import leg_duration_s
    from odinc.mission.load import parse_mission_text

    try:
        m = parse_mission_text(raw, "m.yaml", "m").mission
    except MissionError:
        return True
    return len(m.legs) <= 10 and sum(leg_duration_s(leg) for leg in m.legs) <= 120.0 and m.bulb is None


def run_forked(raw: bytes, work: Path, method: str, bound_s: float, hazard_seed: int = 0) -> dict:
    """One mutant in a forked child: exit code (None past the bound), output, files left,
    wall time and the child's peak memory."""
    result = work / "result.json"
    start = time.perf_counter()
    pid = os.fork()
    if pid == 0:  # the child: run, write the result, leave without cleanup
        try:
            signal.alarm(int(bound_s) + 30)  # a hard stop if the timer cannot interrupt
            code, out, err, left, hazards = mutants.run_mutant_with_hazards(
                raw, work / "run", random.Random(hazard_seed), method=method, bound_s=bound_s)
            # The contract on the whole output, here: the parent gets the verdict and a tail.
            broken = mutants.contract_violations(code, out, err, left) + hazards
            result.write_text(json.dumps([code, out[-4000:], err[-20000:], left, broken]))
        except BaseException as exc:  # noqa: BLE001 -- reported, never raised
            result.write_text(json.dumps([3, "", f"campaign child: {exc!r}", [], ["exit 3"]]))
        os._exit(0)
    _, status, usage = os.wait4(pid, 0)
    wall_s = time.perf_counter() - start
    if os.WIFSIGNALED(status) or not result.exists():
        code, out, err, left = None, "", f"child ended by signal {os.WTERMSIG(status)}", []
        broken = mutants.contract_violations(code, out, err, left)
    else:
        code, out, err, left, broken = json.loads(result.read_text())
    return {"code": code, "out": out, "err": err, "left": left, "wall_s": wall_s,
            "peak_mb": usage.ru_maxrss / 1024.0, "broken": broken}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--mutants", type=int, default=10_000)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--bound-s", type=float, default=60.0)
    ap.add_argument("--keep", type=Path, default=None, help="directory for violating mutants")
    ap.add_argument("--stop-after-s", type=float, default=None,
                    help="start no mutant after this many seconds (the figures are of those run)")
    args = ap.parse_args()

    import odinc.cli.app  # noqa: F401 -- warm the parent: every child starts from here
    from odinc.compiler import pipeline  # noqa: F401

    rnd = random.Random(args.seed)
    seeds = {p: p.read_text(encoding="utf-8") for p in mutants.MISSIONS}
    # The full survey's valid mutants compile for seconds: drawn a quarter as often.
    weights = [0.25 if p.stem == "full-survey" else 1.0 for p in seeds]
    codes: collections.Counter = collections.Counter()
    kinds: collections.Counter = collections.Counter()
    violations = []
    slowest_refusal = (0.0, None)
    slowest = (0.0, None)
    peak = (0.0, None)
    methods: collections.Counter = collections.Counter()
    special_refused = 0
    started = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="odinc-fuzz-") as tmp:
        work = Path(tmp)
        ran = 0
        for n in range(args.mutants):
            if args.stop_after_s is not None and time.perf_counter() - started > args.stop_after_s:
                break
            ran += 1
            seed = rnd.choices(list(seeds), weights)[0]
            raw = mutants.mutate(seeds[seed], rnd)
            method = "shooting" if rnd.random() < 0.1 and _small(raw) else "impulse"
            methods[method] += 1
            if (work / "run").exists():  # FIFOs and device nodes too
                shutil.rmtree(work / "run", ignore_errors=True)
            (work / "result.json").unlink(missing_ok=True)
            r = run_forked(raw, work, method, args.bound_s, hazard_seed=n)
            codes[r["code"]] += 1
            what = f"#{n} {seed.parent.name}/{seed.name} --method {method} -> exit {r['code']}"
            if r["code"] not in (0, None) and r["wall_s"] > slowest_refusal[0]:
                slowest_refusal = (r["wall_s"], what + ": " + (r["err"].splitlines() or [""])[0][:160])
            if r["wall_s"] > slowest[0]:
                slowest = (r["wall_s"], what)
            if r["peak_mb"] > peak[0]:
                peak = (r["peak_mb"], what)
            special_refused += "not a regular file" in r["err"]
            broken = r["broken"]
            for v in broken:
                kinds[v.split(":")[0]] += 1
            if broken:
                violations.append((what, broken[:3]))
                if args.keep is not None:
                    args.keep.mkdir(parents=True, exist_ok=True)
                    (args.keep / f"mutant-{n}.yaml").write_bytes(raw)
            if (n + 1) % 500 == 0:
                print(f"  {n + 1} mutants, {time.perf_counter() - started:.0f} s, "
                      f"exits {dict(sorted(codes.items(), key=str))}, violations {len(violations)}",
                      file=sys.stderr, flush=True)
    total_s = time.perf_counter() - started
    print(f"mutants run:            {ran} of {args.mutants} (seed {args.seed}; {methods['impulse']} with "
          f"--method impulse, {methods['shooting']} with shooting) in {total_s:.0f} s")
    print("outcomes by exit code:  " + ", ".join(
        f"{'none (past the bound)' if c is None else c}: {k}" for c, k in sorted(codes.items(), key=str)))
    print(f"slowest refusal:        {slowest_refusal[0]:.2f} s ({slowest_refusal[1]})")
    print(f"slowest run:            {slowest[0]:.2f} s ({slowest[1]})")
    print(f"largest peak memory:    {peak[0]:.0f} MB ru_maxrss of the child ({peak[1]})")
    print(f"FIFO/device refused:    {special_refused} runs (exit 2, 'not a regular file')")
    print(f"contract violations:    {len(violations)} mutants"
          + ("" if not kinds else " (" + ", ".join(f"{k}: {v}" for k, v in kinds.items()) + ")"))
    for what, broken in violations[:50]:
        print(f"  {what}: {'; '.join(broken)}")


if __name__ == "__main__":
    main()
