"""What a vehicle with failed thrusters can still do (issue #27): the wrenches that remain,
the kinematic motions (decoupling vector fields) that remain with drag and Coriolis
included, and the planned poses it can hold at rest.

The span
--------
The working thrusters produce the wrenches S = range(T_w), T_w the thrust control matrix
(6 × n, :attr:`odinc.model.thrusters.ThrusterLayout.thrust_matrix`) without the failed
columns. Numerically S is spanned by the left singular vectors of T_w whose singular
values exceed :data:`RANK_RTOL` times the largest (a stated tolerance: ODIN's layouts
have singular values 0.4–2 or exactly 0 up to rounding, ~1e-16); B, the remaining left
singular vectors, spans S^⊥, so σ ∈ S ⇔ Bᵀσ = 0 (to :data:`SPAN_TOL_N` per component).

Which motions remain (Bullo and Lewis's condition, for this vehicle)
--------------------------------------------------------------------
Body velocity v = (ν, Ω), G = diag(M₁, M₂, M₃, J₁, J₂, J₃) (diagonal: the paper's Table
1 and spec 2), and the one model (Eqs. 11–13)

    G v̇ + C(v) v + D(v) v − g(R) = σ,
    C(v) v = (Ω × Mν, Ω × JΩ + ν × Mν),   D(v) v = (D_k |v_k| v_k)_k,

g(R) the restoring wrench (:func:`odinc.model.dynamics.restoring_wrench`). A leg is the
flow of a constant body twist V reparameterised by a rest-to-rest time law s(t),
v(t) = ṡ V, v̇ = s̈ V. C is quadratic, so C(ṡV) ṡV = ṡ² C(V)V; D is quadratic and odd,
D(ṡV) ṡV = ṡ|ṡ| D(V)V = ṡ² D(V)V because odinc's laws never reverse (ṡ ≥ 0). Hence
Eq. 15 along the leg is

    σ(t) = s̈ · G V + ṡ² · (C(V)V + D(V)V) − g(R(t)).

With Bullo and Lewis's affine connection (the Levi-Civita connection of the kinetic energy
G on body velocities), G ∇_V V = C(V)V and the input distribution is Y = G⁻¹ S. On the
cubic law s̈ = (6 − 12u)/T² and ṡ² = 36u²(1 − u)²/T² are linearly independent functions
of u = t/T (so are the quintic's), so σ(t) ∈ S for all t if and only if

    (i)   G V ∈ S                     — V ∈ Y;
    (ii)  C(V)V + D(V)V ∈ S           — ∇_V V ∈ Y, with the drag, which enters with it;
    (iii) g(R(t)) ∈ S along the path  — with ``restoring: compensate``; at rest, at every
                                        junction, this is "the pose can be held".

Bullo and Lewis's own condition asks (ii) for every reparameterisation, forwards and
backwards; with quadratic drag that splits it into C(V)V ∈ S and D(V)V ∈ S separately
(ṡ|ṡ| changes sign, ṡ² does not). :class:`FieldVerdict` reports both: ``decoupling``
(Bullo–Lewis with drag, either direction) and ``forward`` (exactly what a leg needs).

For a diagonal G the conditions are explicit. A translation V = (ν, 0): (i) is linear in
ν, Bᵀ(Mν, 0) = 0; C(V)V = (0, ν × Mν), zero when M is isotropic (ODIN: 193.8 kg on every
axis); D(V)V = (D₁|ν₁|ν₁, D₂|ν₂|ν₂, D₃|ν₃|ν₃, 0, 0, 0). A rotation V = (0, ω):
(i) Bᵀ(0, Jω) = 0; C(V)V = (0, ((J₃ − J₂)ω₂ω₃, (J₁ − J₃)ω₃ω₁, (J₂ − J₁)ω₁ω₂)); the drag
(0, D₄|ω₁|ω₁, D₅|ω₂|ω₂, D₆|ω₃|ω₃).

Worked cases for the provisional ``odin8`` (the tests check them):

* H1 + H3 failed: H2 and H4 push along ∓(1, 1, 0)/√2 with +0.4 N·m of yaw each, so the
  horizontal bank makes X = Y, N free: S = {X = Y}, rank 5. (i) for a translation: ν₁ = ν₂
  (M isotropic); (ii): C = 0 and D₁ = D₂ give D₁|ν₁|ν₁ = D₂|ν₂|ν₂: every translation in
  span{(1, 1, 0), (0, 0, 1)} remains. Every rotation satisfies (i) and (ii) (K, M, N are
  all free). (iii): the buoyancy excess (W − B)·Rᵀe_z has X ≠ Y once the vehicle pitches
  or rolls alone, so a pitched pose (Strategy Two's −20°) cannot be held. H2 + H4: X = −Y.
* H1 + H2 failed (adjacent): H3, H4 give X = (f₃ + f₄)/√2, N = 0.4(f₃ + f₄), Y free:
  S = {N = 0.4√2 X}. A pure sway remains; a surge needs a yaw moment 0.566 X with it, and
  V = (ν₁, 0, 0, 0, 0, ω₃) satisfies (i) only with J₃ω₃ = 0.566 M₁ν₁, then (ii) asks
  C(V)V + D(V)V = (0, M₁ν₁ω₃, 0, 0, 0, D₆|ω₃|ω₃) + (D₁|ν₁|ν₁, …) with X and N in the same
  ratio — a sway force M₁ν₁ω₃ that S does not forbid but the motion does not contain:
  such a field is not a constant twist's flow, and whether one exists depends on the
  ratios D₁/M₁ and D₆/J₃ (issue #27); odinc tests it numerically.
* V1 + V3 failed: S = {K = M}. (i) for a horizontal axis (a, b, 0) is J₁a = J₂b, (ii) is
  D₄|a|a = D₅|b|b: with D₄ = D₅ and J₁ = 5.46 ≠ J₂ = 5.29 kg·m² both cannot hold, so no
  roll-and-pitch about a horizontal axis remains; yaw does.

The analysis is numerical and exact up to the tolerances, for any layout in the
``thrusters:`` section: translations and rotation axes are scanned over the unit circle or
sphere of the subspace that satisfies (i), every degree (and refined), and every leg of
the mission is judged on its own planned wrench (:func:`leg_needs`).
"""

