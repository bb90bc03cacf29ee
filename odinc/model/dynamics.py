"""The vehicle model: mass, Coriolis, drag and restoring terms (Eqs. 10–13).

This is **the one model** of the package: :func:`inverse_dynamics` (the Eq. 15 control
along a planned trajectory) and :func:`forward_dynamics` (the simulator) are two
readings of the same balance, written once, component by component, in
:func:`_balance`::

    G v̇ = σ + F(R, v),     G = diag(M, J)
    F(R, v) = [ −Ω × Mν − D_ν|ν|ν + f_r(R) ;  −Ω × JΩ − ν × Mν − D_Ω|Ω|Ω + m_r(R) ]

with f_r = Rᵀ(0, 0, W) + Rᵀ(0, 0, −B) and m_r = r_G × Rᵀ(0, 0, W) + r_B × Rᵀ(0, 0, −B)
(spec Section 2). Frames and shapes are those of :mod:`odinc.model.kinematics`.

Every parameter array may carry a trailing batch axis (``(6, K)`` instead of ``(6,)``)
so that Monte-Carlo runs evaluate K perturbed vehicles in one call; it broadcasts
against the sample axis of the state. The per-model constants and the
scalar arithmetic of the balance are explained in docs/design/model.md.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import field
from functools import partial

import numpy as np

from odinc._numeric import frozen
from odinc._record import Record, record


def _col(a: np.ndarray, rows: int) -> np.ndarray:
    """Parameter (rows,) → (rows, 1); batched (rows, K) stays, to broadcast over samples."""
    return np.reshape(a, (rows, -1))


@record
class _Coefficients(Record):
    """Per-model constants of :func:`_balance`.

    ``terms`` holds, in this order, M₁ M₂ M₃, J₁ J₂ J₃, D₁…D₆, W − B and the three
    components of a = W r_G − B r_B: 16 values, each a float (one vehicle) or a (K,)
    array (a batch). ``inv_g_terms`` are the six values of G⁻¹ held the same way;
    ``g`` and ``inv_g`` are G = diag(M, J) and G⁻¹ as columns (6, 1) or (6, K) for the
    array API; ``rows`` the same constants as (3, 1) or (3, K) rows for
    :func:`_accelerations`; ``one_vehicle``: every term is a float.
    """

    terms: tuple
    inv_g_terms: tuple
    g: np.ndarray
    inv_g: np.ndarray
    rows: _Rows
    one_vehicle: bool

    @classmethod
    def of(cls, model: VehicleModel) -> _Coefficients:
        m = _col(model.mass_kg, 1) + _col(model.added_mass_kg, 3)
        j = _col(model.inertia_kg_m2, 3) + _col(model.added_inertia_kg_m2, 3)
        g = np.concatenate(np.broadcast_arrays(m, j))
        w, b = _col(model.weight_n, 1), _col(model.buoyancy_n, 1)
        if model.restoring:
            net = w - b
            arm = w * _col(model.cg_m, 3) - b * _col(model.cb_m, 3)
        else:
            net, arm = np.zeros((1, 1)), np.zeros((3, 1))
        inv_g = 1.0 / g
        g.setflags(write=False)
        inv_g.setflags(write=False)
        rows = [*m, *j, *_col(model.drag, 6), *net, *arm]
        drag = _col(model.drag, 6)
        terms = tuple(_scalar_or_run_axis(row) for row in rows)
        return cls(
            terms=terms,
            inv_g_terms=tuple(_scalar_or_run_axis(row) for row in inv_g),
            g=g,
            inv_g=inv_g,
            rows=_Rows(
                m_next=m[_NEXT], m_prev=m[_PREV], j_cross=j[_NEXT] - j[_PREV],
                m_cross=m[_NEXT] - m[_PREV], drag_lin=drag[:3], drag_ang=drag[3:], net=net,
                arm_next=arm[_NEXT], arm_prev=arm[_PREV], inv_lin=inv_g[:3], inv_ang=inv_g[3:],
            ),
            one_vehicle=all(isinstance(term, float) for term in terms),
        )


#: Row permutations of a 3-vector: a[_NEXT] = (a₂, a₃, a₁), a[_PREV] = (a₃, a₁, a₂), so that
#: (a × b) = a[_NEXT] b[_PREV] − a[_PREV] b[_NEXT].
_NEXT = np.array([1, 2, 0])
_PREV = np.array([2, 0, 1])


@record
class _Rows(Record):
    """The constants of :func:`_balance` as rows (3, 1) or (3, K) (see :func:`_accelerations`):
    M and its permutations, J₍ₙₑₓₜ₎ − J₍ₚᵣₑᵥ₎, M₍ₙₑₓₜ₎ − M₍ₚᵣₑᵥ₎, the drag, W − B (1, ·),
    the permuted arm a and G⁻¹."""

    m_next: np.ndarray
    m_prev: np.ndarray
    j_cross: np.ndarray
    m_cross: np.ndarray
    drag_lin: np.ndarray
    drag_ang: np.ndarray
    net: np.ndarray
    arm_next: np.ndarray
    arm_prev: np.ndarray
    inv_lin: np.ndarray
    inv_ang: np.ndarray


def _accelerations(c: _Rows, down: np.ndarray, velocity: np.ndarray, control: np.ndarray,
                   flow_body_m_s: np.ndarray | None) -> np.ndarray:
    """:func:`_balance` on arrays, three components at a time: v̇ (6, N).

    The same products and sums in the same order as :func:`_balance`, row by row (so the
    same floats), on (3, N) rows instead of 18 separate (N,) arrays: e.g. the first row
    of ``c.m_next · Ω[_PREV] · ν[_NEXT]`` is M₂ r v. ``down`` is d = Rᵀ e_z (3, N).
    """
    nu, om = velocity[:3], velocity[3:]
    rel = nu if flow_body_m_s is None else nu - flow_body_m_s
    out = np.empty(np.broadcast_shapes(velocity.shape, control.shape))
    out[:3] = (c.m_next * om[_PREV] * rel[_NEXT] - c.m_prev * om[_NEXT] * rel[_PREV]
               - c.drag_lin * abs(rel) * rel + c.net * down + control[:3]) * c.inv_lin
    if flow_body_m_s is not None:
        # d(Rᵀc)/dt = −Ω × Rᵀc: the water's velocity turns in the body frame (Sec. 10.3).
        out[:3] += om[_PREV] * flow_body_m_s[_NEXT] - om[_NEXT] * flow_body_m_s[_PREV]
    out[3:] = (c.j_cross * om[_NEXT] * om[_PREV] + c.m_cross * rel[_NEXT] * rel[_PREV]
               - c.drag_ang * abs(om) * om + c.arm_next * down[_PREV] - c.arm_prev * down[_NEXT]
               + control[3:]) * c.inv_ang
    return out


def _scalar_or_run_axis(row: np.ndarray):
    """A parameter row (1,) of one vehicle → a float (plain float arithmetic is what a
    single simulated run costs); a batch's row (K,) stays a read-only array."""
    if row.size == 1:
        return float(row[0])
    row = row.copy()
    row.setflags(write=False)
    return row


