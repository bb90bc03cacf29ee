"""ODIN's on-board loops (odinc.integrate.feedback): a closed-form step response, the nominal
flight unchanged, the noise stream, the stability limit, and bad input."""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import MM, ROOT

from odinc.flight.thruster_chain import OnboardChain
from odinc.integrate.controls import PiecewiseLinearControl
from odinc.integrate.feedback import Feedback, Loop, LoopController, NoiseSource, Reference
from odinc.integrate.kernel import simulate
from odinc.mission.feedback import stability_problem
from odinc.mission.presets import ODIN
from odinc.model.dynamics import VehicleModel

UM = 1e-6


def _heave_only_vehicle() -> VehicleModel:
    """ODIN without restoring forces and without heave drag: heave is a pure mass."""
    return VehicleModel(**{**ODIN, "drag": (231.0, 231.0, 0.0, 1.0, 1.0, 1.0)}, restoring=False)


def _hold_reference(times: np.ndarray, depth_m: float) -> Reference:
    n = times.size
    return Reference(t_s=times, position_m=np.tile([[0.0], [0.0], [depth_m]], (1, n)),
                     rotation=np.repeat(np.eye(3)[:, :, None], n, axis=2),
                     omega_rad_s=np.zeros((3, n)), earth_velocity_m_s=np.zeros((3, n)))


def _step(kp: float, kd: float, rate_hz: float, t_end: float, step_m: float):
    model = _heave_only_vehicle()
    feedback = Feedback((("depth", Loop(kp, kd, rate_hz, 0.0, 0.0)),))
    updates = feedback.update_times(t_end)
    loops = LoopController(feedback, _hold_reference(updates, 1.0), np.zeros(1),
                           OnboardChain(None), lambda t: np.zeros(6), None, t_end, record=True)
    control = PiecewiseLinearControl(np.array([0.0, t_end]), np.zeros((6, 2)))
    run = simulate(model, control, t_end, [0.0, 0.0, 1.0 + step_m], [0.0, 0.0, 0.0], updates,
                   loops=loops)
    return model, updates, run


def test_a_depth_step_is_the_sampled_pd_in_closed_form():
    """A depth loop on a pure heave mass m = m_rigid + M_f^w = 193.8 kg (no drag, no
    restoring), started 0.1 m below its reference.

    Sampled every T and held, u_k = −k_p e_k − k_d v_k, the exact recursion is
    e_{k+1} = e_k + T v_k + T² u_k / 2m, v_{k+1} = v_k + T u_k / m: the simulator must give
    it to the integrator's accuracy. As T → 0 it tends to the continuous second-order step
    e(t) = e₀ e^{−ζω t}(cos ω_d t + ζ/√(1 − ζ²) sin ω_d t), ω = √(k_p/m),
    ζ = k_d / (2√(k_p m)), ω_d = ω√(1 − ζ²); at 20 Hz the hold's half-sample delay leaves it
    within 2 mm of a 0.1 m step."""
    kp, kd, rate, e0 = 48.45, 155.04, 20.0, 0.1  # ω = 0.5 rad/s, ζ = 0.8
    model, t, run = _step(kp, kd, rate, 20.0, e0)
    m = float(model.mass_kg + model.added_mass_kg[2])
    dt = 1.0 / rate
    e, v = e0, 0.0
    exact = []
    for _ in t:
        exact.append(e)
        u = -kp * e - kd * v
        e, v = e + dt * v + dt * dt * u / (2.0 * m), v + dt * u / m
    flown = run.position_m[2] - 1.0
    np.testing.assert_allclose(flown, exact, atol=1 * UM)
    omega, zeta = math.sqrt(kp / m), kd / (2.0 * math.sqrt(kp * m))
    wd = omega * math.sqrt(1.0 - zeta**2)
    closed = e0 * np.exp(-zeta * omega * t) * (np.cos(wd * t) + zeta / math.sqrt(1 - zeta**2)
                                                * np.sin(wd * t))
    assert np.max(np.abs(flown - closed)) < 2 * MM
    # The overshoot of ζ = 0.8, e^{−πζ/√(1−ζ²)} = 1.5 %, shows.
    assert -flown.min() == pytest.approx(e0 * math.exp(-math.pi * zeta / math.sqrt(1 - zeta**2)),
                                         rel=0.05)


def test_the_sampled_loop_is_unstable_where_jury_says():
    """k_d T / m = 2 is the edge: below it (1.9) the step decays, above it (2.3: one
    eigenvalue of the recursion is −1.32 with k_p = 0.2 k_d) it grows."""
    m = float(_heave_only_vehicle().mass_kg + _heave_only_vehicle().added_mass_kg[2])
    rate = 2.0
    for b, grows in ((1.9, False), (2.3, True)):
        kd = b * m * rate
        _, _, run = _step(0.2 * kd, kd, rate, 30.0, 0.1)
        tail = np.abs(run.position_m[2, -4:] - 1.0).max()
        assert bool(tail > 1.0) is grows
    assert stability_problem(10.0, 2.1 * 123.8 * rate, rate, 123.8) is not None
    assert stability_problem(10.0, 1.9 * 123.8 * rate, rate, 123.8) is None
    assert "kd above" in stability_problem(1000.0, 10.0, rate, 123.8)


def test_the_noise_of_a_run_depends_on_the_seed_and_the_run_only():
    a = NoiseSource(5, 0, 4)
    b = NoiseSource(5, 2, 2)  # runs 2 and 3 alone
    first = [a(i) for i in range(300)]
    second = [b(i) for i in range(300)]
    np.testing.assert_array_equal(np.array(first)[:, :, 2:], np.array(second))
    assert abs(np.mean(first)) < 0.05 and np.std(first) == pytest.approx(1.0, abs=0.05)


def test_with_no_error_the_loops_add_nothing():
    """The reference is the nominal flight: flown nominally with every loop on, the flight
    is the open-loop one (to the integrator's accuracy), and nothing saturates."""
    from odinc.cli.loading import load_and_compile
    from odinc.flight.fly import Perturbation, fly
    from odinc.integrate.feedback import design_gains
    from odinc.mission.feedback import DEFAULT_NOISE

    _, c = load_and_compile(ROOT / "missions" / "bulb" / "strategy3-concatenated.yaml")
    loops = tuple((n, Loop(*design_gains(c.model, n, 2.0, c.layout), 2.0, *DEFAULT_NOISE[n]))
                  for n in ("depth", "roll", "pitch", "yaw", "position"))
    open_loop = fly(c, "pwc")
    closed = fly(c, "pwc", Perturbation(feedback=Feedback(loops)))
    assert np.max(np.abs(closed.simulated[:3] - open_loop.simulated[:3])) < 1e-5
    assert np.max(np.abs(closed.simulated[3:] - open_loop.simulated[3:])) < 1e-6
    assert closed.saturated_fraction == 0.0
