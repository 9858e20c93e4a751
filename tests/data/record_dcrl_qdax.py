"""Record updates of QDax 0.5.0's DCRL emitter (DCRL-MAP-Elites) for qdframe's differential test.

Run in the reference environment (QDax 0.5.0, jax 0.4.30, brax 0.10.5), from the
repository root:

    /path/to/venv-qdax/bin/python tests/data/record_dcrl_qdax.py

From fixed seeds it builds QDax's networks at tiny sizes (a policy MLP with one relu
hidden layer and a tanh output, the descriptor-conditioned actor ``MLPDC`` of the
same sizes, the twin critic ``QModuleDC``), their target copies, two parents and a
pool of 24 ``DCRLTransition``s (6 terminal, 6 cut by the time limit; reached and
target descriptors already normalised, as QDax stores them), puts the pool in QDax's
replay buffer and runs, with QDax's own code and its ``DCRLConfig`` defaults:

- one actor-critic block of ``DCRLEmitter`` (``policy_delay = 2`` critic steps on
  similarity-reweighted minibatches, then one actor step), checked against the same
  block rebuilt from ``_similarity``, ``_scan_update_critic`` and ``_update_actor``;
- ``emit_pg`` with two policy-gradient steps on the two parents, each aiming at its
  own descriptor, checked against ``_update_policy`` as ``emit_pg`` vmaps it;
- ``emit_ai``: the trained actor with three descriptors folded into its first layer.

``tests/data/dcrl_qdax.npz`` holds the inputs (weights, the minibatches QDax drew
before and after reweighting, the normal draws of its target policy smoothing) and
the outputs (losses before the first steps, weights after each step). Weights are
stored under flax's names, e.g. ``critic/MLPDC_1/Dense_0/kernel`` (``in, out``; the
critic's first kernel reads ``[obs, action, descriptor]``, the actor's ``[obs,
descriptor]``). A transition's ``dones`` is QDax's: 1 on a truncated step too.
"""

from __future__ import annotations

from pathlib import Path
from types import SimpleNamespace

import jax
import jax.numpy as jnp
import numpy as np
import optax
from qdax.core.emitters.dcrl_emitter import DCRLConfig, DCRLEmitter, DCRLEmitterState
from qdax.core.neuroevolution.buffers.buffer import DCRLTransition, ReplayBuffer
from qdax.core.neuroevolution.networks.networks import MLP, MLPDC

OBS, ACTION, DESC, POLICY_HIDDEN, CRITIC_HIDDEN, BATCH, POOL = 3, 2, 2, (8,), (8, 8), 16, 24
LOWER, UPPER = (-1.0, 0.0), (1.0, 2.0)  # descriptor bounds, unequal so that normalising matters
DEFAULTS = DCRLConfig()
CONFIG = DCRLConfig(
    dcrl_batch_size=2,
    ai_batch_size=3,
    critic_hidden_layer_size=CRITIC_HIDDEN,
    num_critic_training_steps=2,
    num_pg_training_steps=2,
    batch_size=BATCH,
    replay_buffer_size=64,
)
FIELDS = ("obs", "next_obs", "rewards", "dones", "truncations", "actions", "desc", "desc_prime")


def flat(prefix: str, params: dict) -> dict[str, np.ndarray]:
    """Flax parameters as ``prefix/Module/.../leaf`` arrays."""
    return {
        prefix + "/" + "/".join(str(part.key) for part in path[1:]): np.asarray(leaf)
        for path, leaf in jax.tree_util.tree_flatten_with_path(params)[0]
    }


def batch_arrays(prefix: str, transitions: DCRLTransition) -> dict[str, np.ndarray]:
    return {f"{prefix}/{name}": np.asarray(getattr(transitions, name)) for name in FIELDS}


def assert_same(one, other) -> None:
    for a, b in zip(jax.tree.leaves(one), jax.tree.leaves(other), strict=True):
        np.testing.assert_allclose(a, b, rtol=1e-6, atol=1e-7)


