"""Legs → kinematic motions → the planned trajectory (Section 3, Eq. 14).

Every motion leg is a concatenation of *flows* of constant vector fields (``body`` twists
or ``earth`` straight lines), each reparameterised by a rest-to-rest time law; poses and
velocities are in closed form where the flows commute, integrated otherwise (the design
is in docs/design/compiler.md). Shapes follow :mod:`odinc.model.kinematics`; times are
mission times in seconds.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable
from dataclasses import field

import numpy as np

from odinc._numeric import sorted_unique, wrap_angle
from odinc._record import Record, record
from odinc.model.kinematics import (
    cross,
    euler_from_rotation,
    quaternion_to_rotation,
    rotation_to_quaternion,
    se3_exp,
)

PROFILES = ("cubic", "quintic")


def time_law(profile: str, u: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Rest-to-rest time laws s(u) on u = t/T ∈ [0, 1] and their u-derivatives.

    ``cubic``: s = 3u² − 2u³ (the paper's τ(t) = t²(45 − t)/2700 for L = 5 m, T = 30 s);
    ``quintic``: s = 10u³ − 15u⁴ + 6u⁵ (also at rest in acceleration at both ends).

    Parameters
    ----------
    profile : {"cubic", "quintic"}
    u : (N,)

    Returns
    -------
    s, ds_du, d2s_du2 : (N,) each
    """
    u = np.asarray(u, dtype=float)
    if profile == "cubic":
        return u * u * (3.0 - 2.0 * u), 6.0 * u * (1.0 - u), 6.0 - 12.0 * u
    if profile == "quintic":
        u2 = u * u
        return (
            u2 * u * (10.0 - 15.0 * u + 6.0 * u2),
            30.0 * u2 * (1.0 - 2.0 * u + u2),
            60.0 * u * (1.0 - 3.0 * u + 2.0 * u2),
        )
    raise ValueError(f"unknown time law {profile!r}; known: {', '.join(PROFILES)}")


@record
class Flow(Record):
    """One reparameterised kinematic motion inside a leg.

    Attributes
    ----------
    t0_s, duration_s : float
        Mission time of its start and its length.
    profile : str
        Time law.
    vector : (6,)
        The vector field for unit parameter: a body twist ξ (``frame == "body"``), or the
        earth-frame displacement Δ in its first three entries (``frame == "earth"``).
    frame : {"body", "earth"}
    path : tuple
        Where the flow comes from in the mission file.
    track : int
        The drive this flow belongs to (spec 4.2: a ``parallel`` member has its own drive):
        flows of one track follow each other in time and never overlap. A primitive leg
        has one track; each member of a ``parallel`` its own.
    """

    t0_s: float
    duration_s: float
    profile: str
    vector: np.ndarray
    frame: str
    path: tuple
    track: int = 0

    @property
    def t1_s(self) -> float:
        return self.t0_s + self.duration_s

    def parameter(self, t_s: np.ndarray):
        """s, ṡ, s̈ at mission times; s̈ and ṡ are 0 outside the flow, s is held at 0 or 1.

        Returns
        -------
        s, s_dot, s_ddot : (N,) each
        """
        u_raw = (np.asarray(t_s, dtype=float) - self.t0_s) / self.duration_s
        u = np.clip(u_raw, 0.0, 1.0)
        s, ds, dds = time_law(self.profile, u)
        inside = (u_raw >= 0.0) & (u_raw <= 1.0)
        return s, np.where(inside, ds / self.duration_s, 0.0), np.where(
            inside, dds / self.duration_s**2, 0.0
        )


