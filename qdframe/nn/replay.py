"""A fixed-size circular replay buffer of transitions, jittable end to end.

Policy-gradient emitters learn a critic from every transition the scorer has
seen; the buffer keeps the most recent ``capacity`` valid ones and samples them
uniformly. It is a pytree, so it lives in an emitter's state and is saved with it.
"""

from __future__ import annotations

import equinox as eqx
import jax
import jax.numpy as jnp
from jax.sharding import NamedSharding
from jaxtyping import Array, Bool, Float, Int

from ..core.types import Key, Rollout


class Transitions(eqx.Module):
    """A batch of ``(s, a, r, s', terminal, truncated)``; ``terminal`` stops bootstrapping.

    A step that ends by the time limit is not terminal but ``truncated`` (1): a
    valid step at a rollout's last time index on which ``done`` did not fire.
    Its ``s'`` is the true next observation, so a learner may bootstrap from it
    or leave the step out (QDax's TD3 does the latter).
    """

    observations: Float[Array, "n obs"]
    actions: Float[Array, "n action"]
    rewards: Float[Array, " n"]
    next_observations: Float[Array, "n obs"]
    terminals: Float[Array, " n"]
    truncations: Float[Array, " n"]

    @classmethod
    def from_rollout(
        cls, rollout: Rollout, *, reward_scale: float = 1.0
    ) -> tuple[Transitions, Bool[Array, " n"]]:
        """Every step of ``rollout``, flattened, and which of them are valid."""
        batch, time, obs = rollout.observations.shape
        last = (jnp.arange(time) == time - 1)[None, :]

        def flat(x: Array) -> Array:
            return x.reshape((batch * time, *x.shape[2:]))

        transitions = cls(
            observations=flat(rollout.observations),
            actions=flat(rollout.actions),
            rewards=flat(rollout.rewards) * reward_scale,
            next_observations=flat(rollout.next_observations()),
            terminals=flat(rollout.dones).astype(rollout.rewards.dtype),
            truncations=flat(rollout.mask & ~rollout.dones & last).astype(rollout.rewards.dtype),
        )
        return transitions, flat(rollout.mask)


class ReplayBuffer(eqx.Module):
    """Circular storage of ``capacity`` transitions; ``size`` of them are filled.

    ``add`` writes the valid transitions of a batch after the last written one,
    wrapping around and overwriting the oldest; ``sample`` draws uniformly among
    the filled entries.
    """

    data: Transitions
    position: Int[Array, ""]
    size: Int[Array, ""]

    def __init__(self, capacity: int, observation_size: int, action_size: int):
        self.data = Transitions(
            observations=jnp.zeros((capacity, observation_size)),
            actions=jnp.zeros((capacity, action_size)),
            rewards=jnp.zeros((capacity,)),
            next_observations=jnp.zeros((capacity, observation_size)),
            terminals=jnp.zeros((capacity,)),
            truncations=jnp.zeros((capacity,)),
        )
        self.position = jnp.zeros((), jnp.int32)
        self.size = jnp.zeros((), jnp.int32)

    @property
    def capacity(self) -> int:
        """How many transitions the buffer holds at most."""
        return self.data.rewards.shape[0]

    def add(self, transitions: Transitions, valid: Bool[Array, " n"]) -> ReplayBuffer:
        """Append the ``valid`` transitions in order; beyond ``capacity``, the newest win."""
        capacity = self.capacity
        rank = jnp.cumsum(valid) - 1  # position of each valid transition among the valid ones
        count = jnp.sum(valid)
        kept = valid & (rank >= count - capacity)
        target = jnp.where(kept, (self.position + rank) % capacity, capacity)

        def write(stored: Array, new: Array) -> Array:
            return stored.at[target].set(new, mode="drop")

        return eqx.tree_at(
            lambda buffer: (buffer.data, buffer.position, buffer.size),
            self,
            (
                jax.tree.map(write, self.data, transitions),
                ((self.position + count) % capacity).astype(jnp.int32),
                jnp.minimum(self.size + count, capacity).astype(jnp.int32),
            ),
        )

    def sample(self, n: int, *, key: Key) -> Transitions:
        """``n`` transitions drawn uniformly (with replacement) among the filled ones."""
        index = jax.random.randint(key, (n,), 0, jnp.maximum(self.size, 1))
        return jax.tree.map(lambda leaf: leaf[index], self.data)

    def split_rows(self, rows: NamedSharding) -> ReplayBuffer:
        """The buffer with its transitions split by row over ``rows``' devices (`SplitsByRow`).

        Each device then stores its share of the capacity; a capacity that does not
        split evenly stays whole on every device.
        """
        if self.capacity % rows.mesh.size:
            return self
        data = jax.tree.map(lambda leaf: jax.lax.with_sharding_constraint(leaf, rows), self.data)
        return eqx.tree_at(lambda buffer: buffer.data, self, data)
