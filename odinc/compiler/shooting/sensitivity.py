"""A leg's flight and its derivatives in the leg's control values, from one flight: the
variational equations integrated along it (forward sensitivity; docs/design/shooting.md,
*Sensitivities*).

Along a flown state x̄(t) = (p̄, R̄, ν̄, Ω̄) under the control σ(t) = Σ_c z_c φ_c(t) (φ_c the
trapezoid of plateau c, or the entry ramp's fall), the first-order change of the state,
δx = (δp, δθ, δν, δΩ) with R = R̄ exp(δθ^) (a body-frame turn), obeys

    δṗ = R̄ δν − R̄ ν̄^ δθ,    δθ̇ = −Ω̄^ δθ + δΩ,    δv̇ = ∂f/∂θ δθ + ∂f/∂v δv + G⁻¹ δσ,

f the body acceleration of Eqs. 11–12 (:func:`odinc.model.dynamics.forward_dynamics`,
which the flight integrates). Its sensitivity S = ∂x/∂z (12, n) solves Ṡ = A(t) S + B Φ(t)
from S(0) = 0 (the start is fixed), A the matrix above along the flight and Φ the
trapezoids. The flight's states at the nodes of a grid (every knot and requested sample,
at most :data:`NODE_STEP_S` apart) and at the middles between them come from the one
flight's dense output; the classical Runge–Kutta step on each interval (the control is
linear there, so the trapezoids are exact at its three points) carries S from node to
node; for the end alone (the solves' Jacobians), the adjoint Ψ_k = Ψ_{k+1} M_k (M_k the
step's matrix) is carried backwards instead, S_N = Σ_k Ψ_{k+1} G_k (G_k the step's forcing),
a 12 × 12 matrix whatever the number of values. One flight and a few milliseconds of numpy
replace the 2 n (central) or n + 1 (forward difference) flights of finite differences.
"""

from __future__ import annotations

import numpy as np

from odinc._numeric import sorted_unique
from odinc.integrate.controls import PiecewiseLinearControl
from odinc.model.dynamics import VehicleModel, forward_dynamics, inverse_dynamics
from odinc.model.kinematics import quaternion_to_rotation, skew

