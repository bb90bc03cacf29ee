"""The shooting fit's cost is bounded before work and linear in a leg's length (issue #25,
item 3).

Before the fix a ``hold`` of 3600 s then a 1 m translate (shooting, ``max_plateau_s`` 2)
reached 4.3 GB and a MemoryError, and 300/600/1200 s holds took 111/277/949 MB: the hold was
split into 1242 plateaus of 2 s, whose Jacobian batch flew 14 916 runs of 2487 knots each
(quadratic in the hold). The layout now caps a leg's plateaus
(:data:`odinc.compiler.shooting.layout.MAX_LEG_PLATEAUS`), and
:mod:`odinc.compiler.shooting.cost` refuses a fit over its documented limits before any
flight (the cap itself is tested in tests/unit/test_shooting_layout.py).
"""

from __future__ import annotations

import resource
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest
from conftest import unwrapped

from odinc.compiler.shooting.cost import MAX_FIT_ESTIMATE_S, MAX_FIT_LEG_S

#: Address-space limit of the subprocess, bytes: the target of issue #25 for a 1 h hold is
#: 400 MB; the interpreter with numpy and scipy maps about 150 MB of it before any work.
LIMIT_B = 400 * 1000 * 1000


def hold_text(hold_s: float) -> str:
    return textwrap.dedent(f"""\
        odinc: 1
        name: hold
        vehicle: {{preset: odin}}
        start: {{position_m: [0, 0, 0], attitude_deg: [0, 0, 0]}}
        legs:
          - {{kind: hold, duration_s: {hold_s}}}
          - {{kind: translate, delta_m: [1, 0, 0], frame: body, duration_s: 20}}
        """)


def run_limited(args: list[str], cwd: Path, limit_b: int = LIMIT_B) -> subprocess.CompletedProcess:
    def limited() -> None:  # runs in the child before exec
        resource.setrlimit(resource.RLIMIT_AS, (limit_b, limit_b))

    return subprocess.run([sys.executable, "-m", "odinc", *args], cwd=cwd, capture_output=True,
                          text=True, check=False, preexec_fn=limited, timeout=600)


def _compile_a_1200_s_hold(directory: Path):
    (directory / "hold.yaml").write_text(hold_text(1200))
    r = run_limited(["compile", "hold.yaml", "-o", "out", "-f", "json"], directory)
    return r, directory


@pytest.mark.beside(job=_compile_a_1200_s_hold)  # 3 s of CPU: beside the other tests
def test_a_1200_s_hold_compiles_in_bounded_memory(beside):
    """Compiled in a subprocess limited to 400 MB of address space (949 MB of RSS before
    the fix); the leg ends are met, as for every fit. The hold strayed 140 mm from its
    point mid-leg (the entry ramp's kick, barely damped at rest) and needed
    --allow-deviation until the repair pass took holds this long: now within the 5 cm
    limit (7.7 mm when measured), so compiled as it is."""
    import json

    r, directory = beside
    assert r.returncode == 0, r.stderr
    assert (directory / "out" / "hold.upload.csv").is_file()
    plan = json.loads((directory / "out" / "hold.plan.json").read_text())
    assert max(end["path_deviation_m"] for end in plan["shooting"]["leg_ends"]) <= 0.05


def _compile_a_5_h_hold(directory: Path):
    """The 5 h hold compiled as the file says (shooting) into ``out``, then with
    ``--method impulse`` into ``impulse``."""
    (directory / "hold.yaml").write_text(hold_text(18000))
    refused = run_limited(["compile", "hold.yaml", "-o", "out"], directory)
    # Impulse writes 5 h of samples (75 MB of files, streamed) and flies the schedule for
    # NAME.reference.csv (5 h at 10 Hz): 12 h measured 362 MB of peak RSS, so 1 GB of
    # address space here, not the fit's 400 MB.
    impulse = run_limited(["compile", "hold.yaml", "-o", "impulse", "--method", "impulse"],
                          directory, limit_b=1000 * 1000 * 1000)
    return refused, impulse, directory


@pytest.mark.beside(job=_compile_a_5_h_hold)  # 3 s of CPU: beside the other tests
def test_a_5_h_hold_is_refused_before_work(beside):
    """Over the fit's documented limit on a leg's length (4 h): exit 2, one located line at
    discretise.method naming the leg and the limit, nothing written, within the
    subprocess's memory; impulse compiles it, as the line says (tests/system/
    test_reliability.py refuses a 12 h hold alike; 5 h here, so that the impulse compile
    writes 5 h of samples, not 12)."""
    r, impulse, directory = beside
    assert r.returncode == 2, r.stderr
    lines = unwrapped(r.stderr).strip().splitlines()
    assert len(lines) == 1, r.stderr
    assert lines[0].startswith("hold.yaml:1:1: discretise.method: shooting: ")
    assert "hold (legs[0]) lasts 18000 s;" in lines[0]
    assert f"may last at most {MAX_FIT_LEG_S:g} s" in lines[0]
    assert "discretise.method: impulse" in lines[0]
    assert not (directory / "out").exists() or not any((directory / "out").iterdir())
    assert impulse.returncode == 0, impulse.stderr
    assert (directory / "impulse" / "hold.upload.csv").is_file()


