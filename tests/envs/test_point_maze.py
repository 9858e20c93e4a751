"""Point-Maze dynamics: walls, goal, clipping, start distribution, Brax compatibility."""

from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from brax.envs.base import Env as BraxEnv
from brax.envs.wrappers import training

from qdframe.envs.point_maze import GOAL, PointMaze, PointMazeConfig


@pytest.fixture
def env() -> PointMaze:
    return PointMazeConfig().build()


def at(env: PointMaze, x: float, y: float):
    state = env.reset(jax.random.key(0))
    position = jnp.array([x, y])
    return state.replace(obs=position, pipeline_state=position, info={"position": position})


def move(env, x, y, ax, ay):
    return env.step(at(env, x, y), jnp.array([ax, ay]))


def test_is_a_brax_env(env):
    assert isinstance(env, BraxEnv)
    assert (env.observation_size, env.action_size, env.episode_length) == (2, 2, 200)


def test_start_distribution(env):
    starts = jax.vmap(lambda k: env.reset(k).obs)(jax.random.split(jax.random.key(1), 2000))
    x, y = np.asarray(starts).T
    assert -0.1 <= x.min() < -0.09 and 0.09 < x.max() <= 0.1
    assert -1.0 <= y.min() < -0.99 and -0.71 < y.max() <= -0.7


def test_action_is_clipped_and_scaled(env):
    state = move(env, 0.0, -0.8, 5.0, -0.3)
    np.testing.assert_allclose(state.obs, [0.1, -0.83], atol=1e-6)


def test_lower_wall_stops_a_crossing_from_below_and_keeps_x(env):
    state = move(env, 0.3, -0.55, 0.5, 1.0)
    np.testing.assert_allclose(state.obs, [0.35, -0.5], atol=1e-6)


def test_lower_wall_stops_a_crossing_from_above(env):
    state = move(env, 0.3, -0.45, 0.0, -1.0)
    np.testing.assert_allclose(state.obs, [0.3, -0.49], atol=1e-6)


def test_blocked_particle_stays_blocked_on_the_next_push(env):
    state = move(env, 0.3, -0.55, 0.0, 1.0)
    state = env.step(state, jnp.array([0.0, 1.0]))
    np.testing.assert_allclose(state.obs, [0.3, -0.5], atol=1e-6)


def test_lower_wall_opening_on_the_left_lets_the_particle_through(env):
    state = move(env, -0.7, -0.55, 0.0, 1.0)
    np.testing.assert_allclose(state.obs, [-0.7, -0.45], atol=1e-6)


def test_upper_wall_stops_from_below_and_opening_on_the_right(env):
    np.testing.assert_allclose(move(env, 0.0, 0.15, 0.0, 1.0).obs, [0.0, 0.2], atol=1e-6)
    np.testing.assert_allclose(move(env, 0.7, 0.15, 0.0, 1.0).obs, [0.7, 0.25], atol=1e-6)


def test_a_wall_meeting_the_border_cannot_be_passed_beyond_the_border(env):
    # The crossing point would lie at x < -1, outside the arena, before clipping.
    state = move(env, -0.99, 0.15, -1.0, 1.0)
    np.testing.assert_allclose(state.obs, [-1.0, 0.2], atol=1e-6)


def test_position_is_clipped_to_the_arena(env):
    np.testing.assert_allclose(move(env, 0.95, -0.95, 1.0, -1.0).obs, [1.0, -1.0], atol=1e-6)


def test_reward_is_minus_the_distance_to_the_goal(env):
    state = move(env, 0.0, -0.8, 0.0, 0.0)
    assert float(state.reward) == pytest.approx(-np.hypot(0.0 - GOAL[0], -0.8 - GOAL[1]), abs=1e-6)
    assert float(state.done) == 0.0


def test_goal_zone_ends_the_episode(env):
    assert float(move(env, -0.5, 0.72, 0.0, 0.5).done) == 1.0
    assert float(move(env, -0.5, 0.6, 0.0, 0.5).done) == 0.0


def test_brax_training_wrappers_run_it(env):
    # Brax's own wrappers mix int and float step counters; our code is held to strict promotion.
    with jax.numpy_dtype_promotion("standard"):
        _run_wrapped(env)


def _run_wrapped(env):
    wrapped = training.wrap(env, episode_length=5)
    state = jax.jit(wrapped.reset)(jax.random.split(jax.random.PRNGKey(0), 3))
    step = jax.jit(wrapped.step)
    for _ in range(6):
        state = step(state, jnp.ones((3, 2)))
    assert state.obs.shape == (3, 2)
    assert np.all(np.isfinite(np.asarray(state.obs)))


def replay(env: PointMaze, starts, actions):
    """Positions and done flags of ``env`` driven by recorded actions from recorded starts."""

    def episode(start, actions):
        def step(state, action):
            state = env.step(state, action)
            return state, (state.obs, state.done)

        return jax.lax.scan(step, at(env, start[0], start[1]), actions)[1]

    return jax.jit(jax.vmap(episode))(jnp.asarray(starts), jnp.asarray(actions))


def test_replays_qdax_episodes_step_for_step(env):
    # Recorded from QDax 0.5.0 by tests/data/record_point_maze_qdax.py: random, large and
    # wall-grazing actions; a grazing episode passes both walls' open ends.
    fixture = np.load(Path(__file__).parents[1] / "data" / "point_maze_qdax.npz")
    positions, dones = replay(env, fixture["starts"], fixture["actions"])
    assert len(fixture["kind"]) >= 200
    np.testing.assert_allclose(np.asarray(positions), fixture["positions"], atol=1e-6, rtol=0)
    first_done = lambda d: np.where(d.max(axis=1) > 0, d.argmax(axis=1), -1)  # noqa: E731
    np.testing.assert_array_equal(first_done(np.asarray(dones)), first_done(fixture["dones"]))
    assert np.sum(fixture["dones"].max(axis=1) > 0) >= 50