#: Largest spacing (s) of the nodes the variational equations are stepped on (|h ω| ≈ 0.26
#: for the roll/pitch pendulum's ω ≈ 1.3 rad/s; the knots and samples are nodes too). On
#: the full survey's 89 fitted legs the derivatives at every checkpoint are within 4.6·10⁻⁵
#: (median 2.5·10⁻⁵) of those on nodes 0.02 s apart, and 1·10⁻⁵ at 0.1 s; a Jacobian's
#: own error (the flight's tolerance, the linearisation) is larger.
NODE_STEP_S = 0.2
#: Planned states of a leg at which :func:`planned_rates_1_s` judges how fast its linearised
#: motion is: this many evenly in time from its start to its end, and
#: :data:`FLOW_RATE_SAMPLES` over each of its flows (a short fast member of a ``parallel``
#: leg falls between the leg's own), at most :data:`MAX_RATE_SAMPLES` in all.
RATE_SAMPLES = 33
FLOW_RATE_SAMPLES = 9
MAX_RATE_SAMPLES = 4096
#: Planned states evaluated at once, about (legs in blocks: 2000 legs at once held 350 MB).
RATE_BLOCK = 4096
#: The largest h ρ (ρ the spectral radius of A, the variational matrix, at the leg's start
#: at rest or along its planned motion: the fastest rate of the vehicle's linearised motion
#: there, 1/s) on the nodes of :data:`NODE_STEP_S` before the variational equations are
#: stepped on finer nodes, which bring h ρ to this. The classical Runge–Kutta step is
#: unstable past h ρ = 2.8: a 30 t vehicle with ODIN's inertia and centre of gravity swings
#: at 20 rad/s, 3.9 on 0.2 s nodes, and its derivatives overflowed over a 200 s leg (found
#: by an attack); a light vehicle's yaw drag at a fast turn's peak damps at 35/s (7.1).
#: ODIN at rest: 0.25 level to 0.29 pitched 60° (its roll/pitch pendulum); along the
#: shipped missions' plans at most 0.31. A damped mode needs no finer nodes than stability
#: asks: the step's error decays with it.
STIFF_NODE_RATE = 1.0
#: What h ω finer nodes are given where the motion's fastest oscillation ω (the largest
#: imaginary part of A's eigenvalues) is itself over :data:`STIFF_NODE_RATE` on the
#: default nodes. The step's phase error grows as (h ω)⁴ per period, and a stiff pendulum
#: swings many periods in a leg: the 30 t vehicle's 20 s move (64 periods) has derivatives
#: within 2.3·10⁻³ of central differences of flights at 0.1, 1.3·10⁻² at 0.15 and 0.21 at
#: 0.3 (tests/unit/test_sensitivity.py).
NODE_RATE = 0.1
#: The finest spacing: the node spacing divided by up to :data:`MAX_NODE_REFINEMENT`, on at
#: most :data:`MAX_SENSITIVITY_NODES` nodes a leg (its flight's states at the nodes and their
#: middles, 26 floats a node: 83 MB); past those the derivatives are what the nodes give,
#: and a flight whose variational equations still overflow cannot be linearised.
MAX_NODE_REFINEMENT = 64
MAX_SENSITIVITY_NODES = 400_000
#: Central-difference step of the dynamics' partial derivatives (its truncation error is
#: nil: f is quadratic in the twist but for |v|v's second derivative at v = 0).
PARTIAL_STEP = 1e-6
#: Intervals whose matrices are built at once at most (some 6 kB of them an interval, and
#: the 18 evaluations of the dynamics at its points for the partial derivatives).
NODE_BLOCK = 2048


def _nodes(knots_s: np.ndarray, samples_s: np.ndarray, duration_s: float,
           step_s: float = NODE_STEP_S) -> np.ndarray:
    """Every knot and sample in [0, duration_s], with nodes between them at most
    ``step_s`` apart (N + 1,)."""
    marks = sorted_unique(np.clip(np.concatenate([[0.0, duration_s], knots_s, samples_s]),
                                  0.0, duration_s))
    counts = np.maximum(1, np.ceil(np.diff(marks) / step_s).astype(int))
    starts = np.repeat(marks[:-1], counts)
    widths = np.repeat(np.diff(marks) / counts, counts)
    steps = np.arange(counts.sum()) - np.repeat(np.cumsum(counts) - counts, counts)
    return np.append(starts + steps * widths, marks[-1])


def _basis(knots_s: np.ndarray, owners: np.ndarray, columns: int, times_s: np.ndarray):
    """φ (T, columns) at times (T,): column c is the control's derivative in value c,
    the piecewise linear function that is 1 at the knots ``owners`` gives to c, 0 at the
    others."""
    out = np.empty((times_s.size, columns))
    for c in range(columns):
        out[:, c] = np.interp(times_s, knots_s, (owners == c).astype(float), left=0.0,
                              right=0.0)
    return out


