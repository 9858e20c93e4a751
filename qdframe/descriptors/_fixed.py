"""Shared base of descriptors that learn nothing during a run."""

from __future__ import annotations

import equinox as eqx

from ..spaces import AbstractSpace
from ..types import Key, Rollout


class AbstractFixedDescriptor(eqx.Module):
    """A descriptor whose state is ``None`` and whose space is fixed at construction.

    Subclasses provide ``space`` (a field or property) and ``__call__``; ``size``,
    ``init`` and ``update`` follow.
    """

    space: eqx.AbstractVar[AbstractSpace]

    @property
    def size(self) -> int:
        """Number of descriptor coordinates."""
        return self.space.size

    def init(self, *, key: Key) -> None:
        """Nothing to learn: the state is ``None``."""
        return None

    def update(self, state: None, rollout: Rollout, *, key: Key) -> None:
        """Nothing to learn: the state stays ``None``."""
        return None
