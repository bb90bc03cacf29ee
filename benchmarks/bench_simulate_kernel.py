"""Benchmark of the forward-simulation kernel (odinc.integrate.kernel): speed and accuracy.

Standalone: builds ODIN's VehicleModel directly (Table 1 of the paper; rotational drag
provisional) and the paper's Table 5 upload schedule (a ~49 s mission, 18 knots), then
prints

* one simulation in process (best of several): with 10 Hz samples and final state only;
* the floor set by the model: RHS evaluations × the cost of one evaluation of the
  single run's right-hand side in floats (odinc.model.dynamics.body_acceleration and the
  kinematics around it);
* the integrator's own error: against a run at a much tighter tolerance;
* a 1000-run Monte Carlo (drag, added mass, yaw offset and current perturbed) in one
  vectorised batch, in one process and with ``workers=2``, and its error.

Figures only, no assertions. Run: ``python benchmarks/bench_simulate_kernel.py``.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

import numpy as np
from timing import best_of

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from odinc.integrate.kernel import (
    DEFAULT_TOLERANCE,
    PiecewiseLinearControl,
    simulate,
    simulate_batch,
)
from odinc.integrate.vehicle_rhs import SingleRightHandSide as _SingleRightHandSide
from odinc.model.dynamics import VehicleModel, forward_dynamics
from odinc.model.kinematics import rotation_from_euler

START_POSITION_M = (0.0, 0.0, 1.5)  # the paper's η_init
RUNS = 1000
SEED = 20100


def odin_model(**batched) -> VehicleModel:
    """ODIN, Table 1; keyword arrays replace fields (with a trailing batch axis)."""
    fields = {
        "mass_kg": 123.8,
        "added_mass_kg": [70.0, 70.0, 70.0],
        "inertia_kg_m2": [5.46, 5.29, 5.72],
        "added_inertia_kg_m2": [0.0, 0.0, 0.0],
        "drag": [231.0, 231.0, 231.0, 3.0, 3.0, 3.0],
        "weight_n": 1214.5,
        "buoyancy_n": 1215.8,
        "cg_m": [0.0, 0.0, 0.0],
        "cb_m": [0.0, 0.0, -0.007],
    }
    fields.update(batched)
    return VehicleModel(**fields)


def table5_schedule() -> PiecewiseLinearControl:
    """The paper's Table 5 knots (X, Y, Z, K, M, N), linear in between."""
    rows = [
        (0.0, (0, 0, 0, 0, 0, 0)),
        (0.9, (0.45, 0, 1.2, 0, -2.91, 0)),
        (5.9, None),
        (6.8, (-10.7, 0, 7.6, 0, -2.91, 0)),
        (31.9, None),
        (32.8, (4.56, 0, 5.02, 0, -2.91, 0)),
        (37.7, None),
        (38.6, (-32.7, 0, 30.04, 0, 0, 0)),
        (41.4, None),
        (42.3, (30.99, 0, 30.04, 0, 0, 0)),
        (43.5, None),
        (44.4, (32.7, 0, 30.04, 0, 0, 0)),
        (45.1, None),
        (46.0, (32.7, 0, -24.56, 0, 0, 0)),
        (46.3, None),
        (47.2, (-30.99, 0, -24.56, 0, 0, 0)),
        (48.4, None),
        (49.3, (0, 0, 0, 0, 0, 0)),
    ]
    t, w = [], []
    for t_s, wrench in rows:
        t.append(t_s)
        w.append(w[-1] if wrench is None else wrench)  # "same": a plateau
    return PiecewiseLinearControl(np.array(t), np.array(w, dtype=float).T)



def perturbed_models(runs: int, rng) -> tuple[VehicleModel, np.ndarray, np.ndarray]:
    """Monte-Carlo inputs: drag ×U(0.8, 1.2) per component, added mass ×U(0.8, 1.2) per
    axis, start yaw U(−5°, 5°), horizontal current U(−0.05, 0.05) m/s per axis."""
    drag = np.array([231.0, 231.0, 231.0, 3.0, 3.0, 3.0])[:, None] * rng.uniform(
        0.8, 1.2, (6, runs)
    )
    added = 70.0 * rng.uniform(0.8, 1.2, (3, runs))
    k = lambda v: np.repeat(np.asarray(v, dtype=float)[..., None], runs, axis=-1)
    model = odin_model(
        mass_kg=k(123.8),
        added_mass_kg=added,
        inertia_kg_m2=k([5.46, 5.29, 5.72]),
        added_inertia_kg_m2=k([0.0, 0.0, 0.0]),
        drag=drag,
        weight_n=k(1214.5),
        buoyancy_n=k(1215.8),
        cg_m=k([0.0, 0.0, 0.0]),
        cb_m=k([0.0, 0.0, -0.007]),
    )
    attitude = np.zeros((3, runs))
    attitude[2] = np.radians(rng.uniform(-5.0, 5.0, runs))
    current = np.zeros((3, runs))
    current[:2] = rng.uniform(-0.05, 0.05, (2, runs))
    return model, attitude, current


