"""The protocols every component implements, for plugins: `qdframe.core.protocols` under its public name."""

from .core.protocols import (
    Archive,
    Descriptor,
    Emitter,
    Env,
    Logger,
    Scorer,
)

__all__ = [
    "Archive",
    "Descriptor",
    "Emitter",
    "Env",
    "Logger",
    "Scorer",
]
