"""How the generic descriptors bring a task's coordinates into the cube [-1, 1]^D.

Occupancy bins and snapshots both live in that cube; the paper (section 4.1)
casts the unbounded observation components with ``tanh`` for both CVT
descriptors. A task declares its bounds (``Env.observation_bounds``,
``Env.action_bounds``, ``-inf`` / ``inf`` where unbounded), and ``squash`` says
what happens to each coordinate; `from_cube` takes points of the cube back (for pictures).
"""

from __future__ import annotations

from typing import Literal, TypeAlias

import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float

from ..core.types import Bounds

Squash: TypeAlias = Literal["all", "unbounded", "none"]
"""Where ``tanh`` applies: every coordinate, the unbounded ones (the others mapped affinely), none."""


def to_cube(
    points: Float[Array, "points dim"],
    bounds: tuple[Float[Array, " dim"], Float[Array, " dim"]],
    squash: Squash,
) -> Float[Array, "points dim"]:
    """Points in [-1, 1]^dim (raw under ``none``): ``tanh`` where ``squash`` says, else affine.

    Under ``unbounded``, a coordinate with both bounds finite goes affinely
    from ``[low, high]`` to [-1, 1] (the identity for [-1, 1]), a value the
    task lets past its bounds onto the cube's face; the others, one-sided ones
    included, go through ``tanh``. Only ``none`` leaves the cube.
    """
    if squash == "none":
        return points
    if squash == "all":
        return jnp.tanh(points)
    low, high = bounds
    bounded = jnp.isfinite(low) & jnp.isfinite(high)
    centre = jnp.where(bounded, (low + high) / 2, 0.0)
    half_width = jnp.where(bounded, (high - low) / 2, 1.0)
    affine = jnp.clip((points - centre[None, :]) / half_width[None, :], -1.0, 1.0)
    return jnp.where(bounded[None, :], affine, jnp.tanh(points))


def from_cube(
    points: Float[np.ndarray, "point dim"],
    low: Float[np.ndarray, " dim"],
    high: Float[np.ndarray, " dim"],
    squash: Squash,
) -> Float[np.ndarray, "point dim"]:
    """Points of the occupancy bins' cube back in the task's units: the inverse of `to_cube`.

    ``low`` and ``high`` are the task's bounds of the coordinates (``-inf`` / ``inf``
    where unbounded); under ``unbounded`` a bounded coordinate goes back affinely
    onto ``[low, high]`` and the others through ``arctanh``, under ``all`` every
    one through ``arctanh``, under ``none`` none (the bins hold raw coordinates).
    """
    if squash == "none":
        return points
    bounded = np.isfinite(low) & np.isfinite(high) & (squash == "unbounded")
    low, high = np.where(bounded, low, -1.0), np.where(bounded, high, 1.0)  # no inf - inf
    affine = (low + high) / 2 + points * (high - low) / 2
    return np.where(bounded, affine, np.arctanh(np.where(bounded, 0.0, points)))


def checked_bounds(low: tuple[float, ...], high: tuple[float, ...], size: int, what: str) -> Bounds:
    """The task's bounds of ``size`` coordinates, refused unless they fit and ``low < high``."""
    if not len(low) == len(high) == size:
        raise ValueError(f"the task declares {len(low)} and {len(high)} bounds for {size} {what} coordinates")
    if not all(lo < hi for lo, hi in zip(low, high, strict=True)):
        raise ValueError(f"the task's {what} bounds need low < high everywhere, got {low} and {high}")
    return low, high
