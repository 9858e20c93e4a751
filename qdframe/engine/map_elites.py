"""The MAP-Elites loop, composed only from the protocols, with a public ask/tell split.

One generation: the emitter proposes offspring (``ask``), the scorer evaluates
them and the descriptor describes them (``evaluate``), then ``tell``: the
archive keeps the best per niche, a learned descriptor learns (and the archive
is re-described if it changed), and the emitter learns from the generation's
`Evaluation`. ``step`` is exactly ``ask``, ``evaluate``, ``tell``; a user who
evaluates offspring elsewhere (their own simulator, NumPy) calls ``ask`` and
``tell`` around it. ``run`` scans many generations inside one compiled call.
"""

from __future__ import annotations

import equinox as eqx
import jax
import jax.numpy as jnp
from jaxtyping import Array, Float, Int, PyTree

from ..core.protocols import Archive, Descriptor, Emitter, Scorer
from ..core.types import (
    Descriptors,
    Evaluation,
    Fitness,
    Genotypes,
    Key,
    Keys,
    Measurements,
    Trace,
    policy_keys,
    population_size,
)
from .placement import Placement


class QDState(eqx.Module):
    """Everything that changes during a run; a pytree, so it can be saved and resumed."""

    archive: Archive
    emitter_state: PyTree
    descriptor_state: PyTree
    key: Key
    generation: Int[Array, ""]


