"""DCRL-MAP-Elites against QDax 0.5.0's DCRL emitter, its emitter's parts, and a short run."""

import dataclasses
from pathlib import Path

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from qdframe import Experiment
from qdframe.core.registry import lookup
from qdframe.core.spaces import Simplex, Unbounded
from qdframe.emitters.dcrl_me import DCRL, DCRLMEConfig, DCRLState, similarity
from qdframe.emitters.iso_line import IsoLine
from qdframe.emitters.mixture import Mixture
from qdframe.emitters.td3 import TD3State, TwinCritic, value_loss
from qdframe.envs.point_maze import PointMazeConfig
from qdframe.nn.replay import ReplayBuffer, Transitions
from qdframe.policies.mlp import MLPConfig, MLPPolicy

from helpers import ARENA, cvt_archive, defaults, make_evaluation, make_rollout

MLP = defaults(MLPConfig, "activation", "init")
QDAX = np.load(Path(__file__).parents[1] / "data" / "dcrl_qdax.npz")
"""Recorded by ``tests/data/record_dcrl_qdax.py`` with QDax 0.5.0's DCRL emitter (see there)."""
OBS, ACTION, DESC = 3, 2, 2
BOUNDS = (tuple(QDAX["lower"].tolist()), tuple(QDAX["upper"].tolist()))


def qdax_emitter() -> DCRL:
    """qdframe's defaults at the fixture's sizes: 2 policy-gradient offspring and 3 injected ones."""
    config = DCRLMEConfig(td3={"critic_hidden": (8, 8), "transitions_batch": 16, "pg_training_steps": 2})
    emitter = config.emitter(2, 3, OBS, ACTION, BOUNDS)
    assert config.lengthscale == pytest.approx(float(QDAX["lengthscale"]))
    for name in ("critic_learning_rate", "greedy_learning_rate", "policy_learning_rate"):
        assert getattr(config.td3, name) == pytest.approx(float(QDAX[name]))
    for name in ("noise_clip", "policy_noise", "discount", "reward_scale", "soft_tau", "policy_delay"):
        assert getattr(emitter.learner, name) == pytest.approx(float(QDAX[name]))
    return emitter


def test_the_defaults_are_qdax_dcrl_me_defaults():
    config = DCRLMEConfig()
    assert config.lengthscale == pytest.approx(float(QDAX["default/lengthscale"]))
    assert config.td3.critic_training_steps == int(QDAX["default/num_critic_training_steps"])
    assert config.td3.pg_training_steps == int(QDAX["default/num_pg_training_steps"])
    assert config.td3.transitions_batch == int(QDAX["default/batch_size"])
    assert config.td3.replay_size == int(QDAX["default/replay_buffer_size"])
    assert config.td3.critic_hidden == tuple(QDAX["default/critic_hidden_layer_size"].tolist())
    # a td3 section changes QDax's DCRL defaults, not the paper's TD3 ones
    assert (
        DCRLMEConfig(td3={"critic_hidden": [8]}).td3.critic_training_steps == config.td3.critic_training_steps
    )
    # QDax's DCRLMEConfig: 128 GA, 64 policy-gradient and 64 injected offspring of 256.
    assert config.shares(256) == (64, 64, 128)
    assert lookup("emitters", "dcrl-me") is DCRLMEConfig


def dense(prefix: str) -> tuple[jax.Array, jax.Array]:
    """A flax ``Dense``'s kernel as an equinox weight (``out, in``, batch axes kept) and its bias."""
    return jnp.asarray(np.swapaxes(QDAX[prefix + "/kernel"], -1, -2)), jnp.asarray(QDAX[prefix + "/bias"])


def policy_from(prefix: str, inputs: int) -> MLPPolicy:
    """QDax's ``MLP``/``MLPDC`` (``Dense_0`` relu, ``Dense_1`` tanh) as an `MLPPolicy` of ``inputs``."""
    layers = [dense(f"{prefix}/Dense_{i}") for i in range(2)]
    template = MLPPolicy(inputs, ACTION, (8,), **MLP, key=jax.random.key(0))
    return eqx.tree_at(policy_leaves, template, [leaf for layer in layers for leaf in layer])


def policy_leaves(policy: MLPPolicy) -> list[jax.Array]:
    return [leaf for layer in policy.layers for leaf in (layer.weight, layer.bias)]


