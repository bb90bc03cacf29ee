"""``lost_dof: replan`` (issue #27): each leg the working thrusters cannot fly is replaced by
a sequence of motions that remain, from the same start pose to the same end pose, at rest
at every junction; or the mission is refused with the pose, the lost degree of freedom
and the reason.

Which motions remain is :mod:`odinc.compiler.failures.capability` (the span S of the working
thrusters; Bullo and Lewis's conditions (i)–(iii) with drag and Coriolis). A leg is
replaced when its own Eq. 15 wrench leaves S somewhere along it (:func:`leg_needs`).
The candidates, all of which are planned and judged on their own wrench in turn, are:

* **re-expressed under a rotation** — a leg that only translates (a ``translate``, a
  ``parallel`` of translations such as Strategy One's semi-circle, a survey pass) flown
  with the body turned by ψ about a remaining body axis (``yaw`` first): rotate ψ, the same
  earth-frame path with its body-frame displacements Rot(a, ψ)ᵀδ, rotate −ψ. ψ solves
  Nᵀ Rot(a, ψ)ᵀ δ_k = 0 for every flow k (N spans the translations whose G V leaves S,
  condition (i)): for H1 + H3 failed and a surge, ψ = ±45°, ±135° (the diagonal);
* **split into a translation and a rotation** — the straight translation R₀ᵀ(p₁ − p₀) at
  the start attitude (itself re-expressed when needed), then the relative rotation
  Q = R₀ᵀR₁; or the rotation first and the translation R₁ᵀ(p₁ − p₀) after it;
* **a rotation split into rotations about the axes that remain** — Q about its own axis
  when that axis remains, else Q = Rot(a, α) Rot(b, β) Rot(a, γ) for remaining axes a ≠ b
  (z–d–z Euler angles when only the yaw axis and a horizontal diagonal d remain), solved
  numerically; an angle whose direction is not flyable forwards (quadratic drag with
  Coriolis: condition (ii) is not odd in V) is taken the long way round, θ ∓ 360°.

Durations: a leg that keeps its motion keeps its duration (``auto`` stays ``auto``, the
shortest under the thrusters' ranges, :mod:`odinc.compiler.auto.duration`), unless flown
turned it would leave the thrusters' margin (a translation then gets the ``auto``
duration); an inserted rotation, or a piece of an ``auto`` leg, gets the ``auto``
duration; every piece but a ``parallel`` lasts at least what the shooting fit needs in the
span (:func:`fit_floor_s`). Of the candidates
whose every piece is flyable, the shortest in total planned time is chosen. Junction poses
are at rest, so each must be held against the restoring wrench (condition (iii), which the
pieces' wrenches include at their ends). Every planned pose of the mission is checked first:
one that cannot be held is refused at once (no motion can stop there).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import replace

import numpy as np

from odinc._record import Record, record
from odinc.compiler.failures.capability import (
    PoseHold,
    WrenchSpan,
    family_text,
    hold_need_text,
    leg_needs,
    motion_family,
    pose_holds,
    pose_text,
    wrench_span,
)
from odinc.compiler.failures.motions import (
    angles,
    axes,
    axis_rotation,
    decompositions,
    forward_angle,
    translation_normals,
)
from odinc.compiler.legs import (
    SURVEY_LEG_KINDS,
    HoldLeg,
    MissionRecord,
    RotateLeg,
    TranslateLeg,
    leg_at,
    leg_json,
    leg_key,
)
from odinc.compiler.plan.flows import PlannedLeg
from odinc.compiler.plan.planner import plan_leg, plan_mission
from odinc.errors import FieldPath, InfeasibleError, Locate, Problem, format_path
from odinc.mission.limits import AUTO, auto_legs, unit_axis
from odinc.model.dynamics import VehicleModel
from odinc.model.kinematics import euler_from_rotation, rotation_log
from odinc.model.thrusters import ThrusterLayout

#: A replacement must end where the leg ends to this (m, and rad on the attitude).
END_TOL = 1e-9
#: At most this many rotation angles ψ are tried per re-expression.
MAX_ANGLES = 4

_DOF = {"X": "surge", "Y": "sway", "Z": "heave", "K": "roll", "M": "pitch", "N": "yaw"}


class ReplanError(InfeasibleError):
    """No motion that remains reaches a pose: one line, located at the leg (exit 1)."""

    def __init__(self, path: FieldPath, message: str):
        super().__init__(message)
        self.path = path

    def located(self, file: str, locate: Locate, path: FieldPath = ("legs",),
                mission: str | None = None) -> InfeasibleError:
        return super().located(file, locate, self.path, mission)


@record
class ReplacedLeg(Record):
    """One leg of the plan the working thrusters could not fly, and what flies instead.

    Attributes
    ----------
    path : tuple
        The leg's field path (a survey leg's children share it).
    label : str
    index : int
        Its index in the plan as written (before any replacement).
    why : str
        What it needed that the working thrusters lack.
    how : str
        The candidate chosen (``re-expressed under yaw 45°``, ...).
    legs : tuple
        The replacement leg records (translate, rotate, parallel; :mod:`odinc.compiler.legs`),
        durations resolved.
    duration_s : float
        The replaced leg's planned duration.
    replacement_s : float
        The replacement's planned duration.
    """

    path: tuple
    label: str
    index: int
    why: str
    how: str
    legs: tuple
    duration_s: float
    replacement_s: float


@record
class Replan(Record):
    """What ``lost_dof: replan`` did: the legs replaced (in plan order)."""

    replaced: tuple

    def rewrite(self) -> Callable:
        """The ``rewrite`` of :func:`odinc.compiler.plan.planner.plan_mission` that plans the
        replacements in place of the legs."""
        by_index = {r.index: list(r.legs) for r in self.replaced}
        return lambda k, leg, path: by_index.get(k)


def _name(base: str | None, kind: str, suffix: str) -> str:
    stem = (base or kind)[: 63 - len(suffix)]
    return f"{stem}-{suffix}"


def _rotation_leg(axis: np.ndarray, angle_rad: float, name: str, profile) -> RotateLeg:
    """A rotate about a body ``axis`` (scaled to unit length, as the file's would be) with
    an ``auto`` duration."""
    return RotateLeg(kind="rotate", name=name, axis=unit_axis([float(x) for x in axis]),
                     angle_deg=math.degrees(angle_rad), duration_s=AUTO, profile=profile)


# --------------------------------------------------------------------------------------
# Candidates
# --------------------------------------------------------------------------------------


def _rotated_copy(leg, turn: np.ndarray):
    """A translation-only leg with its body-frame displacements δ → turnᵀδ (earth-frame
    ones unchanged): the same earth path flown with the body turned by ``turn``."""
    if leg.kind == "translate":
        if leg.frame == "earth":
            return leg
        delta = turn.T @ np.asarray(leg.delta_m, float)
        return replace(leg, delta_m=tuple(float(x) for x in delta))
    if leg.kind in ("parallel", "sequence"):
        return replace(leg, legs=tuple(_rotated_copy(m, turn) for m in leg.legs))
    return leg  # hold


def _translates_only(leg) -> bool:
    if leg.kind in ("parallel", "sequence"):
        return all(_translates_only(m) for m in leg.legs)
    return leg.kind in ("translate", "hold")


class _Context:
    """What every candidate of one mission needs (model, span, the analysis, the cache of
    ``auto`` durations)."""

    def __init__(self, mission: MissionRecord, model: VehicleModel, layout: ThrusterLayout):
        from odinc.compiler.auto.duration import _shrunk

        self.mission, self.model, self.layout = mission, model, layout
        self.span = wrench_span(layout)
        self.translations = motion_family(model, self.span, "translate")
        self.rotations = motion_family(model, self.span, "rotate")
        self.axes = axes(model, self.span, self.rotations)
        self.normals = translation_normals(model, self.span)
        self.box = _shrunk(layout, mission.margin)
        self.auto_cache: dict = {}
        self.floor_s = fit_floor_s(mission, self.span.rank)

    def auto(self, leg, start: PlannedLeg):
        """``leg`` with its shortest duration under the thrusters' margin."""
        from odinc.compiler.auto.duration import _shortest_duration

        key = (leg_key(leg), start.start_rotation.tobytes())
        if key not in self.auto_cache:
            self.auto_cache[key] = _shortest_duration(self.mission, self.model, self.layout,
                                                      self.box, leg, start)
        return self.auto_cache[key]


class _Rejected(Exception):
    """A candidate piece that cannot fly: why, in a few words."""


def _judge(ctx: _Context, planned: PlannedLeg) -> None:
    """Reject a piece whose end pose cannot be held at rest or whose wrench leaves S."""
    from odinc.compiler.plan.flows import Plan

    end = pose_holds(ctx.model, ctx.span, Plan((planned,), planned.duration_s))[-1]
    if ctx.model.restoring and not end.held:
        raise _Rejected(f"the pose {pose_text(end)} it passes cannot be held at rest: "
                        f"the restoring wrench there {hold_need_text(ctx.span, end.hold_n)}")
    need = leg_needs(ctx.model, ctx.span, [planned])[0]
    if not need.flyable:
        what = "the restoring compensation along" if need.restoring_only else "the wrench of"
        raise _Rejected(f"{what} {planned.label.split(' (')[0]} leaves the span")


def _at_floor(ctx: _Context, leg, start: PlannedLeg, found):
    """``found`` (a ChosenDuration) lengthened to ``ctx.floor_s``, with the load there."""
    from odinc.compiler.auto.duration import _load
    from odinc.compiler.schedule.plateaus import leg_plateaus
    from odinc.compiler.thrusts.allocation import allocate_bounded, allocate_pinv

    planned = plan_leg(replace(leg, duration_s=ctx.floor_s), start.path, 0, 0.0,
                       start.start_rotation, start.start_position_m, ctx.mission.profile)
    wrench = np.stack([p.wrench for p in leg_plateaus(ctx.model, planned)], axis=1)
    thrust = (allocate_pinv(ctx.layout, wrench) if ctx.mission.allocation == "pinv"
              else allocate_bounded(ctx.box, wrench))
    load, i = _load(ctx.layout, thrust)
    return replace(found, duration_s=ctx.floor_s, limited_by="shooting",
                   thruster=ctx.layout.names[i], load=load)


def fit_floor_s(mission: MissionRecord, rank: int) -> float:
    """The least duration of an inserted (``auto``) piece, s: the shooting fit (spec 4.7)
    meets a leg's 12 end conditions with its plateau values, each in the rank-r span, so a
    piece needs ⌈12 / r⌉ plateaus, i.e. its two Eq. 18 plateaus (a rest-to-rest drive
    changes sign once) each split by ``max_plateau_s`` (2 s when null) into
    p = ⌈⌈12 / r⌉ / 2⌉ parts: longer than 2 (p − 1) max_plateau_s, plus the two ramps
    around it. 0 with ``method: impulse`` (no fit)."""
    d = mission.discretise
    if d.method != "shooting" or rank <= 0:
        return 0.0
    parts = math.ceil(math.ceil(12 / rank) / 2)
    plateau_s = d.max_plateau_s if d.max_plateau_s is not None else 2.0
    return 2.0 * (parts - 1) * plateau_s + 2.0 * d.ramp_s


def _plan_pieces(ctx: _Context, pieces: list, path: tuple, rot: np.ndarray, pos: np.ndarray):
    """Plan ``pieces`` [(leg, auto?)] from a pose; returns (legs with durations, planned
    legs, chosen durations) or raises InfeasibleError when an ``auto`` duration cannot be
    found (a lost degree of freedom, or a hold beyond the margin)."""
    out, planned, chosen = [], [], []
    t = 0.0
    profile = ctx.mission.profile
    for leg, auto in pieces:
        if auto:
            trial = plan_leg(replace(leg, duration_s=leg.least_duration_s()), path,
                             0, t, rot, pos, profile)
            _judge(ctx, trial)  # the pose it reaches and its wrench, before any search
            found = ctx.auto(leg, trial)
            if found.duration_s < ctx.floor_s:
                found = _at_floor(ctx, leg, trial, found)
            leg = replace(leg, duration_s=found.duration_s)
            chosen.append((leg, replace(found, replanned=True)))
        elif leg.kind == "translate":
            # The leg's own duration, unless the motion flown turned needs longer to stay
            # within the thrusters' margin (two horizontal thrusters make every horizontal
            # force of the diagonal): then the shortest that does (the auto duration).
            # And at least what the shooting fit needs in the span, as an inserted piece.
            trial = plan_leg(leg, path, 0, t, rot, pos, profile)
            found = ctx.auto(leg, trial)
            if found.duration_s < ctx.floor_s:
                found = _at_floor(ctx, leg, trial, found)
            if found.duration_s > leg.duration_s:
                leg = replace(leg, duration_s=found.duration_s)
                chosen.append((leg, replace(found, replanned=True)))
        p = plan_leg(leg, path, 0, t, rot, pos, profile)
        out.append(leg)
        planned.append(p)
        rot, pos = p.end_pose()
        t += p.duration_s
    return out, planned, chosen


def _candidates(ctx: _Context, leg, planned: PlannedLeg):
    """(how, pieces, same path?) candidates for one unflyable leg: pieces [(leg, auto?)];
    those that keep the leg's path (re-expressed under a rotation) first."""
    r0, p0 = planned.start_rotation, planned.start_position_m
    r1, p1 = planned.end_pose()
    auto = getattr(leg, "duration_s", None) == AUTO
    profile = getattr(leg, "profile", None)
    name = leg.name
    out: list[tuple[str, list, bool]] = []

    def reexpress(base, how_prefix: str, rot: np.ndarray, base_auto: bool) -> list[tuple[str, list]]:
        flows_body = [f.vector[:3] for f in _flows_of(base, rot, p0) if f.frame == "body"]
        flows_earth = [f.vector[:3] for f in _flows_of(base, rot, p0) if f.frame == "earth"]
        found = []
        for axis in ctx.axes:
            for psi in angles(ctx.normals, axis, flows_body, flows_earth, rot)[:MAX_ANGLES]:
                if abs(psi) < 1e-12:
                    continue
                into = forward_angle(ctx.model, ctx.span, axis, psi)
                back = forward_angle(ctx.model, ctx.span, axis, -psi)
                if into is None or back is None:
                    continue
                turned = _rotated_copy(base, axis_rotation(axis, psi))
                pieces = [(_rotation_leg(axis, into, _name(name, leg.kind, "turn-in"), profile), True),
                          (turned, base_auto),
                          (_rotation_leg(axis, back, _name(name, leg.kind, "turn-out"), profile), True)]
                how = (f"{how_prefix}flown turned {math.degrees(psi):+.4g} deg about "
                       f"body axis {_axis_text(axis)}")
                found.append((how, pieces))
        return found

    no_turn = np.allclose(r0, r1, atol=1e-12)
    if leg.kind != "settle" and _translates_only(leg) and no_turn:
        out += [(how, pieces, True) for how, pieces in reexpress(leg, "", r0, auto)]
    # a straight translation and the relative rotation, in either order
    delta = p1 - p0
    q = r0.T @ r1
    rotations = decompositions(ctx.model, ctx.span, ctx.axes, q) if not no_turn else [[]]
    for order in ("translate first", "rotate first"):
        for parts in rotations[:3]:
            turns = [(_rotation_leg(a, th, _name(name, leg.kind, f"turn{k + 1}"), profile), True)
                     for k, (a, th) in enumerate(parts)]
            how_rot = " then ".join(f"{math.degrees(th):+.4g} deg about {_axis_text(a)}" for a, th in parts)
            if np.linalg.norm(delta) < 1e-9:
                if turns:
                    out.append((f"rotations {how_rot}", turns, False))
                continue
            at = r0 if order == "translate first" else r1
            straight = TranslateLeg(kind="translate", name=_name(name, leg.kind, "straight"),
                                    delta_m=tuple(float(x) for x in at.T @ delta), frame="body",
                                    duration_s=AUTO, profile=profile)
            # the translation keeps the leg's duration (auto stays auto)
            if not auto:
                straight = replace(straight, duration_s=planned.duration_s)
            keep = auto
            moves = [(f"straight {_vec(at.T @ delta)} m", [(straight, keep)])]
            moves += reexpress(straight, "straight, ", at, keep)
            for how_move, move in moves:
                pieces = move + turns if order == "translate first" else turns + move
                text = how_move if not parts else (
                    f"{how_move} then rotations {how_rot}" if order == "translate first"
                    else f"rotations {how_rot} then {how_move}")
                out.append((text, pieces, False))
        if no_turn:
            break
    return out


def _flows_of(leg, rot, pos):
    return plan_leg(leg if getattr(leg, "duration_s", 1.0) != AUTO
                    else replace(leg, duration_s=leg.least_duration_s()),
                    ("legs",), 0, 0.0, rot, pos, "cubic").flows


def _axis_text(axis: np.ndarray) -> str:
    for name, e in (("x", (1, 0, 0)), ("y", (0, 1, 0)), ("z", (0, 0, 1))):
        if np.allclose(axis, e, atol=1e-12):
            return name
    return _vec(axis)


def _vec(v) -> str:
    return "(" + ", ".join(f"{x + 0.0:.4g}" for x in v) + ")"


def _lost_text(span: WrenchSpan) -> str:
    from odinc.compiler.failures.capability import constraint_text

    lost = ", ".join(f"{k} ({_DOF[k]})" for k in span.lost)
    return f"lost {lost}: every wrench of the working thrusters has {constraint_text(span.constraints)}"


def _one_line(exc: InfeasibleError) -> str:
    """An infeasibility in one line: its message, and where that ends with a colon (its
    details say why: ``duration_s: auto cannot help:``), its first detail's text."""
    head = str(exc).splitlines()[0]
    if not head.endswith(":") or not exc.details:
        return head
    first = exc.details[0]
    return f"{head} {first.message if isinstance(first, Problem) else first}"


def _best_replacement(ctx: _Context, original, planned: PlannedLeg, path: tuple):
    """The shortest candidate that replaces a leg (the first that keeps its path, when one
    does): ``(total_s, how, legs, chosen, same_path)`` or None, and why each other failed."""
    model, span = ctx.model, ctx.span
    best, reasons = None, []
    for how, pieces, same_path in _candidates(ctx, original, planned):
        if best is not None and best[4] and not same_path:
            break  # a candidate that keeps the leg's path beats any that changes it
        try:
            legs, pieces_planned, chosen = _plan_pieces(ctx, pieces, path, planned.start_rotation,
                                                        planned.start_position_m)
        except _Rejected as exc:
            reasons.append(f"{how}: {exc}")
            continue
        except InfeasibleError as exc:
            reasons.append(f"{how}: {_one_line(exc)}")
            continue
        r_end, p_end = pieces_planned[-1].end_pose()
        r1, p1 = planned.end_pose()
        if (np.linalg.norm(p_end - p1) > END_TOL + 1e-12 * np.linalg.norm(p1)
                or np.linalg.norm(rotation_log(r1.T @ r_end)) > END_TOL):
            reasons.append(f"{how}: does not end at the leg's end")
            continue
        bad = [n for n in leg_needs(model, span, pieces_planned) if not n.flyable]
        if bad:
            reasons.append(f"{how}: {bad[0].label} leaves the span")
            continue
        total = sum(p.duration_s for p in pieces_planned)
        if best is None or total < best[0] - 1e-9:
            best = (total, how, legs, chosen, same_path)
    return best, reasons


def replan_mission(mission: MissionRecord, model: VehicleModel,
                   layout: ThrusterLayout) -> tuple[MissionRecord, Replan, tuple]:
    """Replace every leg the working thrusters cannot fly (module docstring).

    Returns
    -------
    mission : MissionRecord
        The mission with the replaced legs' ``auto`` durations set (so that
        :func:`odinc.compiler.auto.duration.resolve_auto_durations` leaves them: their
        replacements have their own).
    replan : Replan
    chosen : tuple of ChosenDuration
        The ``auto`` durations of the replacement pieces (labelled by the pieces).

    Raises
    ------
    ReplanError
        At the first planned pose that cannot be held at rest, or the first leg no
        candidate replaces (one line: the pose, the lost degree of freedom, the reason).
    """
    from odinc.compiler.auto.duration import with_durations

    ctx = _Context(mission, model, layout)
    span = ctx.span
    least = {path: leg.least_duration_s() for path, leg in auto_legs(mission.legs)}
    guess = with_durations(mission, least) if least else mission
    originals: dict[int, tuple] = {}

    def record_leg(k, leg, path):
        originals[k] = (leg, path)

    plan = plan_mission(guess, rewrite=record_leg)
    as_written = plan
    who = ", ".join(span.failed)
    replaced: list[ReplacedLeg] = []
    # A survey's tilted pose (a `settle` its expansion chose to point the camera) that
    # cannot be held is re-expanded level: the settle becomes a hold, so the passes after
    # it fly at the attitude before it (less coverage, reported by the survey's figures).
    # Any other pose that cannot be held is refused: the mission names it.
    drops: dict[int, object] = {}
    while True:
        unheld = _first_unheld(model, span, plan)
        if unheld is None:
            break
        index, pose = unheld
        leg, path = originals[index] if index >= 0 else (None, ("start",))
        if leg is None or leg.kind != "settle" or not _in_survey(mission, path) or index in drops:
            where = "" if pose.path == ("start",) else f"{pose.where}: "
            raise ReplanError(pose.path, (
                f"{where}the pose {pose_text(pose)} cannot be held at rest with {who} "
                f"failed ({_lost_text(span)}): the restoring wrench there "
                f"{hold_need_text(span, pose.hold_n)}"))
        hold = HoldLeg(kind="hold", name=leg.name, duration_s=leg.duration_s)
        drops[index] = hold
        planned = plan.legs[index]
        replaced.append(ReplacedLeg(
            path, planned.label, index,
            f"its pose {pose_text(pose)} cannot be held at rest: the restoring wrench there "
            f"{hold_need_text(span, pose.hold_n)}",
            "survey re-expanded level: a hold in place of the tilt (the passes after it keep "
            "the attitude before it)", (hold,), planned.duration_s, planned.duration_s))
        plan = plan_mission(guess, rewrite=lambda k, leg, path: [drops[k]] if k in drops else None)
    needs = leg_needs(model, span, plan.legs)
    chosen_all: list = []
    auto_paths: dict = {}
    for need in needs:
        if need.flyable or need.index in drops:
            continue
        leg, path = originals[need.index]
        # the file's leg (with `auto` if it had it) at the guess's index
        original = _original_leg(mission, path, leg)
        planned = plan.legs[need.index]
        why = ", ".join(f"{c} {need.outside_n[k]:.3g} {'N' if k < 3 else 'N·m'}"
                        for k, c in enumerate("XYZKMN") if need.outside_n[k] > 1e-6)
        best, reasons = _best_replacement(ctx, original, planned, path)
        if best is None:
            r1, p1 = planned.end_pose()
            # round(...) + 0.0: a rounded −0 prints as 0
            position = ", ".join(f"{round(x, 3) + 0.0:.3f}" for x in p1)
            attitude = ", ".join(f"{round(math.degrees(a), 1) + 0.0:.1f}"
                                 for a in euler_from_rotation(r1[:, :, None])[:, 0])
            end = f"({position}) m, ({attitude}) deg"
            held = [r for r in reasons if "cannot be held" in r]
            fallback = ("no rotation about the axes that remain turns the needed motion into "
                        "one that remains")
            reason = (held or reasons or [fallback])[0]
            raise ReplanError(path, (
                f"{planned.label}: no motion that remains reaches its end pose {end} "
                f"{f'with {who} failed' if who else 'with every thruster working'} "
                f"({_lost_text(span)}; the leg needs {why}); what remains: "
                f"{family_text(ctx.translations)}; {family_text(ctx.rotations)}; tried "
                f"{len(reasons)} sequences, e.g. {reason}"))
        total, how, legs, chosen, _ = best
        replaced.append(ReplacedLeg(path, planned.label, need.index, f"needs {why} outside the span",
                                    how, tuple(legs), planned.duration_s, total))
        chosen_all += chosen
        if getattr(original, "duration_s", None) == AUTO:
            auto_paths[path] = least[path]
    from odinc.compiler.plan.planner import leg_label

    replaced.sort(key=lambda r: r.index)
    if drops:  # a tilt dropped for good (the survey ends in it): the end attitude changes
        replaced = _note_end(as_written, plan_mission(guess, rewrite=Replan(tuple(replaced)).rewrite()),
                             replaced, max(drops))
    chosen_out = tuple(replace(found, path=r.path, label=leg_label(piece, r.path))
                       for r in replaced for piece, found in chosen_all if piece in r.legs)
    out = with_durations(mission, auto_paths) if auto_paths else mission
    return out, Replan(tuple(replaced)), chosen_out


def _note_end(as_written, replanned, replaced: list[ReplacedLeg], last_drop: int) -> list[ReplacedLeg]:
    """``replaced`` with the last dropped tilt's ``how`` saying so when the mission then
    ends at another attitude than as written (the position is the same)."""
    (r0, _), (r1, _) = as_written.legs[-1].end_pose(), replanned.legs[-1].end_pose()
    if np.linalg.norm(rotation_log(r0.T @ r1)) <= END_TOL:
        return replaced
    att = ", ".join(f"{math.degrees(a) + 0.0:.1f}" for a in euler_from_rotation(r0[:, :, None])[:, 0])
    new = ", ".join(f"{math.degrees(a) + 0.0:.1f}" for a in euler_from_rotation(r1[:, :, None])[:, 0])
    return [replace(r, how=f"{r.how}; the mission then ends at attitude ({new}) deg, not at the "
                           f"written ({att}) deg, which cannot be held at rest")
            if r.index == last_drop else r for r in replaced]


def _first_unheld(model: VehicleModel, span: WrenchSpan, plan) -> tuple[int, PoseHold] | None:
    """(index of the leg whose end pose, −1 for the start, PoseHold) of the first planned
    pose that cannot be held at rest, or None."""
    for k, pose in enumerate(pose_holds(model, span, plan)):
        if not pose.held and model.restoring:
            return k - 1, pose
    return None


def _in_survey(mission: MissionRecord, path: tuple) -> bool:
    """True when ``path`` is a geometric (survey) leg's: its children share it."""
    return getattr(leg_at(mission, path), "kind", None) in SURVEY_LEG_KINDS


def _original_leg(mission: MissionRecord, path: tuple, planned_leg):
    """The leg at ``path`` in the file when it is a primitive leg there (so an ``auto``
    duration is seen as ``auto``), else the planned one (a survey leg's child)."""
    try:
        node = leg_at(mission, path)
    except (AttributeError, IndexError, TypeError):
        return planned_leg
    kind = getattr(node, "kind", None)
    return node if kind == planned_leg.kind else planned_leg


def replan_json(replan: Replan) -> list[dict]:
    """plan.json's ``"replanned"``: the legs replaced, by what, why."""
    return [{"field": format_path(r.path), "label": r.label, "why": r.why, "how": r.how,
             "duration_s": r.duration_s, "replacement_duration_s": r.replacement_s,
             "legs": [leg_json(leg) for leg in r.legs]}
            for r in replan.replaced]


def replan_view_lines(entries: list[dict]) -> list[str]:
    """``odinc plan``'s lines about the replaced legs (from :func:`replan_json`)."""
    if not entries:
        return ["lost_dof: replan: every leg flies with the working thrusters as planned"]
    out = [f"lost_dof: replan: {len(entries)} leg{'s' if len(entries) > 1 else ''} replaced"]
    for e in entries:
        out.append(f"{e['field']}: {e['label']} ({e['duration_s']:g} s) {e['why']}: "
                   f"{e['how']}; {len(e['legs'])} legs, {e['replacement_duration_s']:g} s")
    return out
