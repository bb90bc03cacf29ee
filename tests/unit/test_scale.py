"""Issue #12 at small sizes (the figures at scale are printed by benchmarks/bench_scale.py): no
cap on leg lists, executor addresses, the leg models looked up by kind. The streaming writers
and the Monte Carlo in chunks are tested in the files of their modules (test_json_output.py,
test_tables.py, test_montecarlo.py)."""

from __future__ import annotations

from pathlib import Path

import pytest

from odinc.api import load_mission, parse_mission_text

ROOT = Path(__file__).resolve().parents[2]
EX1 = ROOT / "missions" / "paper" / "example1-surge.yaml"

def test_a_mission_of_more_than_1000_legs_is_valid():
    legs = "".join("  - {kind: hold, duration_s: 0.5}\n" for _ in range(1500))
    loaded = parse_mission_text(("odinc: 1\nname: many\nvehicle: odin\nlegs:\n" + legs).encode(), "many.yaml", "many")
    assert len(loaded.mission.legs) == 1500


def test_executor_addresses():
    from odinc.integrate.executors import parse_executor

    assert parse_executor(None) is None and parse_executor("local") is None
    assert parse_executor("dask://10.0.0.2:8786") == "tcp://10.0.0.2:8786"
    assert parse_executor("dask://sched-1.lab.example:8786") == "tcp://sched-1.lab.example:8786"
    assert parse_executor("dask://[::1]:8786") == "tcp://[::1]:8786"
    assert parse_executor("dask://dask_scheduler:8786") == "tcp://dask_scheduler:8786"
    assert parse_executor("dask://sched.example.com.:8786") == "tcp://sched.example.com.:8786"
    # Dask prints its addresses as tcp://...: pasted after dask:// it is a bad option at once
    # (it was an internal error after a minute), as are a broken IPv6 address, a path and
    # digits that are not ASCII.
    for bad in ("dask://host", "tcp://h:1", "dask://:8786", "dask://h:99999",
                "dask://tcp://x:1", "dask://[::1:1", "dask://[1.2.3.4]:1", "dask://a/b:1",
                "dask://h:\uff18\uff17", "dask://h:\u0663", "dask://-h:1"):
        with pytest.raises(ValueError, match="dask://HOST:PORT"):
            parse_executor(bad)


def test_leg_models_are_module_classes_looked_up_by_kind():
    """Each leg kind's model is a class of its module, under its name (a leg pickles by it),
    and leg_model, by ``kind``, is the one way to tell the kinds apart (issue #26: no models
    created on first lookup)."""
    import pickle

    legs = load_mission(ROOT / "missions" / "paper" / "strategy3-concatenated.yaml").mission.legs
    assert pickle.loads(pickle.dumps(legs)) == legs
    from odinc.mission import legs as module

    assert all(type(leg) is getattr(module, type(leg).__name__) is module.leg_model(leg.kind)
               for leg in legs)
    for model in map(module.leg_model, module.LEG_KINDS):
        assert model.__qualname__ == model.__name__ and model.__module__.startswith("odinc.mission.")
    with pytest.raises(AttributeError):
        module.NoSuchLeg  # noqa: B018