def _system(model: VehicleModel, rotation: np.ndarray, velocity: np.ndarray,
            control: np.ndarray):
    """A (M, 12, 12) along states (rotations (3, 3, M), twists (6, M), controls (6, M)), and
    G⁻¹ = ∂v̇/∂σ (6, 6)."""
    m = velocity.shape[1]
    h = PARTIAL_STEP
    turns = []
    for k in range(3):
        axis = np.zeros(3)
        axis[k] = h
        for sign in (1.0, -1.0):
            e = skew(sign * axis)
            turns.append(np.eye(3) + e + 0.5 * e @ e)  # exp(±h e_k^) to O(h³)
    rot = np.concatenate([np.einsum("ijm,jk->ikm", rotation, t) for t in turns]
                         + [rotation] * 12, axis=2)
    vel = np.concatenate([velocity] * 6 + [velocity + s * h * np.eye(6)[:, k][:, None]
                                           for k in range(6) for s in (1.0, -1.0)], axis=1)
    acc = forward_dynamics(model, rot, vel, np.tile(control, 18)).reshape(6, 18, m)
    diff = (acc[:, 0::2] - acc[:, 1::2]) / (2.0 * h)  # (6, 9, M): θ₁..₃, then v₁..₆
    a = np.zeros((m, 12, 12))
    nu, om = velocity[:3], velocity[3:]
    r = np.moveaxis(rotation, 2, 0)
    a[:, 0:3, 3:6] = -r @ np.moveaxis(skew(nu), 2, 0)
    a[:, 0:3, 6:9] = r
    a[:, 3:6, 3:6] = -np.moveaxis(skew(om), 2, 0)
    a[:, 3:6, 9:12] = np.eye(3)
    a[:, 6:12, 3:12] = np.moveaxis(diff, 2, 0)
    base = forward_dynamics(model, rotation[:, :, :1], np.zeros((6, 1)), np.zeros((6, 1)))
    unit = forward_dynamics(model, np.repeat(rotation[:, :, :1], 6, axis=2), np.zeros((6, 6)),
                            np.eye(6))
    return a, unit - base


def _steps(a: np.ndarray, h: np.ndarray, b: np.ndarray):
    """The classical Runge–Kutta step of Ṡ = A S + [0; B] u on each interval as matrices:
    with A at the interval's start, middle and end (a[0::2], a[1::2], a[2::2] of
    (2N + 1, 12, 12)) and u at those points, S' = M S + N₀ u₀ + N_m u_m + N₁ u₁. Returns
    M (N, 12, 12) and N₀, N_m, N₁ (N, 12, 6).

    The stages k_j = A_j (S + c_j k_{j−1}) + [0; B] u_j, written out for each part: with
    F = [0; B] (12, 6), k₁ = (A₀, F, 0, 0) in (S, u₀, u_m, u₁), and so on."""
    a0, am, a1 = a[0:-1:2], a[1::2], a[2::2]
    half = (0.5 * h)[:, None, None]
    full = h[:, None, None]
    force = np.zeros((12, 6))
    force[6:] = b
    am_f = am[:, :, 6:] @ b  # A_m F
    k2s = am + half * (am @ a0)
    k2u0 = half * am_f
    k3s = am + half * (am @ k2s)
    k3u0 = half * (am @ k2u0)
    k3um = half * am_f + force
    k4s = a1 + full * (a1 @ k3s)
    k4u0 = full * (a1 @ k3u0)
    k4um = full * (a1 @ k3um)
    sixth = (h / 6.0)[:, None, None]
    m = np.eye(12) + sixth * (a0 + 2.0 * k2s + 2.0 * k3s + k4s)
    n0 = sixth * (force + 2.0 * k2u0 + 2.0 * k3u0 + k4u0)
    nm = sixth * (2.0 * force + 2.0 * k3um + k4um)
    n1 = sixth * force
    return m, n0, nm, n1


