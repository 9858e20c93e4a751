"""Record TD3 updates from QDax 0.5.0's PGA-ME emitter for qdframe's differential test.

Run in the reference environment (QDax 0.5.0, jax 0.4.30, brax 0.10.5), from the
repository root:

    /path/to/venv-qdax/bin/python tests/data/record_td3_qdax.py

It builds, from fixed seeds, a policy MLP (relu hidden layer, tanh output: QDax's
policy network), a twin critic, their target copies, two parent policies and a
pool of 24 transitions (6 terminal, 6 truncated by the time limit), puts the pool
in QDax's replay buffer and runs, with QDax's own code and the paper's table 4:

- one actor-critic block of ``QualityPGEmitter`` (``policy_delay = 2`` critic steps,
  then one greedy actor step), checked against the same block rebuilt from the
  emitter's single-step functions ``_scan_update_critic`` and ``_update_actor``;
- ``emit_pg`` with two policy-gradient steps on the two parents, checked against
  ``_update_policy`` vmapped as ``emit_pg`` does.

``tests/data/td3_qdax.npz`` holds the inputs (weights, the minibatches QDax drew,
the standard normal draws behind its target policy smoothing) and the outputs
(losses and gradients before the first steps, weights after each step). Weights
are stored under flax's names, e.g. ``critic/MLP_1/Dense_0/kernel`` (``in, out``).
A transition's ``dones`` is QDax's: 1 on a truncated step too, as brax's
``EpisodeWrapper`` sets it.
"""

from __future__ import annotations

from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import optax
from qdax.core.emitters.qpg_emitter import QualityPGConfig, QualityPGEmitter, QualityPGEmitterState
from qdax.core.neuroevolution.buffers.buffer import ReplayBuffer, Transition
from qdax.core.neuroevolution.networks.networks import MLP

OBS, ACTION, POLICY_HIDDEN, CRITIC_HIDDEN, BATCH, POOL = 3, 2, (8,), (8, 8), 16, 24
CONFIG = QualityPGConfig(
    env_batch_size=3,  # two policy-gradient offspring and the greedy actor
    num_critic_training_steps=2,
    num_pg_training_steps=2,
    replay_buffer_size=64,
    critic_hidden_layer_size=CRITIC_HIDDEN,
    critic_learning_rate=3e-4,
    actor_learning_rate=3e-4,
    policy_learning_rate=1e-3,
    noise_clip=0.5,
    policy_noise=0.2,
    discount=0.99,
    reward_scaling=1.0,
    batch_size=BATCH,
    soft_tau_update=0.005,
    policy_delay=2,
)
FIELDS = ("obs", "next_obs", "rewards", "dones", "truncations", "actions")


def flat(prefix: str, params: dict) -> dict[str, np.ndarray]:
    """Flax parameters as ``prefix/Module/.../leaf`` arrays."""
    return {
        prefix + "/" + "/".join(str(part.key) for part in path[1:]): np.asarray(leaf)
        for path, leaf in jax.tree_util.tree_flatten_with_path(params)[0]
    }


def batch_arrays(prefix: str, transitions: Transition) -> dict[str, np.ndarray]:
    return {f"{prefix}/{name}": np.asarray(getattr(transitions, name)) for name in FIELDS}


def assert_same(one, other) -> None:
    for a, b in zip(jax.tree.leaves(one), jax.tree.leaves(other), strict=True):
        np.testing.assert_allclose(a, b, rtol=1e-6, atol=1e-7)


def pool(key: jax.Array) -> Transition:
    """24 transitions: 12 ordinary, 6 terminal, 6 cut by the time limit, shuffled."""
    keys = jax.random.split(key, 5)
    kind = jax.random.permutation(
        keys[0], jnp.repeat(jnp.arange(3), jnp.array([12, 6, 6]), total_repeat_length=POOL)
    )
    return Transition(
        obs=jax.random.uniform(keys[1], (POOL, OBS), minval=-1.0, maxval=1.0),
        next_obs=jax.random.uniform(keys[2], (POOL, OBS), minval=-1.0, maxval=1.0),
        rewards=jax.random.normal(keys[3], (POOL,)),
        dones=(kind > 0).astype(jnp.float32),
        truncations=(kind == 2).astype(jnp.float32),
        actions=jax.random.uniform(keys[4], (POOL, ACTION), minval=-0.99, maxval=0.99),
    )


