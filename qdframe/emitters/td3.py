"""The policy-gradient emitter of PGA-MAP-Elites: a TD3 critic that improves elites.

``tell`` stores every valid transition of the generation and trains twin
critics (TD3: clipped double Q, target policy smoothing, delayed actor updates)
together with a greedy actor. ``ask`` then gives each of ``batch_size - 1``
elites ``pg_training_steps`` Adam steps up the critic's value of its own
actions, and adds the greedy actor as the last offspring.

It does what QDax 0.5.0's PGA-ME emitter does (the stack the paper ran);
``tests/emitters/test_td3.py`` checks its critic, greedy-actor and policy-gradient updates
against numbers recorded from QDax.

In a policy-gradient step every offspring sees the same sampled states, so the
critic's first layer is split into a state part, computed once per step for the
whole batch, and an action part, computed per offspring.
"""

from __future__ import annotations

from typing import Final, Literal

import equinox as eqx
import jax
import jax.numpy as jnp
import optax
from jaxtyping import Array, Float, Int, PyTree
from pydantic import Field, PositiveFloat, PositiveInt

from ..core.config import EmitterConfig
from ..core.protocols import Archive, Env
from ..core.spaces import AbstractSpace
from ..core.types import Evaluation, Genotypes, Key, Rollout
from ..nn.layers import Init, linear
from ..nn.optimise import adam, descend
from ..nn.replay import ReplayBuffer, Transitions

CRITIC_INIT: Final[Init] = "lecun-uniform"
"""How critics are drawn: flax's ``Dense`` default (LeCun-uniform weights, zero biases), as in QDax."""


