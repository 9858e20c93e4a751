"""The policy-gradient emitter of PGA-MAP-Elites: a TD3 critic that improves elites.

``tell`` stores every valid transition of the generation and trains twin
critics (TD3: clipped double Q, target policy smoothing, delayed actor and
target updates) together with a greedy actor. ``ask`` then gives each of
``batch_size - 1`` elites ``pg_training_steps`` Adam steps up the critic's value
of its own actions, and adds the greedy actor as the last offspring.

In a policy-gradient step every offspring sees the same sampled states, so the
critic's first layer is split into a state part, computed once per step for the
whole batch, and an action part, computed per offspring.
"""

from __future__ import annotations

from typing import Literal

import equinox as eqx
import jax
import jax.numpy as jnp
import optax
from jaxtyping import Array, Float, Int, PyTree
from pydantic import Field, PositiveFloat, PositiveInt

from ..config import EmitterConfig
from ..protocols import Archive, Env
from ..replay import ReplayBuffer, Transitions
from ..types import Fitness, Genotypes, Key, Rollout


class QNetwork(eqx.Module):
    """``Q(s, a)``: an MLP over ``(s, a)`` whose first layer is split by input.

    ``features(s)`` is the state's share of the first layer; ``from_features``
    finishes the value from it and an action.
    """

    state_layer: eqx.nn.Linear
    action_layer: eqx.nn.Linear
    layers: tuple[eqx.nn.Linear, ...]

    def __init__(self, observation_size: int, action_size: int, hidden: tuple[int, ...], *, key: Key):
        keys = jax.random.split(key, len(hidden) + 2)
        self.state_layer = eqx.nn.Linear(observation_size, hidden[0], key=keys[0])
        self.action_layer = eqx.nn.Linear(action_size, hidden[0], use_bias=False, key=keys[1])
        sizes = (*hidden, 1)
        self.layers = tuple(
            eqx.nn.Linear(n_in, n_out, key=k)
            for n_in, n_out, k in zip(sizes[:-1], sizes[1:], keys[2:], strict=True)
        )

    def features(self, observation: Float[Array, " obs"]) -> Float[Array, " hidden"]:
        """The state's contribution to the first hidden layer (bias included)."""
        return self.state_layer(observation)

    def from_features(
        self, features: Float[Array, " hidden"], action: Float[Array, " action"]
    ) -> Float[Array, ""]:
        """The value, given ``features(s)`` and the action."""
        hidden = jax.nn.relu(features + self.action_layer(action))
        for layer in self.layers[:-1]:
            hidden = jax.nn.relu(layer(hidden))
        return self.layers[-1](hidden)[0]

    def __call__(
        self, observation: Float[Array, " obs"], action: Float[Array, " action"]
    ) -> Float[Array, ""]:
        """``Q(s, a)``."""
        return self.from_features(self.features(observation), action)


class TwinCritic(eqx.Module):
    """Two independent Q networks; TD3 bootstraps from the smaller of their values."""

    first: QNetwork
    second: QNetwork

    def __init__(self, observation_size: int, action_size: int, hidden: tuple[int, ...], *, key: Key):
        one, two = jax.random.split(key)
        self.first = QNetwork(observation_size, action_size, hidden, key=one)
        self.second = QNetwork(observation_size, action_size, hidden, key=two)

    def values(
        self, observations: Float[Array, "n obs"], actions: Float[Array, "n action"]
    ) -> tuple[Float[Array, " n"], Float[Array, " n"]]:
        """Both networks' values of a batch of pairs."""
        return jax.vmap(self.first)(observations, actions), jax.vmap(self.second)(observations, actions)


class TD3State(eqx.Module):
    """What the emitter learns: critics, greedy actor, their targets and optimisers, the buffer."""

    critic: TwinCritic
    target_critic: TwinCritic
    actor: PyTree
    target_actor: PyTree
    critic_optimizer: PyTree
    actor_optimizer: PyTree
    buffer: ReplayBuffer
    steps: Int[Array, ""]


def act(policy: PyTree, observations: Float[Array, "n obs"]) -> Float[Array, "n action"]:
    """A policy's actions for a batch of observations."""
    return jax.vmap(policy)(observations)


