"""Descriptor spaces: where a descriptor's values lie, and what archives ask of that geometry.

A descriptor names its space: a `Box` between bounds (final positions, contact
fractions), the probability `Simplex` (occupancy measures) or an `Unbounded`
latent (a learned encoder's output). Archives ask the space how to tessellate it,
a CVT's centroids or a grid's bounds, instead of testing which space it is, so a
new geometry is one new class. A request that a space cannot meet raises a
``ValueError`` naming the descriptor (``descriptor``: its name, for the message).
"""

from __future__ import annotations

import abc
from typing import TypeAlias

import equinox as eqx
import jax.numpy as jnp
from jaxtyping import Array, Float

from .cvt import dirichlet_centroids, kmeans_centroids
from .types import Key

BoxBounds: TypeAlias = tuple[Float[Array, " descriptor"], Float[Array, " descriptor"]]
"""``(lower, upper)`` arrays, one entry per descriptor coordinate each."""


class AbstractSpace(eqx.Module):
    """The geometry of ``size`` descriptor coordinates, and how archives tile it."""

    size: eqx.AbstractVar[int]

    @abc.abstractmethod
    def bounding_box(self, *, descriptor: str) -> BoxBounds:
        """``(lower, upper)`` of the smallest box holding the space (where k-means samples are drawn)."""

    @abc.abstractmethod
    def cvt_centroids(
        self, n: int, *, key: Key, samples: int, alpha: float, descriptor: str
    ) -> Float[Array, "centroids descriptor"]:
        """``n`` centroids spread evenly over the space (the CVT archive's ``generator: auto``).

        ``samples`` is the number of uniform points of a k-means, ``alpha`` the
        concentration of Dirichlet samples; each space uses what its generator needs.
        """

    @abc.abstractmethod
    def grid_bounds(self, *, descriptor: str) -> BoxBounds:
        """``(lower, upper)`` of a grid whose cells tile the space (and nothing outside it)."""

    def bin_positions(self, *, descriptor: str) -> Float[Array, "descriptor dim"]:
        """Where each coordinate's bin lies, for distances that move mass between bins.

        Only histograms over positioned bins have them (`Simplex` with ``support``).
        """
        raise ValueError(
            f"the {descriptor} descriptor is not a histogram over positioned bins, so an earth mover's "
            "distance has no ground metric; use distance 'euclidean'"
        )


class Box(AbstractSpace):
    """Each coordinate ``i`` between ``lower[i]`` and ``upper[i]``."""

    lower: Float[Array, " descriptor"]
    upper: Float[Array, " descriptor"]
    size: int = eqx.field(static=True)

    def __init__(self, lower: Float[Array, " descriptor"], upper: Float[Array, " descriptor"]):
        self.lower, self.upper, self.size = lower, upper, lower.shape[0]

    def bounding_box(self, *, descriptor: str) -> BoxBounds:
        """The box itself."""
        return self.lower, self.upper

    def cvt_centroids(
        self, n: int, *, key: Key, samples: int, alpha: float, descriptor: str
    ) -> Float[Array, "centroids descriptor"]:
        """Lloyd's k-means over ``samples`` uniform points of the box (CVT-MAP-Elites)."""
        return kmeans_centroids(n, self.lower, self.upper, key=key, samples=samples)

    def grid_bounds(self, *, descriptor: str) -> BoxBounds:
        """The box itself."""
        return self.lower, self.upper


class Simplex(AbstractSpace):
    """The probability simplex: ``size`` non-negative coordinates that sum to 1.

    ``support``, where given, places coordinate ``i``'s bin at ``support[i]``
    (an occupancy measure's bin centroids): the ground metric of earth mover's
    distances (`qdframe.core.transport`).
    """

    size: int = eqx.field(static=True)
    support: Float[Array, "descriptor dim"] | None = None

    def bounding_box(self, *, descriptor: str) -> BoxBounds:
        """The unit cube ``[0, 1]^size``."""
        return jnp.zeros(self.size), jnp.ones(self.size)

    def cvt_centroids(
        self, n: int, *, key: Key, samples: int, alpha: float, descriptor: str
    ) -> Float[Array, "centroids descriptor"]:
        """Dirichlet(``alpha``) samples, which lie on the simplex (uniformly for ``alpha = 1``)."""
        return dirichlet_centroids(n, self.size, key=key, alpha=alpha)

    def grid_bounds(self, *, descriptor: str) -> BoxBounds:
        """Refused: a grid's cells would mostly lie off the simplex."""
        raise ValueError(f"a grid cannot tessellate the simplex of the {descriptor} descriptor; use 'cvt'")

    def bin_positions(self, *, descriptor: str) -> Float[Array, "descriptor dim"]:
        """``support``; refused where the histogram's bins have no positions."""
        if self.support is None:
            return super().bin_positions(descriptor=descriptor)
        return self.support


class Unbounded(AbstractSpace):
    """``size`` coordinates without bounds, such as a learned encoder's latent space.

    No tessellation fixed before the run can cover it: every request for bounds
    is refused, pointing to archives that need none.
    """

    size: int = eqx.field(static=True)

    def _refuse(self, needs: str, descriptor: str) -> ValueError:
        return ValueError(
            f"the {descriptor} descriptor's {self.size} coordinates are unbounded, but {needs} needs "
            "bounds; use an archive that needs none, such as an unstructured archive (elites kept "
            "by their distance to each other)"
        )

    def bounding_box(self, *, descriptor: str) -> BoxBounds:
        """Refused: there is no box."""
        raise self._refuse("a k-means over its box", descriptor)

    def cvt_centroids(
        self, n: int, *, key: Key, samples: int, alpha: float, descriptor: str
    ) -> Float[Array, "centroids descriptor"]:
        """Refused: centroids drawn before the run cannot cover an unbounded space."""
        raise self._refuse("a CVT archive's centroids", descriptor)

    def grid_bounds(self, *, descriptor: str) -> BoxBounds:
        """Refused: a grid needs bounds."""
        raise self._refuse("a grid archive", descriptor)
