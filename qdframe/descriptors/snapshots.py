"""Snapshots: the trajectory-based generic descriptor of CVT-MAP-Elites."""

from __future__ import annotations

from typing import Literal

import equinox as eqx
import jax.numpy as jnp
from jaxtyping import Array, Float
from pydantic import Field, PositiveInt

from ..core.config import DescriptorConfig
from ..core.protocols import Env
from ..core.spaces import Box
from ..core.types import Bounds, Descriptors, Key, Keys, Rollout
from ._cube import Squash, checked_bounds, to_cube
from ._fixed import AbstractFixedDescriptor


class Snapshots(AbstractFixedDescriptor):
    """The state at ``n`` evenly spaced valid steps, brought into [-1, 1] and flattened.

    Snapshot ``i`` (of ``n``) is the state reached after step
    ``floor((i + 1) L / n) - 1`` of a rollout with ``L`` valid steps, so the last
    snapshot is always the final state. Each state reaches the cube as
    ``squash`` says from the task's observation ``bounds`` (`to_cube`; the
    paper casts only the unbounded components with ``tanh``). Averaged over repeats.
    """

    n: int = eqx.field(static=True)
    bounds: tuple[Float[Array, " obs"], Float[Array, " obs"]]
    squash: Squash = eqx.field(static=True)
    space: Box

    def __init__(self, n: int, bounds: Bounds, squash: Squash):
        self.n, self.squash = n, squash
        self.bounds = (jnp.asarray(bounds[0]), jnp.asarray(bounds[1]))
        self.space = Box(-jnp.ones(n * len(bounds[0])), jnp.ones(n * len(bounds[0])))

    def __call__(self, state: None, rollout: Rollout, *, keys: Keys) -> Descriptors:
        """Flattened snapshots, one row per policy."""
        # Integer arithmetic: step i ends segment i of n equal parts of the valid steps.
        segment_ends = rollout.lengths[:, None] * jnp.arange(1, self.n + 1)[None, :] // self.n
        steps = jnp.maximum(segment_ends - 1, 0)
        states = jnp.take_along_axis(rollout.next_observations(), steps[:, :, None], axis=1)
        batch, n, obs = states.shape
        flat = to_cube(states.reshape(batch * n, obs), self.bounds, self.squash).reshape(batch, self.size)
        return rollout.per_policy(flat)


class SnapshotsConfig(DescriptorConfig):
    """``n`` snapshots of the state (10 in the paper); the descriptor has ``n x obs`` values."""

    name: Literal["snapshots"] = "snapshots"
    n: PositiveInt = 10
    squash: Squash = Field(
        default="unbounded",
        description="tanh on all coordinates, on the unbounded ones only (the paper's), or none",
    )

    def build(self, env: Env, *, key: Key) -> Snapshots:
        """Snapshots of the task's observations, within the bounds it declares."""
        low, high = env.observation_bounds
        bounds = checked_bounds(low, high, env.observation_size, "observation")
        return Snapshots(n=self.n, bounds=bounds, squash=self.squash)
