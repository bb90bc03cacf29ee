"""The tables (spec Section 6): ODIN's upload CSV, the thrusters CSV, named-column CSVs and
the text schedules of the paper's Tables 2–5.
"""

from __future__ import annotations

import io

import numpy as np

from odinc.report.files import num

#: The wrench columns of the CSV files, in the order of σ.
WRENCH_COLUMNS = ("X_n", "Y_n", "Z_n", "K_n_m", "M_n_m", "N_n_m")


def schedule_csv(t_s: np.ndarray, wrench: np.ndarray) -> str:
    """ODIN's upload file: header ``t_s,X_n,...,N_n_m`` and one row per knot.

    Parameters
    ----------
    t_s : (K,)
    wrench : (6, K)
    """
    buf = io.StringIO()
    buf.write("t_s," + ",".join(WRENCH_COLUMNS) + "\n")
    for k in range(t_s.size):
        row = [f"{t_s[k]:.6f}"] + [f"{num(v, 12):.6f}" for v in wrench[:, k]]
        buf.write(",".join(row) + "\n")
    return buf.getvalue()


def table_csv(header: list[str], rows: np.ndarray) -> str:
    """A CSV of named columns; ``rows`` is (n_columns, K)."""
    buf = io.StringIO()
    buf.write(",".join(header) + "\n")
    for k in range(rows.shape[1]):
        buf.write(",".join(f"{num(v, 12):.6f}" for v in rows[:, k]) + "\n")
    return buf.getvalue()


def thruster_columns(names: tuple[str, ...] | list[str], thrust: bool = True,
                     voltage: bool = True) -> list[str]:
    """Spec 6.1's header of ``NAME.thrusters.csv``: ``t_s,knot``, then ``<name>_n`` (thrust,
    N) and ``<name>_v`` (voltage, V) with the layout's own names, in the layout's order
    (``H1_n … V4_n, H1_v … V4_v`` for odin8); either block may be left out."""
    return (["t_s", "knot"] + ([f"{name}_n" for name in names] if thrust else [])
            + ([f"{name}_v" for name in names] if voltage else []))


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
    blocks = [b for b in (thrust_n, voltage_v) if b is not None]
    header = thruster_columns(names, thrust_n is not None, voltage_v is not None)
    rows = np.vstack([np.asarray(t_s)[None, :], *blocks])
    buf = io.StringIO()
    buf.write(",".join(header) + "\n")
    for k in range(rows.shape[1]):
        values = [f"{num(v, 12):.6f}" for v in rows[:, k]]
        buf.write(",".join([values[0], "1" if is_knot[k] else "0", *values[1:]]) + "\n")
    return buf.getvalue()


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
