"""odinc.flight.montecarlo: N perturbed vehicles flown in chunks, their draws and summaries.

References, each independent of what it checks: a run flown alone with its own draws (by
:func:`odinc.flight.fly.fly`), the documented distributions (sample moments of 20 000
draws), the same runs in one process, in worker processes and on a Dask cluster, closed
forms (percentiles, the memory estimate, the Clopper–Pearson bound with no contact, the
binomial sum with some), and inequalities every run must satisfy.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from conftest import MM, PAPER, SECOND, compiled_shipped, mission

from odinc.compiler.pipeline import compile_mission
from odinc.errors import TooLargeError
from odinc.flight import montecarlo as mc
from odinc.flight.compare import path_deviation
from odinc.flight.fly import Perturbation, fly
from odinc.flight.montecarlo import (
    DRAWS_PER_RUN,
    MAX_MONTE_CARLO_BYTES,
    MonteCarloSpread,
    batched_model,
    check_monte_carlo_memory,
    clopper_pearson_upper,
    draw_perturbations,
    envelope_runs,
    fly_monte_carlo,
    percentiles,
)
from odinc.mission.presets import ODIN
from odinc.model.dynamics import VehicleModel

M = 1.0
EX1 = PAPER / "example1-surge.yaml"


def compiled(stem: str):
    return compiled_shipped(PAPER / f"{stem}.yaml")


@pytest.fixture(scope="module")
def example1():
    return compiled_shipped(EX1)


@pytest.fixture(scope="module")
def small():
    """A 2 m surge in 10 s from 2 m depth (Eq. 18 schedule, 11.8 s)."""
    return compile_mission(mission([{"kind": "translate", "delta_m": [2, 0, 0], "duration_s": 10}],
                                   start={"position_m": [0, 0, 2]}))


# --- the draws ----------------------------------------------------------------------------


def test_monte_carlo_draws_follow_the_documented_distributions():
    spread = MonteCarloSpread(drag_log_sd=0.3, added_mass_sd=0.05, yaw_sd_rad=math.radians(2.0),
                              current_sd_m_s=0.1)
    centre = Perturbation(drag_scale=2.0, yaw_offset_rad=math.radians(4.0), current_earth_m_s=(0, 0, 0.01))
    d = draw_perturbations(centre, spread, 20000, seed=5)
    log_drag = np.log(d["drag_factor"] / 2.0)  # lognormal, median 2
    assert abs(log_drag.mean()) < 0.01 and log_drag.std() == pytest.approx(0.3, rel=0.02)
    assert d["added_mass_factor"].mean() == pytest.approx(1.0, abs=0.002)
    assert d["added_mass_factor"].std() == pytest.approx(0.05, rel=0.02)
    assert np.degrees(d["yaw_offset_rad"]).mean() == pytest.approx(4.0, abs=0.05)
    assert np.degrees(d["yaw_offset_rad"]).std() == pytest.approx(2.0, rel=0.02)
    assert d["current_earth_m_s"][:2].std() == pytest.approx(0.1, rel=0.02)
    np.testing.assert_array_equal(d["current_earth_m_s"][2], 0.01)
    # Independent per coefficient: no correlation between D1 and D2 draws.
    assert abs(np.corrcoef(log_drag[0], log_drag[1])[0, 1]) < 0.03
    again = draw_perturbations(centre, spread, 20000, seed=5)
    np.testing.assert_array_equal(again["drag_factor"], d["drag_factor"])


def test_a_run_draws_the_same_whatever_the_number_of_runs_or_the_first_run():
    p, s = Perturbation(), MonteCarloSpread()
    all_ = draw_perturbations(p, s, 10, seed=4)
    part = draw_perturbations(p, s, 4, seed=4, first=3)
    for name, values in all_.items():
        assert np.array_equal(values[..., 3:7], part[name]), name  # type: ignore[literal-required]
    other = draw_perturbations(p, s, 10, seed=5)
    assert not np.array_equal(all_["drag_factor"], other["drag_factor"])


def test_added_mass_factors_are_clipped_at_zero_and_yaw_offsets_wrapped():
    """max(0, N(1, 1²)) is 0 for about 16 % of the draws, never negative; a yaw offset of
    N(π − 0.01, (0.5 rad)²) crosses ±π half the time and is wrapped into [−π, π)."""
    spread = MonteCarloSpread(added_mass_sd=1.0, yaw_sd_rad=0.5)
    d = draw_perturbations(Perturbation(yaw_offset_rad=math.pi - 0.01), spread, 2000, seed=6)
    assert d["added_mass_factor"].min() == 0.0
    assert np.mean(d["added_mass_factor"] == 0.0) == pytest.approx(0.159, abs=0.02)
    yaw = d["yaw_offset_rad"]
    assert np.all((yaw >= -math.pi) & (yaw < math.pi))
    assert np.mean(yaw < 0.0) == pytest.approx(0.5, abs=0.05)
    assert d["drag_factor"].shape == d["added_mass_factor"].shape == (6, 2000)
    assert d["current_earth_m_s"].shape == (3, 2000) and DRAWS_PER_RUN == 15


def test_a_spread_outside_its_range_is_refused_by_name():
    assert MonteCarloSpread().yaw_sd_rad == pytest.approx(math.radians(3.0))
    with pytest.raises(ValueError, match=r"drag_log_sd: expected a finite spread in \[0, 2\], "
                       r"got -0.1"):
        MonteCarloSpread(drag_log_sd=-0.1)
    with pytest.raises(ValueError, match=r"yaw_sd_rad: expected a finite spread in \[0, 1.5708\]"):
        MonteCarloSpread(yaw_sd_rad=2.0)
    with pytest.raises(ValueError, match="current_sd_m_s"):
        MonteCarloSpread(current_sd_m_s=math.nan)


def test_a_batched_model_carries_the_run_axis_on_every_parameter():
    """Fields given are the batch's own, (6, K) drag here; the others are repeated K
    times; ``restoring`` is kept."""
    nominal = VehicleModel(**ODIN, restoring=False)
    drag = np.arange(18.0).reshape(6, 3)
    batch = batched_model(nominal, 3, drag=drag)
    np.testing.assert_array_equal(batch.drag, drag)
    assert batch.mass_kg.shape == (3,) and batch.cg_m.shape == (3, 3)
    repeated = np.repeat(np.array(ODIN["added_mass_kg"])[:, None], 3, axis=1)
    np.testing.assert_array_equal(batch.added_mass_kg, repeated)
    assert batch.restoring is False
    assert batch.generalized_mass.shape == (6, 3)


# --- summaries and limits -----------------------------------------------------------------


def test_percentiles_are_the_5th_50th_and_95th_by_linear_interpolation():
    np.testing.assert_allclose(percentiles(np.arange(101.0)), [5.0, 50.0, 95.0])
    np.testing.assert_allclose(percentiles([0.0, 10.0]), [0.5, 5.0, 9.5])


def test_clopper_pearson_upper_bound_with_no_contact_is_the_closed_form():
    """With 0 contacts in N runs, P(X = 0) = (1 − p)^N = 0.05 gives p = 1 − 0.05^(1/N)."""
    from odinc.flight.montecarlo import clopper_pearson_upper

    for n in (1, 10, 200, 1000):
        assert clopper_pearson_upper(0, n) == pytest.approx(1.0 - 0.05 ** (1.0 / n), rel=1e-12)
    # 200 runs without contact bound the probability at 0.0149 (the 0.015).
    assert clopper_pearson_upper(0, 200) < 0.015
    # With contacts: the bound p solves P(X ≤ k) = 0.05 (checked by the binomial sum).
    from scipy.stats import binom

    p = clopper_pearson_upper(3, 100)
    assert binom.cdf(3, 100, p) == pytest.approx(0.05, rel=1e-9)
    assert clopper_pearson_upper(5, 5) == 1.0


def test_a_batch_too_large_for_memory_is_refused_before_it_is_flown():
    """About 800 bytes per run and sample: 1000 runs of 2685 samples need 2.148 GB, just
    over 2 GiB (2 147 483 648 B); the most runs that fit are 2³¹ // (2685 · 800) = 999, which
    are accepted, as is the largest batch of one sample below 2 GiB."""
    samples = 2685
    assert 1000 * samples * 800 > MAX_MONTE_CARLO_BYTES >= 999 * samples * 800
    check_monte_carlo_memory(999, samples, 2.0)
    with pytest.raises(TooLargeError, match=r"a batch of 1000 runs of 2685 samples \(2 Hz over "
                       r"the mission\) would need about 2 GiB, more than the 2 GiB allowed: "
                       r"use at most 999 runs, or a shorter mission"):
        check_monte_carlo_memory(1000, samples, 2.0)
    check_monte_carlo_memory(MAX_MONTE_CARLO_BYTES // 800, 1, 2.0)
    with pytest.raises(TooLargeError, match=r"use at most 1 runs"):
        check_monte_carlo_memory(1, MAX_MONTE_CARLO_BYTES // 800 + 1, 2.0)


def test_the_envelope_is_drawn_from_the_first_runs_within_its_budget():
    """All runs up to ENVELOPE_RUNS (1000), and no more than 2²² pose values: 6 · S values
    a run, so 2²² // (6 · 2000) = 349 runs of 2000 samples; at least one."""
    assert envelope_runs(20, 100) == 20
    assert envelope_runs(5000, 100) == 1000
    assert envelope_runs(5000, 2000) == (1 << 22) // 12000 == 349
    assert envelope_runs(5000, 10**7) == 1


