"""The frame of a bulb survey, odinc/compiler/survey/frame.py: the last station a leg may
occupy (the hull plane, the clearance margin, the fitted path's room or
``bulb.hull_standoff_m``) and the refusals located at the key that sets it.

Closed forms in the docstrings: the pool bulb is r = 0.5 m, L = 5 m, its tip at x = −4.5 m,
ODIN's radius R = 0.32 m.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
import yaml
from conftest import OdincRunner as CliRunner
from conftest import unwrapped

from odinc.cli.app import app
from odinc.compiler.pipeline import compile_mission
from odinc.compiler.survey.frame import BulbFrame, SurveySetup, check_station, no_station_problem
from odinc.errors import MissionError
from odinc.mission.schema import Mission
from odinc.model.bulb import pool_scale_bulb
from odinc.model.camera import Camera

runner = CliRunner()


def _pool(legs, **top) -> dict:
    data = {"odinc": 1, "vehicle": "odin", "bulb": "pool_scale",
            "start": {"position_m": [0, 0, 1.5]}, "legs": legs}
    data.update(top)
    return data


def _compile(data: dict):
    data = {**data, "discretise": {"method": "impulse", **data.get("discretise", {})}}
    return compile_mission(Mission.model_validate(data))


def _write(tmp_path, name: str, data: dict):
    path = tmp_path / f"{name}.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


def _frame(allowance: float, given: bool = False) -> BulbFrame:
    return BulbFrame(SurveySetup(bulb=pool_scale_bulb(), camera=Camera(), clearance_margin_m=0.1,
                                 min_depth_m=0.42, sample_spacing_m=0.05,
                                 hull_allowance_m=allowance, hull_standoff_given=given))


def test_the_last_station_is_the_hull_plane_less_odin_the_margin_and_the_room():
    """s_max = r + L − R − margin − room: 0.5 + 5 − 0.32 − 0.1 − 0.05 = 5.03 m; a station
    beyond it is refused at the given path, naming the terms; a room of 5.1 m leaves none
    (s_max = −0.02 m, while the margin alone would leave 5.08 m) and is refused at
    ``discretise.max_path_deviation_m``, or at ``bulb.hull_standoff_m`` when that set it."""
    f = _frame(0.05)
    assert f.s_max == pytest.approx(5.03, abs=1e-12)
    check_station(f, ("legs", 0, "from_m"), 5.03)
    with pytest.raises(MissionError) as info:
        check_station(f, ("legs", 0, "from_m"), 5.04)
    text = info.value.problems[0].message
    assert "r + L − R − margin − max_path_deviation_m = 0.5 + 5 − 0.32 − 0.1 − 0.05 = 5.03 m" in text
    assert no_station_problem(f, "top-pass") is None
    assert no_station_problem(_frame(5.1), "top-pass").path == ("discretise", "max_path_deviation_m")
    assert no_station_problem(_frame(5.1, given=True), "top-pass").path == ("bulb", "hull_standoff_m")


def test_hull_standoff_sets_the_last_station_and_is_refused_nearer_than_allowed(tmp_path):
    """``bulb.hull_standoff_m`` is the gap the survey keeps from the hull plane: the last
    station is r + L − R − standoff = 0.5 + 5 − 0.32 − 0.6 = 4.58 m aft of the tip, so the
    pool top pass (tip at x = −4.5 m) starts at x = −4.5 + 4.58 = 0.08 m. Nearer than the
    margin plus the fit's room (0.1 + 0.05 m with shooting, the margin alone with impulse)
    it is refused at its key with the range; so is one that leaves no station; a station aft
    of it names the key; the manifest records the gap used."""
    c = _compile(_pool([{"kind": "top-pass"}], bulb={"preset": "pool_scale", "hull_standoff_m": 0.6}))
    np.testing.assert_allclose(c.plan.legs[-1].start_position_m, [0.08, 0, 1.5], atol=1e-9)
    cases = [({"hull_standoff_m": 0.12}, {}, ("bulb.hull_standoff_m: 0.12 m is nearer the ship's hull "
              "than clearance_margin_m + discretise.max_path_deviation_m = 0.1 + 0.05 = 0.15 m")),
             ({"hull_standoff_m": 0.05}, {"method": "impulse"},
              ("bulb.hull_standoff_m: 0.05 m is nearer the ship's hull than clearance_margin_m = "
              "0.1 m; allowed: 0.1 .. 10 m")),
             ({"hull_standoff_m": 9}, {}, ("bulb.hull_standoff_m: 9 m from the hull plane leaves "
              "no station for top-pass")),
             ({"hull_standoff_m": 11}, {}, "bulb.hull_standoff_m: 11 is out of range")]
    for bulb, discretise, text in cases:
        data = _pool([{"kind": "top-pass"}], bulb={"preset": "pool_scale", **bulb},
                     discretise=discretise)
        r = runner.invoke(app, ["check", str(_write(tmp_path, "hs", data))])
        assert r.exit_code == 2 and text in unwrapped(r.output), r.output
    data = _pool([{"kind": "top-pass", "from_m": 5.0}],
                 bulb={"preset": "pool_scale", "hull_standoff_m": 0.6})
    r = runner.invoke(app, ["check", str(_write(tmp_path, "aft", data))])
    assert r.exit_code == 2 and "legs[0].from_m" in r.output
    assert "at most r + L − R − bulb.hull_standoff_m = 0.5 + 5 − 0.32 − 0.6 = 4.58 m" in unwrapped(r.output)
    for bulb, gap in (({"preset": "pool_scale", "hull_standoff_m": 0.6}, 0.6), ("pool_scale", 0.1)):
        path = _write(tmp_path, "man", _pool([{"kind": "top-pass"}], bulb=bulb,
                                             discretise={"method": "impulse"}))
        r = runner.invoke(app, ["compile", str(path), "-o", str(tmp_path / "out")])
        assert r.exit_code == 0, r.output
        manifest = json.loads((tmp_path / "out" / "man.manifest.json").read_text())
        assert manifest["inputs"]["bulb"]["hull_standoff_m"] == pytest.approx(gap, abs=1e-12)
