"""The vehicle model: mass, Coriolis, drag and restoring terms (Eqs. 10–13).

This is **the one model** of the package: :func:`inverse_dynamics` (the Eq. 15 control
along a planned trajectory) and :func:`forward_dynamics` (the simulator) are two
readings of the same balance, written once in :func:`passive_wrench`::

    G v̇ = σ + F(R, v),     G = diag(M, J)
    F(R, v) = [ −Ω × Mν − D_ν|ν|ν + f_r(R) ;  −Ω × JΩ − ν × Mν − D_Ω|Ω|Ω + m_r(R) ]

with f_r = Rᵀ(0, 0, W) + Rᵀ(0, 0, −B) and m_r = r_G × Rᵀ(0, 0, W) + r_B × Rᵀ(0, 0, −B)
(spec Section 2). Frames and shapes are those of :mod:`odinc.kinematics`.

Every parameter array may carry a trailing batch axis (``(6, K)`` instead of ``(6,)``)
so that Monte-Carlo runs evaluate K perturbed vehicles in one call; it broadcasts
against the sample axis of the state.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .kinematics import cross


def _readonly(a, shape_head: tuple[int, ...]) -> np.ndarray:
    arr = np.array(a, dtype=float)
    if arr.shape[: len(shape_head)] != shape_head:
        raise ValueError(f"expected an array of shape {shape_head} (+ batch), got {arr.shape}")
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True, eq=False)
class VehicleModel:
    """Rigid-body and hydrodynamic parameters of a vehicle, SI units.

    Attributes
    ----------
    mass_kg : float or (K,)
    added_mass_kg : (3,) or (3, K)
        M_f^u, M_f^v, M_f^w.
    inertia_kg_m2 : (3,) or (3, K)
        I_xx, I_yy, I_zz (principal axes at the CG).
    added_inertia_kg_m2 : (3,) or (3, K)
        J_f^p, J_f^q, J_f^r.
    drag : (6,) or (6, K)
        Quadratic drag D_k ≥ 0: the k-th generalised force is −D_k |v_k| v_k; kg/m for
        translation, kg·m² for rotation.
    weight_n, buoyancy_n : float or (K,)
    cg_m, cb_m : (3,) or (3, K)
        Centres of gravity and buoyancy in the body frame.
    restoring : bool
        False when the mission says ``restoring: ignore``: the model then has no gravity
        or buoyancy at all (as the paper's Eq. 17 neglects them).
    """

    mass_kg: np.ndarray
    added_mass_kg: np.ndarray
    inertia_kg_m2: np.ndarray
    added_inertia_kg_m2: np.ndarray
    drag: np.ndarray
    weight_n: np.ndarray
    buoyancy_n: np.ndarray
    cg_m: np.ndarray
    cb_m: np.ndarray
    restoring: bool = True

    def __post_init__(self) -> None:
        for name, head in (
            ("mass_kg", ()),
            ("added_mass_kg", (3,)),
            ("inertia_kg_m2", (3,)),
            ("added_inertia_kg_m2", (3,)),
            ("drag", (6,)),
            ("weight_n", ()),
            ("buoyancy_n", ()),
            ("cg_m", (3,)),
            ("cb_m", (3,)),
        ):
            object.__setattr__(self, name, _readonly(getattr(self, name), head))

    @property
    def translational_mass_kg(self) -> np.ndarray:
        """M = m I + M_f as its diagonal, (3,) or (3, K)."""
        return self.mass_kg + self.added_mass_kg

    @property
    def rotational_inertia_kg_m2(self) -> np.ndarray:
        """J = J_b + J_f as its diagonal, (3,) or (3, K)."""
        return self.inertia_kg_m2 + self.added_inertia_kg_m2

    @property
    def generalized_mass(self) -> np.ndarray:
        """The kinetic-energy metric G = diag(M, J) of Eq. 6 as its diagonal, (6,) or (6, K)."""
        return np.concatenate([self.translational_mass_kg, self.rotational_inertia_kg_m2])


def _col(a: np.ndarray, rows: int) -> np.ndarray:
    """Parameter (rows,) → (rows, 1); batched (rows, K) stays, to broadcast over samples."""
    return np.reshape(a, (rows, -1))


def restoring_wrench(model: VehicleModel, rotation: np.ndarray) -> np.ndarray:
    """Restoring force and moment (f_r, m_r) in the body frame (spec Section 2).

    Parameters
    ----------
    rotation : (3, 3, N)
        Body-to-earth rotations.

    Returns
    -------
    (6, N)
        Zero when ``model.restoring`` is False.
    """
    n = rotation.shape[-1]
    if not model.restoring:
        return np.zeros((6, n))
    down_body = rotation[2]  # Rᵀ e_z: the earth's "down" in body coordinates, (3, N)
    weight = np.reshape(model.weight_n, (1, -1)) * down_body
    buoyancy = -np.reshape(model.buoyancy_n, (1, -1)) * down_body
    force = weight + buoyancy
    moment = cross(_col(model.cg_m, 3), weight) + cross(_col(model.cb_m, 3), buoyancy)
    return np.concatenate([force, moment])


def hold_wrench(model: VehicleModel, rotation: np.ndarray) -> np.ndarray:
    """σ_hold = −(f_r, m_r): the control that keeps the vehicle at rest at a pose, (6, N)."""
    return -restoring_wrench(model, rotation)


def passive_wrench(
    model: VehicleModel,
    rotation: np.ndarray,
    velocity: np.ndarray,
    flow_body_m_s: np.ndarray | None = None,
) -> np.ndarray:
    """F(R, v): every generalised force but the control (Eqs. 11–12), body frame.

    Parameters
    ----------
    rotation : (3, 3, N)
    velocity : (6, N)
        Body twist (u, v, w, p, q, r).
    flow_body_m_s : (3, N), optional
        Velocity of the surrounding water in the body frame (a current). Drag acts on the
        velocity relative to the water; inertial terms are unchanged (a simple current
        model, used by the simulator's perturbations).

    Returns
    -------
    (6, N)
    """
    nu, omega = velocity[:3], velocity[3:]
    m = _col(model.translational_mass_kg, 3)
    j = _col(model.rotational_inertia_kg_m2, 3)
    drag = _col(model.drag, 6)
    m_nu = m * nu
    relative = velocity if flow_body_m_s is None else np.concatenate([nu - flow_body_m_s, omega])
    force = -cross(omega, m_nu)
    moment = -cross(omega, j * omega) - cross(nu, m_nu)
    return (
        np.concatenate([force, moment])
        - drag * np.abs(relative) * relative
        + restoring_wrench(model, rotation)
    )


def inverse_dynamics(
    model: VehicleModel,
    rotation: np.ndarray,
    velocity: np.ndarray,
    acceleration: np.ndarray,
) -> np.ndarray:
    """The control that realises a motion: σ = G v̇ − F(R, v) (Eq. 15 in coordinates).

    For a kinematic motion along the decoupling field V reparameterised by τ this is
    σ = (τ′)² ∇_V V + τ″ V pulled back through G, plus drag and restoring compensation.

    Parameters
    ----------
    rotation : (3, 3, N)
    velocity, acceleration : (6, N)
        Body twist and its time derivative.

    Returns
    -------
    (6, N)
        σ = (X, Y, Z, K, M, N) in N and N·m.
    """
    g = _col(model.generalized_mass, 6)
    return g * acceleration - passive_wrench(model, rotation, velocity)


def forward_dynamics(
    model: VehicleModel,
    rotation: np.ndarray,
    velocity: np.ndarray,
    control: np.ndarray,
    flow_body_m_s: np.ndarray | None = None,
) -> np.ndarray:
    """Body acceleration v̇ = G⁻¹ (σ + F(R, v)) (Eqs. 11–12).

    Parameters
    ----------
    rotation : (3, 3, N)
    velocity, control : (6, N)
    flow_body_m_s : (3, N), optional
        See :func:`passive_wrench`.

    Returns
    -------
    (6, N)
    """
    g = _col(model.generalized_mass, 6)
    return (control + passive_wrench(model, rotation, velocity, flow_body_m_s)) / g
