"""Scores a population by rolling every policy out for one episode of its task."""

from __future__ import annotations

from typing import Literal

import equinox as eqx
import jax
import jax.numpy as jnp
from brax.envs.base import State
from pydantic import PositiveInt

from ..config import ScorerConfig
from ..protocols import Env
from ..types import Fitness, Genotypes, Key, Rollout


class RolloutScorer(eqx.Module):
    """Rolls out a batch of policies (vmapped) for the episode length (scanned).

    By default every policy starts from one fixed state, drawn once from the
    task's start distribution with ``start_key`` (deterministic evaluation, as
    in the paper); ``random_starts`` draws a start per rollout instead. Each
    policy is rolled out ``repeats`` times; its fitness is the mean over them
    and the `Rollout` keeps all of them (policy-major).
    """

    env: Env
    start_key: Key
    random_starts: bool = eqx.field(static=True, default=False)
    repeats: int = eqx.field(static=True, default=1)

    def __call__(self, genotypes: Genotypes, *, key: Key) -> tuple[Fitness, Rollout]:
        """Fitness per policy (mean over repeats) and the full `Rollout`."""
        policies = jax.tree.map(lambda leaf: jnp.repeat(leaf, self.repeats, axis=0), genotypes)
        n = jax.tree.leaves(policies)[0].shape[0]
        if self.random_starts:
            start = jax.vmap(self.env.reset)(jax.random.split(key, n))
        else:
            single = self.env.reset(self.start_key)
            start = jax.tree.map(lambda leaf: jnp.broadcast_to(leaf, (n, *jnp.shape(leaf))), single)
        act = jax.vmap(lambda policy, observation: policy(observation))
        step = jax.vmap(self.env.step)
        extras = self.env.rollout_extras

        def one_step(carry: tuple[State, jax.Array], _):
            state, alive = carry
            action = act(policies, state.obs)
            after = step(state, action)
            done = after.done > 0
            record = (
                state.obs,
                action,
                after.reward,
                done,
                alive,
                {name: after.info[name] for name in extras},
            )
            return (after, alive & ~done), record

        alive = jnp.ones((n,), dtype=bool)
        (final, _), (obs, actions, rewards, dones, mask, info) = jax.lax.scan(
            one_step, (start, alive), length=self.env.episode_length
        )

        def time_major(x: jax.Array) -> jax.Array:
            return jnp.swapaxes(x, 0, 1)

        rollout = Rollout(
            observations=time_major(obs),
            actions=time_major(actions),
            rewards=time_major(rewards),
            dones=time_major(dones),
            mask=time_major(mask),
            final_observations=final.obs,
            extras={name: time_major(value) for name, value in info.items()},
            repeats=self.repeats,
        )
        return rollout.per_policy(self.env.fitness(rollout)), rollout


class RolloutScorerConfig(ScorerConfig):
    """How policies are evaluated: fixed or random starts, rollouts per policy."""

    name: Literal["rollout"] = "rollout"
    random_starts: bool = False
    repeats: PositiveInt = 1

    def build(self, env: Env, *, key: Key) -> RolloutScorer:
        """The scorer; ``key`` draws the fixed start state."""
        return RolloutScorer(env=env, start_key=key, random_starts=self.random_starts, repeats=self.repeats)