def flown_sensitivities(model: VehicleModel, knots_s: np.ndarray, wrench_n: np.ndarray,
                        owners: np.ndarray, columns: int, start_position_m: np.ndarray,
                        start_attitude_rad: np.ndarray, samples_s: np.ndarray, rtol: float,
                        max_step_s: float, atol: float | None = None,
                        planned_rates_1_s: tuple[float, float] | None = None):
    """The flight under the piecewise linear control (``knots_s`` (K,), ``wrench_n`` (6, K),
    from rest at the start pose) and its derivatives in the control's values.

    The variational equations are stepped on nodes :data:`NODE_STEP_S` apart, or, where
    the vehicle's motion at the leg's start, or along its planned motion
    (``planned_rates_1_s``, :func:`planned_rates_1_s`), is faster than those resolve
    (h ρ over :data:`STIFF_NODE_RATE`: a heavy vehicle's stiff pendulum, a light one's drag
    at speed), on finer ones (:func:`_node_step_s`).

    Parameters
    ----------
    owners : (K,) int
        The value each knot holds (−1: none, held fixed); the values are 6-vectors, so
        the derivatives have 6 ``columns`` columns, value-major.
    samples_s : (S,)
        Non-decreasing times in [0, knots_s[-1]].
    planned_rates_1_s : (float, float), optional
        The fastest rate and the fastest oscillation of the linearised motion along the
        leg's plan, 1/s (:func:`planned_rates_1_s`, whose first state is the start at
        rest); None: judged at the start alone, from ``start_attitude_rad``.

    Returns
    -------
    states : (13, S)
        Position, quaternion and twist of the flight at the samples (odinc's single-run
        integrator at ``rtol`` and ``atol`` (``rtol`` by default), ``max_step_s``).
    derivatives : (13, S, 6 columns)
        Their first-order change per unit change of each value's component: positions and
        twists directly, the quaternion as ½ q ⊗ (0, δθ).
    """
    step = _node_step_s(model, start_attitude_rad, wrench_n[:, 0], float(samples_s[-1]),
                        planned_rates_1_s)
    return _flown_sensitivities(model, knots_s, wrench_n, owners, columns, start_position_m,
                                start_attitude_rad, samples_s, rtol, max_step_s, atol, step)


def _rates_1_s(a: np.ndarray) -> tuple[float, float]:
    """(ρ, ω) over variational matrices a (M, 12, 12), 1/s: the largest modulus and the
    largest imaginary part of their eigenvalues (the fastest rate of the linearised motion,
    and its fastest oscillation); matrices with a non-finite entry are left out."""
    (rates,) = _rates_by_group(a, np.zeros(a.shape[0], dtype=int), 1)
    return float(rates[0]), float(rates[1])


def _rates_by_group(a: np.ndarray, group: np.ndarray, groups: int) -> np.ndarray:
    """:func:`_rates_1_s` of each group of the matrices a (M, 12, 12) (``group`` (M,) its
    index in 0 … groups − 1), (groups, 2)."""
    finite = np.isfinite(a).all(axis=(1, 2))
    eigenvalues = np.linalg.eigvals(a[finite])
    out = np.zeros((groups, 2))
    np.maximum.at(out[:, 0], group[finite], np.abs(eigenvalues).max(axis=1, initial=0.0))
    np.maximum.at(out[:, 1], group[finite], np.abs(eigenvalues.imag).max(axis=1, initial=0.0))
    return out


def _rate_times_s(leg) -> np.ndarray:
    """The times of a planned leg's states that :func:`planned_rates_1_s` judges."""
    times = [np.linspace(leg.t0_s, leg.t1_s, RATE_SAMPLES)]
    times += [np.linspace(f.t0_s, f.t1_s, FLOW_RATE_SAMPLES) for f in leg.flows]
    out = np.unique(np.concatenate(times))
    if out.size > MAX_RATE_SAMPLES:  # thousands of flows: evenly among their samples
        out = out[np.linspace(0, out.size - 1, MAX_RATE_SAMPLES).round().astype(int)]
    return out


