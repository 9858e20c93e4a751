"""CMA-MAE's archive: niches admit by an annealed threshold, while the best elites are kept apart."""

from __future__ import annotations

import math
from typing import Literal, Union

import equinox as eqx
import jax
import jax.numpy as jnp
from jaxtyping import Array, Bool, Float, PyTree
from pydantic import Field, model_validator

from ..core.config import ArchiveConfig
from ..core.protocols import Descriptor
from ..core.types import AddStatus, Descriptors, Elites, Fitness, Genotypes, Improvement, Key
from ._base import IMPROVED, NEW_NICHE, NOT_ADDED, AbstractTessellatedArchive, candidate_niches
from .cvt import CVTArchiveConfig
from .grid import GridArchiveConfig


class ThresholdArchive(eqx.Module):
    """A tessellated archive whose niches admit a candidate that beats their threshold, not their elite.

    CMA-MAE (Fontaine and Nikolaidis 2023): each niche's threshold starts at
    ``threshold_min`` and moves towards the fitness of what it admits, by
    ``learning_rate`` per candidate (the paper's batch rule: ``k`` admitted
    candidates of mean fitness ``m`` give ``(1 - lr)^k t + (1 - (1 - lr)^k) m``).
    A niche so keeps rewarding improvement for a while after it is filled, and
    the improvement an emitter ranks by is the fitness over the threshold. With
    ``learning_rate`` 1 and ``threshold_min`` ``-inf`` the thresholds are the
    elites' fitness: plain MAP-Elites insertion.

    ``elites`` is the result archive: it sees every candidate and keeps the best
    per niche, and it is what the protocol's fields, ``sample`` and ``metrics``
    read. pyribs keeps a third set, the elites that last passed each threshold,
    from which its emitters restart; here they restart from the best elites.
    """

    elites: AbstractTessellatedArchive
    thresholds: Float[Array, " niche"]
    learning_rate: float = eqx.field(static=True)
    threshold_min: float = eqx.field(static=True)

    def __init__(self, elites: AbstractTessellatedArchive, learning_rate: float, threshold_min: float):
        if learning_rate < 1.0 and threshold_min == -math.inf:
            raise ValueError(f"learning_rate {learning_rate} needs a finite threshold_min to anneal from")
        self.elites, self.learning_rate, self.threshold_min = elites, learning_rate, threshold_min
        self.thresholds = jnp.full_like(elites.fitness, -jnp.inf)  # -inf: no candidate admitted yet

    @property
    def fitness(self) -> Float[Array, " niche"]:
        """The best fitness per niche (``-inf`` where empty)."""
        return self.elites.fitness

    @property
    def descriptors(self) -> Float[Array, "niche descriptor"]:
        """The best elites' descriptors."""
        return self.elites.descriptors

    @property
    def genotypes(self) -> Genotypes:
        """The best elites."""
        return self.elites.genotypes

    @property
    def extras(self) -> PyTree:
        """The best elites' extras."""
        return self.elites.extras

    @property
    def filled(self) -> Bool[Array, " niche"]:
        """Which niches hold an elite."""
        return self.elites.filled

    def add(
        self,
        genotypes: Genotypes,
        fitness: Fitness,
        descriptors: Descriptors,
        extras: PyTree = None,
    ) -> tuple[ThresholdArchive, AddStatus, Improvement]:
        """Every candidate offered to ``elites``; status and improvement against the thresholds.

        A candidate is admitted where its fitness beats its niche's threshold
        before the batch (``threshold_min`` where none was admitted yet: then it
        is a new niche). Every admitted candidate has status 1 or 2, siblings
        that share a niche included: pyribs' rule, which CMA-ME's ``filter``
        selection counts parents by (a plain archive marks only the niche's winner).
        Its improvement is its fitness minus that threshold (minus 0 for a new
        niche when ``threshold_min`` is ``-inf``, as pyribs counts it); 0 for a
        non-finite candidate, which is never admitted.
        """
        elites = self.elites.add(genotypes, fitness, descriptors, extras)[0]
        size = self.thresholds.shape[0]
        valid, niche = candidate_niches(self.elites, fitness, descriptors)
        occupied = jnp.concatenate([self.thresholds > -jnp.inf, jnp.ones((1,), bool)])[niche]
        current = jnp.concatenate([self.current_thresholds(), jnp.full((1,), jnp.inf)])[niche]
        admitted = valid & (fitness > current)
        status = jnp.where(admitted, jnp.where(occupied, IMPROVED, NEW_NICHE), NOT_ADDED)
        new_floor = 0.0 if self.threshold_min == -math.inf else self.threshold_min
        improvement = jnp.where(valid, fitness - jnp.where(occupied, current, new_floor), 0.0)
        target = jnp.where(admitted, niche, size)
        archive = eqx.tree_at(
            lambda a: (a.elites, a.thresholds), self, (elites, self._moved(target, fitness, admitted))
        )
        return archive, status, improvement

    def current_thresholds(self) -> Float[Array, " niche"]:
        """Each niche's threshold, ``threshold_min`` where nothing was admitted yet."""
        return jnp.where(self.thresholds > -jnp.inf, self.thresholds, self.threshold_min)

    def _moved(
        self, target: Array, fitness: Fitness, admitted: Bool[Array, " batch"]
    ) -> Float[Array, " niche"]:
        """The thresholds after the admitted candidates (``target``: their niche, or ``niche`` for none)."""
        size = self.thresholds.shape[0]
        if self.learning_rate == 1.0:  # the rule's limit: the best admitted fitness
            best = jax.ops.segment_max(jnp.where(admitted, fitness, -jnp.inf), target, num_segments=size + 1)
            return jnp.maximum(self.thresholds, best[:size])
        count = jax.ops.segment_sum(admitted.astype(fitness.dtype), target, num_segments=size + 1)[:size]
        total = jax.ops.segment_sum(jnp.where(admitted, fitness, 0.0), target, num_segments=size + 1)[:size]
        kept = (1.0 - self.learning_rate) ** count
        moved = kept * self.current_thresholds() + (1.0 - kept) * total / jnp.maximum(count, 1.0)
        return jnp.where(count > 0, moved, self.thresholds)

    def redescribe(self, descriptors: Float[Array, "niche descriptor"]) -> ThresholdArchive:
        """Refused: thresholds belong to niches, which a learned descriptor's change would reshuffle."""
        raise TypeError("a threshold archive cannot be re-described; use it with a fixed descriptor")

    def sample(self, n: int, *, key: Key) -> Elites:
        """``n`` of the best elites, drawn uniformly (with replacement) among the filled niches."""
        return self.elites.sample(n, key=key)

    def metrics(self, offset: float) -> dict[str, Float[Array, ""]]:
        """The best elites' metrics: what pyribs reports of CMA-MAE's result archive."""
        return self.elites.metrics(offset)


