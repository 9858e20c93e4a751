"""Emitters take the protocol's arguments; iso-line offspring lie where its variation operator says."""

import inspect

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from qdframe import Emitter
from qdframe.archives import CVTArchive
from qdframe.emitters.iso_line import IsoLine
from qdframe.registry import components, lookup


def archive_with(parents: np.ndarray) -> CVTArchive:
    centroids = jnp.asarray(np.eye(len(parents), dtype=np.float32))
    archive = CVTArchive(centroids, {"w": jnp.zeros(parents.shape[1])})
    archive, _, _ = archive.add({"w": jnp.asarray(parents)}, centroids, jnp.zeros(len(parents)))
    return archive


def test_without_noise_offspring_are_copies_of_elites():
    parents = np.array([[1.0, 2.0, 3.0], [-1.0, 0.0, 5.0]], dtype=np.float32)
    emitter = IsoLine(batch_size=64, iso_sigma=0.0, line_sigma=0.0)
    offspring = np.asarray(emitter.ask(None, archive_with(parents), key=jax.random.key(0))["w"])
    assert offspring.shape == (64, 3)
    assert {tuple(row) for row in offspring} == {tuple(row) for row in parents}


def test_line_term_moves_along_the_line_between_two_elites():
    parents = np.array([[0.0, 0.0], [1.0, 1.0]], dtype=np.float32)
    emitter = IsoLine(batch_size=256, iso_sigma=0.0, line_sigma=0.5)
    offspring = np.asarray(emitter.ask(None, archive_with(parents), key=jax.random.key(1))["w"])
    np.testing.assert_allclose(offspring[:, 0], offspring[:, 1], atol=1e-6)
    assert offspring[:, 0].std() > 0.1


def test_iso_term_has_the_requested_spread():
    parents = np.zeros((1, 4000), dtype=np.float32)
    emitter = IsoLine(batch_size=8, iso_sigma=0.3, line_sigma=0.0)
    offspring = np.asarray(emitter.ask(None, archive_with(parents), key=jax.random.key(2))["w"])
    assert abs(offspring.std() - 0.3) < 0.01 and abs(offspring.mean()) < 0.01


@pytest.mark.parametrize("name", sorted(components("emitters")))
def test_every_emitter_takes_the_protocols_arguments(name):
    """``init`` receives the initial population, its fitness and rollout, like ``tell`` its offspring."""
    emitter = lookup("emitters", name)().build(lookup("envs", "point-maze")().build(), 4)
    for method in ("init", "ask", "tell"):
        expected = list(inspect.signature(getattr(Emitter, method)).parameters)[1:]
        assert list(inspect.signature(getattr(emitter, method)).parameters) == expected, method
