"""From the continuous control to ODIN's upload schedule (Eq. 18, Table 2; spec Section 4).

1. Each flow of a leg has a *drive* d(t) = (σ(t) − σ_hold(t)) · V̂: the part of the
   control that pushes along (or brakes) the motion.
2. Breakpoints: leg start and end, every flow's start and end, and every sign change of
   a drive strictly inside its flow (root to 1e-9 s or better; a drive that merely
   touches zero, or changes sign within 1e-6·T of either end of its flow, gives none).
3. Plateau on each interval = the interval mean of every component of σ (Eq. 18: the
   impulse ∫σ dt of every component is kept on every interval).
4. Knots: ``insert`` mode (Table 2) puts a ramp of ``ramp_s`` before every plateau and
   one to zero at the end; ``centred`` mode centres every ramp on its breakpoint of a
   timeline shifted by ``ramp_s``/2, which keeps every component's total impulse exactly.
"""

from __future__ import annotations

import itertools
from functools import lru_cache

import numpy as np

from odinc._numeric import merged_times, sorted_unique
from odinc._record import Record, record
from odinc.compiler.plan.flows import Plan, PlannedLeg, in_body_frame
from odinc.compiler.schedule.continuous import legs_sigma_hold
from odinc.compiler.schedule.roots import refine_roots
from odinc.errors import MissionError, Problem
from odinc.model.dynamics import VehicleModel

#: Gauss–Legendre nodes per interval for the plateau means. σ is smooth inside an
#: interval (a polynomial in t for translations without restoring, trigonometric in the
#: attitude otherwise); 48 nodes integrate it to double precision on these time scales.
QUADRATURE_NODES = 48
#: Samples per flow to bracket the drive's sign changes before refining them.
ROOT_SCAN_SAMPLES = 1024
#: Samples of the dynamics evaluated together (scan points, quadrature nodes): bounds a
#: batch's arrays to a few MB each.
LEG_BATCH_POINTS = 1 << 16
#: Legs whose breakpoints are found together (their scan grids, 16 KB a leg, are held at
#: once; the dynamics are evaluated on them in batches of LEG_BATCH_POINTS).
LEG_BATCH = 512
#: Sign changes closer than this fraction of T to a flow end are rounding, not switches.
END_GUARD = 1e-6
#: Absolute precision of a breakpoint (spec: 1e-9 s).
ROOT_TOL_S = 1e-11


@lru_cache(maxsize=4)
def _gauss_legendre(n: int):
    """Gauss–Legendre nodes and weights on [−1, 1] by Golub–Welsch (the eigenvalues of the
    Jacobi matrix); avoids importing numpy.polynomial, which drags numpy.ma into start-up."""
    k = np.arange(1, n)
    beta = k / np.sqrt(4.0 * k * k - 1.0)
    x, vec = np.linalg.eigh(np.diag(beta, 1) + np.diag(beta, -1))
    return x, 2.0 * vec[0] ** 2


@record
class Plateau(Record):
    """A constant piece of the schedule.

    Attributes
    ----------
    t0_s, t1_s : float
        The interval of the plan (before ramps are inserted).
    wrench : (6,)
        Mean of σ over the interval.
    leg_index : int
    """

    t0_s: float
    t1_s: float
    wrench: np.ndarray
    leg_index: int

    @property
    def duration_s(self) -> float:
        return self.t1_s - self.t0_s


@record
class Schedule(Record):
    """ODIN's upload format: knots, linear in between.

    Attributes
    ----------
    t_s : (K,)
        Knot times, non-decreasing, starting at 0.
    wrench : (6, K)
    plateaus : tuple of Plateau
    ramp_s : float
    mode : {"insert", "centred"}
    """

    t_s: np.ndarray
    wrench: np.ndarray
    plateaus: tuple
    ramp_s: float
    mode: str

    @property
    def duration_s(self) -> float:
        return float(self.t_s[-1])

    def at(self, t_s: np.ndarray) -> np.ndarray:
        """The wrench the vehicle applies at times t (linear between knots, 0 outside), (6, N)."""
        t = np.atleast_1d(np.asarray(t_s, dtype=float))
        return np.array([np.interp(t, self.t_s, row, left=0.0, right=0.0) for row in self.wrench])

    @property
    def plateau_times_s(self) -> np.ndarray:
        """(P, 2) schedule times at which each plateau's value is held, start and end.

        The ramp into plateau i ends at its start and begins ``ramp_s`` earlier (the rules
        of :func:`discretise`): ``insert`` mode shifts plateau i by (i + 1) ramps, ``centred``
        mode holds it from ramp_s after its breakpoint to its end.
        """
        t0 = np.array([p.t0_s for p in self.plateaus])
        t1 = np.array([p.t1_s for p in self.plateaus])
        if self.mode == "insert":
            start = t0 + self.ramp_s * np.arange(1, t0.size + 1)
            return np.stack([start, start + (t1 - t0)], axis=1)
        return np.stack([t0 + self.ramp_s, t1], axis=1)