def _balance(c: tuple, inv: tuple, dx, dy, dz, u, v, w, p, q, r, x, y, z, k, m, n, ur, vr, wr):
    """G⁻¹ (σ + F(R, v)), the six components (Eqs. 11–12), written out once.

    ``c`` is :attr:`_Coefficients.terms` and ``inv`` the six values of G⁻¹ (ones, with
    σ = 0, for F itself). The other arguments are floats or arrays of one broadcastable
    shape: d = Rᵀ e_z = (dx, dy, dz), the body twist (u, v, w, p, q, r), the control
    σ = (x, y, z, k, m, n), and the translational velocity relative to the water
    (ur, vr, wr), on which every translational term acts (the inertial, Munk and drag
    terms: the current is a moving frame, spec 2.1; (u, v, w) only enter
    :func:`_balance_in_current`). With G diagonal,
    Ω × Mν = (M₃ q w − M₂ r v, M₁ r u − M₃ p w, M₂ p v − M₁ q u),
    Ω × JΩ = ((J₃ − J₂) q r, (J₁ − J₃) r p, (J₂ − J₁) p q),
    ν × Mν = ((M₃ − M₂) v w, (M₁ − M₃) w u, (M₂ − M₁) u v),
    and the restoring terms are (W − B) d and a × d.
    """
    del u, v, w  # over the ground: only the current's transport term needs them
    m1, m2, m3, j1, j2, j3, d1, d2, d3, d4, d5, d6, net, ax, ay, az = c
    i1, i2, i3, i4, i5, i6 = inv
    return (
        (m2 * r * vr - m3 * q * wr - d1 * abs(ur) * ur + net * dx + x) * i1,
        (m3 * p * wr - m1 * r * ur - d2 * abs(vr) * vr + net * dy + y) * i2,
        (m1 * q * ur - m2 * p * vr - d3 * abs(wr) * wr + net * dz + z) * i3,
        ((j2 - j3) * q * r + (m2 - m3) * vr * wr - d4 * abs(p) * p + ay * dz - az * dy + k) * i4,
        ((j3 - j1) * r * p + (m3 - m1) * wr * ur - d5 * abs(q) * q + az * dx - ax * dz + m) * i5,
        ((j1 - j2) * p * q + (m1 - m2) * ur * vr - d6 * abs(r) * r + ax * dy - ay * dx + n) * i6,
    )