def adam_step(
    learning_rate: float, gradients: PyTree, moments: PyTree, params: PyTree
) -> tuple[PyTree, PyTree]:
    """One Adam step: the new parameters and moments.

    Optax mixes its integer step count with floats, which JAX's strict dtype
    promotion (on in qdframe's tests) refuses; the standard rules apply here.
    """
    with jax.numpy_dtype_promotion("standard"):
        updates, moments = optax.adam(learning_rate).update(gradients, moments)
    return optax.apply_updates(params, updates), moments


def soft_update(target: PyTree, online: PyTree, tau: float) -> PyTree:
    """``target <- (1 - tau) target + tau online``, leaf by leaf."""
    return jax.tree.map(lambda t, o: (1.0 - tau) * t + tau * o, target, online)


class TD3(eqx.Module):
    """Policy-gradient variation with a TD3 critic; ``batch_size`` includes the greedy actor."""

    batch_size: int = eqx.field(static=True)
    observation_size: int = eqx.field(static=True)
    action_size: int = eqx.field(static=True)
    critic_hidden: tuple[int, ...] = eqx.field(static=True, default=(64, 64))
    replay_size: int = eqx.field(static=True, default=1_000_000)
    critic_learning_rate: float = eqx.field(static=True, default=3e-4)
    greedy_learning_rate: float = eqx.field(static=True, default=3e-4)
    policy_learning_rate: float = eqx.field(static=True, default=1e-3)
    noise_clip: float = eqx.field(static=True, default=0.5)
    policy_noise: float = eqx.field(static=True, default=0.2)
    discount: float = eqx.field(static=True, default=0.99)
    reward_scale: float = eqx.field(static=True, default=1.0)
    transitions_batch: int = eqx.field(static=True, default=256)
    soft_tau: float = eqx.field(static=True, default=0.005)
    critic_training_steps: int = eqx.field(static=True, default=300)
    pg_training_steps: int = eqx.field(static=True, default=100)
    policy_delay: int = eqx.field(static=True, default=2)

    def init(self, archive: Archive, *, key: Key) -> TD3State:
        """Fresh critics, an empty buffer, and an elite of the initial archive as greedy actor."""
        critic_key, actor_key = jax.random.split(key)
        critic = TwinCritic(self.observation_size, self.action_size, self.critic_hidden, key=critic_key)
        actor = jax.tree.map(lambda leaf: leaf[0], archive.sample(1, key=actor_key))
        return TD3State(
            critic=critic,
            target_critic=jax.tree.map(jnp.copy, critic),
            actor=actor,
            target_actor=jax.tree.map(jnp.copy, actor),
            critic_optimizer=optax.adam(self.critic_learning_rate).init(critic),
            actor_optimizer=optax.adam(self.greedy_learning_rate).init(actor),
            buffer=ReplayBuffer(self.replay_size, self.observation_size, self.action_size),
            steps=jnp.zeros((), jnp.int32),
        )

    def tell(
        self,
        state: TD3State,
        archive: Archive,
        genotypes: Genotypes,
        fitness: Fitness,
        rollout: Rollout,
        *,
        key: Key,
    ) -> TD3State:
        """Store the generation's valid transitions, then train for ``critic_training_steps``."""
        transitions, valid = Transitions.from_rollout(rollout, reward_scale=self.reward_scale)
        state = eqx.tree_at(lambda s: s.buffer, state, state.buffer.add(transitions, valid))
        keys = jax.random.split(key, self.critic_training_steps)
        state, _ = jax.lax.scan(lambda s, k: (self._train_step(s, k), None), state, keys)
        return state

    def _train_step(self, state: TD3State, key: Key) -> TD3State:
        sample_key, noise_key = jax.random.split(key)
        batch = state.buffer.sample(self.transitions_batch, key=sample_key)
        noise = jnp.clip(
            self.policy_noise * jax.random.normal(noise_key, batch.actions.shape),
            -self.noise_clip,
            self.noise_clip,
        )
        next_actions = jnp.clip(act(state.target_actor, batch.next_observations) + noise, -1.0, 1.0)
        next_values = jnp.minimum(*state.target_critic.values(batch.next_observations, next_actions))
        targets = jax.lax.stop_gradient(batch.rewards + self.discount * (1.0 - batch.terminals) * next_values)

        def critic_loss(critic: TwinCritic) -> Float[Array, ""]:
            first, second = critic.values(batch.observations, batch.actions)
            return jnp.mean((first - targets) ** 2) + jnp.mean((second - targets) ** 2)

        critic, critic_state = adam_step(
            self.critic_learning_rate,
            jax.grad(critic_loss)(state.critic),
            state.critic_optimizer,
            state.critic,
        )
        state = eqx.tree_at(
            lambda s: (s.critic, s.critic_optimizer, s.steps), state, (critic, critic_state, state.steps + 1)
        )
        return jax.lax.cond(
            state.steps % self.policy_delay == 0, self._delayed_update, lambda s, _: s, state, batch
        )

    def _delayed_update(self, state: TD3State, batch: Transitions) -> TD3State:
        """The greedy actor's step up ``Q1`` and the soft update of both targets."""

        def actor_loss(actor: PyTree) -> Float[Array, ""]:
            return -jnp.mean(jax.vmap(state.critic.first)(batch.observations, act(actor, batch.observations)))

        actor, actor_state = adam_step(
            self.greedy_learning_rate, jax.grad(actor_loss)(state.actor), state.actor_optimizer, state.actor
        )
        return eqx.tree_at(
            lambda s: (s.actor, s.actor_optimizer, s.target_actor, s.target_critic),
            state,
            (
                actor,
                actor_state,
                soft_update(state.target_actor, actor, self.soft_tau),
                soft_update(state.target_critic, state.critic, self.soft_tau),
            ),
        )

    def ask(self, state: TD3State, archive: Archive, *, key: Key) -> Genotypes:
        """``batch_size - 1`` elites improved along the critic, then the greedy actor."""
        parents_key, steps_key = jax.random.split(key)
        parents = archive.sample(self.batch_size - 1, key=parents_key)
        step_keys = jax.random.split(steps_key, self.pg_training_steps)
        # Every offspring sees the same states in a step: sample them, and the
        # critic's state features, once for the whole batch.
        observations = jax.vmap(lambda k: state.buffer.sample(self.transitions_batch, key=k).observations)(
            step_keys
        )
        q = state.critic.first
        features = jax.vmap(jax.vmap(q.features))(observations)

        def improve(policy: PyTree) -> PyTree:
            def step(carry, inputs):
                policy, moments = carry
                states, state_features = inputs

                def loss(policy: PyTree) -> Float[Array, ""]:
                    return -jnp.mean(jax.vmap(q.from_features)(state_features, act(policy, states)))

                policy, moments = adam_step(
                    self.policy_learning_rate, jax.grad(loss)(policy), moments, policy
                )
                return (policy, moments), None

            (policy, _), _ = jax.lax.scan(
                step, (policy, optax.adam(self.policy_learning_rate).init(policy)), (observations, features)
            )
            return policy

        offspring = jax.vmap(improve)(parents)
        return jax.tree.map(
            lambda many, one: jnp.concatenate([many, one[None]], axis=0), offspring, state.actor
        )


