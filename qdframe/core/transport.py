"""Earth mover's distances between histograms over one fixed set of bins (occupancy measures).

``W1(p, q)`` is the least cost of moving the mass of ``p`` onto ``q``, where
moving a unit from bin ``i`` to bin ``j`` costs the Euclidean distance of their
centroids: unlike a Euclidean distance between the histograms, it knows that
neighbouring bins are close. Three ways to compute it:

- `exact_wasserstein`: the linear program, solved on the host (SciPy's HiGHS)
  over the bins the two histograms use; the ground truth on small cases;
- `sinkhorn_wasserstein`: ott-jax's Sinkhorn, the entropic approximation that
  converges to ``W1`` as ``epsilon`` shrinks; jittable, the reference at scale;
- `SlicedWasserstein`: the fast path. Along a direction ``theta`` the bins'
  projections are points on a line, where ``W1`` is exact and cheap: the
  distance between the two cumulative histograms, weighed by the gaps between
  consecutive projections. It is averaged over fixed random directions and
  divided by ``E|theta_1|``, so it equals ``W1`` for a translation and never
  exceeds it in expectation (a projection shortens every move). Each
  histogram is embedded once (`SlicedWasserstein.embed`), after which the
  distance is an L1 distance, which archives search like any other.
"""

from __future__ import annotations

import math

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float, Int
from scipy import sparse
from scipy.optimize import linprog
from scipy.spatial.distance import cdist

from .types import Key

Histograms = Float[Array, "batch bins"]


def exact_wasserstein(
    p: Float[np.ndarray, " bins"], q: Float[np.ndarray, " bins"], support: Float[np.ndarray, "bins dim"]
) -> float:
    """``W1(p, q)`` with the bins at ``support``: the transport linear program, solved exactly.

    Only bins that hold mass enter the program (``p > 0`` rows, ``q > 0`` columns),
    so sparse histograms stay small; each is normalised to sum to 1 first.
    """
    p, q, support = np.asarray(p, np.float64), np.asarray(q, np.float64), np.asarray(support, np.float64)
    rows, columns = np.flatnonzero(p > 0), np.flatnonzero(q > 0)
    cost = cdist(support[rows], support[columns])
    n, m = cost.shape
    supply = sparse.kron(sparse.eye(n), np.ones((1, m)))  # row i of the plan sums to p_i
    demand = sparse.kron(np.ones((1, n)), sparse.eye(m))  # column j to q_j
    result = linprog(
        cost.ravel(),
        A_eq=sparse.vstack([supply, demand]).tocsr(),
        b_eq=np.concatenate([p[rows] / p[rows].sum(), q[columns] / q[columns].sum()]),
        bounds=(0, None),
        method="highs",
    )
    if not result.success:
        raise ValueError(f"the transport program failed: {result.message}")
    return float(result.fun)


def sinkhorn_wasserstein(
    p: Float[Array, " bins"],
    q: Float[Array, " bins"],
    support: Float[Array, "bins dim"],
    *,
    epsilon: float = 1e-3,
    max_iterations: int = 5000,
) -> Float[Array, ""]:
    """The transport cost ``<P, C>`` of Sinkhorn's plan ``P`` between ``p`` and ``q`` (ott-jax).

    ``C`` holds the Euclidean distances between the bins at ``support``;
    ``epsilon`` is the entropic regularisation, absolute, in the units of ``C``.
    Solved in log space, so that bins without mass are allowed.
    """
    from ott.geometry import costs, pointcloud
    from ott.problems.linear import linear_problem
    from ott.solvers.linear import sinkhorn

    # ott broadcasts and promotes implicitly, which qdframe's tests forbid
    with jax.numpy_rank_promotion("allow"), jax.numpy_dtype_promotion("standard"):
        geometry = pointcloud.PointCloud(support, support, cost_fn=costs.Euclidean(), epsilon=epsilon)
        solver = sinkhorn.Sinkhorn(max_iterations=max_iterations, threshold=1e-6)
        output = solver(linear_problem.LinearProblem(geometry, a=p, b=q))
        return jnp.sum(output.matrix * geometry.cost_matrix)


def mean_absolute_projection(dim: int) -> float:
    """``E|theta_1|``, ``theta`` uniform on the unit sphere of ``R^dim``: what projecting keeps of a move."""
    return math.exp(math.lgamma(dim / 2) - math.lgamma((dim + 1) / 2)) / math.sqrt(math.pi)


class SlicedWasserstein(eqx.Module):
    """The sliced earth mover's distance over bins at ``support``, along ``directions`` fixed directions.

    ``order[l]`` sorts the bins along direction ``l`` and ``gaps[l]`` holds the
    distances between consecutive projections, already divided by
    ``directions * E|theta_1|`` (`mean_absolute_projection`), so that the L1
    distance between two `embed`-dings is the distance itself.
    """

    order: Int[Array, "directions bins"]
    gaps: Float[Array, "directions steps"]

    def __init__(self, support: Float[Array, "bins dim"], directions: int, *, key: Key):
        theta = jax.random.normal(key, (directions, support.shape[1]))
        theta = theta / jnp.linalg.norm(theta, axis=1, keepdims=True)
        projected = jnp.matmul(theta, support.T, precision=jax.lax.Precision.HIGHEST)
        self.order = jnp.argsort(projected, axis=1)
        line = jnp.take_along_axis(projected, self.order, axis=1)
        self.gaps = jnp.diff(line, axis=1) / (directions * mean_absolute_projection(support.shape[1]))

    @property
    def size(self) -> int:
        """Coordinates of an embedding: ``directions * (bins - 1)``."""
        return self.gaps.size

    def embed(self, histograms: Histograms) -> Float[Array, "batch embedding"]:
        """Each histogram's cumulative masses along every direction, weighed by the gaps."""
        cumulative = jnp.cumsum(histograms[:, self.order], axis=-1)[..., :-1]
        return (cumulative * self.gaps[None]).reshape(histograms.shape[0], -1)

    def __call__(self, p: Histograms, q: Histograms) -> Float[Array, " batch"]:
        """The distance between each row of ``p`` and the same row of ``q``."""
        return jnp.sum(jnp.abs(self.embed(p) - self.embed(q)), axis=1)


def nearest_l1(
    points: Float[Array, "points embedding"], others: Float[Array, "others embedding"], *, chunk_size: int
) -> Int[Array, " points"]:
    """The row of ``others`` nearest to each point in L1 distance (the lowest index among equals).

    ``chunk_size`` points at a time, so that at most ``chunk_size x others x
    embedding`` differences exist at once.
    """

    def nearest(point: Float[Array, " embedding"]) -> Int[Array, ""]:
        return jnp.argmin(jnp.sum(jnp.abs(others - point[None, :]), axis=1))

    return jax.lax.map(nearest, points, batch_size=min(chunk_size, points.shape[0]))
