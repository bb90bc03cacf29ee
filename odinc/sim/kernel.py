"""Forward simulation of the 6-DOF dynamics: the simulator reading of the one model.

The state of one run is ``y = (p, q, v)`` (13 numbers): the position ``p`` (3,) of the
centre of gravity in the earth frame, the attitude as a unit quaternion ``q`` (4,)
(scalar first, body to earth, so there is no gimbal lock; Euler angles appear only in
the outputs) and the body twist ``v = (ν, Ω)`` (6,). It evolves by (Eqs. 1–3, 10–12)::

    ṗ = R(q) ν,      q̇ = ½ q ⊗ (0, Ω),      v̇ = forward_dynamics(model, R(q), v, σ(t), Rᵀ c)

where ``c`` is a constant earth-frame water velocity (a current; drag acts on the
velocity relative to the water, see :func:`odinc.model.dynamics.passive_wrench`). The
acceleration is always :func:`odinc.model.dynamics.forward_dynamics`, never a re-derivation.

Integrator
----------
The explicit Runge–Kutta pair of Dormand and Prince of order 8 with embedded 5th and
3rd order error estimates and a 7th order dense output (DOP853; Hairer, Nørsett &
Wanner, *Solving Ordinary Differential Equations I*, Sec. II.5 and II.6), written out
here for a fixed state layout so that each stage is a handful of numpy calls. The step
is adaptive; the integration is restarted at every **restart time** of the control
(every knot of an upload schedule, every leg boundary of a continuous control), so no
step straddles a discontinuity of σ or of its derivative and ramps are integrated to
the order of the method. Sample times are served by the dense output (or exactly, when
they fall on a step end), so they never shorten the steps.

Monte Carlo runs share one integration: every state array carries a trailing run axis
(``(13, K)``), the model parameters carry the same trailing axis (see
:mod:`odinc.model.dynamics`), and the step size is common to the batch (the error norm is
the maximum over the runs). The time loop is a true recurrence and is the only loop.

The quadratic drag ``D|v|v`` has a discontinuous second derivative where a velocity
component (relative to the water, for translation) changes sign. A high-order step
across such a kink has a large error, which the embedded estimate can under-rate; so a
step that crosses one is redone to end at the crossing (located on the step's Hermite
interpolant), unless the kink's share of the local error is negligible. A single run
lands on every such crossing, and mostly without that rejection: after each step whose
dense output was formed (for the samples), the interpolant extrapolated one step ahead
predicts the next crossing, and the next step is sized to end there. In a batch the
runs cross at scattered times and landing on each would cost a step per run and
crossing, so only rejected steps land (on the crossing of the run with the largest
error) and the error control handles the rest; a batch run is then about as accurate as
a single run at a tenfold looser tolerance (benchmarks/bench_simulate_kernel.py
measures both).

Performance: a single run is a few thousand evaluations of the right-hand side on 13
numbers, where numpy's fixed cost per call (~0.4 µs) would dominate the arithmetic. One
run is therefore evaluated in plain floats (:class:`_SingleRightHandSide`, on
:func:`~odinc.model.dynamics.body_acceleration`, the same model code as the arrays use), each
stage's combination Σ a_sj k_j being one numpy product. A batch evaluates
:func:`~odinc.model.dynamics.forward_dynamics` on (13, K) arrays, so 1000 runs cost a few
times one run.
"""

from __future__ import annotations

import math
from bisect import bisect_left, bisect_right
from collections.abc import Callable
from dataclasses import dataclass, field
from itertools import pairwise
from typing import Protocol

import numpy as np

from odinc._numeric import sorted_unique
from odinc.model.dynamics import VehicleModel, body_acceleration_function, forward_dynamics
from odinc.model.kinematics import euler_from_rotation, quaternion_to_rotation

# ---------------------------------------------------------------------------------------
# DOP853 tableau. Coefficients of Hairer's dop853.f (the same double values as
# scipy.integrate's dop853_coefficients); stages 13–15 serve only the dense output.
# ---------------------------------------------------------------------------------------

_N_STAGES = 12
_C = np.array([
    0.0, 0.05260015195876773, 0.0789002279381516, 0.1183503419072274, 0.2816496580927726,
    0.3333333333333333, 0.25, 0.3076923076923077, 0.6512820512820513, 0.6,
    0.8571428571428571, 1.0, 1.0, 0.1, 0.2, 0.7777777777777778,
])  # fmt: skip
_A_ROWS = (
    (0.05260015195876773,),
    (0.0197250569845379, 0.0591751709536137),
    (0.02958758547680685, 0.0, 0.08876275643042054),
    (0.2413651341592667, 0.0, -0.8845494793282861, 0.924834003261792),
    (0.037037037037037035, 0.0, 0.0, 0.17082860872947386, 0.12546768756682242),
    (0.037109375, 0.0, 0.0, 0.17025221101954405, 0.06021653898045596, -0.017578125),
    (0.03709200011850479, 0.0, 0.0, 0.17038392571223998, 0.10726203044637328,
     -0.015319437748624402, 0.008273789163814023),
    (0.6241109587160757, 0.0, 0.0, -3.3608926294469414, -0.868219346841726,
     27.59209969944671, 20.154067550477894, -43.48988418106996),
    (0.47766253643826434, 0.0, 0.0, -2.4881146199716677, -0.590290826836843,
     21.230051448181193, 15.279233632882423, -33.28821096898486, -0.020331201708508627),
    (-0.9371424300859873, 0.0, 0.0, 5.186372428844064, 1.0914373489967295,
     -8.149787010746927, -18.52006565999696, 22.739487099350505, 2.4936055526796523,
     -3.0467644718982196),
    (2.273310147516538, 0.0, 0.0, -10.53449546673725, -2.0008720582248625,
     -17.9589318631188, 27.94888452941996, -2.8589982771350235, -8.87285693353063,
     12.360567175794303, 0.6433927460157636),
    # Row 12 is the 8th-order solution B.
    (0.054293734116568765, 0.0, 0.0, 0.0, 0.0, 4.450312892752409, 1.8915178993145003,
     -5.801203960010585, 0.3111643669578199, -0.1521609496625161, 0.20136540080403034,
     0.04471061572777259),
    (0.056167502283047954, 0.0, 0.0, 0.0, 0.0, 0.0, 0.25350021021662483,
     -0.2462390374708025, -0.12419142326381637, 0.15329179827876568, 0.00820105229563469,
     0.007567897660545699, -0.008298),
    (0.03183464816350214, 0.0, 0.0, 0.0, 0.0, 0.028300909672366776, 0.053541988307438566,
     -0.05492374857139099, 0.0, 0.0, -0.00010834732869724932, 0.0003825710908356584,
     -0.00034046500868740456, 0.1413124436746325),
    (-0.42889630158379194, 0.0, 0.0, 0.0, 0.0, -4.697621415361164, 7.683421196062599,
     4.06898981839711, 0.3567271874552811, 0.0, 0.0, 0.0, -0.0013990241651590145,
     2.9475147891527724, -9.15095847217987),
)  # fmt: skip
_A = tuple(np.array((0.0,) if i == 0 else _A_ROWS[i - 1]) for i in range(16))
_B = _A[_N_STAGES]
_A_MATRIX = np.zeros((16, 16))  # the same rows, as one lower-triangular matrix
for _s, _row in enumerate(_A):
    _A_MATRIX[_s, : _row.size] = _row
