"""The slowest refusals, built on purpose (issue #13: refusing any input within the schema's
limits takes <= 2 s): missions just over a size limit (one day, 1 000 000 thruster samples)
by the paths that only planning, ``auto`` durations or the shooting fit would find late.

Each case runs ``odinc check FILE`` and ``odinc compile FILE -o DIR`` in a subprocess of
this tree's odinc; printed: the wall time, the subprocess's peak memory (``ru_maxrss``
from ``os.wait4``), the exit code and the head of the first stderr line. Asserts nothing.

    python benchmarks/bench_refusal.py [--only SUBSTRING] [--timeout-s 120] [--commands check,compile]
                                       [--odinc-root DIR]

``--odinc-root``: run another tree's odinc (e.g. ``git archive REV | tar -x -C DIR``) on
the same cases, for a before/after.
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from timing import ROOT, subprocess_env

HEAD = "odinc: 1\nvehicle: odin\n"
FULL = HEAD + "bulb: full_scale\nstart: {position_m: [-6, 0, 1.5]}\n"


def _legs(lines: list[str]) -> str:
    return "legs:\n" + "".join(f"  - {line}\n" for line in lines)


def cases() -> dict[str, str]:
    """name -> mission text: each over a limit (or refused for another reason found late)."""
    out: dict[str, str] = {}
    # 1093 s each, 1135 s after the first (the transit back); impulse: ~81 s of ramps each.
    # The limit is crossed at 72 (ramps counted), 77 (without); 2..71 collide with the bulb
    # on the transit back (a clearance refusal, found after planning).
    for n in (2, 20, 55, 71, 72, 76, 80, 1000):
        out[f"bulb-survey x{n}"] = FULL + _legs(["{kind: bulb-survey}"] * n)
    for n in (72, 76):
        out[f"bulb-survey x{n} impulse"] = (FULL + "discretise: {method: impulse}\n"
                                            + _legs(["{kind: bulb-survey}"] * n))
    out["(hold, bulb-survey) x72"] = FULL + _legs(["{kind: hold, duration_s: 1}", "{kind: bulb-survey}"] * 72)
    out["bulb-survey tilt auto x80"] = FULL + _legs(["{kind: bulb-survey, tilt_deg: auto}"] * 80)
    for rate in (700, 1000):  # one survey: 1093 s at the sample limit (700 Hz: valid)
        out[f"bulb-survey at {rate} Hz"] = (FULL + f"discretise: {{sample_rate_hz: {rate}}}\n"
                                            + _legs(["{kind: bulb-survey}"]))
    out["(hold, bulb-survey) at 860 Hz"] = (FULL + "discretise: {sample_rate_hz: 860}\n"
                                            + _legs(["{kind: hold, duration_s: 1}", "{kind: bulb-survey}"]))
    for spacing in (0.02, 0.005):
        out[f"side-transects spacing {spacing}"] = FULL + _legs(
            [f"{{kind: side-transects, spacing_m: {spacing}}}"])
    out["side-transects spacing 0.05 at 60 Hz"] = (FULL + "discretise: {sample_rate_hz: 60}\n"
                                                   + _legs(["{kind: side-transects, spacing_m: 0.05}"]))
    out["side-transects spacing 1 mm"] = FULL + _legs(["{kind: side-transects, spacing_m: 0.001}"])
    out["bottom-pass 600 s at 1000 Hz (valid)"] = (
        FULL + "discretise: {sample_rate_hz: 1000, method: impulse}\n"
        + _legs(["{kind: bottom-pass, from_m: -0.5, to_m: 6, duration_s: 600}"]))
    out["front-arc x2000 at 100 Hz"] = (FULL + "discretise: {sample_rate_hz: 100}\n"
                                        + _legs(["{kind: front-arc}", "{kind: front-arc, direction: up}"] * 1000))
    auto = "{kind: translate, delta_m: [2, 0, 0], duration_s: auto}"
    back = "{kind: translate, delta_m: [-2, 0, 0], duration_s: auto}"
    out["auto translate x400 at 1000 Hz"] = (HEAD + "discretise: {sample_rate_hz: 1000}\n"
                                             + _legs([auto, back] * 200))
    out["auto translate x4000 at 100 Hz"] = (HEAD + "discretise: {sample_rate_hz: 100}\n"
                                             + _legs([auto, back] * 2000))
    out["auto translate x400 distinct at 1000 Hz"] = HEAD + "discretise: {sample_rate_hz: 1000}\n" + _legs([
        f"{{kind: translate, delta_m: [{(-1) ** i * (2 + 0.001 * i):.3f}, 0, 0], duration_s: auto}}"
        for i in range(400)])
    out["sequence of 4000 x 21 s at 10 Hz"] = HEAD + _legs(
        ["{kind: sequence, legs: [" + ", ".join(
            ["{kind: translate, delta_m: [1, 0, 0], duration_s: 21}",
             "{kind: translate, delta_m: [-1, 0, 0], duration_s: 21}"] * 2000) + "]}"])
    # Issue #25's: a 12 h hold for the shooting fit (4.1 GB after 110 s), the same added to
    # the top pass, 5000 invalid survey legs (5.5 s, 15 000 stderr lines), 5000 saturating
    # legs of 0.01 s at 100 Hz (40 001 stderr lines), subnormal floors.
    out["hold 12 h, shooting"] = HEAD + _legs(["{kind: hold, duration_s: 43200}",
                                               "{kind: translate, delta_m: [1, 0, 0], duration_s: 10}"])
    top = (ROOT / "missions" / "bulb" / "strategy2-top-pass.yaml").read_text()
    out["strategy2-top-pass + 12 h hold"] = top.replace("legs:\n", "legs:\n  - {kind: hold, duration_s: 43200}\n", 1)
    out["side-transects x5000 invalid"] = FULL + _legs(["{kind: side-transects, spacing_m: -1}"] * 5000)
    out["saturating 0.01 s x5000 at 100 Hz"] = (HEAD + "discretise: {method: impulse, sample_rate_hz: 100}\n"
                                               + _legs(["{kind: translate, delta_m: [0.05, 0, 0], duration_s: 0.01}"] * 5000))
    out["spacing 5e-324"] = FULL + _legs(["{kind: side-transects, spacing_m: 5e-324}"])
    return out


def run(argv: list[str], timeout_s: float, env: dict, cwd: Path) -> tuple[float, float, int | None, str]:
    """(wall s, peak MB, exit code or None past the timeout, first stderr line)."""
    with tempfile.TemporaryFile() as err:
        t0 = time.perf_counter()
        proc = subprocess.Popen(argv, cwd=cwd, env=env, stdout=subprocess.DEVNULL,
                                stderr=err, start_new_session=True)
        code: int | None = None
        while True:
            pid, status, usage = os.wait4(proc.pid, os.WNOHANG)
            if pid:
                code = os.waitstatus_to_exitcode(status)
                break
            if time.perf_counter() - t0 > timeout_s:
                os.killpg(proc.pid, 9)
                _, status, usage = os.wait4(proc.pid, 0)
                break
            time.sleep(0.01)
        proc.returncode = code if code is not None else -9  # reaped: keep Popen from waiting
        wall = time.perf_counter() - t0
        err.seek(0)
        first = (err.read().decode(errors="replace").splitlines() or [""])[0]
    return wall, usage.ru_maxrss / 1024.0, code, first


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--only", default="", help="run the cases whose name contains this")
    ap.add_argument("--timeout-s", type=float, default=120.0)
    ap.add_argument("--commands", default="check,compile")
    ap.add_argument("--odinc-root", type=Path, default=ROOT)
    args = ap.parse_args()
    root = args.odinc_root.resolve()
    env = subprocess_env(root)  # and run from there: ``python -m odinc`` looks in the cwd first
    print(f"load average: {os.getloadavg()[0]:.2f}", flush=True)
    worst = (0.0, "")
    with tempfile.TemporaryDirectory(prefix="refuse-bench-") as tmp:
        work = Path(tmp)
        subprocess.run([sys.executable, "-m", "odinc", "--help"], cwd=root, env=env,
                       stdout=subprocess.DEVNULL, check=True)  # warm-up: .pyc caches
        for name, text in cases().items():
            if args.only not in name:
                continue
            path = work / "case.yaml"
            path.write_text(text, encoding="utf-8")
            for command in args.commands.split(","):
                out = work / "out"
                shutil.rmtree(out, ignore_errors=True)
                argv = [sys.executable, "-m", "odinc", command, str(path)]
                if command == "compile":
                    argv += ["-o", str(out)]
                wall, peak, code, first = run(argv, args.timeout_s, env, root)
                shown = "timeout" if code is None else code
                print(f"{name:52s} {command:8s} {wall:7.2f} s {peak:6.0f} MB  exit {shown}  "
                      f"{first.removeprefix(str(path) + ':')[:110]}", flush=True)
                if code != 0 and wall > worst[0]:
                    worst = (wall, f"{name} ({command})")
    print(f"slowest refusal (or timeout): {worst[0]:.2f} s, {worst[1]}; "
          f"load average {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
