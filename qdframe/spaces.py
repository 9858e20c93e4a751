"""The descriptor spaces, for plugins: `qdframe.core.spaces` under its public name."""

from .core.spaces import (
    AbstractSpace,
    Box,
    BoxBounds,
    Simplex,
    Unbounded,
)

__all__ = [
    "AbstractSpace",
    "Box",
    "BoxBounds",
    "Simplex",
    "Unbounded",
]
