"""The planned states of many legs in one vectorised pass (issue #12).

:meth:`odinc.compiler.plan.flows.PlannedLeg.state` evaluates one leg; a mission of a thousand
legs asks for a few thousand such calls while its breakpoints are found, each costing more
in numpy's per-call overhead than in arithmetic. :func:`legs_state` evaluates the
closed-form legs (Eq. 14's flows that commute: g = g0 · exp(Σ s_k ξ_k) + Σ s_j Δ_j) of a
batch together: the time laws, the flow sums and exp on SE(3) run once over every leg's
samples; only the products with each leg's start pose stay per leg. Every operation is
the one of ``PlannedLeg.state`` on the same values, elementwise, and the per-leg products
get the same (contiguous) arrays, so each leg's state is the same, bit for bit.
Numerically integrated legs (non-commuting ``parallel`` members) and legs without flows
are evaluated one by one.

:func:`legs_motion` gives what the dynamics need (attitude, body velocity and
acceleration, no position) of a batch side by side; :func:`end_offsets` and
:func:`chain_legs` give planning the closed-form legs' motions relative to their starts in
one pass and chain their poses, with the products of ``PlannedLeg.end_pose``.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from odinc.compiler.plan.flows import PlannedLeg, time_law
from odinc.model.kinematics import rotation_exp, se3_exp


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


class _Sums:
    """The flow sums of a batch of closed-form legs (see :func:`_flow_sums`)."""

    def __init__(self, legs, times, cache: dict | None = None):
        (self.sizes, self.starts, self.ends, self.body, self.body_vel, self.body_acc,
         self.earth, self.earth_vel, self.earth_acc) = _flow_sums(legs, times, cache)
        nonzero = np.logical_or.reduce(self.body[3:] != 0.0, axis=0)
        if (self.sizes > 0).all():
            self.rotating = np.logical_or.reduceat(nonzero, self.starts).tolist()
        else:  # reduceat needs no empty segment
            self.rotating = [bool(np.any(nonzero[a:b])) for a, b in zip(self.starts, self.ends)]
        self.earthly = [any(f.frame != "body" for f in leg.flows) for leg in legs]


class Span(NamedTuple):
    """What a leg's motion relative to its start depends on: its flows and interval."""

    flows: tuple
    t0_s: float
    t1_s: float


def end_offsets(spans) -> list[tuple[np.ndarray | None, np.ndarray, np.ndarray]]:
    """The motion of each closed-form span over its whole interval, relative to its start
    pose, in one pass: ``(rel_rot, rel_pos, earth)``, with ``rel_rot`` (3, 3, 1) the
    rotation exp(Σ s_k Ω̂_k) (None for a translation), ``rel_pos`` (3, 1) the translation in
    the start frame and ``earth`` (3, 1) the earth-frame flows' sum, at ``t1_s``: the
    values PlannedLeg.state evaluates at its end, bit for bit (so the end pose is
    R0 · rel_rot, p0 + R0 · rel_pos + earth, with the same products)."""
    if not spans:
        return []
    sums = _Sums(list(spans), [np.array([s.t1_s]) for s in spans])
    turning = [j for j in range(len(spans)) if sums.rotating[j]]
    rel_rot = rel_pos = None
    if turning:
        rel_rot, rel_pos = se3_exp(sums.body[:, _ranges(sums.starts[turning], sums.sizes[turning])])
    out: list = []
    at = 0
    for j in range(len(spans)):
        earth = np.ascontiguousarray(sums.earth[:, j:j + 1])
        if sums.rotating[j]:
            assert rel_rot is not None and rel_pos is not None
            out.append((np.ascontiguousarray(rel_rot[:, :, at:at + 1]),
                        np.ascontiguousarray(rel_pos[:, at:at + 1]), earth))
            at += 1
        else:
            out.append((None, np.ascontiguousarray(sums.body[:3, j:j + 1]), earth))
    return out