def _drives(model: VehicleModel, leg: PlannedLeg, t: np.ndarray, flow_index: np.ndarray) -> np.ndarray:
    """Drive of flow ``flow_index[n]`` at time ``t[n]``: (σ − σ_hold) · V̂, (N,); 0 where
    the index is −1 (no flow of that drive is active then)."""
    return _legs_drives(model, [leg], [t], [flow_index])[0]


def _legs_drives(model: VehicleModel, legs, times, flow_indices, units: dict | None = None) -> list[np.ndarray]:
    """:func:`_drives` of many legs, each at its times, with one evaluation of the
    dynamics for all (:func:`odinc.compiler.schedule.continuous.legs_sigma_hold`) and one product
    with the drive directions: each column's sum over the six components is the same
    sum in the same order whatever the columns beside it, so each leg's drive is the
    one it gets alone, bit for bit. ``units`` caches the flows' V̂ (body frame) or Δ̂ (earth
    frame) across calls on the same legs (:func:`_units`, keyed by the leg's identity and
    the flow), and the flow-slot plans of :func:`odinc.compiler.plan.batch.legs_motion`.

    One evaluation of a leg's state serves every flow (they share σ and the pose).
    """
    units = {} if units is None else units
    sigma, hold, rot, sizes = legs_sigma_hold(model, legs, times, units)
    push = sigma - hold
    direction = np.zeros(push.shape)
    ends = np.cumsum(sizes)
    idle, single = [], []
    steady: list = []  # (first column, count, V̂) of the legs one body-frame flow drives throughout
    for leg, flow_index, a, b in zip(legs, flow_indices, (ends - sizes).tolist(), ends.tolist()):
        if flow_index.size and flow_index[0] >= 0 and (flow_index == flow_index[0]).all():
            # One flow drives at every point (a primitive leg).
            k = int(flow_index[0])
            body_unit, earth_unit = _units(units, leg, k)
            if body_unit is not None:
                steady.append((a, b - a, body_unit))
            else:  # V̂ = (Rᵀ Δ̂, 0): direction's zeros below (PlannedLeg.drive_direction)
                direction[:3, a:b] = in_body_frame(np.ascontiguousarray(rot[:, :, a:b]), earth_unit)
            if b - a == 1:
                single.append(a)
            continue
        for k in sorted_unique(flow_index).tolist():
            cols = a + np.flatnonzero(flow_index == k)
            if k < 0:
                idle.append(cols)
                continue
            body_unit, earth_unit = _units(units, leg, k)
            if body_unit is not None:
                direction[:, cols] = body_unit[:, None]  # PlannedLeg.drive_direction's repeat
            else:
                direction[:3, cols] = in_body_frame(rot[:, :, cols], earth_unit)
            if cols.size == 1:
                single.append(int(cols[0]))
    if 0 < len(steady) <= 4:  # a few: assigned one by one (np.repeat's values)
        for a, count, vec in steady:
            direction[:, a:a + count] = vec[:, None]
    elif steady:
        first, count, vec = zip(*steady)
        counts = np.array(count)
        direction[:, _column_ranges(np.array(first), counts)] = np.repeat(np.array(vec).T, counts, axis=1)
    d = np.einsum("in,in->n", push, direction)
    if single:
        # einsum sums a lone column of six as a dot product, in another order than the
        # columns of a wider array; summed along rows ("ni,ni"), every column is summed so:
        # the values of one point evaluated alone.
        d[single] = np.einsum("ni,ni->n", np.ascontiguousarray(push[:, single].T),
                              np.ascontiguousarray(direction[:, single].T))
    if idle:
        d[np.concatenate(idle)] = 0.0  # no flow of that drive is active: no drive
    return [d[a:b] for a, b in zip((ends - sizes).tolist(), ends.tolist())]


