"""Writers and formatters: CSV, JSON and text tables (spec Section 6).

Every file is written atomically: all of a command's files go to temporary names in the
target directory first and are renamed into place only when all of them are complete,
so a failed command leaves nothing behind.
"""

from __future__ import annotations

import contextlib
import io
import math
import os
import tempfile
from pathlib import Path

import numpy as np

WRENCH_COLUMNS = ("X_n", "Y_n", "Z_n", "K_n_m", "M_n_m", "N_n_m")


def num(x: float, digits: int = 9) -> float:
    """A float for JSON: rounded to ``digits`` significant digits, −0 as 0."""
    x = float(x)
    if x == 0.0 or not math.isfinite(x):
        return 0.0 if x == 0.0 else x
    return float(f"{x:.{digits}g}")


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


def thruster_columns(n: int, thrust: bool = True, voltage: bool = True) -> list[str]:
    """Spec 6.1's thruster columns: ``F1_n..Fn_n`` (thrust, N), ``V1_v..Vn_v`` (voltage,
    V), numbered in the layout's order (``F1`` and ``V1`` are both thruster 1, ``H1``)."""
    return ([f"F{i}_n" for i in range(1, n + 1)] if thrust else []) + (
        [f"V{i}_v" for i in range(1, n + 1)] if voltage else [])


def thrusters_csv(t_s: np.ndarray, thrust_n: np.ndarray | None, voltage_v: np.ndarray | None) -> str:
    """``NAME.thrusters.csv`` (spec 6.1): header ``t_s,F1_n..Fn_n,V1_v..Vn_v``, one row per
    time; either block may be left out (``odinc table --thrusters`` / ``--voltages``).

    Parameters
    ----------
    t_s : (S,)
    thrust_n, voltage_v : (n, S) or None
    """
    blocks = [b for b in (thrust_n, voltage_v) if b is not None]
    n = blocks[0].shape[0]
    header = ["t_s"] + thruster_columns(n, thrust_n is not None, voltage_v is not None)
    return table_csv(header, np.vstack([np.asarray(t_s)[None, :], *blocks]))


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


def to_json(data) -> str:
    """JSON text of plain data, NaN/Inf refused (they are never valid output)."""
    import json  # here: the text tables (`odinc table`, `check`) need no JSON

    return json.dumps(data, indent=2, allow_nan=False) + "\n"


def write_atomically(files: dict[Path, str | bytes]) -> None:
    """Write every ``path → text`` or none of them.

    Each text (or ``bytes``, written as is: a PNG) goes to a temporary file in its target
    directory (created if needed), is flushed and fsynced, and only then are all renamed
    into place.
    """
    staged: list[tuple[str, Path]] = []
    # mkstemp creates 0600 files; give the outputs the mode a plain open() would (0666 & ~umask).
    umask = os.umask(0)
    os.umask(umask)
    try:
        for path, text in files.items():
            path.parent.mkdir(parents=True, exist_ok=True)
            fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
            staged.append((tmp, path))
            binary = isinstance(text, bytes)
            with (os.fdopen(fd, "wb") if binary
                  else os.fdopen(fd, "w", encoding="utf-8", newline="\n")) as fh:
                fh.write(text)
                fh.flush()
                os.fsync(fh.fileno())
            os.chmod(tmp, 0o666 & ~umask)
        for tmp, path in staged:
            os.replace(tmp, path)
        staged = []
    finally:
        for tmp, _ in staged:
            with contextlib.suppress(FileNotFoundError):
                os.unlink(tmp)
