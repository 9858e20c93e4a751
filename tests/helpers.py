"""Small builders shared by the tests."""

import jax.numpy as jnp
import numpy as np

from qdframe.types import Rollout


def make_rollout(
    observations, actions, mask, *, positions=None, repeats=1, rewards=None, dones=None
) -> Rollout:
    """A `Rollout` from NumPy-like arrays (``batch time ...``); rewards and dones default to zeros."""
    observations = jnp.asarray(observations, dtype=jnp.float32)
    actions = jnp.asarray(actions, dtype=jnp.float32)
    mask = jnp.asarray(mask, dtype=bool)
    batch, time = mask.shape
    extras = {} if positions is None else {"position": jnp.asarray(positions, dtype=jnp.float32)}
    return Rollout(
        observations=observations,
        actions=actions,
        rewards=jnp.zeros((batch, time)) if rewards is None else jnp.asarray(rewards, dtype=jnp.float32),
        dones=jnp.zeros((batch, time), dtype=bool) if dones is None else jnp.asarray(dones, dtype=bool),
        mask=mask,
        final_observations=observations[:, -1],
        extras=extras,
        repeats=repeats,
    )


def prefix_mask(lengths, time) -> np.ndarray:
    """``mask[b, t] = t < lengths[b]``."""
    return np.arange(time)[None, :] < np.asarray(lengths)[:, None]
