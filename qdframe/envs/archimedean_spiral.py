"""The Archimedean spiral of the QD suite (Salehi et al., 2022): one number placed along a spiral.

A solution is one coordinate, either the angle ``theta`` on the spiral
``amplitude * theta * (cos theta, sin theta)``, ``0 <= theta <= alpha * pi``, or the
arc length travelled along it from the centre; the measures are either the point's
``(x, y)`` (``euclidean``) or its arc length (``geodesic``). Fitness is always 1: the
task measures how evenly an algorithm covers a measure space whose map from the
genotype stretches unevenly (angle to arc length) or winds (to the plane, where
neighbouring turns lie close together but far apart along the spiral).

It follows QDax 0.5.0's ``ArchimedeanSpiralV0`` (``qdax.tasks.qd_suite``): its
parameters and defaults, its genotype and descriptor bounds, and the bisection it
inverts the arc length with (``precision`` defaults to ``alpha * pi / 1e7``); the four
pairings are QDax's four ``archimedean_spiral_v0_*`` tasks. Where it differs: a
solution outside the genotype bounds is scored as the nearest one inside them
(clipped), as QDax's QD-suite test clips its offspring there (the iso-line variation's
``minval``, ``maxval``) while qdframe's emitters do not clip; the bounds are computed
in double precision (QDax's in float32); and the bisection also stops where its
interval holds no float32 (see `ArchimedeanSpiral.angle_of`).
"""

from __future__ import annotations

import math
from typing import ClassVar, Literal

import equinox as eqx
import jax
import jax.numpy as jnp
from jaxtyping import Array, Float
from pydantic import Field, PositiveFloat

from ..core.config import EnvConfig, TaskKind
from ..core.types import Bounds, Fitness, TaskFacts

Parameterization = Literal["angle", "arc-length"]
"""What a solution's one coordinate is: the angle on the spiral, or the arc length along it."""

SpiralMeasures = Literal["euclidean", "geodesic"]
"""The measures: the point's ``(x, y)``, or its arc length from the centre."""


def spiral_arc_length(angle: float, amplitude: float) -> float:
    """Arc length of the spiral from the centre to ``angle``, in double precision (for the bounds)."""
    return amplitude / 2.0 * (angle * math.sqrt(1.0 + angle * angle) + math.asinh(angle))


