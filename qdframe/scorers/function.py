"""Scores a black-box task's solutions by calling its function: no episode, no randomness."""

from __future__ import annotations

from typing import ClassVar, Literal

import equinox as eqx
from jaxtyping import Array, Float

from ..core.config import ScorerConfig, TaskKind
from ..core.protocols import BlackBox
from ..core.types import Fitness, Key, Keys, Measurements


class FunctionScorer(eqx.Module):
    """Calls a `BlackBox` task on a batch of solutions; its measures come back as `Measurements`.

    The keys are not used: the functions are deterministic.
    """

    task: BlackBox

    def __call__(
        self, genotypes: Float[Array, "batch solution"], *, keys: Keys
    ) -> tuple[Fitness, Measurements]:
        """Fitness and measures of each solution."""
        fitness, measures = self.task.evaluate(genotypes)
        return fitness, Measurements(measures)


class FunctionScorerConfig(ScorerConfig):
    """Evaluates a black-box task's function on each solution, once."""

    name: Literal["function"] = "function"
    tasks: ClassVar[tuple[TaskKind, ...]] = ("black-box",)

    def build(self, env: BlackBox, *, key: Key) -> FunctionScorer:
        """The scorer of ``env``."""
        return FunctionScorer(env)
