"""Loggers (the `Logger` protocol): where a run's metrics go, generation by generation.

``csv`` writes ``metrics.csv``, the run's record, and is required wherever a run
writes an output directory; ``tensorboard`` and ``wandb`` need optional packages.
"""

from ..core.optional import MissingPackageError
from .csv import CSVLogger, CSVLoggerConfig
from .tensorboard import TensorBoardLogger, TensorBoardLoggerConfig
from .wandb import WandbLogger, WandbLoggerConfig

__all__ = [
    "CSVLogger",
    "CSVLoggerConfig",
    "MissingPackageError",
    "TensorBoardLogger",
    "TensorBoardLoggerConfig",
    "WandbLogger",
    "WandbLoggerConfig",
]
