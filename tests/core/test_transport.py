"""Earth mover's distances over fixed bins: the exact program, Sinkhorn, the sliced fast path, its archive."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from qdframe import Experiment
from qdframe.archives import CVTArchiveConfig
from qdframe.core.transport import (
    SlicedWasserstein,
    exact_wasserstein,
    mean_absolute_projection,
    nearest_l1,
    sinkhorn_wasserstein,
)
from qdframe.descriptors.occupancy import OccupancyConfig
from qdframe.engine.assembly import ComponentBuildError
from qdframe.envs.point_maze import PointMazeConfig

KEY = jax.random.key(0)


def histograms(bins: int, count: int = 1):
    """``count`` histograms over ``bins`` bins: non-negative weights, some bins empty, normalised."""
    weights = arrays(np.float64, (count, bins), elements=st.sampled_from([0.0, 0.5, 1.0, 2.0, 3.0]))
    return weights.filter(lambda w: (w.sum(axis=1) > 0).all()).map(lambda w: w / w.sum(axis=1, keepdims=True))


def test_the_exact_distance_moves_mass_at_the_bins_distances():
    support = np.array([[0.0, 0.0], [3.0, 4.0], [6.0, 8.0]])

    def exact(p, q):
        return exact_wasserstein(np.array(p), np.array(q), support)

    assert exact([1.0, 0, 0], [0, 0, 1.0]) == pytest.approx(10.0)
    assert exact([0.5, 0.5, 0], [0, 0.5, 0.5]) == pytest.approx(5.0)
    assert exact([0.2, 0.3, 0.5], [0.2, 0.3, 0.5]) == pytest.approx(0.0, abs=1e-12)


@settings(max_examples=30, deadline=None)
@given(pair=histograms(12, 2), positions=arrays(np.float64, (12, 1), elements=st.floats(-1, 1)))
def test_on_a_line_the_sliced_distance_is_the_exact_one(pair, positions):
    p, q = pair
    sliced = SlicedWasserstein(jnp.asarray(positions, jnp.float32), 3, key=KEY)
    distance = float(sliced(jnp.asarray(p[None], jnp.float32), jnp.asarray(q[None], jnp.float32))[0])
    assert distance == pytest.approx(exact_wasserstein(p, q, positions), rel=1e-4, abs=1e-5)


@settings(max_examples=30, deadline=None)
@given(pair=histograms(20, 2))
def test_the_sliced_distance_is_zero_on_equal_histograms_symmetric_and_near_the_exact_one(pair):
    support = np.asarray(jax.random.uniform(jax.random.key(1), (20, 4), minval=-1, maxval=1))
    p, q = (jnp.asarray(h[None], jnp.float32) for h in pair)
    sliced = SlicedWasserstein(jnp.asarray(support), 64, key=KEY)
    assert float(sliced(p, p)[0]) == 0.0
    assert float(sliced(p, q)[0]) == float(sliced(q, p)[0])
    exact = exact_wasserstein(pair[0], pair[1], support)
    # 64 directions in 4 dimensions: benchmarks/earth_movers.py measured ratios of 0.88 to 1.19 on
    # Point-Maze's histograms, 0.67 to 0.96 on random ones like these
    assert 0.5 * exact - 1e-6 <= float(sliced(p, q)[0]) <= 1.3 * exact + 1e-6


def test_sinkhorn_agrees_with_the_exact_program_on_small_cases():
    rng = np.random.default_rng(0)
    support = rng.uniform(-1, 1, (15, 4))
    for _ in range(5):
        p, q = rng.dirichlet(np.ones(15), size=2) * (rng.uniform(size=(2, 15)) < 0.6)
        p, q = p / p.sum(), q / q.sum()
        exact = exact_wasserstein(p, q, support)
        reference = float(sinkhorn_wasserstein(*(jnp.asarray(a, jnp.float32) for a in (p, q, support))))
        assert reference == pytest.approx(exact, rel=1e-2)


def test_a_projection_keeps_the_known_share_of_a_move():
    assert mean_absolute_projection(1) == pytest.approx(1.0)
    assert mean_absolute_projection(2) == pytest.approx(2 / np.pi)
    assert mean_absolute_projection(3) == pytest.approx(0.5)


def test_nearest_l1_is_the_brute_force_argmin_in_any_chunk():
    points = jax.random.normal(jax.random.key(2), (37, 9))
    others = jax.random.normal(jax.random.key(3), (23, 9))
    brute = np.argmin(np.abs(np.asarray(points)[:, None] - np.asarray(others)[None]).sum(-1), axis=1)
    for chunk in (1, 5, 64):
        np.testing.assert_array_equal(nearest_l1(points, others, chunk_size=chunk), brute)


def test_the_cvt_archive_finds_an_occupancy_niche_by_the_sliced_distance():
    env = PointMazeConfig().build()
    descriptor = OccupancyConfig(bins=16, samples=500).build(env, key=KEY)
    config = CVTArchiveConfig(centroids=30, distance="sliced-wasserstein", directions=8)
    archive = config.build(descriptor, jnp.zeros(3), None, key=KEY)
    candidates = jax.random.dirichlet(jax.random.key(4), jnp.full(16, 0.3), (40,))
    distances = jax.vmap(lambda h: archive.transport(jnp.broadcast_to(h, (30, 16)), archive.centroids))(
        candidates
    )
    np.testing.assert_array_equal(archive.niche_of(candidates), np.argmin(np.asarray(distances), axis=1))
    euclidean = CVTArchiveConfig(centroids=30).build(descriptor, jnp.zeros(3), None, key=KEY)
    assert euclidean.transport is None
    np.testing.assert_array_equal(
        euclidean.centroids, archive.centroids
    )  # the same niches, searched otherwise


def test_a_descriptor_without_positioned_bins_is_refused_naming_the_field():
    experiment = Experiment.model_validate(
        {
            "descriptor": {"name": "last-position"},
            "archive": {"name": "cvt", "distance": "sliced-wasserstein"},
        }
    )
    with pytest.raises(ComponentBuildError, match="^archive: the LastPosition descriptor is not a histogram"):
        experiment.build()