def critic_from(prefix: str) -> TwinCritic:
    """QDax's ``QModuleDC`` as a `TwinCritic` over ``[obs, descriptor]``.

    QDax's first kernel reads ``[obs, action, descriptor]``: its observation and
    descriptor rows make qdframe's state layer, its action rows the action layer.
    """
    state_rows = [*range(OBS), *range(OBS + ACTION, OBS + ACTION + DESC)]
    action_rows = list(range(OBS, OBS + ACTION))
    leaves = []
    for c in range(2):
        weight, bias = dense(f"{prefix}/MLPDC_{c}/Dense_0")
        leaves += [weight[:, state_rows], bias, weight[:, action_rows]]
        for i in (1, 2):
            leaves += list(dense(f"{prefix}/MLPDC_{c}/Dense_{i}"))
    template = TwinCritic(OBS + DESC, ACTION, (8, 8), init="lecun-uniform", key=jax.random.key(0))
    return eqx.tree_at(critic_leaves, template, leaves)


def critic_leaves(critic: TwinCritic) -> list[jax.Array]:
    return [
        leaf
        for q in (critic.first, critic.second)
        for leaf in (q.state_layer.weight, q.state_layer.bias, q.action_layer.weight)
        + tuple(x for layer in q.layers for x in (layer.weight, layer.bias))
    ]


def batch_from(prefix: str, emitter: DCRL) -> Transitions:
    """A QDax minibatch as qdframe's buffer holds it: ``[s, d']``, reweighted reward, QDax's dones split."""
    q = {name: jnp.asarray(QDAX[f"{prefix}/{name}"]) for name in ("obs", "next_obs", "desc", "desc_prime")}
    dones, truncations = QDAX[prefix + "/dones"], QDAX[prefix + "/truncations"]
    weight = similarity(q["desc"], q["desc_prime"], emitter.lengthscale)
    return Transitions(
        observations=jnp.concatenate([q["obs"], q["desc_prime"]], axis=1),
        actions=jnp.asarray(QDAX[prefix + "/actions"]),
        rewards=weight * jnp.asarray(QDAX[prefix + "/rewards"]),
        next_observations=jnp.concatenate([q["next_obs"], q["desc_prime"]], axis=1),
        terminals=jnp.asarray(dones * (1.0 - truncations)),
        truncations=jnp.asarray(truncations),
    )


def qdax_state(emitter: DCRL, critic: str = "critic", target_critic: str = "target_critic") -> TD3State:
    online, actor = critic_from(critic), policy_from("actor", OBS + DESC)
    learner = emitter.learner
    return TD3State(
        critic=online,
        target_critic=critic_from(target_critic),
        actor=actor,
        target_actor=policy_from("target_actor", OBS + DESC),
        critic_opt_state=learner.critic_optimizer.init(online),
        actor_opt_state=learner.greedy_optimizer.init(actor),
        buffer=ReplayBuffer(16, OBS + DESC, ACTION),
        steps=jnp.zeros((), jnp.int32),
    )


def assert_tree_close(ours, expected, tolerance=1e-5):
    for one, other in zip(jax.tree.leaves(ours), jax.tree.leaves(expected), strict=True):
        np.testing.assert_allclose(one, other, atol=tolerance, rtol=tolerance)


# --- Differential tests against QDax 0.5.0 (tests/data/dcrl_qdax.npz) ---------------------------


def test_rewards_are_reweighted_by_descriptor_similarity_as_in_qdax():
    emitter = qdax_emitter()
    for step in range(2):
        batch = batch_from(f"critic_batch/{step}", emitter)
        np.testing.assert_allclose(batch.rewards, QDAX[f"critic_batch/{step}/weighted_rewards"], rtol=1e-6)


def test_the_conditioned_critic_loss_and_steps_match_qdax():
    emitter = qdax_emitter()
    state = qdax_state(emitter)
    batch, noise = batch_from("critic_batch/0", emitter), jnp.asarray(QDAX["critic_noise/0"])
    loss = emitter.learner.critic_loss(state.critic, state, batch, noise)
    np.testing.assert_allclose(loss, QDAX["critic_loss"], atol=1e-5, rtol=1e-5)
    for step in range(2):
        batch = batch_from(f"critic_batch/{step}", emitter)
        state = emitter.learner.critic_step(state, batch, jnp.asarray(QDAX[f"critic_noise/{step}"]))
        assert_tree_close(critic_leaves(state.critic), critic_leaves(critic_from(f"critic_after/{step}")))
        assert_tree_close(
            critic_leaves(state.target_critic), critic_leaves(critic_from(f"target_critic_after/{step}"))
        )


