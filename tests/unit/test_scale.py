"""Issue #12: streaming writers, no cap on leg lists, Monte Carlo in chunks (small versions;
the figures at scale are printed by benchmarks/bench_scale.py)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from odinc.api import compile_mission, load_mission, parse_mission_text
from odinc.flight.fly import Perturbation
from odinc.flight.montecarlo import MonteCarloSpread, draw_perturbations, fly_monte_carlo

ROOT = Path(__file__).resolve().parents[2]
EX1 = ROOT / "missions" / "paper" / "example1-surge.yaml"

#: Values where text formats go wrong: signed zeros, ties, tiny, large, 9-digit rounding.
AWKWARD = np.array([0.0, -0.0, 1e-300, -1e-7, 2.5e-5, 0.1 + 0.2, 1 / 3, -2 / 3, 123456.789012345,
                    9.99999999951, 1e9 + 0.5, 1e17, -0.0000005, 5e-7, 2.0, -40.0, 0.5, 1.0000000005])


def test_a_mission_of_more_than_1000_legs_is_valid():
    legs = "".join("  - {kind: hold, duration_s: 0.5}\n" for _ in range(1500))
    loaded = parse_mission_text(("odinc: 1\nname: many\nvehicle: odin\nlegs:\n" + legs).encode(), "many.yaml", "many")
    assert len(loaded.mission.legs) == 1500


def test_a_run_draws_the_same_whatever_the_number_of_runs_or_the_first_run():
    p, s = Perturbation(), MonteCarloSpread()
    all_ = draw_perturbations(p, s, 10, seed=4)
    part = draw_perturbations(p, s, 4, seed=4, first=3)
    for name, values in all_.items():
        assert np.array_equal(values[..., 3:7], part[name]), name  # type: ignore[literal-required]
    other = draw_perturbations(p, s, 10, seed=5)
    assert not np.array_equal(all_["drag_factor"], other["drag_factor"])


@pytest.fixture(scope="module")
def example1():
    return compile_mission(load_mission(EX1).mission)


def _same(a, b):
    for name in ("final_position_error_m", "final_attitude_error_rad", "max_position_error_m",
                 "max_attitude_error_rad", "drag_factor", "yaw_offset_rad", "simulated"):
        assert np.array_equal(getattr(a, name), getattr(b, name)), name


def test_monte_carlo_chunks_are_bit_identical_in_worker_processes(monkeypatch, example1):
    import odinc.flight.montecarlo as mc

    monkeypatch.setattr(mc, "CHUNK_RUNS", 3)  # 7 runs: chunks of 3, 3 and 1
    monkeypatch.setattr(mc, "ENVELOPE_RUNS", 4)  # the envelope's runs span two chunks
    one = fly_monte_carlo(example1, runs=7, seed=9)
    two = fly_monte_carlo(example1, runs=7, seed=9, workers=2)
    _same(one, two)
    assert one.simulated.shape == (6, one.t_s.size, 4)
    assert one.final_position_error_m.shape == (7,)
    # The envelope's runs are the first ones: their samples at the last leg end (where the
    # final error is taken) against the plan's end position (its final pose) agree.
    end = int(np.argmin(np.abs(one.t_s - one.final_t_s)))
    final = np.linalg.norm(one.simulated[:3, end, :] - one.planned[:3, -1:], axis=0)
    assert np.allclose(final, one.final_position_error_m[:4], rtol=0, atol=1e-12)


def test_monte_carlo_on_a_dask_cluster_is_bit_identical_to_the_local_run(monkeypatch, example1):
    distributed = pytest.importorskip("distributed")
    import odinc.flight.montecarlo as mc

    monkeypatch.setattr(mc, "CHUNK_RUNS", 2)
    local = fly_monte_carlo(example1, runs=5, seed=21)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=False,
                                  dashboard_address=None, protocol="tcp://", host="127.0.0.1") as cluster:
        address = cluster.scheduler_address
        remote = fly_monte_carlo(example1, runs=5, seed=21, executor=address)
    _same(local, remote)


def test_executor_addresses():
    from odinc.integrate.executors import parse_executor

    assert parse_executor(None) is None and parse_executor("local") is None
    assert parse_executor("dask://10.0.0.2:8786") == "tcp://10.0.0.2:8786"
    for bad in ("dask://host", "tcp://h:1", "dask://:8786", "dask://h:99999"):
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
