"""The vehicle's 13-state right-hand side ẏ = f(y, σ) and the DOP853 steps on it.

The state is ``y = (p, q, v)``: the position p (3,) of the centre of gravity in the earth
frame, the attitude as a unit quaternion q (4,) (scalar first, body → earth) and the body
twist v = (ν, Ω) (6,)::

    ṗ = R(q) ν,      q̇ = ½ q ⊗ (0, Ω),      v̇ = forward_dynamics(model, R(q), v, σ(t), Rᵀ c)

(Eqs. 1–3, 10–12; c a constant earth-frame current). A batch evaluates
:func:`~odinc.model.dynamics.forward_dynamics` on (13, K) arrays, one run the same model in
plain floats; both locate the kinks of quadratic drag for the integrator
(docs/design/sim.md).
"""

from __future__ import annotations

import math

import numpy as np

from odinc.integrate import dop853
from odinc.integrate.controls import yaw_pd_moment
from odinc.integrate.dop853 import A_MATRIX, E3, E5, N_STAGES, B, C
from odinc.model.dynamics import body_acceleration_function, forward_dynamics

STATE_DIM = 13
_P, _Q, _V = slice(0, 3), slice(3, 7), slice(7, 13)

# A drag sign change whose estimated share of a step's local error is below this
# fraction of atol is not landed on (see _kink_fraction).
_KINK_NEGLIGIBLE = 0.01

# R(q) = T · (q_i q_j) / |q|² over the 10 products i ≤ j: every entry of the rotation
# matrix is a quadratic form in q; the 10th row of T gives |q|², so R is a rotation for
# any non-zero q (the quaternion is only renormalised at step ends).
_QQ_I = np.array([0, 0, 0, 0, 1, 1, 1, 2, 2, 3])
_QQ_J = np.array([0, 1, 2, 3, 1, 2, 3, 2, 3, 3])
_WW, _WX, _WY, _WZ, _XX, _XY, _XZ, _YY, _YZ, _ZZ = range(10)
_R_FROM_QQ = np.zeros((10, 10))
for _row, _terms in enumerate(
    (
        ((_WW, 1), (_XX, 1), (_YY, -1), (_ZZ, -1)),  # R00 = w² + x² − y² − z²
        ((_XY, 2), (_WZ, -2)),  # R01 = 2(xy − wz)
        ((_XZ, 2), (_WY, 2)),  # R02 = 2(xz + wy)
        ((_XY, 2), (_WZ, 2)),  # R10 = 2(xy + wz)
        ((_WW, 1), (_XX, -1), (_YY, 1), (_ZZ, -1)),  # R11
        ((_YZ, 2), (_WX, -2)),  # R12 = 2(yz − wx)
        ((_XZ, 2), (_WY, -2)),  # R20 = 2(xz − wy)
        ((_YZ, 2), (_WX, 2)),  # R21 = 2(yz + wx)
        ((_WW, 1), (_XX, -1), (_YY, -1), (_ZZ, 1)),  # R22
        ((_WW, 1), (_XX, 1), (_YY, 1), (_ZZ, 1)),  # |q|²
    )
):
    for _col, _coef in _terms:
        _R_FROM_QQ[_row, _col] = _coef
# q̇ = ½ L · (q ⊗ Ω): q ⊗ (0, Ω) = (−q_v·Ω, q_w Ω + q_v × Ω), linear in q and in Ω.
_QDOT_FROM_QW = np.zeros((4, 12))
for _row, _products in enumerate(
    (
        ((1, 0, -1), (2, 1, -1), (3, 2, -1)),  # ẇ = −½(x p + y q + z r)
        ((0, 0, 1), (2, 2, 1), (3, 1, -1)),  # ẋ = ½(w p + y r − z q)
        ((0, 1, 1), (3, 0, 1), (1, 2, -1)),  # ẏ = ½(w q + z p − x r)
        ((0, 2, 1), (1, 1, 1), (2, 0, -1)),  # ż = ½(w r + x q − y p)
    )
):
    for _a, _b, _coef in _products:
        _QDOT_FROM_QW[_row, 3 * _a + _b] = 0.5 * _coef
