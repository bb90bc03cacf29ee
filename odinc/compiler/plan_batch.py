"""The planned states of many legs in one vectorised pass (issue #12).

:meth:`odinc.compiler.planning.PlannedLeg.state` evaluates one leg; a mission of a thousand
legs asks for a few thousand such calls while its breakpoints are found, each costing more
in numpy's per-call overhead than in arithmetic. :func:`legs_state` evaluates the
closed-form legs (Eq. 14's flows that commute: g = g0 · exp(Σ s_k ξ_k) + Σ s_j Δ_j) of a
batch together: the time laws, the flow sums and exp on SE(3) run once over every leg's
samples; only the products with each leg's start pose stay per leg. Every operation is
the one of ``PlannedLeg.state`` on the same values, elementwise, and the per-leg products
get the same (contiguous) arrays, so each leg's state is the same, bit for bit.
Numerically integrated legs (non-commuting ``parallel`` members) and legs without flows
are evaluated one by one.
"""

from __future__ import annotations

import numpy as np

from odinc.compiler.planning import PlannedLeg, time_law
from odinc.model.kinematics import se3_exp


def legs_state(legs, times) -> list[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]]:
    """``[leg.state(t) for leg, t in zip(legs, times)]``, the closed-form legs together.

    Parameters
    ----------
    legs : sequence of PlannedLeg, length L
    times : sequence of L arrays (N_l,)

    Returns
    -------
    list of L (rotation (3, 3, N_l), position_m (3, N_l), velocity (6, N_l),
    acceleration (6, N_l))
    """
    out: list = [None] * len(legs)
    batch = []
    for i, leg in enumerate(legs):
        if leg.flows and leg.closed_form:
            batch.append(i)
        else:
            out[i] = leg.state(times[i])
    if batch:
        for i, state in zip(batch, _closed_form_states([legs[i] for i in batch], [times[i] for i in batch])):
            out[i] = state
    return out


def legs_end_pose(legs) -> list[tuple[np.ndarray, np.ndarray]]:
    """``[leg.end_pose() for leg in legs]`` (rotation (3, 3), position (3,)), the
    closed-form legs' states at their ends in one pass (:func:`legs_state`, bit for bit)."""
    states = legs_state(legs, [np.array([leg.t1_s]) for leg in legs])
    return [(leg.settle_rotation if leg.settle_rotation is not None else rot[:, :, 0], pos[:, 0])
            for leg, (rot, pos, _, _) in zip(legs, states)]


