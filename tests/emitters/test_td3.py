"""The TD3 emitter against QDax 0.5.0's updates, small cases with known answers, a PGA-MAP-Elites run."""

import dataclasses
from pathlib import Path

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from qdframe import Experiment
from qdframe.archives import CVTArchive
from qdframe.emitters.pga_me import PGAMEConfig
from qdframe.emitters.td3 import CRITIC_INIT, TD3, TD3Config, TD3State, TwinCritic, soft_update, value_loss
from qdframe.envs.point_maze import PointMazeConfig
from qdframe.nn.optimise import adam
from qdframe.nn.replay import ReplayBuffer, Transitions
from qdframe.policies.mlp import MLPConfig, MLPPolicy

from helpers import ARENA, cvt_archive, defaults, make_evaluation, make_rollout

MLP = defaults(MLPConfig, "activation", "init")
QDAX = np.load(Path(__file__).parents[1] / "data" / "td3_qdax.npz")
"""Recorded by ``tests/data/record_td3_qdax.py`` with QDax 0.5.0's PGA-ME emitter (see there)."""


def tiny_td3(batch_size: int = 4, **options) -> TD3:
    settings = dict(
        critic_hidden=(32, 32),
        replay_size=4096,
        critic_learning_rate=3e-3,
        transitions_batch=128,
        soft_tau=0.2,
        critic_training_steps=800,
        pg_training_steps=50,
        policy_learning_rate=1e-2,
    )
    return TD3Config(**(settings | options)).emitter(batch_size, observation_size=2, action_size=2)


def test_emitters_of_equal_configs_stack():
    """Seeds side by side stack their emitters, so equal configs must give equal optimizers."""
    first, second = tiny_td3(), tiny_td3()
    assert jax.tree.structure(first) == jax.tree.structure(second)
    assert jax.tree.structure(first) != jax.tree.structure(tiny_td3(policy_learning_rate=2e-2))


def archive_of_policies(n: int) -> CVTArchive:
    policies = jax.vmap(lambda k: MLPPolicy(2, 2, (8,), **MLP, key=k))(jax.random.split(jax.random.key(1), n))
    centroids = jnp.eye(n, 2) + jnp.arange(n)[:, None].astype(jnp.float32)
    archive = cvt_archive(centroids, jax.tree.map(lambda leaf: leaf[0], policies))
    archive, _, _ = archive.add(policies, jnp.zeros(n), centroids)
    return archive


def random_rollout(key, *, rewards, terminal):
    """16 rollouts of 32 steps over random states and actions, rewarded by ``rewards(actions)``."""
    observations = jax.random.uniform(key, (16, 32, 2), minval=-1, maxval=1)
    actions = jax.random.uniform(jax.random.fold_in(key, 1), (16, 32, 2), minval=-1, maxval=1)
    mask = np.ones((16, 32), dtype=bool)
    return make_rollout(
        observations, actions, mask, rewards=rewards(actions), dones=np.full((16, 32), terminal)
    )


def trained(emitter, archive, rollout):
    """The state after a compiled ``init`` that stores ``rollout``, then a training on it (as a ``tell``'s).

    The archive's policies stand in for the initial population.
    """
    evaluation = make_evaluation(archive.genotypes, rollout)

    def init_and_train():
        state = emitter.init(archive, evaluation, key=jax.random.key(3))
        return emitter.train(state, jax.random.key(4))

    return jax.jit(init_and_train)()


@pytest.fixture(scope="module")
def archive():
    return archive_of_policies(4)


def test_soft_update_moves_targets_by_tau():
    moved = soft_update({"w": jnp.zeros(3)}, {"w": jnp.ones(3)}, 0.25)
    np.testing.assert_allclose(moved["w"], 0.25)


@pytest.mark.slow
def test_the_critic_learns_the_discounted_value_of_a_constant_reward(archive):
    # r = 1 at every step, never terminal, discount 0.5: Q(s, a) = 1 / (1 - 0.5) = 2 for any policy.
    emitter = tiny_td3(discount=0.5)
    rollout = random_rollout(jax.random.key(2), rewards=lambda a: jnp.ones(a.shape[:2]), terminal=False)
    state = trained(emitter, archive, rollout)
    probe = jax.random.uniform(jax.random.key(4), (64, 2), minval=-1, maxval=1)
    for values in state.critic.values(probe, probe):
        assert float(jnp.mean(jnp.abs(values - 2.0))) < 0.05
        np.testing.assert_allclose(values, 2.0, atol=0.2)


