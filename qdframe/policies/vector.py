"""A black-box task's genotype: a plain vector of its solution's coordinates."""

from __future__ import annotations

from typing import ClassVar, Literal

import equinox as eqx
import jax
import jax.numpy as jnp
from jaxtyping import Array, Float

from ..core.config import PolicyConfig, TaskKind
from ..core.protocols import BlackBox
from ..core.types import Key


class VectorFactory(eqx.Module):
    """Draws solution vectors of a `BlackBox` task: all at ``low + (high - low) / 2``, or uniform in the box.

    Factories of equal bounds compare equal, so an experiment's seeds share one compiled draw.
    """

    low: tuple[float, ...] = eqx.field(static=True)
    high: tuple[float, ...] = eqx.field(static=True)
    init: Literal["centre", "uniform"] = eqx.field(static=True)

    def __call__(self, key: Key) -> Float[Array, " solution"]:
        """One solution drawn from ``key`` (``key`` unused for ``centre``)."""
        low, high = jnp.asarray(self.low), jnp.asarray(self.high)
        if self.init == "centre":
            return (low + high) / 2.0
        return jax.random.uniform(key, low.shape, minval=low, maxval=high)


class VectorConfig(PolicyConfig):
    """Solutions as vectors; ``centre`` starts every one at the box's centre (pyribs' ``x0`` of zeros)."""

    name: Literal["vector"] = "vector"
    tasks: ClassVar[tuple[TaskKind, ...]] = ("black-box",)
    init: Literal["centre", "uniform"] = "uniform"

    def build(self, env: BlackBox) -> VectorFactory:
        """A factory of the task's solutions."""
        low, high = env.solution_bounds
        return VectorFactory(tuple(low), tuple(high), self.init)
