"""Descriptor spaces: what each gives archives, and the errors where it cannot."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from qdframe.archives import CVTArchiveConfig, GridArchiveConfig
from qdframe.core.spaces import Box, Simplex, Unbounded
from qdframe.descriptors import AbstractFixedDescriptor

KEY = jax.random.key(0)
GENOTYPE = {"w": jnp.zeros(2)}


class Latent(AbstractFixedDescriptor):
    """A stand-in for a learned encoder: three unbounded coordinates."""

    space: Unbounded

    def __call__(self, state, rollout, *, keys):
        return jnp.zeros((rollout.policies, self.size))


def test_a_box_gives_its_bounds_and_k_means_centroids_inside_them():
    box = Box(jnp.array([-1.0, 0.0]), jnp.array([1.0, 4.0]))
    assert box.size == 2
    for lower, upper in (box.bounding_box(descriptor="d"), box.grid_bounds(descriptor="d")):
        np.testing.assert_array_equal(lower, [-1.0, 0.0])
        np.testing.assert_array_equal(upper, [1.0, 4.0])
    centroids = np.asarray(box.cvt_centroids(8, key=KEY, samples=500, alpha=1.0, descriptor="d"))
    assert centroids.shape == (8, 2)
    assert (centroids >= [-1.0, 0.0]).all() and (centroids <= [1.0, 4.0]).all()


def test_the_simplex_gives_dirichlet_centroids_and_refuses_a_grid():
    simplex = Simplex(5)
    centroids = np.asarray(simplex.cvt_centroids(16, key=KEY, samples=1, alpha=1.0, descriptor="d"))
    assert centroids.shape == (16, 5) and (centroids >= 0).all()
    np.testing.assert_allclose(centroids.sum(axis=1), 1.0, rtol=1e-5)
    lower, upper = simplex.bounding_box(descriptor="d")
    np.testing.assert_array_equal(lower, np.zeros(5))
    np.testing.assert_array_equal(upper, np.ones(5))
    with pytest.raises(ValueError, match="^a grid cannot tessellate the simplex of the Occupancy descriptor"):
        simplex.grid_bounds(descriptor="Occupancy")


@pytest.mark.parametrize(
    ("ask", "needs"),
    [
        (lambda space: space.bounding_box(descriptor="Latent"), "a k-means over its box"),
        (
            lambda space: space.cvt_centroids(4, key=KEY, samples=10, alpha=1.0, descriptor="Latent"),
            "a CVT archive's centroids",
        ),
        (lambda space: space.grid_bounds(descriptor="Latent"), "a grid archive"),
    ],
)
def test_an_unbounded_space_refuses_every_bound_naming_the_descriptor_and_an_alternative(ask, needs):
    with pytest.raises(ValueError, match="the Latent descriptor's 3 coordinates are unbounded") as error:
        ask(Unbounded(3))
    assert needs in str(error.value)
    assert "use an archive that needs none, such as an unstructured archive" in str(error.value)


@pytest.mark.parametrize(
    "config",
    [
        CVTArchiveConfig(centroids=4, samples=10),
        CVTArchiveConfig(centroids=4, samples=10, generator="kmeans"),
        GridArchiveConfig(cells=(2, 2, 2)),
    ],
)
def test_archives_over_an_unbounded_descriptor_are_refused_at_build(config):
    with pytest.raises(ValueError, match="the Latent descriptor's 3 coordinates are unbounded"):
        config.build(Latent(space=Unbounded(3)), GENOTYPE, {}, key=KEY)
