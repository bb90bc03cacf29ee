"""ODIN's on-board loops (the paper, Sec. 4.2 and 5): sampled PD loops on depth, roll,
pitch, yaw and (an added fix) horizontal position, tracking the reference.

The reference is the nominal flight of the uploaded schedule (``NAME.reference.csv``): in
the nominal case every error is zero and the loops add nothing. Each loop measures at its
own rate and holds its wrench until its next measurement (a zero-order hold, as an on-board
computer does); the integrator restarts at every measurement instant, so each held wrench
is integrated exactly. The loops' wrench adds to the schedule's and goes through the
thrusters' chain (allocation, each curve's range) at the measurement instant: the part the
thrusters cannot give is clipped and the time spent so is reported.

Measurements (per run; white noise drawn per instant from the run's own generator):

* depth: the pressure sensor, z + n (``noise``), and its rate ż + n (``rate_noise``);
* roll, pitch, yaw: the IMU, with yaw relative to the start (ODIN has no compass): the
  measured attitude is Rz(−δ) R, δ the run's unknown initial yaw offset. The error is the
  rotation vector of R_refᵀ R_meas in the body frame (its x, y, z components are the
  roll, pitch and yaw errors near level, and it has no Euler singularity), plus noise;
  the rates are the gyros' p, q, r + noise;
* position: a horizontal fix (USBL or DVL; ODIN has none), x, y + noise and the velocity
  over the ground + ``rate_noise``, in the earth frame.

The laws (body frame): moments K, M, N = −k_p e − k_d (ω − ω_ref) for the attitude loops;
the earth force F = −k_p e − k_d ė of depth (z) and position (x, y), turned into the body
frame with the measured attitude. Design and defaults: docs/uncertainty.md.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from odinc._numeric import SAME_INSTANT_S
from odinc._record import Record, record

#: The loops, in the order of their noise channels.
LOOP_NAMES = ("depth", "roll", "pitch", "yaw", "position")
ATTITUDE_LOOPS = ("roll", "pitch", "yaw")
#: Noise channels per update instant, per run: depth (z, ż), roll, pitch, yaw (angle,
#: rate), position (x, y, ẋ, ẏ). Drawn for every instant whatever the loops, so that a
#: run's noise depends only on the seed, the run and the instant.
NOISE_CHANNELS = 12
_CHANNEL = {"depth": 0, "roll": 2, "pitch": 4, "yaw": 6, "position": 8}
#: Instants whose noise a run draws at once.
NOISE_BLOCK = 128


@record
class Loop(Record):
    """One PD loop's gains and sensor.

    Attributes
    ----------
    kp, kd : float
        N/m and N·s/m (depth, position) or N·m/rad and N·m·s/rad (attitude).
    rate_hz : float
        Measurement (and update) rate.
    noise : float
        Sd of the measured value: m (depth, position) or rad (attitude).
    rate_noise : float
        Sd of the measured rate: m/s or rad/s.
    """

    kp: float
    kd: float
    rate_hz: float
    noise: float
    rate_noise: float


@record
class Feedback(Record):
    """The loops that are on, by name (:data:`LOOP_NAMES` order)."""

    loops: tuple[tuple[str, Loop], ...]

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(name for name, _ in self.loops)

    def update_times(self, duration_s: float) -> np.ndarray:
        """Every loop's measurement instants k / rate in [0, duration), merged, (U,)."""
        times = [np.arange(math.ceil(duration_s * loop.rate_hz - 1e-9)) / loop.rate_hz
                 for _, loop in self.loops]
        t = np.unique(np.concatenate(times)) if times else np.zeros(0)
        keep = np.concatenate([[True], np.diff(t) > SAME_INSTANT_S]) if t.size else t.astype(bool)
        return t[keep]


#: Provisional design of the loops (ODIN's gains are not published). Each loop is a
#: mass–spring–damper k_p = m ω_n², k_d = 2 ζ m ω_n on its axis's mass or inertia (added mass
#: included) with damping :data:`DESIGN_DAMPING`; ω_n is the largest that (1) asks at most
#: half the axis's thrust capacity F_max (:func:`axis_capacity`) at the design error
#: :data:`DESIGN_ERROR` (ω_n = √(F_max / (2 m e_d))), and (2) stays below a twelfth of the
#: sampling frequency 2π·rate (the hold's half-period delay then costs < 15° of phase).
DESIGN_DAMPING = 0.8
DESIGN_ERROR = {"depth": 0.5, "position": 0.5, "roll": math.radians(10.0),
                "pitch": math.radians(10.0), "yaw": math.radians(10.0)}
