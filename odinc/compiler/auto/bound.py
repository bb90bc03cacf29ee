"""A lower bound, in closed form, on the duration ``duration_s: auto`` chooses for a
``translate`` leg (issue #13: a mission that its auto durations take over a size limit is
refused before any leg is solved).

Why it is a lower bound (the criterion is :func:`odinc.compiler.auto.duration._shortest_duration`'s):

1. *The control is known in closed form.* Along a translate of length L in the body
   direction e (an earth-frame one: e = R₀ᵀ d, its attitude R₀ constant), the body
   velocity is e L s′(u)/T and the acceleration e L s″(u)/T², u = t/T, with the profile's
   s (cubic or quintic). Eq. 15 in coordinates (:func:`odinc.model.dynamics.inverse_dynamics`)
   with no angular velocity is σ = G v̇ + D|v|v − (ν × Mν) + σ_hold: linear in v̇,
   homogeneous of degree 2 in v, and the hold wrench σ_hold of R₀. So
   σ(u) = σ_hold + (L s″(u) A + L² s′(u)² B) / T², with A = σ(0, e) − σ_hold and
   B = σ(e, 0) − σ_hold (velocity, acceleration) evaluated once.
2. *Its breakpoints are known.* The drive (σ − σ_hold)·V̂, V̂ = (e, 0), is
   (L/T²) g(u), g = m_e s″ + L d_e s′², m_e = Σ M_j e_j² > 0, d_e = Σ D_j |e_j|³ ≥ 0. For
   both profiles g > 0 on (0, ½), g(½) ≥ 0, and g strictly decreases on (½, 1) to g(1⁻) < 0
   (cubic: g′ = −12 m_e + 72 L d_e u(1−u)(1−2u); quintic: g = 60u(1−u) h(u) with
   h = m_e(1−2u) + 15 L d_e u³(1−u)³ and h′ < 0 there), so it changes sign exactly once,
   at u_r, with a non-zero slope. The scan of :func:`odinc.compiler.schedule.plateaus.drive_roots`
   samples the drive at u_k = k / :data:`~odinc.compiler.schedule.plateaus.ROOT_SCAN_SAMPLES`;
   where |g(u_k)| is above :data:`_SURE` of its largest value (and, the drive being
   L g / T² less the hold wrench it subtracts, far above that subtraction's rounding:
   durations up to ``valid_s``), the plan's drive has the sign of g there. Between the
   last such sample before u_r and the first after it, with at most one sample in
   between, the scan sees exactly one sign change, whose refined root stays in its
   bracket and is neither snapped (no flow boundary inside) nor dropped (no other root
   within END_GUARD, the window away from the ends): the plan at any such T has a
   breakpoint p in that window [u_a, u_b]. The leg's end is always a breakpoint.
3. *The allowed wrenches are convex.* Under ``pinv`` a plateau fits when every thrust of
   the fixed linear map ζ = T_w⁺ w is within (1 − margin + 1e-12) of its range; under
   ``bounded`` when w = T_w ζ + r with ζ in the shrunken ranges and |r| ≤
   :data:`~odinc.compiler.thrusts.allocation.REACH_TOLERANCE`. Both sets S are convex, and the mean
   of σ over [0, p], [p, 1] or [0, 1] (p a breakpoint) is a mean of plateaus weighted by
   their lengths: in S whenever the chosen duration fits (it always does: the
   bisection's upper end and the speed-limited least duration are confirmed on the
   planned leg).
4. *So*, for each linear constraint ℓ·w ≤ c of S (pinv: each thrust's two limits; bounded:
   the support function in a few directions, a relaxation), the mean
   σ_hold + q(p)/T² must satisfy it: T² ≥ ℓ·q(p) / (c − ℓ·σ_hold) wherever both are > 0.
   q(p) = L α(p) A + L² β(p) B with α = s′(p)/p, β = I(p)/p on [0, p] (I = ∫₀ᵖ s′²) and
   α = −s′(p)/(1−p), β = (I(1) − I(p))/(1 − p) on [p, 1]; over the window of p they are
   enclosed by intervals (s′ is unimodal, I increasing), and the least ℓ·q is taken.
   A chosen duration above ``valid_s`` is above min(that bound, ``valid_s``) anyway.

The bound is then lowered by :data:`_SAFETY` (rounding of the plateaus, the pinv map and
these sums is ~1e-15 of them) and never below the schema's least duration. It is not used
(the least duration instead) where the hold alone breaks a limit, where it exceeds one day
(the solver refuses those legs with its own message), or for rotate and twist legs.
"""

from __future__ import annotations

import math

import numpy as np

