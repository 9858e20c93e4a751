"""Timing shared by the benchmark scripts, and the random rollout they time a task's steps with.

Imports only JAX and NumPy, so that scripts run in the QDax reference venv can use it too.
"""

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


def interleaved_median_seconds(calls: dict[str, Callable[[], object]], repeats: int) -> dict[str, float]:
    """Median wall time of each call (all compiled first), timed in turn ``repeats`` rounds.

    Taking turns lets every call see the same drift in the machine's other load,
    so that their ratios stay meaningful on a shared machine.
    """
    for call in calls.values():
        jax.block_until_ready(call())
    times: dict[str, list[float]] = {name: [] for name in calls}
    for _ in range(repeats):
        for name, call in calls.items():
            start = time.perf_counter()
            jax.block_until_ready(call())
            times[name].append(time.perf_counter() - start)
    return {name: float(np.median(seconds)) for name, seconds in times.items()}


def random_rollout(env, reset_keys: jax.Array, steps: int) -> Callable[[], jax.Array]:
    """A compiled call: one env per key of ``reset_keys`` reset and stepped ``steps`` uniform random actions.

    ``env`` is any Brax-style task (``reset``, ``step``, ``action_size``): qdframe's or brax.v1's.
    """

    def episode(key):
        reset_key, action_key = jax.random.split(key)
        actions = jax.random.uniform(action_key, (steps, env.action_size), minval=-1.0, maxval=1.0)
        final, _ = jax.lax.scan(
            lambda state, action: (env.step(state, action), None), env.reset(reset_key), actions
        )
        return final.obs

    rollout = jax.jit(jax.vmap(episode))
    return lambda: rollout(reset_keys)