_R_FROM_QQ.setflags(write=False)
_QDOT_FROM_QW.setflags(write=False)


# Quaternions (scalar first, body → earth). odinc.model.kinematics has the unit-quaternion
# forms; these differ on purpose: R(q) here is normalised on the way (the quaternion is only
# renormalised at step ends), and the Euler conversion takes (3, K) attitudes at once.


def quaternion_from_euler(attitude_rad: np.ndarray) -> np.ndarray:
    """Unit quaternions (4, K), scalar first, q_w ≥ 0, of R = Rz(ψ) Ry(θ) Rx(φ) for
    attitudes (3, K): q = q_z(ψ) ⊗ q_y(θ) ⊗ q_x(φ)."""
    phi, theta, psi = np.asarray(attitude_rad, dtype=float) / 2.0
    cf, sf = np.cos(phi), np.sin(phi)
    ct, st = np.cos(theta), np.sin(theta)
    cp, sp = np.cos(psi), np.sin(psi)
    q = np.array(
        [
            cf * ct * cp + sf * st * sp,
            sf * ct * cp - cf * st * sp,
            cf * st * cp + sf * ct * sp,
            cf * ct * sp - sf * st * cp,
        ]
    )
    return np.where(q[0] < 0.0, -q, q)


def _rotation(q: np.ndarray) -> np.ndarray:
    """R (3, 3, K) of quaternions (4, K), normalised on the way."""
    r = _R_FROM_QQ @ (q.take(_QQ_I, axis=0) * q.take(_QQ_J, axis=0))
    return (r[:9] / r[9]).reshape(3, 3, q.shape[1])



