"""Vehicle presets as data, each number with its source.

``odin`` is Table 1 of the paper (ODIN, the University of Hawai'i's spherical AUV).
Values the paper does not publish are marked *provisional* with the reasoning behind
them; replace them when measurements exist.
"""

from __future__ import annotations

from types import MappingProxyType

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

#: ODIN's hull radius (Table 1: diameter 0.64 m), used for clearance.
ODIN_RADIUS_M = 0.32

VEHICLE_PRESETS = MappingProxyType({"odin": ODIN})

#: Thruster layouts by name; the layouts themselves are built in :mod:`odinc.model.thrusters`.
THRUSTER_PRESETS = ("odin8",)

#: Unit names of each thruster preset (spec 3.2), for checking ``failed:`` at load.
PRESET_UNIT_NAMES = MappingProxyType({"odin8": ("H1", "H2", "H3", "H4", "V1", "V2", "V3", "V4")})
