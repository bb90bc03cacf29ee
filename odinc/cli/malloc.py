"""The C allocator's thresholds for odinc's workload (issue #12).

A compile evaluates its legs in batches of arrays of a few MB, thousands of times. glibc's
malloc serves blocks above its mmap threshold (128 KB, raised on the fly to the largest
block freed) by mapping fresh pages, and returns the free top of its heap above its trim
threshold (twice that) to the system, so the same few MB are mapped, faulted in page by
page and unmapped again and again: a 1000-leg compile took 115 000 page faults and a
quarter of its CPU time in the kernel. Serving blocks up to 16 MB from the heap and keeping
up to 64 MB of it free for the next batch removes almost all of them (measured: 115 000 →
2 faults per compile after the first, 1080 → 740 ms) without raising the peak resident
memory (the heap is reused, not grown). Larger blocks (a one-day leg's sample arrays) are
still mapped and returned on free.

glibc only (``mallopt``); elsewhere, or when the user tunes malloc through glibc's own
environment (``MALLOC_MMAP_THRESHOLD_``, ``MALLOC_TRIM_THRESHOLD_``, ``GLIBC_TUNABLES``),
nothing is changed.
"""

from __future__ import annotations

import os
import sys

#: Blocks up to this size come from the heap (glibc's ``M_MMAP_THRESHOLD``).
MMAP_THRESHOLD_BYTES = 16 << 20
#: Free memory at the top of the heap kept for reuse (glibc's ``M_TRIM_THRESHOLD``).
TRIM_THRESHOLD_BYTES = 64 << 20

_M_TRIM_THRESHOLD = -1  # glibc's malloc.h
_M_MMAP_THRESHOLD = -3
_USER_SETTINGS = ("MALLOC_MMAP_THRESHOLD_", "MALLOC_TRIM_THRESHOLD_", "GLIBC_TUNABLES")

_tuned: bool | None = None


def tune_allocator() -> bool:
    """Set glibc's mmap and trim thresholds once per process; True when they were set."""
    global _tuned
    if _tuned is None:
        _tuned = False
        if sys.platform.startswith("linux") and not any(v in os.environ for v in _USER_SETTINGS):
            import ctypes  # here: only commands that compile pay its import

            try:
                mallopt = ctypes.CDLL(None).mallopt
            except (OSError, AttributeError):  # not glibc (musl has it; others may not)
                return False
            _tuned = (mallopt(_M_TRIM_THRESHOLD, TRIM_THRESHOLD_BYTES) == 1
                      and mallopt(_M_MMAP_THRESHOLD, MMAP_THRESHOLD_BYTES) == 1)
    return _tuned