class BatchRightHandSide:
    """ẏ = f(y, σ) for the stacked state (13, K), and the steps of the integrator on it
    (:func:`odinc.integrate.dop853.integrate` drives them; σ comes from the caller, since the open-loop control
    depends on time only). States and derivatives are (13, K) arrays."""

    def __init__(self, model, current, yaw_pd, runs):
        self.model = model
        self.current = current  # (3, K), or None for still water
        self.yaw_pd = yaw_pd
        self.runs = runs
        self.evaluations = 0
        # D/G per component (6, K): the size of the kink of quadratic drag at v = 0.
        self.drag_per_mass = np.broadcast_to(
            np.reshape(model.drag, (6, -1)) / np.reshape(model.generalized_mass, (6, -1)),
            (6, runs),
        )
        self.k = np.empty((16, STATE_DIM, runs))  # the stages of the current step
        self._buffer = np.empty(STATE_DIM * runs)

    def applied(self, rotation: np.ndarray, velocity: np.ndarray, sigma: np.ndarray):
        """σ plus the yaw PD moment, (6, K) (or σ unchanged without the loop)."""
        if self.yaw_pd is None:
            return sigma
        yaw = np.arctan2(rotation[1, 0], rotation[0, 0])
        total = np.broadcast_to(sigma, (6, self.runs)).copy()
        total[5] += self.yaw_pd.moment(yaw, velocity[5], np.hypot(rotation[0, 0], rotation[1, 0]))
        return total

    def __call__(self, y: np.ndarray, sigma: np.ndarray, out: np.ndarray) -> np.ndarray:
        """ẏ (13, K) into ``out`` for the state y (13, K) and σ (6, 1) or (6, K)."""
        self.evaluations += 1
        q, v = y[_Q], y[_V]
        rotation = _rotation(q)
        out[_P] = np.einsum("ijk,jk->ik", rotation, v[:3])
        qw = (q[:, None, :] * v[None, 3:, :]).reshape(12, self.runs)
        out[_Q] = _QDOT_FROM_QW @ qw
        flow = None if self.current is None else np.einsum("jik,jk->ik", rotation, self.current)
        control = sigma if self.yaw_pd is None else self.applied(rotation, v, sigma)
        out[_V] = forward_dynamics(self.model, rotation, v, control, flow)
        return out

    # The integrator's steps, on this class's state type. -------------------------------

    def state(self, y0: np.ndarray):
        """The integrator's state from a (13, K) array."""
        return y0.copy()

    def column(self, y) -> np.ndarray:
        """A state as a (13, K) array."""
        return y

    def derivative(self, y, sigma: np.ndarray):
        return self(y, sigma, np.empty_like(y))

    def initial_step(self, y, f, sigma, t_span, rtol, atol) -> float:
        return dop853.initial_step(self, y, f, sigma, t_span, rtol, atol)

    def attempt(self, y, f, t, h, segment_wrench, rtol, atol):
        """One DOP853 step of size h from (t, y) with ẏ(t) = f: the new state, the error
        norm (maximum over the runs) and the run where it is reached."""
        self._sigmas = sigmas = segment_wrench(t + C * h)  # (6, 16)
        k = self.k
        k[0] = f
        k2 = k.reshape(16, -1)  # a view: stage s is row s
        for s in range(1, N_STAGES):
            self(dop853.stage(k2, s, h, y, self._buffer), sigmas[:, s : s + 1], k[s])
        y_new = y + h * dop853.combine(B, k2[:N_STAGES]).reshape(y.shape)
        self(y_new, sigmas[:, N_STAGES : N_STAGES + 1], k[N_STAGES])
        err, worst = dop853.error_norm(k[: N_STAGES + 1], h, y, y_new, rtol, atol)
        return y_new, err, worst

    def kink(self, y, y_new, f, h, run, atol):
        """:func:`_kink_fraction` of the attempted step for run ``run``."""
        v0, v1 = y[_V, run], y_new[_V, run]
        if self.current is not None:
            c = self.current[:, run : run + 1]
            v0, v1 = v0.copy(), v1.copy()
            v0[:3] -= np.einsum("jik,jk->ik", _rotation(y[_Q, run : run + 1]), c)[:, 0]
            v1[:3] -= np.einsum("jik,jk->ik", _rotation(y_new[_Q, run : run + 1]), c)[:, 0]
        return _kink_fraction(v0.tolist(), v1.tolist(), f[_V, run].tolist(),
                              self.k[N_STAGES][_V, run].tolist(),
                              self.drag_per_mass[:, run].tolist(), h, atol)

    def dense(self, y, y_new, h, x: np.ndarray) -> np.ndarray:
        """The accepted step's interpolant at the fractions x (m,) → (13, m, K)."""
        k2 = self.k.reshape(16, -1)
        for s in range(N_STAGES + 1, 16):
            self(dop853.stage(k2, s, h, y, self._buffer), self._sigmas[:, s : s + 1], self.k[s])
        return dop853.dense(dop853.dense_coefficients(self.k, h, y, y_new), y, x)

    def predicted_crossing(self, y, h, horizon, atol) -> float | None:
        """The time after an accepted step at which to land on the next drag sign
        change, or None: always None for a batch (docs/design/sim.md)."""
        del y, h, horizon, atol
        return None

    def accept(self, y_new):
        """The accepted state and its derivative, the quaternion renormalised (q̇ is
        linear in q, so its derivative is scaled alike)."""
        norm_q = np.sqrt(np.sum(y_new[_Q] ** 2, axis=0))
        y_new[_Q] /= norm_q
        f = self.k[N_STAGES].copy()
        f[_Q] /= norm_q
        return y_new, f


