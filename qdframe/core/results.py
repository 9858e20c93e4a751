"""How a run is carried out (`RunOptions`) and what it returns (`RunResult`)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from jaxtyping import PyTree


@dataclass(frozen=True)
class RunOptions:
    """How a run is carried out, never what it computes: the same options give the same results.

    ``progress`` shows a progress bar; ``resume`` continues from the newest
    readable checkpoint in the output directory; ``overwrite`` replaces an output
    directory that holds another run; ``parallel`` is how many seeds run side by
    side as one program (``None``: as many as fit in memory).
    """

    progress: bool = True
    resume: bool = False
    overwrite: bool = False
    parallel: int | None = None


@dataclass(frozen=True)
class RunResult:
    """The final state of a run and one row of metrics per generation.

    ``state`` is MAP-Elites' `QDState`, or the algorithm's own final state (PPO's
    network parameters).
    """

    state: PyTree
    metrics: dict[str, np.ndarray]
    solved_threshold: float
    output_dir: Path | None

    @property
    def best_fitness(self) -> float:
        """The archive's best fitness after the last generation."""
        return float(self.metrics["max_fitness"][-1])

    @property
    def solved_generation(self) -> int | None:
        """The first generation whose best fitness reached the task's solved threshold, if any."""
        hits = np.flatnonzero(self.metrics["max_fitness"] >= self.solved_threshold)
        return int(self.metrics["generation"][hits[0]]) if hits.size else None
