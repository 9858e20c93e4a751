"""The occupancy-measure descriptor: how often a policy visits each region of (s, a).

Every valid state-action pair of a rollout is mapped into [-1, 1]^D and binned
into the nearest of M fixed centroids (a CVT of the cube); the counts,
normalised over the valid steps, estimate the policy's occupancy measure, a
point on the probability simplex of M coordinates (section 3.2). As in the
paper (section 4.1), ``tanh`` casts only the coordinates the task declares
unbounded; a bounded one is mapped affinely from its ``[low, high]``, so that
positions in an arena and ``tanh`` actions reach the cube's faces instead of
being packed into [-0.76, 0.76].
"""

from __future__ import annotations

from typing import ClassVar, Literal

import equinox as eqx
import jax
import jax.numpy as jnp
from jaxtyping import Array, Bool, Float, Int
from pydantic import Field, PositiveInt, model_validator

from ..core.config import DescriptorConfig
from ..core.cvt import (
    CellIndex,
    RecallTarget,
    Search,
    cell_index,
    fitted_centroids,
    kmeans_centroids,
    nearest_centroid,
)
from ..core.protocols import Archive, Env
from ..core.spaces import Simplex
from ..core.types import Bounds, Descriptors, Evaluation, Key, Keys, Rollout
from ._cube import Squash, checked_bounds, to_cube
from ._fixed import AbstractFixedDescriptor

Parts = Literal["state-action", "state", "action"]
Prior = Literal["uniform", "first-population"]

BINNING_OPTIONS = ("parts", "squash", "chunk_size", "search", "recall_target", "discount")
"""The options an `Occupancy` takes beside its bins and bounds, named alike in its config."""


class Occupancy(AbstractFixedDescriptor):
    """Normalised visit counts of the ``bins`` centroids, pooled over repeats.

    With ``repeats = K`` the K rollouts of a policy are pooled before
    normalising, so the histogram estimates the occupancy measure from all of
    them (the aggregation the paper proposes for noisy tasks). ``bounds`` are
    the task's ``(low, high)`` of the binned coordinates (``-inf`` / ``inf``
    where unbounded); ``squash`` says how they reach the bins' cube (`to_cube`);
    ``chunk_size``, ``search`` and ``recall_target`` are `nearest_centroid`'s.
    Where the pairs surely lie in the cube (any ``squash`` but ``none``), an
    exact search in four dimensions or fewer goes through a `CellIndex` of the
    bins, which finds the same bins with a fraction of the distances; it is
    built from ``bins`` here, so new bins make a new descriptor.

    ``discount`` below 1 weighs step ``t`` by ``discount ** t`` before
    normalising: the discounted occupancy measure of RL,
    ``(1 - gamma) sum_t gamma^t P(s_t, a_t)``, estimated from truncated
    episodes; 1 counts every step alike, as the paper does.
    """

    bins: Float[Array, "bins dim"]
    bounds: tuple[Float[Array, " dim"], Float[Array, " dim"]]
    parts: Parts = eqx.field(static=True)
    squash: Squash = eqx.field(static=True)
    chunk_size: int = eqx.field(static=True)
    search: Search = eqx.field(static=True)
    recall_target: float = eqx.field(static=True)
    discount: float = eqx.field(static=True)
    cells: CellIndex | None
    space: Simplex

    def __init__(
        self,
        bins: Float[Array, "bins dim"],
        bounds: Bounds | tuple[Float[Array, " dim"], Float[Array, " dim"]],
        parts: Parts,
        squash: Squash,
        chunk_size: int,
        search: Search,
        recall_target: float,
        discount: float,
    ):
        self.bins, self.parts, self.squash, self.chunk_size = bins, parts, squash, chunk_size
        self.search, self.recall_target, self.discount = search, recall_target, discount
        self.bounds = (jnp.asarray(bounds[0]), jnp.asarray(bounds[1]))
        self.cells = cell_index(bins) if search == "exact" and squash != "none" else None
        self.space = Simplex(bins.shape[0], support=bins)

    def to_cube(self, points: Float[Array, "points dim"]) -> Float[Array, "points dim"]:
        """Points in the bins' cube [-1, 1]^dim, as ``squash`` says (`to_cube`)."""
        return to_cube(points, self.bounds, self.squash)

    def cube_points(self, rollout: Rollout) -> Float[Array, "steps dim"]:
        """Every step's binned coordinates (``parts``) in the bins' cube, valid or not, rollout by rollout."""
        points = _select(rollout, self.parts)
        return self.to_cube(points.reshape(-1, points.shape[-1]))

    def nearest_bins(self, points: Float[Array, "points dim"]) -> Int[Array, " points"]:
        """The bin of each point of the cube: through the cell index where there is one."""
        if self.cells is not None:
            return self.cells.nearest(points, chunk_size=self.chunk_size)
        return nearest_centroid(
            points,
            self.bins,
            chunk_size=self.chunk_size,
            search=self.search,
            recall_target=self.recall_target,
        )

    def bin_indices(self, rollout: Rollout) -> Int[Array, "batch time"]:
        """The bin of every step's pair, valid or not."""
        return self.nearest_bins(self.cube_points(rollout)).reshape(rollout.mask.shape)

    def __call__(self, state: None, rollout: Rollout, *, keys: Keys) -> Descriptors:
        """Occupancy histograms, one row per policy, each summing to 1."""
        index, weights = self.bin_indices(rollout), self.step_weights(rollout)
        return histograms(
            index.reshape(rollout.policies, -1), weights.reshape(rollout.policies, -1), self.size
        )

    def with_bins(self, bins: Float[Array, "bins dim"]) -> Occupancy:
        """The same descriptor over other ``bins`` (traced ones are searched without a cell index)."""
        return Occupancy(bins, self.bounds, **{name: getattr(self, name) for name in BINNING_OPTIONS})

    def step_weights(self, rollout: Rollout) -> Float[Array, "batch time"]:
        """What each step adds to its bin: 0 after the episode ended, ``discount ** t`` before."""
        valid = rollout.mask.astype(self.bins.dtype)
        if self.discount == 1.0:
            return valid
        return valid * self.discount ** jnp.arange(valid.shape[1], dtype=valid.dtype)[None, :]


