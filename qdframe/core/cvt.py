"""Centroidal Voronoi tessellations: centroid generators and nearest-centroid search.

Both the occupancy descriptor (bins of the state-action space) and the CVT
archive (niches of the descriptor space) tessellate with these functions, so
they live below both families, with the types of the search options their
configs share.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from typing import Annotated, Literal

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float, Int
from pydantic import Field

from .types import Key

Search = Literal["exact", "approximate"]
"""`nearest_centroid`'s search: exact, or ``jax.lax.approx_min_k`` (TPU-KNN on a TPU)."""
RecallTarget = Annotated[float, Field(gt=0.0, le=1.0)]
"""``approx_min_k``'s recall target, as a config field: in (0, 1]."""


def nearest_centroid(
    points: Float[Array, "points dim"],
    centroids: Float[Array, "centroids dim"],
    *,
    chunk_size: int = 1024,
    search: Search = "exact",
    recall_target: float = 0.95,
) -> Int[Array, " points"]:
    """Index of the nearest centroid (Euclidean) of every point; ties go to the lower index (exact search).

    Distances are computed ``chunk_size`` points at a time as
    ``|c|^2 - 2 c.x`` (one matrix product per chunk), so memory stays at
    ``centroids x chunk_size`` however many points there are; nothing of size
    ``points x centroids x dim`` is ever built. The index is found as the
    smallest index attaining the chunk's minimum over centroids: two plain
    reductions, which XLA runs several times faster on CPU than ``argmin``'s
    paired (value, index) reduction. Centroids lie along the leading axis of
    each chunk's distances, so both reductions run over rows, element-wise
    across the chunk's points, which XLA's CPU backend vectorises (a reduction
    along the trailing axis it does not). The product runs at ``HIGHEST``
    precision (full float32 where a GPU would default to TF32), so that CPU and
    GPU assign the same bins; on CPU it costs nothing.

    ``search="approximate"`` picks the minimum of the same distances with
    ``jax.lax.approx_min_k`` (k=1, ``recall_target``): the TPU-KNN algorithm
    on a TPU, the paper's search. Off a TPU JAX hands it to XLA's fallback,
    which is exact: on CPU (JAX 0.10.2) k=1 compiles to one paired (value,
    index) ``reduce``, so each point gets an exact nearest centroid and, of
    tied ones, whichever the reduction keeps (the highest index, in a probe).
    ``benchmarks/approximate_centroids.py`` measures its recall and time.
    """
    squared_norms = jnp.sum(centroids**2, axis=1)[:, None]

    def nearest(chunk: Float[Array, "chunk dim"]) -> Int[Array, " chunk"]:
        distance = squared_norms - 2.0 * jnp.matmul(centroids, chunk.T, precision=jax.lax.Precision.HIGHEST)
        if search == "approximate":
            found = jax.lax.approx_min_k(distance, k=1, reduction_dimension=0, recall_target=recall_target)
            return found[1][0]
        return _first_minimum(distance, axis=0)

    return _by_chunks(nearest, points, chunk_size)


def _first_minimum(distance: Float[Array, "rows columns"], axis: int) -> Int[Array, " others"]:
    """The lowest index along ``axis`` attaining the minimum: two plain reductions (`nearest_centroid`)."""
    size = distance.shape[axis]
    closest = jnp.min(distance, axis=axis, keepdims=True)
    index = jax.lax.broadcasted_iota(jnp.int32, distance.shape, axis)
    return jnp.min(jnp.where(distance <= closest, index, size - 1), axis=axis)


