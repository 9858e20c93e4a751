"""Scores a population by rolling every policy out for one episode of its task."""

from __future__ import annotations

from collections.abc import Callable
from typing import Literal

import equinox as eqx
import jax
import jax.numpy as jnp
from brax.envs.base import State
from jaxtyping import PyTree
from pydantic import NonNegativeFloat, PositiveInt

from ..core.config import ScorerConfig
from ..core.protocols import Env
from ..core.types import Fitness, Genotypes, Key, Keys, Rollout, population_size


class RolloutScorer(eqx.Module):
    """Rolls out a batch of policies for the episode length, ``chunk`` policies at a time.

    By default every policy starts from one fixed state, drawn once from the
    task's start distribution with ``start_key`` (deterministic evaluation);
    ``random_starts`` draws a start per rollout from its key instead. The
    paper does not say which it used; its authors' notebook (QDax pull request
    #240) resets every evaluation from the task's start distribution, i.e.
    ``random_starts``, which the ``pointmaze-authors-*`` presets set. Each
    policy is rolled out ``repeats`` times; its fitness is the mean over them
    and the `Rollout` keeps all of them (policy-major). ``action_noise`` makes
    any task stochastic: Gaussian noise of that scale is added to every action
    and the sum clipped to the task's ``action_bounds`` before the task sees it,
    drawn from the rollout's own key; the `Rollout` records the action the task
    saw. Each chunk is vmapped
    and its episode scanned: on a CPU the chunk's weights, read at every step,
    then stay in cache (``benchmarks/generation_phases.py`` shows the gain).
    """

    env: Env
    start_key: Key
    random_starts: bool = eqx.field(static=True)
    repeats: int = eqx.field(static=True)
    chunk: int = eqx.field(static=True)
    action_noise: float = eqx.field(static=True)

    def __call__(self, genotypes: Genotypes, *, keys: Keys) -> tuple[Fitness, Rollout]:
        """Fitness per policy (mean over repeats) and the full `Rollout`; random starts from ``keys``."""
        fitness, rollout, _ = self._score(genotypes, keys, keep_states=False)
        return fitness, rollout

    def scored_states(self, genotypes: Genotypes, *, keys: Keys) -> tuple[Fitness, Rollout, State]:
        """`__call__`'s fitness and `Rollout`, and the env's state after every step of every rollout.

        The states (a Brax task's ``pipeline_state`` included) are stacked as the
        rollout's records, ``policies * repeats`` by ``time``: what a viewer of an
        episode draws, from the very rollout that was scored.
        """
        return self._score(genotypes, keys, keep_states=True)

    def _score(self, genotypes: Genotypes, keys: Keys, *, keep_states: bool) -> tuple:
        policies = jax.tree.map(lambda leaf: jnp.repeat(leaf, self.repeats, axis=0), genotypes)
        n = population_size(policies)
        rollout_keys = jax.vmap(lambda key: jax.random.split(key, self.repeats))(keys).ravel()
        starts = self._starts(rollout_keys)
        noise_keys = None if self.action_noise == 0.0 else jax.vmap(self._noise_key)(rollout_keys)
        # ``chunk`` rollouts at a time: their weights, read at every step, stay in cache.
        obs, actions, rewards, dones, mask, info, final, states = jax.lax.map(
            lambda inputs: self._episode(*inputs, keep_states=keep_states),
            (policies, starts, noise_keys),
            batch_size=min(self.chunk, n),
        )
        rollout = Rollout(
            observations=obs,
            actions=actions,
            rewards=rewards,
            dones=dones,
            mask=mask,
            final_observations=final,
            extras=info,
            repeats=self.repeats,
        )
        return rollout.per_policy(self.env.fitness(rollout)), rollout, states

    def _starts(self, rollout_keys: Keys) -> State:
        """The start of every rollout: the fixed one, or each drawn from the rollout's key."""
        if self.random_starts:
            return jax.vmap(self.env.reset)(rollout_keys)
        single = self.env.reset(self.start_key)
        return jax.tree.map(
            lambda leaf: jnp.broadcast_to(leaf, (rollout_keys.shape[0], *jnp.shape(leaf))), single
        )

    @staticmethod
    def _noise_key(rollout_key: Key) -> Key:
        """A rollout's key for its action noise: not the stream its start is drawn from (the key itself)."""
        return jax.random.fold_in(rollout_key, 1)

    def _episode(self, policy: Callable, start: State, noise_key: Key | None, *, keep_states: bool) -> tuple:
        """One policy's episode from ``start``, its action noise drawn from ``noise_key``: per-step
        records, the final observation, and the state after each step (``None`` unless ``keep_states``)."""
        extras = self.env.rollout_extras

        def record(state: State, action: jax.Array, after: State, done: jax.Array, alive: jax.Array) -> tuple:
            info = {name: after.info[name] for name in extras}
            return (state.obs, action, after.reward, done, alive, info, after if keep_states else None)

        final, records = self._steps(self._acting(policy), start, noise_key, record)
        return (*records[:-1], final.obs, records[-1])

    def _acting(self, policy: Callable) -> Callable:
        """``(observation, step key) -> action``: the policy's, with ``action_noise`` added and clipped."""
        if self.action_noise == 0.0:
            return lambda observation, _: policy(observation)  # no key: none is drawn
        low, high = (jnp.asarray(bound) for bound in self.env.action_bounds)

        def noisy(observation: jax.Array, key: Key) -> jax.Array:
            action = policy(observation)
            return jnp.clip(action + self.action_noise * jax.random.normal(key, action.shape), low, high)

        return noisy

    def _steps(
        self, act: Callable, start: State, noise_key: Key | None, record: Callable
    ) -> tuple[State, PyTree]:
        """The episode's final state and ``record(state, action, after, done, alive)`` of every step.

        ``alive`` is True while the episode still runs at that step (the step
        on which ``done`` fires included).
        """

        def one_step(carry: tuple[State, jax.Array], key: Key | None):
            state, alive = carry
            action = act(state.obs, key)
            after = self.env.step(state, action)
            done = after.done > 0
            return (after, alive & ~done), record(state, action, after, done, alive)

        length = self.env.episode_length
        steps = None if noise_key is None else jax.random.split(noise_key, length)
        (final, _), records = jax.lax.scan(one_step, (start, jnp.array(True)), steps, length=length)
        return final, records


class RolloutScorerConfig(ScorerConfig):
    """How policies are evaluated: fixed or random starts, rollouts per policy, rollouts per chunk,
    and the scale of Gaussian noise on every action (0: none, the task as it is)."""

    name: Literal["rollout"] = "rollout"
    random_starts: bool = False
    repeats: PositiveInt = 1
    chunk: PositiveInt = 32
    action_noise: NonNegativeFloat = 0.0

    def build(self, env: Env, *, key: Key) -> RolloutScorer:
        """The scorer; ``key`` draws the fixed start state."""
        return RolloutScorer(
            env=env,
            start_key=key,
            random_starts=self.random_starts,
            repeats=self.repeats,
            chunk=self.chunk,
            action_noise=self.action_noise,
        )
