"""The compiler's table of defaults: the constants of the schedule (Eq. 18) and of the
shooting fit, each read from the module that uses it, with the reason its comment there
gives. The constants stay beside the code that reads them; this table only collects them.
:func:`defaults` (``odinc.api.defaults``) joins it with the tables of the layers below, the
mission file's and the integrator's.

Examples
--------
>>> table = compiler_defaults()
>>> table["compiler.shooting.fit.PERTURBATION"].value
0.001
>>> table["compiler.shooting.fit.PERTURBATION"].reason
'Central-difference perturbation of a plateau value, N or N·m.'
"""

from __future__ import annotations

from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from odinc._defaults import Defaults

#: Upper-case names of those modules that are no default (a description of the method).
NOT_DEFAULTS = ("METHOD",)


def compiler_defaults() -> dict:
    """``compiler.<package>.<module>.NAME`` → :class:`odinc._defaults.Default`, for the
    schedule's and the shooting fit's modules, in the order of the pipeline."""
    from odinc._defaults import constants
    from odinc.compiler.schedule import plateaus, roots
    from odinc.compiler.shooting import cost, fit, flights, layout, order, solve, tracking

    table: dict = {}
    for module in (plateaus, roots, layout, cost, fit, order, solve, flights, tracking):
        prefix = module.__name__.removeprefix("odinc.")
        table.update({k: v for k, v in constants(module, prefix).items()
                      if k.rsplit(".", 1)[1] not in NOT_DEFAULTS})
    return table


def defaults(prefix: str = "") -> Defaults:
    """The defaults of every layer whose name starts with ``prefix``: the mission file's
    keys and limits (``mission.``), the integrator's (``integrate.``), the schedule's and the
    shooting fit's constants (``compiler.``). Each is a :class:`~odinc._defaults.Default`
    (name, value, reason); ``print`` the result for the readable table. The values are
    the ones the code uses: each is read from the module that uses it."""
    from odinc._defaults import Defaults
    from odinc.integrate.defaults import integrate_defaults
    from odinc.mission.defaults import mission_defaults

    tables = {**mission_defaults(), **integrate_defaults(), **compiler_defaults()}
    return Defaults(d for name, d in tables.items() if name.startswith(prefix))