def main() -> None:
    control = table5_schedule()
    t_end = float(control.t_s[-1])
    model = odin_model()
    samples = np.linspace(0.0, t_end, round(t_end * 10) + 1)
    print(
        f"odinc.integrate.kernel benchmark: ODIN, Table 5 schedule ({control.t_s.size} knots, "
        f"{t_end} s); {os.cpu_count()} CPUs, load average {os.getloadavg()[0]:.2f}"
    )
    print(f"default tolerance rtol = atol = {DEFAULT_TOLERANCE:g}")

    # -- one run --------------------------------------------------------------------
    def one(samples_s, **kw):
        return simulate(model, control, t_end, START_POSITION_M, (0, 0, 0), samples_s, **kw)

    one([t_end])  # warm up imports and caches
    t_dense, run = best_of(7, lambda: one(samples))
    t_final, run_final = best_of(7, lambda: one([t_end]))
    st = run.stats
    print("\nsingle run, in process (best of 7)")
    print(
        f"  with {samples.size} samples (10 Hz): {t_dense * 1e3:8.1f} ms   "
        f"{st.steps} steps, {st.rejected_steps} rejected/redone, {st.rhs_evaluations} RHS"
    )
    print(
        f"  final state only:        {t_final * 1e3:8.1f} ms   "
        f"{run_final.stats.rhs_evaluations} RHS, "
        f"{t_final / run_final.stats.rhs_evaluations * 1e6:.0f} µs per RHS"
    )

    rhs = _SingleRightHandSide(model, None, None)
    y = [0.0, 0.0, 1.5, 1.0, 0.0, 0.0, 0.0, 0.1, 0.1, 0.1, 0.1, 0.1, 0.1]
    sig = [1.0] * 6
    t_fd, _ = best_of(5, lambda: [rhs.floats(y, sig) for _ in range(1000)])
    floor = run_final.stats.rhs_evaluations * t_fd / 1000
    print(
        f"  the right-hand side alone: {t_fd / 1000 * 1e6:6.2f} µs per evaluation (one run, "
        f"floats), so {floor * 1e3:.1f} ms of the final-only run is the model itself"
    )
    rot = rotation_from_euler(np.zeros(3))[:, :, None]
    t_arr, _ = best_of(5, lambda: [forward_dynamics(model, rot, np.full((6, 1), 0.1),
                                                    np.ones((6, 1))) for _ in range(1000)])
    print(f"  (forward_dynamics on (6, 1) arrays, for comparison: {t_arr / 1000 * 1e6:.1f} µs per call)")

    ref = one(samples, rtol=1e-13, atol=1e-13, max_step_s=0.25)
    pos_err = np.linalg.norm(run.position_m - ref.position_m, axis=0)
    att_err = np.max(np.abs(run.attitude_rad - ref.attitude_rad))
    print(f"  integrator error vs a run at rtol = atol = 1e-13 ({ref.stats.rhs_evaluations} RHS):")
    print(
        f"    position: max {pos_err.max():.2e} m, final {pos_err[-1]:.2e} m; "
        f"attitude max {att_err:.2e} rad"
    )
    print(
        f"  final pose: {np.round(run.position_m[:, -1], 4)} m, "
        f"{np.round(np.degrees(run.attitude_rad[:, -1]), 3)} deg"
    )

    # -- Monte Carlo -------------------------------------------------------------------
    rng = np.random.default_rng(SEED)
    mc_model, attitude, current = perturbed_models(RUNS, rng)

    def batch(tol, workers=1):
        return simulate_batch(
            mc_model,
            control,
            t_end,
            START_POSITION_M,
            attitude,
            current_earth_m_s=current,
            rtol=tol,
            atol=tol,
            workers=workers,
        )

    print(f"\nMonte Carlo, {RUNS} runs in one vectorised batch")
    mc_ref = batch(1e-11)
    for tol in (DEFAULT_TOLERANCE, 1e-6):
        t_mc, mc = best_of(3, lambda tol=tol: batch(tol))
        err = np.linalg.norm(mc.final_position_m - mc_ref.final_position_m, axis=0)
        print(
            f"  rtol = atol = {tol:g}: one process {t_mc:6.3f} s  "
            f"({mc.stats.steps} steps, {mc.stats.rhs_evaluations} RHS, "
            f"{t_mc / mc.stats.rhs_evaluations * 1e6:.0f} µs per RHS); "
            f"final-position error vs 1e-11: max {err.max():.1e} m, median {np.median(err):.1e} m"
        )
        t_two, two = best_of(3, lambda tol=tol: batch(tol, workers=2))
        final_two, evals = two.final_position_m, two.stats.rhs_evaluations
        agree = np.max(np.abs(final_two - mc.final_position_m))
        print(
            f"      workers=2 (two processes of {RUNS // 2} runs): {t_two:6.3f} s "
            f"(process start included; {evals} RHS in all; "
            f"differs from one batch by ≤ {agree:.1e} m)"
        )
    spread = np.linalg.norm(
        mc_ref.final_position_m - np.median(mc_ref.final_position_m, axis=1, keepdims=True), axis=0
    )
    print(
        f"  spread of the final position (perturbations): median {np.median(spread):.3f} m, "
        f"95th percentile {np.percentile(spread, 95):.3f} m"
    )


if __name__ == "__main__":
    main()
