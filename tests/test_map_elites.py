"""The MAP-Elites loop: scanned generations, metrics, monotone progress, jit, plugged-in components."""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from qdframe import Emitter, Experiment, MAPElites
from qdframe.archives import NEW_NICHE
from qdframe.emitters import IsoLine
from qdframe.map_elites import run_compiled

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


class HalfNaN(eqx.Module):
    """A scorer whose every other fitness is NaN: those offspring must be counted, never inserted."""

    inner: eqx.Module

    def __call__(self, genotypes, *, key):
        fitness, rollout = self.inner(genotypes, key=key)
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


def test_an_emitter_defined_outside_qdframe_reads_the_status_of_its_offspring(assembly):
    emitter = NewNiches(IsoLine(batch_size=16))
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