class FittedOccupancy(eqx.Module):
    """`Occupancy` over bins fitted to the first population's pairs: a prior of where pairs fall.

    Uniform bins spend most of their resolution where no policy goes; these
    are Lloyd's k-means over the (cube-mapped) state-action pairs of the first
    population's rollouts, so they are dense where random policies go and the
    few far bins take the rest. They are the learned state, fitted once in
    ``init`` and never updated (so the archive is never re-described); each
    elite keeps its pairs (``features``) all the same, as the protocol asks of
    a learned descriptor. ``occupancy`` holds the binning rules (its uniform
    bins start nothing; only their number counts). Its space has no bin
    positions, since they are only known once fitted: an earth mover's archive
    refuses it.
    """

    occupancy: Occupancy
    space: Simplex
    learned: ClassVar[bool] = True

    def __init__(self, occupancy: Occupancy):
        self.occupancy, self.space = occupancy, Simplex(occupancy.size)

    @property
    def size(self) -> int:
        """Number of bins."""
        return self.space.size

    def features(self, rollout: Rollout) -> dict[str, Array]:
        """Each policy's cube-mapped pairs over all its repeats (``points``) and their step ``weights``."""
        cube = self.occupancy.cube_points(rollout)
        weights = self.occupancy.step_weights(rollout)
        return {
            "points": cube.reshape(rollout.policies, -1, cube.shape[-1]),
            "weights": weights.reshape(rollout.policies, -1),
        }

    def init(self, features: dict[str, Array], *, key: Key) -> Float[Array, "bins dim"]:
        """The bins: k-means over every valid pair of the first population, weighed by step."""
        points, weights = features["points"], features["weights"]
        flat = points.reshape(-1, points.shape[-1])
        return fitted_centroids(flat, weights.reshape(-1), self.size, key=key)

    def __call__(self, state: Float[Array, "bins dim"], rollout: Rollout, *, keys: Keys) -> Descriptors:
        """`Occupancy`'s histograms over the fitted bins."""
        return self.occupancy.with_bins(state)(None, rollout, keys=keys)

    def describe(self, state: Float[Array, "bins dim"], features: dict[str, Array]) -> Descriptors:
        """Histograms of stored pairs over the fitted bins."""
        points, weights = features["points"], features["weights"]
        index = self.occupancy.with_bins(state).nearest_bins(points.reshape(-1, points.shape[-1]))
        return histograms(index.reshape(weights.shape), weights, self.size)

    def update(
        self,
        state: Float[Array, "bins dim"],
        archive: Archive,
        evaluation: Evaluation,
        *,
        generation: Int[Array, ""],
        key: Key,
    ) -> tuple[Float[Array, "bins dim"], Bool[Array, ""]]:
        """The bins stay as fitted: never a change."""
        return state, jnp.zeros((), bool)