@pytest.mark.slow
def test_policy_gradient_offspring_climb_the_critic(archive):
    # Terminal steps with r = -|a - 0.5|^2: the critic learns Q(s, a) = r, and
    # the offspring's actions move towards (0.5, 0.5).
    def reward(actions):
        return -jnp.sum((actions - 0.5) ** 2, axis=-1)

    emitter = tiny_td3()
    rollout = random_rollout(jax.random.key(2), rewards=reward, terminal=True)
    state = trained(emitter, archive, rollout)
    offspring = jax.jit(lambda s: emitter.ask(s, archive, key=jax.random.key(5)))(state)
    probe = jax.random.uniform(jax.random.key(6), (128, 2), minval=-1, maxval=1)

    def mean_reward(policies):
        return jax.vmap(lambda p: jnp.mean(reward(jax.vmap(p)(probe))))(policies)

    parents = archive.genotypes
    assert jax.tree.leaves(offspring)[0].shape[0] == 4  # 3 improved elites and the greedy actor
    assert float(jnp.max(mean_reward(parents))) < float(jnp.min(mean_reward(offspring)[:3]))


def test_pga_me_gives_the_ga_the_floor_of_its_share_as_qdax_does():
    for batch, pg in ((128, 64), (5, 3), (7, 4)):
        mixture = PGAMEConfig().build(PointMazeConfig().build(), ARENA, batch)
        assert [emitter.batch_size for emitter in mixture.emitters] == [pg, batch - pg]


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


# --- Differential tests against QDax 0.5.0 (tests/data/td3_qdax.npz) ---------------------------


def qdax_emitter(**options) -> TD3:
    """qdframe's defaults at the fixture's sizes: 2 policy-gradient offspring and the greedy actor."""
    config = TD3Config(critic_hidden=(8, 8), transitions_batch=16)
    emitter = config.emitter(3, observation_size=3, action_size=2)
    for part in ("critic", "greedy", "policy"):
        rate = getattr(config, f"{part}_learning_rate")
        assert rate == pytest.approx(float(QDAX[f"{part}_learning_rate"]))
        assert getattr(emitter, f"{part}_optimizer") is adam(rate)
    assert emitter.noise_clip == pytest.approx(float(QDAX["noise_clip"]))
    for name in ("policy_noise", "discount", "reward_scale", "soft_tau", "policy_delay"):
        assert getattr(emitter, name) == pytest.approx(float(QDAX[name]))
    return dataclasses.replace(emitter, **options)


def dense(prefix: str) -> tuple[jax.Array, jax.Array]:
    """A flax ``Dense``'s kernel as an equinox weight (``out, in``, batch axes kept) and its bias."""
    return jnp.asarray(np.swapaxes(QDAX[prefix + "/kernel"], -1, -2)), jnp.asarray(QDAX[prefix + "/bias"])


def policy_from(prefix: str) -> MLPPolicy:
    """QDax's policy MLP (``Dense_0`` relu, ``Dense_1`` tanh) as an `MLPPolicy`, batched if stored so."""
    layers = [dense(f"{prefix}/Dense_{i}") for i in range(2)]
    template = MLPPolicy(3, 2, (8,), **MLP, key=jax.random.key(0))
    return eqx.tree_at(
        lambda p: [leaf for layer in p.layers for leaf in (layer.weight, layer.bias)],
        template,
        [leaf for layer in layers for leaf in layer],
    )


def critic_from(prefix: str) -> TwinCritic:
    """QDax's ``QModule`` (``MLP_0``, ``MLP_1``) as a `TwinCritic`, each first kernel split by input."""
    leaves = []
    for c in range(2):
        weight, bias = dense(f"{prefix}/MLP_{c}/Dense_0")
        leaves += [weight[:, :3], bias, weight[:, 3:]]
        for i in (1, 2):
            leaves += list(dense(f"{prefix}/MLP_{c}/Dense_{i}"))
    template = TwinCritic(
        3, 2, (8, 8), init=CRITIC_INIT, key=jax.random.key(0)
    )
    return eqx.tree_at(lambda t: critic_leaves(t), template, leaves)


def critic_leaves(critic: TwinCritic) -> list[jax.Array]:
    return [
        leaf
        for q in (critic.first, critic.second)
        for leaf in (q.state_layer.weight, q.state_layer.bias, q.action_layer.weight)
        + tuple(x for layer in q.layers for x in (layer.weight, layer.bias))
    ]


