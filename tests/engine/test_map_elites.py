"""The MAP-Elites loop: scanned generations, metrics, monotone progress, jit, plugged-in components."""

from typing import ClassVar

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from qdframe import Emitter, Experiment, MAPElites
from qdframe.archives import NEW_NICHE
from qdframe.core.cvt import kmeans_centroids
from qdframe.core.spaces import Box
from qdframe.core.types import policy_keys, population_size
from qdframe.emitters import IsoLine
from qdframe.emitters.iso_line import IsoLineConfig
from qdframe.engine.assembly import features_example
from qdframe.engine.map_elites import run_compiled

from helpers import cvt_archive, defaults

EXPERIMENT = Experiment.model_validate(
    {
        "batch_size": 16,
        "env": {"name": "point-maze", "episode_length": 40},
        "descriptor": {"name": "last-position"},
        "archive": {"name": "cvt", "centroids": 64, "samples": 2000},
        "policy": {"name": "mlp", "hidden": [8]},
    }
)


@pytest.fixture(scope="module")
def assembly():
    return EXPERIMENT.build()


def copy(state):
    """A copy of ``state``: ``run_compiled`` donates (and so deletes) the state it is given."""
    return jax.tree.map(jnp.copy, state)


def test_generations_scan_with_metrics_for_each(assembly):
    state, metrics = run_compiled(assembly.algorithm, copy(assembly.state), 6)
    assert int(state.generation) == 6
    assert set(metrics) == {"max_fitness", "mean_fitness", "qd_score", "coverage", "rejected"}
    assert all(np.asarray(value).shape == (6,) for value in metrics.values())
    # An elitist archive never loses a niche nor its best score.
    assert np.all(np.diff(np.asarray(metrics["coverage"])) >= 0)
    assert np.all(np.diff(np.asarray(metrics["max_fitness"])) >= 0)
    assert np.all(np.diff(np.asarray(metrics["qd_score"])) >= 0)


@pytest.mark.slow
def test_chunks_continue_where_the_last_one_stopped(assembly):
    one_go, _ = run_compiled(assembly.algorithm, copy(assembly.state), 4)
    first, _ = run_compiled(assembly.algorithm, copy(assembly.state), 2)
    second, _ = run_compiled(assembly.algorithm, first, 2)
    np.testing.assert_array_equal(one_go.archive.fitness, second.archive.fitness)
    for a, b in zip(
        jax.tree.leaves(one_go.archive.genotypes), jax.tree.leaves(second.archive.genotypes), strict=True
    ):
        np.testing.assert_array_equal(a, b)


def test_a_generation_is_one_compiled_program_without_host_calls(assembly):
    text = (
        eqx.filter_jit(lambda algorithm, state: algorithm.step(state))
        .lower(assembly.algorithm, assembly.state)
        .as_text()
    )
    assert "while" in text  # the rollout's scan is inside the same program
    assert "callback" not in text  # and nothing in it calls back to Python
    assert "stablehlo.case" not in text  # a fixed descriptor traces no update nor re-description


class HalfNaN(eqx.Module):
    """A scorer whose every other fitness is NaN: those offspring must be counted, never inserted."""

    inner: eqx.Module

    def __call__(self, genotypes, *, keys):
        fitness, rollout = self.inner(genotypes, keys=keys)
        return fitness.at[::2].set(jnp.nan), rollout


def test_non_finite_fitness_is_counted_as_rejected_and_never_enters_the_archive(assembly):
    algorithm = eqx.tree_at(lambda a: a.scorer, assembly.algorithm, HalfNaN(assembly.algorithm.scorer))
    state, metrics = run_compiled(algorithm, copy(assembly.state), 3)
    np.testing.assert_array_equal(metrics["rejected"], [8.0, 8.0, 8.0])
    fitness = np.asarray(state.archive.fitness)
    assert not np.isnan(fitness).any()
    _, clean = run_compiled(assembly.algorithm, copy(assembly.state), 3)
    np.testing.assert_array_equal(clean["rejected"], [0.0, 0.0, 0.0])


class NewNiches(eqx.Module):
    """A plugin's emitter: iso-line offspring; its state counts the candidates that filled a new niche."""

    inner: IsoLine

    @property
    def batch_size(self) -> int:
        return self.inner.batch_size

    def init(self, archive, evaluation, *, key):
        return jnp.sum(evaluation.status == NEW_NICHE)

    def ask(self, state, archive, *, key):
        return self.inner.ask(None, archive, key=key)

    def tell(self, state, archive, evaluation, *, key):
        return state + jnp.sum(evaluation.status == NEW_NICHE)


@pytest.mark.slow
def test_an_emitter_defined_outside_qdframe_reads_the_status_of_its_offspring(assembly):
    emitter = NewNiches(IsoLine(batch_size=16, **defaults(IsoLineConfig, "iso_sigma", "line_sigma")))
    assert isinstance(emitter, Emitter)
    algorithm = eqx.tree_at(lambda a: a.emitter, assembly.algorithm, emitter)
    state = eqx.filter_jit(MAPElites.init)(
        algorithm, empty_like(assembly.state.archive), initial_population(assembly), key=jax.random.key(1)
    )
    state, _ = run_compiled(algorithm, state, 4)
    # A niche, once filled, stays filled: every filled niche was one new-niche status.
    assert int(state.emitter_state) == int(jnp.sum(state.archive.filled)) > 0