class SingleRightHandSide(BatchRightHandSide):
    """The same ẏ = f(y, σ) and steps for one run (K = 1), in plain floats: the body
    acceleration is :func:`~odinc.model.dynamics.body_acceleration`, the components of
    :func:`~odinc.model.dynamics.forward_dynamics`, evaluated on floats; R(q) is the same
    quadratic form in q as :func:`_rotation`, q̇ the same product as ``_QDOT_FROM_QW``.
    A single flight is a few thousand such evaluations on 13 numbers, where each numpy
    call would cost more than the arithmetic. The integrator's state is a list of 13
    floats; each stage's combination Σ a_sj k_j is one numpy product."""

    def __init__(self, model, current, yaw_pd):
        super().__init__(model, current, yaw_pd, 1)
        self.flow_earth = None if current is None else tuple(current[:, 0].tolist())
        self.acceleration = body_acceleration_function(model, current is not None)
        self.yaw_gains = None if yaw_pd is None else (
            # One run: the reference is a float, or the (1,) array of a one-run Monte Carlo.
            yaw_pd.kp_n_m_per_rad, yaw_pd.kd_n_m_s_per_rad,
            float(np.asarray(yaw_pd.yaw_ref_rad, dtype=float).reshape(-1)[0]))
        self.drag_per_mass_list = self.drag_per_mass[:, 0].tolist()
        # Stage s is y + Σ_j (h a_sj) k_j: one product of the row (1, h a_s0, …) with the
        # stack (y, k_0, k_1, …). The views of both are made once.
        self._stack = np.zeros((17, STATE_DIM))
        self._coefficients = np.zeros((16, 17))
        self._coefficients[:, 0] = 1.0
        self._stack_rows = [self._stack[: s + 1] for s in range(16)]
        self._coefficient_rows = [self._coefficients[s, : s + 1] for s in range(16)]
        self._step_buffer = np.empty(STATE_DIM)

    def __call__(self, y: np.ndarray, sigma: np.ndarray, out: np.ndarray) -> np.ndarray:
        self.evaluations += 1
        out.reshape(-1)[:] = self.floats(y.reshape(-1).tolist(), sigma.reshape(-1).tolist())
        return out

    def state(self, y0: np.ndarray):
        return y0[:, 0].tolist()

    def column(self, y) -> np.ndarray:
        return np.array(y)[:, None]

    def derivative(self, y, sigma: np.ndarray):
        self.evaluations += 1
        return list(self.floats(y, sigma.reshape(-1).tolist()))

    def initial_step(self, y, f, sigma, t_span, rtol, atol) -> float:
        return dop853.initial_step(self, self.column(y), self.column(f), sigma, t_span, rtol, atol)

    def _stages(self, first: int, stop: int):
        """Stages first … stop − 1 into the stack (its rows 0 … first hold y and the
        earlier stages); the last stage's state is left in the step buffer and its
        derivative is returned."""
        stack, buffer, sigmas = self._stack, self._step_buffer, self._sigmas
        floats, dot = self.floats, np.dot
        rows, coefficients = self._stack_rows, self._coefficient_rows
        row = None
        for s in range(first, stop):
            dot(coefficients[s], rows[s], out=buffer)
            stack[s + 1] = row = floats(buffer.tolist(), sigmas[s])
        self.evaluations += stop - first
        return row

    def attempt(self, y, f, t, h, segment_wrench, rtol, atol):
        self._sigmas = segment_wrench(t + C * h).T.tolist()
        stack = self._stack
        stack[0] = y
        stack[1] = f
        np.multiply(A_MATRIX, h, out=self._coefficients[:, 1:])
        self._f_new = self._stages(1, N_STAGES + 1)
        y_new = self._step_buffer.tolist()  # stage 12 is the step's end
        k = stack[1 : N_STAGES + 2]
        scale = atol + rtol * np.maximum(np.abs(stack[0]), np.abs(self._step_buffer))
        e5, e3 = (E5 @ k) / scale, (E3 @ k) / scale
        s5, s3 = float(e5 @ e5), float(e3 @ e3)
        denom = s5 + 0.01 * s3
        # As dop853.error_norm: zero only for a zero error, a NaN no estimate (rejected).
        err = 0.0 if denom == 0.0 else abs(h) * s5 / math.sqrt(denom * STATE_DIM)
        return y_new, (err if math.isfinite(err) else math.inf), 0

    def _relative_velocity(self, y) -> list:
        """The twist relative to the water (translation minus Rᵀ c), 6 floats."""
        v = y[7:13]
        if self.flow_earth is None:
            return v
        r = _rotation(np.array(y[3:7])[:, None])[:, :, 0]
        return [a - b for a, b in zip(v[:3], (r.T @ np.array(self.flow_earth)).tolist())] + v[3:]

    def kink(self, y, y_new, f, h, run, atol):
        return _kink_fraction(self._relative_velocity(y), self._relative_velocity(y_new),
                              f[7:13], self._f_new[7:13], self.drag_per_mass_list, h, atol)

    def dense(self, y, y_new, h, x: np.ndarray) -> np.ndarray:
        self._stages(N_STAGES + 1, 16)
        stack = self._stack
        y_old = stack[0][:, None]
        self._dense_c = dop853.dense_coefficients(stack[1:], h, y_old, np.array(y_new)[:, None])
        return dop853.dense(self._dense_c, y_old, x)

    def predicted_crossing(self, y, h, horizon, atol):
        """:func:`_predicted_crossing` after a step whose dense output was formed (the
        state y is the step's start); None with a current (whose relative velocity the
        interpolant does not hold)."""
        if self.flow_earth is not None:
            return None
        return _predicted_crossing(self.drag_per_mass_list, self._dense_c, y, h, horizon, atol)

    def accept(self, y_new):
        qw, qx, qy, qz = y_new[3:7]
        inv = 1.0 / math.sqrt(qw * qw + qx * qx + qy * qy + qz * qz)
        y_new[3:7] = qw * inv, qx * inv, qy * inv, qz * inv
        f = list(self._f_new)
        f[3:7] = f[3] * inv, f[4] * inv, f[5] * inv, f[6] * inv
        return y_new, f

    def floats(self, y, sigma) -> tuple:
        """ẏ (13 floats) for the state y and the open-loop control σ (lists of floats).
        (Not counted in ``evaluations``: its callers count.)"""
        _, _, _, qw, qx, qy, qz, u, v, w, p, q, r = y
        x, fy, fz, k, m, n = sigma
        ww, xx, yy, zz = qw * qw, qx * qx, qy * qy, qz * qz
        s = 1.0 / (ww + xx + yy + zz)
        t = s + s
        xy, xz, yz, wx, wy, wz = qx * qy, qx * qz, qy * qz, qw * qx, qw * qy, qw * qz
        r00, r01, r02 = (ww + xx - yy - zz) * s, (xy - wz) * t, (xz + wy) * t
        r10, r11, r12 = (xy + wz) * t, (ww - xx + yy - zz) * s, (yz - wx) * t
        r20, r21, r22 = (xz - wy) * t, (yz + wx) * t, (ww - xx - yy + zz) * s
        if self.flow_earth is None:
            ur, vr, wr = u, v, w
        else:
            cx, cy, cz = self.flow_earth  # Rᵀ c: the water's velocity in the body frame
            ur = u - (r00 * cx + r10 * cy + r20 * cz)
            vr = v - (r01 * cx + r11 * cy + r21 * cz)
            wr = w - (r02 * cx + r12 * cy + r22 * cz)
        if self.yaw_gains is not None:
            n = n + yaw_pd_moment(*self.yaw_gains, math.atan2(r10, r00), r, math.hypot(r00, r10))
        a = self.acceleration(r20, r21, r22, u, v, w, p, q, r, x, fy, fz, k, m, n, ur, vr, wr)
        return (
            r00 * u + r01 * v + r02 * w,
            r10 * u + r11 * v + r12 * w,
            r20 * u + r21 * v + r22 * w,
            -0.5 * (qx * p + qy * q + qz * r),
            0.5 * (qw * p + qy * r - qz * q),
            0.5 * (qw * q + qz * p - qx * r),
            0.5 * (qw * r + qx * q - qy * p),
            *a,
        )



