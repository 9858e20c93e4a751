"""Adam as the optax transformation qdframe's learners hold (TD3's networks, AURORA's autoencoder)."""

from __future__ import annotations

import functools

import jax
import optax
from jaxtyping import PyTree


@functools.cache
def adam(learning_rate: float) -> optax.GradientTransformation:
    """Optax's Adam at ``learning_rate``, updating under JAX's standard dtype promotion.

    Optax mixes its integer step count with floats, which the strict promotion of
    qdframe's tests refuses. One object per rate: a module holds it as a static field,
    and the modules built for several seeds must compare equal to be stacked.
    """
    transformation = optax.adam(learning_rate)

    def update(updates: PyTree, state: optax.OptState, params: PyTree | None = None):
        with jax.numpy_dtype_promotion("standard"):
            return transformation.update(updates, state, params)

    return optax.GradientTransformation(transformation.init, update)


def descend(
    optimizer: optax.GradientTransformation, gradients: PyTree, state: optax.OptState, params: PyTree
) -> tuple[PyTree, optax.OptState]:
    """One step of ``optimizer`` down ``gradients``: the new parameters and optimizer state."""
    updates, state = optimizer.update(gradients, state, params)
    return optax.apply_updates(params, updates), state
