"""The rollout scorer: masking after done, fitness, fixed and random starts, repeats, action noise."""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from qdframe.core.types import policy_keys, population_size
from qdframe.envs.point_maze import PointMaze
from qdframe.policies.mlp import MLPConfig, MLPPolicy
from qdframe.scorers.rollout import RolloutScorer, RolloutScorerConfig

from helpers import defaults

MLP = defaults(MLPConfig, "activation", "init")


def scoring(**options) -> dict:
    """The scorer's options: the config's defaults with ``options``."""
    return defaults(RolloutScorerConfig, "random_starts", "repeats", "chunk", "action_noise", **options)


def population(n, *, key, hidden=(8,)):
    return eqx.filter_vmap(lambda k: MLPPolicy(2, 2, hidden, **MLP, key=k))(jax.random.split(key, n))


def constant_policy(n, action):
    """Policies whose output is ``tanh(bias)``: zero weights, a bias of atanh(action)."""
    policies = population(n, key=jax.random.key(0))
    policies = jax.tree.map(jnp.zeros_like, policies)
    bias = jnp.broadcast_to(jnp.arctanh(jnp.asarray(action)), (n, 2))
    return eqx.tree_at(lambda p: p.layers[-1].bias, policies, bias)


def test_a_policy_that_reaches_the_goal_stops_counting_rewards():
    class NearGoal(PointMaze):
        def reset(self, rng):
            state = super().reset(rng)
            position = jnp.array([-0.5, 0.6])
            return state.replace(obs=position, pipeline_state=position, info={"position": position})

    env = NearGoal(episode_length=20)
    scorer = RolloutScorer(env=env, start_key=jax.random.key(0), **scoring())
    constant = constant_policy(2, [0.0, 0.9])
    fitness, rollout = scorer(constant, keys=policy_keys(jax.random.key(1), population_size(constant)))
    mask = np.asarray(rollout.mask)
    dones = np.asarray(rollout.dones)
    # 0.6 -> 0.69 -> 0.78 (inside the goal square [0.75, 0.85]): done on the second step.
    assert dones[:, 1].all() and not dones[:, 0].any()
    assert mask[:, :2].all() and not mask[:, 2:].any()
    rewards = np.asarray(rollout.rewards)[:, :2].sum(axis=1)
    np.testing.assert_allclose(fitness, rewards, rtol=1e-6)
    np.testing.assert_array_equal(rollout.lengths, [2, 2])


def test_the_fixed_start_is_the_one_start_key_draws_for_every_policy_and_generation():
    env = PointMaze(episode_length=5)
    policies = population(4, key=jax.random.key(3))
    fixed = RolloutScorer(env=env, start_key=jax.random.key(7), **scoring())
    _, first = fixed(policies, keys=policy_keys(jax.random.key(1), population_size(policies)))
    _, second = fixed(policies, keys=policy_keys(jax.random.key(2), population_size(policies)))
    expected = np.asarray(env.reset(jax.random.key(7)).obs)
    np.testing.assert_array_equal(np.asarray(first.observations[:, 0]), np.tile(expected, (4, 1)))
    np.testing.assert_array_equal(first.observations, second.observations)


def test_random_starts_draw_each_rollout_from_its_own_key_over_the_whole_start_box():
    env = PointMaze(episode_length=2)
    n, repeats = 256, 2
    policies = population(n, key=jax.random.key(3))
    keys = policy_keys(jax.random.key(1), n)
    scorer = RolloutScorer(
        env=env, start_key=jax.random.key(7), **scoring(random_starts=True, repeats=repeats)
    )
    _, rollout = scorer(policies, keys=keys)
    starts = np.asarray(rollout.observations[:, 0])
    # rollout j of policy b starts where the task's reset puts the j-th key split from b's key
    drawn = jax.vmap(lambda key: jax.vmap(lambda k: env.reset(k).obs)(jax.random.split(key, repeats)))(keys)
    np.testing.assert_array_equal(starts, np.asarray(drawn).reshape(n * repeats, 2))
    # the task's start distribution: x uniform in [-0.1, 0.1], y uniform in [-1, -0.7]
    assert np.all((starts[:, 0] >= -0.1) & (starts[:, 0] <= 0.1))
    assert np.all((starts[:, 1] >= -1.0) & (starts[:, 1] <= -0.7))
    assert np.ptp(starts[:, 0]) > 0.18 and np.ptp(starts[:, 1]) > 0.27
    assert len({tuple(row) for row in starts}) == n * repeats