def planned_rates_1_s(model: VehicleModel, legs) -> np.ndarray:
    """The fastest rate and the fastest oscillation of the linearised motion along each
    planned leg (:class:`~odinc.compiler.plan.flows.PlannedLeg`), 1/s, (L, 2)
    (:func:`_rates_1_s`), with A the variational matrix at its planned states (pose, twist
    and the Eq. 15 wrench that realises them, :func:`~odinc.model.dynamics.inverse_dynamics`):
    evenly over the leg and over each of its flows (:data:`RATE_SAMPLES`,
    :data:`FLOW_RATE_SAMPLES`), the first the start at rest; the legs' states in blocks of
    about :data:`RATE_BLOCK` (a mission of thousands of legs: a few evaluations, not one a
    leg, in bounded memory). What the fit aims its
    flights at: a trial that tumbles far from it is not judged (its derivatives are not
    wanted)."""
    legs = list(legs)
    out = np.zeros((len(legs), 2))
    first = 0
    while first < len(legs):  # legs in blocks of about RATE_BLOCK states (memory bounded)
        states: list[tuple[np.ndarray, ...]] = []
        count = 0
        while first + len(states) < len(legs) and (not states or count < RATE_BLOCK):
            leg = legs[first + len(states)]
            states.append(leg.state(_rate_times_s(leg)))
            count += states[-1][2].shape[1]
        rotation = np.concatenate([st[0] for st in states], axis=2)
        velocity = np.concatenate([st[2] for st in states], axis=1)
        acceleration = np.concatenate([st[3] for st in states], axis=1)
        group = np.repeat(np.arange(len(states)), [st[2].shape[1] for st in states])
        a, _ = _system(model, rotation, velocity,
                       inverse_dynamics(model, rotation, velocity, acceleration))
        out[first:first + len(states)] = _rates_by_group(a, group, len(states))
        first += len(states)
    return out


def _node_step_s(model: VehicleModel, attitude_rad: np.ndarray, wrench_n: np.ndarray,
                 duration_s: float, planned_rates_1_s: tuple[float, float] | None = None) -> float:
    """The nodes' spacing for a leg, s: :data:`NODE_STEP_S`, or less where the vehicle's own
    motion at the leg's start (at rest: its roll/pitch pendulum) or along its planned
    motion (``planned_rates_1_s``: a light vehicle's drag at speed) is faster than those
    nodes resolve (h ρ over :data:`STIFF_NODE_RATE`): then fine enough for h ρ to be
    :data:`STIFF_NODE_RATE`, and for h ω to be :data:`NODE_RATE` where the fastest
    oscillation ω is itself over it, within :data:`MAX_NODE_REFINEMENT` and
    :data:`MAX_SENSITIVITY_NODES`. Judged at the start and on the plan, not along the
    flight: a far trial that tumbles is fast too, and refining for it made a failed trial
    cost ten times more (its derivatives are not wanted)."""
    if planned_rates_1_s is None:  # at the start alone, at rest
        from odinc.model.kinematics import rotation_from_euler

        rotation = rotation_from_euler(np.asarray(attitude_rad, dtype=float))[:, :, None]
        a, _ = _system(model, rotation, np.zeros((6, 1)),
                       np.asarray(wrench_n, dtype=float)[:, None])
        rho, omega = _rates_1_s(a)
    else:  # the plan's first state is the start at rest (its wrench does not enter A)
        rho, omega = planned_rates_1_s
    return node_step_s((rho, omega), duration_s)


def node_step_s(rates_1_s: tuple[float, float], duration_s: float) -> float:
    """The nodes' spacing of a leg of ``duration_s`` whose linearised motion's fastest rate
    and oscillation are ``rates_1_s`` (ρ, ω), s (:func:`_node_step_s`'s rule; the fit's
    cost estimate counts the nodes too, :func:`odinc.compiler.shooting.cost.fit_cost`)."""
    rho, omega = rates_1_s
    if NODE_STEP_S * rho <= STIFF_NODE_RATE:
        return NODE_STEP_S
    step = STIFF_NODE_RATE / rho
    if NODE_STEP_S * omega > STIFF_NODE_RATE:
        step = min(step, NODE_RATE / omega)
    finest = max(NODE_STEP_S / MAX_NODE_REFINEMENT, duration_s / MAX_SENSITIVITY_NODES)
    return max(finest, step)