class QNetwork(eqx.Module):
    """``Q(s, a)``: an MLP over ``(s, a)`` whose first layer is split by input.

    ``features(s)`` is the state's share of the first layer; ``from_features``
    finishes the value from it and an action. Both parts are drawn on the fan-in of
    the concatenated ``(s, a)``, as one layer of QDax's is.
    """

    state_layer: eqx.nn.Linear
    action_layer: eqx.nn.Linear
    layers: tuple[eqx.nn.Linear, ...]

    def __init__(
        self,
        observation_size: int,
        action_size: int,
        hidden: tuple[int, ...],
        *,
        init: Init,
        key: Key,
    ):
        keys = jax.random.split(key, len(hidden) + 2)
        joint = observation_size + action_size
        self.state_layer = linear(observation_size, hidden[0], fan_in=joint, init=init, key=keys[0])
        self.action_layer = linear(
            action_size, hidden[0], fan_in=joint, init=init, use_bias=False, key=keys[1]
        )
        sizes = (*hidden, 1)
        self.layers = tuple(
            linear(n_in, n_out, init=init, key=k)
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

    def __init__(
        self,
        observation_size: int,
        action_size: int,
        hidden: tuple[int, ...],
        *,
        init: Init,
        key: Key,
    ):
        one, two = jax.random.split(key)
        self.first = QNetwork(observation_size, action_size, hidden, init=init, key=one)
        self.second = QNetwork(observation_size, action_size, hidden, init=init, key=two)

    def values(
        self, observations: Float[Array, "n obs"], actions: Float[Array, "n action"]
    ) -> tuple[Float[Array, " n"], Float[Array, " n"]]:
        """Both networks' values of a batch of pairs."""
        return jax.vmap(self.first)(observations, actions), jax.vmap(self.second)(observations, actions)


class TD3State(eqx.Module):
    """What the emitter learns: critics, greedy actor, their targets and optimizers, the buffer.

    ``steps`` counts critic steps over the whole run; the greedy actor steps on
    every ``policy_delay``-th.
    """

    critic: TwinCritic
    target_critic: TwinCritic
    actor: PyTree
    target_actor: PyTree
    critic_opt_state: PyTree
    actor_opt_state: PyTree
    buffer: ReplayBuffer
    steps: Int[Array, ""]


def act(policy: PyTree, observations: Float[Array, "n obs"]) -> Float[Array, "n action"]:
    """A policy's actions for a batch of observations."""
    return jax.vmap(policy)(observations)


def soft_update(target: PyTree, online: PyTree, tau: float) -> PyTree:
    """``target <- (1 - tau) target + tau online``, leaf by leaf."""
    return jax.tree.map(lambda t, o: (1.0 - tau) * t + tau * o, target, online)


def value_loss(policy: PyTree, q: QNetwork, observations: Float[Array, "n obs"]) -> Float[Array, ""]:
    """Minus the mean of ``q``'s value of ``policy``'s own actions: what a policy-gradient step descends."""
    return -jnp.mean(jax.vmap(q)(observations, act(policy, observations)))


class TD3(eqx.Module):
    """Policy-gradient variation with a TD3 critic; ``batch_size`` includes the greedy actor.

    The critics, the greedy actor and each policy-gradient offspring descend with
    their own optax transformation (``critic_optimizer``, ``greedy_optimizer``,
    ``policy_optimizer``; Adam from `TD3Config`). As in QDax 0.5.0, the target
    critic is soft-updated after every critic step, the greedy actor's step draws
    its own minibatch, and a step cut by the time limit has its TD error masked out.
    """

    batch_size: int = eqx.field(static=True)
    observation_size: int = eqx.field(static=True)
    action_size: int = eqx.field(static=True)
    critic_hidden: tuple[int, ...] = eqx.field(static=True)
    replay_size: int = eqx.field(static=True)
    critic_optimizer: optax.GradientTransformation = eqx.field(static=True)
    greedy_optimizer: optax.GradientTransformation = eqx.field(static=True)
    policy_optimizer: optax.GradientTransformation = eqx.field(static=True)
    noise_clip: float = eqx.field(static=True)
    policy_noise: float = eqx.field(static=True)
    discount: float = eqx.field(static=True)
    reward_scale: float = eqx.field(static=True)
    transitions_batch: int = eqx.field(static=True)
    soft_tau: float = eqx.field(static=True)
    critic_training_steps: int = eqx.field(static=True)
    pg_training_steps: int = eqx.field(static=True)
    policy_delay: int = eqx.field(static=True)

    def init(self, archive: Archive, evaluation: Evaluation, *, key: Key) -> TD3State:
        """Fresh critics, the initial population's first policy as the greedy actor, its transitions stored.

        Nothing trains yet, as in QDax: the first ``ask`` climbs an untrained critic.
        """
        critic_key, _ = jax.random.split(key)
        actor = jax.tree.map(lambda leaf: leaf[0], evaluation.genotypes)
        return self._store(self.fresh_state(actor, critic_key=critic_key), evaluation.trace)

    def fresh_state(self, actor: PyTree, *, critic_key: Key) -> TD3State:
        """A state with critics drawn from ``critic_key``, ``actor`` as the greedy actor, an empty buffer.

        Targets are copies, optimizers fresh, no step taken: where `init` starts, and DCRL's too.
        """
        critic = TwinCritic(
            self.observation_size, self.action_size, self.critic_hidden, init=CRITIC_INIT, key=critic_key
        )
        return TD3State(
            critic=critic,
            target_critic=jax.tree.map(jnp.copy, critic),
            actor=actor,
            target_actor=jax.tree.map(jnp.copy, actor),
            critic_opt_state=self.critic_optimizer.init(critic),
            actor_opt_state=self.greedy_optimizer.init(actor),
            buffer=ReplayBuffer(self.replay_size, self.observation_size, self.action_size),
            steps=jnp.zeros((), jnp.int32),
        )

    def tell(self, state: TD3State, archive: Archive, evaluation: Evaluation, *, key: Key) -> TD3State:
        """Store the valid transitions of ``evaluation``, then train for ``critic_training_steps``."""
        return self.train(self._store(state, evaluation.trace), key)

    def _store(self, state: TD3State, rollout: Rollout) -> TD3State:
        transitions, valid = Transitions.from_rollout(rollout, reward_scale=self.reward_scale)
        return eqx.tree_at(lambda s: s.buffer, state, state.buffer.add(transitions, valid))

    def train(self, state: TD3State, key: Key) -> TD3State:
        """``critic_training_steps`` steps on minibatches of the buffer (greedy actor steps among them)."""
        keys = jax.random.split(key, self.critic_training_steps)
        state, _ = jax.lax.scan(lambda s, k: (self._train_step(s, k), None), state, keys)
        return state

    def _train_step(self, state: TD3State, key: Key) -> TD3State:
        """A critic step on a sampled batch, and on every ``policy_delay``-th a greedy actor step."""
        batch_key, noise_key, actor_key = jax.random.split(key, 3)
        batch = state.buffer.sample(self.transitions_batch, key=batch_key)
        state = self.critic_step(state, batch, jax.random.normal(noise_key, batch.actions.shape))

        def delayed(state: TD3State) -> TD3State:
            return self.actor_step(state, state.buffer.sample(self.transitions_batch, key=actor_key))

        return jax.lax.cond(state.steps % self.policy_delay == 0, delayed, lambda s: s, state)

    def critic_loss(
        self,
        critic: TwinCritic,
        state: TD3State,
        batch: Transitions,
        noise: Float[Array, "n action"],
    ) -> Float[Array, ""]:
        """Both critics' mean squared TD errors, added; ``noise`` is the standard normal smoothing draw.

        The target is ``r + discount (1 - terminal) min(Q1', Q2')(s', clip(mu'(s') + eps, -1, 1))``
        with ``eps = clip(policy_noise * noise, -noise_clip, noise_clip)`` and the target
        networks of ``state``. A truncated step's error is zero but still counts in the
        batch mean, as in QDax, whose auto-reset wrapper replaces its ``s'`` by a reset one.
        """
        smoothing = jnp.clip(self.policy_noise * noise, -self.noise_clip, self.noise_clip)
        next_actions = jnp.clip(act(state.target_actor, batch.next_observations) + smoothing, -1.0, 1.0)
        next_values = jnp.minimum(*state.target_critic.values(batch.next_observations, next_actions))
        targets = jax.lax.stop_gradient(batch.rewards + self.discount * (1.0 - batch.terminals) * next_values)
        kept = 1.0 - batch.truncations
        first, second = critic.values(batch.observations, batch.actions)
        return jnp.mean(((first - targets) * kept) ** 2) + jnp.mean(((second - targets) * kept) ** 2)

    def critic_step(self, state: TD3State, batch: Transitions, noise: Float[Array, "n action"]) -> TD3State:
        """One Adam step of the critics on ``batch``, then the target critic's soft update."""
        gradients = jax.grad(self.critic_loss)(state.critic, state, batch, noise)
        critic, moments = descend(self.critic_optimizer, gradients, state.critic_opt_state, state.critic)
        target = soft_update(state.target_critic, critic, self.soft_tau)
        return eqx.tree_at(
            lambda s: (s.critic, s.critic_opt_state, s.target_critic, s.steps),
            state,
            (critic, moments, target, state.steps + 1),
        )

    def actor_step(self, state: TD3State, batch: Transitions) -> TD3State:
        """The greedy actor's Adam step up ``Q1`` on ``batch`` and its target's soft update."""
        gradients = jax.grad(value_loss)(state.actor, state.critic.first, batch.observations)
        actor, moments = descend(self.greedy_optimizer, gradients, state.actor_opt_state, state.actor)
        return eqx.tree_at(
            lambda s: (s.actor, s.actor_opt_state, s.target_actor),
            state,
            (actor, moments, soft_update(state.target_actor, actor, self.soft_tau)),
        )

    def ask(self, state: TD3State, archive: Archive, *, key: Key) -> Genotypes:
        """``batch_size - 1`` elites improved along the critic, then the greedy actor.

        The policy-gradient minibatches are drawn from ``key``. QDax 0.5.0 draws
        them from its emitter state's key without advancing it, so its next critic
        training starts from the same key: a key reuse (a bug) not copied here.
        """
        parents_key, steps_key = jax.random.split(key)
        parents = archive.sample(self.batch_size - 1, key=parents_key).genotypes
        step_keys = jax.random.split(steps_key, self.pg_training_steps)
        observations = jax.vmap(lambda k: state.buffer.sample(self.transitions_batch, key=k).observations)(
            step_keys
        )
        offspring = self.improve(state.critic, parents, observations)
        return jax.tree.map(
            lambda many, one: jnp.concatenate([many, one[None]], axis=0), offspring, state.actor
        )

    def improve(
        self, critic: TwinCritic, parents: Genotypes, observations: Float[Array, "steps n obs"]
    ) -> Genotypes:
        """Each parent after one Adam step up ``Q1`` per row of ``observations``, from fresh moments.

        Every parent sees the same states in a step, so the critic's state
        features are computed once per step for the whole batch.
        """
        q = critic.first
        features = jax.vmap(jax.vmap(q.features))(observations)
        return jax.vmap(lambda policy: self.climb(q, policy, observations, features))(parents)

    def climb(
        self,
        q: QNetwork,
        policy: PyTree,
        observations: Float[Array, "steps n obs"],
        features: Float[Array, "steps n hidden"],
    ) -> PyTree:
        """One policy after one Adam step up ``q`` per row of ``observations``, from fresh moments.

        ``features`` are ``q.features`` of the states the critic sees in each step (for a
        descriptor-conditioned critic, of the observations and the policy's target descriptor);
        the policy acts on ``observations``.
        """

        def step(carry, inputs):
            policy, moments = carry
            states, state_features = inputs

            def loss(policy: PyTree) -> Float[Array, ""]:
                return -jnp.mean(jax.vmap(q.from_features)(state_features, act(policy, states)))

            policy, moments = descend(self.policy_optimizer, jax.grad(loss)(policy), moments, policy)
            return (policy, moments), None

        (policy, _), _ = jax.lax.scan(
            step, (policy, self.policy_optimizer.init(policy)), (observations, features)
        )
        return policy


LEARNING_RATES = ("critic_learning_rate", "greedy_learning_rate", "policy_learning_rate")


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

    def build(self, env: Env, space: AbstractSpace, batch_size: int) -> TD3:
        """The emitter for ``batch_size`` offspring (the greedy actor among them) on ``env``."""
        return self.emitter(batch_size, env.observation_size, env.action_size)

    def emitter(self, batch_size: int, observation_size: int, action_size: int) -> TD3:
        """The emitter for ``batch_size`` offspring on a task of these sizes (what `build` gives)."""
        if batch_size < 2:
            raise ValueError(
                f"td3 needs a batch of at least 2 (offspring and greedy actor), got {batch_size}"
            )
        return TD3(
            batch_size=batch_size,
            observation_size=observation_size,
            action_size=action_size,
            critic_optimizer=adam(self.critic_learning_rate),
            greedy_optimizer=adam(self.greedy_learning_rate),
            policy_optimizer=adam(self.policy_learning_rate),
            **self.model_dump(exclude={"name", *LEARNING_RATES}),
        )
