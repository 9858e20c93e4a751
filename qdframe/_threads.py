"""One OpenBLAS thread unless the user chose otherwise: XLA already spreads a program over the cores.

On a CPU, ``jnp.linalg`` (the CMA-ES emitter's eigendecompositions) calls LAPACK
through SciPy's OpenBLAS, whose own threads busy-wait for work. Beside XLA's
threads, and on a loaded machine, they spin against the program they serve:
100 generations of ``sphere-cma-me`` took 9-15 s with OpenBLAS's default threads
and 0.6 s with one, on this project's 2-core machine under load (and the results
differed between thread counts, the decomposition's rounding with them). The
variable is read when OpenBLAS loads, so this runs before anything imports it;
an ``OPENBLAS_NUM_THREADS`` already set is kept.
"""

from __future__ import annotations

import os


def one_openblas_thread() -> None:
    """Set ``OPENBLAS_NUM_THREADS=1`` for this process, unless it is set."""
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
