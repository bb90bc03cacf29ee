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

Performance: the simulator calls :func:`forward_dynamics` a few thousand times per
flight on a single state, where the cost is the number of numpy calls, not arithmetic.
So the per-model constants (G and its inverse, M, J, D as columns, and the restoring
terms folded by linearity of the cross product, f_r = (W − B) d and
m_r = (W r_G − B r_B) × d with d = Rᵀ e_z) are computed once per model, and the three
cross products of the inertial terms are one vectorised call. For one vehicle (no batch
axis) the inertial terms are moreover read as the constant quadratic form they are,
derived from that same cross-product code (:func:`_quadratic_form`), and the restoring
terms as one matrix: two matrix products per evaluation.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


def _readonly(a, shape_head: tuple[int, ...]) -> np.ndarray:
    arr = np.array(a, dtype=float)
    if arr.shape[: len(shape_head)] != shape_head:
        raise ValueError(f"expected an array of shape {shape_head} (+ batch), got {arr.shape}")
    arr.setflags(write=False)
    return arr


def _col(a: np.ndarray, rows: int) -> np.ndarray:
    """Parameter (rows,) → (rows, 1); batched (rows, K) stays, to broadcast over samples."""
    return np.reshape(a, (rows, -1))


@dataclass(frozen=True, eq=False)
class _Coefficients:
    """Per-model constants of :func:`passive_wrench` and :func:`forward_dynamics`, each a
    column (rows, 1) or, for a batched model, (rows, K)."""

    g: np.ndarray  # (6, ·) G = diag(M, J)
    inv_g: np.ndarray  # (6, ·) 1 / G
    m: np.ndarray  # (3, ·) M
    j: np.ndarray  # (3, ·) J
    drag: np.ndarray  # (6, ·) D
    net_weight: np.ndarray  # (1, ·) W − B (0 without restoring)
    moment_arm: np.ndarray  # (3, 3, ·) the cross-product matrix of W r_G − B r_B (0 without)
    # One vehicle only (None for a batch): the inertial terms as the constant quadratic
    # form Q (v ⊗ v), Q (6, 36), and the restoring terms as Rm d, Rm (6, 3).
    quadratic: np.ndarray | None = None
    restoring_matrix: np.ndarray | None = None

    @classmethod
    def of(cls, model: VehicleModel) -> _Coefficients:
        m = _col(model.mass_kg, 1) + _col(model.added_mass_kg, 3)
        j = _col(model.inertia_kg_m2, 3) + _col(model.added_inertia_kg_m2, 3)
        g = np.concatenate(np.broadcast_arrays(m, j))
        w, b = _col(model.weight_n, 1), _col(model.buoyancy_n, 1)
        if model.restoring:
            net = w - b
            r = w * _col(model.cg_m, 3) - b * _col(model.cb_m, 3)
            zero = np.zeros_like(r[0])
            arm = np.array([[zero, -r[2], r[1]], [r[2], zero, -r[0]], [-r[1], r[0], zero]])
        else:
            net, arm = np.zeros((1, 1)), np.zeros((3, 3, 1))
        values = {"g": g, "inv_g": 1.0 / g, "m": m, "j": j, "drag": _col(model.drag, 6),
                  "net_weight": net, "moment_arm": arm}
        if g.shape[1] == 1 and arm.shape[2] == 1 and values["drag"].shape[1] == 1:
            values["quadratic"] = _quadratic_form(m, j)
            values["restoring_matrix"] = np.concatenate([net * np.eye(3), arm[:, :, 0]])
        for v in values.values():
            v.setflags(write=False)
        return cls(**values)


def _inertial(m: np.ndarray, j: np.ndarray, velocity: np.ndarray) -> np.ndarray:
    """The inertial terms of F: (−Ω × Mν, −Ω × JΩ − ν × Mν), (6, N) (Eqs. 11–12).

    The three cross products (written Mν × Ω, JΩ × Ω, Mν × ν) are one vectorised call.
    """
    nu, omega = velocity[:3], velocity[3:]
    m_nu = m * nu
    if m_nu.shape != nu.shape:  # a batched model evaluated at one state
        velocity = np.broadcast_to(velocity, (6, m_nu.shape[1]))
        nu, omega = velocity[:3], velocity[3:]
    n = m_nu.shape[1]
    a = np.concatenate([m_nu, j * omega, m_nu]).reshape(3, 3, n)
    b = np.concatenate([omega, omega, nu]).reshape(3, 3, n)
    c = _cross(a, b)
    return np.concatenate([c[0], c[1] + c[2]])


