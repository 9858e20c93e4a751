"""The occupancy-measure descriptor: how often a policy visits each region of (s, a).

Every valid state-action pair of a rollout is squashed into [-1, 1]^D with
``tanh`` and binned into the nearest of M fixed centroids (a CVT of the cube);
the counts, normalised over the valid steps, estimate the policy's occupancy
measure, a point on the probability simplex of M coordinates (section 3.2).
"""

from __future__ import annotations

from typing import ClassVar, Literal

import equinox as eqx
import jax
import jax.numpy as jnp
from jaxtyping import Array, Float
from pydantic import Field, PositiveInt, model_validator

from ..config import DescriptorConfig
from ..cvt import kmeans_centroids, nearest_centroid
from ..protocols import Env
from ..types import Descriptors, Key, Rollout
from ._fixed import AbstractFixedDescriptor

Parts = Literal["state-action", "state", "action"]


class Occupancy(AbstractFixedDescriptor):
    """Normalised visit counts of the ``bins`` centroids, pooled over repeats.

    With ``repeats = K`` the K rollouts of a policy are pooled before
    normalising, so the histogram estimates the occupancy measure from all of
    them (the aggregation the paper proposes for noisy tasks).
    """

    bins: Float[Array, "bins dim"]
    parts: Parts = eqx.field(static=True)
    chunk_size: int = eqx.field(static=True)
    lower: Float[Array, " descriptor"]
    upper: Float[Array, " descriptor"]
    space: ClassVar[Literal["simplex"]] = "simplex"

    def __init__(self, bins: Float[Array, "bins dim"], parts: Parts = "state-action", chunk_size: int = 1024):
        self.bins, self.parts, self.chunk_size = bins, parts, chunk_size
        self.lower = jnp.zeros(bins.shape[0])
        self.upper = jnp.ones(bins.shape[0])

    def __call__(self, state: None, rollout: Rollout, *, key: Key) -> Descriptors:
        """Occupancy histograms, one row per policy, each summing to 1."""
        points = jnp.tanh(_select(rollout, self.parts))
        batch, time, dim = points.shape
        bin_index = nearest_centroid(
            points.reshape(batch * time, dim), self.bins, chunk_size=self.chunk_size
        ).reshape(batch, time)
        counts = jax.vmap(lambda index, weight: jnp.zeros(self.size).at[index].add(weight))(
            bin_index, rollout.mask.astype(points.dtype)
        )
        pooled = jnp.sum(counts.reshape(-1, rollout.repeats, self.size), axis=1)
        return pooled / jnp.sum(pooled, axis=1, keepdims=True)


def _select(rollout: Rollout, parts: Parts) -> Float[Array, "batch time dim"]:
    if parts == "state":
        return rollout.observations
    if parts == "action":
        return rollout.actions
    return jnp.concatenate([rollout.observations, rollout.actions], axis=-1)


class OccupancyConfig(DescriptorConfig):
    """Occupancy measure over ``bins`` CVT bins of the squashed (state, action) cube."""

    name: Literal["occupancy"] = "occupancy"
    bins: PositiveInt = 501
    parts: Parts = "state-action"
    samples: PositiveInt = Field(default=50_000, description="uniform samples for the bins' k-means")
    chunk_size: PositiveInt = Field(default=1024, description="points per nearest-bin matrix product")

    @model_validator(mode="after")
    def _enough_samples(self) -> OccupancyConfig:
        if self.samples < self.bins:
            raise ValueError(f"samples ({self.samples}) must be at least bins ({self.bins})")
        return self

    def build(self, env: Env, *, key: Key) -> Occupancy:
        """Bins from k-means over uniform samples of the squashed cube of the chosen parts."""
        dim = {
            "state-action": env.observation_size + env.action_size,
            "state": env.observation_size,
            "action": env.action_size,
        }[self.parts]
        bins = kmeans_centroids(self.bins, -jnp.ones(dim), jnp.ones(dim), key=key, samples=self.samples)
        return Occupancy(bins=bins, parts=self.parts, chunk_size=self.chunk_size)
