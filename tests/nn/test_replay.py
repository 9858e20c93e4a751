"""The circular replay buffer: order, wrap-around, validity, sampling."""

import jax
import jax.numpy as jnp
import numpy as np

from qdframe.nn.replay import ReplayBuffer, Transitions

from helpers import make_rollout


def numbered(values, valid=None):
    """Transitions whose every field carries the number ``v``; all valid unless told."""
    v = jnp.asarray(values, dtype=jnp.float32)
    transitions = Transitions(
        observations=v[:, None] * jnp.ones((1, 2)),
        actions=v[:, None] * jnp.ones((1, 1)),
        rewards=v,
        next_observations=v[:, None] * jnp.ones((1, 2)),
        terminals=jnp.zeros_like(v),
        truncations=jnp.zeros_like(v),
    )
    return transitions, jnp.ones(len(values), dtype=bool) if valid is None else jnp.asarray(valid)


def test_the_buffer_fills_in_order_and_wraps_around():
    buffer = ReplayBuffer(5, 2, 1)
    buffer = buffer.add(*numbered([1, 2, 3]))
    assert (int(buffer.position), int(buffer.size)) == (3, 3)
    buffer = buffer.add(*numbered([4, 5, 6, 7]))
    np.testing.assert_array_equal(buffer.data.rewards, [6, 7, 3, 4, 5])
    assert (int(buffer.position), int(buffer.size)) == (2, 5)


def test_only_valid_transitions_are_stored():
    buffer = ReplayBuffer(4, 2, 1).add(*numbered([1, 2, 3, 4], valid=[True, False, True, False]))
    np.testing.assert_array_equal(buffer.data.rewards[:2], [1, 3])
    assert int(buffer.size) == 2


def test_a_batch_larger_than_the_buffer_keeps_its_newest():
    buffer = ReplayBuffer(3, 2, 1).add(*numbered([9])).add(*numbered([1, 2, 3, 4, 5]))
    assert sorted(np.asarray(buffer.data.rewards).tolist()) == [3, 4, 5]
    assert (int(buffer.position), int(buffer.size)) == (0, 3)


def test_sampling_draws_only_filled_entries():
    buffer = ReplayBuffer(100, 2, 1).add(*numbered([7, 8]))
    drawn = np.asarray(buffer.sample(200, key=jax.random.key(0)).rewards)
    assert set(drawn.tolist()) == {7.0, 8.0}


def test_transitions_from_a_rollout_pair_steps_with_their_successors():
    observations = np.arange(6, dtype=np.float32).reshape(1, 3, 2)
    rollout = make_rollout(observations, np.zeros((1, 3, 1)), [[True, True, False]])
    transitions, valid = Transitions.from_rollout(rollout, reward_scale=2.0)
    np.testing.assert_array_equal(transitions.next_observations[0], observations[0, 1])
    np.testing.assert_array_equal(valid, [True, True, False])


def test_only_a_valid_last_step_that_is_not_done_is_truncated():
    # Rollout 0 runs the full length; 1 ends by ``done`` at the last step; 2 ends by ``done`` earlier.
    mask = [[True, True, True], [True, True, True], [True, True, False]]
    dones = [[False, False, False], [False, False, True], [False, True, False]]
    rollout = make_rollout(np.zeros((3, 3, 2)), np.zeros((3, 3, 1)), mask, dones=dones)
    transitions, _ = Transitions.from_rollout(rollout)
    np.testing.assert_array_equal(transitions.truncations.reshape(3, 3), [[0, 0, 1], [0, 0, 0], [0, 0, 0]])
    np.testing.assert_array_equal(transitions.terminals.reshape(3, 3), np.asarray(dones, dtype=np.float32))
