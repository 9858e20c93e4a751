"""``metrics.csv``: the columns every run logs, and a writer that flushes them chunk by chunk."""

from __future__ import annotations

import csv
from typing import TYPE_CHECKING

import jax
import numpy as np

from .distributed import is_writer

if TYPE_CHECKING:
    from .experiment import Experiment
    from .protocols import Archive

METRIC_COLUMNS = (
    "generation",
    "max_fitness",
    "mean_fitness",
    "qd_score",
    "coverage",
    "rejected",
    "seconds",
)
"""The columns of every run's ``metrics.csv``; an archive's further metrics follow them (`metric_columns`)."""


def metric_columns(archive: Archive) -> tuple[str, ...]:
    """`METRIC_COLUMNS`, then any further metrics ``archive`` reports (AURORA's threshold)."""
    reported = jax.eval_shape(lambda: archive.metrics(0.0))
    return METRIC_COLUMNS + tuple(sorted(set(reported) - set(METRIC_COLUMNS)))


class MetricsWriter:
    """Writes ``config.json`` at once and ``metrics.csv`` chunk by chunk (nothing if no output dir).

    ``rows`` are the metrics of generations already run (from a checkpoint);
    ``metrics.csv`` is rewritten with them, dropping rows a killed run wrote after
    its last checkpoint. Of a run's processes, only the writer writes.
    """

    def __init__(self, experiment: Experiment, rows: dict[str, np.ndarray], columns: tuple[str, ...]):
        self.file, self.columns = None, columns
        out = experiment.output_dir if is_writer() else None
        if out is not None:
            out.mkdir(parents=True, exist_ok=True)
            (out / "config.json").write_text(experiment.model_dump_json(indent=2))
            self.file = (out / "metrics.csv").open("w", newline="")
            self.writer = csv.writer(self.file)
            self.writer.writerow(columns)
            self.append(rows)

    def append(self, metrics: dict[str, np.ndarray | list]) -> None:
        """Rows of ``metrics`` (one sequence per column; ``None`` writes an empty cell), flushed."""
        if self.file is not None and metrics:
            self.writer.writerows(zip(*(metrics[column] for column in self.columns), strict=True))
            self.file.flush()

    def close(self) -> None:
        if self.file is not None:
            self.file.close()