class MAPElites(eqx.Module):
    """MAP-Elites over any scorer, descriptor, archive and emitter.

    ``fitness_offset`` is the task's offset for the QD score. ``placement`` says
    where evaluation runs: with a mesh, each of its devices scores and describes
    its share of every batch and insertion then sees the whole batch; state that
    splits by row (a replay buffer) is laid out over the devices after each update.
    """

    scorer: Scorer
    descriptor: Descriptor
    emitter: Emitter
    fitness_offset: float = eqx.field(static=True)
    placement: Placement = eqx.field(default_factory=Placement)

    def init(self, archive: Archive, genotypes: Genotypes, *, key: Key) -> QDState:
        """Score an initial population, train the descriptor on it, describe and insert it.

        A learned descriptor's state starts trained on the initial population's
        features, and describes it. The emitter is initialised on the filled
        archive with the population's `Evaluation` (no ``tell`` follows).
        """
        keys = _initial_keys(key)
        fitness, trace, features = self.score(genotypes, key=keys["score"])
        descriptor_state = self.descriptor.init(features, key=keys["descriptor"])
        descriptors = self.describe(descriptor_state, trace, key=keys["describe"])
        return self._start(archive, genotypes, fitness, descriptors, trace, features, descriptor_state, keys)

    def start(
        self,
        archive: Archive,
        genotypes: Genotypes,
        fitness: Fitness,
        descriptors: Descriptors,
        *,
        key: Key,
        trace: Trace | None = None,
    ) -> QDState:
        """`init` for an initial population evaluated elsewhere: its fitness and descriptors are given.

        ``trace`` is what the evaluation saw (a `Rollout`), for emitters that learn
        from it (TD3's); without one the emitter is told the descriptors as
        `Measurements`. The descriptor must be fixed: a learned one describes from
        features that only this loop's scorer produces.
        """
        self._refuse_learned_descriptor("start")
        trace = Measurements(descriptors) if trace is None else trace
        keys = _initial_keys(key)
        state = self.descriptor.init({}, key=keys["descriptor"])
        return self._start(archive, genotypes, fitness, descriptors, trace, {}, state, keys)

    def _start(
        self,
        archive: Archive,
        genotypes: Genotypes,
        fitness: Fitness,
        descriptors: Descriptors,
        trace: Trace,
        features: PyTree,
        descriptor_state: PyTree,
        keys: dict[str, Key],
    ) -> QDState:
        """The first state: the population inserted, the emitter initialised on it (`_initial_keys`)."""
        archive, evaluation = self.insert(archive, genotypes, fitness, descriptors, trace, features)
        return QDState(
            archive=archive,
            emitter_state=self.placement.spread(self.emitter.init(archive, evaluation, key=keys["emitter"])),
            descriptor_state=descriptor_state,
            key=keys["next"],
            generation=jnp.zeros((), jnp.int32),
        )

    def step(self, state: QDState) -> tuple[QDState, dict[str, Float[Array, ""]]]:
        """One generation: ask, score, describe, insert, learn the descriptor, tell the emitter.

        Only a learned descriptor is updated; where its update reports a change,
        the archive's elites are re-described from their stored features. The
        metrics are the archive's plus ``rejected``: offspring whose fitness or
        descriptor was NaN or infinite, which the archive never admits.
        """
        offspring = self.ask(state)
        fitness, descriptors, trace, features = self.evaluate(state, offspring)
        return self._tell(state, offspring, fitness, descriptors, trace, features)

    def ask(self, state: QDState) -> Genotypes:
        """The next generation's offspring: what to evaluate before `tell`.

        It draws from the state's key without advancing it, so asking twice gives the same offspring.
        """
        return self.emitter.ask(state.emitter_state, state.archive, key=_generation_keys(state.key)["ask"])

    def evaluate(self, state: QDState, offspring: Genotypes) -> tuple[Fitness, Descriptors, Trace, PyTree]:
        """``offspring``'s fitness, descriptors, trace and features, from this loop's scorer and descriptor.

        Its keys are the generation's, drawn from the state's key as `ask`'s are.
        """
        keys = _generation_keys(state.key)
        fitness, trace, features = self.score(offspring, key=keys["score"])
        descriptors = self.describe(state.descriptor_state, trace, key=keys["describe"])
        return fitness, descriptors, trace, features

    def tell(
        self,
        state: QDState,
        offspring: Genotypes,
        fitness: Fitness,
        descriptors: Descriptors,
        *,
        trace: Trace | None = None,
    ) -> tuple[QDState, dict[str, Float[Array, ""]]]:
        """The state after ``offspring`` (from `ask`) were evaluated elsewhere, and the generation's metrics.

        Their ``fitness`` and ``descriptors`` are inserted and the emitter learns
        from them, as in `step`. ``trace`` is what the evaluation saw, for
        emitters that learn from it; without one the emitter is told the
        descriptors as `Measurements`. The descriptor must be fixed (see `start`).
        """
        self._refuse_learned_descriptor("tell")
        trace = Measurements(descriptors) if trace is None else trace
        return self._tell(state, offspring, fitness, descriptors, trace, {})

    def _refuse_learned_descriptor(self, method: str) -> None:
        if self.descriptor.learned:
            raise ValueError(
                f"{method} takes descriptors computed elsewhere, but the {type(self.descriptor).__name__} "
                "descriptor is learned: it describes from features only this loop's scorer gives; use step"
            )

    def _tell(
        self,
        state: QDState,
        offspring: Genotypes,
        fitness: Fitness,
        descriptors: Descriptors,
        trace: Trace,
        features: PyTree,
    ) -> tuple[QDState, dict[str, Float[Array, ""]]]:
        """Insert the evaluated offspring, update a learned descriptor, tell the emitter; the metrics."""
        keys = _generation_keys(state.key)
        update_key, tell_key = keys["update"], keys["tell"]
        archive, evaluation = self.insert(state.archive, offspring, fitness, descriptors, trace, features)
        descriptor_state = state.descriptor_state
        if self.descriptor.learned:
            descriptor_state, changed = self.descriptor.update(
                descriptor_state, archive, evaluation, generation=state.generation + 1, key=update_key
            )
            archive = jax.lax.cond(
                changed, lambda a, s: self.redescribe(a, s), lambda a, _: a, archive, descriptor_state
            )
        emitter_state = self.emitter.tell(state.emitter_state, archive, evaluation, key=tell_key)
        emitter_state = self.placement.spread(emitter_state)
        state = QDState(
            archive=archive,
            emitter_state=emitter_state,
            descriptor_state=descriptor_state,
            key=keys["next"],
            generation=state.generation + 1,
        )
        finite = jnp.isfinite(fitness) & jnp.all(jnp.isfinite(evaluation.descriptors), axis=1)
        rejected = jnp.sum(~finite).astype(jnp.float32)
        return state, archive.metrics(self.fitness_offset) | {"rejected": rejected}

    def score(self, genotypes: Genotypes, *, key: Key) -> tuple[Fitness, Trace, PyTree]:
        """Fitness, trace and the descriptor's ``features`` of ``genotypes``, one key per policy."""

        def share(genotypes: Genotypes, keys: Keys) -> tuple[Fitness, Trace, PyTree]:
            fitness, trace = self.scorer(genotypes, keys=keys)
            return fitness, trace, self.descriptor.features(trace)

        return self.placement.per_policy(share)(genotypes, policy_keys(key, population_size(genotypes)))

    def describe(self, descriptor_state: PyTree, trace: Trace, *, key: Key) -> Descriptors:
        """Descriptors of a scored batch's ``trace``, one key per policy."""

        def share(trace: Trace, keys: Keys, state: PyTree) -> Descriptors:
            return self.descriptor(state, trace, keys=keys)

        keys = policy_keys(key, trace.policies)
        return self.placement.per_policy(share, replicated=1)(trace, keys, descriptor_state)

    def insert(
        self,
        archive: Archive,
        genotypes: Genotypes,
        fitness: Fitness,
        descriptors: Descriptors,
        trace: Trace,
        features: PyTree,
    ) -> tuple[Archive, Evaluation]:
        """Insert scored and described ``genotypes`` with their ``features``; how they fared."""
        archive, status, improvement = archive.add(genotypes, fitness, descriptors, features)
        return archive, Evaluation(genotypes, fitness, descriptors, trace, status, improvement)

    def redescribe(self, archive: Archive, descriptor_state: PyTree) -> Archive:
        """``archive`` with every elite re-described from its stored features by ``descriptor_state``."""
        return archive.redescribe(self.descriptor.describe(descriptor_state, archive.extras))

    def run(
        self, state: QDState, generations: int
    ) -> tuple[QDState, dict[str, Float[Array, " generations"]]]:
        """``generations`` generations in one ``lax.scan``; metrics stacked per generation."""
        return jax.lax.scan(lambda s, _: self.step(s), state, length=generations)


def _initial_keys(key: Key) -> dict[str, Key]:
    """The keys `init` and `start` draw from theirs; ``next`` becomes the first generation's."""
    uses = ("next", "descriptor", "score", "describe", "emitter")
    return dict(zip(uses, jax.random.split(key, len(uses)), strict=True))


def _generation_keys(key: Key) -> dict[str, Key]:
    """The keys one generation draws from the state's ``key``: the same whoever asks (`ask`, `tell`)."""
    uses = ("next", "ask", "score", "describe", "update", "tell")
    return dict(zip(uses, jax.random.split(key, len(uses)), strict=True))


run_compiled = eqx.filter_jit(MAPElites.run, donate="all-except-first")
"""``MAPElites.run`` compiled once per number of generations.

The state passed in is donated (its buffers are reused for the result, so the
archive is updated in place): use the returned state, never the one passed in.
"""