def _closed_form_states(legs: list[PlannedLeg], times: list) -> list:
    ts = [np.atleast_1d(np.asarray(t, dtype=float)) for t in times]
    sizes = np.array([t.size for t in ts])
    ends = np.cumsum(sizes)
    starts = ends - sizes
    t = np.clip(np.concatenate(ts), np.repeat([leg.t0_s for leg in legs], sizes),
                np.repeat([leg.t1_s for leg in legs], sizes))
    n = t.size
    body, body_vel, body_acc = np.zeros((6, n)), np.zeros((6, n)), np.zeros((6, n))
    earth, earth_vel, earth_acc = np.zeros((3, n)), np.zeros((3, n)), np.zeros((3, n))
    # Flow slot m: the m-th flow of every leg that has one, summed in each leg's order.
    for m in range(max(len(leg.flows) for leg in legs)):
        having = [j for j, leg in enumerate(legs) if len(leg.flows) > m]
        flows = [legs[j].flows[m] for j in having]
        counts = sizes[having]
        idx = _ranges(starts[having], counts)
        t0 = np.repeat([f.t0_s for f in flows], counts)
        dur = np.repeat([f.duration_s for f in flows], counts)
        dur2 = np.repeat([f.duration_s**2 for f in flows], counts)  # as Flow.parameter squares it
        u_raw = (t[idx] - t0) / dur
        u = np.clip(u_raw, 0.0, 1.0)
        s, ds, dds = np.empty(idx.size), np.empty(idx.size), np.empty(idx.size)
        profile = np.repeat([f.profile for f in flows], counts)
        for name in sorted({f.profile for f in flows}):
            sel = profile == name
            s[sel], ds[sel], dds[sel] = time_law(name, u[sel])
        inside = (u_raw >= 0.0) & (u_raw <= 1.0)
        sd = np.where(inside, ds / dur, 0.0)
        sdd = np.where(inside, dds / dur2, 0.0)
        vec = np.repeat(np.array([f.vector for f in flows]).T, counts, axis=1)  # (6, n_m)
        on_body = np.repeat([f.frame == "body" for f in flows], counts)
        b, e = idx[on_body], idx[~on_body]
        if b.size:
            vb = vec[:, on_body]
            body[:, b] += vb * s[on_body]
            body_vel[:, b] += vb * sd[on_body]
            body_acc[:, b] += vb * sdd[on_body]
        if e.size:
            ve = vec[:3, ~on_body]
            earth[:, e] += ve * s[~on_body]
            earth_vel[:, e] += ve * sd[~on_body]
            earth_acc[:, e] += ve * sdd[~on_body]
    nonzero = np.any(body[3:] != 0.0, axis=0)
    if np.all(sizes > 0):
        rotating = np.logical_or.reduceat(nonzero, starts).tolist()
    else:  # reduceat needs no empty segment
        rotating = [bool(np.any(nonzero[a:b])) for a, b in zip(starts, ends)]
    turning = [j for j in range(len(legs)) if rotating[j]]
    rel_rot = rel_pos = None
    where = {}
    if turning:
        idx = _ranges(starts[turning], sizes[turning])
        rel_rot, rel_pos = se3_exp(body[:, idx])
        at = 0
        for j in turning:
            where[j] = slice(at, at + sizes[j])
            at += sizes[j]
    out: list = [None] * len(legs)
    for j in turning:  # the rotations one leg at a time: einsum's sums as in PlannedLeg.state
        leg, cols, k = legs[j], slice(starts[j], ends[j]), int(sizes[j])
        assert rel_rot is not None and rel_pos is not None
        rot = np.einsum("ij,jkn->ikn", leg.start_rotation, np.ascontiguousarray(rel_rot[:, :, where[j]]))
        out[j] = _with_pose(leg, rot, np.ascontiguousarray(rel_pos[:, where[j]]), cols, earth,
                            body_vel, body_acc, earth_vel, earth_acc, k)
    # Pure translations, stacked by sample count: a stacked matmul is one BLAS product per
    # leg of the shapes PlannedLeg.state multiplies, so the same sums.
    still = [j for j in range(len(legs)) if not rotating[j]]
    for k in sorted({int(sizes[j]) for j in still}):
        group = [j for j in still if sizes[j] == k]
        idx = starts[group][:, None] + np.arange(k)[None, :]  # (L, k)

        def stack(a, rows=3, idx=idx):
            return np.ascontiguousarray(np.moveaxis(a[:rows][:, idx], 0, 1))  # (L, rows, k)

        r0 = np.array([legs[j].start_rotation for j in group])
        p0 = np.array([legs[j].start_position_m for j in group])
        pos = p0[:, :, None] + r0 @ stack(body) + stack(earth)
        r0t = np.swapaxes(r0, 1, 2)
        zeros = np.zeros((len(group), 3, k))
        vel = stack(body_vel, 6) + np.concatenate([r0t @ stack(earth_vel), zeros], axis=1)
        acc = stack(body_acc, 6) + np.concatenate([r0t @ stack(earth_acc), zeros], axis=1)
        rot = np.repeat(r0[:, :, :, None], k, axis=3)
        for i, j in enumerate(group):
            out[j] = (rot[i], pos[i], vel[i], acc[i])
    return out


def _ranges(starts: np.ndarray, counts: np.ndarray) -> np.ndarray:
    """``concatenate([arange(a, a + c) for a, c in zip(starts, counts)])``, vectorised."""
    total = int(np.sum(counts))
    before = np.cumsum(counts) - counts
    return np.arange(total) + np.repeat(starts - before, counts)


def _with_pose(leg: PlannedLeg, rot, rel_pos, cols, earth, body_vel, body_acc, earth_vel,
               earth_acc, k: int):
    """The rest of PlannedLeg.state's closed form for one leg."""
    r0 = leg.start_rotation
    pos = leg.start_position_m[:, None] + r0 @ rel_pos + np.ascontiguousarray(earth[:, cols])
    r0t = r0.T
    vel = np.ascontiguousarray(body_vel[:, cols]) + np.concatenate(
        [r0t @ np.ascontiguousarray(earth_vel[:, cols]), np.zeros((3, k))])
    acc = np.ascontiguousarray(body_acc[:, cols]) + np.concatenate(
        [r0t @ np.ascontiguousarray(earth_acc[:, cols]), np.zeros((3, k))])
    return rot, pos, vel, acc
