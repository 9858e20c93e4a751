"""Emitters (the `Emitter` protocol)."""

from .iso_line import IsoLine, IsoLineConfig

__all__ = ["IsoLine", "IsoLineConfig"]
