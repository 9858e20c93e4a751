"""An example qdframe plugin: the ``mean-position`` behaviour descriptor."""

from .mean_position import MeanPosition, MeanPositionConfig

__all__ = ["MeanPosition", "MeanPositionConfig"]