def _balance_in_current(c: tuple, inv: tuple, dx, dy, dz, u, v, w, p, q, r, x, y, z, k, m, n,
                        ur, vr, wr):
    """:func:`_balance` in a constant, irrotational current: v̇ over the ground.

    With ν_c = Rᵀc = (u − u_r, v − v_r, w − w_r) and ν̇_c = −Ω × ν_c (c constant in the
    earth frame), ν̇ = ν̇_r + ν̇_c, where ν̇_r is :func:`_balance` of the relative twist
    (Fossen 2011, Sec. 10.3: for a constant irrotational current the rigid-body terms on ν
    equal those on ν_r, so every term acts on ν_r). A vehicle at rest in the water
    (ν = ν_c, Ω = 0) then has ν̇ = 0 and drifts with it."""
    a = _balance(c, inv, dx, dy, dz, u, v, w, p, q, r, x, y, z, k, m, n, ur, vr, wr)
    cx, cy, cz = u - ur, v - vr, w - wr
    return (a[0] + (r * cy - q * cz), a[1] + (p * cz - r * cx), a[2] + (q * cx - p * cy),
            a[3], a[4], a[5])


_UNIT = (1.0,) * 6
_AT_REST = (0.0,) * 9  # the body twist and the velocity relative to the water at rest


def _passive_terms(c: tuple, dx, dy, dz, u, v, w, p, q, r, ur, vr, wr):
    """The six components of F(R, v): :func:`_balance` with σ = 0 and G⁻¹ = 1."""
    return _balance(c, _UNIT, dx, dy, dz, u, v, w, p, q, r, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0,
                    ur, vr, wr)


#: Up to this many samples of one vehicle, :func:`restoring_wrench` and
#: :func:`passive_wrench` evaluate the balance sample by sample on floats
#: (:func:`_pointwise`); the drive-root refinement asks for one to five at a time.
POINTWISE_SAMPLES = 8


def _pointwise(c: tuple, rows: list, constants: tuple = ()) -> np.ndarray:
    """:func:`_stack` of :func:`_passive_terms` (c, *rows, *constants), one sample at a time.

    ``rows`` are lists of N ≥ 1 floats (the arguments that vary per sample, in order),
    ``constants`` the floats that follow them. :func:`_balance` is elementwise: each
    component is the same IEEE products, sums and ``abs`` in the same order whether its
    arguments are floats or float64 arrays (numpy fuses nothing), so these are the array
    path's values bit for bit (signed zeros and infinities included; only a NaN's sign bit
    may differ, numpy keeping the first operand's NaN and Python the second, and a
    validated mission has none), without numpy's cost per call, which for a few samples
    is nearly all of it. Returns (6, N), C-contiguous like :func:`_stack`'s."""
    return np.array(list(zip(*(_passive_terms(c, *sample, *constants) for sample in zip(*rows)))))


