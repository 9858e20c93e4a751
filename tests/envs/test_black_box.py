"""Black-box tasks (sphere, Rastrigin, the planar arm), their components, and the threshold archive."""

import math

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from pydantic import ValidationError

from qdframe import Experiment
from qdframe.archives import IMPROVED, NEW_NICHE, NOT_ADDED, GridArchive, ThresholdArchive
from qdframe.core.types import Measurements
from qdframe.engine.assembly import build_parts
from qdframe.envs.arm import PlanarArm
from qdframe.envs.linear_projection import LinearProjection

from tiny import TINY_BLACK_BOX

GENOTYPE = jnp.zeros(3)
TASK = TINY_BLACK_BOX | {"env": {"name": "sphere", "dimension": 6}, "batch_size": 16}


@pytest.mark.parametrize("function", ["sphere", "rastrigin"])
def test_linear_projection_scores_100_at_the_optimum_and_0_at_the_corner(function):
    task = LinearProjection(function, 10)
    solutions = jnp.stack([jnp.full(10, 2.048), jnp.full(10, -5.12)])
    fitness, measures = task.evaluate(solutions)
    np.testing.assert_allclose(fitness, [100.0, 0.0], atol=1e-4)
    np.testing.assert_allclose(measures, [[5 * 2.048, 5 * 2.048], [-25.6, -25.6]], rtol=1e-6)
    assert task.measure_bounds == ((-25.6, -25.6), (25.6, 25.6))


def test_rastrigin_has_a_local_optimum_a_lattice_step_from_the_global_one():
    task = LinearProjection("rastrigin", 2)
    shifts = jnp.array([[0.0, 0.0], [0.5, 0.0], [1.0, 0.0]]) + 2.048
    fitness = np.asarray(task.evaluate(shifts)[0])
    assert fitness[0] > fitness[2] > fitness[1]  # one step away is better than half a step


def test_measures_fold_coordinates_outside_the_box_back_into_it():
    task = LinearProjection("sphere", 4)
    _, measures = task.evaluate(jnp.array([[10.24, 0.0, -20.48, 1.0]]))
    np.testing.assert_allclose(measures, [[0.5, -0.25 + 1.0]], rtol=1e-6)  # 5.12 / x beyond the bound


def test_the_arm_reaches_out_straight_with_zero_angles_and_curls_with_equal_ones():
    arm = PlanarArm(4)
    fitness, hand = arm.evaluate(jnp.array([[0.0] * 4, [math.pi / 2] * 4, [0.0, 0.0, math.pi, 0.0]]))
    np.testing.assert_allclose(hand, [[1.0, 0.0], [0.0, 0.0], [0.0, 0.0]], atol=1e-6)
    np.testing.assert_allclose(fitness, [0.0, 0.0, -np.var([0, 0, math.pi, 0])], rtol=1e-6)
    # the most spread angles, half at pi and half at -pi, score the offset: the lowest fitness
    spread = arm.evaluate(jnp.array([[math.pi, -math.pi] * 2]))[0]
    np.testing.assert_allclose(spread, arm.facts.fitness_offset, rtol=1e-6)


def test_a_black_box_run_needs_black_box_components_and_the_error_names_them():
    refused = "scorer: rollout does not work with black-box tasks.*use one of: function"
    with pytest.raises(ValidationError, match=refused):
        Experiment.model_validate({k: v for k, v in TASK.items() if k != "scorer"})
    with pytest.raises(ValidationError, match="descriptor: occupancy .* use one of: measures"):
        Experiment.model_validate(TASK | {"descriptor": {"name": "occupancy"}})
    with pytest.raises(ValidationError, match="emitter: td3 .*use one of: .*iso-line"):
        Experiment.model_validate(TASK | {"emitter": {"name": "td3"}})
    with pytest.raises(ValidationError, match="descriptor: measures does not work with episodic tasks"):
        Experiment.model_validate({"descriptor": {"name": "measures"}})
    Experiment.model_validate(TASK)


def test_vector_solutions_start_at_the_centre_or_uniform_in_the_box():
    centre = build_parts(Experiment.model_validate(TASK | {"policy": {"name": "vector", "init": "centre"}}))
    np.testing.assert_array_equal(centre.population, np.zeros((16, 6)))
    uniform = np.asarray(build_parts(Experiment.model_validate(TASK)).population)
    assert uniform.shape == (16, 6) and np.all(np.abs(uniform) <= 5.12) and np.unique(uniform).size == 96


def test_the_function_scorer_reports_measurements_that_the_descriptor_returns():
    parts = build_parts(Experiment.model_validate(TASK))
    solutions = jnp.asarray(parts.population)
    fitness, trace = parts.algorithm.scorer(solutions, keys=jax.random.split(jax.random.key(0), 16))
    assert isinstance(trace, Measurements)
    expected = parts.env.evaluate(solutions)
    np.testing.assert_array_equal(fitness, expected[0])
    descriptors = parts.algorithm.descriptor(None, trace, keys=jax.random.split(jax.random.key(1), 16))
    np.testing.assert_array_equal(descriptors, expected[1])


