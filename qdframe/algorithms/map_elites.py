"""MAP-Elites, the default algorithm: the loop of `qdframe.map_elites` over the experiment's components."""

from __future__ import annotations

from typing import TYPE_CHECKING, Literal

from pydantic import Field, PositiveInt

from ..config import AlgorithmConfig

if TYPE_CHECKING:
    from ..experiment import Experiment
    from ..run import RunResult


class MAPElitesConfig(AlgorithmConfig):
    """MAP-Elites with the experiment's scorer, descriptor, archive and emitter.

    ``devices`` share each generation's batch: each scores and describes its
    part, and every one keeps the whole archive (`qdframe.devices.population_mesh`).
    ``all`` takes every device of every process; the batch size must divide evenly.
    """

    name: Literal["map-elites"] = "map-elites"
    devices: PositiveInt | Literal["all"] = Field(
        default=1, description="devices sharing each generation's batch, or all of them"
    )

    def run(
        self,
        experiment: Experiment,
        seeds: list[int] | None,
        *,
        parallel: int | None,
        progress: bool,
        resume: bool,
        overwrite: bool,
    ) -> list[RunResult]:
        """One run, or one per seed with seeds side by side (`qdframe.run.run_seeds`)."""
        from ..run import run_experiment, run_seeds

        if seeds is None:
            return [run_experiment(experiment, progress=progress, resume=resume, overwrite=overwrite)]
        return run_seeds(
            experiment, seeds, parallel=parallel, progress=progress, resume=resume, overwrite=overwrite
        )