_A_MATRIX.setflags(write=False)
_E3 = np.array([
    -0.18980075407240762, 0.0, 0.0, 0.0, 0.0, 4.450312892752409, 1.8915178993145003,
    -5.801203960010585, -0.4226823213237919, -0.1521609496625161, 0.20136540080403034,
    0.02265179219836082, 0.0,
])  # fmt: skip
_E5 = np.array([
    0.01312004499419488, 0.0, 0.0, 0.0, 0.0, -1.2251564463762044, -0.4957589496572502,
    1.6643771824549864, -0.35032884874997366, 0.3341791187130175, 0.08192320648511571,
    -0.022355307863886294, 0.0,
])  # fmt: skip
_D = np.array([
    [-8.428938276109013, 0.0, 0.0, 0.0, 0.0, 0.5667149535193777, -3.0689499459498917,
     2.38466765651207, 2.117034582445028, -0.871391583777973, 2.2404374302607883,
     0.6315787787694688, -0.08899033645133331, 18.148505520854727, -9.194632392478356,
     -4.436036387594894],
    [10.427508642579134, 0.0, 0.0, 0.0, 0.0, 242.28349177525817, 165.20045171727028,
     -374.5467547226902, -22.113666853125306, 7.733432668472264, -30.674084731089398,
     -9.332130526430229, 15.697238121770845, -31.139403219565178, -9.35292435884448,
     35.81684148639408],
    [19.985053242002433, 0.0, 0.0, 0.0, 0.0, -387.0373087493518, -189.17813819516758,
     527.8081592054236, -11.57390253995963, 6.8812326946963, -1.0006050966910838,
     0.7777137798053443, -2.778205752353508, -60.19669523126412, 84.32040550667716,
     11.99229113618279],
    [-25.69393346270375, 0.0, 0.0, 0.0, 0.0, -154.18974869023643, -231.5293791760455,
     357.6391179106141, 93.40532418362432, -37.45832313645163, 104.0996495089623,
     29.8402934266605, -43.53345659001114, 96.32455395918828, -39.17726167561544,
     -149.72683625798564],
])  # fmt: skip

#: Default local error tolerance (rtol = atol): the integrator's own position error on the
#: paper's Table 5 mission (49.3 s, ODIN) is then about 1e-7 m, against a target of 1e-6 m
#: (benchmarks/bench_simulate_kernel.py measures it).
DEFAULT_TOLERANCE = 3e-8
#: Default largest step, s. It keeps the step inside the explicit method's stability
#: region for ODIN's slowest-damped motion, the roll/pitch pendulum of the righting arm
#: (period 2π √(J/(B·BG)) ≈ 5 s): at rest nothing limits the step otherwise, and rounding
#: noise would grow to the tolerance through an unstable step.
DEFAULT_MAX_STEP_S = 1.0

# Step-size controller (Hairer's): safety factor, growth limits, exponent −1/(q+1) for
# the 7th-order error estimate.
_SAFETY = 0.9
_MIN_FACTOR = 0.2
_MAX_FACTOR = 10.0
_ERROR_EXPONENT = -1.0 / 8.0

# A drag sign change whose estimated share of a step's local error is below this
# fraction of atol is not landed on (see _kink_fraction).
_KINK_NEGLIGIBLE = 0.01

# Restart times closer than this (s) are one restart: the integrator would otherwise
# take a step of rounding-error length between them.
_RESTART_MERGE_S = 1e-9

_STATE_DIM = 13
_P, _Q, _V = slice(0, 3), slice(3, 7), slice(7, 13)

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
for _row, _terms in enumerate(
    (
        ((1, 0, -1), (2, 1, -1), (3, 2, -1)),  # ẇ = −½(x p + y q + z r)
        ((0, 0, 1), (2, 2, 1), (3, 1, -1)),  # ẋ = ½(w p + y r − z q)
        ((0, 1, 1), (3, 0, 1), (1, 2, -1)),  # ẏ = ½(w q + z p − x r)
        ((0, 2, 1), (1, 1, 1), (2, 0, -1)),  # ż = ½(w r + x q − y p)
    )
):
    for _a, _b, _coef in _terms:
        _QDOT_FROM_QW[_row, 3 * _a + _b] = 0.5 * _coef
_R_FROM_QQ.setflags(write=False)
_QDOT_FROM_QW.setflags(write=False)


# ---------------------------------------------------------------------------------------
# Quaternions (scalar first, body → earth; odinc.model.kinematics has the single-value forms).
# ---------------------------------------------------------------------------------------


def _quaternion_from_euler(attitude_rad: np.ndarray) -> np.ndarray:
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


# ---------------------------------------------------------------------------------------
# Controls.
# ---------------------------------------------------------------------------------------

SegmentWrench = Callable[[np.ndarray], np.ndarray]
"""σ on one integration segment: times (n,) → wrench (6, n), one-sided at the ends."""


class Control(Protocol):
    """What :func:`simulate` needs of an open-loop control σ(t).

    ``restart_times_s`` (J,) lists every instant where σ or its derivative may be
    discontinuous; ``wrench(t_s)`` gives σ (6, N) at times (N,) (at a discontinuity,
    the value the control defines there); ``on_segment(lo, hi)`` gives σ on ``[lo, hi]``,
    an interval containing no restart time in its interior, with the one-sided limits
    at its ends (what the integrator needs on both sides of a jump).
    """

    @property
    def restart_times_s(self) -> np.ndarray: ...

    def wrench(self, t_s: np.ndarray) -> np.ndarray: ...

    def on_segment(self, lo_s: float, hi_s: float) -> SegmentWrench: ...


