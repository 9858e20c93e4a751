"""Archives (the `Archive` protocol)."""

from ._base import IMPROVED, NEW_NICHE, NOT_ADDED, AbstractTessellatedArchive, emptied
from .cvt import CVTArchive, CVTArchiveConfig
from .grid import GridArchive, GridArchiveConfig
from .threshold import ThresholdArchive, ThresholdArchiveConfig
from .unstructured import UnstructuredArchive, UnstructuredArchiveConfig

__all__ = [
    "IMPROVED",
    "NEW_NICHE",
    "NOT_ADDED",
    "AbstractTessellatedArchive",
    "CVTArchive",
    "CVTArchiveConfig",
    "GridArchive",
    "GridArchiveConfig",
    "ThresholdArchive",
    "ThresholdArchiveConfig",
    "UnstructuredArchive",
    "UnstructuredArchiveConfig",
    "emptied",
]
