"""The Weights & Biases logger: one W&B run per qdframe run, resumed with it."""

from __future__ import annotations

import hashlib
import json
from pathlib import Path
from types import ModuleType
from typing import TYPE_CHECKING, Any, ClassVar, Literal

from pydantic import Field

from ..core.config import LoggerConfig
from ..core.optional import Extra
from ..core.types import MetricRows
from ._base import scalar_rows

if TYPE_CHECKING:
    from ..experiment import Experiment


WANDB = Extra("wandb", "wandb")
"""The extra that installs its package."""


def run_id(output_dir: Path) -> str:
    """The W&B id of the run in ``output_dir``: the same at every start there, so a resume continues it."""
    return hashlib.sha256(str(output_dir.resolve()).encode()).hexdigest()[:32]


class WandbLogger:
    """A W&B run, logged at step = generation and finished on ``close``.

    ``init`` holds `wandb.init`'s arguments; the run is created with
    ``reinit="create_new"``, so that seeds run side by side in one process each
    have their own. W&B ignores steps a run already has: on resume, the rows an
    interrupted run logged after its checkpoint stay as that run logged them.
    """

    def __init__(self, wandb: ModuleType, init: dict[str, Any]):
        self.wandb, self.init = wandb, init

    def start(self, columns: tuple[str, ...], history: MetricRows) -> None:
        """Create or resume the run."""
        self.run = self.wandb.init(**self.init, resume="allow", reinit="create_new")

    def log(self, rows: MetricRows) -> None:
        """Log every row at its generation."""
        for step, values in scalar_rows(rows):
            self.run.log(values, step=step)

    def close(self) -> None:
        """Finish the run (W&B uploads what is left)."""
        self.run.finish()


class WandbLoggerConfig(LoggerConfig):
    """A Weights & Biases run per output directory, resumed with it (needs ``qdframe[wandb]``)."""

    name: Literal["wandb"] = "wandb"
    extra: ClassVar[Extra | None] = WANDB
    project: str = Field(default="qdframe", description="the W&B project")
    run_name: str | None = Field(default=None, description="the run's name in W&B; null: its output_dir")

    def build(self, experiment: Experiment, output_dir: Path) -> WandbLogger:
        """The logger of the W&B run of ``output_dir``; fails here if wandb is not installed."""
        wandb = WANDB.load("the wandb logger")
        init = {
            "project": self.project,
            "name": self.run_name if self.run_name is not None else str(output_dir),
            "id": run_id(output_dir),
            "config": json.loads(experiment.model_dump_json()),
            "dir": str(output_dir),
        }
        return WandbLogger(wandb, init)