def chain_legs(pending, rotation: np.ndarray, position_m: np.ndarray, out: list):
    """Plan closed-form legs one after the other from a pose: their motions relative to
    their starts in one pass (:func:`end_offsets`), then each leg's start pose the end pose
    of the one before, by the products of PlannedLeg.end_pose (bit for bit).

    Parameters
    ----------
    pending : list of (kind, path, index, t0_s, flows, duration_s, label)
    rotation : (3, 3)
    position_m : (3,)
        The pose the first starts from.
    out : list
        The PlannedLegs are appended to it.

    Returns
    -------
    (rotation (3, 3), position_m (3,))
        The pose the last ends at.
    """
    rot, pos = rotation, position_m
    moving = [p for p in pending if p[4]]
    offsets = iter(end_offsets([Span(tuple(p[4]), p[3], p[3] + p[5]) for p in moving]))
    for kind, path, index, t0, flows, duration, label in pending:
        out.append(PlannedLeg(index=index, path=path, kind=kind, label=label, t0_s=t0,
                              duration_s=duration, start_rotation=rot, start_position_m=pos,
                              flows=tuple(flows)))
        if not flows:  # at rest: the start pose (PlannedLeg.end_pose)
            rot, pos = rot[:, :, None].copy()[:, :, 0], pos[:, None].copy()[:, 0]
            continue
        rel_rot, rel_pos, earth = next(offsets)
        end_rot = (np.repeat(rot[:, :, None], 1, axis=2) if rel_rot is None
                   else np.einsum("ij,jkn->ikn", rot, rel_rot))
        rot, pos = end_rot[:, :, 0], (pos[:, None] + rot @ rel_pos + earth)[:, 0]
    return rot, pos