def _readonly(a, name: str, shape: tuple[int | None, ...]) -> np.ndarray:
    arr = np.array(a, dtype=float)
    ok = arr.ndim == len(shape) and all(s is None or s == n for s, n in zip(shape, arr.shape))
    if not ok:
        want = "(" + ", ".join("N" if s is None else str(s) for s in shape) + ")"
        raise ValueError(f"{name}: expected shape {want}, got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name}: every value must be finite, got {arr}")
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True, eq=False)
class PiecewiseLinearControl:
    """ODIN's upload schedule: σ linear between knots, zero before the first and after
    the last knot (spec Section 6.1).

    Attributes
    ----------
    t_s : (K,)
        Knot times, strictly increasing, s.
    wrench_n : (6, K)
        σ = (X, Y, Z, K, M, N) at the knots, N and N·m.

    Every knot is a restart time, so each ramp is integrated as the polynomial it is.
    """

    t_s: np.ndarray
    wrench_n: np.ndarray

    def __post_init__(self) -> None:
        t = _readonly(self.t_s, "t_s", (None,))
        w = _readonly(self.wrench_n, "wrench_n", (6, t.size))
        if t.size < 1:
            raise ValueError("t_s: a schedule needs at least one knot")
        gaps = np.diff(t)
        if np.any(gaps <= 0.0):
            i = int(np.argmax(gaps <= 0.0))
            raise ValueError(
                f"t_s: knot times must increase strictly; knot {i + 1} at {t[i + 1]} s "
                f"follows knot {i} at {t[i]} s"
            )
        object.__setattr__(self, "t_s", t)
        object.__setattr__(self, "wrench_n", w)

    @property
    def restart_times_s(self) -> np.ndarray:
        """Every knot, (K,)."""
        return self.t_s

    def wrench(self, t_s: np.ndarray) -> np.ndarray:
        """σ(t) at times (N,) → (6, N); the knot value at a knot."""
        t = np.atleast_1d(np.asarray(t_s, dtype=float))
        return np.array([np.interp(t, self.t_s, w, left=0.0, right=0.0) for w in self.wrench_n])

    def on_segment(self, lo_s: float, hi_s: float) -> SegmentWrench:
        """σ on [lo, hi] (inside one knot interval, or outside the schedule) as the
        exact affine function a + b (t − lo)."""
        t, w = self.t_s, self.wrench_n
        mid = 0.5 * (lo_s + hi_s)
        j = int(np.searchsorted(t, mid, side="right")) - 1
        if j < 0 or j >= t.size - 1:
            value, slope = np.zeros(6), np.zeros(6)
        else:
            slope = (w[:, j + 1] - w[:, j]) / (t[j + 1] - t[j])
            value = w[:, j] + slope * (lo_s - t[j])
        return _AffineWrench(value[:, None], slope[:, None], lo_s)


@dataclass(frozen=True, eq=False)
class _AffineWrench:
    value: np.ndarray  # (6, 1) at t = lo
    slope: np.ndarray  # (6, 1)
    lo_s: float

    def __call__(self, t_s: np.ndarray) -> np.ndarray:
        return self.value + self.slope * (np.asarray(t_s, dtype=float) - self.lo_s)


@dataclass(frozen=True, eq=False)
class SampledControl:
    """A control given as a function, sampled wherever the integrator needs it: the
    continuous Eq. 15 control of a planned trajectory.

    Attributes
    ----------
    function : callable
        σ(t): times (N,) s → wrench (6, N), N and N·m. Smooth between restart times.
    restart_times_s : (J,)
        Where σ or its derivative may jump (leg boundaries). Between two restart times
        the function is evaluated strictly inside (at most 1e-9 of the interval from its
        ends), so the integrator sees each side's limit whichever side the function
        assigns to the jump instant itself.
    """

    function: Callable[[np.ndarray], np.ndarray]
    restart_times_s: np.ndarray = field(default_factory=lambda: np.zeros(0))

    def __post_init__(self) -> None:
        if not callable(self.function):
            raise TypeError(f"function: expected a callable σ(t), got {self.function!r}")
        r = sorted_unique(_readonly(self.restart_times_s, "restart_times_s", (None,)))
        r.setflags(write=False)
        object.__setattr__(self, "restart_times_s", r)

    def wrench(self, t_s: np.ndarray) -> np.ndarray:
        """σ(t) at times (N,) → (6, N)."""
        t = np.atleast_1d(np.asarray(t_s, dtype=float))
        out = np.asarray(self.function(t), dtype=float)
        if out.shape != (6, t.size):
            raise ValueError(
                f"SampledControl.function returned shape {out.shape} for {t.size} times; "
                f"expected (6, {t.size})"
            )
        return out

    def on_segment(self, lo_s: float, hi_s: float) -> SegmentWrench:
        """σ on [lo, hi], evaluated at times nudged 1e-9·(hi − lo) inside the ends."""
        nudge = 1e-9 * (hi_s - lo_s)
        a, b = lo_s + nudge, hi_s - nudge
        return lambda t_s: self.wrench(np.clip(t_s, a, b))


@dataclass(frozen=True, eq=False)
class YawPD:
    """ODIN's on-board yaw loop "holding the initial yaw" (the paper, Sec. 4.2):
    a body yaw moment N = −k_p (ψ − ψ_ref) − k_d r added to the open-loop control.

    The derivative term uses the body yaw rate r in place of ψ̇ =
    (q sin φ + r cos φ)/cos θ (equal at level attitude; ODIN's gyro measures r).
    The yaw error is wrapped to [−π, π).

    Attributes
    ----------
    kp_n_m_per_rad : float
    kd_n_m_s_per_rad : float
    yaw_ref_rad : float or (K,)
        One reference per Monte-Carlo run, or one for all.
    """

    kp_n_m_per_rad: float
    kd_n_m_s_per_rad: float
    yaw_ref_rad: float | np.ndarray = 0.0

    def __post_init__(self) -> None:
        for name in ("kp_n_m_per_rad", "kd_n_m_s_per_rad"):
            value = float(getattr(self, name))
            if not np.isfinite(value) or value < 0.0:
                raise ValueError(f"YawPD.{name}: expected a finite gain ≥ 0, got {value}")
            object.__setattr__(self, name, value)
        ref = np.array(self.yaw_ref_rad, dtype=float)
        if ref.ndim > 1 or not np.all(np.isfinite(ref)):
            raise ValueError(f"YawPD.yaw_ref_rad: expected a finite scalar or (K,), got {ref}")
        ref.setflags(write=False)
        object.__setattr__(self, "yaw_ref_rad", ref)

    def moment(self, yaw_rad: np.ndarray, yaw_rate_rad_s: np.ndarray) -> np.ndarray:
        """N (N·m) for yaw ψ and body yaw rate r, arrays of one shape (…)."""
        return _yaw_pd_moment(self.kp_n_m_per_rad, self.kd_n_m_s_per_rad, self.yaw_ref_rad,
                              yaw_rad, yaw_rate_rad_s)


def _yaw_pd_moment(kp, kd, yaw_ref, yaw, yaw_rate):
    """−k_p wrap(ψ − ψ_ref) − k_d r, for floats or arrays (``%`` is numpy's remainder on
    arrays and has the same sign rule on floats: the error lands in [−π, π))."""
    error = (yaw - yaw_ref + math.pi) % (2.0 * math.pi) - math.pi
    return -kp * error - kd * yaw_rate


# ---------------------------------------------------------------------------------------
# Results.
# ---------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class IntegrationStats:
    """Work done by one integration (shared by all runs of a batch).

    Attributes
    ----------
    steps : int
        Accepted steps.
    rejected_steps : int
        Steps rejected by the error control or redone to end on a drag sign change.
    rhs_evaluations : int
        Calls of the right-hand side, each one :func:`~odinc.model.dynamics.forward_dynamics`.
    """

    steps: int
    rejected_steps: int
    rhs_evaluations: int


