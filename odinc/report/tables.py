"""The tables (spec Section 6): ODIN's upload CSV, the thrusters CSV, named-column CSVs and
the text schedules of the paper's Tables 2–5.
"""

from __future__ import annotations

import io
import math
from collections.abc import Callable, Sequence
from typing import TextIO

import numpy as np

from odinc.report.json_output import BLOCK_VALUES, formatted, formatted_all
from odinc.report.numtext import csv_block, num

#: The wrench columns of the CSV files, in the order of σ.
WRENCH_COLUMNS = ("X_n", "Y_n", "Z_n", "K_n_m", "M_n_m", "N_n_m")


def _csv_num(v: float) -> str:
    """Six decimals of the value rounded to 12 digits, and no sign on one that rounds to
    zero (``-0.000000`` was written for −1e-9 in reference.csv: found by attacks)."""
    text = f"{num(v, 12):.6f}"
    return "0.000000" if text == "-0.000000" else text


def _csv_nums(values: list[float]) -> list[str]:
    """:func:`_csv_num` of each value (``num`` inlined: 0 for ±0, else 12 digits)."""
    texts = ["0.000000" if v == 0.0 else f"{float(f'{v:.12g}'):.6f}" for v in values]
    return ["0.000000" if t == "-0.000000" else t for t in texts]


def _csv_time(v: float) -> str:
    return f"{v:.6f}"


#: Decimals of ODIN's upload file (:func:`_csv_upload`): its values are what the vehicle
#: flies, and the fit reaches the leg ends to 1e-7 m with them as computed. Six decimals
#: (the other files' precision) left ±5e-7 N·m on a fitted yaw moment of 1e-4 N·m, which
#: ODIN, with no restoring moment in yaw, integrates for a whole leg: a 600 s translation
#: flown from the file ended 73 mm and 0.27° off its end (found by an attack). With twelve,
#: ±5e-13 moves a leg end by under 0.1 µm at 600 s (the miss grows as the square of the
#: leg's length).
UPLOAD_DECIMALS = 12


def _csv_upload(v: float) -> str:
    """A value of ODIN's upload file: :data:`UPLOAD_DECIMALS` decimals, the trailing zeros
    beyond six dropped (so that round values read as in the other files), and no sign on a
    value that rounds to zero."""
    if not math.isfinite(v):  # as the other files write it (a schedule is finite)
        return f"{v:.6f}"
    whole, _, frac = f"{v:.{UPLOAD_DECIMALS}f}".partition(".")
    text = f"{whole}.{frac.rstrip('0'):0<6}"
    return "0.000000" if text == "-0.000000" else text


