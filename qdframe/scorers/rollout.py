"""Scores a population by rolling every policy out for one episode of its task."""

from __future__ import annotations

from collections.abc import Callable
from typing import Literal

import equinox as eqx
import jax
import jax.numpy as jnp
from brax.envs.base import State
from pydantic import PositiveInt

from ..config import ScorerConfig
from ..protocols import Env
from ..types import Fitness, Genotypes, Key, Keys, Rollout


class RolloutScorer(eqx.Module):
    """Rolls out a batch of policies for the episode length, ``chunk`` policies at a time.

    By default every policy starts from one fixed state, drawn once from the
    task's start distribution with ``start_key`` (deterministic evaluation, as
    in the paper); ``random_starts`` draws a start per rollout instead. Each
    policy is rolled out ``repeats`` times; its fitness is the mean over them
    and the `Rollout` keeps all of them (policy-major). Each chunk is vmapped
    and its episode scanned: on a CPU the chunk's weights, read at every step,
    then stay in cache (``benchmarks/generation_phases.py`` shows the gain).
    """

    env: Env
    start_key: Key
    random_starts: bool = eqx.field(static=True, default=False)
    repeats: int = eqx.field(static=True, default=1)
    chunk: int = eqx.field(static=True, default=32)

    def __call__(self, genotypes: Genotypes, *, keys: Keys) -> tuple[Fitness, Rollout]:
        """Fitness per policy (mean over repeats) and the full `Rollout`; random starts from ``keys``."""
        policies = jax.tree.map(lambda leaf: jnp.repeat(leaf, self.repeats, axis=0), genotypes)
        n = jax.tree.leaves(policies)[0].shape[0]
        if self.random_starts:
            per_rollout = jax.vmap(lambda key: jax.random.split(key, self.repeats))(keys).ravel()
            starts = jax.vmap(self.env.reset)(per_rollout)
        else:
            single = self.env.reset(self.start_key)
            starts = jax.tree.map(lambda leaf: jnp.broadcast_to(leaf, (n, *jnp.shape(leaf))), single)
        # ``chunk`` rollouts at a time: their weights, read at every step, stay in cache.
        obs, actions, rewards, dones, mask, info, final = jax.lax.map(
            lambda inputs: self._episode(*inputs), (policies, starts), batch_size=min(self.chunk, n)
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
        return rollout.per_policy(self.env.fitness(rollout)), rollout

    def _episode(self, policy: Callable, start: State) -> tuple:
        """One policy's episode from ``start``: per-step records and the final observation."""
        extras = self.env.rollout_extras

        def one_step(carry: tuple[State, jax.Array], _):
            state, alive = carry
            action = policy(state.obs)
            after = self.env.step(state, action)
            done = after.done > 0
            info = {name: after.info[name] for name in extras}
            record = (state.obs, action, after.reward, done, alive, info)
            return (after, alive & ~done), record

        (final, _), records = jax.lax.scan(one_step, (start, jnp.array(True)), length=self.env.episode_length)
        return (*records, final.obs)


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