def batch_from(prefix: str) -> Transitions:
    """A QDax minibatch; its ``dones`` is 1 on truncated steps too, qdframe's ``terminals`` is not."""
    dones, truncations = QDAX[prefix + "/dones"], QDAX[prefix + "/truncations"]
    return Transitions(
        observations=jnp.asarray(QDAX[prefix + "/obs"]),
        actions=jnp.asarray(QDAX[prefix + "/actions"]),
        rewards=jnp.asarray(QDAX[prefix + "/rewards"]),
        next_observations=jnp.asarray(QDAX[prefix + "/next_obs"]),
        terminals=jnp.asarray(dones * (1.0 - truncations)),
        truncations=jnp.asarray(truncations),
    )


def qdax_state(emitter: TD3, critic: str = "critic", target_critic: str = "target_critic") -> TD3State:
    """The fixture's networks with fresh Adam moments, as before QDax's first steps."""
    online, actor = critic_from(critic), policy_from("actor")
    return TD3State(
        critic=online,
        target_critic=critic_from(target_critic),
        actor=actor,
        target_actor=policy_from("target_actor"),
        critic_opt_state=emitter.critic_optimizer.init(online),
        actor_opt_state=emitter.greedy_optimizer.init(actor),
        buffer=ReplayBuffer(16, 3, 2),
        steps=jnp.zeros((), jnp.int32),
    )


def assert_tree_close(ours, expected, atol=1e-5):
    for one, other in zip(jax.tree.leaves(ours), jax.tree.leaves(expected), strict=True):
        np.testing.assert_allclose(one, other, atol=atol, rtol=0)


def test_the_critic_loss_and_its_gradient_match_qdax():
    emitter = qdax_emitter()
    state = qdax_state(emitter)
    batch, noise = batch_from("critic_batch/0"), jnp.asarray(QDAX["critic_noise/0"])
    loss, gradient = jax.value_and_grad(emitter.critic_loss)(state.critic, state, batch, noise)
    np.testing.assert_allclose(loss, QDAX["critic_loss"], atol=1e-5, rtol=0)
    assert_tree_close(critic_leaves(gradient), critic_leaves(critic_from("critic_gradient")))


def test_two_critic_steps_and_their_target_updates_match_qdax():
    emitter = qdax_emitter()
    state = qdax_state(emitter)
    for step in range(2):
        state = emitter.critic_step(
            state, batch_from(f"critic_batch/{step}"), jnp.asarray(QDAX[f"critic_noise/{step}"])
        )
        assert_tree_close(critic_leaves(state.critic), critic_leaves(critic_from(f"critic_after/{step}")))
        assert_tree_close(
            critic_leaves(state.target_critic), critic_leaves(critic_from(f"target_critic_after/{step}"))
        )
    assert_tree_close(state.target_actor, policy_from("target_actor"))  # untouched by critic steps


def test_the_greedy_actor_step_after_the_critic_steps_matches_qdax():
    emitter = qdax_emitter()
    state = qdax_state(emitter, critic="critic_after/1", target_critic="target_critic_after/1")
    batch = batch_from("actor_batch")
    loss, gradient = jax.value_and_grad(value_loss)(state.actor, state.critic.first, batch.observations)
    np.testing.assert_allclose(loss, QDAX["actor_loss"], atol=1e-5, rtol=0)
    assert_tree_close(gradient, policy_from("actor_gradient"))
    after = emitter.actor_step(state, batch)
    assert_tree_close(after.actor, policy_from("actor_after"))
    assert_tree_close(after.target_actor, policy_from("target_actor_after"))
    assert_tree_close(critic_leaves(after.target_critic), critic_leaves(state.target_critic), atol=0)


def test_the_policy_gradient_variation_matches_qdax():
    emitter = qdax_emitter()
    critic, parents = critic_from("critic_after/1"), policy_from("parents")
    observations = jnp.stack([jnp.asarray(QDAX[f"pg_batch/{step}/obs"]) for step in range(2)])
    loss, gradient = jax.vmap(jax.value_and_grad(value_loss), in_axes=(0, None, None))(
        parents, critic.first, observations[0]
    )
    np.testing.assert_allclose(loss, QDAX["pg_loss"], atol=1e-5, rtol=0)
    assert_tree_close(gradient, policy_from("pg_gradient"))
    for steps in (1, 2):
        offspring = emitter.improve(critic, parents, observations[:steps])
        assert_tree_close(offspring, policy_from(f"pg_after/{steps - 1}"))