from odinc.compiler.schedule.plateaus import ROOT_SCAN_SAMPLES
from odinc.mission.limits import MAX_DURATION_S
from odinc.model.dynamics import VehicleModel, hold_wrench, inverse_dynamics
from odinc.model.thrusters import ThrusterLayout, factorise

#: A scan sample whose |g| is above this fraction of the largest has the sign of g in the
#: plan's drive too (its rounding is ~1e-15 of the largest; see _valid_s for the hold's).
_SURE = 1e-6
#: The bound is lowered by this fraction (far above the rounding it covers).
_SAFETY = 1e-6
#: Slack added to every limit, relative to its scale (rounding of ℓ·σ_hold and the limits).
_SLACK = 1e-9


def _profile(profile: str):
    """(s′(u), I(u) = ∫₀ᵘ s′², I(1)) of a rest-to-rest time law (planning.time_law)."""
    if profile == "cubic":
        def ds(u):
            return 6.0 * u * (1.0 - u)

        def integral(u):
            return 36.0 * (u**3 / 3.0 - u**4 / 2.0 + u**5 / 5.0)
        return ds, integral, 1.2
    if profile == "quintic":
        def ds(u):
            return 30.0 * u * u * (1.0 - u) ** 2

        def integral(u):
            return 900.0 * (u**5 / 5.0 - 2.0 * u**6 / 3.0 + 6.0 * u**7 / 7.0 - u**8 / 2.0 + u**9 / 9.0)
        return ds, integral, 900.0 / 630.0
    raise ValueError(f"unknown time law {profile!r}")


def _g(profile: str, m_e: float, l_d_e: float, u):
    """g(u) = m_e s″(u) + L d_e s′(u)², the drive's shape (see the module); u float or array."""
    if profile == "cubic":
        return m_e * (6.0 - 12.0 * u) + l_d_e * (6.0 * u * (1.0 - u)) ** 2
    return m_e * 60.0 * u * (1.0 - u) * (1.0 - 2.0 * u) + l_d_e * (30.0 * u * u * (1.0 - u) ** 2) ** 2


def _drive_window(profile: str, m_e: float, l_d_e: float) -> tuple[float, float, float] | None:
    """(u_a, u_b, |g| at the nearer of them): the scan samples that surely bracket the
    drive's one sign change u_r ∈ [½, 1) (see the module), or None when that cannot be
    told (a sample within 1e-6 of the largest |g| on each side of u_r, or more than one
    between them)."""
    lo, hi = 0.5, 1.0
    for _ in range(80):  # bisection: g(lo) ≥ 0 > g(hi)
        mid = 0.5 * (lo + hi)
        if _g(profile, m_e, l_d_e, mid) > 0.0:
            lo = mid
        else:
            hi = mid
    u = np.linspace(0.0, 1.0, ROOT_SCAN_SAMPLES + 1)  # the scan's samples, u = t/T
    g = _g(profile, m_e, l_d_e, u)
    sure = np.abs(g) > _SURE * np.max(np.abs(g))
    left = u[sure & (u < lo - 1e-9) & (g > 0.0)]
    right = u[sure & (u > hi + 1e-9) & (g < 0.0)]
    if not (left.size and right.size):
        return None
    u_a, u_b = float(left.max()), float(right.min())
    if np.count_nonzero((u > u_a) & (u < u_b)) > 1:
        return None  # two unsure samples between: the scan might find three changes
    return u_a, u_b, float(min(abs(_g(profile, m_e, l_d_e, u_a)), abs(_g(profile, m_e, l_d_e, u_b))))


