"""The CMA-ES emitter (CMA-ME, CMA-MAE): sampling, evosax's weights, ranking, selection, restarts."""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from evosax.algorithms import CMA_ES
from jax.flatten_util import ravel_pytree

from qdframe.archives.grid import GridArchive
from qdframe.core.registry import lookup
from qdframe.core.types import Evaluation, Measurements
from qdframe.emitters.cma_es import (
    CMAES,
    CMAESConfig,
    CMAESState,
    cma_es_params,
    decomposition_period,
    evosax_numerics,
    ranking_order,
    recombination_weights,
)
from qdframe.emitters.iso_line import IsoLine, IsoLineConfig
from qdframe.emitters.mixture import Mixture
from qdframe.policies.mlp import MLPConfig, MLPPolicy

from helpers import ARENA, defaults

OPTIONS = ("instances", "sigma0", "ranking", "selection", "restart")


def emitter(batch_size: int, **changes) -> CMAES:
    """A `CMAES` with the ``cma-es`` config's defaults but ``changes``."""
    return CMAES(batch_size=batch_size, **defaults(CMAESConfig, *OPTIONS, **changes))


def archive_with(elites) -> GridArchive:
    """A 1-d grid archive holding ``elites`` (rows of a flat genotype, or a batched pytree), fitness 0."""
    count = jax.tree.leaves(elites)[0].shape[0]
    archive = GridArchive(jnp.zeros(1), jnp.ones(1), (count,), jax.tree.map(lambda leaf: leaf[0], elites))
    cells = jnp.asarray((np.arange(count, dtype=np.float32)[:, None] + 0.5) / count)
    archive, _, _ = archive.add(elites, jnp.zeros(count), cells)
    return archive


def evaluation(genotypes, fitness, status, improvement) -> Evaluation:
    """An `Evaluation` of ``genotypes`` with the given fitness, status and improvement (descriptors 0)."""
    fitness = jnp.asarray(fitness, jnp.float32)
    batch = fitness.shape[0]
    return Evaluation(
        genotypes=genotypes,
        fitness=fitness,
        descriptors=jnp.zeros((batch, 1)),
        trace=Measurements(jnp.zeros((batch, 1))),
        status=jnp.asarray(status, jnp.int32),
        improvement=jnp.asarray(improvement, jnp.float32),
    )


init = eqx.filter_jit(lambda em, archive, ev, key: em.init(archive, ev, key=key))
ask = eqx.filter_jit(lambda em, state, archive, key: em.ask(state, archive, key=key))
tell = eqx.filter_jit(lambda em, state, archive, ev, key: em.tell(state, archive, ev, key=key))

ELITES = np.array([[1.0, 2.0, 3.0], [-1.0, 0.0, 5.0], [4.0, 4.0, -4.0]], np.float32)


def initial(elites) -> Evaluation:
    """The initial population's `Evaluation`: ``elites``, all new (the emitter does not read it)."""
    count = jax.tree.leaves(elites)[0].shape[0]
    return evaluation(elites, np.zeros(count), np.full(count, 2), np.zeros(count))


def started(em, elites=ELITES) -> tuple[GridArchive, CMAESState]:
    """An archive of ``elites`` and ``em``'s state started from it."""
    archive = archive_with(jnp.asarray(elites))
    return archive, init(em, archive, initial(jnp.asarray(elites)), jax.random.key(0))


def test_offspring_come_instance_after_instance():
    em = emitter(12, instances=3)
    archive, state = started(em)
    assert em.population == 4 and state.mean.shape == (3, 3) and state.C.shape == (3, 3, 3)
    np.testing.assert_array_equal(state.std, 0.5)
    assert all(any(np.array_equal(row, elite) for elite in ELITES) for row in np.asarray(state.mean))
    means = jnp.asarray([[100.0, 0.0, 0.0], [0.0, 100.0, 0.0], [0.0, 0.0, 100.0]])
    state = eqx.tree_at(lambda s: (s.mean, s.std), state, (means, jnp.full(3, 1e-3)))
    offspring = np.asarray(ask(em, state, archive, jax.random.key(1)))
    assert offspring.shape == (12, 3)
    np.testing.assert_allclose(offspring, np.repeat(np.asarray(means), 4, axis=0), atol=0.01)
    assert len({tuple(row) for row in offspring}) == 12


