"""Shared base of descriptors that learn nothing during a run."""

from __future__ import annotations

from typing import ClassVar

import equinox as eqx
import jax.numpy as jnp
from jaxtyping import Array, Bool, Int

from ..core.protocols import Archive
from ..core.spaces import AbstractSpace
from ..core.types import Descriptors, Evaluation, Key, Trace


class AbstractFixedDescriptor(eqx.Module):
    """A descriptor whose state is ``None`` and whose descriptors never change once computed.

    Subclasses provide the field ``space`` and ``__call__``; the rest of the
    protocol follows: ``size`` from the space, no features kept per elite
    (``{}``), an ``init`` that ignores them and an ``update`` that never reports
    a change, so the loop never re-describes the archive.
    """

    space: eqx.AbstractVar[AbstractSpace]
    learned: ClassVar[bool] = False

    @property
    def size(self) -> int:
        """Number of descriptor coordinates."""
        return self.space.size

    def features(self, trace: Trace) -> dict:
        """Nothing to keep per elite: ``{}``."""
        return {}

    def init(self, features: dict, *, key: Key) -> None:
        """Nothing to learn: the state is ``None``."""
        return None

    def describe(self, state: None, features: dict) -> Descriptors:
        """Refused: a fixed descriptor keeps no features, and stored elites never need re-describing."""
        raise TypeError(f"{type(self).__name__} is a fixed descriptor: it keeps no features to describe")

    def update(
        self, state: None, archive: Archive, evaluation: Evaluation, *, generation: Int[Array, ""], key: Key
    ) -> tuple[None, Bool[Array, ""]]:
        """Nothing to learn: the state stays ``None`` and never changes."""
        return None, jnp.zeros((), bool)
