"""Open-loop controls σ(t) for the simulator, and ODIN's yaw PD loop (Sec. 4.2).

:class:`PiecewiseLinearControl` is the upload schedule (Eq. 18, spec 6.1),
:class:`SampledControl` a function such as the continuous Eq. 15 control; both give the
integrator their restart times and one-sided values on each segment.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import field
from typing import Protocol

import numpy as np

from odinc._numeric import frozen, sorted_unique
from odinc._record import Record, record

SegmentWrench = Callable[[np.ndarray], np.ndarray]
"""σ on one integration segment: times (n,) → wrench (6, n), one-sided at the ends."""


class Control(Protocol):
    """What :func:`odinc.integrate.kernel.simulate` needs of an open-loop control σ(t).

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


@record
class PiecewiseLinearControl(Record):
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
        t = frozen(self.t_s, (None,), name="t_s", finite=True)
        w = frozen(self.wrench_n, (6, t.size), name="wrench_n", finite=True)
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


@record
class _AffineWrench(Record):
    value: np.ndarray  # (6, 1) at t = lo
    slope: np.ndarray  # (6, 1)
    lo_s: float

    def __call__(self, t_s: np.ndarray) -> np.ndarray:
        return self.value + self.slope * (np.asarray(t_s, dtype=float) - self.lo_s)


@record
class SampledControl(Record):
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
        r = sorted_unique(frozen(self.restart_times_s, (None,), name="restart_times_s", finite=True))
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


