"""Multi-layer perceptron policies, the genotype that qdframe's emitters vary."""

from __future__ import annotations

from collections.abc import Callable
from typing import Literal

import equinox as eqx
import jax
import jax.numpy as jnp
from jaxtyping import Array, Float
from pydantic import Field, PositiveInt

from ..core.config import PolicyConfig
from ..core.protocols import Env
from ..core.types import Key
from ..nn.layers import Init, linear

ACTIVATIONS: dict[str, Callable[[Array], Array]] = {"relu": jax.nn.relu, "tanh": jnp.tanh}


class MLPPolicy(eqx.Module):
    """Observation to action through hidden layers and a ``tanh`` output in [-1, 1].

    ``init`` is ``equinox`` (equinox's default draw) or ``lecun-uniform``, the
    draw of QDax's policies (zero biases), which the PGA presets use as the paper
    did. Zero biases make a ReLU network positively homogeneous (``f(cx) = c f(x)``
    before the ``tanh``), which narrows the first population's behaviours: see
    the ``mlp`` options in the docs for what it did to Point-Maze runs.
    A population is the same module with a leading batch axis on every array
    (build it with ``eqx.filter_vmap``); emitters and archives treat it as a
    plain pytree of weights.
    """

    layers: tuple[eqx.nn.Linear, ...]
    activation: Literal["relu", "tanh"] = eqx.field(static=True)

    def __init__(
        self,
        observation_size: int,
        action_size: int,
        hidden: tuple[int, ...],
        activation: Literal["relu", "tanh"],
        *,
        init: Init,
        key: Key,
    ):
        sizes = (observation_size, *hidden, action_size)
        keys = jax.random.split(key, len(sizes) - 1)
        self.layers = tuple(
            linear(n_in, n_out, init=init, key=k)
            for n_in, n_out, k in zip(sizes[:-1], sizes[1:], keys, strict=True)
        )
        self.activation = activation

    def __call__(self, observation: Float[Array, " obs"]) -> Float[Array, " action"]:
        """The action for one observation."""
        hidden = observation
        for layer in self.layers[:-1]:
            hidden = ACTIVATIONS[self.activation](layer(hidden))
        return jnp.tanh(self.layers[-1](hidden))


class MLPFactory(eqx.Module):
    """Draws `MLPPolicy`s of one shape from keys.

    Factories of equal sizes compare equal, so the seeds of an experiment draw their
    populations with one compiled program (`qdframe.engine.assembly.draw_population`).
    """

    observation_size: int = eqx.field(static=True)
    action_size: int = eqx.field(static=True)
    hidden: tuple[int, ...] = eqx.field(static=True)
    activation: Literal["relu", "tanh"] = eqx.field(static=True)
    init: Init = eqx.field(static=True)

    def __call__(self, key: Key) -> MLPPolicy:
        """One policy drawn from ``key``."""
        sizes = (self.observation_size, self.action_size, self.hidden, self.activation)
        return MLPPolicy(*sizes, init=self.init, key=key)


class MLPConfig(PolicyConfig):
    """An MLP policy; the paper uses 64x64 on Point-Maze and Walker 2D, 256x256 on the ants."""

    name: Literal["mlp"] = "mlp"
    hidden: tuple[PositiveInt, ...] = Field(default=(64, 64))
    activation: Literal["relu", "tanh"] = "relu"
    init: Init = Field(default="equinox", description="equinox's default draw, or QDax's (lecun-uniform)")

    def build(self, env: Env) -> MLPFactory:
        """A factory of MLPs sized for the task."""
        return MLPFactory(env.observation_size, env.action_size, self.hidden, self.activation, self.init)