def empty_like(archive):
    return eqx.tree_at(lambda a: a.fitness, archive, jnp.full_like(archive.fitness, -jnp.inf))


def initial_population(assembly):
    """16 fresh random policies."""
    make_policy = EXPERIMENT.policy.build(assembly.env)
    return eqx.filter_vmap(make_policy)(jax.random.split(jax.random.key(2), 16))


class Recentred(eqx.Module):
    """A learned descriptor: final positions minus a learned centre, times ``20 (1 - generation / 100)``.

    ``init`` learns the centre from the initial population's features. ``update``
    moves it to the elites' mean at generation ``at`` only, the one change it
    reports; the shrink changes every generation unreported, so that a
    re-description at any other generation would show in the archive.
    """

    at: int = eqx.field(static=True)
    space: Box
    learned: ClassVar[bool] = True

    @property
    def size(self) -> int:
        return 2

    def features(self, rollout):
        final = rollout.per_policy(rollout.at_last_valid_step(rollout.extras["position"]))
        return {"final": final}

    def init(self, features, *, key):
        return {"centre": jnp.mean(features["final"], axis=0), "generation": jnp.zeros(())}

    def describe(self, state, features):
        return 20.0 * (features["final"] - state["centre"][None, :]) * (1.0 - state["generation"] / 100.0)

    def __call__(self, state, rollout, *, keys):
        return self.describe(state, self.features(rollout))

    def update(self, state, archive, evaluation, *, generation, key):
        changed = generation == self.at
        generation = generation.astype(jnp.float32)
        weight = archive.filled.astype(jnp.float32)[:, None]
        mean = jnp.sum(archive.extras["final"] * weight, axis=0) / jnp.sum(weight)
        return {"centre": jnp.where(changed, mean, state["centre"]), "generation": generation}, changed


@pytest.mark.slow
def test_a_learned_descriptor_describes_the_initial_population_trained_and_redescribes_only_when_changed(
    assembly,
):
    descriptor = Recentred(at=3, space=Box(-2.0 * jnp.ones(2), 2.0 * jnp.ones(2)))
    algorithm = eqx.tree_at(lambda a: a.descriptor, assembly.algorithm, descriptor)
    population = initial_population(assembly)
    extras = features_example(algorithm.scorer, descriptor, population)
    assert extras == {"final": jax.ShapeDtypeStruct((2,), jnp.float32)}
    assert features_example(algorithm.scorer, assembly.algorithm.descriptor, population) == {}
    lower, upper = descriptor.space.lower, descriptor.space.upper
    centroids = kmeans_centroids(64, lower, upper, key=jax.random.key(3), samples=2000)
    genotype = jax.tree.map(lambda leaf: leaf[0], population)
    state = eqx.filter_jit(MAPElites.init)(
        algorithm, cvt_archive(centroids, genotype, extras), population, key=jax.random.key(1)
    )
    # The initial population is described by the state trained on it, not by an untrained one.
    final = descriptor.features(
        algorithm.scorer(population, keys=policy_keys(jax.random.key(0), population_size(population)))[1]
    )["final"]
    np.testing.assert_allclose(state.descriptor_state["centre"], jnp.mean(final, axis=0), rtol=1e-6)
    assert float(jnp.max(jnp.abs(state.descriptor_state["centre"]))) > 1e-3
    archive = state.archive
    trained = descriptor.describe(state.descriptor_state, archive.extras)
    np.testing.assert_allclose(archive.descriptors[archive.filled], trained[archive.filled])

    step = eqx.filter_jit(MAPElites.step)
    assert "stablehlo.case" in step.lower(algorithm, state).as_text()
    kept_total = 0  # elites that stayed through a generation without a re-description
    for generation in range(1, 6):
        before = state.archive
        state, _ = step(algorithm, state)
        archive = state.archive
        redescribed = descriptor.describe(state.descriptor_state, archive.extras)
        if generation == descriptor.at:
            # Every elite, old or new, is described by the changed state ...
            filled = np.asarray(archive.filled)
            np.testing.assert_allclose(archive.descriptors[filled], redescribed[filled], rtol=1e-6)
            # ... which describes the elites from before otherwise than they were.
            old = np.asarray(before.filled)
            again = descriptor.describe(state.descriptor_state, before.extras)
            assert not np.allclose(before.descriptors[old], again[old])
        else:
            # Elites that stayed keep their descriptors, although the state moved on.
            kept = np.asarray(before.filled & (archive.fitness == before.fitness))
            kept_total += int(kept.sum())
            np.testing.assert_array_equal(archive.descriptors[kept], before.descriptors[kept])
            if kept.any():
                assert not np.allclose(archive.descriptors[kept], redescribed[kept])
    assert kept_total > 0
    state, _ = run_compiled(algorithm, state, 2)  # the conditional re-description also scans
    assert int(state.generation) == 7
