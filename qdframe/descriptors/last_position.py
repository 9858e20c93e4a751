"""The custom descriptor of navigation tasks: where the agent ended its episode."""

from __future__ import annotations

from typing import Literal

import jax.numpy as jnp

from ..core.config import DescriptorConfig
from ..core.protocols import Env
from ..core.spaces import Box
from ..core.types import Descriptors, Key, Keys, Rollout
from ._fixed import AbstractFixedDescriptor


class LastPosition(AbstractFixedDescriptor):
    """The ``"position"`` extra at the last valid step, clipped to the task's bounds.

    Averaged over a policy's repeats when it was rolled out several times.
    """

    space: Box

    def __call__(self, state: None, rollout: Rollout, *, keys: Keys) -> Descriptors:
        """Final positions, one row per policy."""
        final = rollout.at_last_valid_step(rollout.extras["position"])
        return jnp.clip(rollout.per_policy(final), self.space.lower[None, :], self.space.upper[None, :])


class LastPositionConfig(DescriptorConfig):
    """Final position within the task's position bounds (``ME, Custom`` in the paper)."""

    name: Literal["last-position"] = "last-position"

    @property
    def needs(self) -> tuple[str, ...]:
        """The per-step position."""
        return ("position",)

    def build(self, env: Env, *, key: Key) -> LastPosition:
        """The descriptor bounded by the task's position bounds."""
        if "position" not in env.rollout_extras:
            raise ValueError(f"task {type(env).__name__} records no 'position' for last-position")
        low, high = env.facts.position_bounds
        return LastPosition(space=Box(jnp.asarray(low), jnp.asarray(high)))
