"""Snapshots: the trajectory-based generic descriptor of CVT-MAP-Elites."""

from __future__ import annotations

from typing import Literal

import equinox as eqx
import jax.numpy as jnp
from pydantic import PositiveInt

from ..config import DescriptorConfig
from ..protocols import Env
from ..spaces import Box
from ..types import Descriptors, Key, Rollout
from ._fixed import AbstractFixedDescriptor


class Snapshots(AbstractFixedDescriptor):
    """The ``tanh``-squashed state at ``n`` evenly spaced valid steps, flattened.

    Snapshot ``i`` (of ``n``) is the state reached after step
    ``floor((i + 1) L / n) - 1`` of a rollout with ``L`` valid steps, so the last
    snapshot is always the final state. Averaged over repeats.
    """

    n: int = eqx.field(static=True)
    space: Box

    def __init__(self, n: int, observation_size: int):
        self.n = n
        self.space = Box(-jnp.ones(n * observation_size), jnp.ones(n * observation_size))

    def __call__(self, state: None, rollout: Rollout, *, key: Key) -> Descriptors:
        # Integer arithmetic: step i ends segment i of n equal parts of the valid steps.
        """Flattened snapshots, one row per policy."""
        segment_ends = rollout.lengths[:, None] * jnp.arange(1, self.n + 1)[None, :] // self.n
        steps = jnp.maximum(segment_ends - 1, 0)
        states = jnp.take_along_axis(rollout.next_observations(), steps[:, :, None], axis=1)
        flat = jnp.tanh(states).reshape(states.shape[0], self.size)
        return rollout.per_policy(flat)


class SnapshotsConfig(DescriptorConfig):
    """``n`` snapshots of the state (10 in the paper); the descriptor has ``n x obs`` values."""

    name: Literal["snapshots"] = "snapshots"
    n: PositiveInt = 10

    def build(self, env: Env, *, key: Key) -> Snapshots:
        """Snapshots sized for the task's observations."""
        return Snapshots(n=self.n, observation_size=env.observation_size)