class TD3Config(EmitterConfig):
    """Policy-gradient variation with a TD3 critic; defaults are the paper's (table 4)."""

    name: Literal["td3"] = "td3"
    critic_hidden: tuple[PositiveInt, ...] = Field(default=(64, 64), min_length=1)
    replay_size: PositiveInt = 1_000_000
    critic_learning_rate: PositiveFloat = 3e-4
    greedy_learning_rate: PositiveFloat = 3e-4
    policy_learning_rate: PositiveFloat = 1e-3
    noise_clip: float = Field(default=0.5, ge=0.0)
    policy_noise: float = Field(default=0.2, ge=0.0)
    discount: float = Field(default=0.99, ge=0.0, le=1.0)
    reward_scale: PositiveFloat = 1.0
    transitions_batch: PositiveInt = 256
    soft_tau: float = Field(default=0.005, gt=0.0, le=1.0)
    critic_training_steps: PositiveInt = 300
    pg_training_steps: PositiveInt = 100
    policy_delay: PositiveInt = 2

    def build(self, env: Env, batch_size: int) -> TD3:
        """The emitter for ``batch_size`` offspring (the greedy actor among them)."""
        if batch_size < 2:
            raise ValueError(
                f"td3 needs a batch of at least 2 (offspring and greedy actor), got {batch_size}"
            )
        return TD3(
            batch_size=batch_size,
            observation_size=env.observation_size,
            action_size=env.action_size,
            **self.model_dump(exclude={"name"}),
        )
