"""A compiled mission refused, or allowed with a warning: saturation and path-deviation
lines for stderr."""

# No ``from __future__ import annotations``: see odinc/cli/options.py.
from odinc.errors import InfeasibleError


def infeasible_lines(exc: InfeasibleError) -> list[str]:
    """An InfeasibleError as stderr lines: its message, then one line per detail."""
    return str(exc).splitlines() + [str(d) for d in exc.details]


def saturation_lines(loaded, compiled, check: bool = False) -> list[str]:
    """The saturation error of a compiled mission as stderr lines ([] when none); ``check``:
    as ``odinc check`` says it (it writes nothing either way)."""
    from odinc.compiler.thrusts.feasibility import saturation_error

    exc = saturation_error(compiled.thrust_summary, compiled.plan, compiled.schedule,
                           check=check)
    if exc is None:
        return []
    return infeasible_lines(exc.located(str(loaded.source.file), loaded.source.locate))


def deviation_lines(loaded, compiled, check: bool = False) -> list[str]:
    """The path-deviation error of a shooting fit as stderr lines ([] when every leg is
    within discretise.max_path_deviation_m, or without a fit); ``check``: as ``odinc
    check`` says it."""
    if compiled.shooting is None:
        return []
    from odinc.compiler.shooting.deviation import deviation_error

    d = compiled.mission.discretise
    exc = deviation_error(compiled.shooting, compiled.plan, d.max_path_deviation_m,
                          d.max_attitude_deviation_deg,
                          allowing="pass the check" if check else "write the schedule anyway")
    if exc is None:
        return []
    return infeasible_lines(exc.located(str(loaded.source.file), loaded.source.locate))


def refused_lines(results: list, allow_saturation: bool, allow_deviation: bool,
                  check: bool = False) -> list[str]:
    """The stderr lines refusing compiled missions, ``results`` their ``(loaded, compiled)``
    pairs: every mission's saturation unless ``allow_saturation`` (--allow-saturation), then
    every mission's path deviation unless ``allow_deviation`` (--allow-deviation); [] when
    nothing is refused. ``check``: as ``odinc check`` says them."""
    lines = [] if allow_saturation else [line for loaded, compiled in results
                                         for line in saturation_lines(loaded, compiled, check)]
    if not allow_deviation:
        lines += [line for loaded, compiled in results
                  for line in deviation_lines(loaded, compiled, check)]
    return lines


def allowed_warnings(compiled) -> list[str]:
    """The warnings of a mission written although it saturates or strays (it was refused
    otherwise, :func:`refused_lines`): saturation's, then deviation's."""
    return saturation_warnings(compiled) + deviation_warnings(compiled)


def deviation_warnings(compiled) -> list[str]:
    """A warning for a mission compiled with --allow-deviation although it strays."""
    r = compiled.shooting
    if r is None:
        return []
    d = compiled.mission.discretise
    out = []
    for values, limit, what, unit, key in (
            (r.path_deviation_m, d.max_path_deviation_m, "stray up to {} m from the planned path",
             "m", "path_deviation_m"),
            (r.attitude_deviation_deg, d.max_attitude_deviation_deg,
             "turn up to {} deg from their planned attitudes", "deg", "attitude_deviation_deg")):
        if (values > limit).any():
            out.append(f"deviation allowed: {int((values > limit).sum())} of {len(values)} legs "
                       f"{what.format(f'{float(values.max()):.3g}')} (discretise.max_{key} "
                       f"{limit:g} {unit}); each leg's in plan.json (shooting.leg_ends[].{key})")
    return out


def saturation_warnings(compiled) -> list[str]:
    """A warning for a mission compiled with --allow-saturation although it saturates."""
    th = compiled.thrust_summary
    if not len(th.saturation):
        return []
    names = ", ".join(dict.fromkeys(th.saturation.thruster_name))
    return [(f"saturation allowed: {th.saturated_sample_count} of {th.sample_count} samples saturate "
             f"({names}); marked in plan.json (\"saturation\", thrusters.samples.saturated)")]
