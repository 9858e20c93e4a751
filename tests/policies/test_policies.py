"""MLP policies: shapes, output range, and the two weight initialisations."""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from qdframe.envs.point_maze import PointMazeConfig
from qdframe.nn.layers import linear
from qdframe.policies.mlp import MLPConfig, MLPPolicy

from helpers import defaults

MLP = defaults(MLPConfig, "activation", "init")


def test_actions_are_tanh_outputs_of_the_right_size(key):
    policy = MLPPolicy(3, 2, (16, 16), **MLP, key=key)
    actions = jax.vmap(policy)(10.0 * jax.random.normal(key, (64, 3)))
    assert actions.shape == (64, 2)
    assert float(jnp.max(jnp.abs(actions))) <= 1.0


def test_lecun_uniform_draws_weights_as_qdax_does_with_zero_biases(key):
    policy = MLPPolicy(30, 8, (256, 256), **(MLP | {"init": "lecun-uniform"}), key=key)
    for layer in policy.layers:
        fan_in = layer.weight.shape[1]
        limit = math.sqrt(3.0 / fan_in)
        assert float(jnp.max(jnp.abs(layer.weight))) <= limit
        # Uniform on [-limit, limit]: standard deviation sqrt(1 / fan_in).
        assert float(jnp.std(layer.weight)) == pytest.approx(math.sqrt(1.0 / fan_in), rel=0.05)
        np.testing.assert_array_equal(layer.bias, 0.0)


def test_equinox_init_is_the_default_with_random_biases(key):
    policy = MLPPolicy(30, 8, (256,), **MLP, key=key)
    first = policy.layers[0]
    assert float(jnp.max(jnp.abs(first.weight))) <= 1.0 / math.sqrt(30)
    assert float(jnp.max(jnp.abs(first.bias))) > 0.0


def test_a_split_layer_part_is_drawn_with_the_whole_layer_fan_in(key):
    part = linear(2, 64, init="lecun-uniform", fan_in=10, key=key)
    assert float(jnp.max(jnp.abs(part.weight))) <= math.sqrt(3.0 / 10) < math.sqrt(3.0 / 2)
    assert float(jnp.max(jnp.abs(part.weight))) > 0.9 * math.sqrt(3.0 / 10)


def test_config_passes_its_init_to_the_policies():
    make = MLPConfig().build(PointMazeConfig().build())
    assert float(jnp.max(jnp.abs(make(jax.random.key(0)).layers[0].bias))) > 0.0
    make = MLPConfig(init="lecun-uniform").build(PointMazeConfig().build())
    np.testing.assert_array_equal(make(jax.random.key(0)).layers[0].bias, 0.0)
