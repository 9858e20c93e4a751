"""Several emitters sharing one generation's batch, each with its own share.

A combinator in the optax sense: the mixture is itself an `Emitter`, its state
is the tuple of its members' states, and ``ask`` concatenates their offspring.
Every member is told about the whole batch (a policy-gradient emitter learns
from all transitions, not only from its own offspring's).
"""

from __future__ import annotations

import equinox as eqx
import jax
import jax.numpy as jnp

from ..protocols import Archive, Emitter
from ..types import Fitness, Genotypes, Key, Rollout


class Mixture(eqx.Module):
    """Offspring of ``emitters`` concatenated in order; the batch size is their sum."""

    emitters: tuple[Emitter, ...]

    @property
    def batch_size(self) -> int:
        """The members' batch sizes added up."""
        return sum(emitter.batch_size for emitter in self.emitters)

    def init(
        self,
        archive: Archive,
        genotypes: Genotypes,
        fitness: Fitness,
        rollout: Rollout,
        *,
        key: Key,
    ) -> tuple:
        """Each member's initial state; every member sees the whole initial population."""
        keys = jax.random.split(key, len(self.emitters))
        return tuple(
            emitter.init(archive, genotypes, fitness, rollout, key=k)
            for emitter, k in zip(self.emitters, keys, strict=True)
        )

    def ask(self, state: tuple, archive: Archive, *, key: Key) -> Genotypes:
        """Each member's offspring, concatenated along the batch axis."""
        keys = jax.random.split(key, len(self.emitters))
        offspring = [
            emitter.ask(member, archive, key=k)
            for emitter, member, k in zip(self.emitters, state, keys, strict=True)
        ]
        return jax.tree.map(lambda *parts: jnp.concatenate(parts, axis=0), *offspring)

    def tell(
        self,
        state: tuple,
        archive: Archive,
        genotypes: Genotypes,
        fitness: Fitness,
        rollout: Rollout,
        *,
        key: Key,
    ) -> tuple:
        """Every member sees the whole batch."""
        keys = jax.random.split(key, len(self.emitters))
        return tuple(
            emitter.tell(member, archive, genotypes, fitness, rollout, key=k)
            for emitter, member, k in zip(self.emitters, state, keys, strict=True)
        )


def split_batch(batch_size: int, proportions: tuple[float, ...]) -> tuple[int, ...]:
    """Integer shares of ``batch_size`` in the given proportions, summing to it exactly."""
    total = sum(proportions)
    bounds = [round(batch_size * sum(proportions[: i + 1]) / total) for i in range(len(proportions))]
    return tuple(high - low for low, high in zip([0, *bounds[:-1]], bounds, strict=True))
