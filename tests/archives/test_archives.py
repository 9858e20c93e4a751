"""Archive insertion invariants (hypothesis), status and improvement, extras, re-description, metrics."""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from qdframe.archives import (
    IMPROVED,
    NEW_NICHE,
    NOT_ADDED,
    CVTArchive,
    CVTArchiveConfig,
    GridArchive,
)
from qdframe.descriptors.occupancy import OccupancyConfig
from qdframe.envs.point_maze import PointMazeConfig

from helpers import cvt_archive, primitive_names, unstructured_archive

CENTROIDS = jnp.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0], [1.0, 1.0], [0.5, 0.5]])
GENOTYPE = {"w": jnp.zeros(3)}
EXTRAS = {"features": jax.ShapeDtypeStruct((2,), jnp.float32), "count": jax.ShapeDtypeStruct((), jnp.int32)}
"""One elite's extras as `Experiment.build` passes them: shapes and dtypes only."""

ARCHIVES = {
    "cvt": lambda extras=None: cvt_archive(CENTROIDS, GENOTYPE, extras),
    "grid": lambda extras=None: GridArchive(jnp.zeros(2), jnp.ones(2), (3, 3), GENOTYPE, extras),
}


def empty() -> CVTArchive:
    return ARCHIVES["cvt"]()


fitness_values = st.one_of(
    st.floats(-100, 100, width=32, allow_subnormal=False),
    st.just(float("nan")),
    st.just(float("inf")),
    st.just(float("-inf")),
)
descriptor_values = st.integers(-32, 96).map(lambda k: k / 64)
"""Descriptors in [-0.5, 1.5] on a grid of 1/64: every distance to `CENTROIDS` is exact in float32,
so the archive's search and `nearest` agree, ties included (the first centroid wins). Off the
grid, two centroids within float32's rounding of a descriptor are both its nearest; which one
the search takes is `test_cvt`'s business, not these invariants'."""


def batches(size, *, unique=False):
    """Descriptors, fitness (tie-free if ``unique``) and genotypes unrelated to the fitness."""
    return st.tuples(
        arrays(np.float32, (size, 2), elements=descriptor_values),
        arrays(np.float32, (size,), elements=fitness_values, unique=unique),
        arrays(np.float32, (size, 3), elements=st.floats(-10, 10, width=32, allow_subnormal=False)),
    )


@eqx.filter_jit
def compiled_add(archive, genotypes, descriptors, fitness, extras):
    return archive.add(genotypes, fitness, descriptors, extras)


def add(archive, descriptors, fitness, genotypes=None, extras=None):
    """``archive.add`` (compiled once per shape) from NumPy; genotypes default to rows holding the fitness."""
    if genotypes is None:
        genotypes = np.asarray(fitness)[:, None] * np.ones((1, 3), np.float32)
    return compiled_add(
        archive, {"w": jnp.asarray(genotypes)}, jnp.asarray(descriptors), jnp.asarray(fitness), extras
    )


@eqx.filter_jit
def niche_of(archive, descriptors):
    """``archive.niche_of``, compiled once per shape."""
    return archive.niche_of(descriptors)


def nearest(descriptors):
    return np.argmin(((descriptors[:, None] - np.asarray(CENTROIDS)[None]) ** 2).sum(-1), axis=1)


def assert_same_archive(one, other):
    for a, b in zip(jax.tree.leaves(one), jax.tree.leaves(other), strict=True):
        np.testing.assert_array_equal(a, b)


@settings(max_examples=60, deadline=None)
@given(first=batches(6), second=batches(9))
def test_each_niche_keeps_its_best_finite_candidate_and_never_gets_worse(first, second):
    archive = empty()
    history = []
    for descriptors, fitness, _ in (first, second):
        archive, status, _ = add(archive, descriptors, fitness)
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
    descriptors, fitness, _ = batch
    _, status, improvement = add(empty(), descriptors, fitness)
    status, improvement = np.asarray(status), np.asarray(improvement)
    assert (status[~np.isfinite(fitness)] == NOT_ADDED).all()
    assert (improvement[~np.isfinite(fitness)] == 0.0).all()
    nan_descriptors = descriptors.copy()
    nan_descriptors[:, 0] = np.nan
    archive, status, improvement = add(empty(), nan_descriptors, np.nan_to_num(fitness, posinf=0, neginf=0))
    assert (np.asarray(status) == NOT_ADDED).all() and not archive.filled.any()
    assert (np.asarray(improvement) == 0.0).all()


