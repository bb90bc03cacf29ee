"""The on-board loops and the uncertainty of one ``odinc simulate``: ``--feedback``,
``--position-fix-hz``, the mission's ``feedback:`` section, ``--uncertainty`` and the
``--mc-*`` overrides, checked and turned into the simulator's records; and the refusals of
the options that would be accepted and do nothing or fight (``--yaw-pd``, the contact
options without a bulb, ``--start-over-ground`` in still water)."""

# No ``from __future__ import annotations``: see odinc/cli/options.py.
import math
from typing import TYPE_CHECKING, Any

import typer

from odinc.cli.options import check_range
from odinc.cli.text import echo
from odinc.cli.usage import OptionError
from odinc.mission.feedback import (
    DEFAULT_NOISE,
    LOOP_NAMES,
    MAX_RATE_HZ,
    MIN_RATE_HZ,
    gains_of,
    idle_loop_problem,
    loop_rate_hz,
    noise_of,
    rigid_inertia,
    stability_problem,
)

if TYPE_CHECKING:
    from odinc.flight.fly import Perturbation
    from odinc.integrate.feedback import Feedback


def parse_loops(text: str | None, mission_loops: list[str]) -> tuple[str, ...]:
    """The loops that are on: ``--feedback`` (``none`` or a comma list), else the mission's."""
    if text is None:
        return tuple(name for name in LOOP_NAMES if name in mission_loops)
    names = [part.strip() for part in text.split(",")]
    if names == ["none"]:
        return ()
    allowed = ", ".join(LOOP_NAMES)
    for name in names:
        if name not in LOOP_NAMES:
            raise OptionError("--feedback", f"unknown loop {name!r}: expected none or a comma "
                              f"list of {allowed}")
    if len(set(names)) != len(names):
        raise OptionError("--feedback", f"a loop is listed twice in {text!r}")
    return tuple(name for name in LOOP_NAMES if name in names)


def feedback_of(names: tuple[str, ...], spec: Any, vehicle: dict, model: Any, layout: Any,
                position_fix_hz: float | None) -> "Feedback | None":
    """The :class:`~odinc.integrate.feedback.Feedback` of the loops ``names``: each loop's gains,
    rate and noise from the mission's ``feedback:`` section ``spec`` (or None), the
    provisional design where it gives none (:func:`odinc.integrate.feedback.design_gains`), and
    ``--position-fix-hz`` for the position fix's rate. Raises OptionError."""
    if position_fix_hz is not None:
        check_range("--position-fix-hz", position_fix_hz, MIN_RATE_HZ, MAX_RATE_HZ, " Hz")
        if "position" not in names:
            raise OptionError("--position-fix-hz", "only with the position loop on "
                              "(--feedback ...,position)")
    if not names:
        return None
    from odinc.integrate.feedback import Feedback, Loop, design_gains

    loops = []
    for name in names:
        given = None if spec is None else getattr(spec, name)
        rate = position_fix_hz if name == "position" and position_fix_hz is not None \
            else loop_rate_hz(spec, name)
        if rate is None:
            raise OptionError("--feedback", "the position loop needs its fix's rate: "
                              "--position-fix-hz HZ or feedback.position.rate_hz in the mission "
                              "(ODIN has no horizontal fix, so there is no default)")
        kp, kd = gains_of(given) if given is not None else (None, None)
        if kp is None or kd is None:
            kp, kd = design_gains(model, name, rate, layout)
        problem = (stability_problem(kp, kd, rate, rigid_inertia(vehicle, name))
                   or idle_loop_problem(kp, kd))  # every loop here is on
        if problem is not None:
            raise OptionError("--position-fix-hz" if name == "position" else "--feedback",
                              f"{name}: {problem}")
        noise, rate_noise = noise_of(given, name)
        default_noise, default_rate_noise = DEFAULT_NOISE[name]
        loops.append((name, Loop(float(kp), float(kd), float(rate),
                                 default_noise if noise is None else noise,
                                 default_rate_noise if rate_noise is None else rate_noise)))
    return Feedback(tuple(loops))


def unpushable_loop(names: tuple[str, ...], layout: Any) -> str | None:
    """Why one of the loops ``names`` cannot act, or None: its axis is one that no working
    thruster can push along (:func:`odinc.integrate.feedback.axis_capacity` is 0), so its
    wrench would be lost whole in the allocation while it reported itself on."""
    if not names or layout is None:
        return None
    from odinc.integrate.feedback import axis_capacity

    failed = ", ".join(n for n, f in zip(layout.names, layout.failed) if f)
    for name in names:
        if axis_capacity(layout, name) == 0.0:
            axis = "surge or sway" if name == "position" else {
                "depth": "heave", "roll": "roll", "pitch": "pitch", "yaw": "yaw"}[name]
            why = f" (failed: {failed})" if failed else " (the layout's thrusters)"
            return (f"the {name} loop cannot act: no working thruster pushes in {axis}{why}; "
                    "leave it out")
    return None


