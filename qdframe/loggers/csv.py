"""The CSV logger: ``metrics.csv``, the run's record that resume, summaries, studies and reports read."""

from __future__ import annotations

import csv
from pathlib import Path
from typing import TYPE_CHECKING, Literal

from ..core.config import LoggerConfig
from ..core.types import MetricRows

if TYPE_CHECKING:
    from ..experiment import Experiment


class CSVLogger:
    """``metrics.csv`` in the output directory, one row per generation, flushed after every chunk.

    A killed run thus keeps every chunk it finished. ``start`` rewrites the file
    with the rows of the generations already run (a checkpoint's), dropping the
    rows a killed run wrote after its last checkpoint. ``None`` writes an empty cell.
    """

    def __init__(self, path: Path):
        self.path = path

    def start(self, columns: tuple[str, ...], history: MetricRows) -> None:
        """Write the header and ``history``, replacing whatever the file held."""
        self.columns = columns
        self.file = self.path.open("w", newline="")
        self.writer = csv.writer(self.file)
        self.writer.writerow(columns)
        self.log(history)

    def log(self, rows: MetricRows) -> None:
        """Append ``rows`` and flush."""
        if rows:
            self.writer.writerows(zip(*(rows[column] for column in self.columns), strict=True))
            self.file.flush()

    def close(self) -> None:
        """Close the file."""
        self.file.close()


class CSVLoggerConfig(LoggerConfig):
    """``metrics.csv``: the run's record, read by resume, summaries, studies and reports (always kept)."""

    name: Literal["csv"] = "csv"

    def build(self, experiment: Experiment, output_dir: Path) -> CSVLogger:
        """The logger of ``output_dir/metrics.csv``."""
        return CSVLogger(output_dir / "metrics.csv")
