"""The MAP-Elites loop, composed only from the protocols.

One generation: the emitter proposes offspring, the scorer rolls them out, the
descriptor describes them, the archive keeps the best per niche, a learned
descriptor learns (and the archive is re-described if it changed), and the
emitter learns from the generation's `Evaluation`. ``run`` scans many
generations inside one compiled call and returns every generation's metrics.
"""

from __future__ import annotations

import equinox as eqx
import jax
import jax.numpy as jnp
from jaxtyping import Array, Float, Int, PyTree

from .protocols import Archive, Descriptor, Emitter, Scorer
from .types import Evaluation, Fitness, Genotypes, Key, Rollout


class QDState(eqx.Module):
    """Everything that changes during a run; a pytree, so it can be saved and resumed."""

    archive: Archive
    emitter_state: PyTree
    descriptor_state: PyTree
    key: Key
    generation: Int[Array, ""]


class MAPElites(eqx.Module):
    """MAP-Elites over any scorer, descriptor, archive and emitter.

    ``fitness_offset`` is the task's offset for the QD score.
    """

    scorer: Scorer
    descriptor: Descriptor
    emitter: Emitter
    fitness_offset: float = eqx.field(static=True)

    def init(self, archive: Archive, genotypes: Genotypes, *, key: Key) -> QDState:
        """Score an initial population, train the descriptor on it, describe and insert it.

        A learned descriptor's state starts trained on the initial population's
        features, and describes it. The emitter is initialised on the filled
        archive with the population's `Evaluation` (no ``tell`` follows).
        """
        # Six keys, as when a ``tell`` followed ``init``: the fifth is unused, so
        # that the loop's key, and runs whose emitter learns nothing, stay as they were.
        descriptor_key, emitter_key, score_key, describe_key, _, key = jax.random.split(key, 6)
        fitness, rollout = self.scorer(genotypes, key=score_key)
        features = self.descriptor.features(rollout)
        descriptor_state = self.descriptor.init(features, key=descriptor_key)
        archive, evaluation = self.insert(
            archive, genotypes, fitness, rollout, features, descriptor_state, key=describe_key
        )
        return QDState(
            archive=archive,
            emitter_state=self.emitter.init(archive, evaluation, key=emitter_key),
            descriptor_state=descriptor_state,
            key=key,
            generation=jnp.zeros((), jnp.int32),
        )

    def step(self, state: QDState) -> tuple[QDState, dict[str, Float[Array, ""]]]:
        """One generation: ask, score, describe, insert, learn the descriptor, tell the emitter.

        Only a learned descriptor is updated; where its update reports a change,
        the archive's elites are re-described from their stored features. The
        metrics are the archive's plus ``rejected``: offspring whose fitness or
        descriptor was NaN or infinite, which the archive never admits.
        """
        key, ask_key, score_key, describe_key, update_key, tell_key = jax.random.split(state.key, 6)
        offspring = self.emitter.ask(state.emitter_state, state.archive, key=ask_key)
        fitness, rollout = self.scorer(offspring, key=score_key)
        archive, evaluation = self.insert(
            state.archive,
            offspring,
            fitness,
            rollout,
            self.descriptor.features(rollout),
            state.descriptor_state,
            key=describe_key,
        )
        descriptor_state = state.descriptor_state
        if self.descriptor.learned:
            descriptor_state, changed = self.descriptor.update(
                descriptor_state, archive, evaluation, generation=state.generation + 1, key=update_key
            )
            archive = jax.lax.cond(
                changed, lambda a, s: self.redescribe(a, s), lambda a, _: a, archive, descriptor_state
            )
        emitter_state = self.emitter.tell(state.emitter_state, archive, evaluation, key=tell_key)
        state = QDState(
            archive=archive,
            emitter_state=emitter_state,
            descriptor_state=descriptor_state,
            key=key,
            generation=state.generation + 1,
        )
        finite = jnp.isfinite(fitness) & jnp.all(jnp.isfinite(evaluation.descriptors), axis=1)
        rejected = jnp.sum(~finite).astype(jnp.float32)
        return state, archive.metrics(self.fitness_offset) | {"rejected": rejected}

    def insert(
        self,
        archive: Archive,
        genotypes: Genotypes,
        fitness: Fitness,
        rollout: Rollout,
        features: PyTree,
        descriptor_state: PyTree,
        *,
        key: Key,
    ) -> tuple[Archive, Evaluation]:
        """Describe scored ``genotypes`` and insert them with their ``features``; how they fared."""
        descriptors = self.descriptor(descriptor_state, rollout, key=key)
        archive, status, improvement = archive.add(genotypes, descriptors, fitness, features)
        return archive, Evaluation(genotypes, fitness, descriptors, rollout, status, improvement)

    def redescribe(self, archive: Archive, descriptor_state: PyTree) -> Archive:
        """``archive`` with every elite re-described from its stored features by ``descriptor_state``."""
        return archive.redescribe(self.descriptor.describe(descriptor_state, archive.extras))

    def run(
        self, state: QDState, generations: int
    ) -> tuple[QDState, dict[str, Float[Array, " generations"]]]:
        """``generations`` generations in one ``lax.scan``; metrics stacked per generation."""
        return jax.lax.scan(lambda s, _: self.step(s), state, length=generations)


run_compiled = eqx.filter_jit(MAPElites.run, donate="all-except-first")
"""``MAPElites.run`` compiled once per number of generations.

The state passed in is donated (its buffers are reused for the result, so the
archive is updated in place): use the returned state, never the one passed in.
"""