from __future__ import annotations

import math
import re

import numpy as np

from odinc._record import Record, record
from odinc.compiler.legs import MissionRecord
from odinc.compiler.plan.flows import Plan, PlannedLeg
from odinc.compiler.schedule.continuous import legs_sigma_hold
from odinc.model.dynamics import VehicleModel, hold_wrench
from odinc.model.kinematics import euler_from_rotation
from odinc.model.thrusters import WRENCH_COMPONENTS, ThrusterLayout

#: Singular values of T_w below this fraction of the largest count as zero (the rank).
RANK_RTOL = 1e-9
#: A wrench is in S when its component outside S is at most this, per component (N, N·m):
#: odinc's tolerance of "the thrusters can produce this wrench" (allocation.REACH_TOLERANCE).
SPAN_TOL_N = 1e-6
#: Relative tolerance of the conditions (i)–(ii) on a unit field: |Bᵀw| ≤ this · |w|.
FIELD_RTOL = 1e-9
#: Samples per leg at which its planned wrench is judged (and the flow boundaries).
LEG_SAMPLES = 65

_NAMES = dict(zip(WRENCH_COMPONENTS, ("surge", "sway", "heave", "roll", "pitch", "yaw")))


@record
class WrenchSpan(Record):
    """The wrenches the working thrusters make.

    Attributes
    ----------
    failed : tuple of str
    rank : int
    basis : (6, rank)
        Orthonormal basis of S (N, N·m coordinates).
    complement : (6, 6 − rank)
        Orthonormal basis of S^⊥: σ ∈ S ⇔ complementᵀ σ = 0.
    singular_values : (min(6, n_w),)
    constraints : tuple of str
        S as equations (``X = Y``), from :func:`odinc.compiler.thrusts.feasibility.reach_constraints`.
    lost : tuple of str
        The components that cannot be commanded alone.
    """

    failed: tuple
    rank: int
    basis: np.ndarray
    complement: np.ndarray
    singular_values: np.ndarray
    constraints: tuple
    lost: tuple

    def outside(self, wrench: np.ndarray) -> np.ndarray:
        """The component of wrenches (6, N) outside S, (6, N)."""
        w = np.asarray(wrench, dtype=float)
        return self.complement @ (self.complement.T @ w)

    def contains(self, wrench: np.ndarray, tol: float = SPAN_TOL_N) -> np.ndarray:
        """(N,) bool: the wrench (6, N) is in S to ``tol`` per component."""
        return np.max(np.abs(self.outside(np.atleast_2d(np.asarray(wrench, float).T).T)), axis=0) <= tol