def pool(key: jax.Array) -> DCRLTransition:
    """24 transitions: 12 ordinary, 6 terminal, 6 cut by the time limit, shuffled.

    Rewards are >= 0 (DCRL's rewards are offset and clipped); each target descriptor
    lies near its reached one, so the similarity weights spread over (0, 1].
    """
    keys = jax.random.split(key, 8)
    kind = jax.random.permutation(
        keys[0], jnp.repeat(jnp.arange(3), jnp.array([12, 6, 6]), total_repeat_length=POOL)
    )
    reached = jax.random.uniform(keys[5], (POOL, DESC), minval=-1.0, maxval=1.0)
    state_desc = jax.random.uniform(keys[6], (POOL, DESC), minval=-1.0, maxval=1.0)
    return DCRLTransition(
        obs=jax.random.uniform(keys[1], (POOL, OBS), minval=-1.0, maxval=1.0),
        next_obs=jax.random.uniform(keys[2], (POOL, OBS), minval=-1.0, maxval=1.0),
        rewards=jax.random.uniform(keys[3], (POOL,), minval=0.0, maxval=2.0),
        dones=(kind > 0).astype(jnp.float32),
        truncations=(kind == 2).astype(jnp.float32),
        actions=jax.random.uniform(keys[4], (POOL, ACTION), minval=-0.99, maxval=0.99),
        state_desc=state_desc,
        next_state_desc=state_desc,
        desc=reached,
        desc_prime=jnp.clip(reached + 0.1 * jax.random.normal(keys[7], (POOL, DESC)), -1.0, 1.0),
    )