def _quadratic_form(m: np.ndarray, j: np.ndarray) -> np.ndarray:
    """Q (6, 36) with :func:`_inertial` (v) = Q (v ⊗ v) for every twist v of one vehicle.

    The inertial terms are a quadratic form in v, so Q is read off :func:`_inertial`
    itself at the basis twists (the model is written once): the coefficient of v_a² is
    its value at e_a, that of v_a v_b (a < b) its value at e_a + e_b minus those at e_a
    and e_b. Every product there is of a mass with ±1, so Q is exact.
    """
    eye = np.eye(6)
    pairs = [(a, b) for a in range(6) for b in range(a, 6)]
    columns = np.array([eye[a] + eye[b] if a != b else eye[a] for a, b in pairs]).T
    values = _inertial(m, j, columns)
    single = {a: values[:, k] for k, (a, b) in enumerate(pairs) if a == b}
    q = np.zeros((6, 6, 6))
    for k, (a, b) in enumerate(pairs):
        q[:, a, b] = single[a] if a == b else values[:, k] - single[a] - single[b]
    return q.reshape(6, 36)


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

    The constants every evaluation needs are derived once, when the model is made (a
    private, non-init field; :func:`dataclasses.replace` derives them anew).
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
    _coefficients: _Coefficients = field(init=False, repr=False)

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
        object.__setattr__(self, "_coefficients", _Coefficients.of(self))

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


def restoring_wrench(model: VehicleModel, rotation: np.ndarray) -> np.ndarray:
    """Restoring force and moment (f_r, m_r) in the body frame (spec Section 2).

    f_r = Rᵀ(0, 0, W) + Rᵀ(0, 0, −B) = (W − B) d and
    m_r = r_G × Rᵀ(0, 0, W) + r_B × Rᵀ(0, 0, −B) = (W r_G − B r_B) × d, with d = Rᵀ e_z
    the earth's "down" in body coordinates.

    Parameters
    ----------
    rotation : (3, 3, N)
        Body-to-earth rotations.

    Returns
    -------
    (6, N)
        Zero when ``model.restoring`` is False.
    """
    if not model.restoring:
        return np.zeros((6, rotation.shape[-1]))
    force, moment = _restoring(model._coefficients, rotation[2])
    return np.concatenate([force, moment])


def _restoring(c: _Coefficients, down: np.ndarray):
    """(f_r, m_r), (3, N) each, for d = Rᵀ e_z (3, N)."""
    return c.net_weight * down, np.einsum("ijk,jk->ik", c.moment_arm, down)


def hold_wrench(model: VehicleModel, rotation: np.ndarray) -> np.ndarray:
    """σ_hold = −(f_r, m_r): the control that keeps the vehicle at rest at a pose, (6, N)."""
    return -restoring_wrench(model, rotation)


# (a × b)_i = a_{i+1} b_{i+2} − a_{i+2} b_{i+1}: the cyclic successors of each component.
_NEXT = np.array([1, 2, 0])
_AFTER_NEXT = np.array([2, 0, 1])


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Stacks of cross products along axis 1: (n, 3, N) × (n, 3, N) → (n, 3, N)."""
    return (a.take(_NEXT, axis=1) * b.take(_AFTER_NEXT, axis=1)
            - a.take(_AFTER_NEXT, axis=1) * b.take(_NEXT, axis=1))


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
    c = model._coefficients
    if flow_body_m_s is None:
        relative = velocity
    else:
        relative = np.concatenate([velocity[:3] - flow_body_m_s, velocity[3:]])
    drag = c.drag * np.abs(relative) * relative
    if c.quadratic is not None:
        # One vehicle: the same terms as below, as two constant matrices (fewer numpy
        # calls, which is what a simulation step costs).
        n = velocity.shape[1]
        vv = (velocity[:, None] * velocity[None]).reshape(36, n)
        return c.quadratic @ vv + c.restoring_matrix @ rotation[2] - drag
    inertial = _inertial(c.m, c.j, velocity)
    if not model.restoring:
        return inertial - drag
    f_r, m_r = _restoring(c, rotation[2])
    return inertial + np.concatenate([f_r, m_r]) - drag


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
    return model._coefficients.g * acceleration - passive_wrench(model, rotation, velocity)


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
    return (passive_wrench(model, rotation, velocity, flow_body_m_s) + control) * model._coefficients.inv_g