def _flown_sensitivities(model, knots_s, wrench_n, owners, columns, start_position_m,
                         start_attitude_rad, samples_s, rtol, max_step_s, atol, step_s: float):
    """:func:`flown_sensitivities` on nodes at most ``step_s`` apart."""
    from odinc.integrate.kernel import simulate

    duration = float(samples_s[-1])
    nodes = _nodes(knots_s, samples_s, duration, step_s)
    h = np.diff(nodes)
    times = np.empty(2 * nodes.size - 1)
    times[0::2] = nodes
    times[1::2] = nodes[:-1] + 0.5 * h
    run = simulate(model, PiecewiseLinearControl(knots_s, wrench_n), duration,
                   start_position_m, start_attitude_rad, times, rtol=rtol,
                   atol=rtol if atol is None else atol, max_step_s=max_step_s)
    q = run.quaternion / np.linalg.norm(run.quaternion, axis=0)
    at = np.searchsorted(nodes, samples_s)

    def block(k0: int, k1: int):
        """Intervals k0 … k1 − 1: their step matrices M (B, 12, 12), their forcings
        G (B, 12, 12) and the first value lo (B,) of the two G acts on. Interval k is acted on
        by the (at most two, consecutive) values owning the knots at its ends, and
        G_k = Σ over its three points N φ_c (a value past the last one is a zero column)."""
        points = slice(2 * k0, 2 * k1 + 1)
        rotation = quaternion_to_rotation(q[:, points])
        control = np.stack([np.interp(times[points], knots_s, w, left=0.0, right=0.0)
                            for w in wrench_n])
        a, b = _system(model, rotation, run.velocity[:, points], control)
        m, n0, nm, n1 = _steps(a, h[k0:k1], b)
        phi = _basis(knots_s, owners, columns, times[points])  # (2 B + 1, C)
        live = (phi[0:-1:2] + phi[1::2] + phi[2::2]) > 0  # (B, C)
        lo = np.where(live.any(axis=1), np.argmax(live, axis=1), columns)
        wide = np.concatenate([phi, np.zeros((phi.shape[0], 2))], axis=1)
        rows = np.arange(k1 - k0)[:, None]
        pair = lo[:, None] + np.arange(2)[None, :]  # (B, 2)
        g = (np.einsum("kij,kc->kicj", n0, wide[0:-1:2][rows, pair])
             + np.einsum("kij,kc->kicj", nm, wide[1::2][rows, pair])
             + np.einsum("kij,kc->kicj", n1, wide[2::2][rows, pair])).reshape(k1 - k0, 12, 12)
        return m, g, lo

    # In blocks of at most NODE_BLOCK intervals (a 4 h leg has 72 000): what a block holds
    # is bounded, whatever the leg's length.
    blocks = [(k0, min(h.size, k0 + NODE_BLOCK)) for k0 in range(0, h.size, NODE_BLOCK)]
    # A flight that tumbles (a tilted start rolled back by a far trial) can carry derivatives
    # past the floats' range: that is a flight that cannot be linearised, as one that cannot
    # be integrated (RuntimeError below), not a NaN Jacobian for the steps, nor a warning.
    with np.errstate(over="ignore", invalid="ignore"):
        out = _propagated(block, blocks, at, h.size, columns)
    if not np.isfinite(out).all():
        raise RuntimeError("the flight's variational equations overflowed")
    sens = np.moveaxis(out, 0, 1)  # (12, S, n)
    at_node = 2 * at  # the samples' rows of the flight (nodes and middles interleaved)
    states = np.concatenate([run.position_m[:, at_node], run.quaternion[:, at_node],
                             run.velocity[:, at_node]])
    qs = q[:, at_node]
    turn = sens[3:6]
    dq = np.empty((4,) + turn.shape[1:])
    dq[0] = -0.5 * np.einsum("is,isn->sn", qs[1:], turn)
    dq[1:] = 0.5 * (qs[0][None, :, None] * turn + np.cross(qs[1:].T[:, None, :],
                                                           np.moveaxis(turn, 0, -1)).transpose(2, 0, 1))
    return states, np.concatenate([sens[0:3], dq, sens[6:12]])