@pytest.mark.slow
def test_step_is_ask_evaluate_tell_and_tell_refuses_a_learned_descriptor():
    assembly = Experiment.model_validate(TASK | {"emitter": {"name": "iso-line"}}).build()
    qd, state = assembly.algorithm, assembly.state
    stepped, metrics = eqx.filter_jit(qd.step)(state)
    offspring = qd.ask(state)
    fitness, descriptors, _, _ = qd.evaluate(state, offspring)
    told, told_metrics = qd.tell(state, offspring, fitness, descriptors)
    for a, b in zip(jax.tree.leaves((stepped, metrics)), jax.tree.leaves((told, told_metrics)), strict=True):
        if jnp.issubdtype(a.dtype, jax.dtypes.prng_key):
            a, b = jax.random.key_data(a), jax.random.key_data(b)
        np.testing.assert_allclose(a, b, rtol=1e-6)
    learned = Experiment.model_validate(
        {"descriptor": {"name": "autoencoder"}, "archive": {"name": "unstructured"}}
    )
    loop = eqx.tree_at(lambda q: q.descriptor, qd, build_parts(learned).algorithm.descriptor)
    with pytest.raises(ValueError, match="learned"):
        loop.tell(state, offspring, fitness, descriptors)


def grid() -> GridArchive:
    return GridArchive(jnp.zeros(1), jnp.ones(1), (4,), GENOTYPE)


@eqx.filter_jit
def offer(archive, descriptors, fitness):
    genotypes = jnp.broadcast_to(fitness[:, None], (fitness.shape[0], 3))
    return archive.add(genotypes, fitness, descriptors[:, None])


def test_thresholds_follow_the_batch_rule_and_status_is_against_them():
    archive = ThresholdArchive(grid(), learning_rate=0.5, threshold_min=0.0)
    # niche 0: two candidates over threshold_min; niche 1: one under it; niche 2: a NaN
    archive, status, improvement = offer(
        archive, jnp.array([0.1, 0.2, 0.3, 0.6]), jnp.array([4.0, 8.0, -1.0, jnp.nan])
    )
    np.testing.assert_array_equal(status, [NEW_NICHE, NEW_NICHE, NOT_ADDED, NOT_ADDED])
    np.testing.assert_allclose(improvement, [4.0, 8.0, -1.0, 0.0])
    kept = 0.5**2
    np.testing.assert_allclose(archive.thresholds[0], kept * 0.0 + (1 - kept) * 6.0)  # mean 6, two candidates
    assert archive.thresholds[1] == -jnp.inf and archive.thresholds[2] == -jnp.inf
    # the result archive keeps the best of every finite candidate, under threshold_min too
    np.testing.assert_allclose(archive.fitness, [8.0, -1.0, -np.inf, -np.inf])
    # 5 beats the threshold 4.5 but not the elite 8: admitted (improved), the best elite stays
    archive, status, improvement = offer(archive, jnp.array([0.1, 0.15]), jnp.array([5.0, 4.0]))
    np.testing.assert_array_equal(status, [IMPROVED, NOT_ADDED])
    np.testing.assert_allclose(improvement, [0.5, -0.5])
    np.testing.assert_allclose(archive.thresholds[0], 0.5 * 4.5 + 0.5 * 5.0)
    np.testing.assert_allclose(archive.fitness[0], 8.0)


fitness_values = st.one_of(st.floats(-50, 50, width=32, allow_subnormal=False), st.just(float("nan")))


@settings(max_examples=40, deadline=None)
@given(
    first=arrays(np.float32, (6,), elements=fitness_values),
    second=arrays(np.float32, (6,), elements=fitness_values),
    cells=arrays(np.int32, (12,), elements=st.integers(0, 3)),
)
def test_at_learning_rate_1_the_threshold_archive_keeps_the_plain_ones_elites(first, second, cells):
    """With ``learning_rate`` 1 and ``threshold_min`` -inf: the grid's elites and improvements.

    Its status counts every candidate that beats its niche's threshold before the batch
    (pyribs' rule), not only the one that wins the niche (the plain archive's).
    """
    descriptors = (cells.astype(np.float32) + 0.5) / 4
    plain, thresholded = grid(), ThresholdArchive(grid(), learning_rate=1.0, threshold_min=-math.inf)
    for part, fitness in ((slice(0, 6), first), (slice(6, 12), second)):
        batch = jnp.asarray(descriptors[part]), jnp.asarray(fitness)
        elite_before = np.asarray(plain.fitness)[cells[part]]
        plain, status, improvement = offer(plain, *batch)
        thresholded, t_status, t_improvement = offer(thresholded, *batch)
        np.testing.assert_array_equal(improvement, t_improvement)
        status, t_status = np.asarray(status), np.asarray(t_status)
        np.testing.assert_array_equal(t_status > 0, np.isfinite(fitness) & (fitness > elite_before))
        np.testing.assert_array_equal(t_status[status > 0], status[status > 0])  # the winners agree
        np.testing.assert_array_equal(plain.fitness, thresholded.fitness)
        np.testing.assert_array_equal(plain.fitness, thresholded.thresholds)


def test_a_threshold_archive_refuses_annealing_from_minus_infinity_and_a_learned_descriptor():
    with pytest.raises(ValidationError, match="threshold_min must be finite"):
        Experiment.model_validate(TASK | {"archive": {"name": "threshold", "threshold_min": "-inf"}})
    with pytest.raises(ValueError, match="archive: .*learned"):
        Experiment.model_validate(
            {"descriptor": {"name": "autoencoder"}, "archive": {"name": "threshold"}, "batch_size": 8}
        ).build()
