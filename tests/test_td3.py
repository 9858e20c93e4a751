"""The TD3 emitter against small cases with known answers, and a PGA-MAP-Elites run."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from qdframe import Experiment
from qdframe.archives import CVTArchive
from qdframe.emitters.mixture import split_batch
from qdframe.emitters.td3 import TD3, soft_update
from qdframe.policies.mlp import MLPPolicy

from helpers import make_rollout


def tiny_td3(**options) -> TD3:
    settings = dict(
        batch_size=4,
        observation_size=2,
        action_size=2,
        critic_hidden=(32, 32),
        replay_size=4096,
        critic_learning_rate=3e-3,
        transitions_batch=128,
        soft_tau=0.2,
        critic_training_steps=800,
        pg_training_steps=50,
        policy_learning_rate=1e-2,
    )
    return TD3(**(settings | options))


def archive_of_policies(n: int) -> CVTArchive:
    policies = jax.vmap(lambda k: MLPPolicy(2, 2, (8,), key=k))(jax.random.split(jax.random.key(1), n))
    centroids = jnp.eye(n, 2) + jnp.arange(n)[:, None].astype(jnp.float32)
    archive = CVTArchive(centroids, jax.tree.map(lambda leaf: leaf[0], policies))
    archive, _ = archive.add(policies, centroids, jnp.zeros(n))
    return archive


def random_rollout(key, *, rewards, terminal):
    """16 rollouts of 32 steps over random states and actions, rewarded by ``rewards(actions)``."""
    observations = jax.random.uniform(key, (16, 32, 2), minval=-1, maxval=1)
    actions = jax.random.uniform(jax.random.fold_in(key, 1), (16, 32, 2), minval=-1, maxval=1)
    mask = np.ones((16, 32), dtype=bool)
    return make_rollout(
        observations, actions, mask, rewards=rewards(actions), dones=np.full((16, 32), terminal)
    )


def tell(emitter, state, archive, rollout):
    """Compiled ``tell`` with the archive's policies standing in for the batch's genotypes."""
    fitness = jnp.zeros(rollout.observations.shape[0])
    return jax.jit(
        lambda s: emitter.tell(s, archive, archive.genotypes, fitness, rollout, key=jax.random.key(3))
    )(state)


@pytest.fixture(scope="module")
def archive():
    return archive_of_policies(4)


def test_soft_update_moves_targets_by_tau():
    moved = soft_update({"w": jnp.zeros(3)}, {"w": jnp.ones(3)}, 0.25)
    np.testing.assert_allclose(moved["w"], 0.25)


def test_the_critic_learns_the_discounted_value_of_a_constant_reward(archive):
    # r = 1 at every step, never terminal, discount 0.5: Q(s, a) = 1 / (1 - 0.5) = 2 for any policy.
    emitter = tiny_td3(discount=0.5)
    state = emitter.init(archive, key=jax.random.key(0))
    rollout = random_rollout(jax.random.key(2), rewards=lambda a: jnp.ones(a.shape[:2]), terminal=False)
    state = tell(emitter, state, archive, rollout)
    probe = jax.random.uniform(jax.random.key(4), (64, 2), minval=-1, maxval=1)
    first, second = state.critic.values(probe, probe)
    np.testing.assert_allclose(first, 2.0, atol=0.15)
    np.testing.assert_allclose(second, 2.0, atol=0.15)


def test_policy_gradient_offspring_climb_the_critic(archive):
    # Terminal steps with r = -|a - 0.5|^2: the critic learns Q(s, a) = r, and
    # the offspring's actions move towards (0.5, 0.5).
    def reward(actions):
        return -jnp.sum((actions - 0.5) ** 2, axis=-1)

    emitter = tiny_td3()
    state = emitter.init(archive, key=jax.random.key(0))
    rollout = random_rollout(jax.random.key(2), rewards=reward, terminal=True)
    state = tell(emitter, state, archive, rollout)
    offspring = jax.jit(lambda s: emitter.ask(s, archive, key=jax.random.key(5)))(state)
    probe = jax.random.uniform(jax.random.key(6), (128, 2), minval=-1, maxval=1)

    def mean_reward(policies):
        return jax.vmap(lambda p: jnp.mean(reward(jax.vmap(p)(probe))))(policies)

    parents = archive.genotypes
    assert jax.tree.leaves(offspring)[0].shape[0] == 4  # 3 improved elites and the greedy actor
    assert float(jnp.max(mean_reward(parents))) < float(jnp.min(mean_reward(offspring)[:3]))


def test_the_batch_is_split_by_proportion_exactly():
    assert split_batch(128, (0.5, 0.5)) == (64, 64)
    assert split_batch(10, (1.0, 2.0)) == (3, 7)
    assert sum(split_batch(127, (0.3, 0.3, 0.4))) == 127


@pytest.mark.slow
def test_a_pga_map_elites_run_improves_within_a_few_generations():
    experiment = Experiment.model_validate(
        {
            "env": {"name": "point-maze", "episode_length": 50},
            "policy": {"name": "mlp", "hidden": [16, 16]},
            "descriptor": {"name": "last-position"},
            "archive": {"name": "cvt", "centroids": 64, "samples": 2000},
            "emitter": {
                "name": "pga-me",
                "td3": {
                    "critic_hidden": [16, 16],
                    "critic_training_steps": 50,
                    "pg_training_steps": 20,
                    "replay_size": 20000,
                },
            },
            "batch_size": 16,
            "generations": 6,
            "log_every": 3,
        }
    )
    result = experiment.run(progress=False)
    best = result.metrics["max_fitness"]
    assert best[-1] > best[0]
    # The buffer holds the valid steps of all 7 scored batches (initial population included).
    size = int(result.state.emitter_state[0].buffer.size)
    assert 6 * 16 < size <= 7 * 16 * 50