@pytest.mark.parametrize("kind", sorted(ARCHIVES))
@settings(max_examples=40, deadline=None)
@given(first=batches(6), batch=batches(10, unique=True), seed=st.integers(0, 2**16))
def test_insertion_does_not_depend_on_candidate_order(kind, first, batch, seed):
    """Without ties, a permuted batch stores the same elites, genotypes and descriptors included."""
    descriptors, fitness, genotypes = batch
    order = np.random.default_rng(seed).permutation(len(fitness))
    start, _, _ = add(ARCHIVES[kind](), first[0], first[1], first[2])
    one, status, improvement = add(start, descriptors, fitness, genotypes)
    other, permuted_status, permuted_improvement = add(
        start, descriptors[order], fitness[order], genotypes[order]
    )
    assert_same_archive(one, other)
    np.testing.assert_array_equal(np.asarray(status)[order], permuted_status)
    np.testing.assert_array_equal(np.asarray(improvement)[order], permuted_improvement)


def dyadic_batches(size, *, unique=False):
    """As `batches`, but descriptors on a 1/64 grid, so that every squared distance is exact."""
    grid = st.sampled_from(np.arange(65, dtype=np.float32) / 64)
    return st.tuples(
        arrays(np.float32, (size, 2), elements=grid),
        arrays(np.float32, (size,), elements=fitness_values, unique=unique),
        arrays(np.float32, (size, 3), elements=st.floats(-10, 10, width=32, allow_subnormal=False)),
    )


def stored_rows(archive):
    """The filled slots as a sorted list of (genotype, descriptor, fitness) rows."""
    filled = np.asarray(archive.filled)
    columns = (archive.genotypes["w"], archive.descriptors, archive.fitness[:, None])
    return sorted(map(tuple, np.concatenate([np.asarray(c)[filled] for c in columns], axis=1).tolist()))


@settings(max_examples=60, deadline=None)
@given(first=dyadic_batches(6), batch=dyadic_batches(10, unique=True), seed=st.integers(0, 2**16))
def test_unstructured_insertion_does_not_depend_on_candidate_order(first, batch, seed):
    """Without fitness ties, a permuted batch stores the same elites (as a set: rows are sorted).

    Ties of distance do not matter either: equally novel candidates are ranked
    by fitness, and the nearest elite and the elites' crowding depend on the
    archive only. A dyadic grid keeps distances exact, ties included; the
    capacity (4) is small enough that the full-archive rule runs.
    """
    descriptors, fitness, genotypes = batch
    order = np.random.default_rng(seed).permutation(len(fitness))
    empty_archive = unstructured_archive(4, 2, GENOTYPE, threshold=0.25, control=False)
    start, _, _ = add(empty_archive, first[0], first[1], first[2])
    one, status, improvement = add(start, descriptors, fitness, genotypes)
    other, permuted_status, permuted_improvement = add(
        start, descriptors[order], fitness[order], genotypes[order]
    )
    assert stored_rows(one) == stored_rows(other)
    np.testing.assert_array_equal(np.asarray(status)[order], permuted_status)
    np.testing.assert_array_equal(np.asarray(improvement)[order], permuted_improvement)


@pytest.mark.parametrize("kind", sorted(ARCHIVES))
@settings(max_examples=40, deadline=None)
@given(first=batches(6), second=batches(9))
def test_status_and_improvement_say_how_each_candidate_compares_to_its_niche(kind, first, second):
    archive, _, _ = add(ARCHIVES[kind](), *first)
    descriptors, fitness, genotypes = second
    after, status, improvement = add(archive, descriptors, fitness, genotypes)
    status, improvement = np.asarray(status), np.asarray(improvement)
    valid = np.isfinite(fitness) & np.isfinite(descriptors).all(axis=1)
    niche = np.asarray(niche_of(archive, jnp.asarray(np.where(valid[:, None], descriptors, 0.0))))
    before = np.asarray(archive.fitness)[niche]
    with np.errstate(invalid="ignore"):  # inf - inf, NaN: not valid candidates, left out below
        expected = np.where(before == -np.inf, fitness, fitness - before)
    np.testing.assert_array_equal(improvement[valid], expected[valid])
    assert (improvement[~valid] == 0.0).all() and (status[~valid] == NOT_ADDED).all()
    assert (improvement[status == IMPROVED] > 0).all()
    assert (before[status == IMPROVED] > -np.inf).all() and (before[status == NEW_NICHE] == -np.inf).all()
    np.testing.assert_array_equal(improvement[status == NEW_NICHE], fitness[status == NEW_NICHE])
    # Admitted candidates are stored as they came; the others leave no trace.
    admitted = status != NOT_ADDED
    np.testing.assert_array_equal(np.asarray(after.fitness)[niche[admitted]], fitness[admitted])
    np.testing.assert_array_equal(np.asarray(after.genotypes["w"])[niche[admitted]], genotypes[admitted])
    if admitted.any():
        only_admitted, _, _ = add(archive, descriptors[admitted], fitness[admitted], genotypes[admitted])
        assert_same_archive(after, only_admitted)
    else:
        assert_same_archive(after, archive)


