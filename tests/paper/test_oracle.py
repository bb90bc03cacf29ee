"""Independent oracle: the continuous control, integrated forward, reproduces the plan.

For every leg kind whose control comes from Eq. 15 (all but ``settle``), the dynamics
G v' = sigma + F(R, v) are integrated from rest at the start pose under the planned
control sigma(t) with a tight-tolerance DOP853 (restarted at every flow boundary, where
sigma jumps), and the simulated pose must stay within 1 mm and 0.01 deg of the plan.
This checks the planned velocities and accelerations, the Coriolis terms and the
restoring compensation together.
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from conftest import DEG, LEGS, MM, mission
from scipy.integrate import solve_ivp

from odinc.compiler.pipeline import compile_mission
from odinc.compiler.schedule.continuous import mission_control
from odinc.model.dynamics import forward_dynamics
from odinc.model.kinematics import quaternion_to_rotation, rotation_to_quaternion


def _rhs(model, plan, model_flown=None):
    flown = model if model_flown is None else model_flown

    def f(t, y):
        q = y[3:7] / np.linalg.norm(y[3:7])
        rot = quaternion_to_rotation(q)
        v = y[7:]
        sigma = mission_control(model, plan, np.array([t]))
        vdot = forward_dynamics(flown, rot[:, :, None], v[:, None], sigma)[:, 0]
        w, x, yq, z = q
        p, qq, r = v[3:]
        qdot = 0.5 * np.array([-x * p - yq * qq - z * r, w * p + yq * r - z * qq,
                               w * qq + z * p - x * r, w * r + x * qq - yq * p])
        return np.concatenate([rot @ v[:3], qdot, vdot])

    return f


def fly_continuous(compiled, samples_per_piece: int = 40, model_flown=None):
    """Integrate under the continuous control of ``compiled`` (on ``model_flown`` if given,
    else on the model the control was computed for); returns times (N,) and states
    (13, N): position, quaternion, body twist."""
    plan, model = compiled.plan, compiled.model
    cuts = sorted({0.0, plan.duration_s} | {f.t0_s for leg in plan.legs for f in leg.flows}
                  | {f.t1_s for leg in plan.legs for f in leg.flows} | {leg.t0_s for leg in plan.legs})
    first = plan.legs[0]
    y = np.concatenate([first.start_position_m, rotation_to_quaternion(first.start_rotation), np.zeros(6)])
    ts, ys = [], []
    for a, b in itertools.pairwise(cuts):
        if b - a < 1e-12:
            continue
        # Evaluate the control just inside the piece so a jump at `a` is taken from the right.
        t_eval = np.linspace(a, b, samples_per_piece)
        sol = solve_ivp(_rhs(model, plan, model_flown), (a, b), y, method="DOP853", rtol=1e-10, atol=1e-11,
                        t_eval=t_eval)
        assert sol.success, sol.message
        ts.append(sol.t)
        ys.append(sol.y)
        y = sol.y[:, -1]
    return np.concatenate(ts), np.concatenate(ys, axis=1)


def _errors(compiled):
    t, y = fly_continuous(compiled)
    out_pos, out_ang = [], []
    for leg in compiled.plan.legs:
        sel = (t >= leg.t0_s) & (t <= leg.t1_s)
        rot, pos, _, _ = leg.state(t[sel])
        out_pos.append(np.linalg.norm(y[:3, sel] - pos, axis=0).max())
        q = y[3:7, sel] / np.linalg.norm(y[3:7, sel], axis=0)
        r_sim = quaternion_to_rotation(q)
        # angle of R_plan^T R_sim
        tr = np.einsum("jin,jin->n", rot, r_sim)
        out_ang.append(np.degrees(np.arccos(np.clip((tr - 1) / 2, -1, 1))).max())
    return max(out_pos), max(out_ang)




@pytest.mark.parametrize("name", sorted(LEGS))
def test_continuous_control_flies_the_plan(name):
    m = mission(LEGS[name], start={"position_m": [0, 0, 3], "attitude_deg": [5, -12, 30]})
    pos_err, ang_err = _errors(compile_mission(m))
    assert pos_err < 1 * MM
    assert ang_err < 0.01 * DEG


def test_oracle_detects_a_wrong_model():
    """The oracle can fail: the same control flown by a vehicle with 10 % more added mass
    does not end where the plan does."""
    from dataclasses import replace

    c = compile_mission(mission(LEGS["translate-body"]))
    heavier = replace(c.model, added_mass_kg=np.asarray(c.model.added_mass_kg) * 1.1)
    _, y = fly_continuous(c, model_flown=heavier)
    _, final_plan = c.plan.legs[-1].end_pose()
    assert np.linalg.norm(y[:3, -1] - final_plan) > 1 * MM


def test_coriolis_in_closed_form_on_a_screw():
    """An anchor for the physics that the flight oracle cannot see (it shares the model).

    Twist (L, 0, 0 | 0, 0, psi) in T with the cubic law, no restoring: at mid-leg s'' = 0
    and s' = 1.5/T, so u = 1.5 L/T, r = 1.5 psi/T, and Eq. 15 leaves
    sigma = (D1 u^2, m1 u r, 0, 0, 0, D6 r^2): the sway force m1 u r is the Coriolis term
    Omega x M nu = (0, 0, r) x (m1 u, 0, 0) = (0, m1 u r, 0)."""
    import math

    from odinc.compiler.schedule.continuous import leg_control

    length, psi, duration = 3.0, math.radians(90.0), 20.0
    c = compile_mission(mission([{"kind": "twist", "linear_m": [length, 0, 0],
                                  "angular_deg": [0, 0, 90], "duration_s": duration}],
                                restoring="ignore"))
    sigma = leg_control(c.model, c.plan.legs[0], np.array([duration / 2]))[:, 0]
    u, r = 1.5 * length / duration, 1.5 * psi / duration
    m1 = 123.8 + 70.0
    np.testing.assert_allclose(sigma, [231 * u * u, m1 * u * r, 0, 0, 0, 3.0 * r * r], atol=1e-9)