def write_csv(fh: TextIO, header: Sequence[str], rows,
              formats: Sequence[Callable[[float], str]] | None = None) -> None:
    """Stream a CSV of named columns into ``fh``, in blocks of rows.

    Each value is formatted by its column's function (default ``num(v, 12)`` with six
    decimals): the CSV formats of this module from arrays, by integer arithmetic
    (:func:`odinc.report.numtext.csv_block`, the same bytes), any other once per distinct
    value of a block (:func:`odinc.report.json_output.formatted`).

    Parameters
    ----------
    header : sequence of str, length C
    rows : (C, K), or a sequence of C arrays (K,)
        Column-major: ``rows[c]`` is column c. Given as separate arrays, the columns are
        stacked a block at a time (a one-day leg's thrusters.csv would otherwise copy its
        18 × 864 001 values, 124 MB, whole).
    formats : sequence of C callables, optional
    """
    columns = list(rows) if isinstance(rows, (list, tuple)) else list(np.asarray(rows, dtype=float))
    sizes = {np.shape(c) for c in columns}
    if len(sizes) > 1:
        raise ValueError(f"CSV: columns of different shapes {sorted(sizes)}")
    count = np.shape(columns[0])[0] if columns else 0
    fmts = list(formats) if formats is not None else [_csv_num] * len(columns)
    if len(fmts) != len(columns) or len(header) != len(columns):
        raise ValueError(f"CSV: {len(header)} names and {len(fmts)} formats for {len(columns)} columns")
    fh.write(",".join(header) + "\n")
    block = max(1, BLOCK_VALUES // max(1, len(columns)))
    kinds = [_KINDS.get(f) for f in fmts]
    fast = all(kind is not None for kind in kinds)
    same = all(f is fmts[0] for f in fmts)
    for start in range(0, count, block):
        part = np.array([c[start:start + block] for c in columns], dtype=float)
        text = csv_block(part, kinds, fmts) if fast else None  # type: ignore[arg-type]
        if text is not None:  # the integer path: the same bytes (odinc.report.numtext)
            fh.write(text)
            continue
        if same and fmts[0] is _csv_num:
            texts = formatted_all(part.T, _csv_nums)
        elif same:
            texts = formatted(part.T, fmts[0])
        else:
            texts = np.empty((part.shape[1], part.shape[0]), dtype=object)
            for c, f in enumerate(fmts):
                texts[:, c] = formatted(part[c], f)
        fh.write("\n".join(map(",".join, texts.tolist())) + "\n")


def _text(write: Callable[[TextIO], None]) -> str:
    buf = io.StringIO()
    write(buf)
    return buf.getvalue()


def schedule_rows(t_s: np.ndarray, wrench: np.ndarray) -> Callable[[TextIO], None]:
    """The writer of ODIN's upload file (:func:`schedule_csv`) into an open file, every
    value to :data:`UPLOAD_DECIMALS` decimals (:func:`_csv_upload`)."""
    return lambda fh: write_csv(fh, ["t_s", *WRENCH_COLUMNS],
                                np.vstack([np.asarray(t_s, dtype=float)[None, :], wrench]),
                                [_csv_upload] * (1 + len(WRENCH_COLUMNS)))


#: Spec 6.1's header of ``NAME.reference.csv``.
REFERENCE_COLUMNS = ("t_s", "x_m", "y_m", "z_m", "roll_deg", "pitch_deg", "yaw_deg", "u_m_s",
                     "v_m_s", "w_m_s", "p_deg_s", "q_deg_s", "r_deg_s")


def reference_rows(t_s: np.ndarray, pose: np.ndarray, twist: np.ndarray) -> Callable[[TextIO], None]:
    """The writer of ``NAME.reference.csv`` (spec 6.1): times (S,), poses (6, S) in m and
    rad, body twists (6, S) in m/s and rad/s; angles and rates written in degrees."""
    columns = np.vstack([np.asarray(t_s, dtype=float)[None, :], pose[:3], np.degrees(pose[3:]),
                         twist[:3], np.degrees(twist[3:])])
    return lambda fh: write_csv(fh, list(REFERENCE_COLUMNS), columns,
                                [_csv_time] + [_csv_num] * (len(REFERENCE_COLUMNS) - 1))


def schedule_csv(t_s: np.ndarray, wrench: np.ndarray) -> str:
    """ODIN's upload file: header ``t_s,X_n,...,N_n_m`` and one row per knot.

    Parameters
    ----------
    t_s : (K,)
    wrench : (6, K)
    """
    return _text(schedule_rows(t_s, wrench))


def table_csv(header: list[str], rows: np.ndarray) -> str:
    """A CSV of named columns; ``rows`` is (n_columns, K)."""
    return _text(lambda fh: write_csv(fh, header, rows))


def thruster_columns(names: tuple[str, ...] | list[str], thrust: bool = True,
                     voltage: bool = True) -> list[str]:
    """Spec 6.1's header of ``NAME.thrusters.csv``: ``t_s,knot``, then ``<name>_n`` (thrust,
    N) and ``<name>_v`` (voltage, V) with the layout's own names, in the layout's order
    (``H1_n … V4_n, H1_v … V4_v`` for odin8); either block may be left out."""
    return (["t_s", "knot"] + ([f"{name}_n" for name in names] if thrust else [])
            + ([f"{name}_v" for name in names] if voltage else []))


def _csv_flag(v: float) -> str:
    return "1" if v else "0"


#: The formats :func:`odinc.report.numtext.csv_block` writes from arrays, by kind.
_KINDS: dict[Callable[[float], str], str] = {_csv_num: "num12", _csv_time: "fixed6",
                                             _csv_flag: "flag"}


def thrusters_rows(names: tuple[str, ...] | list[str], t_s: np.ndarray, is_knot: np.ndarray,
                   thrust_n: np.ndarray | None,
                   voltage_v: np.ndarray | None) -> Callable[[TextIO], None]:
    """The writer of :func:`thrusters_csv` into an open file (streamed in blocks)."""
    blocks = [b for b in (thrust_n, voltage_v) if b is not None]
    header = thruster_columns(names, thrust_n is not None, voltage_v is not None)
    # The columns as they are (views), stacked a block at a time by write_csv.
    rows = [np.asarray(t_s), np.asarray(is_knot), *(row for b in blocks for row in b)]
    formats = [_csv_num, _csv_flag] + [_csv_num] * (len(rows) - 2)
    return lambda fh: write_csv(fh, header, rows, formats)


def thrusters_csv(names: tuple[str, ...] | list[str], t_s: np.ndarray, is_knot: np.ndarray,
                  thrust_n: np.ndarray | None, voltage_v: np.ndarray | None) -> str:
    """``NAME.thrusters.csv`` (spec 6.1): header :func:`thruster_columns`, one row per
    time: the time, ``1`` at a knot of the upload schedule and ``0`` at a sample between
    knots, then the thrusts and the voltages; either block may be left out (``odinc table
    --thrusters`` / ``--voltages``).

    Parameters
    ----------
    names : length n
    t_s, is_knot : (S,)
    thrust_n, voltage_v : (n, S) or None
    """
    return _text(thrusters_rows(names, t_s, is_knot, thrust_n, voltage_v))


def _fmt(v: float, decimals: int) -> str:
    r = round(float(v), decimals)
    if r == 0.0:
        return "0"
    return f"{r:.{decimals}f}".rstrip("0").rstrip(".")


def paper_table(t_s: np.ndarray, values: np.ndarray, title: str, unit: str, decimals: int = 2) -> str:
    """A schedule as in the paper's Tables 2–5: ``Time (s)   (v1, v2, ...)`` per knot.

    Parameters
    ----------
    t_s : (K,)
    values : (C, K)
    """
    head_t = "Time (s)"
    head_v = f"{title} ({unit})"
    times = [_fmt(t, 2) for t in t_s]
    vecs = ["(" + ", ".join(_fmt(v, decimals) for v in values[:, k]) + ")" for k in range(t_s.size)]
    wt = max(len(head_t), *(len(s) for s in times))
    lines = [f"{head_t:>{wt}}  {head_v}"]
    lines += [f"{t:>{wt}}  {v}" for t, v in zip(times, vecs)]
    return "\n".join(lines) + "\n"
