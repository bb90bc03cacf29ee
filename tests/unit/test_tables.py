"""odinc/report/tables.py: ODIN's upload CSV, the thrusters and reference CSVs, named-column
CSVs streamed in blocks, and the text schedules of the paper's Tables 2-5."""

from __future__ import annotations

import io
import math

import numpy as np
import pytest
from conftest import AWKWARD

from odinc.report import tables
from odinc.report.numtext import num


def _six(v: float) -> str:
    """A value as the CSV files write it, one at a time (the oracle): 12 digits, then six
    decimals, and no sign on one that rounds to zero."""
    text = f"{num(v, 12):.6f}"
    return "0.000000" if text == "-0.000000" else text


def _old_csv(header, rows):
    """The CSV as odinc wrote it before issue #12: value by value (the oracle; with the
    sign of a value that rounds to zero dropped since)."""
    lines = [",".join(header)]
    for k in range(rows.shape[1]):
        lines.append(",".join(_six(v) for v in rows[:, k]))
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
        f"{rows[0, k]:.6f},{int(knot[k])},{_six(rows[1, k])},{_six(rows[2, k])}\n"
        for k in range(40))
    upload = "t_s,X_n,Y_n,Z_n,K_n_m,M_n_m,N_n_m\n" + "".join(
        ",".join(_upload_value(v) for v in [rows[0, k], *rows[:6, k]]) + "\n"
        for k in range(rows.shape[1]))
    assert tables.schedule_csv(rows[0], rows[:6]) == upload


def _upload_value(v: float) -> str:
    """The upload file's value, written out (the oracle): twelve decimals, the zeros beyond
    six dropped, no sign on a zero."""
    text = f"{v:.12f}".rstrip("0")
    text += "0" * (6 - len(text.split(".")[1]))
    return "0.000000" if float(text) == 0.0 else text


def test_the_upload_file_writes_twelve_decimals_and_six_at_least():
    """ODIN's upload file is what the vehicle flies (tests/paper/test_upload_file.py): each
    value, time or wrench, to twelve decimals, the trailing zeros beyond six dropped (0.1 +
    0.2 is 0.300000, 1/3 0.333333333333, 2.00000049999999 2.0000005); a value that rounds to
    zero is 0.000000 (−0 and −1e-14 too)."""
    t = np.array([0.0, 1e-7, 2.00000049999999])
    wrench = np.array([[1e-7, 1 / 3, -0.0], [0.1 + 0.2, -2.0, 2.00000049999999],
                       [-1e-14, 1e-4 + 3e-13, 12.9]] + [[0.0, 0.0, 0.0]] * 3)
    lines = tables.schedule_csv(t, wrench).splitlines()
    assert lines[0] == "t_s," + ",".join(tables.WRENCH_COLUMNS) == "t_s,X_n,Y_n,Z_n,K_n_m,M_n_m,N_n_m"
    assert [line.split(",")[:4] for line in lines[1:]] == [
        ["0.000000", "0.0000001", "0.300000", "0.000000"],
        ["0.0000001", "0.333333333333", "-2.000000", "0.000100"],
        ["2.0000005", "0.000000", "2.0000005", "12.900000"]]


def test_the_reference_csv_writes_its_angles_and_rates_in_degrees():
    """Spec 6.1: pose (m, rad) and twist (m/s, rad/s) in, degrees and degrees per second
    out: π/2 rad is 90°, −π is −180°, π rad/s is 180°/s."""
    pose = np.array([[1.0], [2.0], [3.0], [math.pi / 2], [0.0], [-math.pi]])
    twist = np.array([[0.1], [0.0], [0.0], [math.pi], [0.0], [0.0]])
    buf = io.StringIO()
    tables.reference_rows(np.array([0.5]), pose, twist)(buf)
    header, row = buf.getvalue().splitlines()
    assert header.split(",") == list(tables.REFERENCE_COLUMNS)
    assert row == ("0.500000,1.000000,2.000000,3.000000,90.000000,0.000000,-180.000000,"
                   "0.100000,0.000000,0.000000,180.000000,0.000000,0.000000")


def test_the_thrusters_header_names_the_layouts_units():
    names = ("H1", "H2", "V1")
    assert tables.thruster_columns(names) == ["t_s", "knot", "H1_n", "H2_n", "V1_n", "H1_v", "H2_v", "V1_v"]
    assert tables.thruster_columns(names, voltage=False) == ["t_s", "knot", "H1_n", "H2_n", "V1_n"]
    assert tables.thruster_columns(names, thrust=False) == ["t_s", "knot", "H1_v", "H2_v", "V1_v"]
    text = tables.thrusters_csv(["A"], np.array([0.0, 1.0]), np.array([True, False]), None, np.array([[-5.0, 0.4]]))
    assert text == "t_s,knot,A_v\n0.000000,1,-5.000000\n1.000000,0,0.400000\n"


def test_write_csv_formats_each_column_by_its_own_function():
    """Any other format than the module's is called once per distinct value of a block
    (json_output.formatted) and written in its column."""
    calls = []

    def tenths(v):
        calls.append(v)
        return f"{v:.1f}"

    buf = io.StringIO()
    tables.write_csv(buf, ["a", "b"], np.array([[1.04, 2.0, 1.04], [3.0, 4.5, 3.0]]), [tenths, "{:g}".format])
    assert buf.getvalue() == "a,b\n1.0,3\n2.0,4.5\n1.0,3\n"
    assert sorted(calls) == [1.04, 2.0]
    one = io.StringIO()
    tables.write_csv(one, ["t"], np.array([[0.25, 0.25]]), [tenths])
    assert one.getvalue() == "t\n0.2\n0.2\n"  # 0.25 is a tie: Python's own rounding, to even


def test_write_csv_refuses_columns_that_do_not_match():
    buf = io.StringIO()
    with pytest.raises(ValueError, match=r"CSV: columns of different shapes \[\(2,\), \(3,\)\]"):
        tables.write_csv(buf, ["a", "b"], [np.zeros(2), np.zeros(3)])
    with pytest.raises(ValueError, match="CSV: 1 names and 2 formats for 2 columns"):
        tables.write_csv(buf, ["a"], np.zeros((2, 4)))
    with pytest.raises(ValueError, match="CSV: 2 names and 1 formats for 2 columns"):
        tables.write_csv(buf, ["a", "b"], np.zeros((2, 4)), [str])
    assert buf.getvalue() == ""  # nothing written before the check
    empty = io.StringIO()
    tables.write_csv(empty, ["a", "b"], np.zeros((2, 0)))
    assert empty.getvalue() == "a,b\n"


def test_paper_table_is_tables_2_to_5():
    """Times and values to two decimals, trailing zeros and a bare point dropped, −0.004
    and 1e-9 written 0 (not −0), 2.675 as 2.67 (the double nearest 2.675 is below it);
    the time column right-aligned under its head."""
    t = np.array([0.0, 0.9, 10.25, 100.0])
    values = np.array([[-0.004, 3.5, 10.0, -3.528], [1.0, 0.0, 2.675, 1e-9]])
    assert tables.paper_table(t, values, "Thrust", "N") == (
        "Time (s)  Thrust (N)\n"
        "       0  (0, 1)\n"
        "     0.9  (3.5, 0)\n"
        "   10.25  (10, 2.67)\n"
        "     100  (-3.53, 0)\n")
    assert tables.paper_table(np.array([1234567.5]), np.array([[1.23456]]), "X", "N", decimals=4) == (
        " Time (s)  X (N)\n1234567.5  (1.2346)\n")