# --- flights ------------------------------------------------------------------------------


@pytest.mark.parametrize("kwargs, message", [
    ({"runs": 0, "seed": 1}, r"runs: expected a whole number in \[1, "),
    ({"runs": True, "seed": 1}, "runs: expected a whole number"),
    ({"runs": 2.0, "seed": 1}, "runs: expected a whole number"),
    ({"runs": 2, "seed": 1, "workers": 0},
     r"workers: expected a whole number of processes ≥ 1, got 0"),
])
def test_bad_runs_or_workers_are_refused(small, kwargs, message):
    with pytest.raises(ValueError, match=message):
        fly_monte_carlo(small, **kwargs)


def test_each_run_keeps_consistent_figures_and_the_progress_is_per_chunk(small, monkeypatch):
    """Chunks of 2 of 5 runs report 2/5, 4/5, 5/5. Per run: the final error splits into
    depth and horizontal (|Δ|² = Δz² + Δh²), the largest errors bound the final ones, and
    the path deviation (no clock) is at most the largest error on the flight's clock plus
    the path's resolution (the planned pose lies on the path), and is each run's own (the
    path sampled every 10 ms, the run's samples); no bulb, no clearance or contact
    figures; the envelope keeps every run."""
    monkeypatch.setattr(mc, "CHUNK_RUNS", 2)
    done = []
    a = fly_monte_carlo(small, runs=5, seed=3, progress=done.append)
    assert done == [0.4, 0.8, 1.0]
    np.testing.assert_allclose(a.final_position_error_m ** 2,
                               a.final_depth_error_m ** 2 + a.final_horizontal_error_m ** 2,
                               rtol=1e-12)
    assert np.all(a.max_position_error_m >= a.final_position_error_m - 1e-12 * M)
    assert np.all(a.path_deviation_m <= a.max_position_error_m + 1 * MM)
    path = small.plan.sample(np.linspace(0.0, 10.0, 1001))[0][:3]
    for k in range(5):  # each run's own samples (all kept for the envelope)
        assert a.path_deviation_m[k] == path_deviation(path, a.simulated[:3, :, k])[0].max()
    assert np.ptp(a.path_deviation_m) > 0.0
    assert a.clearance_min_m is None and a.contact_runs is None
    assert a.contact_probability_upper95 is None and a.saturated_fraction is None
    assert a.simulated.shape == (6, a.t_s.size, 5)
    assert a.final_t_s == pytest.approx(11.8) and a.leg_labels == ("translate (legs[0])",)
    assert a.stats.steps > 0 and a.runs == 5 and a.seed == 3