@dataclass(frozen=True, eq=False)
class SimResult:
    """One simulated run at the requested sample times.

    Attributes
    ----------
    t_s : (S,)
    position_m : (3, S)
        Earth frame, z down.
    attitude_rad : (3, S)
        Roll, pitch, yaw of the simulated attitude.
    quaternion : (4, S)
        The integrated attitude (unit, scalar first, body → earth).
    velocity : (6, S)
        Body twist (u, v, w, p, q, r).
    control : (6, S)
        σ applied: the open-loop control plus the yaw PD moment, if any.
    stats : IntegrationStats
    """

    t_s: np.ndarray
    position_m: np.ndarray
    attitude_rad: np.ndarray
    quaternion: np.ndarray
    velocity: np.ndarray
    control: np.ndarray
    stats: IntegrationStats


@dataclass(frozen=True, eq=False)
class BatchSimResult:
    """K runs integrated together: final states, and the states at sample times.

    Attributes
    ----------
    t_s : (S,)
    position_m, attitude_rad : (3, S, K)
    quaternion : (4, S, K)
    velocity, control : (6, S, K)
        As in :class:`SimResult`, run axis last.
    final_position_m, final_attitude_rad : (3, K)
    final_quaternion : (4, K)
    final_velocity : (6, K)
        The state at ``t_end_s``.
    stats : IntegrationStats
    """

    t_s: np.ndarray
    position_m: np.ndarray
    attitude_rad: np.ndarray
    quaternion: np.ndarray
    velocity: np.ndarray
    control: np.ndarray
    final_position_m: np.ndarray
    final_attitude_rad: np.ndarray
    final_quaternion: np.ndarray
    final_velocity: np.ndarray
    stats: IntegrationStats


def _frozen(a: np.ndarray) -> np.ndarray:
    a = np.ascontiguousarray(a, dtype=float)
    a.setflags(write=False)
    return a


# ---------------------------------------------------------------------------------------
# The kernel.
# ---------------------------------------------------------------------------------------


class _RightHandSide:
    """ẏ = f(y, σ) for the stacked state (13, K), and the steps of the integrator on it
    (:func:`_integrate` drives them; σ comes from the caller, since the open-loop control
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
        self.k = np.empty((16, _STATE_DIM, runs))  # the stages of the current step
        self._buffer = np.empty(_STATE_DIM * runs)

    def applied(self, rotation: np.ndarray, velocity: np.ndarray, sigma: np.ndarray):
        """σ plus the yaw PD moment, (6, K) (or σ unchanged without the loop)."""
        if self.yaw_pd is None:
            return sigma
        yaw = np.arctan2(rotation[1, 0], rotation[0, 0])
        total = np.broadcast_to(sigma, (6, self.runs)).copy()
        total[5] += self.yaw_pd.moment(yaw, velocity[5])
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
        return _initial_step(self, y, f, sigma, t_span, rtol, atol)

    def attempt(self, y, f, t, h, segment_wrench, rtol, atol):
        """One DOP853 step of size h from (t, y) with ẏ(t) = f: the new state, the error
        norm (maximum over the runs) and the run where it is reached."""
        self._sigmas = sigmas = segment_wrench(t + _C * h)  # (6, 16)
        k = self.k
        k[0] = f
        k2 = k.reshape(16, -1)  # a view: stage s is row s
        for s in range(1, _N_STAGES):
            self(_stage(k2, s, h, y, self._buffer), sigmas[:, s : s + 1], k[s])
        y_new = y + h * _combine(_B, k2[:_N_STAGES]).reshape(y.shape)
        self(y_new, sigmas[:, _N_STAGES : _N_STAGES + 1], k[_N_STAGES])
        err, worst = _error_norm(k[: _N_STAGES + 1], h, y, y_new, rtol, atol)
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
                              self.k[_N_STAGES][_V, run].tolist(),
                              self.drag_per_mass[:, run].tolist(), h, atol)

    def dense(self, y, y_new, h, x: np.ndarray) -> np.ndarray:
        """The accepted step's interpolant at the fractions x (m,) → (13, m, K)."""
        k2 = self.k.reshape(16, -1)
        for s in range(_N_STAGES + 1, 16):
            self(_stage(k2, s, h, y, self._buffer), self._sigmas[:, s : s + 1], self.k[s])
        return _dense(_dense_coefficients(self.k, h, y, y_new), y, x)

    def predicted_crossing(self, y, h, horizon, atol) -> float | None:
        """The time after an accepted step at which to land on the next drag sign
        change, or None: always None for a batch (see the module's docstring)."""
        del y, h, horizon, atol

    def accept(self, y_new):
        """The accepted state and its derivative, the quaternion renormalised (q̇ is
        linear in q, so its derivative is scaled alike)."""
        norm_q = np.sqrt(np.sum(y_new[_Q] ** 2, axis=0))
        y_new[_Q] /= norm_q
        f = self.k[_N_STAGES].copy()
        f[_Q] /= norm_q
        return y_new, f


class _SingleRightHandSide(_RightHandSide):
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
        self.acceleration = body_acceleration_function(model)
        self.yaw_gains = None if yaw_pd is None else (
            yaw_pd.kp_n_m_per_rad, yaw_pd.kd_n_m_s_per_rad, float(yaw_pd.yaw_ref_rad))
        self.drag_per_mass_list = self.drag_per_mass[:, 0].tolist()
        # Stage s is y + Σ_j (h a_sj) k_j: one product of the row (1, h a_s0, …) with the
        # stack (y, k_0, k_1, …). The views of both are made once.
        self._stack = np.zeros((17, _STATE_DIM))
        self._coefficients = np.zeros((16, 17))
        self._coefficients[:, 0] = 1.0
        self._stack_rows = [self._stack[: s + 1] for s in range(16)]
        self._coefficient_rows = [self._coefficients[s, : s + 1] for s in range(16)]
        self._step_buffer = np.empty(_STATE_DIM)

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
        return _initial_step(self, self.column(y), self.column(f), sigma, t_span, rtol, atol)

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
        self._sigmas = segment_wrench(t + _C * h).T.tolist()
        stack = self._stack
        stack[0] = y
        stack[1] = f
        np.multiply(_A_MATRIX, h, out=self._coefficients[:, 1:])
        self._f_new = self._stages(1, _N_STAGES + 1)
        y_new = self._step_buffer.tolist()  # stage 12 is the step's end
        k = stack[1 : _N_STAGES + 2]
        scale = atol + rtol * np.maximum(np.abs(stack[0]), np.abs(self._step_buffer))
        e5, e3 = (_E5 @ k) / scale, (_E3 @ k) / scale
        s5, s3 = float(e5 @ e5), float(e3 @ e3)
        denom = s5 + 0.01 * s3
        err = abs(h) * s5 / math.sqrt(denom * _STATE_DIM) if denom > 0.0 else 0.0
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
        self._stages(_N_STAGES + 1, 16)
        stack = self._stack
        y_old = stack[0][:, None]
        self._dense_c = _dense_coefficients(stack[1:], h, y_old, np.array(y_new)[:, None])
        return _dense(self._dense_c, y_old, x)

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
            n = n + _yaw_pd_moment(*self.yaw_gains, math.atan2(r10, r00), r)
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