# --- What QDax's stack does beyond the recorded steps ----------------------------------------------


def small_batch(key, truncated: bool) -> Transitions:
    keys = jax.random.split(key, 4)
    return Transitions(
        observations=jax.random.uniform(keys[0], (16, 3), minval=-1, maxval=1),
        actions=jax.random.uniform(keys[1], (16, 2), minval=-1, maxval=1),
        rewards=jax.random.normal(keys[2], (16,)),
        next_observations=jax.random.uniform(keys[3], (16, 3), minval=-1, maxval=1),
        terminals=jnp.zeros(16),
        truncations=jnp.full(16, float(truncated)),
    )


def test_the_target_critic_moves_on_every_critic_step_and_not_with_the_actor():
    batch, noise = small_batch(jax.random.key(0), truncated=False), jnp.zeros((16, 2))
    emitter = qdax_emitter()
    state = qdax_state(emitter)
    before = critic_leaves(state.target_critic)

    def moved(after):
        return any(
            not np.array_equal(a, b) for a, b in zip(critic_leaves(after.target_critic), before, strict=True)
        )

    assert moved(emitter.critic_step(state, batch, noise))
    assert not moved(emitter.actor_step(state, batch))


def test_truncated_steps_carry_no_loss():
    emitter = qdax_emitter()
    state = qdax_state(emitter)
    noise = jnp.zeros((16, 2))
    for truncated in (True, False):
        batch = small_batch(jax.random.key(1), truncated=truncated)
        loss = float(emitter.critic_loss(state.critic, state, batch, noise))
        assert (loss == 0.0) == truncated


def test_init_stores_the_initial_population_and_trains_nothing(archive):
    rollout = random_rollout(jax.random.key(2), rewards=lambda a: a[..., 0], terminal=False)
    evaluation = make_evaluation(archive.genotypes, rollout)
    emitter = tiny_td3(critic_training_steps=3)
    stored = eqx.filter_jit(emitter.init)(archive, evaluation, key=jax.random.key(0))
    assert int(stored.buffer.size) == 16 * 32 and int(stored.steps) == 0
    assert_tree_close(critic_leaves(stored.critic), critic_leaves(stored.target_critic), atol=0)


def test_the_greedy_actor_starts_as_the_first_genotype(archive):
    rollout = random_rollout(jax.random.key(2), rewards=lambda a: a[..., 0], terminal=False)
    outsiders = jax.vmap(lambda k: MLPPolicy(2, 2, (8,), **MLP, key=k))(
        jax.random.split(jax.random.key(9), 16)
    )
    evaluation = make_evaluation(outsiders, rollout)
    first = eqx.filter_jit(tiny_td3().init)(archive, evaluation, key=jax.random.key(0)).actor
    assert_tree_close(first, jax.tree.map(lambda leaf: leaf[0], outsiders), atol=0)


def test_critics_are_drawn_lecun_uniform_with_zero_biases():
    critic = TwinCritic(3, 2, (8, 8), init=CRITIC_INIT, key=jax.random.key(0))
    biases = [layer.bias for q in (critic.first, critic.second) for layer in (q.state_layer, *q.layers)]
    assert all(not np.any(bias) for bias in biases)
    # The split first layer is drawn as one layer over the 5 inputs of (s, a).
    first = jnp.concatenate([critic.first.state_layer.weight, critic.first.action_layer.weight], axis=1)
    largest = float(jnp.max(jnp.abs(first)))
    assert 1 / np.sqrt(3) < largest <= np.sqrt(3 / 5)


@pytest.mark.slow
def test_policy_gradient_minibatches_come_from_the_ask_key():
    """QDax 0.5.0 draws ``emit_pg``'s minibatches from the emitter state's key and never advances it,
    so the next critic training starts from the very same key (a key reuse qdframe does not copy):
    here one elite, one state, two ask keys must give two different offspring."""
    archive = archive_of_policies(1)
    rollout = random_rollout(jax.random.key(2), rewards=lambda a: a[..., 0], terminal=False)
    emitter = tiny_td3(batch_size=2, transitions_batch=8, pg_training_steps=3, critic_training_steps=4)
    state = trained(emitter, archive, rollout)
    one, two = (emitter.ask(state, archive, key=jax.random.key(k)) for k in (0, 1))
    assert not np.allclose(one.layers[0].weight[0], two.layers[0].weight[0])