def _units(units: dict, leg: PlannedLeg, k: int):
    """(V̂ (6,), None) of a leg's body-frame flow k, or (None, Δ̂ (3,)) of an earth-frame one
    (:meth:`PlannedLeg.drive_unit`, :meth:`PlannedLeg.earth_unit`), kept in ``units``."""
    key = (id(leg), k)
    if key not in units:
        units[key] = (leg.drive_unit(k), leg.earth_unit(k))
    return units[key]


def _column_ranges(starts: np.ndarray, counts: np.ndarray) -> np.ndarray:
    """``concatenate([arange(a, a + c) for a, c in zip(starts, counts)])``, vectorised."""
    before = np.cumsum(counts) - counts
    return np.arange(int(np.sum(counts))) + np.repeat(starts - before, counts)


def _tracks(leg: PlannedLeg) -> list[np.ndarray]:
    """Flow indices of each drive (track), in time order."""
    ids = sorted({f.track for f in leg.flows})
    return [np.array(sorted((k for k, f in enumerate(leg.flows) if f.track == i),
                            key=lambda k: leg.flows[k].t0_s), dtype=int) for i in ids]


def _active_flow(leg: PlannedLeg, members: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Index of the flow of one track active at each time (t0 ≤ t < t1; the track's last
    flow also at its t1), −1 between and after its flows, (N,)."""
    out = np.full(t.size, -1)
    for j, k in enumerate(members):
        f = leg.flows[k]
        last = j == members.size - 1
        inside = (t >= f.t0_s) & ((t <= f.t1_s) if last else (t < f.t1_s))
        out[inside] = k
    return out


def drive_roots(model: VehicleModel, leg: PlannedLeg) -> list[np.ndarray]:
    """Sign changes of each drive strictly inside the leg, mission times (spec 4.3).

    A drive belongs to a *track* (:attr:`odinc.compiler.plan.flows.Flow.track`): the leg's single flow,
    or one member of a ``parallel``, whose flows follow each other (a ``sequence``
    member). Its value is (σ − σ_hold) · V̂ of the flow active at t, and 0 where none is:
    a member that has ended no longer drives, and its end is no breakpoint unless its
    drive changes sign there (as between the out and back halves of a sequence, where
    braking hands over to accelerating). Each drive is scanned at
    :data:`ROOT_SCAN_SAMPLES` points plus its flow boundaries; samples within rounding of
    zero are skipped, so a drive that touches zero gives no root. All brackets are
    refined together by :func:`~odinc.compiler.schedule.roots.refine_roots`; a root at a
    jump is snapped onto the flow boundary that causes it. Roots within ``END_GUARD · T`` of
    either end of the leg, and pairs that close to each other (a touch blurred by rounding),
    are dropped.

    Returns
    -------
    list of (R_k,) arrays, one per track
    """
    return legs_drive_roots(model, [leg])[0]


def legs_drive_roots(model: VehicleModel, legs) -> list[list[np.ndarray]]:
    """:func:`drive_roots` of many legs together: every leg's scan in one evaluation of
    the dynamics, then the brackets of all legs refined together (one evaluation per
    iteration), so the cost per call is paid per batch of legs, not per leg. Each leg's
    roots are those :func:`drive_roots` gives it alone, bit for bit."""
    from odinc.compiler.schedule.drive_scan import closed_form_brackets, qualifies

    legs = list(legs)
    tracks = [_tracks(leg) for leg in legs]
    units: dict = {}  # the flows' V̂ or Δ̂ and flow-slot plans, for the scan and every refinement step

    def evaluate(ls, ts, ks):
        return _legs_drives(model, ls, ts, ks, units)

    # A primitive leg's drive in closed form decides most samples (drive_scan); the rest,
    # and every leg of several flows, are scanned through the dynamics.
    easy = [j for j, leg in enumerate(legs) if qualifies(model, leg)]
    found = []
    if easy:
        lo_e, hi_e, flo_e, fhi_e, row, failed = closed_form_brackets(
            model, [legs[j] for j in easy], evaluate, ROOT_SCAN_SAMPLES + 1, LEG_BATCH_POINTS)
        leg_e = np.array(easy, dtype=int)[row]
        found.append((lo_e, hi_e, flo_e, fhi_e, np.zeros(row.size, dtype=int), leg_e))
        easy = sorted(set(easy) - {easy[i] for i in failed})
    scanned = sorted(set(range(len(legs))) - set(easy))
    found.append(_scanned_brackets(legs, tracks, scanned, evaluate))
    lo, hi, f_lo, f_hi, owner, owner_leg = (np.concatenate(parts) for parts in zip(*found))
    order = np.argsort(owner_leg, kind="stable")  # leg by leg, each in its scan's order
    lo, hi, f_lo, f_hi, owner, owner_leg = (a[order] for a in (lo, hi, f_lo, f_hi, owner, owner_leg))
    out = [[np.empty(0) for _ in leg_tracks] for leg_tracks in tracks]
    if lo.size == 0:
        return out
    owner_all, leg_all = owner, owner_leg

    # The flow a bracket's track runs at x: for a track of one flow (a primitive leg's),
    # that flow from its start to its end and −1 outside (as _active_flow), for all brackets
    # at once; a track of several flows is looked up leg by leg.
    members_of = [tracks[j][i] for j, i in zip(leg_all.tolist(), owner_all.tolist())]
    alone = np.array([m.size == 1 for m in members_of])
    only = np.array([m[0] if m.size == 1 else -1 for m in members_of])
    only_t0 = np.array([legs[j].flows[k].t0_s if k >= 0 else 0.0 for j, k in zip(leg_all.tolist(), only.tolist())])
    only_t1 = np.array([legs[j].flows[k].t1_s if k >= 0 else 0.0 for j, k in zip(leg_all.tolist(), only.tolist())])

    # The flows of a bracket's track of several flows: (index, t0, t1, last) for _active_flow's
    # rule on one float at a time.
    spans = [None if m.size == 1 else [(int(k), legs[j].flows[k].t0_s, legs[j].flows[k].t1_s, i == m.size - 1)
                                       for i, k in enumerate(m.tolist())]
             for j, m in zip(leg_all.tolist(), members_of)]

    def drive_at(x, which):
        leg_of = leg_all[which]  # sorted: brackets leg by leg
        k = np.where((x >= only_t0[which]) & (x <= only_t1[which]), only[which], -1)
        if not alone.all():
            rows = np.flatnonzero(which)
            for n in np.flatnonzero(~alone[which]).tolist():
                at, flow = float(x[n]), -1
                for index, t0, t1, last in spans[rows[n]]:  # as _active_flow: the later flow wins
                    if t0 <= at and (at <= t1 if last else at < t1):
                        flow = index
                k[n] = flow
        bounds = [0, *(np.flatnonzero(leg_of[1:] != leg_of[:-1]) + 1).tolist(), leg_of.size]
        pieces = list(itertools.pairwise(bounds))  # each leg's brackets
        return np.concatenate(_legs_drives(model, [legs[j] for j in leg_of[bounds[:-1]].tolist()],
                                           [x[a:b] for a, b in pieces], [k[a:b] for a, b in pieces], units))

    lo_all, hi_all = lo, hi
    roots = refine_roots(drive_at, lo_all, hi_all, f_lo, f_hi, tol=ROOT_TOL_S, groups=leg_all)
    for j in sorted_unique(leg_all):
        on = leg_all == j
        out[j] = _snapped_roots(legs[j], tracks[j], roots[on], lo_all[on], hi_all[on], owner_all[on])
    return out


def _scanned_brackets(legs, tracks, which: list[int], evaluate):
    """The sign-change brackets of the drives of legs ``which``, each scanned at
    :data:`ROOT_SCAN_SAMPLES` points plus its flow boundaries through the dynamics
    (``evaluate``, in batches of at most :data:`LEG_BATCH_POINTS` samples).

    Returns lo, hi, f_lo, f_hi (B,), track (B,) and leg index (B,), leg by leg."""
    from odinc.compiler.schedule.drive_scan import evaluate_in_batches

    grids: list[list[np.ndarray]] = []
    actives: list[list[np.ndarray]] = []
    for j in which:
        leg, g, w = legs[j], [], []
        for members in tracks[j]:
            bounds = [leg.flows[k].t0_s for k in members] + [leg.flows[k].t1_s for k in members]
            t = sorted_unique(np.concatenate([np.linspace(leg.t0_s, leg.t1_s, ROOT_SCAN_SAMPLES + 1),
                                              np.clip(bounds, leg.t0_s, leg.t1_s)]))
            g.append(t)
            w.append(_active_flow(leg, members, t))
        grids.append(g)
        actives.append(w)
    values = evaluate_in_batches(evaluate, [legs[j] for j in which], [np.concatenate(g) for g in grids],
                                 [np.concatenate(w) for w in actives], LEG_BATCH_POINTS)
    lo, hi, f_lo, f_hi = [np.empty(0)], [np.empty(0)], [np.empty(0)], [np.empty(0)]
    owner, owner_leg = [np.empty(0, dtype=int)], [np.empty(0, dtype=int)]
    for j, g, d in zip(which, grids, values):
        start = 0
        for i, tk in enumerate(g):
            dk = d[start:start + tk.size]
            start += tk.size
            scale = max(float(np.max(np.abs(dk))), 1e-300)
            idx = np.flatnonzero(np.abs(dk) > 1e-12 * scale)  # rounding-level values count as zero
            if idx.size < 2:
                continue
            signs = np.sign(dk[idx])
            change = np.flatnonzero(signs[1:] != signs[:-1])
            lo.append(tk[idx[change]])
            hi.append(tk[idx[change + 1]])
            f_lo.append(dk[idx[change]])
            f_hi.append(dk[idx[change + 1]])
            owner.append(np.full(change.size, i))
            owner_leg.append(np.full(change.size, j))
    return tuple(np.concatenate(a) for a in (lo, hi, f_lo, f_hi, owner, owner_leg))


def _snapped_roots(leg: PlannedLeg, tracks, roots, lo, hi, owner) -> list[np.ndarray]:
    """One leg's refined roots per track: snapped onto the flow boundary of a jump, the
    ones within END_GUARD of the ends or of each other dropped (see :func:`drive_roots`)."""
    out = [np.empty(0) for _ in tracks]
    guard = END_GUARD * leg.duration_s
    for i, members in enumerate(tracks):
        sel = owner == i
        r, a, b = roots[sel], lo[sel], hi[sel]
        # A jump at a flow boundary inside the bracket is the switch: put it there exactly.
        # Where the drive is zero between flows, the switch is where the earlier flow ended.
        ends = np.array([leg.flows[k].t1_s for k in members] + [leg.flows[k].t0_s for k in members])
        for j in range(r.size):
            inside = ends[(ends >= a[j]) & (ends <= b[j])]
            if inside.size:
                r[j] = inside[np.argmin(np.abs(inside - r[j]))] if np.min(
                    np.abs(inside - r[j])) <= 1e3 * ROOT_TOL_S else r[j]
                if _active_flow(leg, members, r[j:j + 1])[0] < 0:
                    r[j] = inside.min()
        r = np.sort(r)
        r = r[(r - leg.t0_s > guard) & (leg.t1_s - r > guard)]
        if r.size > 1:
            close = np.flatnonzero(np.diff(r) <= guard)
            drop = np.zeros(r.size, dtype=bool)
            drop[close] = True
            drop[close + 1] = True
            r = r[~drop]
        out[i] = r
    return out


def leg_breakpoints(model: VehicleModel, leg: PlannedLeg) -> np.ndarray:
    """Leg start, drive sign changes strictly inside, and leg end, sorted, (B,) (spec 4.3)."""
    return legs_breakpoints(model, [leg])[0]


def _driven(leg: PlannedLeg) -> bool:
    return leg.settle_rotation is None and bool(leg.flows)


def legs_breakpoints(model: VehicleModel, legs) -> list[np.ndarray]:
    """:func:`leg_breakpoints` of many legs, their drive roots found together
    (:func:`legs_drive_roots`)."""
    legs = list(legs)
    driven = [leg for leg in legs if _driven(leg)]
    roots = iter(legs_drive_roots(model, driven)) if driven else iter(())
    out = []
    for leg in legs:
        points = [leg.t0_s, leg.t1_s]
        if _driven(leg):
            for r in next(roots):
                points += list(r)
        pts = np.array(merged_times(points))  # writable: the end is set exactly below
        pts[-1] = leg.t1_s
        out.append(pts)
    return out


def leg_plateaus(model: VehicleModel, leg: PlannedLeg) -> list[Plateau]:
    """Interval means of σ between the leg's breakpoints (Eq. 18)."""
    return legs_plateaus(model, [leg])


def legs_plateaus(model: VehicleModel, legs) -> list[Plateau]:
    """The plateaus of many legs in order (:func:`leg_plateaus`), their breakpoints and
    interval means each computed for all the legs together, :data:`LEG_BATCH` legs at a
    time and the dynamics on at most :data:`LEG_BATCH_POINTS` samples at once (so memory
    stays bounded)."""
    legs = list(legs)
    plateaus: list[Plateau] = []
    for start in range(0, len(legs), LEG_BATCH):
        batch = legs[start:start + LEG_BATCH]
        bps_all = legs_breakpoints(model, batch)
        # The means in batches of at most LEG_BATCH_POINTS quadrature nodes (a leg's pieces:
        # its intervals, cut where a flow starts or ends).
        means: list[np.ndarray] = []
        first, nodes = 0, 0
        for i, (leg, bps) in enumerate(zip(batch, bps_all)):
            nodes += (bps.size + 2 * len(leg.flows)) * QUADRATURE_NODES
            if nodes > LEG_BATCH_POINTS or i == len(batch) - 1:
                means += legs_interval_means(model, batch[first:i + 1], bps_all[first:i + 1])
                first, nodes = i + 1, 0
        for leg, bps, m in zip(batch, bps_all, means):
            plateaus += [Plateau(float(bps[k]), float(bps[k + 1]), m[:, k], leg.index)
                         for k in range(bps.size - 1)]
    return plateaus


def interval_means(model: VehicleModel, leg: PlannedLeg, bps: np.ndarray) -> np.ndarray:
    """The mean of every component of σ on each interval of the leg's plan times ``bps``
    (B,), increasing, within the leg: the Eq. 18 values of those intervals, (6, B − 1)."""
    return legs_interval_means(model, [leg], [bps])[0]


def legs_interval_means(model: VehicleModel, legs, bps_list) -> list[np.ndarray]:
    """:func:`interval_means` of many legs, with one evaluation of σ at every leg's
    quadrature nodes (Gauss-Legendre, :data:`QUADRATURE_NODES` per piece) and the sums
    over each plateau's pieces done as one weighted reduction per leg."""
    # σ jumps where a flow starts or ends (the time law's s̈ does), and a plateau may span
    # such an instant (a parallel member that ends without its drive changing sign), so the
    # quadrature runs on the pieces between breakpoints and flow boundaries.
    x, w = _gauss_legendre(QUADRATURE_NODES)
    pieces = []
    for leg, bps in zip(legs, bps_list):
        bps = np.asarray(bps, dtype=float)
        cuts = sorted_unique(np.concatenate([bps, [f.t0_s for f in leg.flows], [f.t1_s for f in leg.flows]]))
        cuts = cuts[(cuts >= bps[0]) & (cuts <= bps[-1])]
        cuts = cuts[np.concatenate([[True], np.diff(cuts) > 1e-12])]
        a, b = cuts[:-1], cuts[1:]
        half = 0.5 * (b - a)
        nodes = (0.5 * (a + b))[:, None] + half[:, None] * x[None, :]
        pieces.append((bps, a, b, half, nodes.ravel()))
    sigma, _, _, _ = legs_sigma_hold(model, list(legs), [p[4] for p in pieces])
    count = sum(p[1].size for p in pieces)
    # ∫ over each piece [a, b] (the sum over its nodes: einsum's order whatever the pieces
    # beside it), all pieces at once.
    integrals = np.einsum("ikn,n->ik", sigma.reshape(6, count, x.size), w) * np.concatenate(
        [p[3] for p in pieces]) if count else np.zeros((6, 0))
    out = []
    start = 0
    for bps, a, b, half, _ in pieces:
        own = integrals[:, start:start + a.size]
        start += a.size
        if a.size == bps.size - 1:  # one piece per interval: its sum is 0.0 + the piece
            out.append((own + 0.0) / np.diff(bps))
            continue
        owner = np.clip(np.searchsorted(bps, 0.5 * (a + b)) - 1, 0, bps.size - 2)
        means = np.empty((6, bps.size - 1))
        for k in range(bps.size - 1):
            means[:, k] = own[:, owner == k].sum(axis=1) / (bps[k + 1] - bps[k])
        out.append(means)
    return out


def discretise(
    model: VehicleModel, plan: Plan, ramp_s: float, mode: str = "insert"
) -> Schedule:
    """The piecewise-constant upload schedule of a plan (spec Section 4).

    Parameters
    ----------
    ramp_s : float
        Length of every linear junction (ODIN: 0.9 s).
    mode : {"insert", "centred"}

    Raises
    ------
    MissionError
        In ``centred`` mode, when a plateau is shorter than ``ramp_s``.
    """
    plateaus = legs_plateaus(model, plan.legs)
    times = [0.0]
    values = [np.zeros(6)]
    if mode == "insert":
        t = 0.0
        for p in plateaus:
            t += ramp_s
            times.append(t)
            values.append(p.wrench)
            t += p.duration_s
            times.append(t)
            values.append(p.wrench)
        times.append(t + ramp_s)
        values.append(np.zeros(6))
    elif mode == "centred":
        for p in plateaus:
            if p.duration_s < ramp_s - 1e-12:
                leg = plan.legs[p.leg_index]
                raise MissionError(Problem(
                    leg.path,
                    f"centred ramps need every plateau at least ramp_s = {ramp_s:g} s long; "
                    f"the plateau {p.t0_s:.3f}–{p.t1_s:.3f} s of {leg.label} lasts "
                    f"{p.duration_s:.3f} s (use ramp_mode: insert, a shorter ramp_s, or a "
                    "longer leg)",
                ))
        for i, p in enumerate(plateaus):
            start = p.t0_s + ramp_s if i > 0 else ramp_s
            times += [start, p.t1_s]
            values += [p.wrench, p.wrench]
        times.append(plateaus[-1].t1_s + ramp_s)
        values.append(np.zeros(6))
    else:
        raise ValueError(f"unknown ramp mode {mode!r}")
    t_arr = np.array(times)
    w_arr = np.array(values).T
    # A plateau exactly ramp_s long in centred mode gives two knots at one instant.
    keep = np.concatenate([[True], np.diff(t_arr) > 1e-12])
    t_arr, w_arr = t_arr[keep], w_arr[:, keep]
    t_arr.setflags(write=False)
    w_arr.setflags(write=False)
    return Schedule(t_arr, w_arr, tuple(plateaus), float(ramp_s), mode)


def plan_clock(schedule: Schedule | None, plan_duration_s: float, t_s) -> np.ndarray:
    """The plan time τ (s) that belongs to each flight time t, (S,).

    ``insert`` ramps: τ advances with t while a plateau is held (its plan interval has the
    held time's length) and stands still on every ramp. ``centred`` ramps: τ = t − ramp_s/2.
    Without a schedule (the continuous control), τ = t. Clipped to [0, plan duration].

    Parameters
    ----------
    schedule : Schedule or None
        The Eq. 18 schedule (its plateaus carry their plan intervals); a refined schedule
        keeps its knot times, so the Eq. 18 clock serves it too.
    plan_duration_s : float
    t_s : (S,)

    Examples
    --------
    Table 2's schedule holds 9.98 N on [0.9, 25.95] s for the plan's [0, 25.05] s:

    >>> p = (Plateau(0.0, 25.05, np.zeros(6), 0), Plateau(25.05, 30.0, np.zeros(6), 0))
    >>> s = Schedule(np.zeros(1), np.zeros((6, 1)), p, 0.9, "insert")
    >>> plan_clock(s, 30.0, [0.5, 10.9, 26.0, 26.85, 32.7]).round(6).tolist()
    [0.0, 10.0, 25.05, 25.05, 30.0]
    """
    t = np.asarray(t_s, dtype=float)
    if schedule is None or not schedule.plateaus:
        return np.clip(t, 0.0, plan_duration_s)
    if schedule.mode == "centred":
        return np.clip(t - 0.5 * schedule.ramp_s, 0.0, plan_duration_s)
    held = schedule.plateau_times_s  # (P, 2) flight times
    plan = np.array([(p.t0_s, p.t1_s) for p in schedule.plateaus])  # (P, 2) plan times
    return np.interp(t, held.ravel(), plan.ravel(), left=0.0, right=plan_duration_s)