def _predicted_crossing(drag_per_mass: list, c: np.ndarray, y_old: list, h: float,
                        horizon: float, atol) -> float | None:
    """The time after the end of an accepted step of one run (s) at which a dragged
    velocity component will change sign within the next ``horizon`` s, or None.

    ``c`` (7, 13) are the step's interpolant coefficients (:func:`~odinc.integrate.dop853.dense_coefficients`)
    and ``y_old`` its start. The 7th-order interpolant, extrapolated a step ahead,
    locates the next sign change to about the step's local error relative to the motion,
    so the next step can be sized to end there instead of being tried across it, found to
    straddle a kink and redone (what :func:`_kink_fraction` does, and still checks). Sign
    changes that would not matter by the criterion of :func:`_kink_fraction` are left
    alone.
    """
    end = 1.0 + horizon / h
    earliest = None
    for i, (y0, c1, c2, c3, c4, c5, c6, c7) in enumerate(zip(y_old[7:13], *c[:, _V].tolist())):
        if drag_per_mass[i] <= 0.0:
            continue
        a = y0 + c1  # the interpolant at x = 1: the step's end
        u = 1.0 - end
        b = y0 + end * (c1 + u * (c2 + end * (c3 + u * (c4 + end * (c5 + u * (c6 + end * c7))))))
        if a * b >= 0.0:  # the value at the horizon: no sign change before it
            continue
        slope = abs(b - a) / horizon
        # δ ≤ horizon/2 wherever the crossing is (as in _kink_fraction): one below the
        # cut-off even there is skipped without bisecting.
        if drag_per_mass[i] * slope**2 * (0.5 * horizon)**3 <= _KINK_NEGLIGIBLE * atol:
            continue
        lo, hi = 1.0, end
        for _ in range(30):  # bisection to 2⁻³⁰ of the horizon
            x = 0.5 * (lo + hi)
            u = 1.0 - x
            p = y0 + x * (c1 + u * (c2 + x * (c3 + u * (c4 + x * (c5 + u * (c6 + x * c7))))))
            if p * a > 0.0:
                lo = x
            else:
                hi = x
        tau = (hi - 1.0) * h
        delta = min(tau, horizon - tau)
        if drag_per_mass[i] * slope**2 * delta**3 > _KINK_NEGLIGIBLE * atol:
            earliest = tau if earliest is None else min(earliest, tau)
    return earliest



