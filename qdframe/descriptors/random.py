"""Random niching: a descriptor that ignores behaviour (the paper's lower baseline)."""

from __future__ import annotations

from typing import Literal

import jax
import jax.numpy as jnp
from pydantic import PositiveInt

from ..core.config import DescriptorConfig
from ..core.protocols import Env
from ..core.spaces import Box
from ..core.types import Descriptors, Key, Keys, Rollout
from ._fixed import AbstractFixedDescriptor


class RandomNiche(AbstractFixedDescriptor):
    """A fresh uniform draw in [0, 1]^k for every evaluated policy.

    MAP-Elites then still keeps a population and competes within niches, but
    no niche protects any particular behaviour (section 3.4).
    """

    space: Box

    def __init__(self, k: int):
        self.space = Box(jnp.zeros(k), jnp.ones(k))

    def __call__(self, state: None, rollout: Rollout, *, keys: Keys) -> Descriptors:
        """Uniform draws, one row per policy, from its own key."""
        return jax.vmap(lambda key: jax.random.uniform(key, (self.size,)))(keys)


class RandomConfig(DescriptorConfig):
    """Uniform random niche coordinates in [0, 1]^k (``ME, Random`` in the paper)."""

    name: Literal["random"] = "random"
    k: PositiveInt = 1

    def build(self, env: Env, *, key: Key) -> RandomNiche:
        """The random-niche descriptor with ``k`` coordinates."""
        return RandomNiche(k=self.k)
