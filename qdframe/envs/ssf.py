"""The self-similar function (SSF) of the QD suite (Salehi et al., 2022): a measure with widening plateaus.

The one measure of a point is its norm, except on a sequence of rings where it
stays at the ring's inner radius: rings ``k = 0, 1, ...`` of inner radius
``R_k = k^4 + k^2 + 2k + 1`` and width ``2k^3 + 1`` (``[1, 2]``, ``[5, 8]``, ``[25, 42]``,
``[97, 152]``, ...), each as wide as the stretch of growing measure before it. Fitness
is always 1. A search has to cross ever wider plateaus, where mutations change
nothing it can see, to reach the next stretch of new measures.

It follows QDax 0.5.0's ``SsfV0`` (``qdax.tasks.qd_suite``): the same measure (the radii
in closed form where QDax accumulates them in a loop; equal while below 2^24),
its measure bounds for a grid (``[0, 1000]``; the measure itself is unbounded) and no
clipping of solutions (its genotype is unbounded). ``dimension`` is QDax's
``param_size`` (QDax ships 1 and 2 and has no default; here 1). Where it differs: a
`BlackBox` needs a finite box to draw solutions from, so ``solution_bounds`` is
``[-1000 / sqrt(n), 1000 / sqrt(n)]^n``, the box whose points' measures all lie in
``[0, 1000]`` and reach 1000 at its corners; its centre is QDax's start, the origin.
"""

from __future__ import annotations

import math
from typing import ClassVar, Literal

import equinox as eqx
import jax
import jax.numpy as jnp
from jaxtyping import Array, Float
from pydantic import Field, PositiveInt

from ..core.config import EnvConfig, TaskKind
from ..core.types import Bounds, Fitness, TaskFacts

MEASURE_BOUND = 1000.0
"""QDax's upper bound of the measure for a grid: the measure is unbounded."""


def plateau_start(k: Float[Array, " batch"]) -> Float[Array, " batch"]:
    """Where ring ``k``'s plateau starts: ``k^4 + k^2 + 2k + 1`` (1, 5, 25, 97, 281, ...)."""
    return jnp.square(jnp.square(k)) + jnp.square(k) + 2.0 * k + 1.0


def plateau_end(k: Float[Array, " batch"]) -> Float[Array, " batch"]:
    """Where ring ``k``'s plateau ends: ``k^2 (k + 1)^2 + 2k + 2`` (2, 8, 42, 152, 410, ...)."""
    return jnp.square(k * (k + 1.0)) + 2.0 * k + 2.0


class SelfSimilarFunction(eqx.Module):
    """The SSF's measure of a point of ``dimension`` coordinates, fitness 1 (a `BlackBox`)."""

    dimension: int = eqx.field(static=True)

    @property
    def solution_bounds(self) -> Bounds:
        """``[-1000 / sqrt(n), 1000 / sqrt(n)]^n``: only where solutions are drawn, none is clipped."""
        half = MEASURE_BOUND / math.sqrt(self.dimension)
        return (-half,) * self.dimension, (half,) * self.dimension

    @property
    def measure_bounds(self) -> Bounds:
        """``[0, 1000]``, QDax's bounds for a grid; a grid puts larger measures in its last cell."""
        return (0.0,), (MEASURE_BOUND,)

    @property
    def facts(self) -> TaskFacts:
        """Solved at 1, the fitness of every solution (no elitism: the task is coverage alone).

        QD-score offset 0, QDax's ``qd_offset`` in its QD-suite runs: the QD score is the
        number of filled niches, as QDax's ``default_qd_metrics`` gives it.
        """
        return TaskFacts(solved_threshold=1.0, fitness_offset=0.0, fitness_max=1.0)

    def ring(self, norm: Float[Array, " batch"]) -> Float[Array, " batch"]:
        """The first ring whose plateau ends at or beyond ``norm``, as a float.

        Started two rings below the root of ``k (k + 1) = sqrt(norm)``, which is never past
        the answer, and stepped up to it: a few steps whatever the norm (none for an
        infinite or NaN one).
        """
        estimate = (jnp.sqrt(1.0 + 4.0 * jnp.sqrt(norm)) - 1.0) / 2.0
        start = jnp.maximum(jnp.floor(estimate) - 2.0, 0.0)

        def short(k: Array) -> Array:
            return plateau_end(k) < norm

        return jax.lax.while_loop(
            lambda k: jnp.any(short(k)), lambda k: jnp.where(short(k), k + 1.0, k), start
        )

    def evaluate(self, solutions: Float[Array, "batch solution"]) -> tuple[Fitness, Float[Array, "batch 1"]]:
        """Fitness 1 and the measure: the norm, or on a plateau the plateau's start."""
        norm = jnp.linalg.norm(solutions, axis=1)
        start = plateau_start(self.ring(norm))
        measure = jnp.where(norm < start, norm, start)
        return jnp.ones_like(norm), measure[:, None]


class SelfSimilarFunctionConfig(EnvConfig):
    """The SSF on ``dimension`` coordinates (QDax's ``param_size``)."""

    kind: ClassVar[TaskKind] = "black-box"
    name: Literal["ssf"] = "ssf"
    dimension: PositiveInt = Field(default=1, description="coordinates of a solution (QDax: param_size)")

    def build(self) -> SelfSimilarFunction:
        """The task."""
        return SelfSimilarFunction(self.dimension)