def _combine(coeffs: np.ndarray, rows: np.ndarray, out: np.ndarray | None = None):
    """Σ_j c_j rows_j: (m,) · (m, n) → (n,).

    Large products go through einsum rather than BLAS: OpenBLAS runs a matrix-vector
    product of 9216 elements or more on several threads, which is slower than one thread
    for these sizes and stalls badly when the cores are busy (seen: 2× per step).
    """
    if rows.size < 9216:
        return np.dot(coeffs, rows, out=out)
    return np.einsum("s,sn->n", coeffs, rows, out=out)


def _error_norm(k: np.ndarray, h: float, y: np.ndarray, y_new: np.ndarray, rtol, atol):
    """DOP853's blended 5th/3rd order error norm: the maximum over the runs, and the run
    where it is reached."""
    scale = atol + rtol * np.maximum(np.abs(y), np.abs(y_new))
    flat = k.reshape(k.shape[0], -1)
    err5 = _combine(_E5, flat).reshape(scale.shape) / scale
    err3 = _combine(_E3, flat).reshape(scale.shape) / scale
    e5 = np.sum(err5 * err5, axis=0)
    e3 = np.sum(err3 * err3, axis=0)
    denom = e5 + 0.01 * e3
    with np.errstate(invalid="ignore", divide="ignore"):
        per_run = np.where(denom > 0.0, abs(h) * e5 / np.sqrt(denom * _STATE_DIM), 0.0)
    per_run = np.where(np.isfinite(per_run), per_run, np.inf)
    j = int(np.argmax(per_run))
    return float(per_run[j]), j


def _dense_coefficients(k: np.ndarray, h: float, y_old, y_new) -> np.ndarray:
    """The coefficients c₁ … c₇ (7, 13·K) of DOP853's 7th-order interpolant of a step,
    y(x) = y_old + x(c₁ + (1−x)(c₂ + x(c₃ + (1−x)(c₄ + x(c₅ + (1−x)(c₆ + x c₇)))))) at
    the fraction x of the step. ``k`` holds all 16 stages (the three extra ones already
    evaluated)."""
    flat = k.reshape(16, -1)
    delta = (y_new - y_old).reshape(-1)
    f_old, f_new = flat[0], flat[_N_STAGES]
    c = np.empty((7, flat.shape[1]))
    c[0] = delta
    c[1] = h * f_old - delta
    c[2] = 2.0 * delta - h * (f_new + f_old)
    np.dot(_D, flat, out=c[3:])
    c[3:] *= h
    return c


def _dense(c: np.ndarray, y_old, x: np.ndarray) -> np.ndarray:
    """The interpolant of coefficients ``c`` (:func:`_dense_coefficients`) at fractions
    x (m,) of the step → (13, m, K), as Σ_i w_i(x) c_i with the weights
    w = cumprod(x, 1−x, x, 1−x, …): one matrix product for all samples."""
    weights = np.cumprod(np.where(_DENSE_X_FACTOR[:, None], x, 1.0 - x), axis=0)  # (7, m)
    values = (weights.T @ c).reshape(x.size, *y_old.shape)  # (m, 13, K)
    return values.transpose(1, 0, 2) + y_old[:, None, :]


#: Which factor of the weights' running product is x (True) or 1 − x (False).
_DENSE_X_FACTOR = np.array([True, False, True, False, True, False, True])