@record
class YawPD(Record):
    """ODIN's on-board yaw loop "holding the initial yaw" (the paper, Sec. 4.2):
    a body yaw moment N = −k_p (ψ − ψ_ref) − k_d r added to the open-loop control.

    The derivative term uses the body yaw rate r in place of ψ̇ =
    (q sin φ + r cos φ)/cos θ (equal at level attitude; ODIN's gyro measures r).
    The yaw error is wrapped to [−π, π). Beyond :data:`YAW_PD_FULL_PITCH_DEG` of pitch the
    proportional term fades smoothly with the horizontal length |cos θ| of the body x axis
    (:func:`yaw_pd_moment`), to nothing at ±90°: there the yaw angle is undefined and jumps
    by π when the vertical is crossed. And within 10° of a half turn the proportional term
    fades smoothly to nothing at ±π,
    where the wrapped error changes sign: a vehicle sitting there (pitched over the
    vertical in its plane) made the moment chatter and the integration stiff for minutes
    (issue #13). Below 60° of pitch and 170° of yaw error the loop is exactly the above.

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

    def moment(self, yaw_rad: np.ndarray, yaw_rate_rad_s: np.ndarray,
               horizontal: np.ndarray | float = 1.0) -> np.ndarray:
        """N (N·m) for yaw ψ, body yaw rate r and |cos θ| (``horizontal``), arrays of one
        shape (…)."""
        return yaw_pd_moment(self.kp_n_m_per_rad, self.kd_n_m_s_per_rad, self.yaw_ref_rad,
                             yaw_rad, yaw_rate_rad_s, horizontal)


#: Pitch up to which the yaw PD pulls with its full proportional gain, degrees (see YawPD).
YAW_PD_FULL_PITCH_DEG = 60.0
_FULL_GAIN_HORIZONTAL = math.cos(math.radians(YAW_PD_FULL_PITCH_DEG))
#: Within this of a half turn the proportional term fades to nothing at ±π (see YawPD), rad.
_WRAP_FADE_RAD = math.radians(10.0)

#: The step the yaw PD's gains must leave the integrator free to take, s: ODIN's control
#: period (the schedules' default 10 Hz). See :func:`yaw_pd_gain_ceilings`.
YAW_PD_STEP_S = 0.1
#: |h λ| within which DOP853 (:mod:`odinc.integrate.dop853`) is stable for a real or an imaginary
#: λ: its stability function R(z) = 1 + z bᵀ (I − z A)⁻¹ 1, computed from the tableau,
#: has |R| ≤ 1 on the negative real axis to z = −6.39 and on the imaginary axis to 5.96i.
DOP853_STABILITY_LIMIT = 5.9


def yaw_pd_gain_ceilings(yaw_inertia_kg_m2: float) -> tuple[float, float]:
    """The largest yaw PD gains (k_p in N·m/rad, k_d in N·m·s/rad) for a vehicle of yaw
    inertia J (kg·m²): below them the integration stays stable at the control period.

    Linearised about the reference, the closed yaw loop is J ψ̈ + k_d ψ̇ + k_p ψ = 0 (the
    PD's own terms; the hull's damping only slows it), with eigenvalues
    λ = (−k_d ± √(k_d² − 4 J k_p)) / (2 J). When they are real the fast one has
    |λ| ≤ k_d / J; when they are complex, |λ| = √(k_p / J). An explicit method of step h is
    stable only while h |λ| stays inside its stability region (|h λ| ≤ ρ =
    :data:`DOP853_STABILITY_LIMIT` for DOP853, on both axes), so the integrator is stable at
    the step h = :data:`YAW_PD_STEP_S` (ODIN's 10 Hz control period) when

        k_d ≤ ρ J / h        and        k_p ≤ J (ρ / h)².

    Stiffer gains leave the integrator two choices: steps short enough to follow a loop
    faster than anything the vehicle's own dynamics need (an adaptive method takes them:
    one flight of 30 s with k_d = 10⁵ took 89 301 steps, a Monte Carlo at 89° pitch never
    ended), or instability (an overflow). They are also no loop a controller sampling at
    10 Hz can realise: its derivative term is stable only while h k_d / J < 2. For ODIN
    (J = I_zz = 5.72 kg·m², Table 1) the ceilings are k_d ≤ 337 N·m·s/rad and
    k_p ≤ 19 900 N·m/rad; at that k_p, a 0.2° yaw error already asks for the 66 N·m its
    horizontal thrusters can give, so no useful gain is refused.

    Parameters
    ----------
    yaw_inertia_kg_m2 : float
        J, the yaw inertia, kg·m² (the rigid body's: added inertia only lowers |λ|).
    """
    rate = DOP853_STABILITY_LIMIT / YAW_PD_STEP_S
    return yaw_inertia_kg_m2 * rate * rate, yaw_inertia_kg_m2 * rate


def _smooth_fade(x):
    """0 at x ≤ 0, 1 at x ≥ 1, the quintic smootherstep 6x⁵ − 15x⁴ + 10x³ between: its first
    two derivatives vanish at both ends, so a fade by it adds no kink to the right-hand
    side (a kink costs the adaptive integrator rejected steps each time a run crosses it)."""
    if isinstance(x, float):
        x = min(max(x, 0.0), 1.0)
        return x * x * x * (10.0 + x * (6.0 * x - 15.0))
    x = np.clip(x, 0.0, 1.0)
    return x * x * x * (10.0 + x * (6.0 * x - 15.0))


def yaw_pd_moment(kp, kd, yaw_ref, yaw, yaw_rate, horizontal=1.0):
    """−k_p f g wrap(ψ − ψ_ref) − k_d r, for floats or arrays (``%`` is numpy's remainder on
    arrays and has the same sign rule on floats: the error lands in [−π, π)). Not
    :func:`odinc._numeric.wrap_angle`, which makes an array of a float: the single-run
    right-hand side calls this on floats at every evaluation.

    f = S(cos² θ / cos² 60°) with ``horizontal`` = |cos θ| = the horizontal length of the
    body x axis, and g = S((π − |e|) / 10°), S the smootherstep (:func:`_smooth_fade`): 1
    below 60° of pitch and 170° of error (see YawPD). f vanishes like cos⁶ θ at the
    vertical, where ψ itself is undefined (its derivatives grow like 1/cos θ), so that the
    moment stays smooth through it; a linear fade (f = |cos θ| / cos 60°) left its second
    derivative unbounded there, and a Monte Carlo at 89° pitch took 15 times the steps of
    one without the loop (issue #25)."""
    error = (yaw - yaw_ref + math.pi) % (2.0 * math.pi) - math.pi
    if isinstance(horizontal, float) and isinstance(error, float):
        size = abs(error)
        if size > math.pi - _WRAP_FADE_RAD:
            error *= _smooth_fade((math.pi - size) / _WRAP_FADE_RAD)
        if horizontal < _FULL_GAIN_HORIZONTAL:
            error *= _smooth_fade((horizontal / _FULL_GAIN_HORIZONTAL) ** 2)
    else:
        error = error * (_smooth_fade((np.asarray(horizontal) / _FULL_GAIN_HORIZONTAL) ** 2)
                         * _smooth_fade((math.pi - np.abs(error)) / _WRAP_FADE_RAD))
    return -kp * error - kd * yaw_rate



@record
class PerRunPiecewiseLinearControl(Record):
    """K upload schedules at once, one per run of a batch: run k's σ is linear between its
    knots ``t_s[k, :n_k]`` and zero outside them (as :class:`PiecewiseLinearControl`).

    Attributes
    ----------
    t_s : (K, N)
        Knot times of each run, strictly increasing over its first n_k entries, s. Runs
        with fewer knots are padded at the end with ``inf``.
    wrench_n : (6, K, N)
        σ at the knots, N and N·m (padding entries are ignored).

    The restart times are the union of every run's knots, so no step of any run straddles
    a knot of its own schedule.
    """

    t_s: np.ndarray
    wrench_n: np.ndarray

    def __post_init__(self) -> None:
        t = np.array(self.t_s, dtype=float)
        w = np.array(self.wrench_n, dtype=float)
        if t.ndim != 2 or t.shape[1] < 1 or w.shape != (6, *t.shape):
            raise ValueError(f"t_s (K, N) and wrench_n (6, K, N) expected, got {t.shape}, {w.shape}")
        finite = np.isfinite(t)
        if np.any(finite[:, 1:] & ~finite[:, :-1]) or not np.all(finite[:, 0]):
            raise ValueError("t_s: each run's knots are finite, then only inf padding")
        with np.errstate(invalid="ignore"):
            gaps = np.diff(t, axis=1)
        if np.any((gaps <= 0.0) & finite[:, 1:]):
            raise ValueError("t_s: each run's knot times must increase strictly")
        w = np.where(finite[None], w, 0.0)
        if not np.all(np.isfinite(w)):
            raise ValueError("wrench_n: every value must be finite")
        t.setflags(write=False)
        w.setflags(write=False)
        object.__setattr__(self, "t_s", t)
        object.__setattr__(self, "wrench_n", w)

    @classmethod
    def from_knots(cls, knots) -> PerRunPiecewiseLinearControl:
        """From one ``(t_s (N_k,), wrench_n (6, N_k))`` schedule per run, padded with inf."""
        n = max(t.size for t, _ in knots)
        tt = np.full((len(knots), n), np.inf)
        ww = np.zeros((6, len(knots), n))
        for j, (t, w) in enumerate(knots):
            tt[j, : t.size] = t
            ww[:, j, : t.size] = w
        return cls(tt, ww)

    @property
    def runs(self) -> int:
        return self.t_s.shape[0]

    @property
    def restart_times_s(self) -> np.ndarray:
        """Every knot of every run, sorted, (J,)."""
        t = self.t_s[np.isfinite(self.t_s)]
        return sorted_unique(t)

    def wrench(self, t_s: np.ndarray) -> np.ndarray:
        """σ of every run at times (M,) → (6, M, K)."""
        t = np.atleast_1d(np.asarray(t_s, dtype=float))
        out = np.empty((6, t.size, self.runs))
        for k in range(self.runs):
            n = int(np.sum(np.isfinite(self.t_s[k])))
            for i in range(6):
                out[i, :, k] = np.interp(t, self.t_s[k, :n], self.wrench_n[i, k, :n],
                                         left=0.0, right=0.0)
        return out

    def on_segment(self, lo_s: float, hi_s: float) -> SegmentWrench:
        """σ of every run on [lo, hi] (no knot of any run inside) as the affine function
        a + b (t − lo), (6, M, K) at times (M,)."""
        t, w = self.t_s, self.wrench_n
        runs = np.arange(self.runs)
        j = np.sum(t <= 0.5 * (lo_s + hi_s), axis=1) - 1  # (K,): the knot interval
        inside = (j >= 0) & (j + 1 < t.shape[1])
        inside[inside] &= np.isfinite(t[runs[inside], j[inside] + 1])
        jj = np.clip(j, 0, t.shape[1] - 2) if t.shape[1] > 1 else np.zeros_like(j)
        value = np.zeros((6, self.runs))
        slope = np.zeros((6, self.runs))
        if t.shape[1] > 1 and np.any(inside):
            r, a = runs[inside], jj[inside]
            dt = t[r, a + 1] - t[r, a]
            slope[:, inside] = (w[:, r, a + 1] - w[:, r, a]) / dt
            value[:, inside] = w[:, r, a] + slope[:, inside] * (lo_s - t[r, a])
        return _PerRunAffineWrench(value[:, None, :], slope[:, None, :], lo_s)


@record
class _PerRunAffineWrench(Record):
    value: np.ndarray  # (6, 1, K) at t = lo
    slope: np.ndarray  # (6, 1, K)
    lo_s: float

    def __call__(self, t_s: np.ndarray) -> np.ndarray:
        dt = np.asarray(t_s, dtype=float) - self.lo_s
        return self.value + self.slope * dt[None, :, None]