def histograms(
    index: Int[Array, "policies steps"], weights: Float[Array, "policies steps"], size: int
) -> Descriptors:
    """Each row's ``weights`` added up per bin ``index`` and normalised: one histogram per policy."""
    counts = jax.vmap(lambda row, weight: jnp.zeros(size, weights.dtype).at[row].add(weight))(index, weights)
    return counts / jnp.sum(counts, axis=1, keepdims=True)


def _select(rollout: Rollout, parts: Parts) -> Float[Array, "batch time dim"]:
    if parts == "state":
        return rollout.observations
    if parts == "action":
        return rollout.actions
    return jnp.concatenate([rollout.observations, rollout.actions], axis=-1)


def _bounds(env: Env, parts: Parts) -> Bounds:
    """The task's bounds of the binned coordinates, checked against its sizes."""
    (observation_low, observation_high), (action_low, action_high) = env.observation_bounds, env.action_bounds
    low, high, size = {
        "state-action": (
            observation_low + action_low,
            observation_high + action_high,
            env.observation_size + env.action_size,
        ),
        "state": (observation_low, observation_high, env.observation_size),
        "action": (action_low, action_high, env.action_size),
    }[parts]
    return checked_bounds(low, high, size, parts)


class OccupancyConfig(DescriptorConfig):
    """Occupancy measure over ``bins`` CVT bins of the squashed (state, action) cube.

    ``search`` and ``recall_target`` choose how a pair's bin is found
    (`nearest_centroid`); the bins' k-means itself stays exact.
    """

    name: Literal["occupancy"] = "occupancy"
    bins: PositiveInt = 501
    parts: Parts = "state-action"
    squash: Squash = Field(
        default="unbounded",
        description="tanh on all coordinates, on the unbounded ones only (the paper's), or none",
    )
    samples: PositiveInt = Field(default=50_000, description="uniform samples for the bins' k-means")
    chunk_size: PositiveInt = Field(default=1024, description="points per nearest-bin matrix product")
    search: Search = "exact"
    recall_target: RecallTarget = 0.95
    discount: float = Field(
        default=1.0, gt=0.0, le=1.0, description="weight gamma^t of step t; 1 counts every step alike"
    )
    prior: Prior = Field(
        default="uniform",
        description="bins spread over the cube (the paper's) or fitted to the first population's pairs",
    )

    @model_validator(mode="after")
    def _enough_samples(self) -> OccupancyConfig:
        if self.samples < self.bins:
            raise ValueError(f"samples ({self.samples}) must be at least bins ({self.bins})")
        return self

    def build(self, env: Env, *, key: Key) -> Occupancy | FittedOccupancy:
        """Bins from k-means over uniform samples of the cube [-1, 1]^D of the chosen parts, or,
        with ``prior: first-population``, fitted at the run's start (`FittedOccupancy`)."""
        bounds = _bounds(env, self.parts)
        dim = len(bounds[0])
        bins = kmeans_centroids(self.bins, -jnp.ones(dim), jnp.ones(dim), key=key, samples=self.samples)
        uniform = Occupancy(bins, bounds, **{name: getattr(self, name) for name in BINNING_OPTIONS})
        return uniform if self.prior == "uniform" else FittedOccupancy(uniform)