def _check_many_tiny_legs(directory: Path):
    legs = "".join("  - {kind: hold, duration_s: 0.01}\n" for _ in range(5000))
    text = ("odinc: 1\nname: tiny\nvehicle: {preset: odin}\n"
            "start: {position_m: [0, 0, 0], attitude_deg: [0, 0, 0]}\nlegs:\n" + legs)
    (directory / "tiny.yaml").write_text(text)
    return run_limited(["check", "tiny.yaml"], directory)


@pytest.mark.beside(job=_check_many_tiny_legs)  # under 1 s of CPU, beside the other tests
def test_many_tiny_legs_are_refused_before_work(beside):
    """5000 holds of 0.01 s (no answer after 110 s before): the estimate counts every leg's
    fixed cost and refuses them; check says so with one line, exit 2."""
    r = beside
    assert r.returncode == 2, r.stderr
    lines = unwrapped(r.stderr).strip().splitlines()
    assert len(lines) == 1 and "fitting 5000 legs" in lines[0], r.stderr
    assert f"at most {MAX_FIT_ESTIMATE_S:g} s are allowed" in lines[0]


def test_the_estimate_counts_the_finer_nodes_of_fast_legs():
    """A 30 t vehicle with ODIN's inertia swings at 20 rad/s, so its legs' variational
    equations are stepped on nodes 0.005 s apart instead of 0.2 s
    (:func:`odinc.compiler.shooting.sensitivity.node_step_s`): its 1800 s move took 45.5 s
    where ODIN's took 11.7 s, and the estimate said 10.4 s for both (found by a review: a
    mission admitted at 290 s could run for half an hour). The extra nodes are counted now
    (:data:`odinc.compiler.shooting.cost.REFINED_NODE_S`), so six such moves are refused
    before any flight (MissionError at discretise.method, exit 2 on the command line),
    while ODIN's six are estimated as before."""
    from conftest import mission

    from odinc.compiler.pipeline import compile_mission
    from odinc.compiler.shooting.cost import fit_cost
    from odinc.compiler.shooting.layout import plateau_layout
    from odinc.compiler.shooting.sensitivity import planned_rates_1_s
    from odinc.errors import MissionError

    heavy = {"preset": "odin", "mass_kg": 30000, "weight_n": 294300.0, "buoyancy_n": 294301.3}
    legs = [{"kind": "translate", "delta_m": [100, 0, 0], "duration_s": 1800}] * 6
    top = {"start": {"position_m": [0, 0, 3]}, "discretise": {"method": "shooting"}}
    with pytest.raises(MissionError, match=r"discretise\.method: shooting: fitting 6 legs .* "
                                           r"estimated at \d+ s of work"):
        compile_mission(mission(legs, vehicle=heavy, **top), coverage=False, allocate=False)
    estimates = []
    for vehicle in (heavy, "odin"):
        c = compile_mission(mission(legs, vehicle=vehicle, **top), coverage=False,
                            allocate=False, fit=False)
        layout = plateau_layout(c.schedule, 6, 2.0)
        rates = planned_rates_1_s(c.model, c.plan.legs)
        plain = fit_cost(layout, 6, 4.0)
        estimates.append((plain.estimate_s, fit_cost(layout, 6, 4.0, rates).estimate_s))
    (heavy_plain, heavy_counted), (odin_plain, odin_counted) = estimates
    assert heavy_counted > MAX_FIT_ESTIMATE_S > 3 * heavy_plain
    assert odin_counted == odin_plain < MAX_FIT_ESTIMATE_S


def test_a_fit_over_the_limits_is_refused_before_the_legs_rates_are_computed(monkeypatch):
    """The legs' rates (the finer nodes' cost) were computed before the estimate could
    refuse anything: 20 000 tiny holds took 15.5 s to refuse instead of 3.4 s (found by a
    review). The estimate without them refuses first; the rates come only for a fit that
    passes it (and are then counted: the test above)."""
    from conftest import mission

    from odinc.compiler.pipeline import compile_mission
    from odinc.compiler.shooting import sensitivity
    from odinc.errors import MissionError

    def not_now(model, legs):
        raise AssertionError("the rates were computed before the refusal")

    monkeypatch.setattr(sensitivity, "planned_rates_1_s", not_now)
    legs = [{"kind": "hold", "duration_s": 0.01}] * 5000
    with pytest.raises(MissionError, match="fitting 5000 legs"):
        compile_mission(mission(legs, discretise={"method": "shooting"}), coverage=False,
                        allocate=False)
