"""The ``mean-position`` descriptor: where the agent spent its episode, on average.

``last-position`` only sees where a policy ended; two policies that reach the
same point along very different paths share a niche. The mean of the
``"position"`` extra over the valid steps also reflects the path taken, while
staying two-dimensional and inside the task's position bounds, so the same
archives (CVT, grid) apply unchanged.
"""

from __future__ import annotations

from typing import Literal

import jax.numpy as jnp
from jaxtyping import Array, Float

from qdframe.config import DescriptorConfig
from qdframe.descriptors import AbstractFixedDescriptor
from qdframe.protocols import Env
from qdframe.spaces import Box
from qdframe.types import Key, Keys, Rollout


class MeanPosition(AbstractFixedDescriptor):
    """The ``"position"`` extra averaged over valid steps, clipped to the task's bounds.

    Averaged over a policy's repeats when it was rolled out several times.
    """

    space: Box

    def __call__(self, state: None, rollout: Rollout, *, keys: Keys) -> Float[Array, "batch descriptor"]:
        position = rollout.extras["position"]
        weight = rollout.mask.astype(position.dtype)[:, :, None]
        # a scorer marks at least the first step valid; the floor only guards the division
        count = jnp.maximum(jnp.sum(weight, axis=1), 1.0)
        mean = jnp.sum(position * weight, axis=1) / count
        # explicit leading axis: qdframe's tests run with rank promotion set to "raise"
        return jnp.clip(rollout.per_policy(mean), self.space.lower[None, :], self.space.upper[None, :])


class MeanPositionConfig(DescriptorConfig):
    """Mean position over the valid steps, within the task's position bounds."""

    name: Literal["mean-position"] = "mean-position"

    @property
    def needs(self) -> tuple[str, ...]:
        """The per-step position, which validation checks the task records."""
        return ("position",)

    def build(self, env: Env, *, key: Key) -> MeanPosition:
        if "position" not in env.rollout_extras:
            raise ValueError(f"task {type(env).__name__} records no 'position' for mean-position")
        low, high = env.facts.position_bounds
        return MeanPosition(space=Box(jnp.asarray(low), jnp.asarray(high)))
