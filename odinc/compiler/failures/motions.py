"""The geometry of ``lost_dof: replan`` (:mod:`odinc.compiler.failures.replan`): the rotation axes
that remain, the angles that turn a translation into the span, and a relative rotation
split into rotations about remaining axes (z–d–z Euler angles and the like).

Conditions (i) and (ii) are those of :mod:`odinc.compiler.failures.capability`; every candidate
these give is planned and judged on its own wrench by the caller.
"""

from __future__ import annotations

import math

import numpy as np

from odinc.compiler.failures.capability import MotionFamily, WrenchSpan, judge_field
from odinc.model.dynamics import VehicleModel
from odinc.model.kinematics import rotation_exp, rotation_log


def axis_rotation(axis: np.ndarray, angle: float) -> np.ndarray:
    return rotation_exp(np.asarray(axis, float) * angle)


# --------------------------------------------------------------------------------------
# The axes that remain and the angles that make a translation fly
# --------------------------------------------------------------------------------------


def axes(model: VehicleModel, span: WrenchSpan, rotations: MotionFamily) -> list[np.ndarray]:
    """Remaining rotation axes to build rotations from: body z, x, y when they remain
    (either sense), then the isolated ones the analysis found."""
    out: list[np.ndarray] = []
    for e in np.eye(3)[[2, 0, 1]]:
        for s in (1.0, -1.0):
            if judge_field(model, span, np.concatenate([np.zeros(3), s * e])).forward:
                out.append(e)
                break
    if not rotations.all_forward:
        for k in range(rotations.directions.shape[1]):
            d = rotations.directions[:, k]
            if all(abs(abs(float(d @ a)) - 1.0) > 1e-9 for a in out):
                out.append(d)
    return out


def forward_angle(model, span, axis: np.ndarray, angle: float) -> float | None:
    """``angle`` about ``axis``, or the same rotation the long way round (angle ∓ 2π),
    whichever is flyable forwards (condition (ii)); None when neither is."""
    for a in (angle, angle - math.copysign(2.0 * math.pi, angle)):
        if judge_field(model, span, np.concatenate([np.zeros(3), axis * math.copysign(1.0, a)])).forward:
            return a
    return None


def translation_normals(model: VehicleModel, span: WrenchSpan) -> np.ndarray:
    """(3, c): body translations ν with Nᵀν ≠ 0 have G(ν, 0) outside S (condition (i))."""
    m = np.asarray(model.translational_mass_kg, float)
    rows = span.complement[:3].T * m[None, :]  # (6 − rank, 3)
    if not np.any(rows):
        return np.zeros((3, 0))
    _, s, vt = np.linalg.svd(rows)
    rank = int(np.sum(s > 1e-9 * s.max()))
    return vt[:rank].T


def angles(normals: np.ndarray, axis: np.ndarray, body: list, earth: list,
            rotation: np.ndarray) -> list[float]:
    """Angles ψ (rad, smallest |ψ| first) with every translation allowed by (i) in the
    body turned by Rot(axis, ψ): body flows δ → Rot(a, ψ)ᵀδ, earth flows Δ → (R₀Rot)ᵀΔ."""
    from scipy.optimize import brentq

    vectors = [v for v in list(body) + [rotation.T @ d for d in earth] if np.linalg.norm(v) > 0.0]
    if not vectors or normals.shape[1] == 0:
        return []
    scale = max(float(np.linalg.norm(v)) for v in vectors)

    def components(psi: float) -> np.ndarray:
        r = axis_rotation(axis, psi).T
        return np.concatenate([normals.T @ (r @ v) for v in vectors]) / scale

    # The roots of one component that is not identically zero on the circle (a sinusoid in
    # ψ, so brentq brackets them on a 0.5° grid), then every component checked there.
    grid = np.radians(np.arange(-180.0, 180.5, 0.5))
    values = np.array([components(p) for p in grid])  # (G, C)
    found: list[float] = []
    live = np.flatnonzero(np.max(np.abs(values), axis=0) > 1e-12)
    if live.size == 0:
        return []
    c = int(live[0])

    def g(psi: float) -> float:
        return float(components(psi)[c])

    roots = [float(p) for p, v in zip(grid, values[:, c]) if v == 0.0]
    for a, b, fa, fb in zip(grid[:-1], grid[1:], values[:-1, c], values[1:, c]):
        if fa * fb < 0.0:
            roots.append(brentq(g, a, b, xtol=1e-15))
    for root in roots:
        psi = math.remainder(root, 2.0 * math.pi)
        if (float(np.max(np.abs(components(psi)))) <= 1e-12
                and all(abs(math.remainder(psi - f, 2 * math.pi)) > 1e-9 for f in found)):
            found.append(psi)
    return sorted(found, key=abs)


def decompositions(model, span, axes: list[np.ndarray], q: np.ndarray) -> list[list[tuple]]:
    """Ways to turn by Q (body frame) with remaining axes, each a list of (axis, angle)."""
    from scipy.optimize import least_squares

    out: list[list[tuple]] = []
    log = rotation_log(q)
    angle = float(np.linalg.norm(log))
    if angle < 1e-12:
        return [[]]
    own = log / angle
    a = forward_angle(model, span, own, angle)
    if a is not None:
        out.append([(own, a)])
    for i, u in enumerate(axes):
        for j, w in enumerate(axes):
            if i == j:
                continue

            def residual(x, u=u, w=w):
                return (axis_rotation(u, x[0]) @ axis_rotation(w, x[1]) @ axis_rotation(u, x[2]) - q).ravel()

            best = None
            for x0 in ([0.0, angle, 0.0], [0.5, 0.5, -0.5], [-1.0, 1.0, 1.0], [1.5, -1.0, -1.5],
                       [math.pi / 2, math.pi / 2, -math.pi / 2]):
                sol = least_squares(residual, x0, xtol=1e-15, ftol=1e-15, gtol=1e-15)
                if np.max(np.abs(sol.fun)) < 1e-11:
                    x = [math.remainder(v, 2 * math.pi) for v in sol.x]
                    if best is None or sum(map(abs, x)) < sum(map(abs, best)):
                        best = x
            if best is None:
                continue
            parts: list[tuple] = []
            for axis, th in ((u, best[0]), (w, best[1]), (u, best[2])):
                if abs(th) < 1e-12:
                    continue
                fa = forward_angle(model, span, axis, th)
                if fa is None:
                    break
                parts.append((axis, fa))
            else:
                out.append(parts)
    return out
