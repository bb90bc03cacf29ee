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

    Examples
    --------
    >>> w, z = np.array([1.0, 2.0, 3.0]), np.array([0.5, -1.0, 2.0])
    >>> print(skew(w) @ z, np.cross(w, z))
    [ 7.  -0.5 -2. ] [ 7.  -0.5 -2. ]
    """
    w = np.asarray(w, dtype=float)
    z = np.zeros_like(w[0])
    return np.array([[z, -w[2], w[1]], [w[2], z, -w[0]], [-w[1], w[0], z]])


def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a × b along the first axis: (3, ...) × (3, ...) → (3, ...), with broadcasting.

    Written out because ``np.cross(..., axis=0)`` moves axes and costs several times more
    on the small arrays of a compile.

    Examples
    --------
    >>> print(cross(np.array([1.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.0])))
    [0. 0. 1.]
    """
    return np.array(
        [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
    )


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

    Examples
    --------
    A yaw of 90° turns body x (the bow) to earth y:

    >>> r = rotation_from_euler(np.radians([0.0, 0.0, 90.0]))
    >>> print(np.round(r @ [1.0, 0.0, 0.0], 12) + 0.0)
    [0. 1. 0.]

    and :func:`euler_from_rotation` reads the angles back:

    >>> attitude = np.radians([10.0, -20.0, 135.0])
    >>> print(np.degrees(euler_from_rotation(rotation_from_euler(attitude))).round(9))
    [ 10. -20. 135.]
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

    Examples
    --------
    >>> print(np.degrees(euler_from_rotation(np.eye(3))) + 0.0)  # + 0.0: no −0
    [0. 0. 0.]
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

    Examples
    --------
    A half turn about earth z:

    >>> print(np.round(rotation_exp(np.array([0.0, 0.0, np.pi])), 12) + 0.0)
    [[-1.  0.  0.]
     [ 0. -1.  0.]
     [ 0.  0.  1.]]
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

    Examples
    --------
    >>> print(rotation_log(rotation_exp(np.array([0.1, -0.2, 0.3]))).round(12))
    [ 0.1 -0.2  0.3]
    """
    r = np.asarray(rotation, dtype=float)
    cos_angle = np.clip((np.trace(r) - 1.0) / 2.0, -1.0, 1.0)
    vee = np.array([r[2, 1] - r[1, 2], r[0, 2] - r[2, 0], r[1, 0] - r[0, 1]])
    # atan2 keeps full precision at both ends, where arccos loses half the digits.
    angle = float(np.arctan2(np.linalg.norm(vee) / 2.0, cos_angle))
    if angle < _SMALL_ANGLE_RAD:
        return vee / 2.0 * (1.0 + angle**2 / 6.0)
    if angle > np.pi / 2:
        # sin θ loses relative precision towards a half turn; take the axis from the
        # symmetric part instead: (R + Rᵀ)/2 − cos θ I = (1 − cos θ) a aᵀ, 1 − cos θ ≥ 1.
        b = (r + r.T) / 2.0 - cos_angle * np.eye(3)
        k = int(np.argmax(np.diag(b)))
        axis = b[:, k] / np.sqrt(b[k, k] * (1.0 - cos_angle))
        axis = axis / np.linalg.norm(axis)
        if np.dot(axis, vee) < 0.0:
            axis = -axis
        return axis * angle
    return vee * angle / (2.0 * np.sin(angle))


def rotation_logs(rotations: np.ndarray) -> np.ndarray:
    """:func:`rotation_log` of many rotations at once, the same branches column by column.

    Parameters
    ----------
    rotations : (3, 3, N)

    Returns
    -------
    (3, N)

    Examples
    --------
    >>> w = np.array([[0.1, 0.0, 3.0], [-0.2, 1e-9, 0.0], [0.3, 0.0, 0.1]])
    >>> r = np.stack([rotation_exp(w[:, n]) for n in range(3)], axis=2)
    >>> print(np.abs(rotation_logs(r) - w).max() < 1e-12)
    True
    """
    r = np.asarray(rotations, dtype=float)
    cos_angle = np.clip((r[0, 0] + r[1, 1] + r[2, 2] - 1.0) / 2.0, -1.0, 1.0)
    vee = np.stack([r[2, 1] - r[1, 2], r[0, 2] - r[2, 0], r[1, 0] - r[0, 1]])
    angle = np.arctan2(np.linalg.norm(vee, axis=0) / 2.0, cos_angle)
    small = angle < _SMALL_ANGLE_RAD
    sin = np.sin(np.where(small, 1.0, angle))
    out = np.where(small, vee / 2.0 * (1.0 + angle**2 / 6.0), vee * angle / (2.0 * sin))
    for n in np.flatnonzero(angle > np.pi / 2):  # rare: the symmetric-part axis of rotation_log
        out[:, n] = rotation_log(r[:, :, n])
    return out


def _exp_coefficients(angle: np.ndarray):
    """Coefficients A = sin θ/θ, B = (1 − cos θ)/θ², C = (θ − sin θ)/θ³ of exp on SE(3)."""
    angle = np.asarray(angle, dtype=float)
    small = angle < _SMALL_ANGLE_RAD
    safe = np.where(small, 1.0, angle)
    a = np.where(small, 1.0 - angle**2 / 6.0, np.sin(safe) / safe)
    b = np.where(small, 0.5 - angle**2 / 24.0, (1.0 - np.cos(safe)) / safe**2)
    c = np.where(small, 1.0 / 6.0 - angle**2 / 120.0, (safe - np.sin(safe)) / safe**3)
    return a, b, c


def se3_exp(twist: np.ndarray):
    """exp(ξ̂) ∈ SE(3) for body twists ξ = (ν, Ω) given per sample.

    Parameters
    ----------
    twist : (6, N)

    Returns
    -------
    rotation : (3, 3, N)
        exp(Ω̂).
    translation : (3, N)
        V(Ω) ν with V = I + B Ω̂ + C Ω̂², the translation in the frame at the start.
    """
    twist = np.asarray(twist, dtype=float)
    v, w = twist[:3], twist[3:]
    _, b, c = _exp_coefficients(np.linalg.norm(w, axis=0))
    kv = cross(w, v)
    translation = v + b * kv + c * cross(w, kv)
    return rotation_exp(w), translation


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
    translation : (3, N)
        See :func:`se3_exp`.
    """
    s = np.atleast_1d(np.asarray(s, dtype=float))
    return se3_exp(np.asarray(twist, dtype=float)[:, None] * s)


def quaternion_to_rotation(q: np.ndarray) -> np.ndarray:
    """Rotation matrix of unit quaternions q = (w, x, y, z), scalar first, body → earth.

    Parameters
    ----------
    q : (4,) or (4, N)

    Returns
    -------
    (3, 3) or (3, 3, N)

    Examples
    --------
    A quarter turn about z, q = (cos 45°, 0, 0, sin 45°):

    >>> q = np.array([np.cos(np.pi / 4), 0.0, 0.0, np.sin(np.pi / 4)])
    >>> print(np.degrees(euler_from_rotation(quaternion_to_rotation(q))).round(9) + 0.0)
    [ 0.  0. 90.]
    """
    w, x, y, z = np.asarray(q, dtype=float)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def rotation_to_quaternion(rotation: np.ndarray) -> np.ndarray:
    """Unit quaternion (w, x, y, z), w ≥ 0, of a single rotation matrix (Shepperd's method).

    Parameters
    ----------
    rotation : (3, 3)

    Returns
    -------
    (4,)

    Examples
    --------
    The round trip with :func:`quaternion_to_rotation`:

    >>> r = rotation_from_euler(np.radians([30.0, 10.0, -60.0]))
    >>> q = rotation_to_quaternion(r)
    >>> print(round(float(np.linalg.norm(q)), 12), np.allclose(quaternion_to_rotation(q), r))
    1.0 True
    """
    r = np.asarray(rotation, dtype=float)
    t = np.trace(r)
    cands = np.array([t, r[0, 0], r[1, 1], r[2, 2]])
    k = int(np.argmax(cands))
    if k == 0:
        w = np.sqrt(1.0 + t) / 2.0
        q = np.array([w, (r[2, 1] - r[1, 2]) / (4 * w), (r[0, 2] - r[2, 0]) / (4 * w),
                      (r[1, 0] - r[0, 1]) / (4 * w)])
    else:
        i, j, m = [(0, 1, 2), (1, 2, 0), (2, 0, 1)][k - 1]
        d = np.sqrt(1.0 + r[i, i] - r[j, j] - r[m, m]) / 2.0
        vec = np.empty(3)
        vec[i] = d
        vec[j] = (r[j, i] + r[i, j]) / (4 * d)
        vec[m] = (r[m, i] + r[i, m]) / (4 * d)
        w = (r[m, j] - r[j, m]) / (4 * d)
        q = np.concatenate([[w], vec])
    return q if q[0] >= 0 else -q
