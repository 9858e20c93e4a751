"""Linear layers initialised either as QDax's flax networks are or as equinox's are.

Both the policies and the TD3 critics are built from these, so one option name
(``lecun-uniform`` or ``equinox``) means the same thing everywhere.
"""

from __future__ import annotations

import math
from typing import Literal, TypeAlias

import equinox as eqx
import jax
import jax.numpy as jnp

from ..core.types import Key

Init: TypeAlias = Literal["lecun-uniform", "equinox"]
"""``lecun-uniform``: flax's ``Dense`` as QDax builds its networks; ``equinox``: equinox's default."""


def linear(
    n_in: int, n_out: int, *, init: Init, fan_in: int | None = None, use_bias: bool = True, key: Key
) -> eqx.nn.Linear:
    """A linear layer; ``lecun-uniform`` draws weights in ``±sqrt(3 / fan_in)`` and zero biases.

    ``fan_in`` (``n_in`` by default) may exceed ``n_in`` for a part of a layer
    whose input was split; ``equinox`` is equinox's default (weights and biases
    in ``±1 / sqrt(n_in)``, ``fan_in`` unused).
    """
    layer = eqx.nn.Linear(n_in, n_out, use_bias=use_bias, key=key)
    if init == "equinox":
        return layer
    limit = math.sqrt(3.0 / (n_in if fan_in is None else fan_in))
    weight = jax.random.uniform(key, (n_out, n_in), minval=-limit, maxval=limit)
    layer = eqx.tree_at(lambda module: module.weight, layer, weight)
    return eqx.tree_at(lambda module: module.bias, layer, jnp.zeros(n_out)) if use_bias else layer
