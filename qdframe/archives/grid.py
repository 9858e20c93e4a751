"""The grid archive of the original MAP-Elites: equal cells over a box."""

from __future__ import annotations

import math
from typing import Literal

import equinox as eqx
import jax.numpy as jnp
from jaxtyping import Array, Float, Int, PyTree
from pydantic import Field, PositiveInt

from ..core.config import ArchiveConfig
from ..core.protocols import Descriptor
from ..core.types import Descriptors, Genotypes, Key
from ._base import AbstractTessellatedArchive, empty_storage


class GridArchive(AbstractTessellatedArchive):
    """``cells[i]`` equal intervals on descriptor axis ``i`` between ``low`` and ``high``.

    Descriptors outside the box are clipped into its border cells. The examples
    are as for `CVTArchive`.
    """

    low: Float[Array, " descriptor"]
    high: Float[Array, " descriptor"]
    cells: tuple[int, ...] = eqx.field(static=True)
    fitness: Float[Array, " niche"]
    descriptors: Float[Array, "niche descriptor"]
    genotypes: Genotypes
    extras: PyTree

    def __init__(
        self,
        low: Float[Array, " descriptor"],
        high: Float[Array, " descriptor"],
        cells: tuple[int, ...],
        genotype_example: Genotypes,
        extras_example: PyTree = None,
    ):
        if len(cells) != low.shape[0]:
            raise ValueError(f"{len(cells)} cell counts given for a {low.shape[0]}-d descriptor")
        self.low, self.high, self.cells = low, high, tuple(cells)
        self.fitness, self.descriptors, self.genotypes, self.extras = empty_storage(
            math.prod(cells), low.shape[0], genotype_example, extras_example
        )

    def niche_of(self, descriptors: Descriptors) -> Int[Array, " batch"]:
        """The flat index of each descriptor's (clipped) grid cell."""
        cells = jnp.asarray(self.cells)[None, :]
        unit = (descriptors - self.low[None, :]) / (self.high - self.low)[None, :]
        index = jnp.clip(jnp.floor(unit * cells.astype(unit.dtype)).astype(jnp.int32), 0, cells - 1)
        return jnp.ravel_multi_index(tuple(index.T), self.cells, mode="clip")


class GridArchiveConfig(ArchiveConfig):
    """A grid over the descriptor's box; ``cells`` gives one count per descriptor axis."""

    name: Literal["grid"] = "grid"
    cells: tuple[PositiveInt, ...] = Field(default=(1001,), min_length=1)

    def build(
        self, descriptor: Descriptor, genotype_example: Genotypes, extras_example: PyTree, *, key: Key
    ) -> GridArchive:
        """An empty grid over the bounds the descriptor's space gives a grid (a box's own)."""
        low, high = descriptor.space.grid_bounds(descriptor=type(descriptor).__name__)
        return GridArchive(low, high, self.cells, genotype_example, extras_example)
