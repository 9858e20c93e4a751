"""Centroidal Voronoi tessellations: centroid generators and nearest-centroid search.

Both the occupancy descriptor (bins of the state-action space) and the CVT
archive (niches of the descriptor space) tessellate with these functions, so
they live below both families, with the types of the search options their
configs share.
"""

from __future__ import annotations

import functools
from typing import Annotated, Literal

import jax
import jax.numpy as jnp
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
    n_points, n_centroids = points.shape[0], centroids.shape[0]
    chunk_size = min(chunk_size, n_points)
    n_chunks = -(-n_points // chunk_size)
    padded = jnp.pad(points, ((0, n_chunks * chunk_size - n_points), (0, 0)))
    squared_norms = jnp.sum(centroids**2, axis=1)[:, None]
    index = jnp.arange(n_centroids)[:, None]

    def nearest(chunk: Float[Array, "chunk dim"]) -> Int[Array, " chunk"]:
        distance = squared_norms - 2.0 * jnp.matmul(centroids, chunk.T, precision=jax.lax.Precision.HIGHEST)
        if search == "approximate":
            found = jax.lax.approx_min_k(distance, k=1, reduction_dimension=0, recall_target=recall_target)
            return found[1][0]
        closest = jnp.min(distance, axis=0, keepdims=True)
        return jnp.min(jnp.where(distance <= closest, index, n_centroids - 1), axis=0)

    chunks = padded.reshape(n_chunks, chunk_size, points.shape[1])
    return jax.lax.map(nearest, chunks).reshape(-1)[:n_points]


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


def _lloyd(
    points: Float[Array, "samples dim"], start: Float[Array, "centroids dim"], iterations: int
) -> Float[Array, "centroids dim"]:
    n = start.shape[0]

    def update(_, centroids):
        assignment = nearest_centroid(points, centroids)
        sums = jax.ops.segment_sum(points, assignment, num_segments=n)
        counts = jax.ops.segment_sum(jnp.ones(points.shape[0]), assignment, num_segments=n)
        return jnp.where(counts[:, None] > 0, sums / jnp.maximum(counts, 1.0)[:, None], centroids)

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
