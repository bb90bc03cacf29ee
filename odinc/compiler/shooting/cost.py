"""The shooting fit's cost, bounded before any flight (issue #25, item 3): from the plateau
layout alone, the counts that set its time and memory (plateaus and knots per leg, the
Jacobian sizes, the runs of the sensitivity batches and their integration steps) and a
memory estimate from them; a fit over the documented limits (docs/mission-format.md,
*discretise*) is refused with one located line before it starts.

The model counts the central-difference batches that the fit's first Jacobians flew until
they came from one flight's variational equations (:mod:`odinc.compiler.shooting.sensitivity`,
issue #23): 12 runs per plateau value where it now flies one run a leg. It is kept as the
bound it was (it bounds what the fit flies now from above: on the full survey it estimates
17.9 s of work for a fit that takes 6–7 s in one process here), so that the limits refuse
no mission they used to accept. What it did not count is added: the finer nodes of the
variational equations of legs whose linearised motion is fast (a heavy vehicle's pendulum,
:data:`REFINED_NODE_S`).

The limits are limits of the tool, like the one-day and sample-count limits of
:func:`odinc.mission.limits.size_problem`: the mission is refused as input (exit 2) at
``discretise.method``, whose other value (``impulse``) compiles it.
"""

from __future__ import annotations

import numpy as np

from odinc._record import ValueRecord, record
from odinc.compiler.shooting.flights import BATCH_RUNS, JACOBIAN_MAX_STEP_S
from odinc.compiler.shooting.layout import PlateauLayout
from odinc.errors import MissionError, Problem

#: Plateaus of one leg in the fit at most (its Eq. 18 plateaus and ``max_plateau_s``
#: parts; the latter are capped at :data:`odinc.compiler.shooting.layout.MAX_LEG_PLATEAUS`
#: per leg, so only a leg with this many Eq. 18 plateaus of its own reaches it). A leg's
#: Jacobian is 12 × 6 (P + 2) and its batch flies 12 (P + 2) runs of 2 P + 5 knots.
MAX_FIT_LEG_PLATEAUS = 400
#: A leg fitted by shooting lasts at most this long, s (4 h): every flight of its fit spans
#: it, and past a few hours at rest the quadratic drag barely damps what the fit changes.
MAX_FIT_LEG_S = 4 * 3600.0
#: Estimated peak memory of the fit's largest sensitivity batch at most, bytes (1 GiB).
MAX_FIT_MEMORY_B = 1 << 30
#: Estimated fit time at most, in seconds of the reference machine (a 2-core x86-64 of
#: 2024, one process); the constants below were measured there. A bound against runaway
#: work, not a prediction.
MAX_FIT_ESTIMATE_S = 300.0
#: Cost model (reference machine): one batched integration step, s, plus per run in it;
#: one single-run integration step; a leg's fixed cost (its linear algebra, its flights'
#: set-up); single flights per leg (a typical fit: the Gauss–Newton iterations and the end
#: re-solve after the tracking pass); batches per leg (the first Jacobian, the tracking
#: pass's rounds).
BATCH_STEP_S = 1.2e-4
BATCH_RUN_STEP_S = 1.6e-6
SINGLE_STEP_S = 8.0e-5
LEG_OVERHEAD_S = 1.0e-2
FLIGHTS_PER_LEG = 14
BATCHES_PER_LEG = 8
#: Legs of long plateaus take more steps and re-linearisations: both counts grow by a
#: factor 1 + (the leg's longest held plateau) / LONG_PLATEAU_S (measured on holds: 7 steps
#: and one Jacobian with 55 s parts, 27 steps and 6 Jacobians with 225 s parts).
LONG_PLATEAU_S = 60.0
#: Legs whose linearised motion is fast get finer nodes for their variational equations
#: (:func:`odinc.compiler.shooting.sensitivity.node_step_s`: a heavy vehicle's stiff
#: pendulum, a light one's drag at speed): each node past those of the default spacing
#: costs this, s, in each of a leg's flights with variational equations, of which a fit
#: flies about this many (the full survey's: 530 for 89 legs), and holds this many bytes
#: (its states, the step matrices of its block). Measured: a 30 t vehicle's 1800 s move
#: (nodes 0.005 s apart, 346 000 more) flew 4 such flights in 45.5 s instead of 11.7 s for
#: ODIN's, at 453 MB of peak instead of 173 MB.
REFINED_NODE_S = 2.5e-5
SENSITIVITY_FLIGHTS_PER_LEG = 6
BYTES_PER_REFINED_NODE = 1000
#: Bytes held per run and knot of a batch's control (its times and six wrench values, with
#: the copies made while it is built and evaluated), and per run and sample of its states.
BYTES_PER_RUN_KNOT = 8 * 7 * 3
BYTES_PER_RUN_SAMPLE = 8 * 13