def _predicted_crossing(drag_per_mass: list, c: np.ndarray, y_old: list, h: float,
                        horizon: float, atol) -> float | None:
    """The time after the end of an accepted step of one run (s) at which a dragged
    velocity component will change sign within the next ``horizon`` s, or None.

    ``c`` (7, 13) are the step's interpolant coefficients (:func:`_dense_coefficients`)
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
        lo, hi, x = 1.0, end, end
        b = None
        for _ in range(31):  # the value at the horizon, then bisection to 2⁻³⁰ of it
            u = 1.0 - x
            p = y0 + x * (c1 + u * (c2 + x * (c3 + u * (c4 + x * (c5 + u * (c6 + x * c7))))))
            if b is None:
                b = p
                if a * b >= 0.0:
                    break
            elif p * a > 0.0:
                lo = x
            else:
                hi = x
            x = 0.5 * (lo + hi)
        if a * b >= 0.0:
            continue
        tau = (hi - 1.0) * h
        slope = abs(b - a) / horizon
        delta = min(tau, horizon - tau)
        if drag_per_mass[i] * slope**2 * delta**3 > _KINK_NEGLIGIBLE * atol:
            earliest = tau if earliest is None else min(earliest, tau)
    return earliest


def _segments(control: Control, t_end_s: float) -> np.ndarray:
    """Integration segment boundaries: 0, every restart time inside (0, t_end), t_end."""
    r = np.asarray(control.restart_times_s, dtype=float)
    r = r[(r > _RESTART_MERGE_S) & (r < t_end_s - _RESTART_MERGE_S)]
    b = sorted_unique(np.concatenate([[0.0], r, [t_end_s]]))
    keep = np.concatenate([[True], np.diff(b) > _RESTART_MERGE_S])
    b = b[keep]
    b[-1] = t_end_s
    return b


def _initial_step(rhs, y0, f0, sigma0, t_span, rtol, atol) -> float:
    """Hairer's starting-step heuristic (Solving ODEs I, Sec. II.4), batch-wide, on
    (13, K) arrays."""
    scale = atol + rtol * np.abs(y0)
    d0 = float(np.sqrt(np.max(np.mean((y0 / scale) ** 2, axis=0))))
    d1 = float(np.sqrt(np.max(np.mean((f0 / scale) ** 2, axis=0))))
    h0 = 1e-6 if d0 < 1e-5 or d1 < 1e-5 else 0.01 * d0 / d1
    h0 = min(h0, t_span)
    f1 = rhs(y0 + h0 * f0, sigma0, np.empty_like(y0))
    d2 = float(np.sqrt(np.max(np.mean(((f1 - f0) / scale) ** 2, axis=0)))) / h0
    if max(d1, d2) <= 1e-15:
        h1 = max(1e-6, h0 * 1e-3)
    else:
        h1 = (0.01 / max(d1, d2)) ** (1.0 / 8.0)
    return min(100.0 * h0, h1, t_span)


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
        slope = abs(b - a) / h  # |v̇| at the crossing, to first order
        delta = min(hi, 1.0 - hi) * h
        if dpm * slope**2 * delta**3 > _KINK_NEGLIGIBLE * atol:
            earliest = hi if earliest is None else min(earliest, hi)
    return earliest


def _stage(k2: np.ndarray, s: int, h: float, y: np.ndarray, buffer: np.ndarray) -> np.ndarray:
    """The state of stage s, y + h Σ_j a_sj k_j, computed in ``buffer`` → (13, K)."""
    _combine(_A[s], k2[:s], out=buffer)
    buffer *= h
    buffer += y.reshape(-1)
    return buffer.reshape(y.shape)


def _integrate(rhs, control, y0, t_end_s, samples, rtol, atol, max_step_s, max_steps,
               progress=None):
    """Integrate from 0 to t_end; return the states at ``samples`` (13, S, K), the final
    state (13, K) and the work statistics. ``rhs`` (a :class:`_RightHandSide`) does the
    arithmetic of each step on its own state type; this loop is the step-size control."""
    runs = y0.shape[1]
    bounds = _segments(control, t_end_s)
    out = np.empty((_STATE_DIM, samples.size, runs))
    times = samples.tolist()
    si = bisect_right(times, 0.0)
    out[:, :si] = y0[:, None, :]
    y = rhs.state(y0)
    h = None  # the controller's step size
    f = None
    prev_sigma_end = None
    steps = rejected = 0

    for lo, hi in pairwise(bounds.tolist()):
        sig = control.on_segment(lo, hi)
        sigma_lo = sig(np.array([lo]))
        # The derivative carried over from the last step stays valid when σ is continuous
        # at the restart (the knots of a schedule); after a jump it is recomputed.
        if f is None or np.max(np.abs(sigma_lo - prev_sigma_end)) > 1e-13 * (
            1.0 + np.max(np.abs(prev_sigma_end))
        ):
            f = rhs.derivative(y, sigma_lo)
        if h is None:
            h = rhs.initial_step(y, f, sigma_lo, hi - lo, rtol, atol)
        h = min(h, max_step_s)
        t = lo
        landing = None  # a step size ending at a drag sign change
        predicted = False  # whether that size was predicted (or found by a rejection)
        rejected_here = False
        while t < hi:
            remaining = hi - t
            if landing is not None and landing < remaining:
                h_try, last = landing, False
            elif h >= remaining:
                h_try, last = remaining, True
            elif h > 0.5 * remaining:
                # Two equal steps rather than one step and a sliver.
                h_try, last = 0.5 * remaining, False
            else:
                h_try, last = h, False
            # A landing located on this step's own interpolant after a rejection is exact;
            # one predicted from the previous step is checked like any other step.
            lands = landing is not None and h_try == landing
            exact_landing, landing, predicted = lands and not predicted, None, False
            if h_try <= 1e-12 * max(1.0, abs(t)):
                raise RuntimeError(
                    f"simulate: step size underflow at t = {t:.9g} s "
                    f"(h = {h_try:.3g} s); the dynamics are stiff or not finite there"
                )
            y_new, err, worst_run = rhs.attempt(y, f, t, h_try, sig, rtol, atol)
            # A step across a drag sign change is redone to end there (the controller's
            # size is kept for the step after); a landing that fails shrinks as usual.
            # A single run lands on every sign change that matters. In a batch the runs
            # change sign at scattered times, and landing on each would cost a step per
            # run and crossing: only a rejected step lands, on the worst run's crossing;
            # the error control handles the others (benchmarks: ~1e-6 m error at 3e-8).
            theta = None
            if not exact_landing and (err >= 1.0 or runs == 1):
                theta = rhs.kink(y, y_new, f, h_try, worst_run, atol)
                if theta is not None and not 1e-9 * max(1.0, abs(t)) < theta * h_try < 0.99 * h_try:
                    theta = None
            if err >= 1.0 or theta is not None:
                rejected += 1
                rejected_here = True
                if theta is not None:
                    landing = theta * h_try
                else:
                    h = h_try * max(_MIN_FACTOR, _SAFETY * err**_ERROR_EXPONENT)
                continue
            steps += 1
            if steps > max_steps:
                raise RuntimeError(
                    f"simulate: more than {max_steps} steps before t = {t:.9g} s of "
                    f"{t_end_s} s; loosen rtol/atol or raise max_steps"
                )
            factor = math.inf if err == 0.0 else _SAFETY * err**_ERROR_EXPONENT
            # A step cut short by the segment end with a tiny error, or by a landing of a
            # single run (which sees every sign change), says little about the next one:
            # keep the controller's larger size then (after a landing, no larger than it
            # was: a short step's tiny error would otherwise grow the next one past what
            # the error control had found). In a batch a landing follows a rejection that
            # other runs' kinks may share: the usual caution applies.
            landed = lands and runs == 1
            cut_short = h_try < h and (landed or factor >= _MAX_FACTOR)
            capped = 1.0 if rejected_here and not landed else math.inf
            h_next = h_try * min(factor, _MAX_FACTOR, capped)
            if cut_short:
                h_next = min(h, h_next) if landed else max(h, h_next)
            h = min(h_next, max_step_s)
            rejected_here = False
            t_new = hi if last else t + h_try
            # Samples in this step: exact at its end, dense output strictly inside.
            sj = bisect_right(times, t_new, si)
            interpolated = False
            if sj > si:
                n_inside = bisect_left(times, t_new, si, sj) - si
                if n_inside:
                    x = (samples[si : si + n_inside] - t) / h_try
                    out[:, si : si + n_inside] = rhs.dense(y, y_new, h_try, x)
                    interpolated = True
                if sj > si + n_inside:
                    out[:, si + n_inside : sj] = rhs.column(y_new)[:, None, :]
                si = sj
            # One run: where the interpolant is at hand, size the next step to end on the
            # next drag sign change rather than find it by a rejection.
            if interpolated and t_new < hi:
                landing = rhs.predicted_crossing(y, h_try, min(h, hi - t_new), atol)
                predicted = landing is not None
            y, f = rhs.accept(y_new)
            t = t_new
            if progress is not None:
                progress(t / t_end_s)
        prev_sigma_end = sig(np.array([hi]))
    final = rhs.column(y)
    if si < samples.size:
        out[:, si:] = final[:, None, :]
    return out, final, IntegrationStats(steps, rejected, rhs.evaluations)


def _batch_size(model: VehicleModel) -> int | None:
    sizes = set()
    for name, rank in _MODEL_FIELD_RANKS:
        a = getattr(model, name)
        if a.ndim > rank + 1:
            raise ValueError(f"model.{name}: at most one batch axis, got shape {a.shape}")
        if a.ndim == rank + 1:
            sizes.add(a.shape[-1])
    if len(sizes) > 1:
        raise ValueError(f"model: parameters carry different batch sizes {sorted(sizes)}")
    return sizes.pop() if sizes else None


def _batch_runs(model: VehicleModel, columns, yaw_pd) -> int:
    """The common run count K of a batch's inputs (1 when nothing is batched)."""
    sizes = {a.shape[1] for a in columns if a.shape[1] != 1}
    model_runs = _batch_size(model)
    if model_runs is not None:
        sizes.add(model_runs)
    if yaw_pd is not None and yaw_pd.yaw_ref_rad.ndim == 1:
        sizes.add(yaw_pd.yaw_ref_rad.size)
    if len(sizes) > 1:
        raise ValueError(f"batch sizes disagree: {sorted(sizes)} runs")
    return sizes.pop() if sizes else 1


