"""Small array helpers shared by the stages."""

from __future__ import annotations

import numpy as np


def sorted_unique(a) -> np.ndarray:
    """The distinct values of ``a`` in ascending order, as ``np.unique`` gives them.

    Written out because ``np.unique`` imports ``numpy.ma`` on first use (numpy 2.x), about
    10 ms of start-up for a command such as ``odinc table``.

    Parameters
    ----------
    a : array_like, any shape (flattened)

    Returns
    -------
    (U,)
    """
    s = np.sort(np.asarray(a).ravel())
    if s.size == 0:
        return s
    return s[np.concatenate([[True], s[1:] != s[:-1]])]


def readonly(a, dtype=float) -> np.ndarray:
    """A read-only copy of ``a`` as ``dtype``: the arrays held by frozen stage values."""
    arr = np.array(a, dtype=dtype)
    arr.setflags(write=False)
    return arr