_AXIS = {"depth": 2, "position": 0, "roll": 3, "pitch": 4, "yaw": 5}
def axis_inertia(model, name: str) -> tuple[float, float]:
    """(with added mass, rigid only) mass or inertia the loop ``name`` acts on: heave for
    depth, the lighter horizontal axis for position, the body axis for roll/pitch/yaw."""
    m = float(model.mass_kg)
    added = np.asarray(model.added_mass_kg, dtype=float)
    inertia = np.asarray(model.inertia_kg_m2, dtype=float)
    added_j = np.asarray(model.added_inertia_kg_m2, dtype=float)
    if name == "depth":
        return m + float(added[2]), m
    if name == "position":
        return m + float(min(added[0], added[1])), m
    i = ATTITUDE_LOOPS.index(name)
    return float(inertia[i] + added_j[i]), float(inertia[i])


#: Below this share of a unit wrench along a loop's axis, the working thrusters cannot push
#: along it at all (the allocation's projection B B⁺ e of the axis e; 1 for a full rank).
UNPUSHABLE_SHARE = 1e-9
#: Singular values of the working thrusters' matrix below this fraction of the largest count
#: as zero, as ``check``'s analysis counts them (odinc.compiler.failures.capability.RANK_RTOL).
RANK_RTOL = 1e-9


def axis_capacity(layout, name: str) -> float:
    """The largest force or moment along the loop's axis (both signs) that the working
    thrusters give under the minimum-norm allocation within their curves' ranges, N or
    N·m; inf without a layout. For position, the smaller of surge's and sway's among those
    the thrusters can push along (a vehicle without sway still holds its place through
    surge as it turns: the loop's earth force goes through the allocation in the body
    frame). 0 where the working thrusters cannot push along the axis at all (for position,
    along neither): their wrenches span none of it, the pseudo-inverse's column is zero, and
    its quotients would read as no limit."""
    if layout is None:
        return math.inf
    working = ~np.asarray(layout.failed, dtype=bool)
    if not working.any():
        return 0.0
    matrix = layout.thrust_matrix[:, working]
    pinv = np.linalg.pinv(matrix, rcond=RANK_RTOL)
    reach = np.diag(matrix @ pinv)  # eᵀ B B⁺ e = |B B⁺ e|² per axis
    lo = np.array([c.thrust_min_n for c, w in zip(layout.curves, working) if w])
    hi = np.array([c.thrust_max_n for c, w in zip(layout.curves, working) if w])
    axes = [a for a in ((0, 1) if name == "position" else (_AXIS[name],))
            if float(reach[a]) >= UNPUSHABLE_SHARE]
    if not axes:
        return 0.0
    best = math.inf
    for axis in axes:
        for sign in (1.0, -1.0):
            zeta = sign * pinv[:, axis]
            with np.errstate(divide="ignore"):
                limit = np.where(zeta > 0, hi / zeta, np.where(zeta < 0, lo / zeta, np.inf))
            best = min(best, float(np.min(limit)))
    return best


def design_gains(model, name: str, rate_hz: float, layout=None) -> tuple[float, float]:
    """The provisional (k_p, k_d) of a loop (see :data:`DESIGN_DAMPING`)."""
    mass, _ = axis_inertia(model, name)
    omega = 2.0 * math.pi * rate_hz / 12.0
    capacity = axis_capacity(layout, name)
    if math.isfinite(capacity):
        omega = min(omega, math.sqrt(capacity / (2.0 * mass * DESIGN_ERROR[name])))
    return mass * omega**2, 2.0 * DESIGN_DAMPING * mass * omega


@record
class Reference(Record):
    """The reference at the loops' update instants: the nominal flight.

    Attributes
    ----------
    t_s : (U,)
    position_m : (3, U)
    rotation : (3, 3, U)
    omega_rad_s : (3, U)
        Body angular velocity.
    earth_velocity_m_s : (3, U)
        R ν, the velocity over the ground.
    """

    t_s: np.ndarray
    position_m: np.ndarray
    rotation: np.ndarray
    omega_rad_s: np.ndarray
    earth_velocity_m_s: np.ndarray