def _columns(value, name: str, rows: int) -> np.ndarray:
    a = np.array(value, dtype=float)
    if a.ndim == 1:
        a = a[:, None]
    if a.ndim != 2 or a.shape[0] != rows:
        raise ValueError(f"{name}: expected shape ({rows},) or ({rows}, K), got {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name}: every value must be finite")
    return a


def _run(
    model,
    control,
    t_end_s,
    start_position_m,
    start_attitude_rad,
    sample_times_s,
    start_velocity,
    current_earth_m_s,
    yaw_pd,
    rtol,
    atol,
    max_step_s,
    max_steps,
    progress=None,
):
    t_end_s = float(t_end_s)
    if not np.isfinite(t_end_s) or t_end_s <= 0.0:
        raise ValueError(f"t_end_s: expected a finite duration > 0 s, got {t_end_s}")
    rtol, atol, max_step_s = float(rtol), float(atol), float(max_step_s)
    for name, value in (("rtol", rtol), ("atol", atol), ("max_step_s", max_step_s)):
        if not np.isfinite(value) or value <= 0.0:
            raise ValueError(f"{name}: expected a finite value > 0, got {value}")
    samples = np.atleast_1d(np.asarray(sample_times_s, dtype=float))
    if samples.ndim != 1 or not np.all(np.isfinite(samples)):
        raise ValueError(f"sample_times_s: expected finite times (S,), got shape {samples.shape}")
    if np.any(np.diff(samples) < 0.0):
        raise ValueError("sample_times_s: times must be non-decreasing")
    if samples.size and (samples[0] < 0.0 or samples[-1] > t_end_s):
        raise ValueError(
            f"sample_times_s: times must lie in [0, {t_end_s}] s, got [{samples[0]}, {samples[-1]}]"
        )

    p0 = _columns(start_position_m, "start_position_m", 3)
    att0 = _columns(start_attitude_rad, "start_attitude_rad", 3)
    v0 = _columns(start_velocity, "start_velocity", 6)
    current = _columns(current_earth_m_s, "current_earth_m_s", 3)
    runs = _batch_runs(model, (p0, att0, v0, current), yaw_pd)

    y0 = np.empty((_STATE_DIM, runs))
    y0[_P] = p0
    y0[_Q] = _quaternion_from_euler(att0)
    y0[_V] = v0
    flow = (
        None if not np.any(current) else np.ascontiguousarray(np.broadcast_to(current, (3, runs)))
    )
    rhs = (_SingleRightHandSide(model, flow, yaw_pd) if runs == 1
           else _RightHandSide(model, flow, yaw_pd, runs))
    states, final, stats = _integrate(
        rhs, control, y0, t_end_s, samples, rtol, atol, max_step_s, int(max_steps), progress
    )

    # Outputs: unit quaternions, Euler angles, the control actually applied.
    q = states[_Q] / np.sqrt(np.sum(states[_Q] ** 2, axis=0))
    rotation = quaternion_to_rotation(q.reshape(4, -1))
    attitude = euler_from_rotation(rotation).reshape(3, samples.size, runs)
    sigma = control.wrench(samples) if samples.size else np.zeros((6, 0))
    applied = np.repeat(sigma[:, :, None], runs, axis=2)
    if yaw_pd is not None and samples.size:
        yaw = attitude[2]
        applied[5] += yaw_pd.moment(yaw, states[12])
    final_rotation = quaternion_to_rotation(final[_Q])
    return (samples, states[_P], attitude, q, states[_V], applied, final, final_rotation, stats)


def simulate(
    model: VehicleModel,
    control: Control,
    t_end_s: float,
    start_position_m,
    start_attitude_rad,
    sample_times_s,
    *,
    start_velocity=(0.0, 0.0, 0.0, 0.0, 0.0, 0.0),
    current_earth_m_s=(0.0, 0.0, 0.0),
    yaw_pd: YawPD | None = None,
    rtol: float = DEFAULT_TOLERANCE,
    atol: float = DEFAULT_TOLERANCE,
    max_step_s: float = DEFAULT_MAX_STEP_S,
    max_steps: int = 100_000,
) -> SimResult:
    """Integrate the 6-DOF dynamics of one vehicle from rest (or ``start_velocity``).

    Parameters
    ----------
    model : VehicleModel
        Unbatched parameters (use :func:`simulate_batch` for Monte Carlo).
    control : Control
        :class:`PiecewiseLinearControl`, :class:`SampledControl`, or any object with
        ``restart_times_s``, ``wrench`` and ``on_segment``.
    t_end_s : float
        The integration runs over [0, t_end_s].
    start_position_m : (3,)
        Earth frame, z down.
    start_attitude_rad : (3,)
        Roll, pitch, yaw.
    sample_times_s : (S,)
        Non-decreasing times in [0, t_end_s] at which the state is returned.
    start_velocity : (6,)
        Body twist at t = 0; rest by default.
    current_earth_m_s : (3,)
        Constant water velocity in the earth frame; drag acts on the relative velocity.
    yaw_pd : YawPD, optional
        ODIN's yaw hold loop, added to the control.
    rtol, atol : float
        Local error tolerances of the adaptive step (per state component: metres,
        quaternion units, m/s, rad/s). The defaults keep the integrator's own position
        error below 1e-6 m on the paper's ~50 s missions (:data:`DEFAULT_TOLERANCE`).
    max_step_s : float
        Largest step (:data:`DEFAULT_MAX_STEP_S`).
    max_steps : int
        Guard against runaway integrations.

    Returns
    -------
    SimResult
    """
    if _batch_size(model) is not None:
        raise ValueError("simulate: the model carries a batch axis; use simulate_batch")
    for name, value, rows in (
        ("start_position_m", start_position_m, 3),
        ("start_attitude_rad", start_attitude_rad, 3),
        ("start_velocity", start_velocity, 6),
        ("current_earth_m_s", current_earth_m_s, 3),
    ):
        if np.shape(value) != (rows,):
            raise ValueError(f"{name}: expected shape ({rows},), got {np.shape(value)}")
    if yaw_pd is not None and yaw_pd.yaw_ref_rad.ndim != 0:
        raise ValueError("simulate: yaw_pd.yaw_ref_rad must be a scalar for one run")
    t, p, att, q, v, u, _, _, stats = _run(
        model,
        control,
        t_end_s,
        start_position_m,
        start_attitude_rad,
        sample_times_s,
        start_velocity,
        current_earth_m_s,
        yaw_pd,
        rtol,
        atol,
        max_step_s,
        max_steps,
    )
    return SimResult(
        t_s=_frozen(t),
        position_m=_frozen(p[:, :, 0]),
        attitude_rad=_frozen(att[:, :, 0]),
        quaternion=_frozen(q[:, :, 0]),
        velocity=_frozen(v[:, :, 0]),
        control=_frozen(u[:, :, 0]),
        stats=stats,
    )