def test_instances_must_divide_the_batch_size():
    env = lookup("envs", "point-maze")().build()
    assert isinstance(CMAESConfig(instances=4).build(env, ARENA, 12), CMAES)
    with pytest.raises(ValueError, match=r"instances \(15\) must divide the batch_size \(20\)"):
        CMAESConfig().build(env, ARENA, 20)
    with pytest.raises(ValueError, match="fewer than 2 offspring"):
        emitter(3, instances=3)


@pytest.mark.parametrize(("population", "dim"), [(6, 3), (10, 10), (36, 100)])
def test_weights_for_half_the_offspring_are_evosaxs_defaults_without_negative_weights(population, dim):
    strategy = CMA_ES(population_size=population, solution=jnp.zeros(dim))
    strategy.use_negative_weights = False
    with evosax_numerics():
        expected = strategy.default_params
    ours = cma_es_params(jnp.asarray(population // 2), population, dim, 0.5)
    np.testing.assert_allclose(ours.weights, np.maximum(expected.weights, 0.0), rtol=1e-5, atol=1e-7)
    for name in ("mu_eff", "c_c", "c_1", "c_mu", "c_std", "d_std", "chi_n"):
        np.testing.assert_allclose(getattr(ours, name), getattr(expected, name), rtol=1e-5, err_msg=name)


def test_weights_for_any_parent_count_are_pyribs():
    for parents in (1, 2, 5, 17):
        k = np.arange(20)
        raw = np.where(k < parents, np.log(parents + 0.5) - np.log(k + 1.0), 0.0)
        np.testing.assert_allclose(
            recombination_weights(jnp.asarray(parents), 20), raw / raw.sum(), rtol=1e-5
        )
    np.testing.assert_array_equal(recombination_weights(jnp.asarray(0), 5), 0.0)


STATUS = [0, 2, 1, 2, 0, 1]
IMPROVEMENT = [5.0, 1.0, 3.0, 2.0, -1.0, 0.5]


def test_two_stage_improvement_ranks_by_status_then_improvement():
    status, improvement = jnp.asarray(STATUS), jnp.asarray(IMPROVEMENT)
    finite = jnp.zeros(6)
    order = ranking_order(status, improvement, finite, "two-stage-improvement")
    np.testing.assert_array_equal(order, [3, 1, 2, 5, 0, 4])
    np.testing.assert_array_equal(
        ranking_order(status, improvement, finite, "improvement"), [0, 2, 3, 1, 5, 4]
    )
    # An offspring whose fitness is not finite comes last, whatever the archive said of it.
    nan_first = jnp.asarray([jnp.nan, 0.0, 0.0, 0.0, 0.0, 0.0])
    np.testing.assert_array_equal(
        ranking_order(status, improvement, nan_first, "improvement"), [2, 3, 1, 5, 4, 0]
    )


@pytest.mark.parametrize(
    ("ranking", "selection", "parents"),
    [
        ("two-stage-improvement", "mu", [3, 1, 2]),
        ("improvement", "mu", [0, 2, 3]),
        ("two-stage-improvement", "filter", [3, 1, 2, 5]),
        # As many parents as were admitted, the best ranked (pyribs): here not only admitted ones.
        ("improvement", "filter", [0, 2, 3, 1]),
    ],
)
def test_the_new_mean_recombines_the_ranked_parents(ranking, selection, parents):
    """``mu``: the best half; ``filter``: as many as were admitted, best ranked first (c_mean is 1)."""
    em = emitter(6, instances=1, ranking=ranking, selection=selection, restart="basic")
    archive, state = started(em)
    offspring = ask(em, state, archive, jax.random.key(1))
    told = tell(
        em, state, archive, evaluation(offspring, np.zeros(6), STATUS, IMPROVEMENT), jax.random.key(2)
    )
    weights = recombination_weights(jnp.asarray(len(parents)), 6)[: len(parents)]
    expected = np.asarray(weights) @ np.asarray(offspring)[parents]
    np.testing.assert_allclose(told.mean[0], expected, rtol=1e-5, atol=1e-5)
    assert int(told.restarts[0]) == 0 and int(told.generation[0]) == 1


def test_filter_without_admitted_offspring_leaves_the_distribution_unchanged():
    em = emitter(12, instances=2, selection="filter", restart="basic")
    archive, state = started(em)
    offspring = ask(em, state, archive, jax.random.key(1))
    ev = evaluation(offspring, np.zeros(12), np.zeros(12), np.linspace(-1.0, 1.0, 12))
    told = tell(em, state, archive, ev, jax.random.key(2))
    for name in ("mean", "std", "C", "p_std", "p_c", "generation", "restarts"):
        np.testing.assert_array_equal(getattr(told, name), getattr(state, name), err_msg=name)


def test_flat_ranking_values_restart_an_instance_at_an_elite_with_sigma0():
    em = emitter(12, instances=2, ranking="improvement", selection="mu", restart="basic")
    archive, state = started(em)
    moved = eqx.tree_at(lambda s: (s.mean, s.std, s.C), state, (state.mean + 7.0, state.std * 3, state.C * 2))
    offspring = ask(em, moved, archive, jax.random.key(1))
    # Instance 0's improvements are all equal (CMA-ES's flat-fitness test), instance 1's are not.
    improvement = np.concatenate([np.full(6, 0.25), np.linspace(0.0, 1.0, 6)])
    told = tell(
        em, moved, archive, evaluation(offspring, np.zeros(12), np.ones(12), improvement), jax.random.key(2)
    )
    np.testing.assert_array_equal(told.restarts, [1, 0])
    assert any(np.array_equal(told.mean[0], elite) for elite in ELITES)
    assert float(told.std[0]) == 0.5 and float(told.std[1]) != 0.5
    np.testing.assert_array_equal(told.C[0], np.eye(3))
    np.testing.assert_array_equal(told.p_c[0], 0.0)
    assert int(told.generation[0]) == 0 and int(told.generation[1]) == 1


def test_no_improvement_restarts_an_instance_none_of_whose_offspring_was_admitted():
    status = np.concatenate([np.zeros(6), [1, 0, 2, 0, 0, 0]])
    improvement = np.linspace(-1.0, 1.0, 12)
    restarts = {}
    for rule in ("no-improvement", "basic"):
        em = emitter(12, instances=2, restart=rule)
        archive, state = started(em)
        offspring = ask(em, state, archive, jax.random.key(1))
        told = tell(
            em, state, archive, evaluation(offspring, np.zeros(12), status, improvement), jax.random.key(2)
        )
        restarts[rule] = np.asarray(told.restarts).tolist()
        if rule == "no-improvement":
            assert any(np.array_equal(told.mean[0], elite) for elite in ELITES)
            assert float(told.std[0]) == 0.5
    assert restarts == {"no-improvement": [1, 0], "basic": [0, 0]}


def test_a_nan_fitness_offspring_does_not_reach_the_state():
    """A failed offspring (status 0, improvement 0, here a non-finite genotype too) is never a parent."""
    em = emitter(6, instances=1, ranking="improvement", selection="mu", restart="basic")
    archive, state = started(em)
    offspring = ask(em, state, archive, jax.random.key(1))
    offspring = offspring.at[0].set(jnp.nan)
    fitness = np.array([np.nan, -1.0, -2.0, -3.0, -4.0, -5.0])
    improvement = np.array([0.0, -1.0, -2.0, -3.0, -4.0, -5.0])  # the archive's 0 would rank it first
    told = tell(
        em, state, archive, evaluation(offspring, fitness, np.zeros(6), improvement), jax.random.key(2)
    )
    for name, value in vars(told).items():
        assert np.all(np.isfinite(value)), name
    weights = np.asarray(recombination_weights(jnp.asarray(3), 6)[:3])
    np.testing.assert_allclose(told.mean[0], weights @ np.asarray(offspring)[1:4], rtol=1e-5, atol=1e-5)
    assert int(told.restarts[0]) == 0


def sphere_run(em: CMAES, archive: GridArchive, state: CMAESState, generations: int):
    """``generations`` of ``em`` told improvement (and fitness) ``-|x|^2``; the mean's norm after each."""

    def generation(state, key):
        ask_key, tell_key = jax.random.split(key)
        offspring = em.ask(state, archive, key=ask_key)
        value = -jnp.sum(jnp.square(offspring), axis=1)
        batch = value.shape[0]
        ev = Evaluation(
            offspring,
            value,
            jnp.zeros((batch, 1)),
            Measurements(jnp.zeros((batch, 1))),
            jnp.ones(batch, jnp.int32),
            value,
        )
        state = em.tell(state, archive, ev, key=tell_key)
        return state, (jnp.linalg.norm(state.mean[0]), state.restarts[0])

    return jax.lax.scan(generation, state, jax.random.split(jax.random.key(3), generations))


@pytest.mark.slow
def test_one_instance_finds_the_optimum_of_a_10d_sphere():
    em = emitter(10, instances=1, ranking="improvement", selection="mu", restart="basic")
    archive, state = started(em, np.full((1, 10), 3.0, np.float32))
    _, (norms, restarts) = eqx.filter_jit(sphere_run)(em, archive, state, 300)
    norms = np.asarray(norms)
    assert norms[0] > 5.0
    reached = np.flatnonzero(norms < 1e-3)
    assert reached.size and reached[0] < 300, norms[::25]
    assert int(restarts[reached[0]]) == 0


@pytest.mark.slow
def test_it_runs_inside_a_mixture_beside_iso_line():
    cma = emitter(6, instances=2)
    iso = IsoLine(batch_size=4, **defaults(IsoLineConfig, "iso_sigma", "line_sigma"))
    mixture = Mixture((cma, iso))
    archive, state = started(mixture)
    offspring = ask(mixture, state, archive, jax.random.key(1))
    assert offspring.shape == (10, 3)
    cells = jnp.linspace(0.0, 1.0, 10)[:, None]
    fitness = -jnp.sum(jnp.square(offspring), axis=1)
    archive, status, improvement = archive.add(offspring, fitness, cells)
    state = tell(
        mixture, state, archive, evaluation(offspring, fitness, status, improvement), jax.random.key(2)
    )
    assert state[1] is None and state[0].mean.shape == (2, 3)
    assert np.all(np.isfinite(state[0].mean))


@pytest.mark.slow
def test_an_mlp_policy_genotype_round_trips():
    options = defaults(MLPConfig, "activation", "init")
    policies = eqx.filter_vmap(lambda k: MLPPolicy(3, 2, (4,), **options, key=k))(
        jax.random.split(jax.random.key(1), 2)
    )
    em = emitter(4, instances=2, sigma0=0.1)
    archive = archive_with(policies)
    state = init(em, archive, initial(policies), jax.random.key(0))
    dim = sum(leaf[0].size for leaf in jax.tree.leaves(policies))
    assert state.mean.shape == (2, dim)
    # With no spread, offspring are their instance's mean, an elite, rebuilt as a policy.
    still = eqx.tree_at(lambda s: s.std, state, jnp.zeros(2))
    offspring = ask(em, still, archive, jax.random.key(1))
    assert jax.tree.structure(offspring) == jax.tree.structure(policies)
    for made, elite in zip(jax.tree.leaves(offspring), jax.tree.leaves(policies), strict=True):
        assert made.shape == (4, *elite.shape[1:])
    flat = flat_elites(policies)
    chosen = [int(np.flatnonzero(np.all(flat == np.asarray(mean)[None], axis=1))[0]) for mean in state.mean]
    for made, elite in zip(jax.tree.leaves(offspring), jax.tree.leaves(policies), strict=True):
        np.testing.assert_array_equal(made, np.repeat(np.asarray(elite)[chosen], 2, axis=0))
    offspring = ask(em, state, archive, jax.random.key(2))
    ev = evaluation(offspring, np.zeros(4), [1, 0, 2, 1], [0.5, -1.0, 2.0, 0.1])
    told = tell(em, state, archive, ev, jax.random.key(3))
    assert np.all(np.isfinite(told.mean)) and not np.array_equal(told.mean, state.mean)


def flat_elites(genotypes) -> np.ndarray:
    """Each genotype of a batch flattened as the emitter flattens it."""
    return np.asarray(jax.vmap(lambda genotype: ravel_pytree(genotype)[0])(genotypes))


def test_the_covariance_is_decomposed_lazily_on_pyribs_schedule():
    """36 offspring in 100 dimensions: pyribs decomposes every third generation, and so does the emitter."""
    assert decomposition_period(36, 100) == 3
    em = emitter(6, instances=1, selection="mu", restart="basic")
    period = decomposition_period(6, 3)
    assert period == 2
    archive, state = started(em, ELITES[:1])
    decomposed = []
    for generation in range(2 * period):
        offspring = ask(em, state, archive, jax.random.key(generation))
        fitness = -jnp.sum(offspring**2, axis=1)
        told = tell(
            em, state, archive, evaluation(offspring, fitness, np.ones(6), fitness), jax.random.key(9)
        )
        decomposed.append(not np.array_equal(told.B, state.B))
        assert not np.array_equal(told.C, state.C)  # C itself is updated on every tell
        state = told
    assert decomposed == [(g + 1) % period == 0 for g in range(2 * period)]
