"""A black-box task's descriptor: the measures its function returned."""

from __future__ import annotations

from typing import ClassVar, Literal

import jax.numpy as jnp

from ..core.config import DescriptorConfig, TaskKind
from ..core.protocols import BlackBox
from ..core.spaces import Box
from ..core.types import Descriptors, Key, Keys, Measurements
from ._fixed import AbstractFixedDescriptor


class Measures(AbstractFixedDescriptor):
    """The `Measurements` a ``function`` scorer reported, averaged over repeats, in the task's measure box.

    They are not clipped: a grid archive puts a measure beyond its box in the border cell.
    """

    space: Box

    def __call__(self, state: None, measurements: Measurements, *, keys: Keys) -> Descriptors:
        """One row of measures per solution."""
        return measurements.per_policy(measurements.values)


class MeasuresConfig(DescriptorConfig):
    """The black-box task's own measures (the linear projections, the arm's hand position)."""

    name: Literal["measures"] = "measures"
    tasks: ClassVar[tuple[TaskKind, ...]] = ("black-box",)

    def build(self, env: BlackBox, *, key: Key) -> Measures:
        """The descriptor over the task's measure bounds."""
        low, high = env.measure_bounds
        return Measures(space=Box(jnp.asarray(low), jnp.asarray(high)))
