"""Archive insertion invariants (hypothesis), grid indexing and metrics."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from qdframe.archives import IMPROVED, NEW_NICHE, NOT_ADDED, CVTArchive, GridArchive

CENTROIDS = jnp.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0], [1.0, 1.0], [0.5, 0.5]])
GENOTYPE = {"w": jnp.zeros(3)}


def empty() -> CVTArchive:
    return CVTArchive(CENTROIDS, GENOTYPE)


fitness_values = st.one_of(
    st.floats(-100, 100, width=32, allow_subnormal=False),
    st.just(float("nan")),
    st.just(float("inf")),
    st.just(float("-inf")),
)


def batches(size):
    return st.tuples(
        arrays(np.float32, (size, 2), elements=st.floats(-0.5, 1.5, width=32, allow_subnormal=False)),
        arrays(np.float32, (size,), elements=fitness_values),
    )


def add(archive, descriptors, fitness):
    genotypes = {"w": jnp.asarray(fitness)[:, None] * jnp.ones((1, 3))}
    return archive.add(genotypes, jnp.asarray(descriptors), jnp.asarray(fitness))


def nearest(descriptors):
    return np.argmin(((descriptors[:, None] - np.asarray(CENTROIDS)[None]) ** 2).sum(-1), axis=1)


@settings(max_examples=60, deadline=None)
@given(first=batches(6), second=batches(9))
def test_each_niche_keeps_its_best_finite_candidate_and_never_gets_worse(first, second):
    archive = empty()
    history = []
    for descriptors, fitness in (first, second):
        archive, status = add(archive, descriptors, fitness)
        history.append((descriptors, fitness, np.asarray(status)))
        stored = np.asarray(archive.fitness)
        assert not np.isnan(stored).any() and not np.isposinf(stored).any()
    all_descriptors = np.concatenate([d for d, _, _ in history])
    all_fitness = np.concatenate([f for _, f, _ in history])
    finite = np.isfinite(all_fitness)
    niche = nearest(all_descriptors)
    for cell in range(len(CENTROIDS)):
        candidates = all_fitness[finite & (niche == cell)]
        expected = candidates.max() if candidates.size else -np.inf
        assert archive.fitness[cell] == expected
        if candidates.size:
            # The stored genotype and descriptor belong to the stored fitness.
            np.testing.assert_allclose(archive.genotypes["w"][cell], expected)
            assert nearest(np.asarray(archive.descriptors[cell : cell + 1]))[0] == cell


@settings(max_examples=40, deadline=None)
@given(batch=batches(8))
def test_non_finite_candidates_are_never_admitted(batch):
    descriptors, fitness = batch
    _, status = add(empty(), descriptors, fitness)
    status = np.asarray(status)
    assert (status[~np.isfinite(fitness)] == NOT_ADDED).all()
    nan_descriptors = descriptors.copy()
    nan_descriptors[:, 0] = np.nan
    archive, status = add(empty(), nan_descriptors, np.nan_to_num(fitness, posinf=0, neginf=0))
    assert (np.asarray(status) == NOT_ADDED).all() and not archive.filled.any()


@settings(max_examples=40, deadline=None)
@given(batch=batches(10), seed=st.integers(0, 2**16))
def test_insertion_does_not_depend_on_candidate_order(batch, seed):
    descriptors, fitness = batch
    order = np.random.default_rng(seed).permutation(len(fitness))
    one, _ = add(empty(), descriptors, fitness)
    other, _ = add(empty(), descriptors[order], fitness[order])
    np.testing.assert_array_equal(one.fitness, other.fitness)
    np.testing.assert_array_equal(one.genotypes["w"], other.genotypes["w"])


def test_status_reports_new_improved_and_rejected():
    archive, status = add(empty(), np.array([[0.0, 0.0], [1.0, 1.0]]), np.array([1.0, 2.0]))
    np.testing.assert_array_equal(status, [NEW_NICHE, NEW_NICHE])
    batch = np.array([[0.0, 0.0], [0.05, 0.0], [1.0, 1.0], [0.0, 0.05]])
    archive, status = add(archive, batch, np.array([3.0, 5.0, 1.0, 5.0]))
    # Same niche, 5 twice: the first of equals wins; 1 < 2 is rejected; 3 < 5 loses in-batch.
    np.testing.assert_array_equal(status, [NOT_ADDED, IMPROVED, NOT_ADDED, NOT_ADDED])
    assert archive.fitness[0] == 5.0 and archive.descriptors[0, 0] == pytest.approx(0.05)


def test_grid_archive_cells_and_clipping():
    grid = GridArchive(jnp.zeros(2), jnp.ones(2), (2, 3), GENOTYPE)
    assert grid.size == 6
    descriptors = jnp.array([[0.1, 0.1], [0.9, 0.1], [0.1, 0.9], [0.9, 0.5], [-5.0, 9.0]])
    np.testing.assert_array_equal(grid.niche_of(descriptors), [0, 3, 2, 4, 2])
    with pytest.raises(ValueError, match="cell counts"):
        GridArchive(jnp.zeros(2), jnp.ones(2), (4,), GENOTYPE)


def test_metrics_use_the_offset_and_count_filled_niches():
    archive, _ = add(empty(), np.array([[0.0, 0.0], [1.0, 1.0]]), np.array([-10.0, -30.0]))
    metrics = {name: float(value) for name, value in archive.metrics(offset=-100.0).items()}
    assert metrics == pytest.approx(
        {"max_fitness": -10.0, "mean_fitness": -20.0, "qd_score": 160.0, "coverage": 0.4}
    )


def test_sampling_draws_only_filled_niches():
    archive, _ = add(empty(), np.array([[1.0, 0.0], [0.0, 1.0]]), np.array([7.0, 9.0]))
    drawn = np.asarray(archive.sample(500, key=jax.random.key(0))["w"][:, 0])
    assert set(np.unique(drawn)) == {7.0, 9.0}
