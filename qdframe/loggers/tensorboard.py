"""The TensorBoard logger: tensorboardX event files, one scalar per column against the generation."""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any, ClassVar, Literal

from ..core.config import LoggerConfig
from ..core.optional import Extra
from ..core.types import MetricRows
from ._base import scalar_rows

if TYPE_CHECKING:
    from ..experiment import Experiment


TENSORBOARD = Extra("tensorboard", "tensorboardX")
"""The extra that installs its package."""


class TensorBoardLogger:
    """Event files in ``logdir``: every column but ``generation`` as a scalar at step = generation.

    The writer is flushed after every chunk. It starts with ``purge_step`` at the
    first generation not in the history, so TensorBoard hides the events that
    an interrupted run (or an overwritten one, for a fresh start) left from there on.
    Each start writes a file of its own: tensorboardX names a file by the second it
    opens, and would truncate the file of a start in the same second.
    """

    def __init__(self, summary_writer: Callable[..., Any], logdir: Path):
        self.summary_writer, self.logdir = summary_writer, logdir

    def start(self, columns: tuple[str, ...], history: MetricRows) -> None:
        """Open a writer purging the steps after ``history``'s last generation (all, if there is none)."""
        last = int(history["generation"][-1]) if history else -1
        self.writer = self.summary_writer(
            logdir=str(self.logdir), purge_step=last + 1, filename_suffix=f".{time.time_ns()}"
        )

    def log(self, rows: MetricRows) -> None:
        """Add every value of ``rows`` at its generation, and flush."""
        for step, values in scalar_rows(rows):
            for tag, value in values.items():
                self.writer.add_scalar(tag, value, global_step=step)
        self.writer.flush()

    def close(self) -> None:
        """Close the writer."""
        self.writer.close()


class TensorBoardLoggerConfig(LoggerConfig):
    """TensorBoard scalars in ``output_dir/tensorboard`` (needs ``qdframe[tensorboard]``)."""

    name: Literal["tensorboard"] = "tensorboard"
    extra: ClassVar[Extra | None] = TENSORBOARD

    def build(self, experiment: Experiment, output_dir: Path) -> TensorBoardLogger:
        """The logger of ``output_dir/tensorboard``; fails here if tensorboardX is not installed."""
        tensorboard_x = TENSORBOARD.load("the tensorboard logger")
        return TensorBoardLogger(tensorboard_x.SummaryWriter, output_dir / "tensorboard")
