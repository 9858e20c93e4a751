"""The CVT archive: niches are the Voronoi cells of a fixed set of centroids."""

from __future__ import annotations

from typing import Literal

import equinox as eqx
import jax
from jaxtyping import Array, Float, Int, PyTree
from pydantic import Field, PositiveInt, model_validator

from ..core.config import ArchiveConfig
from ..core.cvt import RecallTarget, Search, dirichlet_centroids, kmeans_centroids, nearest_centroid
from ..core.protocols import Descriptor
from ..core.transport import SlicedWasserstein, nearest_l1
from ..core.types import Descriptors, Genotypes, Key
from ._base import AbstractTessellatedArchive, empty_storage


class CVTArchive(AbstractTessellatedArchive):
    """A descriptor's niche is its nearest centroid (CVT-MAP-Elites).

    ``genotype_example`` is one unbatched genotype and ``extras_example`` one
    elite's extras (``None``: nothing stored beside the genotypes); ``search``
    and ``recall_target`` choose `nearest_centroid`'s search. With a
    ``transport`` (histogram descriptors), "nearest" is in its sliced earth
    mover's distance, searched exactly; with ``None``, in the Euclidean one.
    """

    centroids: Float[Array, "niche descriptor"]
    fitness: Float[Array, " niche"]
    descriptors: Float[Array, "niche descriptor"]
    genotypes: Genotypes
    extras: PyTree
    search: Search = eqx.field(static=True)
    recall_target: float = eqx.field(static=True)
    transport: SlicedWasserstein | None

    def __init__(
        self,
        centroids: Float[Array, "niche descriptor"],
        genotype_example: Genotypes,
        extras_example: PyTree = None,
        *,
        search: Search,
        recall_target: float,
        transport: SlicedWasserstein | None,
    ):
        self.centroids, self.search, self.recall_target = centroids, search, recall_target
        self.transport = transport
        self.fitness, self.descriptors, self.genotypes, self.extras = empty_storage(
            centroids.shape[0], centroids.shape[1], genotype_example, extras_example
        )

    def niche_of(self, descriptors: Descriptors) -> Int[Array, " batch"]:
        """The nearest centroid of each descriptor."""
        if self.transport is not None:
            embed = self.transport.embed
            return nearest_l1(embed(descriptors), embed(self.centroids), chunk_size=TRANSPORT_CHUNK)
        return nearest_centroid(
            descriptors, self.centroids, search=self.search, recall_target=self.recall_target
        )


TRANSPORT_CHUNK = 16
"""Descriptors whose embedding's L1 distances to every centroid are computed at once."""

Distance = Literal["euclidean", "sliced-wasserstein"]


Generator = Literal["auto", "kmeans", "dirichlet"]


class CVTArchiveConfig(ArchiveConfig):
    """``centroids`` niches from a generator; a descriptor's is found by ``search``.

    ``kmeans``: Lloyd's k-means over ``samples`` uniform points of the
    descriptor space's bounding box (CVT-MAP-Elites); ``dirichlet``:
    Dirichlet(``alpha``) samples on the simplex (for occupancy descriptors);
    ``auto``: what the descriptor's space draws (`AbstractSpace.cvt_centroids`:
    ``dirichlet`` on the simplex, ``kmeans`` in a box). ``search`` and
    ``recall_target`` are `nearest_centroid`'s (k-means itself stays exact).
    ``distance: sliced-wasserstein`` finds a histogram's niche by the earth
    mover's distance over the descriptor's bins instead (`SlicedWasserstein`
    along ``directions`` random directions); it needs a descriptor whose bins
    have positions (``occupancy``).
    """

    name: Literal["cvt"] = "cvt"
    centroids: PositiveInt = 1001
    generator: Generator = "auto"
    samples: PositiveInt = 50_000
    alpha: float = Field(default=1.0, gt=0.0)
    search: Search = "exact"
    recall_target: RecallTarget = 0.95
    distance: Distance = "euclidean"
    directions: PositiveInt = Field(default=8, description="projections of the sliced-wasserstein distance")

    @model_validator(mode="after")
    def _enough_samples(self) -> CVTArchiveConfig:
        if self.generator != "dirichlet" and self.samples < self.centroids:
            raise ValueError(
                f"samples ({self.samples}) must be at least centroids ({self.centroids}) for k-means"
            )
        return self

    def build(
        self, descriptor: Descriptor, genotype_example: Genotypes, extras_example: PyTree, *, key: Key
    ) -> CVTArchive:
        """An empty CVT archive whose centroids come from the chosen generator."""
        space, name = descriptor.space, type(descriptor).__name__
        if self.generator == "auto":
            centroids = space.cvt_centroids(
                self.centroids, key=key, samples=self.samples, alpha=self.alpha, descriptor=name
            )
        elif self.generator == "dirichlet":
            centroids = dirichlet_centroids(self.centroids, space.size, key=key, alpha=self.alpha)
        else:
            lower, upper = space.bounding_box(descriptor=name)
            centroids = kmeans_centroids(self.centroids, lower, upper, key=key, samples=self.samples)
        transport = None
        if self.distance == "sliced-wasserstein":
            bins = space.bin_positions(descriptor=name)
            transport = SlicedWasserstein(bins, self.directions, key=jax.random.fold_in(key, 1))
        return CVTArchive(
            centroids,
            genotype_example,
            extras_example,
            search=self.search,
            recall_target=self.recall_target,
            transport=transport,
        )
