"""Generated missions for the scale benchmarks (issue #12): many short legs, one long leg.

    from generated import many_legs, one_day
    text = many_legs(1000)          # YAML text of a 1000-leg mission
"""

from __future__ import annotations

#: The kinds the many-leg mission cycles through (translations and turns, as a survey does).
_CYCLE = (
    "  - {{kind: translate, delta_m: [1.0, 0, 0], frame: body, duration_s: {d}}}\n",
    "  - {{kind: rotate, axis: yaw, angle_deg: 15, duration_s: {d}}}\n",
    "  - {{kind: translate, delta_m: [0, 0.5, 0], frame: body, duration_s: {d}}}\n",
    "  - {{kind: hold, duration_s: {d}}}\n",
)

_HEAD = """\
odinc: 1
name: {name}
vehicle: {{preset: odin}}
start: {{position_m: [0, 0, 2], attitude_deg: [0, 0, 0]}}
profile: cubic
discretise: {{method: {method}}}
legs:
"""


def many_legs(count: int, method: str = "impulse", leg_s: float = 10.0) -> str:
    """YAML text of a mission of ``count`` legs of ``leg_s`` each, cycling through a surge, a
    yaw turn, a sway and a hold; ``method`` is ``discretise.method``."""
    legs = "".join(_CYCLE[i % len(_CYCLE)].format(d=leg_s) for i in range(count))
    return _HEAD.format(name=f"legs{count}", method=method) + legs


def one_day(method: str = "impulse") -> str:
    """YAML text of a single leg whose schedule lasts one day (86 400 s, the longest mission
    allowed): the leg is 86 397.3 s, and the schedule's three 0.9 s ramps make up the rest
    (the limit counts the schedule with its ramps)."""
    return (_HEAD.format(name="oneday", method=method)
            + "  - {kind: translate, delta_m: [50, 0, 0], frame: body, duration_s: 86397.3}\n")
