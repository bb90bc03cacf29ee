"""odinc/mission/presets.py: the one registry of presets (vehicles, thruster layouts,
bulbs): what each names, that the builders it names build them, and ODIN's Table 1."""

from __future__ import annotations

from types import MappingProxyType

import numpy as np
import pytest
from conftest import NEWTON

from odinc.mission.presets import (
    BULB_PRESETS,
    DEFAULT_THRUSTER_PRESET,
    ODIN,
    THRUSTER_PRESETS,
    VEHICLE_PRESETS,
    BulbPreset,
    ThrusterPreset,
)


def test_thruster_presets_name_the_units_of_their_layouts():
    """``failed:`` is checked at load against the registry's unit names, without building
    the layout: they must be the built layout's names, in its order."""
    for name, preset in THRUSTER_PRESETS.items():
        assert preset.layout().names == preset.unit_names, name


def test_bulb_presets_build_the_kernels_bulbs():
    """The schema's bulb presets are odinc.model.bulb's, by name and by geometry."""
    from odinc.model.bulb import BULB_PRESETS as KERNEL_BULBS

    assert tuple(BULB_PRESETS) == tuple(KERNEL_BULBS)
    for name, preset in BULB_PRESETS.items():
        a, b = preset.bulb(), KERNEL_BULBS[name]()
        assert (a.radius_m, a.length_m, a.heading_rad) == (b.radius_m, b.length_m, b.heading_rad), name
        np.testing.assert_array_equal(a.nose_m, b.nose_m)


def test_odin_gives_every_vehicle_key_and_is_valid():
    """``vehicle: odin`` alone is a complete vehicle: the preset has every key of a vehicle
    mapping, and its values are within the schema's ranges."""
    from odinc.mission.schema import VEHICLE_FIELDS, VehicleSpec

    assert set(ODIN) == set(VEHICLE_FIELDS) and VEHICLE_PRESETS["odin"] is ODIN
    spec = VehicleSpec.model_validate({k: list(v) if isinstance(v, tuple) else v for k, v in ODIN.items()})
    assert spec.resolved() == {k: v for k, v in ODIN.items()}


def test_odin_is_table_1_self_consistent():
    """W = m g with g = 9.81 m/s²: 123.8 kg weigh 1214.478 N, Table 1's 1214.5 N to its
    rounding; slightly buoyant (B − W = 1.3 N, 0.1 % of W), CB above CG (z down: a smaller
    z), so that the restoring moment rights the vehicle; a sphere's added masses and
    translational drags are the same on every axis."""
    assert ODIN["weight_n"] == pytest.approx(ODIN["mass_kg"] * 9.81, abs=0.05 * NEWTON)
    assert 0.0 < ODIN["buoyancy_n"] - ODIN["weight_n"] < 0.01 * ODIN["weight_n"]
    assert ODIN["cb_m"][2] < ODIN["cg_m"][2] and ODIN["cb_m"][:2] == ODIN["cg_m"][:2]
    assert len(set(ODIN["added_mass_kg"])) == 1 and len(set(ODIN["drag"][:3])) == 1


def test_the_registry_is_read_only_and_the_default_layout_is_the_first():
    for registry in (VEHICLE_PRESETS, THRUSTER_PRESETS, BULB_PRESETS, ODIN):
        assert isinstance(registry, MappingProxyType)
        with pytest.raises(TypeError):
            registry["new"] = None  # type: ignore[index]
    assert DEFAULT_THRUSTER_PRESET == next(iter(THRUSTER_PRESETS)) == "odin8"


def test_a_preset_is_built_by_the_function_it_names():
    """``module:function`` is imported and called when the preset is used (not when the
    registry is read), each time anew."""
    preset = ThrusterPreset(unit_names=("H1",), builder="odinc.model.thrusters:odin8_layout")
    assert preset.layout() is not preset.layout() and preset.layout().count == 8
    bulb = BulbPreset("odinc.model.bulb:pool_scale_bulb").bulb()
    assert bulb.radius_m == 0.5
    with pytest.raises(ModuleNotFoundError):
        BulbPreset("odinc.model.no_such_module:x").bulb()
    with pytest.raises(AttributeError):
        BulbPreset("odinc.model.bulb:no_such_bulb").bulb()
