"""What a run logs: the columns of every run, and an experiment's loggers (`qdframe.loggers`) as one."""

from __future__ import annotations

from typing import TYPE_CHECKING

import jax

from ..core.types import MetricRows
from .distributed import is_writer

if TYPE_CHECKING:
    from ..core.protocols import Archive
    from ..experiment import Experiment

METRIC_COLUMNS = (
    "generation",
    "max_fitness",
    "mean_fitness",
    "qd_score",
    "coverage",
    "rejected",
    "seconds",
)
"""The columns every run logs; an archive's further metrics follow them (`metric_columns`).

``seconds`` is the wall time the run has taken so far: its share of it where
seeds run side by side, and the time before a resume included, so that the
last row's ``seconds / generation`` is the run's cost per generation.
"""


def metric_columns(archive: Archive) -> tuple[str, ...]:
    """`METRIC_COLUMNS`, then any further metrics ``archive`` reports (AURORA's threshold)."""
    reported = jax.eval_shape(lambda: archive.metrics(0.0))
    return METRIC_COLUMNS + tuple(sorted(set(reported) - set(METRIC_COLUMNS)))


class RunLog:
    """An experiment's loggers as one `Logger`, and its ``config.json``; nothing at all without an output dir.

    Making it builds every logger, so a logger whose package is missing fails
    before anything compiles; ``start`` writes ``config.json`` (the run that the
    directory holds) and starts them. Of a run's processes, only the writer logs.
    """

    def __init__(self, experiment: Experiment):
        out = experiment.output_dir
        self.experiment = experiment
        loggers = [] if out is None else [config.build(experiment, out) for config in experiment.loggers]
        # Built on every process, so that a missing package stops them all; only the writer logs.
        self.out, self.loggers = (out, loggers) if is_writer() else (None, [])

    def start(self, columns: tuple[str, ...], history: MetricRows) -> None:
        """Write ``config.json``, then start every logger with ``history`` (a checkpoint's rows or ``{}``)."""
        out = self.out
        if out is not None:
            out.mkdir(parents=True, exist_ok=True)
            (out / "config.json").write_text(self.experiment.model_dump_json(indent=2))
        for logger in self.loggers:
            logger.start(columns, history)

    def log(self, rows: MetricRows) -> None:
        """Hand ``rows`` to every logger."""
        for logger in self.loggers:
            logger.log(rows)

    def close(self) -> None:
        """Close every logger."""
        for logger in self.loggers:
            logger.close()
