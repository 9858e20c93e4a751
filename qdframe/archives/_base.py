"""What every tessellated archive shares: storage, best-per-niche insertion, metrics."""

from __future__ import annotations

import abc

import equinox as eqx
import jax
import jax.numpy as jnp
from jaxtyping import Array, Bool, Float, Int

from ..types import AddStatus, Descriptors, Fitness, Genotypes, Key

NOT_ADDED, IMPROVED, NEW_NICHE = 0, 1, 2


class AbstractTessellatedArchive(eqx.Module):
    """An archive with a fixed number of niches; subclasses say which niche a descriptor is in.

    Empty niches hold fitness ``-inf``. ``add`` keeps the best candidate per
    niche, also among several candidates for the same niche in one batch (the
    first of equals wins), and admits a candidate only if its fitness and every
    descriptor coordinate are finite and it beats the niche's elite strictly.
    """

    fitness: eqx.AbstractVar[Float[Array, " niche"]]
    descriptors: eqx.AbstractVar[Float[Array, "niche descriptor"]]
    genotypes: eqx.AbstractVar[Genotypes]

    @abc.abstractmethod
    def niche_of(self, descriptors: Descriptors) -> Int[Array, " batch"]:
        """The niche of each descriptor."""

    @property
    def size(self) -> int:
        """Number of niches."""
        return self.fitness.shape[0]

    @property
    def filled(self) -> Bool[Array, " niche"]:
        """Which niches hold an elite."""
        return self.fitness > -jnp.inf

    def add(
        self, genotypes: Genotypes, descriptors: Descriptors, fitness: Fitness
    ) -> tuple[AbstractTessellatedArchive, AddStatus]:
        """Insert a batch; returns the new archive and each candidate's `AddStatus`."""
        batch = fitness.shape[0]
        valid = jnp.isfinite(fitness) & jnp.all(jnp.isfinite(descriptors), axis=1)
        niche = jnp.where(valid, self.niche_of(jnp.where(valid[:, None], descriptors, 0.0)), self.size)
        score = jnp.where(valid, fitness, -jnp.inf)
        best = jax.ops.segment_max(score, niche, num_segments=self.size + 1)
        candidate = jnp.arange(batch)
        first_best = jax.ops.segment_min(
            jnp.where(score == best[niche], candidate, batch), niche, num_segments=self.size + 1
        )
        incumbent = jnp.concatenate([self.fitness, jnp.full((1,), jnp.inf)])[niche]
        wins = valid & (first_best[niche] == candidate) & (score > incumbent)
        target = jnp.where(wins, niche, self.size)
        status = jnp.where(wins, jnp.where(incumbent == -jnp.inf, NEW_NICHE, IMPROVED), NOT_ADDED)

        def put(stored: Array, new: Array) -> Array:
            # Rows are scattered flat: vmapped (several seeds at once), a scatter of
            # multi-dimensional rows ran 2.5x slower on CPU than of flat ones.
            rows = stored.reshape(stored.shape[0], -1).at[target].set(new.reshape(batch, -1), mode="drop")
            return rows.reshape(stored.shape)

        archive = eqx.tree_at(
            lambda a: (a.fitness, a.descriptors, a.genotypes),
            self,
            (
                put(self.fitness, fitness),
                put(self.descriptors, descriptors),
                jax.tree.map(put, self.genotypes, genotypes),
            ),
        )
        return archive, status

    def sample(self, n: int, *, key: Key) -> Genotypes:
        """``n`` elites drawn uniformly (with replacement) among the filled niches."""
        filled = self.filled
        weights = jnp.where(jnp.any(filled), filled, True).astype(self.fitness.dtype)
        index = jax.random.choice(key, self.size, (n,), p=weights / jnp.sum(weights))
        return jax.tree.map(lambda leaf: leaf[index], self.genotypes)

    def metrics(self, offset: float) -> dict[str, Float[Array, ""]]:
        """Max and mean fitness of the elites, QD score (sum of fitness - offset), coverage."""
        filled = self.filled
        count = jnp.sum(filled).astype(self.fitness.dtype)
        total = jnp.sum(jnp.where(filled, self.fitness, 0.0))
        return {
            "max_fitness": jnp.max(self.fitness),
            "mean_fitness": jnp.where(count > 0, total / jnp.maximum(count, 1.0), jnp.nan),
            "qd_score": jnp.sum(jnp.where(filled, self.fitness - offset, 0.0)),
            "coverage": count / self.size,
        }


def empty_storage(
    niches: int, descriptor_size: int, genotype_example: Genotypes
) -> tuple[Float[Array, " niche"], Float[Array, "niche descriptor"], Genotypes]:
    """Fitness ``-inf``, zero descriptors and zero genotypes for ``niches`` niches."""
    return (
        jnp.full((niches,), -jnp.inf),
        jnp.zeros((niches, descriptor_size)),
        jax.tree.map(lambda leaf: jnp.zeros((niches, *leaf.shape), leaf.dtype), genotype_example),
    )