def test_contacts_are_counted_below_the_margin_and_bounded_at_95_percent(small):
    """2 of 5 runs closer than the 0.1 m margin (one exactly at it is no contact): the
    bound is Clopper–Pearson's for 2 in 5."""
    a = fly_monte_carlo(small, runs=1, seed=3)
    with_bulb = dataclasses.replace(a, runs=5, clearance_min_m=np.array([0.3, 0.05, 0.1, -0.2, 0.5]),
                                    clearance_margin_m=0.1)
    assert with_bulb.contact_runs == 2
    assert with_bulb.contact_probability_upper95 == clopper_pearson_upper(2, 5)


def test_monte_carlo_is_reproducible_ordered_and_routes_each_draw_to_its_run():
    c = compiled("strategy1-semicircle")
    a = fly_monte_carlo(c, "pwc", runs=6, seed=11)
    b = fly_monte_carlo(c, "pwc", runs=6, seed=11)
    other = fly_monte_carlo(c, "pwc", runs=6, seed=12)
    np.testing.assert_array_equal(a.final_position_error_m, b.final_position_error_m)
    assert not np.allclose(a.final_position_error_m, other.final_position_error_m)
    for values in (a.final_position_error_m, a.final_attitude_error_rad, a.max_position_error_m):
        p = percentiles(values)
        assert p[0] <= p[1] <= p[2]
    assert np.all(a.max_position_error_m >= a.final_position_error_m - 1e-12)
    # Run 3 flown alone with its own draws lands where the batch put it.
    k = 3
    alone = fly(c, "pwc", Perturbation(
        drag_scale=a.drag_factor[:, k], added_mass_scale=a.added_mass_factor[:, k],
        yaw_offset_rad=float(a.yaw_offset_rad[k]), current_earth_m_s=a.current_earth_m_s[:, k]))
    np.testing.assert_allclose(a.simulated[:, -1, k], alone.simulated[:, -1], atol=1e-5)


