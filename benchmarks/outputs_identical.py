"""Compare every output of odinc on ``missions/`` between a git revision and this tree.

Runs the same command lines (check, plan, table in every format, compile with its files,
simulate under each control, a small Monte Carlo, plots, schema) with the revision's odinc
and with this tree's, and compares exit codes, stdout, stderr and every file written, byte
for byte. Prints one line per difference and a summary; exits 1 when anything differs.

The revision is exported with ``git archive`` into a temporary folder; each tree runs its
own copy of ``missions/`` from its own root, so that paths print alike.

    python benchmarks/outputs_identical.py [--base REV] [--jobs N] [--quick]

``--base`` defaults to HEAD, which compares the uncommitted change against the last commit.
"""

from __future__ import annotations

import argparse
import concurrent.futures
import os
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def command_lines(missions: list[str], quick: bool) -> list[list[str]]:
    """Every command line to run, as odinc arguments; ``OUT`` is replaced by a fresh folder."""
    lines: list[list[str]] = [["schema"], ["--version"], ["check", *missions]]
    for m in missions:
        lines += [
            ["check", m],
            ["plan", m],
            ["plan", m, "-f", "json"],
            ["table", m],
            ["table", m, "-f", "csv"],
            ["table", m, "-f", "json"],
            ["table", m, "--thrusters"],
            ["table", m, "--voltages"],
            ["table", m, "--thrusters", "-f", "json"],
            ["compile", m, "-o", "OUT"],
            ["compile", m, "-o", "OUT", "-f", "json", "--allow-saturation"],
            ["simulate", m],
            ["simulate", m, "-c", "continuous", "-f", "json"],
            ["simulate", m, "-c", "pwc", "-f", "json", "--csv", "OUT/flight.csv"],
            ["simulate", m, "-c", "thrusters", "-f", "json"],
            ["simulate", m, "--drag-scale", "1.2", "--current-m-s", "0.05,0,0", "-f", "json"],
        ]
        if not quick:
            lines += [
                ["simulate", m, "--plot", "OUT/flight.png"],
                ["simulate", m, "--monte-carlo", "8", "--seed", "3", "-f", "json",
                 "--mc-csv", "OUT/mc.csv"],
            ]
        if "/bulb/" in m:
            lines.append(["plan", m, "--coverage-plot", "OUT/coverage.png"])
    return lines


def run(tree: Path, args: list[str], python: str) -> dict:
    """Run ``odinc ARGS`` with ``tree``'s package from ``tree``; everything it produced.

    The output folder is made inside the tree, so that what the outputs record of the way
    from them to the mission (the manifest's ``mission_file_from_manifest``) is the same
    relative path for both trees."""
    with tempfile.TemporaryDirectory(dir=tree, prefix=".outputs-identical-") as out:
        argv = [a.replace("OUT", out) for a in args]
        env = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
        env["PYTHONPATH"] = str(tree)
        env["COLUMNS"] = "100"
        p = subprocess.run([python, "-m", "odinc", *argv], check=False, cwd=tree, env=env,
                           capture_output=True, timeout=900)
        files = {}
        for path in sorted(Path(out).rglob("*")):
            if path.is_file():
                files[str(path.relative_to(out))] = path.read_bytes()
        def scrub(b: bytes) -> bytes:
            return b.replace(out.encode(), b"OUT")
        return {"rc": p.returncode, "stdout": scrub(p.stdout), "stderr": scrub(p.stderr),
                "files": files}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--base", default="HEAD", help="git revision to compare against")
    ap.add_argument("--jobs", type=int, default=os.cpu_count() or 1)
    ap.add_argument("--quick", action="store_true", help="leave out plots and Monte Carlo")
    opts = ap.parse_args()
    missions = sorted(str(p.relative_to(ROOT)) for p in (ROOT / "missions").rglob("*.yaml"))
    lines = command_lines(missions, opts.quick)
    with tempfile.TemporaryDirectory() as tmp:
        base = Path(tmp) / "base"
        base.mkdir()
        archive = subprocess.run(["git", "archive", opts.base], cwd=ROOT, check=True,
                                 capture_output=True).stdout
        subprocess.run(["tar", "-x", "-C", str(base)], input=archive, check=True)
        jobs = [(tree, args) for args in lines for tree in (base, ROOT)]
        with concurrent.futures.ThreadPoolExecutor(opts.jobs) as pool:
            results = list(pool.map(lambda j: run(j[0], j[1], sys.executable), jobs))
    differ = 0
    for i, args in enumerate(lines):
        old, new = results[2 * i], results[2 * i + 1]
        what = [k for k in ("rc", "stdout", "stderr") if old[k] != new[k]]
        if old["files"].keys() != new["files"].keys():
            what.append(f"files {sorted(old['files'])} != {sorted(new['files'])}")
        else:
            what += [f"file {n}" for n in old["files"] if old["files"][n] != new["files"][n]]
        if what:
            differ += 1
            print("DIFFERS odinc " + " ".join(args) + ": " + ", ".join(what))
    n_files = sum(len(r["files"]) for r in results[1::2])
    print(f"{len(lines)} command lines, {n_files} files: {differ} differ from {opts.base}")
    return 1 if differ else 0


if __name__ == "__main__":
    sys.exit(main())
