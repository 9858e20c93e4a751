"""Shared base of descriptors that learn nothing during a run."""

from __future__ import annotations

from typing import Literal

import equinox as eqx
from jaxtyping import Array, Float

from ..types import Key, Rollout


class AbstractFixedDescriptor(eqx.Module):
    """A descriptor whose state is ``None`` and whose space is fixed at construction.

    Subclasses provide the bounds ``lower`` and ``upper`` (arrays, one entry per
    descriptor coordinate) and the class variable ``space``; ``size``, ``init``
    and ``update`` follow from them.
    """

    lower: eqx.AbstractVar[Float[Array, " descriptor"]]
    upper: eqx.AbstractVar[Float[Array, " descriptor"]]
    space: eqx.AbstractClassVar[Literal["box", "simplex"]]

    @property
    def size(self) -> int:
        """Number of descriptor coordinates."""
        return self.lower.shape[0]

    def init(self, *, key: Key) -> None:
        """Nothing to learn: the state is ``None``."""
        return None

    def update(self, state: None, rollout: Rollout, *, key: Key) -> None:
        """Nothing to learn: the state stays ``None``."""
        return None
