"""Elites scored again many times: the corrected archive of an uncertain task.

In a noisy task (random starts, action noise) an elite may hold its niche by a
lucky episode. Flageat et al. (2022) correct for it by scoring every elite of
the final archive ``times`` times more and inserting it, with its mean fitness
and mean descriptor, into an empty copy of the archive: the corrected archive's
QD score, coverage and best fitness are what the elites reproduce.
"""

from __future__ import annotations

import equinox as eqx
import jax
import jax.numpy as jnp
from jaxtyping import Array, Float, PyTree

from ..archives import emptied
from ..core.protocols import Archive, Descriptor, Scorer
from ..core.types import Key, policy_keys, population_size

REEVALUATIONS = 32
"""Passes over the archive by default: what Flageat et al. (2022) and QDax's uncertainty metrics use."""

REEVALUATION_FILE = "reevaluation.json"
"""Where a run's corrected metrics are written, in its directory (`qdframe reevaluate`)."""


class Reevaluation(eqx.Module):
    """The corrected archive and how far each elite's descriptors scatter.

    ``spread[i]`` is the root-mean-square distance of elite ``i``'s ``times``
    descriptors from their mean (0 for a deterministic elite; NaN where the
    archive's row is empty).
    """

    corrected: Archive
    spread: Float[Array, " niche"]

    @property
    def descriptor_spread(self) -> Float[Array, ""]:
        """The mean ``spread`` over the re-evaluated elites (NaN for an empty archive)."""
        return jnp.nanmean(self.spread)


@eqx.filter_jit
def reevaluate(
    scorer: Scorer,
    descriptor: Descriptor,
    descriptor_state: PyTree,
    archive: Archive,
    *,
    times: int,
    key: Key,
) -> Reevaluation:
    """Score and describe every row of ``archive`` ``times`` times, one batch of all rows per pass.

    Each pass draws new keys for every policy, so a random-start or noisy scorer
    sees other episodes each time; the corrected archive is ``archive`` emptied
    (`qdframe.archives.emptied`), then given the filled rows with their mean
    fitness and mean descriptor. Empty rows are scored too (one batch shape)
    but never inserted.
    """
    genotypes = archive.genotypes
    size = population_size(genotypes)

    def one_pass(key: Key) -> tuple[Float[Array, " niche"], Float[Array, "niche descriptor"]]:
        score_key, describe_key = jax.random.split(key)
        fitness, rollout = scorer(genotypes, keys=policy_keys(score_key, size))
        return fitness, descriptor(descriptor_state, rollout, keys=policy_keys(describe_key, size))

    fitness, descriptors = jax.lax.map(one_pass, jax.random.split(key, times))
    mean_descriptor = jnp.mean(descriptors, axis=0)
    mean_fitness = jnp.where(archive.filled, jnp.mean(fitness, axis=0), -jnp.inf)
    corrected = emptied(archive).add(genotypes, mean_fitness, mean_descriptor, archive.extras)[0]
    squared = jnp.sum((descriptors - mean_descriptor[None]) ** 2, axis=-1)
    spread = jnp.where(archive.filled, jnp.sqrt(jnp.mean(squared, axis=0)), jnp.nan)
    return Reevaluation(corrected, spread)
