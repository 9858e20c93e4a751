"""Timing shared by the benchmark scripts."""

from __future__ import annotations

import time
from collections.abc import Callable

import jax
import numpy as np


def median_seconds(
    call: Callable[[], object], repeats: int, prepare: Callable[[], None] | None = None
) -> float:
    """Median wall time of ``call`` (compiled on a first, untimed call); ``prepare`` runs untimed."""
    jax.block_until_ready(call())
    times = []
    for _ in range(repeats):
        if prepare is not None:
            prepare()
        start = time.perf_counter()
        jax.block_until_ready(call())
        times.append(time.perf_counter() - start)
    return float(np.median(times))
