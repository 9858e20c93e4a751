"""MAP-Elites, the default algorithm: `qdframe.engine`'s loop over the experiment's components."""

from __future__ import annotations

from typing import TYPE_CHECKING, ClassVar, Literal

from pydantic import Field, PositiveInt

from ..core.config import AlgorithmConfig, TaskKind
from ..core.protocols import Task
from ..core.results import RunOptions, RunResult
from ..engine.assembly import Assembly, Parts, assemble, build_parts
from ..engine.devices import check_batch_splits
from ..engine.run import run_experiment, run_seeds

if TYPE_CHECKING:
    from ..experiment import Experiment


class MAPElitesConfig(AlgorithmConfig):
    """MAP-Elites with the experiment's scorer, descriptor, archive and emitter.

    ``devices`` share each generation's batch: each scores and describes its
    part, and every one keeps the whole archive (`qdframe.engine.devices.population_mesh`).
    ``all`` takes every device of every process; the batch size must divide evenly.
    """

    name: Literal["map-elites"] = "map-elites"
    tasks: ClassVar[tuple[TaskKind, ...]] = ("episodic", "black-box")
    devices: PositiveInt | Literal["all"] = Field(
        default=1, description="devices sharing each generation's batch, or all of them"
    )

    def check(self, experiment: Experiment) -> None:
        """Each device's share of the batch is whole."""
        if isinstance(self.devices, int):
            check_batch_splits(experiment.batch_size, self.devices)

    def assemble(self, experiment: Experiment, env: Task | None) -> Assembly:
        """The components and initial state of `qdframe.engine.assembly.assemble`."""
        return assemble(experiment, env)

    def parts(self, experiment: Experiment) -> Parts:
        """The loop, its empty archive, the initial population and key (`qdframe.engine.assembly.Parts`)."""
        return build_parts(experiment)

    def run(
        self,
        experiment: Experiment,
        seeds: list[int] | None,
        options: RunOptions,
    ) -> list[RunResult]:
        """One run, or one per seed with seeds side by side (`qdframe.engine.run.run_seeds`)."""
        if seeds is None:
            return [run_experiment(experiment, options)]
        return run_seeds(experiment, seeds, options)
