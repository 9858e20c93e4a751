"""Scores a population by rolling every policy out for one episode of its task."""

from __future__ import annotations

from collections.abc import Callable
from typing import Literal

import equinox as eqx
import jax
import jax.numpy as jnp
from brax.envs.base import State
from jaxtyping import PyTree
from pydantic import PositiveInt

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
    and the `Rollout` keeps all of them (policy-major). Each chunk is vmapped
    and its episode scanned: on a CPU the chunk's weights, read at every step,
    then stay in cache (``benchmarks/generation_phases.py`` shows the gain).
    """

    env: Env
    start_key: Key
    random_starts: bool = eqx.field(static=True)
    repeats: int = eqx.field(static=True)
    chunk: int = eqx.field(static=True)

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
        starts = self._starts(keys)
        # ``chunk`` rollouts at a time: their weights, read at every step, stay in cache.
        obs, actions, rewards, dones, mask, info, final, states = jax.lax.map(
            lambda inputs: self._episode(*inputs, keep_states=keep_states),
            (policies, starts),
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

    def _starts(self, keys: Keys) -> State:
        """The starts of each policy's ``repeats`` rollouts: the fixed one, or each drawn from its key."""
        n = keys.shape[0] * self.repeats
        if self.random_starts:
            return jax.vmap(self.env.reset)(
                jax.vmap(lambda key: jax.random.split(key, self.repeats))(keys).ravel()
            )
        single = self.env.reset(self.start_key)
        return jax.tree.map(lambda leaf: jnp.broadcast_to(leaf, (n, *jnp.shape(leaf))), single)

    def _episode(self, policy: Callable, start: State, *, keep_states: bool) -> tuple:
        """One policy's episode from ``start``: per-step records, the final observation, and the
        state after each step (``None`` unless ``keep_states``)."""
        extras = self.env.rollout_extras

        def record(state: State, action: jax.Array, after: State, done: jax.Array, alive: jax.Array) -> tuple:
            info = {name: after.info[name] for name in extras}
            return (state.obs, action, after.reward, done, alive, info, after if keep_states else None)

        final, records = self._steps(policy, start, record)
        return (*records[:-1], final.obs, records[-1])

    def _steps(self, policy: Callable, start: State, record: Callable) -> tuple[State, PyTree]:
        """The episode's final state and ``record(state, action, after, done, alive)`` of every step.

        ``alive`` is True while the episode still runs at that step (the step
        on which ``done`` fires included).
        """

        def one_step(carry: tuple[State, jax.Array], _):
            state, alive = carry
            action = policy(state.obs)
            after = self.env.step(state, action)
            done = after.done > 0
            return (after, alive & ~done), record(state, action, after, done, alive)

        (final, _), records = jax.lax.scan(one_step, (start, jnp.array(True)), length=self.env.episode_length)
        return final, records


class RolloutScorerConfig(ScorerConfig):
    """How policies are evaluated: fixed or random starts, rollouts per policy, rollouts per chunk."""

    name: Literal["rollout"] = "rollout"
    random_starts: bool = False
    repeats: PositiveInt = 1
    chunk: PositiveInt = 32

    def build(self, env: Env, *, key: Key) -> RolloutScorer:
        """The scorer; ``key`` draws the fixed start state."""
        return RolloutScorer(
            env=env, start_key=key, random_starts=self.random_starts, repeats=self.repeats, chunk=self.chunk
        )