def body_acceleration(model: VehicleModel, dx, dy, dz, u, v, w, p, q, r,
                      x, y, z, k, m, n, ur, vr, wr) -> tuple:
    """v̇ = G⁻¹ (σ + F(R, v)) component by component (Eqs. 11–12).

    The components of :func:`forward_dynamics` for floats (one simulated run, without
    numpy's cost per call on tiny arrays) or for arrays; the arguments are those of
    :func:`_balance`. Returns the six components of v̇ in the type of the arguments.
    """
    c = model._coefficients
    return _balance_in_current(c.terms, c.inv_g_terms, dx, dy, dz, u, v, w, p, q, r,
                               x, y, z, k, m, n, ur, vr, wr)


def body_acceleration_function(model: VehicleModel, in_current: bool = False) -> Callable:
    """:func:`body_acceleration` with this model's constants bound: the same function
    of (dx, …, wr), called without a Python frame of its own (a simulated run calls it a
    few thousand times). ``in_current``: with the current's transport term −Ω × Rᵀc
    (:func:`_balance_in_current`), for a flight in a current."""
    c = model._coefficients
    return partial(_balance_in_current if in_current else _balance, c.terms, c.inv_g_terms)


@record
class VehicleModel(Record):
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
            object.__setattr__(self, name, frozen(getattr(self, name), head, name=name, batch=True))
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


def _stack(components) -> np.ndarray:
    """Six component arrays of broadcastable shapes → (6, N)."""
    return np.stack(np.broadcast_arrays(*components))


def restoring_wrench(model: VehicleModel, rotation: np.ndarray) -> np.ndarray:
    """Restoring force and moment (f_r, m_r) in the body frame (spec Section 2).

    f_r = Rᵀ(0, 0, W) + Rᵀ(0, 0, −B) = (W − B) d and
    m_r = r_G × Rᵀ(0, 0, W) + r_B × Rᵀ(0, 0, −B) = (W r_G − B r_B) × d, with d = Rᵀ e_z
    the earth's "down" in body coordinates: F(R, 0), read off :func:`_passive_terms`.

    Parameters
    ----------
    rotation : (3, 3, N)
        Body-to-earth rotations.

    Returns
    -------
    (6, N)
        Zero when ``model.restoring`` is False.

    Examples
    --------
    ODIN (Table 1) at rest and level: buoyancy exceeds weight by 1.3 N, so the restoring
    force pushes up (−z); the CB straight above the CG makes no moment:

    >>> from odinc.mission.presets import ODIN
    >>> odin = VehicleModel(**ODIN)
    >>> print(restoring_wrench(odin, np.eye(3)[:, :, None])[:, 0].round(9) + 0.0)
    [ 0.   0.  -1.3  0.   0.   0. ]
    """
    c = model._coefficients
    # At rest every velocity is +0: its terms are the same signed zeros at every sample,
    # so they are evaluated once as floats (the same IEEE products and sums) and only the
    # attitude's terms per sample.
    if c.one_vehicle and rotation.ndim == 3 and 0 < rotation.shape[2] <= POINTWISE_SAMPLES \
            and rotation.dtype == np.float64:
        return _pointwise(c.terms, rotation[2].tolist(), _AT_REST)
    dx, dy, dz = rotation[2]
    return _stack(_passive_terms(c.terms, dx, dy, dz, *_AT_REST))


def hold_wrench(model: VehicleModel, rotation: np.ndarray) -> np.ndarray:
    """σ_hold = −(f_r, m_r): the control that keeps the vehicle at rest at a pose, (6, N)."""
    return -restoring_wrench(model, rotation)


