"""The command line: one module per command (docs/design/layout.md).

Importing this package, before anything imports numpy, asks the BLAS library for one
thread unless the user chose otherwise (``OPENBLAS_NUM_THREADS``, ``MKL_NUM_THREADS``,
``OMP_NUM_THREADS`` already set are kept). odinc's matrices are small, at most a few
hundred rows (a leg's Jacobians, the tracking pass's least squares): there, OpenBLAS's
threads cost more than they do (a 102 × 42 SVD took 1.4 ms with two threads on a 2-core
machine, 0.21 ms with one; the full survey's compile 14.6 s against 6.9 s), and how many
threads reduce a product changes its last bits, so one thread also keeps the outputs the
same on machines with different numbers of cores. ``--workers`` is how odinc uses more
cores. A library user who imports numpy first keeps numpy's own choice.
"""

import os

for _name in ("OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "OMP_NUM_THREADS"):
    os.environ.setdefault(_name, "1")
del _name