@record
class FitCost(ValueRecord):
    """What a shooting fit of a layout will cost, from its counts.

    Attributes
    ----------
    legs : int
    plateaus : int
        Plateaus in the fit, all legs.
    knots : int
        Knots of the fitted schedule.
    largest_leg_plateaus : int
        The most plateaus in one leg (with the split the first Jacobian batch adds).
    largest_leg : int
        Its index.
    longest_leg_s : float
        The longest leg's flight, from its entry knot to its end, s.
    longest_leg : int
        Its index.
    jacobian_shape : (int, int)
        That leg's Jacobian, rows × columns.
    batch_runs : int
        Runs of all the first Jacobian batches.
    memory_b : int
        Estimated peak bytes of the largest batch.
    estimate_s : float
        Estimated fit time on the reference machine, s.
    """

    legs: int
    plateaus: int
    knots: int
    largest_leg_plateaus: int
    largest_leg: int
    longest_leg_s: float
    longest_leg: int
    jacobian_shape: tuple
    batch_runs: int
    memory_b: int
    estimate_s: float


def fit_cost(layout: PlateauLayout, leg_count: int, long_s: float | None = None,
             rates_1_s: np.ndarray | None = None) -> FitCost:
    """The counts and estimates of fitting ``layout`` (``leg_count`` legs), from its arrays
    alone (O(P) work, no flight), and, with ``rates_1_s`` (L, 2) (each leg's fastest rate
    and oscillation, :func:`odinc.compiler.shooting.sensitivity.planned_rates_1_s`), the
    cost and memory of the finer nodes fast legs get (:data:`REFINED_NODE_S`).

    The bound's model (the module docstring: what the fit flew until issue #23's variational
    equations, a bound from above of what it flies now): each leg's first Jacobian batch
    flies 12 runs per plateau (plus one split, plus its entry),
    each of 2 P_i + 5 knots, over the leg's duration d_i, in steps of at most
    :data:`JACOBIAN_MAX_STEP_S` that also end at every run's knots; consecutive legs share
    batches of about :data:`BATCH_RUNS` runs (as :func:`odinc.compiler.shooting.flights.jacobian_groups`
    groups them). Plateaus held longer than ``long_s`` (the long middle parts of graded
    splits, which the fit's metric keeps near their Eq. 18 values) do not count as long
    plateaus for the steps a leg takes.
    """
    counts = np.bincount(layout.leg, minlength=leg_count)[:leg_count] + 1  # + the trial split
    first = np.searchsorted(layout.leg, np.arange(leg_count))
    last = np.searchsorted(layout.leg, np.arange(leg_count), side="right") - 1
    duration = layout.end_s[last] - layout.start_s[first] + layout.ramp_s
    held = layout.end_s - layout.start_s
    if long_s is not None:
        held = np.where(held > long_s, 0.0, held)
    longest = np.zeros(leg_count)
    np.maximum.at(longest, layout.leg, held)
    harder = 1.0 + longest / LONG_PLATEAU_S
    runs = 12 * (counts + (np.arange(leg_count) > 0))
    knots = 2 * counts + 3
    estimate = 0.0
    memory = 0
    group_runs = group_knots = group_samples = 0
    group_steps = group_factor = 0.0

    def close() -> float:
        steps = group_steps + group_knots
        return group_factor * steps * (BATCH_STEP_S + BATCH_RUN_STEP_S * group_runs)

    widest = 0
    for i in range(leg_count):
        if group_runs and group_runs + runs[i] > BATCH_RUNS:
            estimate += close()
            memory = max(memory, group_runs * (widest * BYTES_PER_RUN_KNOT
                                               + group_samples * BYTES_PER_RUN_SAMPLE))
            group_runs = group_knots = group_samples = widest = 0
            group_steps = group_factor = 0.0
        group_runs += int(runs[i])
        group_knots += int(knots[i])
        group_samples += 1
        widest = max(widest, int(knots[i]))
        group_steps = max(group_steps, float(duration[i]) / JACOBIAN_MAX_STEP_S)
        group_factor = max(group_factor, float(harder[i]))
    if group_runs:
        estimate += close()
        memory = max(memory, group_runs * (widest * BYTES_PER_RUN_KNOT
                                           + group_samples * BYTES_PER_RUN_SAMPLE))
    estimate *= BATCHES_PER_LEG
    single_steps = duration / 1.0 + knots  # DEFAULT_MAX_STEP_S = 1 s, and every knot
    estimate += (float(np.sum(FLIGHTS_PER_LEG * harder * single_steps * SINGLE_STEP_S))
                 + LEG_OVERHEAD_S * leg_count)
    if rates_1_s is not None:
        from odinc.compiler.shooting.sensitivity import NODE_STEP_S, node_step_s

        nodes = np.array([d / node_step_s(tuple(r), float(d))
                          for d, r in zip(duration, np.asarray(rates_1_s, dtype=float))])
        extra = np.maximum(nodes - duration / NODE_STEP_S, 0.0)
        estimate += float(np.sum(extra)) * REFINED_NODE_S * SENSITIVITY_FLIGHTS_PER_LEG
        memory = max(memory, int(np.max(extra)) * BYTES_PER_REFINED_NODE)
    big = int(np.argmax(counts))
    return FitCost(
        legs=leg_count, plateaus=int(layout.leg.size), knots=int(2 * layout.leg.size + 2),
        largest_leg_plateaus=int(counts[big]), largest_leg=big,
        longest_leg_s=float(duration.max()), longest_leg=int(np.argmax(duration)),
        jacobian_shape=(12, int(6 * (counts[big] + 1))), batch_runs=int(np.sum(runs)),
        memory_b=int(memory), estimate_s=float(estimate),
    )


