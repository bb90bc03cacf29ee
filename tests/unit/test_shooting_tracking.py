"""odinc/compiler/shooting/tracking.py (named apart from tests/paper/test_tracking.py, pytest
imports test modules by basename): where the tracking pass looks (its checkpoints), how it
matches a flown pose to the plan (the nearest vertex in position and attitude together), and
its cost, the L⁴ norm of the checkpoints' errors, and where a leg stops (issue #23)."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from odinc.compiler.shooting import tracking
from odinc.integrate.vehicle_rhs import quaternion_from_euler
from odinc.model.kinematics import rotation_from_euler

MM = 1e-3


def test_the_checkpoints_are_the_middles_and_ends_of_every_piece_from_the_entry_ramp():
    """A leg of two plateaus held on [0.9, 2.5] and [3.4, 5.0] s after a 0.9 s ramp: its
    pieces are the entry ramp [0, 0.9], the plateau [0.9, 2.5], the ramp [2.5, 3.4] and the
    plateau [3.4, 5.0]; the checkpoints are each piece's middle and end but the last end
    (5.0 s, the leg end, which the end conditions hold)."""
    layout = SimpleNamespace(start_s=np.array([0.9, 3.4]), end_s=np.array([2.5, 5.0]),
                             ramp_s=0.9)
    leg = SimpleNamespace(plateaus=np.array([0, 1]))
    expected = [0.45, 0.9, 1.7, 2.5, 2.95, 3.4, 4.2]
    np.testing.assert_allclose(tracking._checkpoints(layout, leg), expected, atol=1e-12)


def _brute_match(path, path_rot, states):
    """The nearest vertex in |p − P_k|² + (w θ_k)² over every vertex (no pruning)."""
    q = states[3:7] / np.linalg.norm(states[3:7], axis=0)
    w, x, y, z = q
    rot = np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                    [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                    [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])
    d2 = np.sum((path[:, :, None] - states[0:3, None, :]) ** 2, axis=0)
    cos = 0.5 * (np.einsum("ijm,ijc->mc", path_rot, rot) - 1.0)
    angle = np.arccos(np.clip(cos, -1.0, 1.0))
    return np.argmin(d2 + (tracking.ATTITUDE_WEIGHT_M * angle) ** 2, axis=0)


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), on_the_spot=st.booleans(),
       block_pairs=st.sampled_from([tracking.MATCH_PAIRS, 1, 299, 1000]))
def test_the_matched_vertex_is_the_nearest_in_pose_over_every_vertex(seed, on_the_spot,
                                                                     block_pairs):
    """The pruned search (attitude measured only where the position alone does not already
    lose) finds the vertex a search over every vertex finds: a random curve of poses, or a
    turn on the spot (every vertex at the same position, so none is pruned), against flown
    poses near it; with the candidates measured in blocks of checkpoints of any size (a
    hold's 4000 vertices are candidates of each of its checkpoints: all at once, a 20 min
    hold's pairs ran a 400 MB process out of memory)."""
    rng = np.random.default_rng(seed)
    m = 300
    tau = np.linspace(0.0, 1.0, m)
    path = (np.zeros((3, m)) if on_the_spot else
            np.cumsum(rng.normal(0.0, 0.02, (3, m)), axis=1))
    euler = np.cumsum(rng.normal(0.0, 0.02, (3, m)), axis=1) + tau * rng.normal(0, 1, (3, 1))
    path_rot = rotation_from_euler(euler)
    pick = rng.integers(0, m, 12)
    flown_p = path[:, pick] + rng.normal(0.0, 0.05, (3, 12))
    flown_q = quaternion_from_euler(euler[:, pick] + rng.normal(0.0, 0.1, (3, 12)))
    states = np.concatenate([flown_p, flown_q, np.zeros((6, 12))])
    lp = SimpleNamespace(path=path, path_rot=path_rot)
    default, tracking.MATCH_PAIRS = tracking.MATCH_PAIRS, block_pairs
    try:
        matched = tracking._match(lp, states)
    finally:
        tracking.MATCH_PAIRS = default
    np.testing.assert_array_equal(matched, _brute_match(path, path_rot, states))


def test_the_cost_is_the_l4_norm_of_the_checkpoint_errors():
    """A straight path along x and flown points beside it, at rest attitude: the projected
    errors are the sideways offsets (the along-path part slides away), 3, 4 and 0 mm, and the
    cost is (3⁴ + 4⁴)^(1/4) mm = 4.2859 mm, not their root sum of squares (5 mm)."""
    m = 101
    path = np.vstack([np.linspace(0.0, 1.0, m), np.zeros(m), np.zeros(m)])
    lp = SimpleNamespace(path=path, path_rot=np.repeat(np.eye(3)[:, :, None], m, axis=2),
                         tangent=np.vstack([np.ones((1, m)), np.zeros((5, m))]))
    points = np.array([[0.2, 0.5, 0.8], [3 * MM, 0.0, 0.0], [0.0, 4 * MM, 0.0]])
    states = np.concatenate([points, np.tile([[1.0], [0.0], [0.0], [0.0]], 3),
                             np.zeros((6, 3))])
    assert tracking.TRACKING_NORM == 4.0
    assert abs(tracking._tracking_cost(lp, states) - (3.0**4 + 4.0**4) ** 0.25 * MM) < 1e-9 * MM


def test_a_leg_stops_where_its_step_gains_less_than_the_stall_fraction(monkeypatch):
    """TRACKING_STALL: a leg whose accepted step lowered its cost by less than 2 %, or whose
    next step the linear model says would (tracking._screened), is left there. Without the
    rule (0) the pass takes more steps on this twist and translation (14 runs instead of 5)
    and gains 1.7 mm of the first leg's 13.4 mm of path deviation with them (1.2 mm of
    12.7 mm before the screen, which stops the leg where the model under-rates the damped
    steps; under 0.2 mm with the former forward differences); the leg ends are reached
    either way."""
    from conftest import two_legs_compiled

    from odinc.compiler.shooting.fit import refine_schedule

    c = two_legs_compiled()
    stalled = refine_schedule(c.model, c.plan, c.schedule, max_plateau_s=4.0)
    monkeypatch.setattr(tracking, "TRACKING_STALL", 0.0)
    every = refine_schedule(c.model, c.plan, c.schedule, max_plateau_s=4.0)
    assert stalled.batch_runs < every.batch_runs
    assert np.all(stalled.path_deviation_m <= every.path_deviation_m + 2 * MM)
    assert np.all(stalled.path_deviation_m < 15 * MM)
    assert max(stalled.position_error_m.max(), every.position_error_m.max()) < 1e-6


def test_the_first_order_columns_step_each_value_by_its_own_delta(monkeypatch):
    """_linearised_group's columns x̄ + δ_c ∂x/∂z_c: with derivatives of 10⁶ (a long hold at
    rest, where the drag has no slope) a fixed δ would turn the attitude by radians; each
    column's δ_c keeps its largest change at 1e-5 (sensitivity.linear_steps), and the
    columns are x̄ + δ_c ∂x/∂z_c exactly (to rounding)."""
    from conftest import two_legs_compiled

    from odinc.compiler.shooting import sensitivity
    from odinc.compiler.shooting.flights import shooting_legs
    from odinc.compiler.shooting.layout import plateau_layout

    c = two_legs_compiled()
    layout = plateau_layout(c.schedule, len(c.plan.legs), 4.0)
    leg = shooting_legs(c.model, c.plan, layout)[1]
    n = 6 * leg.plateaus.size
    samples = np.array([1.0, leg.t1_s - leg.t0_s])
    state = np.concatenate([[0.0, 0.0, 3.0], [1.0, 0.0, 0.0, 0.0], np.zeros(6)])
    derivatives = np.zeros((13, 2, 6 + n))  # the entry's six columns first
    derivatives[4, :, 6:] = 1e6 * np.linspace(0.5, 1.0, n)  # a turn about x: rad per N·m
    derivatives[0, :, 6] = 3.0
    derivatives[0, :, :6] = 7.0  # the entry's: not among the tracking's columns

    def fake(*args, **kwargs):
        return np.repeat(state[:, None], 2, axis=1), derivatives

    monkeypatch.setattr(sensitivity, "flown_sensitivities", fake)
    flown = tracking._Flown(leg, samples)
    ((states, delta, end_jacobian),) = tracking._linearised_group(
        c.model, layout, layout.value, [(flown, layout.value[:, leg.plateaus])], 1e-5)
    change = states[:, :, 1:] - states[:, :, :1]
    assert np.abs(change).max() <= 1e-5 * (1 + 1e-12)
    np.testing.assert_allclose(change / delta, derivatives[:, :, 6:], rtol=1e-9, atol=1e-6)
    np.testing.assert_allclose(delta, 1e-5 / np.abs(derivatives[:, :, 6:]).max(axis=(0, 1)),
                               rtol=1e-12)
    # The end Jacobian has the entry's columns too: a surge of 7 m per N is 7 in x's row.
    assert end_jacobian.shape == (12, 6 + n)
    np.testing.assert_allclose(end_jacobian[0, :6], 7.0, rtol=1e-9)


def _steps_of(errors: np.ndarray, jacobian: np.ndarray, steps: dict) -> tracking._Steps:
    """A :class:`tracking._Steps` whose step of each damping is ``steps[damping]`` (6, P)."""
    return tracking._Steps(lambda damping: steps[damping], errors, jacobian)


def test_the_predicted_cost_is_the_l4_norm_of_the_linear_model():
    """_Steps.predicted: the checkpoint errors e + J δx (6 C,: component-major, as the
    reweighted rows), δx the step flattened plateau-major, in the L⁴ norm over checkpoints.
    Two checkpoints, one plateau: e = (3 mm, 0 | 0, 4 mm) in x, J moves checkpoint 1's x by
    the step's surge and checkpoint 2's y by its sway; the step (−3, −2) mm leaves errors 0
    and 2 mm: cost 2 mm. The zero step predicts the cost itself, (3⁴ + 4⁴)^¼ mm."""
    errors = np.zeros(12)
    errors[0] = 3 * MM  # x of checkpoint 1 (component-major: x1, x2, y1, y2, ...)
    errors[3] = 4 * MM  # y of checkpoint 2
    jacobian = np.zeros((12, 6))
    jacobian[0, 0] = 1.0  # checkpoint 1's x moves with the surge
    jacobian[3, 1] = 1.0  # checkpoint 2's y with the sway
    step = np.zeros((6, 1))
    step[0, 0], step[1, 0] = -3 * MM, -2 * MM
    steps = _steps_of(errors, jacobian, {1.0: step, 0.0: np.zeros((6, 1))})
    assert abs(steps.predicted(1.0) - 2 * MM) < 1e-12
    assert abs(steps.predicted(0.0) - (3.0**4 + 4.0**4) ** 0.25 * MM) < 1e-12


def test_the_step_flown_is_the_one_the_model_prefers_and_none_under_the_stall_gain():
    """_screened: of TRACKING_DAMPING and TRUST_DAMPING the damping whose predicted cost is
    least; None when even that one is predicted to gain under TRACKING_STALL (2 %) of the
    cost. One checkpoint off by 10 mm in x; the dampings' steps remove 1, 3, 5, 4 and 0 mm
    of it: the third (10⁻²) is flown from a cost of 10 mm, none from a cost of 5.05 mm
    (5 mm left is a gain of 1 %)."""
    errors = np.zeros(6)
    errors[0] = 10 * MM
    jacobian = np.zeros((6, 6))
    jacobian[0, 0] = 1.0
    dampings = (tracking.TRACKING_DAMPING, *tracking.TRUST_DAMPING)
    removed = dict(zip(dampings, (1, 3, 5, 4, 0)))
    steps = {d: np.array([[-removed[d] * MM], [0], [0], [0], [0], [0]]) for d in dampings}
    model = _steps_of(errors, jacobian, steps)
    assert tracking._screened(model, 10 * MM) == tracking.TRUST_DAMPING[1]
    assert tracking._screened(model, 5.05 * MM) is None


def test_the_linear_model_predicts_the_flown_cost_of_a_short_step():
    """An oracle for the model the screen trusts: on TWO_LEGS's second leg, linearised at its
    Eq. 18 values (one flight with its variational equations), the step of the largest
    damping, flown, has the tracking cost the model predicted to 0.1 mm (the step moves the
    cost by millimetres; the model is first order in the step and the flights are at
    1e-5)."""
    from conftest import two_legs_compiled

    from odinc.compiler.shooting.flights import shooting_legs
    from odinc.compiler.shooting.layout import plateau_layout

    c = two_legs_compiled()
    layout = plateau_layout(c.schedule, len(c.plan.legs), 4.0)
    leg = shooting_legs(c.model, c.plan, layout)[1]
    lp = tracking._leg_path(c.plan, layout, leg)
    x = layout.value[:, leg.plateaus]
    ((states, delta, _),) = tracking._fly_linearised(c.model, layout, layout.value, [(lp, x)],
                                                     1e-5)
    matched = tracking._match(lp, states[:, :-1, 0])
    cost = tracking._tracking_cost(lp, states[:, :-1, 0], matched)
    steps = tracking._step(lp, states, delta, matched, enough_m=0.0)
    damping = tracking.TRUST_DAMPING[-1]
    ((flown,),) = [s.transpose(2, 0, 1) for s in tracking._fly(
        c.model, layout, layout.value, [(lp, [x + steps.step(damping)])], 1e-5)]
    after = tracking._tracking_cost(lp, flown[:, :-1])
    assert abs(after - cost) > 1 * MM  # the step does move the cost
    assert abs(steps.predicted(damping) - after) < 0.1 * MM


def test_no_step_along_null_directions_the_checkpoints_cannot_see():
    """With failed thrusters the plateaus keep to the working span (a projector Π): the end
    conditions' null space then holds the directions Π removes, which the checkpoints'
    Jacobian J_t (I ⊗ Π) cannot see, with singular values of rounding's size. TWO_LEGS's
    second leg (3 plateaus) under a rank-4 Π leaves 12 values for 12 end conditions: no
    freedom, so no step (before, a step of ~10¹⁶ times rounding noise, up to 93 N, was
    predicted to gain and flown; found by a review)."""
    from conftest import two_legs_compiled

    from odinc.compiler.shooting.flights import shooting_legs
    from odinc.compiler.shooting.layout import plateau_layout

    c = two_legs_compiled()
    layout = plateau_layout(c.schedule, len(c.plan.legs), 4.0)
    leg = shooting_legs(c.model, c.plan, layout)[1]
    assert leg.plateaus.size == 3
    lp = tracking._leg_path(c.plan, layout, leg)
    x = layout.value[:, leg.plateaus]
    ((states, delta, _),) = tracking._fly_linearised(c.model, layout, layout.value, [(lp, x)],
                                                     1e-8)
    matched = tracking._match(lp, states[:, :-1, 0])
    q, _ = np.linalg.qr(np.random.default_rng(0).standard_normal((6, 6)))
    projector = q[:, :4] @ q[:, :4].T
    assert tracking._step(lp, states, delta, matched, projector, enough_m=0.0) is None
    assert tracking._step(lp, states, delta, matched, None, enough_m=0.0) is not None
