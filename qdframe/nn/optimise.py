"""The one optimiser step that qdframe's learners share (TD3's networks, AURORA's autoencoder)."""

from __future__ import annotations

import jax
import optax
from jaxtyping import PyTree


def adam_step(
    learning_rate: float, gradients: PyTree, moments: PyTree, params: PyTree
) -> tuple[PyTree, PyTree]:
    """One Adam step: the new parameters and moments.

    Optax mixes its integer step count with floats, which JAX's strict dtype
    promotion (on in qdframe's tests) refuses; the standard rules apply here.
    """
    with jax.numpy_dtype_promotion("standard"):
        updates, moments = optax.adam(learning_rate).update(gradients, moments)
    return optax.apply_updates(params, updates), moments