class ThresholdArchiveConfig(ArchiveConfig):
    """CMA-MAE's archive over a ``grid`` or ``cvt`` tessellation (``niches``), with its annealing options.

    The defaults are the CMA-MAE paper's sphere setting: ``learning_rate`` 0.01,
    ``threshold_min`` 0. With ``learning_rate`` 1 and ``threshold_min`` ``-inf``
    it inserts as the plain archive does.
    """

    name: Literal["threshold"] = "threshold"
    niches: Union[GridArchiveConfig, CVTArchiveConfig] = Field(  # noqa: UP007
        default_factory=GridArchiveConfig, discriminator="name"
    )
    learning_rate: float = Field(default=0.01, gt=0.0, le=1.0)
    threshold_min: float = 0.0

    @model_validator(mode="after")
    def _anneals_from_a_finite_threshold(self) -> ThresholdArchiveConfig:
        if self.learning_rate < 1.0 and self.threshold_min == -math.inf:
            raise ValueError("threshold_min must be finite when learning_rate is below 1")
        return self

    def build(
        self, descriptor: Descriptor, genotype_example: Genotypes, extras_example: PyTree, *, key: Key
    ) -> ThresholdArchive:
        """The thresholds over an empty ``niches`` archive; refused for a learned descriptor."""
        if descriptor.learned:
            name = type(descriptor).__name__
            raise ValueError(f"the {name} descriptor is learned; a threshold archive needs a fixed one")
        elites = self.niches.build(descriptor, genotype_example, extras_example, key=key)
        return ThresholdArchive(elites, self.learning_rate, self.threshold_min)
