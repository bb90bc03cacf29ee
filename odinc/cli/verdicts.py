"""A flight's verdicts on the command line (``odinc simulate``): a flown contact with the
bulb, the Monte Carlo's contacts against ``--max-contact-probability``, and the
``--tolerance-*`` it exceeds; each a line for stderr, or None / [] when it passes."""

# No ``from __future__ import annotations``: see odinc/cli/options.py.
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from odinc.flight.fly import Flight
    from odinc.flight.montecarlo import MonteCarloFlight


def contact_line(flight: "Flight") -> str | None:
    """The flown path closer to the ship (the bulb or its hull) than the margin, said with the
    time, the gap and the surface; None when it keeps the margin (or there is no bulb)."""
    fs = flight.flown_survey
    if fs is None or not fs.contact:
        return None
    surface = "the ship's hull" if fs.clearance_to_hull else "the bulb"
    what = (f"overlaps {surface} by {-fs.clearance_min_m:.3f} m" if fs.clearance_min_m < 0.0
            else f"comes within {fs.clearance_min_m:.3f} m of {surface}")
    centre = ", ".join(f"{x:.3f}" for x in fs.clearance_position_m)
    return (f"the flown ({flight.control_kind}) path {what} at t = {fs.clearance_t_s:g} s "
            f"(centre at ({centre}) m); bulb.clearance_margin_m = {fs.clearance_margin_m:g} m")


def runs_without_contact(limit: float, confidence: float = 0.95) -> float:
    """The fewest runs that, all without contact, bound the contact probability at ``limit``
    (0 < limit ≤ 1): the one-sided Clopper–Pearson bound of 0 in N is 1 − (1 − c)^(1/N), at
    most P from N ≥ ln(1 − c) / ln(1 − P); inf where that is past a float's range (P below
    about 1e-308; a review found P = 1e-30 ended in an internal error when scipy was asked
    the bound at 3e30 runs)."""
    import math

    if limit >= 1.0:
        return 1
    exact = math.log(1.0 - confidence) / math.log1p(-limit)
    if not math.isfinite(exact):
        return math.inf
    n = math.ceil(exact)

    def bound(runs: int) -> float:  # the closed form, in floats at any N
        return -math.expm1(math.log(1.0 - confidence) / runs)

    if n > 2**52:  # past the float's integers: 1 run more or less is no longer told apart
        return float(n)
    for _ in range(3):  # the float rounding, either way, is a run at most
        if n > 1 and bound(n - 1) <= limit:
            n -= 1
        elif bound(n) > limit:
            n += 1
    return n


def monte_carlo_contact(mc: "MonteCarloFlight | None", limit: float | None) -> str | None:
    """Why the Monte Carlo's contacts fail the command (None when they do not): any run
    closer than the margin, unless ``--max-contact-probability`` P bounds them; and with P,
    a bound above P even without a contact run (too few runs to show P: found by an attack,
    the command said clear with a bound 139 times the P asked for)."""
    if mc is None or mc.contact_runs is None or (not mc.contact_runs and limit is None):
        return None
    bound = mc.contact_probability_upper95
    assert bound is not None
    if not mc.contact_runs:
        assert limit is not None  # no contact and no limit returned above
        if bound <= limit:
            return None
        import math

        from odinc.integrate.defaults import MAX_MONTE_CARLO_RUNS
        from odinc.report.numtext import over

        shown, given = over(bound, limit)
        needed = runs_without_contact(limit)
        show = (f"{needed} runs without contact would show it" if needed <= MAX_MONTE_CARLO_RUNS
                else f"it takes {needed:.3g} runs without contact, more than --monte-carlo "
                     f"allows ({MAX_MONTE_CARLO_RUNS})" if math.isfinite(needed)
                else "no number of runs shows a P this small")
        return (f"no Monte-Carlo run of {mc.runs} flies closer to the bulb or the ship's hull "
                f"than clearance_margin_m = {mc.clearance_margin_m:g} m, but the 95 % upper "
                f"bound {shown} on the contact probability exceeds --max-contact-probability "
                f"{given}: {show}")
    if limit is not None and bound <= limit:
        return None
    if limit is not None:
        from odinc.report.numtext import over

        shown, given = over(bound, limit)
        what = (f"the 95 % upper bound {shown} on the contact probability exceeds "
                f"--max-contact-probability {given}")
    else:
        what = f"upper 95 % bound on the contact probability {bound:.4g}"
    return (f"{mc.contact_runs} of {mc.runs} Monte-Carlo runs fly closer to the bulb or the "
            f"ship's hull than clearance_margin_m = {mc.clearance_margin_m:g} m; {what}")


def tolerance_failures(flight, mc, tolerance_m, tolerance_deg) -> list[str]:
    """One line per exceeded ``--tolerance-*`` (final error, after the release; with a Monte
    Carlo, the 95th percentile of its final errors, which are taken at the last leg end: the
    two judge different instants, and the lines say which)."""
    import math

    from odinc.flight.montecarlo import percentiles

    if mc is None:
        pos, att, what = flight.final_position_error_m, math.degrees(flight.final_attitude_error_rad), "final"
    else:
        pos = float(percentiles(mc.final_position_error_m)[2])
        att = math.degrees(float(percentiles(mc.final_attitude_error_rad)[2]))
        what = "95th percentile (at the last leg end) of the final"
    from odinc.report.numtext import over

    out = []
    if tolerance_m is not None and pos > tolerance_m:
        shown, given = over(pos, tolerance_m, 6)
        out.append(f"{what} position error {shown} m exceeds --tolerance-m {given}")
    if tolerance_deg is not None and att > tolerance_deg:
        shown, given = over(att, tolerance_deg, 6)
        out.append(f"{what} attitude error {shown} deg exceeds --tolerance-deg {given}")
    return out


def accepted_line(mc: "MonteCarloFlight | None", limit: float | None) -> str | None:
    """The line that says ``--max-contact-probability`` P accepted the Monte Carlo (its bound
    at most P; only called when :func:`monte_carlo_contact` passes), or None without P."""
    if mc is None or limit is None or mc.contact_probability_upper95 is None:
        return None
    return (f"accepted: the 95 % upper bound {mc.contact_probability_upper95:.4g} on the "
            f"contact probability is within --max-contact-probability {limit:g}")