def test_the_conditioned_actor_step_matches_qdax():
    emitter = qdax_emitter()
    state = qdax_state(emitter, critic="critic_after/1", target_critic="target_critic_after/1")
    batch = batch_from("actor_batch", emitter)
    loss = value_loss(state.actor, state.critic.first, batch.observations)
    np.testing.assert_allclose(loss, QDAX["actor_loss"], atol=1e-5, rtol=1e-5)
    after = emitter.learner.actor_step(state, batch)
    assert_tree_close(after.actor, policy_from("actor_after", OBS + DESC))
    assert_tree_close(after.target_actor, policy_from("target_actor_after", OBS + DESC))


def test_the_policy_gradient_towards_each_parents_descriptor_matches_qdax():
    emitter = qdax_emitter()
    critic, parents = critic_from("critic_after/1"), policy_from("parents", OBS)
    aims = emitter.normalise(jnp.asarray(QDAX["parent_descriptors"]))
    samples = jnp.stack(
        [
            jnp.concatenate([QDAX[f"pg_batch/{s}/obs"], QDAX[f"pg_batch/{s}/desc_prime"]], axis=1)
            for s in range(2)
        ]
    )
    for steps in (1, 2):
        offspring = emitter.improve(critic, parents, samples[:steps], aims)
        assert_tree_close(offspring, policy_from(f"pg_after/{steps - 1}", OBS))
    # The loss QDax's first step descended, from the whole (unsplit) first layer.
    loss = jax.vmap(
        lambda p, aim: (
            -jnp.mean(
                jax.vmap(critic.first)(
                    jnp.concatenate([samples[0, :, :OBS], jnp.broadcast_to(aim, (16, DESC))], axis=1),
                    jax.vmap(p)(samples[0, :, :OBS]),
                )
            )
        )
    )(parents, aims)
    np.testing.assert_allclose(loss, QDAX["pg_loss"], atol=1e-5, rtol=1e-5)


def test_actor_injection_matches_qdax():
    emitter = qdax_emitter()
    actor = policy_from("actor_after", OBS + DESC)
    template = MLPPolicy(OBS, ACTION, (8,), **MLP, key=jax.random.key(0))
    aims = emitter.normalise(jnp.asarray(QDAX["ai_descriptors"]))
    injected = jax.vmap(lambda aim: emitter.inject(actor, template, aim))(aims)
    assert_tree_close(injected, policy_from("ai", OBS))


# --- The emitter's parts --------------------------------------------------------------------------


def tiny_config(**options) -> DCRLMEConfig:
    learning = dict(
        critic_hidden=(16, 16),
        replay_size=2048,
        transitions_batch=32,
        critic_training_steps=4,
        pg_training_steps=3,
    )
    settings = dict(td3=learning, descriptor_bounds=((-1.0, -1.0), (1.0, 1.0)))
    return DCRLMEConfig(**(settings | options))


def population(n: int, key: int = 1) -> MLPPolicy:
    return jax.vmap(lambda k: MLPPolicy(2, 2, (8,), **MLP, key=k))(jax.random.split(jax.random.key(key), n))


def scored(policies: MLPPolicy, key: int = 2, **options):
    """An `Evaluation` of random 8-step rollouts of ``policies``; descriptors are their last positions."""
    n = jax.tree.leaves(policies)[0].shape[0]
    rng = np.random.default_rng(key)
    observations = rng.uniform(-1, 1, (n, 8, 2))
    rollout = make_rollout(
        observations,
        rng.uniform(-1, 1, (n, 8, 2)),
        np.ones((n, 8), bool),
        positions=observations,
        rewards=rng.uniform(-1, 0, (n, 8)),
    )
    descriptors = options.pop("descriptors", observations[:, -1])
    return make_evaluation(
        policies, rollout, descriptors=descriptors, fitness=rng.uniform(-8, 0, n), **options
    )


@pytest.fixture(scope="module")
def setting():
    """A DCRL emitter (2 + 2 offspring), an archive of 6 elites and the emitter's initial state."""
    emitter = tiny_config().emitter(2, 2, 2, 2, ((-1.0, -1.0), (1.0, 1.0)))
    policies = population(6)
    evaluation = scored(policies)
    centroids = jnp.asarray(evaluation.descriptors)
    archive = cvt_archive(centroids, jax.tree.map(lambda leaf: leaf[0], policies))
    archive, _, _ = archive.add(policies, evaluation.fitness, centroids)
    state = eqx.filter_jit(emitter.init)(archive, evaluation, key=jax.random.key(0))
    return emitter, archive, evaluation, state