def test_status_reports_new_improved_and_rejected():
    archive, status, _ = add(empty(), np.array([[0.0, 0.0], [1.0, 1.0]]), np.array([1.0, 2.0]))
    np.testing.assert_array_equal(status, [NEW_NICHE, NEW_NICHE])
    batch = np.array([[0.0, 0.0], [0.05, 0.0], [1.0, 1.0], [0.0, 0.05]])
    archive, status, _ = add(archive, batch, np.array([3.0, 5.0, 1.0, 5.0]))
    # Same niche, 5 twice: the first of equals wins; 1 < 2 is rejected; 3 < 5 loses in-batch.
    np.testing.assert_array_equal(status, [NOT_ADDED, IMPROVED, NOT_ADDED, NOT_ADDED])
    assert archive.fitness[0] == 5.0 and archive.descriptors[0, 0] == pytest.approx(0.05)


def test_cvt_improvement_is_over_the_elite_before_the_batch_or_the_fitness_in_an_empty_niche():
    archive, status, improvement = add(empty(), np.array([[0.0, 0.0], [1.0, 1.0]]), np.array([1.0, 2.0]))
    np.testing.assert_array_equal(improvement, [1.0, 2.0])
    batch = np.array([[0.0, 0.0], [0.05, 0.0], [1.0, 1.0], [0.0, 1.0], [0.5, 0.5]])
    _, status, improvement = add(archive, batch, np.array([3.0, 5.0, 1.5, -4.0, np.nan]))
    np.testing.assert_array_equal(status, [NOT_ADDED, IMPROVED, NOT_ADDED, NEW_NICHE, NOT_ADDED])
    # 3 beats the old elite (1) but loses to its sibling 5: not added, improvement still 2.
    np.testing.assert_array_equal(improvement, [2.0, 4.0, -0.5, -4.0, 0.0])


def test_grid_improvement_is_over_the_elite_before_the_batch_or_the_fitness_in_an_empty_niche():
    grid = GridArchive(jnp.zeros(2), jnp.ones(2), (2, 2), GENOTYPE)
    grid, status, improvement = add(grid, np.array([[0.1, 0.1]]), np.array([-2.0]))
    np.testing.assert_array_equal(status, [NEW_NICHE])
    np.testing.assert_array_equal(improvement, [-2.0])
    batch = np.array([[0.2, 0.2], [0.9, 0.9], [0.3, 0.3], [0.4, 0.1]])
    _, status, improvement = add(grid, batch, np.array([-1.5, 0.5, np.inf, -3.0]))
    np.testing.assert_array_equal(status, [IMPROVED, NEW_NICHE, NOT_ADDED, NOT_ADDED])
    np.testing.assert_array_equal(improvement, [0.5, 0.5, 0.0, -1.0])


@pytest.mark.parametrize("kind", sorted(ARCHIVES))
def test_extras_move_with_their_elite(kind):
    archive = ARCHIVES[kind](EXTRAS)
    assert archive.extras["features"].shape == (archive.size, 2)
    assert archive.extras["count"].dtype == jnp.int32

    def extras(*rows):
        return {
            "features": jnp.asarray([[row, -row] for row in rows], jnp.float32),
            "count": jnp.asarray(rows, jnp.int32),
        }

    corners = np.array([[0.0, 0.0], [1.0, 1.0]])
    archive, _, _ = add(archive, corners, np.array([1.0, 2.0]), extras=extras(1, 2))
    near = np.array([[0.05, 0.0], [0.95, 1.0], [0.0, 0.05]])
    archive, status, _ = add(archive, near, np.array([4.0, 0.0, 3.0]), extras=extras(4, 5, 3))
    np.testing.assert_array_equal(status, [IMPROVED, NOT_ADDED, NOT_ADDED])
    niches = np.asarray(archive.niche_of(jnp.asarray(corners)))
    np.testing.assert_array_equal(archive.extras["count"][niches], [4, 2])
    np.testing.assert_array_equal(archive.extras["features"][niches], [[4.0, -4.0], [2.0, -2.0]])
    assert int(jnp.sum(archive.extras["count"])) == 6  # nothing else was stored