def _relative(velocity: np.ndarray, flow_body_m_s: np.ndarray | None):
    """The translational velocity relative to the water, three rows."""
    if flow_body_m_s is None:
        return velocity[0], velocity[1], velocity[2]
    return velocity[0] - flow_body_m_s[0], velocity[1] - flow_body_m_s[1], velocity[2] - flow_body_m_s[2]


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
        Velocity of the surrounding water in the body frame (a current, Rᵀc). The
        translational terms (inertial, Munk, drag) act on the velocity relative to the
        water (spec 2.1); F is the relative-frame balance, without the transport term
        −Ω × Rᵀc that :func:`forward_dynamics` adds.

    Returns
    -------
    (6, N)

    Examples
    --------
    >>> from odinc.mission.presets import ODIN
    >>> print(hold_wrench(VehicleModel(**ODIN), np.eye(3)[:, :, None])[2].round(9))
    [1.3]
    """
    c = model._coefficients
    relative = _relative(velocity, flow_body_m_s)
    if (c.one_vehicle and rotation.ndim == 3 and velocity.ndim == 2
            and 0 < velocity.shape[1] <= POINTWISE_SAMPLES
            and rotation.shape[2] == velocity.shape[1] and rotation.dtype == velocity.dtype == np.float64
            and (flow_body_m_s is None or (np.shape(flow_body_m_s) == (3, velocity.shape[1])
                                           and np.result_type(flow_body_m_s) == np.float64))):
        return _pointwise(c.terms, [*rotation[2].tolist(), *velocity.tolist(),
                                    *(np.asarray(row).tolist() for row in relative)])
    return _stack(_passive_terms(c.terms, *rotation[2], *velocity, *relative))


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

    Examples
    --------
    A steady surge of u = 0.5 m/s, level: the control is the drag D₁ u|u| = 231 kg/m ·
    0.25 m²/s² = 57.75 N, plus the 1.3 N that holds ODIN's net buoyancy down:

    >>> from odinc.mission.presets import ODIN
    >>> odin = VehicleModel(**ODIN)
    >>> nu = np.array([[0.5], [0.0], [0.0], [0.0], [0.0], [0.0]])
    >>> sigma = inverse_dynamics(odin, np.eye(3)[:, :, None], nu, np.zeros((6, 1)))
    >>> print(sigma[:, 0].round(9) + 0.0)
    [57.75  0.    1.3   0.    0.    0.  ]
    """
    return model._coefficients.g * acceleration - passive_wrench(model, rotation, velocity)


def forward_dynamics(
    model: VehicleModel,
    rotation: np.ndarray,
    velocity: np.ndarray,
    control: np.ndarray,
    flow_body_m_s: np.ndarray | None = None,
) -> np.ndarray:
    """Body acceleration v̇ = G⁻¹ (σ + F(R, v)) (Eqs. 11–12): :func:`body_acceleration`
    on arrays.

    Parameters
    ----------
    rotation : (3, 3, N)
    velocity, control : (6, N)
    flow_body_m_s : (3, N), optional
        Rᵀc, the water's velocity in the body frame, for a constant irrotational current c:
        v̇ is then the relative-frame balance plus ν̇_c = −Ω × Rᵀc (Fossen 2011, Sec. 10.3;
        spec 2.1), the acceleration of the body twist over the ground.

    Returns
    -------
    (6, N)

    Examples
    --------
    Applying :func:`inverse_dynamics`' control gives back the acceleration asked for:

    >>> from odinc.mission.presets import ODIN
    >>> odin, rot = VehicleModel(**ODIN), np.eye(3)[:, :, None]
    >>> nu, nu_dot = np.full((6, 1), 0.1), np.full((6, 1), 0.02)
    >>> sigma = inverse_dynamics(odin, rot, nu, nu_dot)
    >>> print(forward_dynamics(odin, rot, nu, sigma)[:, 0].round(12))
    [0.02 0.02 0.02 0.02 0.02 0.02]
    """
    return _accelerations(model._coefficients.rows, rotation[2], velocity, control,
                          flow_body_m_s)