def test_repeats_roll_each_policy_out_several_times_and_average_fitness():
    env = PointMaze(episode_length=6)
    policies = population(3, key=jax.random.key(3))
    scorer = RolloutScorer(env=env, start_key=jax.random.key(0), **scoring(random_starts=True, repeats=4))
    fitness, rollout = scorer(policies, keys=policy_keys(jax.random.key(5), population_size(policies)))
    assert fitness.shape == (3,)
    assert rollout.observations.shape == (12, 6, 2) and rollout.repeats == 4
    per_rollout = env.fitness(rollout).reshape(3, 4)
    np.testing.assert_allclose(fitness, per_rollout.mean(axis=1), rtol=1e-6)


def test_positions_are_recorded_after_each_step():
    env = PointMaze(episode_length=4)
    scorer = RolloutScorer(env=env, start_key=jax.random.key(0), **scoring())
    pair = population(2, key=jax.random.key(1))
    _, rollout = scorer(pair, keys=policy_keys(jax.random.key(2), population_size(pair)))
    np.testing.assert_array_equal(rollout.extras["position"], rollout.next_observations())


def test_the_states_kept_are_those_of_the_rollouts_scored():
    env = PointMaze(episode_length=40)
    pair = population(2, key=jax.random.key(4))
    for scorer in (
        RolloutScorer(env=env, start_key=jax.random.key(0), **scoring()),
        RolloutScorer(env=env, start_key=jax.random.key(0), **scoring(random_starts=True, repeats=3)),
    ):
        keys = jax.random.split(jax.random.key(6), 2)
        fitness, rollout = scorer(pair, keys=keys)
        kept_fitness, kept, states = eqx.filter_jit(scorer.scored_states)(pair, keys=keys)
        np.testing.assert_array_equal(kept_fitness, fitness)
        np.testing.assert_array_equal(kept.observations, rollout.observations)
        np.testing.assert_array_equal(states.info["position"], rollout.extras["position"])
        np.testing.assert_array_equal(states.obs[:, :-1], rollout.observations[:, 1:])


def test_action_noise_is_each_rollout_s_own_clipped_gaussian_and_none_leaves_the_task_as_it_is():
    env = PointMaze(episode_length=100)
    policies = constant_policy(4, [0.0, -0.95])
    keys = policy_keys(jax.random.key(1), population_size(policies))
    options = {"env": env, "start_key": jax.random.key(0)}
    quiet = RolloutScorer(**options, **scoring(random_starts=True, repeats=2))
    noisy = RolloutScorer(**options, **scoring(random_starts=True, repeats=2, action_noise=0.3))
    (quiet_fitness, plain), (fitness, rollout) = quiet(policies, keys=keys), noisy(policies, keys=keys)
    # Same starts, other actions: the noise has its own stream of each rollout's key.
    np.testing.assert_array_equal(rollout.observations[:, 0], plain.observations[:, 0])
    np.testing.assert_allclose(plain.actions, np.broadcast_to([0.0, -0.95], plain.actions.shape), atol=1e-6)
    actions = np.asarray(rollout.actions)
    assert actions.min() >= -1.0 and actions.max() <= 1.0  # clipped to the task's action bounds
    assert np.mean(actions[:, :, 1] == -1.0) > 0.3  # -0.95 + noise: clipped about 43% of the time
    noise = actions[:, :, 0][np.abs(actions[:, :, 0]) < 1.0]  # 0 + noise, clipped beyond 3.3 sigma only
    assert abs(np.std(noise) - 0.3) < 0.03 and abs(np.mean(noise)) < 0.04  # 800 draws
    assert not np.array_equal(actions[0], actions[1])  # the two repeats of a policy see other noise
    assert not np.array_equal(actions[0], actions[2])  # and so do two policies
    again = noisy(policies, keys=keys)[1]
    np.testing.assert_array_equal(again.actions, rollout.actions)  # drawn from the keys alone
    assert not np.allclose(fitness, quiet_fitness)