def test_redescribe_reinserts_every_elite_and_the_fitter_of_two_in_one_niche_stays():
    archive = cvt_archive(CENTROIDS, GENOTYPE, {"features": jax.ShapeDtypeStruct((1,), jnp.float32)})
    elites = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0]])  # niches 0, 1 and 3
    features = {"features": jnp.array([[10.0], [30.0], [20.0]])}
    archive, _, _ = add(archive, elites, np.array([1.0, 3.0, 2.0]), extras=features)
    # New descriptors, one row per niche: 0 and 1 now both fall into niche 4, 3 stays where it is;
    # the rows of the empty niches 2 and 4 (one of them NaN) must be ignored.
    moved = jnp.array([[0.5, 0.5], [0.45, 0.5], [np.nan, np.nan], [1.0, 0.9], [0.0, 0.0]])
    redescribed = archive.redescribe(moved)
    np.testing.assert_array_equal(redescribed.filled, [False, False, False, True, True])
    np.testing.assert_array_equal(redescribed.fitness[3:], [2.0, 3.0])
    np.testing.assert_array_equal(redescribed.genotypes["w"][4], [3.0, 3.0, 3.0])
    np.testing.assert_array_equal(redescribed.extras["features"][3:, 0], [20.0, 30.0])
    np.testing.assert_allclose(redescribed.descriptors[3:], [[1.0, 0.9], [0.45, 0.5]])
    # Emptied niches hold nothing of their former elites.
    assert not np.asarray(redescribed.genotypes["w"][:3]).any()
    assert not np.asarray(redescribed.extras["features"][:3]).any()
    np.testing.assert_array_equal(redescribed.centroids, archive.centroids)


@pytest.mark.parametrize("kind", sorted(ARCHIVES))
@settings(max_examples=30, deadline=None)
@given(batch=batches(10))
def test_redescribing_with_the_stored_descriptors_changes_nothing(kind, batch):
    archive, _, _ = add(ARCHIVES[kind](), *batch)
    assert_same_archive(archive.redescribe(archive.descriptors), archive)


def test_grid_archive_cells_and_clipping():
    grid = GridArchive(jnp.zeros(2), jnp.ones(2), (2, 3), GENOTYPE)
    assert grid.size == 6
    descriptors = jnp.array([[0.1, 0.1], [0.9, 0.1], [0.1, 0.9], [0.9, 0.5], [-5.0, 9.0]])
    np.testing.assert_array_equal(grid.niche_of(descriptors), [0, 3, 2, 4, 2])
    with pytest.raises(ValueError, match="cell counts"):
        GridArchive(jnp.zeros(2), jnp.ones(2), (4,), GENOTYPE)


def test_metrics_use_the_offset_and_count_filled_niches():
    archive, _, _ = add(empty(), np.array([[0.0, 0.0], [1.0, 1.0]]), np.array([-10.0, -30.0]))
    metrics = {name: float(value) for name, value in archive.metrics(offset=-100.0).items()}
    assert metrics == pytest.approx(
        {"max_fitness": -10.0, "mean_fitness": -20.0, "qd_score": 160.0, "coverage": 0.4}
    )


def test_sampling_draws_only_filled_niches():
    archive, _, _ = add(empty(), np.array([[1.0, 0.0], [0.0, 1.0]]), np.array([7.0, 9.0]))
    drawn = np.asarray(archive.sample(500, key=jax.random.key(0)).genotypes["w"][:, 0])
    assert set(np.unique(drawn)) == {7.0, 9.0}


def test_cvt_search_option_reaches_the_archive_and_agrees_on_cpu():
    """The niches of 1001 Dirichlet centroids, found by approx_min_k, are the exact ones on CPU."""
    descriptor = OccupancyConfig(bins=8, samples=100).build(PointMazeConfig().build(), key=jax.random.key(0))
    exact, approximate = (
        CVTArchiveConfig(generator="dirichlet", search=search, recall_target=0.9).build(
            descriptor, GENOTYPE, None, key=jax.random.key(1)
        )
        for search in ("exact", "approximate")
    )
    assert (approximate.search, approximate.recall_target) == ("approximate", 0.9)
    descriptors = jax.random.dirichlet(jax.random.key(2), jnp.ones(8), (500,))
    assert "approx_top_k" in primitive_names(approximate.niche_of, descriptors)
    assert "approx_top_k" not in primitive_names(exact.niche_of, descriptors)
    np.testing.assert_array_equal(approximate.niche_of(descriptors), exact.niche_of(descriptors))