def simulate_batch(
    models: VehicleModel,
    control: Control,
    t_end_s: float,
    start_position_m,
    start_attitude_rad,
    sample_times_s=None,
    *,
    start_velocity=(0.0, 0.0, 0.0, 0.0, 0.0, 0.0),
    current_earth_m_s=(0.0, 0.0, 0.0),
    yaw_pd: YawPD | None = None,
    rtol: float = DEFAULT_TOLERANCE,
    atol: float = DEFAULT_TOLERANCE,
    max_step_s: float = DEFAULT_MAX_STEP_S,
    max_steps: int = 100_000,
    workers: int = 1,
    progress: Callable[[float], None] | None = None,
) -> BatchSimResult:
    """Integrate K runs together (Monte Carlo), vectorised across the runs.

    Every argument may carry a trailing run axis of one common length K, or none (then
    it applies to every run): ``models`` parameters ``(6, K)`` etc. (see
    :mod:`odinc.model.dynamics`), ``start_position_m (3, K)``, ``start_attitude_rad (3, K)``,
    ``start_velocity (6, K)``, ``current_earth_m_s (3, K)``, ``yaw_pd.yaw_ref_rad (K,)``.
    The control is common to all runs. So is the step size: the error norm is the
    maximum over the runs. Drag sign changes are landed on only for the worst run of a
    rejected step (see the module docstring), so a run in a batch agrees with the same
    run alone to the integrator's accuracy, not bit for bit.

    Parameters
    ----------
    sample_times_s : (S,), optional
        Times at which to return every run's state; by default none (final states only).
    workers : int
        Number of processes. With more than one, the runs are split into that many
        contiguous chunks, each integrated as its own batch (its own steps) in a worker
        process; the control must then be picklable (a module-level function for a
        :class:`SampledControl`).
    progress : callable, optional
        Called with the fraction of [0, t_end_s] done after every accepted step (with
        workers: after each worker's batch, with the fraction of batches done).

    Other parameters are those of :func:`simulate`.

    Returns
    -------
    BatchSimResult
        ``stats`` are summed over the workers' batches.
    """
    samples = np.zeros(0) if sample_times_s is None else sample_times_s
    if isinstance(workers, bool) or not isinstance(workers, (int, np.integer)) or workers < 1:
        raise ValueError(f"workers: expected a whole number of processes ≥ 1, got {workers!r}")
    args = (models, control, t_end_s, start_position_m, start_attitude_rad, samples)
    options = {
        "start_velocity": start_velocity,
        "current_earth_m_s": current_earth_m_s,
        "yaw_pd": yaw_pd,
        "rtol": rtol,
        "atol": atol,
        "max_step_s": max_step_s,
        "max_steps": max_steps,
    }
    if workers > 1:
        return _batch_in_workers(int(workers), args, options, progress)
    t, p, att, q, v, u, final, final_rotation, stats = _run(
        *args, start_velocity, current_earth_m_s, yaw_pd, rtol, atol, max_step_s, max_steps,
        progress,
    )
    return BatchSimResult(
        t_s=_frozen(t),
        position_m=_frozen(p),
        attitude_rad=_frozen(att),
        quaternion=_frozen(q),
        velocity=_frozen(v),
        control=_frozen(u),
        final_position_m=_frozen(final[_P]),
        final_attitude_rad=_frozen(euler_from_rotation(final_rotation)),
        final_quaternion=_frozen(final[_Q]),
        final_velocity=_frozen(final[_V]),
        stats=stats,
    )


_MODEL_FIELD_RANKS = (
    ("mass_kg", 0),
    ("added_mass_kg", 1),
    ("inertia_kg_m2", 1),
    ("added_inertia_kg_m2", 1),
    ("drag", 1),
    ("weight_n", 0),
    ("buoyancy_n", 0),
    ("cg_m", 1),
    ("cb_m", 1),
)


def _batch_in_workers(workers: int, args, options, progress=None) -> BatchSimResult:
    """Split the runs into contiguous chunks, one batch per worker process."""
    import dataclasses
    import pickle
    from concurrent.futures import ProcessPoolExecutor

    models, control, t_end_s, p0, att0, samples = args
    columns = {
        "start_position_m": _columns(p0, "start_position_m", 3),
        "start_attitude_rad": _columns(att0, "start_attitude_rad", 3),
        "start_velocity": _columns(options["start_velocity"], "start_velocity", 6),
        "current_earth_m_s": _columns(options["current_earth_m_s"], "current_earth_m_s", 3),
    }
    yaw_pd = options["yaw_pd"]
    runs = _batch_runs(models, list(columns.values()), yaw_pd)
    try:
        pickle.dumps(control)
    except Exception as exc:  # pickle raises several types; all mean the same here
        raise ValueError(
            f"workers: the control must be picklable to go to worker processes: {exc}"
        ) from exc

    jobs = []
    for index in np.array_split(np.arange(runs), min(workers, runs)):
        lo, hi = int(index[0]), int(index[-1]) + 1
        model = dataclasses.replace(
            models,
            **{
                name: getattr(models, name)[..., lo:hi]
                for name, rank in _MODEL_FIELD_RANKS
                if getattr(models, name).ndim == rank + 1
            },
        )
        chunk = {k: (a[:, lo:hi] if a.shape[1] == runs else a) for k, a in columns.items()}
        pd = yaw_pd
        if yaw_pd is not None and yaw_pd.yaw_ref_rad.ndim == 1:
            pd = dataclasses.replace(yaw_pd, yaw_ref_rad=yaw_pd.yaw_ref_rad[lo:hi])
        chunk_options = {
            **options,
            "yaw_pd": pd,
            "start_velocity": chunk["start_velocity"],
            "current_earth_m_s": chunk["current_earth_m_s"],
        }
        chunk_args = (
            model,
            control,
            t_end_s,
            chunk["start_position_m"],
            chunk["start_attitude_rad"],
            samples,
        )
        jobs.append((chunk_args, chunk_options))
    with ProcessPoolExecutor(max_workers=len(jobs)) as pool:
        futures = [pool.submit(simulate_batch, *a, **o) for a, o in jobs]
        if progress is not None:
            from concurrent.futures import as_completed

            for done, _ in enumerate(as_completed(futures), start=1):
                progress(done / len(futures))
        parts = [fut.result() for fut in futures]

    def joined(name):
        return _frozen(np.concatenate([getattr(r, name) for r in parts], axis=-1))

    names = [f.name for f in dataclasses.fields(BatchSimResult) if f.name not in ("t_s", "stats")]
    return BatchSimResult(
        t_s=parts[0].t_s,
        stats=IntegrationStats(
            steps=sum(r.stats.steps for r in parts),
            rejected_steps=sum(r.stats.rejected_steps for r in parts),
            rhs_evaluations=sum(r.stats.rhs_evaluations for r in parts),
        ),
        **{name: joined(name) for name in names},
    )