@record
class PlannedLeg(Record):
    """A top-level leg with its start pose and flows; evaluates the planned motion.

    Attributes
    ----------
    index : int
        Position in the mission's flattened leg list.
    path : tuple
        Field path of the leg in the mission file (``("legs", 2)``).
    kind : str
        The mission leg kind (``translate``, ..., ``parallel``).
    label : str
        The leg's ``name`` or a description.
    t0_s, duration_s : float
    start_rotation : (3, 3)
    start_position_m : (3,)
    flows : tuple of Flow
    settle_rotation : (3, 3) or None
        Target attitude of a ``settle`` leg: its control is the hold wrench there.
    """

    index: int
    path: tuple
    kind: str
    label: str
    t0_s: float
    duration_s: float
    start_rotation: np.ndarray
    start_position_m: np.ndarray
    flows: tuple
    settle_rotation: np.ndarray | None = None
    _numeric: Callable[[np.ndarray], np.ndarray] | None = field(default=None, repr=False)

    @property
    def t1_s(self) -> float:
        return self.t0_s + self.duration_s

    @property
    def closed_form(self) -> bool:
        """True when the pose is evaluated in closed form (no numeric integration)."""
        return self._numeric is None

    def state(self, t_s: np.ndarray):
        """Planned pose, body velocity and body acceleration at mission times.

        Parameters
        ----------
        t_s : (N,)
            Times inside [t0_s, t1_s] (clipped to it).

        Returns
        -------
        rotation : (3, 3, N)
        position_m : (3, N)
        velocity : (6, N)
        acceleration : (6, N)
        """
        t = np.clip(np.atleast_1d(np.asarray(t_s, dtype=float)), self.t0_s, self.t1_s)
        n = t.size
        if not self.flows:
            rot = np.repeat(self.start_rotation[:, :, None], n, axis=2)
            pos = np.repeat(self.start_position_m[:, None], n, axis=1)
            return rot, pos, np.zeros((6, n)), np.zeros((6, n))
        params = [f.parameter(t) for f in self.flows]
        if self._numeric is None:
            body = np.zeros((6, n))
            body_vel = np.zeros((6, n))
            body_acc = np.zeros((6, n))
            earth = np.zeros((3, n))
            earth_vel = np.zeros((3, n))
            earth_acc = np.zeros((3, n))
            for f, (s, sd, sdd) in zip(self.flows, params):
                if f.frame == "body":
                    body += f.vector[:, None] * s
                    body_vel += f.vector[:, None] * sd
                    body_acc += f.vector[:, None] * sdd
                else:
                    earth += f.vector[:3, None] * s
                    earth_vel += f.vector[:3, None] * sd
                    earth_acc += f.vector[:3, None] * sdd
            # Closed form (see closed_form): the body flows commute and earth flows only
            # occur without rotation, so g = g0 · exp(Σ s_k ξ_k) + Σ s_j Δ_j.
            if np.any(body[3:]):
                rel_rot, rel_pos = se3_exp(body)
                rot = np.einsum("ij,jkn->ikn", self.start_rotation, rel_rot)
            else:  # pure translation: no rotation to evaluate
                rel_pos = body[:3]
                rot = np.repeat(self.start_rotation[:, :, None], n, axis=2)
            pos = self.start_position_m[:, None] + self.start_rotation @ rel_pos + earth
            r0t = self.start_rotation.T
            vel = body_vel + np.concatenate([r0t @ earth_vel, np.zeros((3, n))])
            acc = body_acc + np.concatenate([r0t @ earth_acc, np.zeros((3, n))])
            return rot, pos, vel, acc
        y = self._numeric(t)  # (7, N): position, quaternion
        pos = y[:3]
        q = y[3:] / np.linalg.norm(y[3:], axis=0)
        rot = quaternion_to_rotation(q)
        vel, acc = _velocity_from_flows(self.flows, params, rot, n)
        return rot, pos, vel, acc

    def end_pose(self) -> tuple[np.ndarray, np.ndarray]:
        """(rotation (3, 3), position (3,)) at the end of the leg; a ``settle`` ends exactly
        at its target attitude (not at the flow's end, which equals it up to rounding)."""
        if not self.flows:  # at rest: the start pose (state's, without evaluating it)
            rot, pos = self.start_rotation[:, :, None].copy(), self.start_position_m[:, None].copy()
        else:
            rot, pos, _, _ = self.state(np.array([self.t1_s]))
        if self.settle_rotation is not None:
            return self.settle_rotation, pos[:, 0]
        return rot[:, :, 0], pos[:, 0]

    def drive_unit(self, flow_index: int) -> np.ndarray | None:
        """V̂ (6,) of a body-frame flow, the same at every instant; None for an earth-frame
        flow, whose body direction turns with the attitude (:meth:`drive_direction`)."""
        f = self.flows[flow_index]
        return f.vector / np.linalg.norm(f.vector) if f.frame == "body" else None

    def drive_direction(self, flow_index: int, rotation: np.ndarray) -> np.ndarray:
        """Unit 6-vector V̂ of a flow's body-velocity direction (spec Section 4.2).

        Parameters
        ----------
        rotation : (3, 3, N)
            Planned attitude (used by earth-frame flows, whose body direction turns).

        Returns
        -------
        (6, N)
        """
        n = rotation.shape[-1]
        unit = self.drive_unit(flow_index)
        if unit is not None:
            return np.repeat(unit[:, None], n, axis=1)
        earth_unit = self.earth_unit(flow_index)
        assert earth_unit is not None
        return np.concatenate([in_body_frame(rotation, earth_unit), np.zeros((3, n))])

    def earth_unit(self, flow_index: int) -> np.ndarray | None:
        """Δ̂ (3,), the earth-frame direction of an earth-frame flow (its V̂ at attitude R is
        (Rᵀ Δ̂, 0), :func:`in_body_frame`); None for a body-frame flow (:meth:`drive_unit`)."""
        f = self.flows[flow_index]
        return None if f.frame == "body" else f.vector[:3] / np.linalg.norm(f.vector[:3])