def _constraints(layout: ThrusterLayout, box: ThrusterLayout, method: str, margin: float,
                 directions: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Half-spaces ℓ·w ≤ c that every fitting plateau w satisfies: (ℓ (K, 6), c (K,),
    scale (K,) of each limit for the slack)."""
    working = layout.working
    matrix = layout.thrust_matrix[:, working]
    if method == "pinv":
        pinv = factorise(matrix).pinv  # the map allocate_pinv applies, (n_w, 6)
        keep = 1.0 - margin + 1e-12
        high = keep * np.maximum(layout.thrust_max_n[working], 0.0)
        low = keep * np.minimum(layout.thrust_min_n[working], 0.0)
        rows = np.concatenate([pinv, -pinv])
        limits = np.concatenate([high, -low])
        return rows, limits, np.abs(limits) + np.abs(rows).sum(axis=1)
    low, high = box.thrust_min_n[working], box.thrust_max_n[working]
    g = directions @ matrix  # (K, n_w)
    support = np.maximum(g * high, g * low).sum(axis=1) + 1e-6 * np.abs(directions).sum(axis=1)
    return directions, support, np.abs(g).sum(axis=1) * np.maximum(np.abs(high), np.abs(low)).max(initial=0.0)


def translate_lower_bound_s(leg, rotation: np.ndarray, default_profile: str, model: VehicleModel,
                            layout: ThrusterLayout, box: ThrusterLayout, method: str,
                            margin: float) -> float:
    """A duration, s, that the ``auto`` duration of this leg is never below (see the module).

    Parameters
    ----------
    leg : a translate leg's model; rotate or twist (these get their least duration)
    rotation : (3, 3)
        Its start attitude (body to earth).
    default_profile : {"cubic", "quintic"}
        The mission's time law, for a leg that names none.
    box : ThrusterLayout
        ``layout`` with its ranges shrunk by the margin (the ``bounded`` criterion's).
    method : {"pinv", "bounded"}
    """
    least = leg.least_duration_s()
    if leg.kind != "translate":
        return least
    delta = np.array(leg.delta_m, dtype=float)
    length = float(np.linalg.norm(delta))
    e = delta / length if leg.frame == "body" else rotation.T @ (delta / length)
    rot = rotation[:, :, None]
    unit = np.concatenate([e, np.zeros(3)])[:, None]
    hold = hold_wrench(model, rot)[:, 0]
    a = inverse_dynamics(model, rot, np.zeros((6, 1)), unit)[:, 0] - hold  # per unit s″ L / T²
    b = inverse_dynamics(model, rot, unit, np.zeros((6, 1)))[:, 0] - hold  # per unit s′² L² / T²
    m_e, d_e = float(e @ a[:3]), float(e @ b[:3])
    if not (m_e > 0.0 and d_e >= 0.0):
        return least  # not the structure the bound rests on
    profile = leg.profile or default_profile
    ds, integral, i1 = _profile(profile)
    window = _drive_window(profile, m_e, length * d_e)
    # (α, β) enclosures of the means: whole leg exactly, [0, p] and [p, 1] over the window
    means = [((0.0, 0.0), (i1, i1))]
    valid_s = math.inf  # the window's bound holds for chosen durations up to this
    if window is not None and 0.25 < window[0] and window[1] < 1.0 - 1e-3:
        lo_p, hi_p = window[0] - 1e-12, window[1] + 1e-12  # the samples' t/T round
        # The plan's drive is L g / T² plus rounding of ~1e-16 of the hold wrench it
        # subtracts: the window's samples keep their sign while L |g| / T² is far above.
        held = float(np.abs(hold).sum())
        if held > 0.0:
            valid_s = math.sqrt(length * window[2] / (1e3 * np.finfo(float).eps * held))
        ds_min = min(ds(lo_p), ds(hi_p))
        ds_max = ds(0.5) if lo_p <= 0.5 <= hi_p else max(ds(lo_p), ds(hi_p))
        i_lo, i_hi = integral(lo_p), integral(hi_p)
        means.append(((ds_min / hi_p, ds_max / lo_p), (i_lo / hi_p, i_hi / lo_p)))
        means.append(((-ds_max / (1.0 - hi_p), -ds_min / (1.0 - lo_p)),
                      ((i1 - i_hi) / (1.0 - lo_p), (i1 - i_lo) / (1.0 - hi_p))))
    directions = np.concatenate([np.eye(6), -np.eye(6)] + [
        (s * v / np.linalg.norm(v))[None, :] for v in (a, b, length * a + length**2 * b)
        if np.linalg.norm(v) > 0.0 for s in (1.0, -1.0)])
    rows, limits, scale = _constraints(layout, box, method, margin, directions)
    room = limits + _SLACK * (scale + np.abs(rows) @ np.abs(hold)) - rows @ hold
    la, lb = length * (rows @ a), length**2 * (rows @ b)
    need_t2 = [0.0, 0.0]  # from the whole leg, from the window
    for j, ((alpha_lo, alpha_hi), (beta_lo, beta_hi)) in enumerate(means):
        push = np.where(la >= 0.0, la * alpha_lo, la * alpha_hi) + np.where(lb >= 0.0, lb * beta_lo, lb * beta_hi)
        if np.any((room <= 0.0) & (push > 0.0)):
            return least  # the hold alone breaks a limit: no duration fits (the solver says so)
        ok = (room > 0.0) & (push > 0.0)
        if np.any(ok):
            need_t2[min(j, 1)] = max(need_t2[min(j, 1)], float(np.max(push[ok] / room[ok])))
    # a chosen duration above valid_s is above the bound anyway
    bound = max(math.sqrt(need_t2[0]), min(math.sqrt(need_t2[1]), valid_s)) * (1.0 - _SAFETY)
    if not bound <= MAX_DURATION_S:
        return least  # nothing fits within a day: the solver refuses the leg itself
    return max(least, bound)