def _rotation_vector(r: np.ndarray) -> np.ndarray:
    """log(R) as a rotation vector for rotations (3, 3, K) → (3, K) (angle in [0, π])."""
    cos = np.clip((r[0, 0] + r[1, 1] + r[2, 2] - 1.0) / 2.0, -1.0, 1.0)
    angle = np.arccos(cos)
    axis = np.array([r[2, 1] - r[1, 2], r[0, 2] - r[2, 0], r[1, 0] - r[0, 1]])
    s = np.sin(angle)
    small = s < 1e-9
    factor = np.where(small, 0.5, angle / (2.0 * np.where(small, 1.0, s)))
    return axis * factor


def _quaternion_rotation(q: np.ndarray) -> np.ndarray:
    w, x, y, z = q / np.sqrt(np.sum(q * q, axis=0))
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ])


class LoopController:
    """The loops of K runs during one integration: called by the integrator at every
    segment start with the state, it updates the loops whose measurement falls there and
    returns the segment's control with the held wrench added.

    Parameters
    ----------
    feedback : Feedback
    reference : Reference
        At ``feedback.update_times(duration)``.
    yaw_offset_rad : (K,)
        Each run's initial yaw offset (what the IMU's relative yaw cannot see).
    onboard : callable
        Commanded wrenches (6, K) → (produced (6, K), saturated (K,)): the thrusters' chain.
    schedule : callable
        σ of the flown control at a time (s) → (6,) or (6, K).
    noise : callable or None
        ``noise(i)`` → (NOISE_CHANNELS, K) standard normals of update instant i, or None
        (no sensor noise).
    record : bool
        Keep every update's correction (one flight's applied control).
    """

    def __init__(self, feedback: Feedback, reference: Reference, yaw_offset_rad: np.ndarray,
                 onboard: Callable, schedule: Callable, noise: Callable | None,
                 duration_s: float, record: bool = False):
        self.feedback, self.reference = feedback, reference
        self.runs = int(np.size(yaw_offset_rad))
        d = np.asarray(yaw_offset_rad, dtype=float).reshape(-1)
        c, s = np.cos(-d), np.sin(-d)
        self._undo_offset = np.zeros((3, 3, self.runs))  # Rz(−δ)
        self._undo_offset[0, 0], self._undo_offset[0, 1] = c, -s
        self._undo_offset[1, 0], self._undo_offset[1, 1] = s, c
        self._undo_offset[2, 2] = 1.0
        self.onboard, self.schedule, self.noise = onboard, schedule, noise
        self.duration_s = float(duration_s)
        self.times = reference.t_s
        self._due = {name: set(np.round(np.arange(math.ceil(duration_s * loop.rate_hz - 1e-9))
                                        / loop.rate_hz, 9).tolist())
                     for name, loop in feedback.loops}
        self.held = {name: np.zeros((6, self.runs)) for name in feedback.names}
        self.correction = np.zeros((6, self.runs))
        self.saturated_s = np.zeros(self.runs)
        self._last: tuple[float, np.ndarray] | None = None
        self.history: list[tuple[float, np.ndarray]] | None = [] if record else None

    def _index(self, t: float) -> int | None:
        i = int(np.searchsorted(self.times, t - SAME_INSTANT_S))
        if i < self.times.size and abs(self.times[i] - t) <= SAME_INSTANT_S:
            return i
        return None

    def _update(self, i: int, y: np.ndarray) -> None:
        ref = self.reference
        t = float(self.times[i])
        rot = _quaternion_rotation(y[3:7])  # (3, 3, K)
        measured = np.einsum("ijk,jlk->ilk", self._undo_offset, rot)
        z = None if self.noise is None else self.noise(i)
        omega = y[10:13]
        earth_v = np.einsum("ijk,jk->ik", rot, y[7:10])
        due = {name for name in self.feedback.names if round(t, 9) in self._due[name]}
        attitude_error = None
        for name, loop in self.feedback.loops:
            if name not in due:
                continue
            ch = _CHANNEL[name]
            out = np.zeros((6, self.runs))
            if name in ATTITUDE_LOOPS:
                if attitude_error is None:
                    rel = np.einsum("jik,jlk->ilk", np.broadcast_to(
                        ref.rotation[:, :, i, None], (3, 3, self.runs)), measured)
                    attitude_error = _rotation_vector(rel)
                axis = ATTITUDE_LOOPS.index(name)
                e = attitude_error[axis]
                de = omega[axis] - ref.omega_rad_s[axis, i]
                if z is not None:
                    e = e + loop.noise * z[ch]
                    de = de + loop.rate_noise * z[ch + 1]
                out[3 + axis] = -loop.kp * e - loop.kd * de
            else:
                axes = (2,) if name == "depth" else (0, 1)
                f = np.zeros((3, self.runs))
                for j, a in enumerate(axes):
                    e = y[a] - ref.position_m[a, i]
                    de = earth_v[a] - ref.earth_velocity_m_s[a, i]
                    if z is not None:
                        e = e + loop.noise * z[ch + j]
                        de = de + loop.rate_noise * z[ch + len(axes) + j]
                    f[a] = -loop.kp * e - loop.kd * de
                # The vehicle turns the earth force into its body frame with what it measures.
                out[:3] = np.einsum("jik,jk->ik", measured, f)
            self.held[name] = out
        total = sum(self.held.values())
        base = np.broadcast_to(np.asarray(self.schedule(t), dtype=float).reshape(6, -1),
                               (6, self.runs))
        produced, saturated = self.onboard(base + total)
        plain, _ = self.onboard(np.ascontiguousarray(base))
        self.correction = produced - plain
        until = float(self.times[i + 1]) if i + 1 < self.times.size else self.duration_s
        self.saturated_s += np.where(saturated, until - t, 0.0)
        if self.history is not None:
            self.history.append((t, self.correction.copy()))

    def segment(self, lo: float, y: np.ndarray, sig: Callable) -> Callable:
        """The control on the segment starting at ``lo`` for the state y (13, K): the
        open-loop ``sig`` plus the held correction, (6, n) for one run, (6, n, K) else."""
        i = self._index(lo)
        if i is not None:
            self._update(i, y)
        held = self.correction
        if self.runs == 1:
            column = held[:, :1]
            return lambda t_s: sig(t_s) + column
        return lambda t_s: np.asarray(sig(t_s)).reshape(6, -1, 1) + held[:, None, :]

    def applied(self, t_s: np.ndarray) -> np.ndarray:
        """The recorded correction held at times (S,) → (6, S, K) (``record`` only)."""
        assert self.history is not None
        if not self.history:
            return np.zeros((6, np.size(t_s), self.runs))
        times = np.array([t for t, _ in self.history])
        values = np.stack([v for _, v in self.history], axis=1)  # (6, H, K)
        j = np.searchsorted(times, np.asarray(t_s) + SAME_INSTANT_S, side="right") - 1
        out = np.where((j >= 0)[None, :, None], values[:, np.clip(j, 0, None)], 0.0)
        return out


