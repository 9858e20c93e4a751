"""What the host does around the compiled chunks: each job one `HostStep`, composed by `run_together`.

Between two chunks the host wakes once. The loop itself (`qdframe.engine.run`)
only runs chunks and keeps each run's rows; everything else is a step that
starts before the first chunk, sees every chunk's rows, and ends after the last:
the memory check, the loggers, checkpoints, the progress bar and the finished
run's files. A step never touches the compiled state, so no step can change
what a run computes.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import jax
from jaxtyping import PyTree
from tqdm.auto import tqdm

from ..core.types import MetricRows
from .checkpoint import save_checkpoint
from .distributed import is_writer
from .memory import check_fits, memory_line
from .metrics_log import RunLog
from .outputs import write_results

if TYPE_CHECKING:
    from ..core.protocols import Task
    from ..experiment import Experiment
    from .map_elites import MAPElites, QDState
    from .memory import ProgramMemory


@dataclass
class Together:
    """Runs side by side as the host sees them: their experiments, the current state, each run's rows.

    ``state`` and ``algorithm`` are one run's, or the seed-stacked ones of several;
    `own` gives run ``i``'s part. ``history`` holds every row so far, per run;
    ``done`` is the generation all runs have reached.
    """

    experiments: list[Experiment]
    env: Task
    algorithm: MAPElites
    state: QDState
    history: list[MetricRows]
    done: int
    columns: tuple[str, ...]
    index: Callable[[PyTree, int], PyTree] = field(repr=False)

    @property
    def generations(self) -> int:
        """The generation the runs end at."""
        return self.experiments[0].generations

    def own(self, tree: PyTree, i: int) -> PyTree:
        """Run ``i``'s part of ``tree`` (the tree itself when one run goes alone)."""
        return tree if len(self.experiments) == 1 else self.index(tree, i)


class HostStep:
    """One job of the host: before the first chunk, after each chunk (its new rows per run), at the end.

    Each moment does nothing unless a step overrides it.
    """

    def start(self, runs: Together) -> None:
        """Before the first chunk (``runs.done`` is where a resumed run continues)."""

    def after_chunk(self, runs: Together, rows: list[MetricRows]) -> None:
        """After a chunk: ``rows`` are its rows per run, already in ``runs.history``."""

    def end(self, runs: Together) -> None:
        """After the last chunk."""


class CheckMemory(HostStep):
    """Refuse, before the first chunk runs, a chunk program that does not fit; say what it takes.

    ``memory`` is the compiled first chunk's memory and ``devices`` the devices
    whose memory this process uses (see `qdframe.engine.memory`).
    """

    def __init__(self, memory: ProgramMemory, devices: Sequence[jax.Device], what: str, *, show: bool):
        self.memory, self.devices, self.what, self.show = memory, devices, what, show

    def start(self, runs: Together) -> None:
        check_fits(self.memory, self.devices, self.what)
        if self.show and is_writer():
            tqdm.write(memory_line(self.memory, self.devices, self.what))


class Log(HostStep):
    """Each run's loggers (`RunLog`): ``config.json`` and the rows so far at the start, each chunk's rows."""

    def __init__(self, logs: list[RunLog]):
        self.logs = logs

    def start(self, runs: Together) -> None:
        for log, history in zip(self.logs, runs.history, strict=True):
            log.start(runs.columns, history)

    def after_chunk(self, runs: Together, rows: list[MetricRows]) -> None:
        for log, own in zip(self.logs, rows, strict=True):
            log.log(own)

    def end(self, runs: Together) -> None:
        for log in self.logs:
            log.close()


class Checkpoint(HostStep):
    """Every ``checkpoint_every`` generations, each run's state and rows so far (`save_checkpoint`)."""

    def after_chunk(self, runs: Together, rows: list[MetricRows]) -> None:
        for i, experiment in enumerate(runs.experiments):
            every = experiment.checkpoint_every
            if experiment.output_dir is not None and every is not None and runs.done % every == 0:
                own = runs.own(runs.state, i)
                save_checkpoint(experiment.output_dir, own, runs.history[i], experiment.checkpoint_keep)


class Progress(HostStep):
    """A progress bar of generations, with the best fitness and mean coverage over the runs."""

    def __init__(self, *, show: bool):
        self.show = show and is_writer()
        self.bar: tqdm | None = None

    def start(self, runs: Together) -> None:
        label = f"{len(runs.experiments)} seeds" if len(runs.experiments) > 1 else None
        self.bar = tqdm(
            total=runs.generations,
            initial=runs.done,
            disable=not self.show,
            unit="gen",
            dynamic_ncols=True,
            desc=label,
        )

    def after_chunk(self, runs: Together, rows: list[MetricRows]) -> None:
        assert self.bar is not None
        self.bar.update(len(rows[0]["generation"]))
        self.bar.set_postfix(
            best=f"{max(float(own['max_fitness'][-1]) for own in rows):.2f}",
            coverage=f"{100 * sum(float(own['coverage'][-1]) for own in rows) / len(rows):.1f}%",
        )

    def end(self, runs: Together) -> None:
        assert self.bar is not None
        self.bar.close()


class WriteResults(HostStep):
    """A finished run's files in its output directory (`write_results`): archive, figures."""

    def end(self, runs: Together) -> None:
        for i, experiment in enumerate(runs.experiments):
            if experiment.output_dir is not None:
                final, own = runs.own(runs.state, i), runs.own(runs.algorithm, i)
                write_results(
                    experiment.output_dir, runs.env, own, final, runs.history[i], experiment.batch_size
                )