def legs_motion(legs, times, cache: dict | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The attitude, body velocity and body acceleration of many legs, each at its times,
    side by side in leg order: what the dynamics need, without the positions.

    Bit for bit the ``rotation``, ``velocity`` and ``acceleration`` of
    :func:`legs_state` (and so of PlannedLeg.state), laid out as their concatenation
    over the legs.

    Parameters
    ----------
    legs : sequence of PlannedLeg, length L
    times : sequence of L arrays (N_l,)
    cache : dict, optional
        Living while ``legs`` do, for what depends only on the legs and their sample
        counts (:func:`_flow_sums`); the drive-root refinement passes one.

    Returns
    -------
    rotation : (3, 3, N)
    velocity, acceleration : (6, N)
        N = Σ N_l.
    sizes : (L,) int
        N_l: leg l's columns are ``sizes[:l].sum()`` onwards.
    """
    ts = [np.atleast_1d(np.asarray(t, dtype=float)) for t in times]
    sizes = np.array([t.size for t in ts], dtype=int)
    ends = np.cumsum(sizes)
    starts = ends - sizes
    n = int(ends[-1]) if len(ts) else 0
    batch = [j for j, leg in enumerate(legs) if leg.flows and leg.closed_form]
    sub = [legs[j] for j in batch]
    sums = _Sums(sub, [ts[j] for j in batch], cache) if batch else None
    rot = np.empty((3, 3, n))
    if sums is not None and len(batch) == len(legs):
        # The usual case: every leg in closed form, the sums' columns the legs' own, and
        # the sums (fresh arrays) the velocities, with the earth flows' rates added in place.
        vel, acc = sums.body_vel, sums.body_acc
        for j in np.flatnonzero(sums.earthly).tolist():  # as PlannedLeg.state, see below
            cols = slice(starts[j], ends[j])
            _add_earth_rates(legs[j].start_rotation, vel[:, cols], sums.earth_vel[:, cols])
            _add_earth_rates(legs[j].start_rotation, acc[:, cols], sums.earth_acc[:, cols])
        _rotations(sub, sums, rot, starts, ends)
        return rot, vel, acc, sizes
    vel, acc = np.empty((6, n)), np.empty((6, n))
    for j, leg in enumerate(legs):
        cols = slice(starts[j], ends[j])
        if not leg.flows:  # as PlannedLeg.state: at rest at its start
            rot[:, :, cols] = leg.start_rotation[:, :, None]
            vel[:, cols] = 0.0
            acc[:, cols] = 0.0
        elif not leg.closed_form:
            rot[:, :, cols], _, vel[:, cols], acc[:, cols] = leg.state(ts[j])
    if sums is not None:
        for i, j in enumerate(batch):
            cols, own = slice(starts[j], ends[j]), slice(sums.starts[i], sums.ends[i])
            vel[:, cols] = sums.body_vel[:, own]
            acc[:, cols] = sums.body_acc[:, own]
            if sums.earthly[i]:  # as PlannedLeg.state: the earth flows' velocity turned into the body
                _add_earth_rates(legs[j].start_rotation, vel[:, cols], sums.earth_vel[:, own])
                _add_earth_rates(legs[j].start_rotation, acc[:, cols], sums.earth_acc[:, own])
            # (else: + the earth's +0 changes no bit)
        part = np.empty((3, 3, int(sums.ends[-1]) if len(sub) else 0))
        _rotations(sub, sums, part, sums.starts, sums.ends)
        for i, j in enumerate(batch):
            rot[:, :, starts[j]:ends[j]] = part[:, :, sums.starts[i]:sums.ends[i]]
    return rot, vel, acc, sizes


def _rotations(legs, sums: _Sums, out: np.ndarray, starts, ends) -> None:
    """Each closed-form leg's attitude R0 · exp(Σ s_k Ω̂_k) at its samples into ``out``
    (3, 3, N): the rotating legs' exponentials evaluated together, the products with R0
    one leg at a time (einsum's sums as in PlannedLeg.state); a translation keeps R0."""
    turning = [j for j in range(len(legs)) if sums.rotating[j]]
    if turning:
        rel = rotation_exp(sums.body[3:, _ranges(sums.starts[turning], sums.sizes[turning])])
        at = 0
        for j in turning:
            k = int(sums.sizes[j])
            out[:, :, starts[j]:ends[j]] = np.einsum(
                "ij,jkn->ikn", legs[j].start_rotation, np.ascontiguousarray(rel[:, :, at:at + k]))
            at += k
    for j in range(len(legs)):
        if not sums.rotating[j]:
            out[:, :, starts[j]:ends[j]] = legs[j].start_rotation[:, :, None]


#: Batches of at most this many samples keep their flow-slot plans in the caller's cache
#: (the refinement's few points, evaluated again and again on the same legs).
PLAN_CACHE_SAMPLES = 4096


#: The most (flow, sample) pairs one pass of :func:`_flow_sums` evaluates (about 330 bytes
#: each at its peak): a batch of more, e.g. a parallel of 2000 sequential members over
#: 60 000 samples, is summed in slices of its samples, which changes no value (each
#: sample's sums are elementwise) and keeps the memory near 90 MB instead of 24 GB.
FLOW_SAMPLES_PER_PASS = 1 << 18


def _flow_sums(legs: list[PlannedLeg], times: list, cache: dict | None = None):
    """:func:`_flow_sums_pass` over ``legs`` at ``times``, in slices of the samples of at most
    :data:`FLOW_SAMPLES_PER_PASS` (flow, sample) pairs each when there are more."""
    ts = [np.atleast_1d(np.asarray(t, dtype=float)) for t in times]
    flows = [max(1, len(leg.flows)) for leg in legs]
    if sum(f * t.size for f, t in zip(flows, ts)) <= FLOW_SAMPLES_PER_PASS:
        return _flow_sums_pass(legs, ts, cache)
    sizes = np.array([t.size for t in ts])
    ends = np.cumsum(sizes)
    starts = ends - sizes
    n = int(ends[-1])
    out = [np.zeros((6, n)) for _ in range(3)] + [np.zeros((3, n)) for _ in range(3)]
    at = 0  # the next sample (of all legs' side by side) to sum
    pending: list = []  # (leg, its times' slice) of the current pass
    budget = FLOW_SAMPLES_PER_PASS

    def flush() -> None:
        nonlocal at, budget
        if not pending:
            return
        part = _flow_sums_pass([leg for leg, _ in pending], [t for _, t in pending])
        width = int(part[2][-1])
        for whole, piece in zip(out, part[3:]):
            whole[:, at:at + width] = piece
        at += width
        pending.clear()
        budget = FLOW_SAMPLES_PER_PASS

    for leg, f, t in zip(legs, flows, ts):
        i = 0
        while i < t.size:
            take = min(t.size - i, max(1, budget // f))
            pending.append((leg, t[i:i + take]))
            budget -= take * f
            i += take
            if budget < f:
                flush()
    flush()
    return (sizes, starts, ends, *out)


def _flow_sums_pass(legs: list[PlannedLeg], times: list, cache: dict | None = None):
    """Σ s_k ξ_k of the body flows and Σ s_j Δ_j of the earth flows of every leg at its
    times, with their first two time derivatives, all legs' samples side by side: sizes,
    starts, ends (L,); body, body_vel, body_acc (6, N); earth, earth_vel, earth_acc (3, N).
    Each sum starts from +0 and adds the flows in the leg's order, as PlannedLeg.state does
    (so no entry is −0).

    ``cache`` (a dict that lives while ``legs`` do) keeps what depends only on the legs and
    their sample counts (:func:`_slot_plans`) for batches of at most
    :data:`PLAN_CACHE_SAMPLES` samples: the same arrays, so the same sums."""
    ts = [np.atleast_1d(np.asarray(t, dtype=float)) for t in times]
    sizes = np.array([t.size for t in ts])
    ends = np.cumsum(sizes)
    starts = ends - sizes
    n = int(ends[-1]) if len(ts) else 0
    if cache is not None and n <= PLAN_CACHE_SAMPLES:
        key = ("flow slots", tuple(map(id, legs)), sizes.tobytes())
        if key not in cache:
            cache[key] = _slot_plans(legs, sizes, starts, n)
        lower, upper, plans = cache[key]
    else:
        lower, upper, plans = _slot_plans(legs, sizes, starts, n)
    t = np.clip(np.concatenate(ts), lower, upper)
    body, body_vel, body_acc = np.zeros((6, n)), np.zeros((6, n)), np.zeros((6, n))
    earth, earth_vel, earth_acc = np.zeros((3, n)), np.zeros((3, n)), np.zeros((3, n))
    if not plans:
        return sizes, starts, ends, body, body_vel, body_acc, earth, earth_vel, earth_acc
    # The time laws of every slot in one pass (elementwise: each sample's s, ṡ, s̈ are the
    # same whichever samples are beside it), then each slot's products added in order.
    idx, t0, dur, dur2, names, profile, slots = plans
    u_raw = (t[idx] - t0) / dur
    u = np.clip(u_raw, 0.0, 1.0)
    if profile is None:
        s, ds, dds = time_law(names[0], u)
    else:
        s, ds, dds = np.empty(u.size), np.empty(u.size), np.empty(u.size)
        for name in names:
            sel = profile == name
            s[sel], ds[sel], dds[sel] = time_law(name, u[sel])
    inside = (u_raw >= 0.0) & (u_raw <= 1.0)
    sd = np.where(inside, ds / dur, 0.0)
    sdd = np.where(inside, dds / dur2, 0.0)
    for a, b, cols_m, body_part, earth_part in slots:
        s_m, sd_m, sdd_m = s[a:b], sd[a:b], sdd[a:b]
        for part, pos, vel, acc in ((body_part, body, body_vel, body_acc),
                                    (earth_part, earth, earth_vel, earth_acc)):
            if part is None:
                continue
            pick, cols, rows, vec = part
            if pick is None:  # every flow of the slot in this frame: no gather of the columns
                _add_to(pos, cols_m, vec, s_m, sd_m, sdd_m, vel, acc, rows)
            else:
                _add_to(pos, cols, vec, s_m[pick], sd_m[pick], sdd_m[pick], vel, acc, rows)
    return sizes, starts, ends, body, body_vel, body_acc, earth, earth_vel, earth_acc


def _slot_plans(legs: list[PlannedLeg], sizes: np.ndarray, starts: np.ndarray, n: int):
    """What :func:`_flow_sums` adds, known before the times: each leg's interval per sample
    (lower, upper (N,)) and the flow slots (the m-th flow of every leg that has one, added
    in each leg's order) side by side: the columns of every slot's samples, their flows'
    start, duration and its square, profiles; and per slot, its range in those, its
    columns and its vectors per sample, body and earth flows apart (``plans`` is () for
    legs without flows)."""
    lower = np.repeat([leg.t0_s for leg in legs], sizes)
    upper = np.repeat([leg.t1_s for leg in legs], sizes)
    columns, flows_all, counts_all, slots = [], [], [], []
    at = 0
    # Where every leg has a flow in the slot (slot 0 always), the slot covers every sample
    # in order and whole-array operations replace the gathers and scatters: the same values.
    for m in range(max(len(leg.flows) for leg in legs)):
        having = [j for j, leg in enumerate(legs) if len(leg.flows) > m]
        flows = [legs[j].flows[m] for j in having]
        counts = sizes[having]
        every = len(having) == len(legs)
        picked = np.arange(n) if every else _ranges(starts[having], counts)
        idx: slice | np.ndarray = slice(None) if every else picked
        size_m = picked.size
        columns.append(picked)
        flows_all += flows
        counts_all.append(counts)
        vectors = np.array([f.vector for f in flows]).T  # (6, L_m)
        on_body = np.array([f.frame == "body" for f in flows])
        parts: list[tuple | None] = []
        for mask, size in ((on_body, 6), (~on_body, 3)):  # the body flows, then the earth ones
            if not mask.any():
                parts.append(None)
                continue
            own = vectors[:size, mask]  # (size, flows of this frame)
            # A component no flow of the slot moves adds ±0 to a sum that is never −0: no
            # bit changes, so only the others are added.
            rows = np.flatnonzero(np.logical_or.reduce(own != 0.0, axis=1))
            pick = cols = None
            if not mask.all():
                pick = np.flatnonzero(np.repeat(mask, counts))
                cols = picked[pick]
            parts.append((pick, cols, rows.tolist(), np.repeat(own[rows], counts[mask], axis=1)))
        slots.append((at, at + size_m, idx, *parts))
        at += size_m
    if not slots:
        return lower, upper, ()
    counts = np.concatenate(counts_all)
    idx_all: slice | np.ndarray = (slice(None) if len(slots) == 1 and isinstance(slots[0][2], slice)
                                   else np.concatenate(columns))
    t0 = np.repeat([f.t0_s for f in flows_all], counts)
    dur = np.repeat([f.duration_s for f in flows_all], counts)
    dur2 = np.repeat([f.duration_s**2 for f in flows_all], counts)  # as Flow.parameter squares it
    names = sorted({f.profile for f in flows_all})
    profile = None if len(names) == 1 else np.repeat([f.profile for f in flows_all], counts)
    return lower, upper, (idx_all, t0, dur, dur2, names, profile, slots)


def _closed_form_states(legs: list[PlannedLeg], times: list) -> list:
    sums = _Sums(legs, times)
    sizes, starts, ends, rotating, earthly = sums.sizes, sums.starts, sums.ends, sums.rotating, sums.earthly
    body, body_vel, body_acc = sums.body, sums.body_vel, sums.body_acc
    earth, earth_vel, earth_acc = sums.earth, sums.earth_vel, sums.earth_acc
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
        leg, cols = legs[j], slice(starts[j], ends[j])
        assert rel_rot is not None and rel_pos is not None
        rot = np.einsum("ij,jkn->ikn", leg.start_rotation, np.ascontiguousarray(rel_rot[:, :, where[j]]))
        out[j] = _with_pose(leg, rot, np.ascontiguousarray(rel_pos[:, where[j]]), cols, earth,
                            body_vel, body_acc, earth_vel, earth_acc)
    # Pure translations, stacked by sample count: a stacked matmul is one BLAS product per
    # leg of the shapes PlannedLeg.state multiplies, so the same sums.
    still = [j for j in range(len(legs)) if not rotating[j]]
    for k in sorted({int(sizes[j]) for j in still}):
        group = [j for j in still if sizes[j] == k]
        idx = starts[group][:, None] + np.arange(k)[None, :]  # (L, k)

        def stack(a, rows=3, idx=idx):
            return np.ascontiguousarray(np.moveaxis(np.take(a[:rows], idx, axis=1), 0, 1))  # (L, rows, k)

        r0 = np.array([legs[j].start_rotation for j in group])
        p0 = np.array([legs[j].start_position_m for j in group])
        if any(earthly[j] for j in group):
            pos = p0[:, :, None] + r0 @ stack(body) + stack(earth)
            r0t = np.swapaxes(r0, 1, 2)
            zeros = np.zeros((len(group), 3, k))
            vel = stack(body_vel, 6) + np.concatenate([r0t @ stack(earth_vel), zeros], axis=1)
            acc = stack(body_acc, 6) + np.concatenate([r0t @ stack(earth_acc), zeros], axis=1)
        else:  # earth's columns are +0: adding them changes no bit of a sum made from +0
            pos = p0[:, :, None] + r0 @ stack(body) + 0.0
            vel, acc = stack(body_vel, 6), stack(body_acc, 6)
        rot = np.repeat(r0[:, :, :, None], k, axis=3)
        for i, j in enumerate(group):
            out[j] = (rot[i], pos[i], vel[i], acc[i])
    return out


def _add_to(pos, cols, vec, s, sd, sdd, vel, acc, rows=None) -> None:
    """``pos[rows, cols] += vec · s`` and likewise velocity (ṡ) and acceleration (s̈), in
    place, one row at a time; ``cols`` a slice or the columns' indices, ``rows`` the rows
    of ``vec`` (all of ``pos``'s by default)."""
    for i, r in enumerate(range(pos.shape[0]) if rows is None else rows):
        pos[r, cols] += vec[i] * s
        vel[r, cols] += vec[i] * sd
        acc[r, cols] += vec[i] * sdd


def _ranges(starts: np.ndarray, counts: np.ndarray) -> np.ndarray:
    """``concatenate([arange(a, a + c) for a, c in zip(starts, counts)])``, vectorised."""
    total = int(np.sum(counts))
    before = np.cumsum(counts) - counts
    return np.arange(total) + np.repeat(starts - before, counts)


def _with_pose(leg: PlannedLeg, rot, rel_pos, cols, earth, body_vel, body_acc, earth_vel, earth_acc):
    """The rest of PlannedLeg.state's closed form for one leg."""
    r0 = leg.start_rotation
    pos = leg.start_position_m[:, None] + r0 @ rel_pos + np.ascontiguousarray(earth[:, cols])
    vel, acc = body_vel[:, cols].copy(), body_acc[:, cols].copy()
    _add_earth_rates(r0, vel, earth_vel[:, cols])
    _add_earth_rates(r0, acc, earth_acc[:, cols])
    return rot, pos, vel, acc


def _add_earth_rates(r0: np.ndarray, out: np.ndarray, earth: np.ndarray) -> None:
    """A leg's earth-frame rates turned into its start frame, added in place: ``out``
    (6, k) holds the leg's body rates and gets R0ᵀ ``earth`` (3, k) added to its first three
    rows. PlannedLeg.state adds [R0ᵀ earth; 0] (the same products); the last rows keep their
    values, as adding +0 to a sum that is never −0 does."""
    out[:3] += r0.T @ np.ascontiguousarray(earth)