def _kink_fraction(v0: list, v1: list, dv0: list, dv1: list, drag_per_mass: list, h, atol):
    """Earliest fraction θ ∈ (0, 1) of a step at which a dragged velocity component
    changes sign in a way that matters, or None. ``v0``, ``v1`` are the six velocity
    components at the step's ends (relative to the water for translation), ``dv0``,
    ``dv1`` their derivatives, ``drag_per_mass`` D/G per component: six floats each.

    Drag D|v|v has a jump of 4 (D/G) v̇² in its second time derivative there, which an
    8th-order step straddles only at a large error (and one its error estimate can
    under-rate); ending the step at the sign change costs one step. The sign change is
    located as the root of the step's cubic Hermite interpolant, by bisection. A kink at a
    distance δ from either end of the step adds about (D/G) v̇² δ³ to the local error;
    sign changes where that is below a hundredth of atol are ignored (so are those of
    rounding noise at rest, and those a previous landing left just past the end of its
    step). Only the step size depends on this estimate; the error control still decides
    acceptance. Six components: plain floats beat numpy calls on one-element arrays.
    """
    earliest = None
    for a, b, da, db, dpm in zip(v0, v1, dv0, dv1, drag_per_mass):
        if a * b >= 0.0 or dpm <= 0.0:
            continue
        slope = abs(b - a) / h  # |v̇| at the crossing, to first order
        # δ ≤ h/2 wherever the crossing is, and the rounded products are monotone: a sign
        # change below the cut-off even at δ = h/2 is below it where the bisection would put
        # it (rounding noise at rest, most of them), and is skipped without bisecting.
        if dpm * slope**2 * (0.5 * h)**3 <= _KINK_NEGLIGIBLE * atol:
            continue
        da, db = h * da, h * db
        lo, hi = 0.0, 1.0
        for _ in range(30):  # bisection on the cubic Hermite interpolant of v_i
            x = 0.5 * (lo + hi)
            x2 = x * x
            x3 = x2 * x
            p = ((2 * x3 - 3 * x2 + 1) * a + (x3 - 2 * x2 + x) * da
                 + (3 * x2 - 2 * x3) * b + (x3 - x2) * db)
            if p * a > 0.0:
                lo = x
            else:
                hi = x
        delta = min(hi, 1.0 - hi) * h
        if dpm * slope**2 * delta**3 > _KINK_NEGLIGIBLE * atol:
            earliest = hi if earliest is None else min(earliest, hi)
    return earliest



class PerRunRightHandSide(BatchRightHandSide):
    """:class:`BatchRightHandSide` whose σ carries the run axis: the integrator slices the
    control's (6, M, K) samples to (6, 1, K), which is σ (6, K) here."""

    def __call__(self, y: np.ndarray, sigma: np.ndarray, out: np.ndarray) -> np.ndarray:
        return super().__call__(y, sigma.reshape(6, self.runs), out)
