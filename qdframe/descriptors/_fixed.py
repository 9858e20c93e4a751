"""Shared base of descriptors that learn nothing during a run."""

from __future__ import annotations

import equinox as eqx

from ..types import Key, Rollout


class AbstractFixedDescriptor(eqx.Module):
    """A descriptor whose state is ``None``: ``init`` and ``update`` do nothing."""

    def init(self, *, key: Key) -> None:
        return None

    def update(self, state: None, rollout: Rollout, *, key: Key) -> None:
        return None