def in_body_frame(rotation: np.ndarray, earth_vector: np.ndarray) -> np.ndarray:
    """Rᵀ a at each attitude: rotation (3, 3, N), earth_vector (3,) → (3, N)."""
    return np.einsum("jin,j->in", rotation, earth_vector)


def _velocity_from_flows(flows, params, rot: np.ndarray, n: int):
    """Body velocity and acceleration of summed flows given the attitude, (6, N) each.

    An earth-frame flow has body velocity Rᵀ ṡ Δ and body acceleration
    Rᵀ s̈ Δ − Ω × (Rᵀ ṡ Δ), since d(Rᵀ)/dt = −Ω̂ Rᵀ.
    """
    vel = np.zeros((6, n))
    acc = np.zeros((6, n))
    for f, (_, sd, sdd) in zip(flows, params):
        if f.frame == "body":
            vel += f.vector[:, None] * sd
            acc += f.vector[:, None] * sdd
    omega = vel[3:].copy()
    for f, (_, sd, sdd) in zip(flows, params):
        if f.frame == "earth":
            d_body = np.einsum("jin,j->in", rot, f.vector[:3])
            vel[:3] += d_body * sd
            acc[:3] += d_body * sdd - cross(omega, d_body * sd)
    return vel, acc


def _commute(a: np.ndarray, b: np.ndarray) -> bool:
    """True when the Lie bracket of body twists a, b vanishes (their flows commute)."""
    wa, va, wb, vb = a[3:], a[:3], b[3:], b[:3]
    scale = max(float(np.linalg.norm(a)), float(np.linalg.norm(b)), 1.0)
    tol = 1e-12 * scale * scale
    return bool(
        np.linalg.norm(np.cross(wa, wb)) <= tol
        and np.linalg.norm(np.cross(wa, vb) - np.cross(wb, va)) <= tol
    )


def closed_form(flows) -> bool:
    body = [f.vector for f in flows if f.frame == "body"]
    rotates = any(np.linalg.norm(v[3:]) > 0.0 for v in body)
    has_earth = any(f.frame == "earth" for f in flows)
    if has_earth and rotates:
        return False
    if not rotates:  # translations commute: every bracket is exactly zero
        return True
    # Identical twists commute (their bracket is exactly zero): each distinct one once, so
    # that a parallel of thousands of repeated legs is not checked pair by pair (issue #13).
    distinct = list({v.tobytes(): v for v in body}.values())
    return all(_commute(a, b) for i, a in enumerate(distinct) for b in distinct[i + 1:])


