"""Deceptive evolvability of the QD suite (Salehi et al., 2022): a measure that is two Gaussian bumps.

The one measure of a point ``x`` is ``N(x; mu_1, sigma_1) + beta N(x; mu_2, sigma_2)``,
two isotropic normal densities; fitness is always 1. Measures up to the narrow
bump's peak lie on both bumps' slopes, those above it (up to the wide, ``beta``-weighted
bump's higher peak) only near the wide bump's mean: from the saddle point between
them (where QDax starts), the narrow bump, where the measure changes fastest and
which so looks the more evolvable, is the deceptive way.

It follows QDax 0.5.0's ``DeceptiveEvolvabilityV0`` (``qdax.tasks.qd_suite``): its
parameters and defaults (means ``(50, 125)`` and ``(150, 125)``, ``sigma_1 = sqrt 70``,
``sigma_2 = sqrt 1000``, ``beta = 20``), its genotype bounds (the means' coordinates
+- 3 sigma, one interval for every axis) and its measure bounds (0 to the larger of
the measures at the two means). Where it differs: a solution outside the genotype
bounds is scored as the nearest one inside them (clipped), as QDax's QD-suite test
clips its offspring there (the iso-line variation's ``minval``, ``maxval``) while
qdframe's emitters do not clip; the constants are computed in double precision
(QDax's in float32); and the start is the vector policy's (the box's centre or
uniform draws), not the saddle point.
"""

from __future__ import annotations

import math
from typing import ClassVar, Literal

import equinox as eqx
import jax.numpy as jnp
from jaxtyping import Array, Float
from pydantic import Field, NonNegativeFloat, PositiveFloat, model_validator

from ..core.config import EnvConfig, TaskKind
from ..core.types import Bounds, Fitness, TaskFacts


def normal_density(squared_distance: float, sigma: float, dimension: int) -> float:
    """The isotropic normal density at ``squared_distance`` from its mean, in double precision."""
    return math.exp(-0.5 * squared_distance / sigma**2) * (2.0 * math.pi * sigma**2) ** (-dimension / 2)


class DeceptiveEvolvability(eqx.Module):
    """``N(x; mu_1, sigma_1) + beta N(x; mu_2, sigma_2)`` as the one measure, fitness 1 (a `BlackBox`)."""

    mu_1: tuple[float, ...] = eqx.field(static=True)
    sigma_1: float = eqx.field(static=True)
    beta: float = eqx.field(static=True)
    mu_2: tuple[float, ...] = eqx.field(static=True)
    sigma_2: float = eqx.field(static=True)

    @property
    def dimension(self) -> int:
        """That of the means."""
        return len(self.mu_1)

    def measure_at(self, point: tuple[float, ...]) -> float:
        """The measure at ``point``, in double precision."""

        def density(mu: tuple[float, ...], sigma: float) -> float:
            squared = sum((x - m) ** 2 for x, m in zip(point, mu, strict=True))
            return normal_density(squared, sigma, self.dimension)

        return density(self.mu_1, self.sigma_1) + self.beta * density(self.mu_2, self.sigma_2)

    @property
    def solution_bounds(self) -> Bounds:
        """From the lowest coordinate of a mean less 3 sigma to the highest plus 3 sigma, on every axis."""
        low = min(min(self.mu_1) - 3 * self.sigma_1, min(self.mu_2) - 3 * self.sigma_2)
        high = max(max(self.mu_1) + 3 * self.sigma_1, max(self.mu_2) + 3 * self.sigma_2)
        return (low,) * self.dimension, (high,) * self.dimension

    @property
    def measure_bounds(self) -> Bounds:
        """From 0 to the larger of the measures at the two means."""
        return (0.0,), (max(self.measure_at(self.mu_1), self.measure_at(self.mu_2)),)

    @property
    def facts(self) -> TaskFacts:
        """Solved at 1, the fitness of every solution (no elitism: the task is coverage alone).

        QD-score offset 0, QDax's ``qd_offset`` in its QD-suite runs: the QD score is the
        number of filled niches, as QDax's ``default_qd_metrics`` gives it.
        """
        return TaskFacts(solved_threshold=1.0, fitness_offset=0.0, fitness_max=1.0)

    def density(
        self, points: Float[Array, "batch solution"], mu: tuple[float, ...], sigma: float
    ) -> Float[Array, " batch"]:
        """The normal density of mean ``mu`` and standard deviation ``sigma`` at each point."""
        squared = jnp.sum(jnp.square(points - jnp.asarray(mu, points.dtype)[None, :]), axis=1)
        return jnp.exp(-0.5 * squared / sigma**2) * (2.0 * math.pi * sigma**2) ** (-self.dimension / 2)

    def evaluate(self, solutions: Float[Array, "batch solution"]) -> tuple[Fitness, Float[Array, "batch 1"]]:
        """Fitness 1 and the measure of each (clipped) solution."""
        (low, *_), (high, *_) = self.solution_bounds
        points = jnp.clip(solutions, low, high)
        measure = self.density(points, self.mu_1, self.sigma_1) + self.beta * self.density(
            points, self.mu_2, self.sigma_2
        )
        return jnp.ones_like(measure), measure[:, None]


class DeceptiveEvolvabilityConfig(EnvConfig):
    """Deceptive evolvability with QDax's parameters; the genotype has as many coordinates as a mean."""

    kind: ClassVar[TaskKind] = "black-box"
    name: Literal["deceptive-evolvability"] = "deceptive-evolvability"
    mu_1: tuple[float, ...] = Field(default=(50.0, 125.0), min_length=1, description="the narrow bump's mean")
    sigma_1: PositiveFloat = Field(
        default=math.sqrt(70.0), description="the narrow bump's standard deviation"
    )
    beta: NonNegativeFloat = Field(default=20.0, description="the weight of the wide bump")
    mu_2: tuple[float, ...] = Field(default=(150.0, 125.0), min_length=1, description="the wide bump's mean")
    sigma_2: PositiveFloat = Field(default=math.sqrt(1e3), description="the wide bump's standard deviation")

    @model_validator(mode="after")
    def _means_of_one_size(self) -> DeceptiveEvolvabilityConfig:
        if len(self.mu_1) != len(self.mu_2):
            raise ValueError(
                f"mu_2: needs as many coordinates as mu_1 ({len(self.mu_1)}), got {len(self.mu_2)}"
            )
        return self

    def build(self) -> DeceptiveEvolvability:
        """The task."""
        return DeceptiveEvolvability(self.mu_1, self.sigma_1, self.beta, self.mu_2, self.sigma_2)
