"""Issue #12: streaming writers, no cap on leg lists, Monte Carlo in chunks (small versions;
the figures at scale are printed by benchmarks/bench_scale.py)."""

from __future__ import annotations

import io
import json
import math
from pathlib import Path

import numpy as np
import pytest

from odinc.api import compile_mission, load_mission, parse_mission_text
from odinc.report import json_output as files
from odinc.report import tables
from odinc.report.atomic import write_atomically
from odinc.report.json_output import JsonNumbers, formatted, to_json, write_json
from odinc.report.numtext import num
from odinc.report.plan_views import plan_json

ROOT = Path(__file__).resolve().parents[2]
EX1 = ROOT / "missions" / "paper" / "example1-surge.yaml"

#: Values where text formats go wrong: signed zeros, ties, tiny, large, 9-digit rounding.
AWKWARD = np.array([0.0, -0.0, 1e-300, -1e-7, 2.5e-5, 0.1 + 0.2, 1 / 3, -2 / 3, 123456.789012345,
                    9.99999999951, 1e9 + 0.5, 1e17, -0.0000005, 5e-7, 2.0, -40.0, 0.5, 1.0000000005])


def _old_csv(header, rows):
    """The CSV as odinc wrote it before issue #12: value by value (the oracle)."""
    lines = [",".join(header)]
    for k in range(rows.shape[1]):
        lines.append(",".join(f"{num(v, 12):.6f}" for v in rows[:, k]))
    return "\n".join(lines) + "\n"


@pytest.mark.parametrize("block", [1, 7, 1 << 18])
def test_streamed_csv_is_the_old_csv_byte_for_byte_across_block_boundaries(monkeypatch, block):
    monkeypatch.setattr(tables, "BLOCK_VALUES", block)
    rng = np.random.default_rng(3)
    rows = np.vstack([np.arange(40) / 10.0, rng.choice(AWKWARD, (3, 40)), rng.normal(0, 30, (2, 40))])
    header = ["t_s", "a", "b", "c", "d", "e"]
    assert tables.table_csv(header, rows) == _old_csv(header, rows)
    # the columns given as separate arrays (thrusters_rows: no stacked copy of them all)
    assert tables.table_csv(header, list(rows)) == _old_csv(header, rows)
    knot = rng.random(40) < 0.3
    assert tables.thrusters_csv(("A",), rows[0], knot, rows[1:2], rows[2:3]) == "t_s,knot,A_n,A_v\n" + "".join(
        f"{rows[0, k]:.6f},{int(knot[k])},{num(rows[1, k], 12):.6f},{num(rows[2, k], 12):.6f}\n"
        for k in range(40))
    old_upload = "t_s,X_n,Y_n,Z_n,K_n_m,M_n_m,N_n_m\n" + "".join(
        ",".join([f"{rows[0, k]:.6f}"] + [f"{num(v, 12):.6f}" for v in rows[:6, k]]) + "\n"
        for k in range(rows.shape[1]))
    assert tables.schedule_csv(rows[0], rows[:6]) == old_upload


def test_formatted_calls_the_format_once_per_distinct_bit_pattern():
    calls = []

    def fmt(v):
        calls.append(v)
        return f"{v:.6f}"

    out = formatted(np.array([[-0.0, 0.0, 1.5], [1.5, -0.0, 2.0]]), fmt)
    assert out.tolist() == [["-0.000000", "0.000000", "1.500000"], ["1.500000", "-0.000000", "2.000000"]]
    assert len(calls) == 4


@pytest.mark.parametrize("block", [1, 5, 1 << 18])
def test_json_numbers_stream_as_json_dumps_of_the_rounded_values(monkeypatch, block):
    monkeypatch.setattr(files, "BLOCK_VALUES", block)
    values = np.concatenate([AWKWARD, -AWKWARD])
    text = "".join(JsonNumbers(values).chunks())
    assert text == json.dumps([num(v) for v in values])
    flags = np.array([True, False, False, True, True])
    assert "".join(JsonNumbers(flags).chunks()) == json.dumps(flags.tolist())
    with pytest.raises(ValueError, match="not JSON compliant"):
        "".join(JsonNumbers(np.array([1.0, math.inf])).chunks())


def test_plan_json_is_the_old_data_and_differs_only_in_the_documented_whitespace(tmp_path):
    """json.loads of the streamed file is exactly the old plan.json's data (to_json, indent
    2); the text is that of write_json: every array of numbers or booleans on one line."""
    loaded = load_mission(EX1)
    compiled = compile_mission(loaded.mission)
    data = plan_json(compiled, "example1-surge", loaded.sha256)
    buf = io.StringIO()
    write_json(buf, data)
    old_text = to_json(data)  # the old writer, arrays expanded to lists
    assert json.loads(buf.getvalue()) == json.loads(old_text)
    # The same rule written from plain lists gives the same bytes: only whitespace differs.
    again = io.StringIO()
    write_json(again, json.loads(old_text))
    assert again.getvalue() == buf.getvalue()
    assert "".join(buf.getvalue().split()) == "".join(old_text.split())
    samples = data["thrusters"]["samples"]
    assert f'"t_s": {json.dumps([num(t) for t in compiled.thrusts.t_s])}' in buf.getvalue()
    assert isinstance(samples["t_s"], JsonNumbers)
    # The atomic writer streams a callable into the file it renames into place.
    path = tmp_path / "p.json"
    write_atomically({path: lambda fh: write_json(fh, data)})
    assert path.read_text() == buf.getvalue()


def test_a_mission_of_more_than_1000_legs_is_valid():
    legs = "".join("  - {kind: hold, duration_s: 0.5}\n" for _ in range(1500))
    loaded = parse_mission_text(("odinc: 1\nname: many\nvehicle: odin\nlegs:\n" + legs).encode(), "many.yaml", "many")
    assert len(loaded.mission.legs) == 1500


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