def feedback_json(feedback: "Feedback | None", sensor_noise: bool) -> dict:
    """The loops as used, for the JSON report (SI; attitude noise in degrees):
    ``sensor_noise`` says whether the flights drew their sensors' noise (a Monte Carlo
    whose uncertainty keeps it); without it every noise is reported as the 0 it was, the
    single flight's and ``--uncertainty none``'s (the declared values are the mission's)."""
    if feedback is None:
        return {"loops": []}
    out: dict[str, Any] = {"loops": list(feedback.names), "sensor_noise": sensor_noise}
    used = 1.0 if sensor_noise else 0.0
    for name, loop in feedback.loops:
        angular = name in ("roll", "pitch", "yaw")
        noise, rate_noise = used * loop.noise, used * loop.rate_noise
        out[name] = ({"kp_n_m_per_rad": loop.kp, "kd_n_m_s_per_rad": loop.kd,
                      "rate_hz": loop.rate_hz, "noise_deg": math.degrees(noise),
                      "rate_noise_deg_s": math.degrees(rate_noise)} if angular else
                     {"kp_n_per_m": loop.kp, "kd_n_s_per_m": loop.kd, "rate_hz": loop.rate_hz,
                      "noise_m": noise, "rate_noise_m_s": rate_noise})
    return out


def check_still_water_start(perturbation: "Perturbation", spread) -> None:
    """``--start-over-ground`` needs a current: in still water at rest in the water is at rest
    over the ground, and the option would be accepted and change nothing (found by an
    attack). A current is ``--current-m-s`` or a Monte Carlo's drawn one."""
    if not perturbation.start_over_ground:
        return
    drawn = spread is not None and spread.current_sd_m_s > 0.0
    if drawn or bool(perturbation.current_earth_m_s.any()):
        return
    raise OptionError("--start-over-ground", "only in a current (--current-m-s, or a Monte "
                      "Carlo whose --uncertainty or --mc-current-sd-m-s draws one): in still "
                      "water the vehicle at rest in the water is at rest over the ground")


def refuse_yaw_pd_beside_the_loop(yaw_pd, loops: tuple[str, ...], source: str) -> None:
    """``--yaw-pd`` holds the start yaw, the yaw loop (from ``source``) tracks the
    reference's: together they fight over a turning mission's yaw (a 45° turn ended 35° off
    with exit 0). An OptionError, before the compile when ``--feedback`` asks for the loop."""
    if yaw_pd is not None and "yaw" in loops:
        raise OptionError("--yaw-pd", f"not with the yaw loop on ({source}): the two would fight "
                          "over the yaw of a turning mission; use one")


def refuse_contact_options_without_a_bulb(loaded, allow_contact: bool,
                                           max_contact_probability: float | None) -> None:
    """``--allow-contact`` and ``--max-contact-probability`` judge contacts with the ship
    around a bulb: a mission without one has none, and the options would be accepted and do
    nothing (an OptionError, exit 2, before the compile; found by an attack)."""
    if loaded.mission.bulb is not None:
        return
    for option, given in (("--allow-contact", allow_contact),
                          ("--max-contact-probability", max_contact_probability is not None)):
        if given:
            raise OptionError(option, f"only for a mission with a bulb: {loaded.name} has "
                              "none, so no flight can come near one")


def check_yaw_pd_gains(gains, model) -> None:
    """Exit 2, one line, when a ``--yaw-pd`` gain is over the ceiling the vehicle's yaw
    inertia allows (:func:`odinc.integrate.controls.yaw_pd_gain_ceilings`: the loop stays slower
    than the integrator's stable step at ODIN's 10 Hz control period, 0.1 s)."""
    if gains is None:
        return
    from odinc.integrate.controls import yaw_pd_gain_ceilings

    if not any(gains):  # the loop would do nothing while the report said it was on
        raise OptionError("--yaw-pd", "kp = kd = 0 holds nothing; give a gain, or leave the "
                          "option out")
    inertia = float(model.inertia_kg_m2[2])
    for name, gain, ceiling, unit in zip(("kp", "kd"), gains, yaw_pd_gain_ceilings(inertia),
                                         ("N m/rad", "N m s/rad")):
        if gain > ceiling:  # at most 100 columns: odinc: --yaw-pd: kd 100000 is over 337.5 ...
            echo(f"odinc: --yaw-pd: {name} {gain:g} is over {ceiling:.4g} {unit}, the ceiling "
                 f"for a yaw inertia of {inertia:g} kg m2", err=True)
            raise typer.Exit(2)