class NoiseSource:
    """``noise(i)`` → (NOISE_CHANNELS, K) standard normals of update instant i for runs
    ``first`` … ``first + runs − 1``: run r draws blocks of :data:`NOISE_BLOCK` instants
    from numpy's generator on ``SeedSequence(seed, spawn_key=(r, 1))`` (apart from the
    draws of the model, :func:`odinc.flight.montecarlo.run_rng`), so a run's noise does not
    depend on the chunks, the workers or the other runs. Instants are asked in order."""

    def __init__(self, seed: int, first: int, runs: int):
        self._gens = [np.random.default_rng(np.random.SeedSequence(int(seed), spawn_key=(first + r, 1)))
                      for r in range(runs)]
        self._start = -NOISE_BLOCK  # the first instant of the block held
        self._values = np.zeros((NOISE_BLOCK, NOISE_CHANNELS, runs))

    def __call__(self, i: int) -> np.ndarray:
        start = (i // NOISE_BLOCK) * NOISE_BLOCK
        if start < self._start:
            raise ValueError("noise: instants must be asked in order")
        while self._start < start:
            self._values = np.stack([g.standard_normal((NOISE_BLOCK, NOISE_CHANNELS))
                                     for g in self._gens], axis=2)  # (B, C, K)
            self._start += NOISE_BLOCK
        return self._values[i - start]