def test_yaw_pd_narrows_the_monte_carlo_yaw():
    """Random anisotropic added mass and cross currents turn the open-loop vehicles (the
    paper's "issues with yaw stabilization"); the yaw PD keeps every run near its initial
    yaw, so the 95th percentile of the final attitude error drops several-fold."""
    c = compiled("strategy2-top-survey")
    spread = MonteCarloSpread(yaw_sd_rad=0.0)
    # Started at rest over the ground: each run's current flows across it at first.
    free = fly_monte_carlo(c, "pwc", Perturbation(start_over_ground=True), runs=40, seed=2,
                           spread=spread)
    held = fly_monte_carlo(c, "pwc", Perturbation(yaw_pd=(20.0, 20.0), start_over_ground=True),
                           runs=40, seed=2, spread=spread)
    assert percentiles(held.final_attitude_error_rad)[2] < 0.25 * percentiles(free.final_attitude_error_rad)[2]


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
                                  dashboard_address=":0", protocol="tcp://", host="127.0.0.1") as cluster:
        address = cluster.scheduler_address
        remote = fly_monte_carlo(example1, runs=5, seed=21, executor=address)
    _same(local, remote)


def test_the_flown_clearance_is_found_between_the_samples():
    """A run's clearance between its 2 Hz samples (montecarlo.flown_clearance): a straight
    pass at 0.4 m/s across the pool bulb's axis, 1 m ahead of its nose centre (nose radius
    0.5 m, ODIN 0.32 m), sampled 0.25 s either side of the closest approach. Closed form:
    the centre is sqrt(1 + y²) from the nose centre, so the gap is sqrt(1 + y²) − 0.82 m:
    0.18 m at y = 0, and sqrt(1.01) − 0.82 = 0.18499 m at the samples (y = ±0.1 m). The
    samples alone say 0.18499 m, above a margin of 0.18 + 2 mm; the flown gap is 0.18 m (the
    cubic Hermite interpolant of a straight line at its speed is the line itself), to the
    16 ms spacing of the points evaluated (5 µm), at t = 0."""
    from odinc.flight.montecarlo import flown_clearance
    from odinc.model.bulb import ODIN_RADIUS_M, pool_scale_bulb

    t = np.array([-0.75, -0.25, 0.25, 0.75])
    speed = 0.4
    position = np.stack([np.full(4, -5.0), speed * t, np.full(4, 2.75)])
    velocity = np.repeat([[0.0], [speed], [0.0]], 4, axis=1)
    sampled = np.sqrt(1.0 + (speed * 0.25) ** 2) - 0.5 - ODIN_RADIUS_M
    gap, when = flown_clearance(pool_scale_bulb(), t, position, velocity, ODIN_RADIUS_M, 0.182)
    assert sampled > 0.182 + 2 * MM  # the samples clear the margin...
    assert abs(gap - (1.0 - 0.5 - ODIN_RADIUS_M)) < 0.005 * MM  # ...the flight does not
    assert abs(when) < 0.01 * SECOND
    # Far from the margin, the run's own smallest clearance is found between its samples
    # too (the percentiles are of flown clearances): 6 − 0.82 m, 5 m further ahead.
    far = position + np.array([[-5.0], [0.0], [0.0]])
    gap, _ = flown_clearance(pool_scale_bulb(), t, far, velocity, ODIN_RADIUS_M, 0.1)
    assert abs(gap - (6.0 - 0.5 - ODIN_RADIUS_M)) < 0.005 * MM