def _by_chunks(
    nearest: Callable[[Float[Array, "chunk dim"]], Int[Array, " chunk"]],
    points: Float[Array, "points dim"],
    chunk_size: int,
) -> Int[Array, " points"]:
    """``nearest`` applied ``chunk_size`` points at a time (the last chunk padded), results in order."""
    n_points = points.shape[0]
    chunk_size = min(chunk_size, n_points)
    n_chunks = -(-n_points // chunk_size)
    padded = jnp.pad(points, ((0, n_chunks * chunk_size - n_points), (0, 0)))
    chunks = padded.reshape(n_chunks, chunk_size, points.shape[1])
    return jax.lax.map(nearest, chunks).reshape(-1)[:n_points]


CELLS_PER_SIDE = 10
"""`CellIndex`'s grid: 10 cells along each axis of the cube."""
MAX_CELLS = 10_000
"""The most cells `cell_index` builds: at 10 per side, up to four dimensions."""
CELL_MARGIN = 1e-4
"""How much nearer (in squared distance) another centroid must be for a cell to drop a candidate:
far above the float32 rounding of ``|c|^2 - 2 c.x`` in the cube, so no nearest centroid is dropped."""


class CellIndex(eqx.Module):
    """Exact nearest-centroid search in few dimensions, for points in the cube [-1, 1]^dim.

    A regular grid of ``per_side`` cells along each axis covers the cube; each
    cell lists, in index order, the centroids that can be nearest to one of its
    points: a centroid is dropped only if another one's farthest distance to the
    cell is shorter, by `CELL_MARGIN`, than its nearest. A point's distances are
    then computed to its cell's ``width`` candidates only, as ``|c|^2 - 2 c.x``
    summed coordinate by coordinate, and the lowest index attaining the minimum
    is kept: the centroid `nearest_centroid` finds, for a fraction of its work
    where cells hold few candidates. Slots past a cell's candidates hold an
    infinite norm.
    """

    candidates: Float[Array, "cells width dim"]
    squared_norms: Float[Array, "cells width"]
    indices: Int[Array, "cells width"]
    per_side: int = eqx.field(static=True)

    @property
    def width(self) -> int:
        """Candidate slots per cell (the most candidates any cell holds, or more once `widened`)."""
        return self.indices.shape[1]

    def nearest(self, points: Float[Array, "points dim"], *, chunk_size: int = 1024) -> Int[Array, " points"]:
        """The nearest centroid of every point (each in the cube), ``chunk_size`` points at a time."""
        dim = points.shape[1]
        strides = (self.per_side ** jnp.arange(dim - 1, -1, -1))[None, :]

        def nearest(chunk: Float[Array, "chunk dim"]) -> Int[Array, " chunk"]:
            position = jnp.floor((chunk + 1.0) * (self.per_side / 2)).astype(jnp.int32)
            cell = jnp.sum(jnp.clip(position, 0, self.per_side - 1) * strides, axis=1)
            candidates = jnp.take(self.candidates, cell, axis=0)
            products = candidates[..., 0] * chunk[:, None, 0]
            for axis in range(1, dim):
                products = products + candidates[..., axis] * chunk[:, None, axis]
            distance = jnp.take(self.squared_norms, cell, axis=0) - 2.0 * products
            slot = _first_minimum(distance, axis=1)
            return jnp.take_along_axis(jnp.take(self.indices, cell, axis=0), slot[:, None], axis=1)[:, 0]

        return _by_chunks(nearest, points, chunk_size)

    def widened(self, width: int) -> CellIndex:
        """The same index with ``width`` slots per cell (padding slots added), to stack with wider ones."""
        extra = width - self.width
        if extra < 0:
            raise ValueError(f"cannot narrow a cell index of width {self.width} to {width}")
        return CellIndex(
            candidates=jnp.pad(self.candidates, ((0, 0), (0, extra), (0, 0))),
            squared_norms=jnp.pad(self.squared_norms, ((0, 0), (0, extra)), constant_values=jnp.inf),
            indices=jnp.pad(self.indices, ((0, 0), (0, extra)), constant_values=0),
            per_side=self.per_side,
        )


def cell_index(centroids: Float[Array, "centroids dim"], per_side: int = CELLS_PER_SIDE) -> CellIndex | None:
    """The `CellIndex` of ``centroids``, or ``None`` where it would exceed `MAX_CELLS` cells.

    ``None`` too for traced centroids (a build under ``jax.eval_shape``, sizing
    a run's state): the candidates depend on the centroids' values.

    Built once, on the host, in float64: a squared distance to a box is a sum
    over axes, so each axis's table (cell along it x centroid) is summed over
    the grid for every centroid's nearest and farthest squared distance to
    every cell.
    """
    if isinstance(centroids, jax.core.Tracer) or per_side ** centroids.shape[1] > MAX_CELLS:
        return None
    points = np.asarray(centroids, np.float64)
    n_centroids, dim = points.shape
    edges = np.linspace(-1.0, 1.0, per_side + 1)
    low, high = edges[:-1, None, None], edges[1:, None, None]  # cell along an axis x centroid x axis
    nearest_parts = np.maximum(np.maximum(low - points, points - high), 0.0) ** 2
    farthest_parts = np.maximum(np.abs(points - low), np.abs(points - high)) ** 2

    def over_grid(parts: np.ndarray) -> np.ndarray:
        """Sum of the axes' parts for every cell (row-major over the grid) and centroid."""
        total = np.zeros((1, n_centroids))
        for axis in range(dim):
            total = (total[:, None, :] + parts[None, :, :, axis]).reshape(-1, n_centroids)
        return total

    nearest, farthest = over_grid(nearest_parts), over_grid(farthest_parts)
    keep = nearest <= farthest.min(axis=1, keepdims=True) + CELL_MARGIN
    width = int(keep.sum(axis=1).max())
    # Each cell's candidates first, in index order (a stable sort of "dropped"), then padding.
    order = np.argsort(~keep, axis=1, kind="stable")[:, :width]
    filled = np.take_along_axis(keep, order, axis=1)
    # The norms in float32, summed in axis order as nearest_centroid's are: both find the same distances.
    squared_norms = np.sum(np.asarray(centroids, np.float32) ** 2, axis=1)
    norms = np.where(filled, squared_norms[order], np.inf)
    return CellIndex(
        candidates=jnp.asarray(np.where(filled[..., None], points[order], 0.0), jnp.float32),
        squared_norms=jnp.asarray(norms, jnp.float32),
        indices=jnp.asarray(np.where(filled, order, 0), jnp.int32),
        per_side=per_side,
    )


@functools.partial(jax.jit, static_argnums=0, static_argnames=("samples", "iterations"))
def kmeans_centroids(
    n_centroids: int,
    lower: Float[Array, " dim"],
    upper: Float[Array, " dim"],
    *,
    key: Key,
    samples: int = 50_000,
    iterations: int = 30,
) -> Float[Array, "centroids dim"]:
    """A CVT of the box ``[lower, upper]``: Lloyd's k-means over uniform samples.

    As in CVT-MAP-Elites: draw ``samples`` uniform points, start from
    ``n_centroids`` of them, and alternate assignment and mean updates for a
    fixed number of ``iterations`` (a cluster that loses all its points keeps
    its previous centroid). One compiled program per size: drawn eagerly, the
    samples alone took a compile of their own.
    """
    if samples < n_centroids:
        raise ValueError(f"k-means needs at least as many samples ({samples}) as centroids ({n_centroids})")
    points = jax.random.uniform(key, (samples, lower.shape[0]), minval=lower, maxval=upper)
    return _lloyd(points, points[:n_centroids], iterations)


def fitted_centroids(
    points: Float[Array, "points dim"],
    weights: Float[Array, " points"],
    n_centroids: int,
    *,
    key: Key,
    iterations: int = 30,
) -> Float[Array, "centroids dim"]:
    """A CVT fitted to where ``points`` lie: Lloyd's k-means over them, each counted ``weights`` times.

    Starts from ``n_centroids`` distinct points drawn in proportion to their
    weights (points of weight 0, such as steps after an episode ended, are drawn
    only where fewer than ``n_centroids`` weigh more), then alternates
    assignment and weighted means as `kmeans_centroids` does.
    """
    start = jax.random.choice(
        key, points.shape[0], (n_centroids,), replace=False, p=weights / jnp.sum(weights)
    )
    return _lloyd(points, points[start], iterations, weights)


def _lloyd(
    points: Float[Array, "samples dim"],
    start: Float[Array, "centroids dim"],
    iterations: int,
    weights: Float[Array, " samples"] | None = None,
) -> Float[Array, "centroids dim"]:
    n = start.shape[0]
    weighted = points if weights is None else points * weights[:, None]
    counted = jnp.ones(points.shape[0]) if weights is None else weights

    def update(_, centroids):
        assignment = nearest_centroid(points, centroids)
        sums = jax.ops.segment_sum(weighted, assignment, num_segments=n)
        counts = jax.ops.segment_sum(counted, assignment, num_segments=n)
        return jnp.where(counts[:, None] > 0, sums / jnp.where(counts > 0, counts, 1.0)[:, None], centroids)

    return jax.lax.fori_loop(0, iterations, update, start)


@functools.partial(jax.jit, static_argnums=(0, 1), static_argnames="alpha")
def dirichlet_centroids(
    n_centroids: int, dim: int, *, key: Key, alpha: float
) -> Float[Array, "centroids dim"]:
    """Centroids on the probability simplex of ``dim`` coordinates.

    Dirichlet(1) is the uniform distribution on the simplex, so these samples
    spread niches evenly over the space of occupancy measures (the paper's
    second tessellation).
    """
    return jax.random.dirichlet(key, jnp.full((dim,), alpha), (n_centroids,))