def integrate_kinematics(flows, r0: np.ndarray, p0: np.ndarray, t0: float, t1: float):
    """Integrate ḃ = R ν, q̇ = ½ q ⊗ (0, Ω) through the flows; returns t → (7, N)."""
    from scipy.integrate import solve_ivp

    def rhs(t, y):
        tt = np.array([t])
        params = [f.parameter(tt) for f in flows]
        q = y[3:] / np.linalg.norm(y[3:])
        rot = quaternion_to_rotation(q)[:, :, None]
        vel, _ = _velocity_from_flows(flows, params, rot, 1)
        nu, om = vel[:3, 0], vel[3:, 0]
        w, x, yq, z = q
        qdot = 0.5 * np.array(
            [
                -x * om[0] - yq * om[1] - z * om[2],
                w * om[0] + yq * om[2] - z * om[1],
                w * om[1] + z * om[0] - x * om[2],
                w * om[2] + x * om[1] - yq * om[0],
            ]
        )
        return np.concatenate([rot[:, :, 0] @ nu, qdot])

    # Restart at every flow boundary: the accelerations jump there.
    cuts = sorted({t0, t1, *(f.t0_s for f in flows), *(f.t1_s for f in flows)})
    pieces = []
    y = np.concatenate([p0, rotation_to_quaternion(r0)])
    for a, b in itertools.pairwise(cuts):
        if b - a <= 0.0:
            continue
        sol = solve_ivp(rhs, (a, b), y, method="DOP853", rtol=1e-12, atol=1e-12, dense_output=True)
        if not sol.success:
            raise RuntimeError(f"kinematic integration failed on [{a}, {b}] s: {sol.message}")
        pieces.append((a, b, sol.sol))
        y = sol.y[:, -1]

    return _Pieces(np.array([p[0] for p in pieces]), tuple(p[2] for p in pieces))


class _Pieces:
    """t → (7, N) of :func:`integrate_kinematics`: each piece's dense output from its start
    on. A module-level class, not a closure, so that a plan holding it pickles: the shooting
    fit's jobs carry the plan to ``--workers`` processes."""

    __slots__ = ("solutions", "starts_s")

    def __init__(self, starts_s: np.ndarray, solutions: tuple) -> None:
        self.starts_s, self.solutions = starts_s, solutions

    def __call__(self, t: np.ndarray) -> np.ndarray:
        idx = np.clip(np.searchsorted(self.starts_s, t, side="right") - 1, 0,
                      len(self.solutions) - 1)
        out = np.empty((7, t.size))
        for k in sorted_unique(idx):
            sel = idx == k
            out[:, sel] = self.solutions[k](t[sel])
        return out

    def __getstate__(self) -> tuple:
        return self.starts_s, self.solutions

    def __setstate__(self, state: tuple) -> None:
        self.starts_s, self.solutions = state


# --- from mission legs to planned legs ------------------------------------------------------
@record
class Plan(Record):
    """The planned trajectory: top-level legs in time order.

    Attributes
    ----------
    legs : tuple of PlannedLeg
    duration_s : float
        Σ T of the legs (without the schedule's ramps).
    """

    legs: tuple
    duration_s: float

    def start_pose(self, yaw_offset_rad: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
        """Where the plan starts: position (3,) m and roll, pitch, yaw (3,) rad, the yaw
        turned by ``yaw_offset_rad`` about the earth vertical (Rz(δ) Rz(ψ) Ry(θ) Rx(φ) =
        Rz(ψ + δ) ...; a Monte Carlo run's start, odinc.flight.fly.start_pose)."""
        first = self.legs[0]
        attitude = euler_from_rotation(first.start_rotation)
        attitude[2] = wrap_angle(attitude[2] + yaw_offset_rad)
        return np.array(first.start_position_m, dtype=float), attitude

    def sample(self, t_s: np.ndarray):
        """Pose η (6, N) with Euler angles in radians, body velocity and acceleration (6, N)."""
        t = np.asarray(t_s, dtype=float)
        eta = np.empty((6, t.size))
        vel = np.empty((6, t.size))
        acc = np.empty((6, t.size))
        ends = np.array([leg.t1_s for leg in self.legs])
        idx = np.minimum(np.searchsorted(ends, t, side="left"), len(self.legs) - 1)
        # Each leg's samples in their given order (a stable sort by leg): a mask per leg
        # (idx == k) cost legs × samples, 5 s for 12 000 legs sampled 56 000 times.
        order = np.argsort(idx, kind="stable")
        legs = sorted_unique(idx)
        bounds = np.searchsorted(idx[order], legs, side="left").tolist() + [t.size]
        for k, lo, hi in zip(legs.tolist(), bounds[:-1], bounds[1:]):
            sel = order[lo:hi]
            rot, pos, v, a = self.legs[k].state(t[sel])
            eta[:3, sel] = pos
            eta[3:, sel] = euler_from_rotation(rot)
            vel[:, sel] = v
            acc[:, sel] = a
        return eta, vel, acc