def main() -> None:
    policy_network = MLP(
        layer_sizes=POLICY_HIDDEN + (ACTION,),
        kernel_init=jax.nn.initializers.lecun_uniform(),
        final_activation=jnp.tanh,
    )
    actor_network = MLPDC(
        layer_sizes=POLICY_HIDDEN + (ACTION,),
        kernel_init=jax.nn.initializers.lecun_uniform(),
        final_activation=jnp.tanh,
    )
    env = SimpleNamespace(
        descriptor_length=DESC,
        descriptor_limits=(jnp.asarray(LOWER), jnp.asarray(UPPER)),
        observation_size=OBS,
        action_size=ACTION,
    )
    emitter = DCRLEmitter(config=CONFIG, policy_network=policy_network, actor_network=actor_network, env=env)
    keys = jax.random.split(jax.random.PRNGKey(13), 9)
    fake_obs, fake_action, fake_desc = jnp.zeros(OBS), jnp.zeros(ACTION), jnp.zeros(DESC)
    critic = emitter._critic_network.init(keys[0], obs=fake_obs, actions=fake_action, desc=fake_desc)
    target_critic = emitter._critic_network.init(keys[1], obs=fake_obs, actions=fake_action, desc=fake_desc)
    actor = actor_network.init(keys[2], obs=fake_obs, desc=fake_desc)
    target_actor = actor_network.init(keys[3], obs=fake_obs, desc=fake_desc)
    parents = jax.vmap(policy_network.init, in_axes=(0, None))(jax.random.split(keys[4], 2), fake_obs)
    parent_descriptors = jax.random.uniform(
        keys[7], (2, DESC), minval=jnp.asarray(LOWER), maxval=jnp.asarray(UPPER)
    )
    injected = jax.random.uniform(keys[8], (3, DESC), minval=jnp.asarray(LOWER), maxval=jnp.asarray(UPPER))
    transitions = pool(keys[5])
    buffer = ReplayBuffer.init(
        CONFIG.replay_buffer_size, DCRLTransition.init_dummy(OBS, ACTION, DESC)
    ).insert(transitions)
    state = DCRLEmitterState(
        critic_params=critic,
        critic_opt_state=optax.adam(CONFIG.critic_learning_rate).init(critic),
        actor_params=actor,
        actor_opt_state=optax.adam(CONFIG.actor_learning_rate).init(actor),
        target_critic_params=target_critic,
        target_actor_params=target_actor,
        replay_buffer=buffer,
        key=keys[6],
    )

    # One actor-critic block, as QDax draws its data: one sample split into
    # ``policy_delay`` critic minibatches and one actor minibatch, all reweighted.
    after_block, _ = emitter._scan_actor_critic_training(state, None)
    key, sample_key = jax.random.split(state.key)
    drawn = buffer.sample(sample_key, BATCH * (CONFIG.policy_delay + 1))
    drawn = jax.tree.map(lambda x: x.reshape((CONFIG.policy_delay + 1, BATCH, *x.shape[1:])), drawn)
    weighted = drawn.replace(rewards=emitter._similarity(drawn.desc, drawn.desc_prime) * drawn.rewards)
    raw_batches = [jax.tree.map(lambda x, i=i: x[i], drawn) for i in range(CONFIG.policy_delay + 1)]
    batches = [jax.tree.map(lambda x, i=i: x[i], weighted) for i in range(CONFIG.policy_delay + 1)]
    critic_batches, actor_batch = batches[:-1], batches[-1]
    for batch in critic_batches:  # the critic sees terminal and truncated steps
        assert float(jnp.sum(batch.truncations)) > 0 and float(jnp.sum(batch.dones - batch.truncations)) > 0

    carry = (critic, target_critic, state.critic_opt_state, target_actor, key)
    arrays: dict[str, np.ndarray] = {}
    for step, batch in enumerate(critic_batches):
        _, noise_key = jax.random.split(carry[-1])
        if step == 0:
            loss = emitter._critic_loss_fn(critic, target_actor, target_critic, batch, noise_key)
            arrays["critic_loss"] = np.asarray(loss)
        arrays[f"critic_noise/{step}"] = np.asarray(jax.random.normal(noise_key, batch.actions.shape))
        carry, _ = emitter._scan_update_critic(carry, batch)
        arrays |= flat(f"critic_after/{step}", carry[0]) | flat(f"target_critic_after/{step}", carry[1])
    trained_critic = carry[0]
    arrays["actor_loss"] = np.asarray(emitter._actor_loss_fn(actor, trained_critic, actor_batch))
    new_actor, new_target_actor, _ = emitter._update_actor(
        actor, state.actor_opt_state, target_actor, trained_critic, actor_batch
    )
    assert_same(
        (carry[0], carry[1], new_actor, new_target_actor),
        (
            after_block.critic_params,
            after_block.target_critic_params,
            after_block.actor_params,
            after_block.target_actor_params,
        ),
    )
    arrays |= flat("actor_after", new_actor) | flat("target_actor_after", new_target_actor)

    # Policy-gradient variation of the parents towards their own descriptors, as in ``emit``.
    offspring = emitter.emit_pg(after_block, parents, parent_descriptors)
    aims = jax.vmap(emitter._normalize_desc)(parent_descriptors)
    update = jax.vmap(
        lambda p, o, d, t: emitter._update_policy(p, o, d, t, trained_critic), in_axes=(0, 0, 0, None)
    )
    policies, moments, key = (
        parents,
        jax.vmap(optax.adam(CONFIG.policy_learning_rate).init)(parents),
        after_block.key,
    )
    for step in range(CONFIG.num_pg_training_steps):
        key, sample_key = jax.random.split(key)
        batch = after_block.replay_buffer.sample(sample_key, BATCH)
        tiled = jnp.repeat(aims[:, None, :], BATCH, axis=1)
        if step == 0:
            loss = jax.vmap(emitter._policy_loss_fn, in_axes=(0, None, 0, None))(
                parents, trained_critic, tiled, batch
            )
            arrays["pg_loss"] = np.asarray(loss)
        policies, moments = update(policies, moments, tiled, batch)
        arrays |= batch_arrays(f"pg_batch/{step}", batch) | flat(f"pg_after/{step}", policies)
    assert_same(policies, offspring)

    # Actor injection: the trained actor with three descriptors folded into its first layer.
    arrays |= flat("ai", emitter.emit_ai(after_block, injected)) | {"ai_descriptors": np.asarray(injected)}

    arrays |= flat("critic", critic) | flat("target_critic", target_critic)
    arrays |= flat("actor", actor) | flat("target_actor", target_actor) | flat("parents", parents)
    arrays["parent_descriptors"] = np.asarray(parent_descriptors)
    for step in range(CONFIG.policy_delay):
        arrays |= batch_arrays(f"critic_batch/{step}", raw_batches[step])
        arrays[f"critic_batch/{step}/weighted_rewards"] = np.asarray(critic_batches[step].rewards)
    arrays |= batch_arrays("actor_batch", raw_batches[-1])
    arrays |= {
        "lower": np.asarray(LOWER),
        "upper": np.asarray(UPPER),
        "lengthscale": np.asarray(CONFIG.lengthscale),
        "critic_learning_rate": np.asarray(CONFIG.critic_learning_rate),
        "greedy_learning_rate": np.asarray(CONFIG.actor_learning_rate),
        "policy_learning_rate": np.asarray(CONFIG.policy_learning_rate),
        "noise_clip": np.asarray(CONFIG.noise_clip),
        "policy_noise": np.asarray(CONFIG.policy_noise),
        "discount": np.asarray(CONFIG.discount),
        "reward_scale": np.asarray(CONFIG.reward_scaling),
        "soft_tau": np.asarray(CONFIG.soft_tau_update),
        "policy_delay": np.asarray(CONFIG.policy_delay),
    }
    # The defaults qdframe's config must mirror (QDax's DCRLConfig, not this fixture's tiny sizes).
    for name in (
        "lengthscale",
        "num_critic_training_steps",
        "num_pg_training_steps",
        "batch_size",
        "replay_buffer_size",
    ):
        arrays[f"default/{name}"] = np.asarray(getattr(DEFAULTS, name))
    arrays["default/critic_hidden_layer_size"] = np.asarray(DEFAULTS.critic_hidden_layer_size)
    out = Path(__file__).parent / "dcrl_qdax.npz"
    np.savez_compressed(out, **arrays)
    print(f"wrote {out} ({out.stat().st_size} bytes, {len(arrays)} arrays)")


if __name__ == "__main__":
    main()
