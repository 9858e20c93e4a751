"""The custom descriptor of legged tasks: how often each foot touches the ground."""

from __future__ import annotations

from typing import Literal

import jax
import jax.numpy as jnp

from ..core.config import DescriptorConfig
from ..core.protocols import Env
from ..core.spaces import Box
from ..core.types import Descriptors, Key, Keys, Rollout
from ._fixed import AbstractFixedDescriptor


class FootContact(AbstractFixedDescriptor):
    """Per foot, the fraction of valid steps in which it touched the ground (``"feet"`` extra).

    Lies in [0, 1] per foot; pooled over a policy's repeats (valid steps of all
    its rollouts together), as the occupancy descriptor pools them.
    """

    space: Box

    def __call__(self, state: None, rollout: Rollout, *, keys: Keys) -> Descriptors:
        """Contact fractions, one row per policy."""
        feet = rollout.extras["feet"]
        touching = jnp.sum(jnp.where(rollout.mask[:, :, None], feet, 0.0), axis=1)
        steps = rollout.lengths.astype(feet.dtype)
        repeats = rollout.repeats
        touching = jnp.sum(touching.reshape(-1, repeats, feet.shape[2]), axis=1)
        steps = jnp.sum(steps.reshape(-1, repeats), axis=1)
        return touching / steps[:, None]


class FootContactConfig(DescriptorConfig):
    """Fraction of steps each foot touches the ground (``ME, Custom`` on Walker 2D in the paper)."""

    name: Literal["foot-contact"] = "foot-contact"

    @property
    def needs(self) -> tuple[str, ...]:
        """The feet's per-step contacts."""
        return ("feet",)

    def build(self, env: Env, *, key: Key) -> FootContact:
        """The descriptor for the task's recorded feet, each in [0, 1]."""
        if "feet" not in env.rollout_extras:
            recorded = ", ".join(env.rollout_extras) or "nothing"
            raise ValueError(
                f"task {type(env).__name__} records no 'feet' contacts for foot-contact (its rollouts' "
                f"extras: {recorded}); foot-contact needs a task whose rollouts record 'feet'"
            )
        feet = jax.eval_shape(env.reset, key).info["feet"].shape[0]
        return FootContact(space=Box(jnp.zeros(feet), jnp.ones(feet)))
