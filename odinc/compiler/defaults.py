"""The compiler's table of defaults: the constants of the schedule (Eq. 18) and of the
shooting fit, each read from the module that uses it, with the reason its comment there
gives. The constants stay beside the code that reads them; this table only collects them.
:func:`odinc.api.defaults` joins it with the tables of the layers below, the mission file's
and the integrator's (there, since the mission file's table reads the pydantic models, which
no compiler module but :mod:`odinc.compiler.build` imports).

Examples
--------
>>> table = compiler_defaults()
>>> table["compiler.shooting.sensitivity.NODE_STEP_S"].value
0.2
>>> table["compiler.shooting.sensitivity.NODE_STEP_S"].reason.split(" (")[0]
'Largest spacing'
"""

from __future__ import annotations

#: Upper-case names of those modules that are no default (a description of the method).
NOT_DEFAULTS = ("METHOD",)


def compiler_defaults() -> dict:
    """``compiler.<package>.<module>.NAME`` → :class:`odinc._defaults.Default`, for the
    schedule's and the shooting fit's modules, in the order of the pipeline."""
    from odinc._defaults import constants
    from odinc.compiler.schedule import plateaus, roots
    from odinc.compiler.shooting import (
        cost,
        deviation,
        fit,
        flights,
        layout,
        order,
        sensitivity,
        solve,
        tracking,
    )

    table: dict = {}
    for module in (plateaus, roots, layout, cost, fit, order, solve, flights, sensitivity,
                   tracking, deviation):
        prefix = module.__name__.removeprefix("odinc.")
        table.update({k: v for k, v in constants(module, prefix).items()
                      if k.rsplit(".", 1)[1] not in NOT_DEFAULTS})
    return table