class ArchimedeanSpiral(eqx.Module):
    """The spiral ``amplitude theta (cos theta, sin theta)``, ``0 <= theta <= alpha pi`` (a `BlackBox`).

    Fitness is always 1. A solution is ``[theta]`` (``angle``) or ``[s]``, the arc
    length (``arc-length``), clipped to its bounds; the measures are the point
    (``euclidean``, in ``[-r, r]^2`` with ``r = amplitude alpha pi``) or its arc
    length (``geodesic``). An arc length is turned into an angle by bisection on
    ``[0, alpha pi]`` until the interval is at most ``precision`` wide.
    """

    parameterization: Parameterization = eqx.field(static=True)
    measures: SpiralMeasures = eqx.field(static=True)
    amplitude: float = eqx.field(static=True)
    alpha: float = eqx.field(static=True)
    precision: float = eqx.field(static=True)

    @property
    def max_angle(self) -> float:
        """Where the spiral ends: ``alpha * pi``."""
        return self.alpha * math.pi

    @property
    def dimension(self) -> int:
        """One coordinate: an angle or an arc length."""
        return 1

    @property
    def solution_bounds(self) -> Bounds:
        """``[0, alpha pi]`` for an angle, ``[0, arc length at alpha pi]`` for an arc length."""
        if self.parameterization == "angle":
            return (0.0,), (self.max_angle,)
        return (0.0,), (spiral_arc_length(self.max_angle, self.amplitude),)

    @property
    def measure_bounds(self) -> Bounds:
        """``[-r, r]^2``, ``r = amplitude alpha pi`` (``euclidean``); ``[0, arc length]`` (``geodesic``)."""
        if self.measures == "euclidean":
            reach = self.amplitude * self.max_angle
            return (-reach, -reach), (reach, reach)
        return (0.0,), (spiral_arc_length(self.max_angle, self.amplitude),)

    @property
    def facts(self) -> TaskFacts:
        """Solved at 1, the fitness of every solution (no elitism: the task is coverage alone).

        QD-score offset 0, QDax's ``qd_offset`` in its QD-suite runs: the QD score is the
        number of filled niches, as QDax's ``default_qd_metrics`` gives it.
        """
        return TaskFacts(solved_threshold=1.0, fitness_offset=0.0, fitness_max=1.0)

    def arc_length(self, angle: Float[Array, " batch"]) -> Float[Array, " batch"]:
        """``amplitude / 2 * (theta sqrt(1 + theta^2) + log(theta + sqrt(1 + theta^2)))``."""
        root = jnp.sqrt(1.0 + jnp.square(angle))
        return (self.amplitude / 2.0) * (angle * root + jnp.log(angle + root))

    def point(self, angle: Float[Array, " batch"]) -> Float[Array, "batch 2"]:
        """The spiral's ``(x, y)`` at each angle."""
        radius = self.amplitude * angle
        return jnp.stack([radius * jnp.cos(angle), radius * jnp.sin(angle)], axis=1)

    def angle_of(self, target: Float[Array, " batch"]) -> Float[Array, " batch"]:
        """The angle at each arc length: the midpoint of a bisection interval at most ``precision`` wide.

        An interval also stops where no float32 lies inside it, which a ``precision`` finer
        than float32 resolves near ``alpha pi`` leads to (QDax's loop may then not end). At
        QDax's defaults an interval wider than ``precision`` always holds one: the two agree.
        """

        def open_(interval: tuple[Array, Array]) -> Array:
            low, high = interval
            middle = (low + high) / 2.0
            return (high - low > self.precision) & (low < middle) & (middle < high)

        def halve(interval: tuple[Array, Array]) -> tuple[Array, Array]:
            low, high = interval
            middle = (low + high) / 2.0
            short = target < self.arc_length(middle)  # the target lies below the midpoint
            going = open_(interval)
            return jnp.where(going & ~short, middle, low), jnp.where(going & short, middle, high)

        start = (jnp.zeros_like(target), jnp.full_like(target, self.max_angle))
        low, high = jax.lax.while_loop(lambda interval: jnp.any(open_(interval)), halve, start)
        return (low + high) / 2.0

    def evaluate(self, solutions: Float[Array, "batch 1"]) -> tuple[Fitness, Float[Array, "batch measure"]]:
        """Fitness 1 and the point or the arc length of each (clipped) solution."""
        (low,), (high,) = self.solution_bounds
        coordinate = jnp.clip(solutions[:, 0], low, high)
        fitness = jnp.ones_like(coordinate)
        if self.measures == "geodesic":
            arc = coordinate if self.parameterization == "arc-length" else self.arc_length(coordinate)
            return fitness, arc[:, None]
        angle = coordinate if self.parameterization == "angle" else self.angle_of(coordinate)
        return fitness, self.point(angle)


class ArchimedeanSpiralConfig(EnvConfig):
    """The Archimedean spiral; QDax ships the four pairings of ``parameterization`` and ``measures``.

    QDax has no default pairing; here it is its first, ``angle`` with ``euclidean``.
    """

    kind: ClassVar[TaskKind] = "black-box"
    name: Literal["archimedean-spiral"] = "archimedean-spiral"
    parameterization: Parameterization = Field(
        default="angle", description="a solution is the angle on the spiral, or the arc length along it"
    )
    measures: SpiralMeasures = Field(
        default="euclidean", description="the point's (x, y), or its arc length (QDax: the descriptor)"
    )
    amplitude: PositiveFloat = Field(default=0.01, description="the spiral's radius per radian")
    alpha: PositiveFloat = Field(default=40.0, description="the spiral ends at the angle alpha * pi")
    precision: PositiveFloat | None = Field(
        default=None,
        description="width at which the bisection from arc length to angle stops; None: alpha * pi / 1e7",
    )

    def build(self) -> ArchimedeanSpiral:
        """The task."""
        precision = self.alpha * math.pi / 1e7 if self.precision is None else self.precision
        return ArchimedeanSpiral(self.parameterization, self.measures, self.amplitude, self.alpha, precision)