def main() -> None:
    policy_network = MLP(
        layer_sizes=POLICY_HIDDEN + (ACTION,),
        kernel_init=jax.nn.initializers.lecun_uniform(),
        final_activation=jnp.tanh,
    )
    emitter = QualityPGEmitter(config=CONFIG, policy_network=policy_network, env=None)
    keys = jax.random.split(jax.random.PRNGKey(11), 8)
    fake_obs, fake_action = jnp.zeros(OBS), jnp.zeros(ACTION)
    critic = emitter._critic_network.init(keys[0], obs=fake_obs, actions=fake_action)
    target_critic = emitter._critic_network.init(keys[1], obs=fake_obs, actions=fake_action)
    actor = policy_network.init(keys[2], fake_obs)
    target_actor = policy_network.init(keys[3], fake_obs)
    parents = jax.vmap(policy_network.init, in_axes=(0, None))(jax.random.split(keys[4], 2), fake_obs)
    transitions = pool(keys[5])
    buffer = ReplayBuffer.init(CONFIG.replay_buffer_size, Transition.init_dummy(OBS, ACTION)).insert(
        transitions
    )
    state = QualityPGEmitterState(
        critic_params=critic,
        critic_optimizer_state=optax.adam(CONFIG.critic_learning_rate).init(critic),
        actor_params=actor,
        actor_opt_state=optax.adam(CONFIG.actor_learning_rate).init(actor),
        target_critic_params=target_critic,
        target_actor_params=target_actor,
        replay_buffer=buffer,
        key=keys[6],
    )

    # One actor-critic block, as QDax draws its data: one sample split into
    # ``policy_delay`` critic minibatches and one actor minibatch.
    after_block, _ = emitter._scan_actor_critic_training(state, None)
    key, sample_key = jax.random.split(state.key)
    drawn = buffer.sample(sample_key, BATCH * (CONFIG.policy_delay + 1))
    drawn = jax.tree.map(lambda x: x.reshape((CONFIG.policy_delay + 1, BATCH, *x.shape[1:])), drawn)
    critic_batches = [jax.tree.map(lambda x, i=i: x[i], drawn) for i in range(CONFIG.policy_delay)]
    actor_batch = jax.tree.map(lambda x: x[-1], drawn)
    for batch in critic_batches:  # the critic sees terminal and truncated steps
        assert float(jnp.sum(batch.truncations)) > 0 and float(jnp.sum(batch.dones - batch.truncations)) > 0

    carry = (critic, target_critic, state.critic_optimizer_state, target_actor, key)
    arrays: dict[str, np.ndarray] = {}
    for step, batch in enumerate(critic_batches):
        _, noise_key = jax.random.split(carry[-1])
        if step == 0:
            loss, gradient = jax.value_and_grad(emitter._critic_loss_fn)(
                critic, target_actor, target_critic, batch, noise_key
            )
            arrays |= {"critic_loss": np.asarray(loss)} | flat("critic_gradient", gradient)
        arrays[f"critic_noise/{step}"] = np.asarray(jax.random.normal(noise_key, batch.actions.shape))
        carry, _ = emitter._scan_update_critic(carry, batch)
        arrays |= flat(f"critic_after/{step}", carry[0]) | flat(f"target_critic_after/{step}", carry[1])
    trained_critic = carry[0]
    loss, gradient = jax.value_and_grad(emitter._policy_loss_fn)(actor, trained_critic, actor_batch)
    arrays |= {"actor_loss": np.asarray(loss)} | flat("actor_gradient", gradient)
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

    # Policy-gradient variation of the parents with the trained critic, as in ``emit``.
    offspring = emitter.emit_pg(after_block, parents)
    update = jax.vmap(lambda p, o, t: emitter._update_policy(p, o, t, trained_critic), in_axes=(0, 0, None))
    policies, moments, key = (
        parents,
        jax.vmap(optax.adam(CONFIG.policy_learning_rate).init)(parents),
        after_block.key,
    )
    for step in range(CONFIG.num_pg_training_steps):
        key, sample_key = jax.random.split(key)
        batch = after_block.replay_buffer.sample(sample_key, BATCH)
        if step == 0:
            loss, gradient = jax.vmap(jax.value_and_grad(emitter._policy_loss_fn), in_axes=(0, None, None))(
                parents, trained_critic, batch
            )
            arrays |= {"pg_loss": np.asarray(loss)} | flat("pg_gradient", gradient)
        policies, moments = update(policies, moments, batch)
        arrays |= batch_arrays(f"pg_batch/{step}", batch) | flat(f"pg_after/{step}", policies)
    assert_same(policies, offspring)

    arrays |= flat("critic", critic) | flat("target_critic", target_critic)
    arrays |= flat("actor", actor) | flat("target_actor", target_actor) | flat("parents", parents)
    for step, batch in enumerate(critic_batches):
        arrays |= batch_arrays(f"critic_batch/{step}", batch)
    arrays |= batch_arrays("actor_batch", actor_batch)
    arrays |= {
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
    out = Path(__file__).parent / "td3_qdax.npz"
    np.savez_compressed(out, **arrays)
    print(f"wrote {out} ({out.stat().st_size} bytes, {len(arrays)} arrays)")


if __name__ == "__main__":
    main()
