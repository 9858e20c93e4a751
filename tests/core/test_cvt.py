"""Centroid generators and the chunked nearest-centroid search."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from pydantic import ValidationError

from qdframe.archives.cvt import CVTArchiveConfig
from qdframe.core.cvt import (
    CELLS_PER_SIDE,
    MAX_CELLS,
    cell_index,
    dirichlet_centroids,
    kmeans_centroids,
    nearest_centroid,
)
from qdframe.descriptors.occupancy import OccupancyConfig

from helpers import equations, primitive_names


@pytest.mark.parametrize("search", ["exact", "approximate"])
@settings(max_examples=30, deadline=None)
# Few shapes, each a compile of its own: fewer points than a chunk, a whole number of chunks and
# a padded last chunk, one centroid or several.
@given(
    points=arrays(
        np.float32,
        st.tuples(st.sampled_from([1, 13, 40]), st.just(3)),
        elements=st.floats(-2, 2, width=32, allow_subnormal=False),
    ),
    centroids=arrays(
        np.float32,
        st.tuples(st.sampled_from([1, 12]), st.just(3)),
        elements=st.floats(-2, 2, width=32, allow_subnormal=False),
    ),
    chunk_size=st.sampled_from([1, 5, 16]),
)
def test_nearest_centroid_matches_brute_force(search, points, centroids, chunk_size):
    """Exact, and approximate on CPU (XLA's fallback of ``approx_min_k`` is an exact minimum)."""
    found = np.asarray(
        nearest_centroid(jnp.asarray(points), jnp.asarray(centroids), chunk_size=chunk_size, search=search)
    )
    distances = ((points[:, None, :].astype(np.float64) - centroids[None].astype(np.float64)) ** 2).sum(-1)
    chosen = distances[np.arange(len(points)), found]
    # Equal up to float32 rounding of the expanded |c|^2 - 2 x.c form.
    np.testing.assert_allclose(chosen, distances.min(axis=1), atol=1e-4)


def test_nearest_centroid_breaks_ties_towards_the_lower_index():
    centroids = jnp.array([[1.0, 0.0], [-1.0, 0.0], [1.0, 0.0]])
    np.testing.assert_array_equal(nearest_centroid(jnp.zeros((3, 2)), centroids), [0, 0, 0])


@settings(max_examples=20, deadline=None)
@given(
    dim=st.integers(1, 4),
    n_centroids=st.sampled_from([1, 7, 60]),
    seed=st.integers(0, 2**16),
    grid=st.booleans(),
)
def test_cell_index_finds_the_centroids_nearest_centroid_finds(dim, n_centroids, seed, grid):
    """Bit for bit the same bins, ties included: points on a coarse grid and on the cube's faces tie often."""
    centroid_key, point_key = jax.random.split(jax.random.key(seed))
    centroids = jax.random.uniform(centroid_key, (n_centroids, dim), minval=-1.0, maxval=1.0)
    if grid:
        centroids = jnp.round(centroids * 4) / 4
    points = jnp.clip(jax.random.uniform(point_key, (300, dim), minval=-1.3, maxval=1.3), -1.0, 1.0)
    points = jnp.round(points * 8) / 8 if grid else points
    index = cell_index(centroids)
    np.testing.assert_array_equal(index.nearest(points, chunk_size=128), nearest_centroid(points, centroids))
    np.testing.assert_array_equal(index.widened(index.width + 3).nearest(points), index.nearest(points))


def test_cell_index_lists_fewer_candidates_than_centroids_and_stops_at_max_cells():
    centroids = kmeans_centroids(501, -jnp.ones(4), jnp.ones(4), key=jax.random.key(0), samples=5000)
    assert cell_index(centroids).width < 100
    assert CELLS_PER_SIDE**5 > MAX_CELLS and cell_index(jnp.zeros((8, 5))) is None


def test_kmeans_centroids_cover_the_box_evenly():
    lower, upper = jnp.array([-1.0, 0.0]), jnp.array([1.0, 4.0])
    centroids = np.asarray(kmeans_centroids(16, lower, upper, key=jax.random.key(0), samples=8000))
    assert centroids.shape == (16, 2)
    assert (centroids >= np.asarray(lower)).all() and (centroids <= np.asarray(upper)).all()
    assert len(np.unique(centroids.round(4), axis=0)) == 16
    # Voronoi cells of a CVT hold about equal shares of uniform points.
    test_points = jax.random.uniform(jax.random.key(1), (20000, 2), minval=lower, maxval=upper)
    shares = np.bincount(np.asarray(nearest_centroid(test_points, jnp.asarray(centroids))), minlength=16)
    assert shares.min() > 0.5 * shares.mean() and shares.max() < 1.5 * shares.mean()


def test_dirichlet_centroids_lie_on_the_simplex():
    centroids = np.asarray(dirichlet_centroids(50, 7, key=jax.random.key(0), alpha=1.0))
    assert centroids.shape == (50, 7)
    assert (centroids >= 0).all()
    np.testing.assert_allclose(centroids.sum(axis=1), 1.0, rtol=1e-5)


@pytest.mark.parametrize("search", ["exact", "approximate"])
def test_nearest_centroid_multiplies_at_highest_precision(search):
    """Full float32 products, not a GPU's TF32 default, so that every backend assigns the same bins."""
    closed = jax.make_jaxpr(lambda p, c: nearest_centroid(p, c, chunk_size=4, search=search))(
        jnp.zeros((8, 3)), jnp.zeros((5, 3))
    )
    highest = jax.lax.Precision.HIGHEST
    products = [eq for eq in equations(closed.jaxpr) if eq.primitive.name == "dot_general"]
    assert [product.params["precision"] for product in products] == [(highest, highest)]


@pytest.mark.parametrize("search", ["exact", "approximate"])
def test_only_the_approximate_search_calls_approx_min_k(search):
    found = primitive_names(
        lambda p, c: nearest_centroid(p, c, chunk_size=4, search=search), jnp.zeros((8, 3)), jnp.zeros((5, 3))
    )
    assert ("approx_top_k" in found) == (search == "approximate")


@pytest.mark.parametrize("n_centroids", [501, 1001])
def test_approximate_search_on_cpu_finds_the_exact_nearest_centroids(n_centroids):
    """Recall 1 on CPU at the paper's sizes: XLA's fallback is exact (a TPU's TPU-KNN is not)."""
    keys = jax.random.split(jax.random.key(0), 2)
    centroids = jax.random.uniform(keys[0], (n_centroids, 4), minval=-1.0, maxval=1.0)
    points = jax.random.uniform(keys[1], (3000, 4), minval=-1.0, maxval=1.0)
    exact = np.asarray(nearest_centroid(points, centroids))
    approximate = np.asarray(nearest_centroid(points, centroids, search="approximate", recall_target=0.9))
    np.testing.assert_array_equal(approximate, exact)


@pytest.mark.parametrize("config", [OccupancyConfig, CVTArchiveConfig])
@pytest.mark.parametrize("value", [0.0, -0.5, 1.01])
def test_search_defaults_to_exact_and_a_bad_recall_target_is_named(config, value):
    assert config().search == "exact"
    with pytest.raises(ValidationError) as error:
        config(search="approximate", recall_target=value)
    assert [problem["loc"] for problem in error.value.errors()] == [("recall_target",)]
    with pytest.raises(ValidationError, match="'exact' or 'approximate'"):
        config(search="fast")
