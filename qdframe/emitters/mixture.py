"""Several emitters sharing one generation's batch, each with its own share.

A combinator in the optax sense: the mixture is itself an `Emitter`, its state
is the tuple of its members' states, and ``ask`` concatenates their offspring.
``tell`` gives each member its own offspring, found by position in the batch
(as pyribs' scheduler does), or, for a member flagged in ``sees_all``, the whole
batch (a policy-gradient emitter learns from every transition, not only from
its own offspring's).
"""

from __future__ import annotations

import equinox as eqx
import jax
import jax.numpy as jnp

from ..core.protocols import Archive, Emitter
from ..core.types import Evaluation, Genotypes, Key


class Mixture(eqx.Module):
    """Offspring of ``emitters`` concatenated in order; the batch size is their sum.

    ``sees_all[i]`` says whether member ``i`` is told about the whole batch
    rather than its own slice of it (default: no member).
    """

    emitters: tuple[Emitter, ...]
    sees_all: tuple[bool, ...] = eqx.field(static=True)

    def __init__(self, emitters: tuple[Emitter, ...], sees_all: tuple[bool, ...] | None = None):
        self.emitters = tuple(emitters)
        self.sees_all = (False,) * len(self.emitters) if sees_all is None else tuple(sees_all)
        if len(self.sees_all) != len(self.emitters):
            raise ValueError(f"{len(self.sees_all)} sees_all flags for {len(self.emitters)} emitters")

    @property
    def batch_size(self) -> int:
        """The members' batch sizes added up."""
        return sum(emitter.batch_size for emitter in self.emitters)

    @property
    def offsets(self) -> tuple[int, ...]:
        """Where each member's offspring start in the batch."""
        sizes = [emitter.batch_size for emitter in self.emitters]
        return tuple(sum(sizes[:i]) for i in range(len(sizes)))

    def init(self, archive: Archive, evaluation: Evaluation, *, key: Key) -> tuple:
        """Each member's initial state; every member sees the whole initial population.

        The initial population is no member's offspring, so it is not split; QDax
        0.5.0's ``MultiEmitter.init`` also gives every member all of it.
        """
        keys = jax.random.split(key, len(self.emitters))
        return tuple(
            emitter.init(archive, evaluation, key=k) for emitter, k in zip(self.emitters, keys, strict=True)
        )

    def ask(self, state: tuple, archive: Archive, *, key: Key) -> Genotypes:
        """Each member's offspring, concatenated along the batch axis."""
        keys = jax.random.split(key, len(self.emitters))
        offspring = [
            emitter.ask(member, archive, key=k)
            for emitter, member, k in zip(self.emitters, state, keys, strict=True)
        ]
        return jax.tree.map(lambda *parts: jnp.concatenate(parts, axis=0), *offspring)

    def tell(self, state: tuple, archive: Archive, evaluation: Evaluation, *, key: Key) -> tuple:
        """Each member learns from its own slice of the batch, or from all of it if it ``sees_all``."""
        keys = jax.random.split(key, len(self.emitters))
        told = []
        for emitter, member, start, everything, k in zip(
            self.emitters, state, self.offsets, self.sees_all, keys, strict=True
        ):
            own = evaluation if everything else evaluation.slice(start, emitter.batch_size)
            told.append(emitter.tell(member, archive, own, key=k))
        return tuple(told)
