"""How many seeds of an experiment fit in memory side by side."""

from __future__ import annotations

import os
from typing import TYPE_CHECKING

import jax

if TYPE_CHECKING:
    from .experiment import Experiment
    from .protocols import Env


def seeds_that_fit(experiment: Experiment, env: Env | None = None, *, memory_share: float = 0.5) -> int:
    """How many seeds of ``experiment`` fit together in ``memory_share`` of the free memory.

    An estimate: a seed's state (archive, emitter and descriptor state) and its
    rollout, each counted three times (input, output, temporaries). ``env`` is
    the experiment's built env, built here if not given.
    """
    env = experiment.env.build() if env is None else env
    state = jax.eval_shape(lambda: experiment.build(env).state)
    state_bytes = sum(leaf.size * leaf.dtype.itemsize for leaf in jax.tree.leaves(state))
    rollout_bytes = (
        4 * experiment.batch_size * env.episode_length * (2 * env.observation_size + env.action_size + 8)
    )
    available = free_memory_bytes()
    return max(1, int(memory_share * available // (3 * (state_bytes + rollout_bytes))))


def free_memory_bytes() -> int:
    """Free bytes on the first device: its allocator's limit on an accelerator, free RAM on a CPU."""
    device = jax.devices()[0]
    stats = device.memory_stats() if device.platform != "cpu" else None
    if stats and "bytes_limit" in stats:
        return int(stats["bytes_limit"] - stats.get("bytes_in_use", 0))
    return os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
