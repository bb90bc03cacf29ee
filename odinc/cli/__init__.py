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

In the odinc command itself (the console script or ``python -m odinc``, :data:`COMMAND`),
it also holds the cyclic garbage collector off while the command starts: the imports of
numpy, pydantic, typer and odinc's modules and the building of the app create hundreds of
thousands of objects and hardly a cycle, and the collector's passes over them were about 6 %
of the instructions of ``odinc table`` on Strategy Three (cachegrind: 1160 M, 1093 M
without them). When the command starts (:mod:`odinc.cli.app`), what start-up made is frozen
(``gc.freeze``: later passes skip it) and the collector runs again as usual. A process that
only imports the package (the tests' in-process runner, a library) keeps its collector.
"""

import gc
import os
import sys


def _is_the_odinc_command() -> bool:
    arg0 = sys.argv[0] if sys.argv else ""
    name = os.path.splitext(os.path.basename(arg0))[0]
    return name == "odinc" or arg0.replace("\\", "/").endswith("odinc/__main__.py")


#: Whether this process is the odinc command: its collector waits for the command to start.
COMMAND = _is_the_odinc_command()
if COMMAND:
    gc.disable()

for _name in ("OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "OMP_NUM_THREADS"):
    os.environ.setdefault(_name, "1")
del _name