def test_init_stores_conditioned_transitions_and_plans_the_first_batch(setting):
    emitter, archive, evaluation, state = setting
    assert isinstance(state, DCRLState)
    buffer = state.learner.buffer
    assert int(buffer.size) == 6 * 8 and int(state.learner.steps) == 0
    # The initial population aimed at what it reached: weight 1, conditioned on its own descriptor.
    stored = jax.tree.map(lambda leaf: leaf[:48], buffer.data)
    own = np.repeat(emitter.normalise(evaluation.descriptors), 8, axis=0)
    np.testing.assert_allclose(stored.observations[:, 2:], own, atol=1e-6)
    np.testing.assert_allclose(stored.next_observations[:, 2:], own, atol=1e-6)
    np.testing.assert_allclose(stored.rewards, np.maximum(evaluation.trace.rewards.reshape(-1), 0.0))
    # The plan: parents among the elites, targets their descriptors (then drawn elites').
    assert state.targets.shape == (4, 2)
    # Each parent is the elite whose descriptor is its target.
    weights, parents = (np.asarray(p.layers[0].weight) for p in (archive.genotypes, state.parents))
    for parent, target in zip(parents, np.asarray(state.targets[:2]), strict=True):
        rows = np.flatnonzero(np.all(np.isclose(archive.descriptors, target), axis=1))
        assert any(np.array_equal(parent, weights[row]) for row in rows)
    assert all(np.any(np.all(np.isclose(t, archive.descriptors), axis=1)) for t in np.asarray(state.targets))


def test_ask_gives_the_batch_in_the_genotypes_structure(setting):
    emitter, archive, _, state = setting
    offspring = eqx.filter_jit(emitter.ask)(state, archive, key=jax.random.key(1))
    assert jax.tree.structure(offspring) == jax.tree.structure(archive.genotypes)
    for ours, theirs in zip(jax.tree.leaves(offspring), jax.tree.leaves(archive.genotypes), strict=True):
        assert ours.shape == (4, *theirs.shape[1:])
    assert all(np.all(np.isfinite(leaf)) for leaf in jax.tree.leaves(offspring))


def test_actor_injection_is_the_conditioned_actor_at_its_target(setting):
    emitter, archive, _, state = setting
    aim = emitter.normalise(state.targets[2:3])[0]
    template = jax.tree.map(lambda leaf: leaf[0], archive.genotypes)
    injected = emitter.inject(state.learner.actor, template, aim)
    assert jax.tree.structure(injected) == jax.tree.structure(template)
    states = jax.random.uniform(jax.random.key(3), (32, 2), minval=-1, maxval=1)
    actions = jax.vmap(injected)(states)
    conditioned = jax.vmap(state.learner.actor)(jnp.concatenate([states, jnp.broadcast_to(aim, (32, 2))], 1))
    np.testing.assert_allclose(actions, conditioned, atol=1e-5)
    assert float(jnp.max(jnp.abs(actions))) <= 1.0
    # The conditioned actor's first layer reads the observation and the descriptor.
    assert state.learner.actor.layers[0].weight.shape == (8, 4)


@pytest.mark.slow
def test_tell_stores_aimed_transitions_trains_and_plans_again(setting):
    emitter, archive, _, state = setting
    offspring = emitter.ask(state, archive, key=jax.random.key(1))
    # Two more candidates after the emitter's own four (the GA's share of a mixture).
    told = scored(jax.tree.map(lambda a, b: jnp.concatenate([a, b[:2]]), offspring, archive.genotypes), key=5)
    after = eqx.filter_jit(emitter.tell)(state, archive, told, key=jax.random.key(2))
    assert int(after.learner.steps) == 4 and int(after.learner.buffer.size) == 48 + 6 * 8
    assert any(
        not np.array_equal(a, b)
        for a, b in zip(
            jax.tree.leaves(after.learner.critic), jax.tree.leaves(state.learner.critic), strict=True
        )
    )
    new = jax.tree.map(lambda leaf: leaf[48:96], after.learner.buffer.data)
    aimed = jnp.concatenate([state.targets, told.descriptors[4:]])
    np.testing.assert_allclose(
        new.observations[:, 2:], np.repeat(emitter.normalise(aimed), 8, axis=0), atol=1e-6
    )
    weight = similarity(emitter.normalise(told.descriptors), emitter.normalise(aimed), emitter.lengthscale)
    shaped = np.maximum(told.trace.rewards, 0.0) * np.asarray(weight)[:, None]
    np.testing.assert_allclose(new.rewards, shaped.reshape(-1), atol=1e-6)
    assert not np.array_equal(after.targets, state.targets)