def wrench_span(layout: ThrusterLayout) -> WrenchSpan:
    """The :class:`WrenchSpan` of a layout's working thrusters (rank at :data:`RANK_RTOL`)."""
    from odinc.compiler.thrusts.feasibility import reach_constraints
    from odinc.model.thrusters import lost_dofs

    tw = layout.thrust_matrix[:, layout.working]
    if tw.shape[1] == 0:
        return WrenchSpan(tuple(n for n, f in zip(layout.names, layout.failed) if f), 0,
                          np.zeros((6, 0)), np.eye(6), np.zeros(0), tuple(reach_constraints(layout)),
                          WRENCH_COMPONENTS)
    u, s, _ = np.linalg.svd(tw, full_matrices=True)
    rank = int(np.sum(s > RANK_RTOL * s.max()))
    return WrenchSpan(failed=tuple(n for n, f in zip(layout.names, layout.failed) if f),
                      rank=rank, basis=u[:, :rank], complement=u[:, rank:], singular_values=s,
                      constraints=tuple(reach_constraints(layout)), lost=lost_dofs(layout))


# --------------------------------------------------------------------------------------
# Decoupling vector fields
# --------------------------------------------------------------------------------------


def field_terms(model: VehicleModel, field: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """G V, C(V)V and D(V)V of a constant body twist V (6,) (module docstring), each (6,)."""
    v = np.asarray(field, dtype=float)
    m, j = np.asarray(model.translational_mass_kg, float), np.asarray(model.rotational_inertia_kg_m2, float)
    nu, om = v[:3], v[3:]
    gv = np.concatenate([m * nu, j * om])
    cv = np.concatenate([np.cross(om, m * nu), np.cross(om, j * om) + np.cross(nu, m * nu)])
    dv = np.asarray(model.drag, float) * np.abs(v) * v
    return gv, cv, dv


@record
class FieldVerdict(Record):
    """Conditions (i)–(ii) of the module docstring on one unit field V.

    Attributes
    ----------
    field : (6,)
        V (unit: m and rad per unit parameter).
    input : bool
        (i) G V ∈ S.
    connection : bool
        C(V)V ∈ S (Bullo–Lewis ∇_V V ∈ Y).
    drag : bool
        D(V)V ∈ S.
    forward : bool
        (i) and C(V)V + D(V)V ∈ S: the flow of V on a rest-to-rest law is flyable
        (restoring aside).
    """

    field: np.ndarray
    input: bool
    connection: bool
    drag: bool
    forward: bool

    @property
    def decoupling(self) -> bool:
        """Bullo and Lewis's decoupling condition with drag: (i), C(V)V ∈ S, D(V)V ∈ S."""
        return self.input and self.connection and self.drag


def judge_field(model: VehicleModel, span: WrenchSpan, field: np.ndarray) -> FieldVerdict:
    """The :class:`FieldVerdict` of a body twist V (6,), at :data:`FIELD_RTOL`."""
    v = np.asarray(field, dtype=float)
    gv, cv, dv = field_terms(model, v)

    def inside(w: np.ndarray, scale: np.ndarray) -> bool:
        ref = float(np.linalg.norm(scale)) or 1.0
        return bool(np.linalg.norm(span.complement.T @ w) <= FIELD_RTOL * ref)

    scale = np.abs(gv) + np.abs(cv) + np.abs(dv)
    return FieldVerdict(field=v, input=inside(gv, scale), connection=inside(cv, scale),
                        drag=inside(dv, scale), forward=inside(gv, scale) and inside(cv + dv, scale))


def _judge_fields(model: VehicleModel, span: WrenchSpan, fields: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """:func:`judge_field` of many fields (6, K) at once: (forward, decoupling), (K,) bool
    each (the same arithmetic, column by column)."""
    m = np.asarray(model.translational_mass_kg, float)[:, None]
    j = np.asarray(model.rotational_inertia_kg_m2, float)[:, None]
    nu, om = fields[:3], fields[3:]
    gv = np.concatenate([m * nu, j * om])
    cv = np.concatenate([np.cross(om, m * nu, axis=0),
                         np.cross(om, j * om, axis=0) + np.cross(nu, m * nu, axis=0)])
    dv = np.asarray(model.drag, float)[:, None] * np.abs(fields) * fields
    ref = np.linalg.norm(np.abs(gv) + np.abs(cv) + np.abs(dv), axis=0)
    ref = np.where(ref > 0.0, ref, 1.0)

    def inside(w: np.ndarray) -> np.ndarray:
        return np.linalg.norm(span.complement.T @ w, axis=0) <= FIELD_RTOL * ref

    i, c, dr = inside(gv), inside(cv), inside(dv)
    return i & inside(cv + dv), i & c & dr


def _null(matrix: np.ndarray) -> np.ndarray:
    """Orthonormal basis (k, d) of the null space of a (c, k) matrix (relative 1e-9)."""
    if matrix.shape[0] == 0:
        return np.eye(matrix.shape[1])
    _, s, vt = np.linalg.svd(matrix)
    rank = int(np.sum(s > 1e-9 * max(1.0, float(s.max(initial=0.0)))))
    return vt[rank:].T


@record
class MotionFamily(Record):
    """The fields of one kind (translations or rotations) that remain.

    Attributes
    ----------
    kind : {"translate", "rotate"}
    subspace : (3, d)
        Orthonormal basis of the body directions (translations) or axes (rotations) that
        satisfy (i); d = 0 when none does.
    directions : (3, k)
        The unit directions (axes) of the subspace that also satisfy (ii) forwards, from a
        scan of its unit sphere every degree (k ≤ 360 for d = 2; every one of them when
        ``all_forward``).
    all_forward : bool
        Every direction of the subspace is flyable forwards.
    all_decoupling : bool
        Every direction satisfies Bullo–Lewis's condition with drag (both directions).
    """

    kind: str
    subspace: np.ndarray
    directions: np.ndarray
    all_forward: bool
    all_decoupling: bool


def _scan(d: int) -> np.ndarray:
    """Unit vectors (d, k) of R^d every degree (d ≤ 3)."""
    if d == 1:
        return np.array([[1.0, -1.0]])
    a = np.radians(np.arange(360.0))
    if d == 2:
        return np.stack([np.cos(a), np.sin(a)])
    el = np.radians(np.arange(-89.0, 90.0, 2.0))
    az, e = np.meshgrid(np.radians(np.arange(0.0, 360.0, 2.0)), el)
    pts = np.stack([np.cos(e) * np.cos(az), np.cos(e) * np.sin(az), np.sin(e)]).reshape(3, -1)
    return np.concatenate([pts, [[0.0, 0.0], [0.0, 0.0], [1.0, -1.0]]], axis=1)


def motion_family(model: VehicleModel, span: WrenchSpan, kind: str) -> MotionFamily:
    """The translations (``kind="translate"``) or rotations (``"rotate"``) that remain."""
    rows = slice(0, 3) if kind == "translate" else slice(3, 6)
    g = np.asarray(model.generalized_mass, float)[rows]
    sub = _null(span.complement[rows].T * g[None, :])  # Bᵀ G V = 0 on the kind's rows
    d = sub.shape[1]
    if d == 0:
        return MotionFamily(kind, np.zeros((3, 0)), np.zeros((3, 0)), False, False)
    dirs = sub @ _scan(d)
    fields = np.zeros((6, dirs.shape[1]))
    fields[rows] = dirs
    keep, decoupling = _judge_fields(model, span, fields)
    found = dirs[:, keep]
    if d == 2 and span.complement.shape[1] == 1 and not keep.all():
        found = np.concatenate([found, _roots(model, span, sub, rows)], axis=1)
    if found.shape[1]:
        _, first = np.unique(np.round(found, 9).T, axis=0, return_index=True)
        found = found[:, np.sort(first)]
    return MotionFamily(kind, sub, found, bool(keep.all()), bool(np.all(decoupling)))


def _roots(model: VehicleModel, span: WrenchSpan, sub: np.ndarray, rows: slice) -> np.ndarray:
    """The isolated directions of a 2-dim subspace (3, 2) where (ii) holds, rank 5: the
    signed residual bᵀ(C(V)V + D(V)V) on the unit circle changes sign there (brentq)."""
    from scipy.optimize import brentq

    def residual(theta: float) -> float:
        v = np.zeros(6)
        v[rows] = sub @ np.array([math.cos(theta), math.sin(theta)])
        _, cv, dv = field_terms(model, v)
        return float(span.complement[:, 0] @ (cv + dv))

    grid = np.radians(np.arange(0.0, 361.0))
    values = [residual(a) for a in grid]
    out = []
    for a, b, fa, fb in zip(grid[:-1], grid[1:], values[:-1], values[1:]):
        if fa == 0.0 or fa * fb >= 0.0:
            continue
        theta = brentq(residual, a, b, xtol=1e-14)
        v = np.zeros(6)
        v[rows] = sub @ np.array([math.cos(theta), math.sin(theta)])
        if judge_field(model, span, v).forward:
            out.append(v[rows])
    return np.array(out).T.reshape(3, -1)


# --------------------------------------------------------------------------------------
# The mission: legs and poses
# --------------------------------------------------------------------------------------


@record
class LegNeed(Record):
    """Whether the working thrusters can fly one planned leg as planned.

    Attributes
    ----------
    index : int
        Its index in the plan.
    path : tuple
    label : str
    flyable : bool
    outside_n : (6,)
        The largest |component outside S| of its wrench over the leg (N, N·m).
    restoring_only : bool
        The wrench the motion itself needs is in S; only the restoring compensation along
        the path is not.
    """

    index: int
    path: tuple
    label: str
    flyable: bool
    outside_n: np.ndarray
    restoring_only: bool


def leg_times(leg: PlannedLeg, samples: int = LEG_SAMPLES) -> np.ndarray:
    """Times inside a leg where its wrench is judged: an even grid and the flow ends, (N,)."""
    t = np.linspace(leg.t0_s, leg.t1_s, samples)
    ends = [x for f in leg.flows for x in (f.t0_s, f.t1_s)]
    return np.unique(np.concatenate([t, np.clip(ends, leg.t0_s, leg.t1_s)]))


def leg_needs(model: VehicleModel, span: WrenchSpan, legs) -> list[LegNeed]:
    """The :class:`LegNeed` of every planned leg (its Eq. 15 wrench on :func:`leg_times`)."""
    legs = list(legs)
    if not legs:
        return []
    times = [leg_times(leg) for leg in legs]
    sigma, hold, _, sizes = legs_sigma_hold(model, legs, times)
    out, start = [], 0
    for leg, n in zip(legs, sizes.tolist()):
        s, h = sigma[:, start:start + n], hold[:, start:start + n]
        start += n
        off = np.max(np.abs(span.outside(s)), axis=1)
        motion_off = np.max(np.abs(span.outside(s - h)), axis=1)
        flyable = bool(np.all(off <= SPAN_TOL_N))
        out.append(LegNeed(leg.index, leg.path, leg.label, flyable, off,
                           (not flyable) and bool(np.all(motion_off <= SPAN_TOL_N))))
    return out


@record
class PoseHold(Record):
    """Whether a planned pose can be held at rest against the restoring wrench.

    Attributes
    ----------
    where : str
        ``start`` or ``end of <leg label>``.
    path : tuple
        The field path it belongs to (``("start",)`` or the leg's).
    position_m : (3,)
    attitude_rad : (3,)
    hold_n : (6,)
        −g(R), the wrench that holds it.
    held : bool
    """

    where: str
    path: tuple
    position_m: np.ndarray
    attitude_rad: np.ndarray
    hold_n: np.ndarray
    held: bool


def pose_holds(model: VehicleModel, span: WrenchSpan, plan: Plan) -> list[PoseHold]:
    """The start pose and every leg's end pose, each judged at rest."""
    poses = []
    if plan.legs:
        first = plan.legs[0]
        poses.append(("start", ("start",), first.start_rotation, first.start_position_m))
    for leg in plan.legs:
        rot, pos = leg.end_pose()
        poses.append((f"end of {leg.label}", leg.path, rot, pos))
    if not poses:
        return []
    rots = np.stack([p[2] for p in poses], axis=2)
    hold = hold_wrench(model, rots)
    held = span.contains(hold)
    att = euler_from_rotation(rots)
    return [PoseHold(w, path, np.asarray(pos, float), att[:, k], hold[:, k], bool(held[k]))
            for k, (w, path, _, pos) in enumerate(poses)]


@record
class MotionsReport(Record):
    """Everything :func:`analyse` finds for one mission (``odinc check``'s block)."""

    span: WrenchSpan
    translations: MotionFamily
    rotations: MotionFamily
    legs: tuple
    poses: tuple
    restoring: bool


def analyse(model: VehicleModel, layout: ThrusterLayout, plan: Plan) -> MotionsReport:
    """The span, the remaining translations and rotations, each leg and each pose."""
    span = wrench_span(layout)
    return MotionsReport(span, motion_family(model, span, "translate"),
                         motion_family(model, span, "rotate"), tuple(leg_needs(model, span, plan.legs)),
                         tuple(pose_holds(model, span, plan)), bool(model.restoring))


# --------------------------------------------------------------------------------------
# Text and JSON
# --------------------------------------------------------------------------------------


def _vec(v: np.ndarray, digits: int = 3) -> str:
    return "(" + ", ".join(f"{x:.{digits}g}" if abs(x) > 1e-12 else "0" for x in v) + ")"


def family_text(f: MotionFamily) -> str:
    what = "directions" if f.kind == "translate" else "axes"
    if f.subspace.shape[1] == 0:
        return f"{f.kind}: none (no body {what} with G V in the span)"
    if f.subspace.shape[1] == 3:
        base = f"every body {'direction' if f.kind == 'translate' else 'axis'}"
    else:
        base = f"body {what} in span{{{', '.join(_vec(c) for c in _canonical(f.subspace).T)}}}"
    if f.all_decoupling:
        return f"{f.kind}: {base}; all decoupling with drag and Coriolis"
    if f.all_forward:
        return f"{f.kind}: {base}; all flyable forwards (drag and Coriolis: not reversed)"
    k = f.directions.shape[1]
    if k == 0:
        return f"{f.kind}: {base}, but none with drag and Coriolis in the span"
    shown = ", ".join(_vec(f.directions[:, i]) for i in range(min(k, 4)))
    return (f"{f.kind}: {base}; with drag and Coriolis only {k} {what}: {shown}"
            f"{', ...' if k > 4 else ''}")


def _canonical(basis: np.ndarray) -> np.ndarray:
    """A readable basis of the same subspace: reduced row echelon of its transpose."""
    rows = basis.T.copy()
    piv = 0
    for col in range(rows.shape[1]):
        if piv == rows.shape[0]:
            break
        best = piv + int(np.argmax(np.abs(rows[piv:, col])))
        if abs(rows[best, col]) < 1e-9:
            continue
        rows[[piv, best]] = rows[[best, piv]]
        rows[piv] /= rows[piv, col]
        for r in range(rows.shape[0]):
            if r != piv:
                rows[r] -= rows[r, col] * rows[piv]
        piv += 1
    rows /= np.linalg.norm(rows, axis=1, keepdims=True)
    rows[np.abs(rows) < 1e-12] = 0.0
    return rows.T


def pose_text(pose: PoseHold) -> str:
    """``(x, y, z) m, (roll, pitch, yaw)°``."""
    p = ", ".join(f"{x:.3f}" for x in pose.position_m)
    a = ", ".join(f"{math.degrees(x):.1f}" for x in pose.attitude_rad)
    return f"({p}) m, ({a}) deg"


def hold_need_text(span: WrenchSpan, hold: np.ndarray) -> str:
    """``needs X = 0.445 N, Y = 0 N, M = 2.91 N·m``: the components the constraints tie."""
    tied = [k for k in range(6) if np.any(np.abs(span.complement[k]) > 1e-9)]
    units = ("N", "N", "N", "N·m", "N·m", "N·m")
    return "needs " + ", ".join(f"{WRENCH_COMPONENTS[k]} = {hold[k] + 0.0:.3g} {units[k]}"
                                for k in tied)


def constraint_text(constraints) -> str:
    """``X = 1.77·N``: the constraints with their products marked."""
    return ", ".join(re.sub(r"(\d) ([XYZKMN])\b", r"\1·\2", c) for c in constraints)


def report_lines(report: MotionsReport, label=lambda path: str(path)) -> list[str]:
    """The block ``odinc check`` prints (indented two spaces; each line ≤ 100 columns
    once wrapped by the CLI)."""
    s = report.span
    who = f"with {', '.join(s.failed)} failed" if s.failed else "with every thruster working"
    lines = [(f"motions {who}: rank {s.rank} of 6 (singular values below "
              f"{RANK_RTOL:g} of the largest are zero)")]
    lines.append("  wrenches: " + ("all of them" if s.rank == 6 else
                                  f"{constraint_text(s.constraints)} ({s.rank}-dim span)"))
    lines.append("  " + family_text(report.translations))
    lines.append("  " + family_text(report.rotations))
    bad_legs = [n for n in report.legs if not n.flyable]
    lines.append(f"  legs: {len(report.legs) - len(bad_legs)} of {len(report.legs)} flyable as planned")
    for n in bad_legs[:5]:
        why = ("the restoring compensation along it" if n.restoring_only
               else "its wrench")
        comps = ", ".join(f"{WRENCH_COMPONENTS[k]} {n.outside_n[k]:.3g}" for k in range(6)
                          if n.outside_n[k] > SPAN_TOL_N)
        lines.append(f"    {n.label}: {why} leaves the span ({comps})")
    if len(bad_legs) > 5:
        lines.append(f"    and {len(bad_legs) - 5} more")
    if not report.restoring:
        lines.append(f"  poses: {len(report.poses)} planned, restoring: ignore (nothing to hold)")
        return lines
    unheld = [p for p in report.poses if not p.held]
    lines.append(f"  poses: {len(report.poses) - len(unheld)} of {len(report.poses)} "
                 "held at rest against the restoring wrench")
    for p in unheld[:5]:
        lines.append(f"    {p.where} {pose_text(p)}: {hold_need_text(s, p.hold_n)}")
    if len(unheld) > 5:
        lines.append(f"    and {len(unheld) - 5} more")
    return lines


def report_json(report: MotionsReport) -> dict:
    """``thrusters.motions`` of the JSON outputs."""
    from odinc.errors import format_path

    s = report.span

    def fam(f: MotionFamily) -> dict:
        return {"subspace": _canonical(f.subspace).T.round(12).tolist() if f.subspace.size else [],
                "all_decoupling": f.all_decoupling, "all_forward": f.all_forward,
                "directions_scanned_ok": int(f.directions.shape[1])}

    return {
        "failed": list(s.failed), "rank": s.rank, "rank_rtol": RANK_RTOL,
        "singular_values": [float(x) for x in s.singular_values],
        "constraints": list(s.constraints), "lost": list(s.lost),
        "span_basis": s.basis.T.round(12).tolist(),
        "translate": fam(report.translations), "rotate": fam(report.rotations),
        "legs": [{"field": format_path(n.path), "label": n.label, "flyable": n.flyable,
                  "outside": [float(x) for x in n.outside_n], "restoring_only": n.restoring_only}
                 for n in report.legs],
        "poses": [{"where": p.where, "field": format_path(p.path),
                   "position_m": [float(x) for x in p.position_m],
                   "attitude_deg": [math.degrees(float(x)) for x in p.attitude_rad],
                   "hold": [float(x) for x in p.hold_n], "held": p.held or not report.restoring}
                  for p in report.poses],
    }


def legs_motions(mission: MissionRecord, model: VehicleModel, layout: ThrusterLayout) -> MotionsReport:
    """:func:`analyse` of a mission's legs as planned (``auto`` legs at their least
    durations: which motions remain does not depend on a leg's duration, module
    docstring), for the vehicle ``model`` with the thrusters ``layout``
    (:func:`odinc.compiler.pipeline.mission_motions` reads them from a mission)."""
    from odinc.compiler.auto.duration import with_durations
    from odinc.compiler.plan.planner import plan_mission
    from odinc.mission.limits import auto_legs

    least = {path: leg.least_duration_s() for path, leg in auto_legs(mission.legs)}
    plan = plan_mission(with_durations(mission, least) if least else mission)
    return analyse(model, layout, plan)