def _propagated(block, blocks: list, at: np.ndarray, intervals: int, columns: int) -> np.ndarray:
    """The state derivatives (S, 12, 6 columns) at the samples' nodes ``at`` (S,), from the
    step matrices and forcings of :func:`flown_sensitivities`'s ``block`` over ``blocks``
    of the ``intervals`` intervals."""
    if at.size == 1 and at[0] == intervals:
        # The end alone (the solves' and the start's Jacobians): backwards, the adjoint
        # Ψ_k = Ψ_{k+1} M_k from Ψ_N = I carries a 12 × 12 matrix whatever the number of
        # values, and S_N = Σ_k Ψ_{k+1} G_k.
        end = np.zeros((columns + 2, 12, 6))  # value, state, component
        psi = np.eye(12)
        for k0, k1 in reversed(blocks):
            m, g, lo = block(k0, k1)
            kept = np.empty((k1 - k0, 12, 12))
            for k in range(k1 - k0 - 1, -1, -1):
                kept[k] = psi
                psi = psi @ m[k]
            p = kept @ g  # (B, 12, 12): Ψ_{k+1} G_k, the columns of values lo and lo + 1
            for half in range(2):
                np.add.at(end, lo + half, p[:, :, 6 * half:6 * half + 6])
        out = end[:columns].transpose(1, 0, 2).reshape(12, 6 * columns)[None]
    else:
        out = np.zeros((at.size, 12, 6 * columns))
        # The values past the last one are two zero columns' room for G; a value acts from
        # its first knot on, so the columns from the last live one on are still zero (not
        # stepped).
        s = np.zeros((12, 6 * columns + 12))
        first = 0
        k_sample = int(np.searchsorted(at, 0, side="right"))
        for k0, k1 in blocks:
            m, g, lo = block(k0, k1)
            for k, (mk, gk, c) in enumerate(zip(m, g, (6 * lo).tolist()), start=k0):
                top = max(first, c + 12)
                s[:, :first] = mk @ s[:, :first]
                s[:, c:c + 12] += gk
                first = top
                while k_sample < at.size and at[k_sample] == k + 1:
                    out[k_sample] = s[:, :6 * columns]
                    k_sample += 1
    return out


#: How far along a column of first-order changes :func:`residual_jacobian` and
#: :func:`linear_steps` step a state at most: the states x̄ ± δ ∂x/∂z are exact to first
#: order, so the change δ ∂x/∂z (its largest component: a quaternion's, a position's in m)
#: only has to be small against the residual's curvature (the logarithm of an attitude
#: error) and large against rounding. A column's δ is this over its largest component, when
#: that is over 1: at rest the quadratic drag has no slope, and a 1 h hold's derivatives
#: reach 10⁶ rad per N·m (a fixed δ of 10⁻⁵ turned the attitude by 10 rad there).
RESIDUAL_STEP = 1e-5


def linear_steps(derivatives: np.ndarray) -> np.ndarray:
    """δ (n,) of each column of first-order changes (…, n): :data:`RESIDUAL_STEP` over the
    column's largest component, or :data:`RESIDUAL_STEP` where that is at most 1."""
    flat = np.abs(derivatives.reshape(-1, derivatives.shape[-1]))
    return RESIDUAL_STEP / np.maximum(1.0, flat.max(axis=0, initial=0.0))


def residual_jacobian(residual, state: np.ndarray, derivatives: np.ndarray) -> np.ndarray:
    """∂r/∂z (R, n) of a residual r(y) (a function of states (13, K) giving (R, K)) at the
    state (13,) whose first-order changes are ``derivatives`` (13, n): the central
    difference along each column, at its :func:`linear_steps`."""
    delta = linear_steps(derivatives)
    step = delta * derivatives
    return (residual(state[:, None] + step) - residual(state[:, None] - step)) / (2.0 * delta)