def test_offset_rewards_are_clipped_and_non_finite_descriptors_left_out(setting):
    emitter, archive, evaluation, state = setting
    shifted = dataclasses.replace(emitter, reward_offset=0.5)
    descriptors = np.asarray(evaluation.descriptors).copy()
    descriptors[1] = np.nan
    broken = scored(population(6), descriptors=descriptors)
    learner = shifted.store(state.learner, broken, broken.descriptors)
    assert int(learner.buffer.size) == 48 + 5 * 8
    new = jax.tree.map(lambda leaf: leaf[48:88], learner.buffer.data)
    kept = np.delete(np.asarray(broken.trace.rewards), 1, axis=0).reshape(-1)
    np.testing.assert_allclose(new.rewards, np.maximum(kept + 0.5, 0.0), atol=1e-6)
    assert np.all(np.isfinite(new.observations))


def test_configurations_it_cannot_run_are_refused_naming_the_field(setting):
    _, archive, evaluation, _ = setting
    env = PointMazeConfig().build()
    mixture = DCRLMEConfig().build(env, ARENA, 128)
    assert isinstance(mixture, Mixture) and mixture.sees_all == (True, False)
    assert isinstance(mixture.emitters[1], IsoLine)
    assert [e.batch_size for e in mixture.emitters] == [64, 64]
    assert (mixture.emitters[0].pg_batch, mixture.emitters[0].ai_batch) == (32, 32)
    with pytest.raises(ValueError, match="proportion_pg"):
        DCRLMEConfig().build(env, ARENA, 3)
    with pytest.raises(ValueError, match="proportion_pg"):
        DCRLMEConfig(proportion_pg=0.5, proportion_ai=0.5)
    with pytest.raises(ValueError, match="descriptor_bounds"):
        DCRLMEConfig(descriptor_bounds=((0.0, 1.0), (1.0, 1.0)))
    # Bounds of 3 coordinates for a 2-coordinate descriptor.
    wide = tiny_config().emitter(2, 2, 2, 2, ((-1.0,) * 3, (1.0,) * 3))
    with pytest.raises(ValueError, match="descriptor_bounds"):
        eqx.filter_eval_shape(wide.init, archive, evaluation, key=jax.random.key(0))
    # A genotype without a linear layer on the observation cannot take an injected descriptor.
    emitter = tiny_config().emitter(2, 2, 2, 2, ((-1.0, -1.0), (1.0, 1.0)))
    strange = make_evaluation(
        {"w": jnp.zeros((6, 3))}, evaluation.trace, descriptors=evaluation.descriptors
    )
    with pytest.raises(ValueError, match="policy"):
        eqx.filter_eval_shape(emitter.init, archive, strange, key=jax.random.key(0))


def test_the_bounds_are_the_descriptor_spaces_box_unless_given():
    maze = PointMazeConfig().build()
    assert DCRLMEConfig().bounds(ARENA) == ((-1.0, -1.0), (1.0, 1.0))
    assert DCRLMEConfig().bounds(Simplex(3)) == ((0.0,) * 3, (1.0,) * 3)
    latent = Unbounded(2)
    with pytest.raises(ValueError, match="descriptor_bounds: the descriptor's Unbounded space has no box"):
        DCRLMEConfig().build(maze, latent, 16)
    assert DCRLMEConfig(descriptor_bounds=((0.0,), (2.0,))).bounds(latent) == ((0.0,), (2.0,))


@pytest.mark.slow
def test_a_dcrl_map_elites_run_improves_within_a_few_generations():
    experiment = Experiment.model_validate(
        {
            "env": {"name": "point-maze", "episode_length": 50},
            "policy": {"name": "mlp", "hidden": [16, 16]},
            "descriptor": {"name": "last-position"},
            "archive": {"name": "cvt", "centroids": 64, "samples": 2000},
            "emitter": {
                "name": "dcrl-me",
                "td3": {
                    "critic_hidden": [16, 16],
                    "critic_training_steps": 50,
                    "pg_training_steps": 20,
                    "replay_size": 20000,
                },
                "reward_offset": 2.3431,
            },
            "batch_size": 16,
            "generations": 6,
            "log_every": 3,
        }
    )
    result = experiment.run(progress=False)
    metrics = result.metrics
    assert metrics["max_fitness"][-1] >= metrics["max_fitness"][0]
    assert metrics["qd_score"][-1] > metrics["qd_score"][0]
    assert np.all(np.isfinite(metrics["max_fitness"]))
    learner = result.state.emitter_state[0].learner
    assert 6 * 16 < int(learner.buffer.size) <= 7 * 16 * 50
    assert int(learner.steps) == 6 * 50
