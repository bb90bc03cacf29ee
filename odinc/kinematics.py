"""Rotations and rigid-body flows on SE(3).

Frames (stated once for the whole package; spec Section 1):

* Earth frame: x, y horizontal, z **down**, origin on the free surface.
* Body frame: origin at the centre of gravity, x fore, y starboard, z down.
* Attitude (φ, θ, ψ) is roll-pitch-yaw; ``R = Rz(ψ) · Ry(θ) · Rx(φ)`` maps body vectors
  to the earth frame (Eq. 1–3 of the paper: ḃ = R ν, Ṙ = R Ω̂).
* A body twist ξ = (ν, Ω) ∈ R⁶ stacks linear (m/s) and angular (rad/s) body velocity.

Shapes: component axis first, time (or sample) axis last: a stack of rotations is
``(3, 3, N)``, positions ``(3, N)``, twists ``(6, N)``. Functions that take a single
value accept ``(3,)`` / ``(3, 3)`` and return the same.
"""

from __future__ import annotations

import numpy as np

# Below this rotation angle (rad) the closed forms of the SE(3) exponential lose digits to
# cancellation; the Taylor series to the second order is exact to double precision there.
_SMALL_ANGLE_RAD = 1e-4


def skew(w: np.ndarray) -> np.ndarray:
    """Return the cross-product matrix ŵ with ŵ z = w × z.

    Parameters
    ----------
    w : (3,) or (3, N)

    Returns
    -------
    (3, 3) or (3, 3, N)
    """
    w = np.asarray(w, dtype=float)
    z = np.zeros_like(w[0])
    return np.array([[z, -w[2], w[1]], [w[2], z, -w[0]], [-w[1], w[0], z]])


def rotation_from_euler(attitude_rad: np.ndarray) -> np.ndarray:
    """R = Rz(ψ) Ry(θ) Rx(φ) from roll, pitch, yaw.

    Parameters
    ----------
    attitude_rad : (3,) or (3, N)
        (φ, θ, ψ) in radians.

    Returns
    -------
    (3, 3) or (3, 3, N)
        Body-to-earth rotation.
    """
    phi, theta, psi = np.asarray(attitude_rad, dtype=float)
    cf, sf = np.cos(phi), np.sin(phi)
    ct, st = np.cos(theta), np.sin(theta)
    cp, sp = np.cos(psi), np.sin(psi)
    return np.array(
        [
            [cp * ct, cp * st * sf - sp * cf, cp * st * cf + sp * sf],
            [sp * ct, sp * st * sf + cp * cf, sp * st * cf - cp * sf],
            [-st, ct * sf, ct * cf],
        ]
    )


def euler_from_rotation(rotation: np.ndarray) -> np.ndarray:
    """Roll, pitch, yaw (rad) of R = Rz(ψ) Ry(θ) Rx(φ); θ ∈ [−π/2, π/2], φ, ψ ∈ (−π, π].

    Parameters
    ----------
    rotation : (3, 3) or (3, 3, N)

    Returns
    -------
    (3,) or (3, N)
    """
    r = np.asarray(rotation, dtype=float)
    theta = -np.arcsin(np.clip(r[2, 0], -1.0, 1.0))
    phi = np.arctan2(r[2, 1], r[2, 2])
    psi = np.arctan2(r[1, 0], r[0, 0])
    return np.array([phi, theta, psi])


def rotation_exp(rotation_vector: np.ndarray) -> np.ndarray:
    """Rodrigues' formula: exp(ŵ) for a rotation vector w (rad).

    Parameters
    ----------
    rotation_vector : (3,) or (3, N)

    Returns
    -------
    (3, 3) or (3, 3, N)
    """
    w = np.asarray(rotation_vector, dtype=float)
    a, b, _ = _exp_coefficients(np.linalg.norm(w, axis=0))
    k = skew(w)
    k2 = np.einsum("ij...,jk...->ik...", k, k)
    eye = np.eye(3) if w.ndim == 1 else np.eye(3)[:, :, None]
    return eye + a * k + b * k2


def rotation_log(rotation: np.ndarray) -> np.ndarray:
    """Rotation vector w (rad, |w| ≤ π) with exp(ŵ) = R, for a single rotation.

    Parameters
    ----------
    rotation : (3, 3)

    Returns
    -------
    (3,)
    """
    r = np.asarray(rotation, dtype=float)
    cos_angle = np.clip((np.trace(r) - 1.0) / 2.0, -1.0, 1.0)
    angle = float(np.arccos(cos_angle))
    vee = np.array([r[2, 1] - r[1, 2], r[0, 2] - r[2, 0], r[1, 0] - r[0, 1]])
    if angle < _SMALL_ANGLE_RAD:
        return vee / 2.0 * (1.0 + angle**2 / 6.0)
    if np.pi - angle < 1e-6:
        # Near a half turn the antisymmetric part vanishes; take the axis from R + I.
        m = (r + np.eye(3)) / 2.0
        axis = m[:, int(np.argmax(np.diag(m)))]
        axis = axis / np.linalg.norm(axis)
        if np.dot(axis, vee) < 0.0:
            axis = -axis
        return axis * angle
    return vee * angle / (2.0 * np.sin(angle))


def _exp_coefficients(angle: np.ndarray):
    """Coefficients A = sin θ/θ, B = (1 − cos θ)/θ², C = (θ − sin θ)/θ³ of exp on SE(3)."""
    angle = np.asarray(angle, dtype=float)
    small = angle < _SMALL_ANGLE_RAD
    safe = np.where(small, 1.0, angle)
    a = np.where(small, 1.0 - angle**2 / 6.0, np.sin(safe) / safe)
    b = np.where(small, 0.5 - angle**2 / 24.0, (1.0 - np.cos(safe)) / safe**2)
    c = np.where(small, 1.0 / 6.0 - angle**2 / 120.0, (safe - np.sin(safe)) / safe**3)
    return a, b, c


def twist_exp(twist: np.ndarray, s: np.ndarray):
    """Flow of the constant body vector field ξ for parameter s: exp(s ξ̂) ∈ SE(3).

    The decoupling vector fields of a fully-actuated vehicle include every constant body
    twist; their flows are the kinematic motions concatenated in Eq. 14.

    Parameters
    ----------
    twist : (6,)
        ξ = (ν, Ω) for unit parameter: metres and radians.
    s : (N,)
        Flow parameter.

    Returns
    -------
    rotation : (3, 3, N)
        Relative rotation exp(s Ω̂).
    translation : (3, N)
        Relative translation V(sΩ) s ν, in the frame at s = 0.
    """
    twist = np.asarray(twist, dtype=float)
    s = np.atleast_1d(np.asarray(s, dtype=float))
    w = twist[3:, None] * s
    v = twist[:3, None] * s
    angle = np.linalg.norm(w, axis=0)
    _, b, c = _exp_coefficients(angle)
    kv = np.cross(w, v, axis=0)
    kkv = np.cross(w, kv, axis=0)
    translation = v + b * kv + c * kkv
    rotation = rotation_exp(w)
    return rotation, translation