def cost_problem(cost: FitCost, label_of) -> Problem | None:
    """The one located line refusing a fit over the limits, or None. ``label_of(i)`` names
    leg i."""
    where = ("discretise", "method")
    advice = "or use discretise.method: impulse (--method impulse), which fits nothing"
    if cost.largest_leg_plateaus - 1 > MAX_FIT_LEG_PLATEAUS:
        return Problem(where, (
            f"shooting: {label_of(cost.largest_leg)} has {cost.largest_leg_plateaus - 1} "
            f"plateaus to fit (a {cost.jacobian_shape[0]} x {cost.jacobian_shape[1]} "
            f"Jacobian); at most {MAX_FIT_LEG_PLATEAUS} per leg are fitted: split the leg, "
            + advice))
    if cost.longest_leg_s > MAX_FIT_LEG_S:
        return Problem(where, (
            f"shooting: {label_of(cost.longest_leg)} lasts {cost.longest_leg_s:.0f} s with its "
            f"ramps; a leg fitted by shooting may last at most {MAX_FIT_LEG_S:g} s: split the "
            "leg, " + advice))
    if cost.memory_b > MAX_FIT_MEMORY_B:
        return Problem(where, (
            f"shooting: the fit's sensitivity batches would need about "
            f"{cost.memory_b / 2**20:.0f} MiB; at most {MAX_FIT_MEMORY_B / 2**20:.0f} MiB are "
            f"allowed: split the longest legs, " + advice))
    if cost.estimate_s > MAX_FIT_ESTIMATE_S:
        return Problem(where, (
            f"shooting: fitting {cost.legs} legs of {cost.plateaus} plateaus is estimated at "
            f"{cost.estimate_s:.0f} s of work; at most {MAX_FIT_ESTIMATE_S:g} s are allowed "
            f"(docs/mission-format.md, discretise): split the mission, shorten its longest "
            f"legs, " + advice))
    return None


def check_fit_cost(layout: PlateauLayout, leg_count: int, label_of,
                   long_s: float | None = None, rates_1_s: np.ndarray | None = None) -> FitCost:
    """:func:`fit_cost`, raising :class:`~odinc.errors.MissionError` over the limits."""
    cost = fit_cost(layout, leg_count, long_s, rates_1_s)
    problem = cost_problem(cost, label_of)
    if problem is not None:
        raise MissionError(problem)
    return cost
