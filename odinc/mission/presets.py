"""Every preset a mission can name, in one registry: vehicles, thruster layouts, bulbs.

The vehicle presets are data, each number with its source: ``odin`` is Table 1 of the
paper (ODIN, the University of Hawai'i's spherical AUV); values the paper does not publish
are marked *provisional* with the reasoning behind them. Thruster layouts and bulbs are
built by functions of :mod:`odinc.model`, named here and imported only when a mission
uses them, so that reading a mission does not import the model kernels. A new preset is
one entry here; the schema and the compiler read these mappings.
"""

from __future__ import annotations

from importlib import import_module
from types import MappingProxyType
from typing import TYPE_CHECKING, Any

from odinc._record import ValueRecord, record

if TYPE_CHECKING:
    from odinc.model.bulb import Bulb
    from odinc.model.thrusters import ThrusterLayout

#: ODIN, Table 1 of the paper unless marked otherwise. Keys are the mission's keys.
ODIN = MappingProxyType(
    {
        "mass_kg": 123.8,  # Table 1
        "added_mass_kg": (70.0, 70.0, 70.0),  # Table 1: M_f^u, M_f^v, M_f^w
        "inertia_kg_m2": (5.46, 5.29, 5.72),  # Table 1: I_xx, I_yy, I_zz
        "added_inertia_kg_m2": (0.0, 0.0, 0.0),  # Table 1: J_f^p, J_f^q, J_f^r
        # Translational drag: D1 = 231 kg/m is the paper's value for surge (Example 1,
        # from [Smith 2008]); ODIN's hull is a sphere, so sway and heave take the same
        # value (provisional: the thrusters and mounts break the symmetry slightly).
        # Rotational drag: not published. Provisional estimate 3.0 kg·m² for each axis:
        # the sphere itself has almost no pressure drag in rotation, so the moment comes
        # from the four thruster mounts, each about 0.02 m² of frontal area at 0.40 m from
        # the centre, with C_d ≈ 1: D ≈ ½ ρ C_d Σ A r³ = ½·1025·1·(4·0.02)·0.40³ ≈ 2.6,
        # rounded up to 3.0 kg·m². It shapes only how fast attitude errors damp.
        "drag": (231.0, 231.0, 231.0, 3.0, 3.0, 3.0),
        "weight_n": 1214.5,  # Table 1: W = m g
        "buoyancy_n": 1215.8,  # Table 1: B = ρ g V
        "cg_m": (0.0, 0.0, 0.0),  # Table 1: the body frame's origin
        "cb_m": (0.0, 0.0, -0.007),  # Table 1: CB 7 mm above CG (z down)
    }
)

#: Vehicle presets by name (spec 3.1): the values of every ``vehicle`` key, SI units.
VEHICLE_PRESETS = MappingProxyType({"odin": ODIN})


def _call(target: str) -> Any:
    """Import ``module:function`` and call it."""
    module, function = target.split(":")
    return getattr(import_module(module), function)()


@record
class ThrusterPreset(ValueRecord):
    """A thruster layout by name (spec 3.2).

    Attributes
    ----------
    unit_names : tuple of str
        The units' names in the layout's order, for checking ``failed:`` at load without
        building the layout (a test checks that they are the built layout's names).
    builder : str
        ``module:function`` returning the :class:`~odinc.model.thrusters.ThrusterLayout`.
    """

    unit_names: tuple[str, ...]
    builder: str

    def layout(self) -> ThrusterLayout:
        """The layout, every thruster working."""
        layout: ThrusterLayout = _call(self.builder)
        return layout


#: Thruster presets by name; the first is the default layout of a mission.
THRUSTER_PRESETS = MappingProxyType({
    "odin8": ThrusterPreset(unit_names=("H1", "H2", "H3", "H4", "V1", "V2", "V3", "V4"),
                            builder="odinc.model.thrusters:odin8_layout"),
})

#: The layout of a mission that names none (spec 3.2).
DEFAULT_THRUSTER_PRESET = next(iter(THRUSTER_PRESETS))


@record
class BulbPreset(ValueRecord):
    """A bulbous bow to survey by name (issue #5).

    Attributes
    ----------
    builder : str
        ``module:function`` returning the :class:`~odinc.model.bulb.Bulb`.
    """

    builder: str

    def bulb(self) -> Bulb:
        """The bulb's geometry (SI, radians)."""
        bulb: Bulb = _call(self.builder)
        return bulb


#: Bulb presets by name: Fig. 4's full-size bow and the pool model of Section 4.
BULB_PRESETS = MappingProxyType({
    "full_scale": BulbPreset("odinc.model.bulb:full_scale_bulb"),
    "pool_scale": BulbPreset("odinc.model.bulb:pool_scale_bulb"),
})
