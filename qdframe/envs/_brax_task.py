"""Shared base of the physics tasks: a Brax pipeline env seen through a task's facts.

Brax's own env (``inner``, held static: its system is a constant of the compiled
program) does the physics, reward and done rule; the task adds what qdframe
needs on top: an observation prefix, a replacement reward, the torso's
``position`` and, where asked, per-step floor contacts of some links.
"""

from __future__ import annotations

import contextlib
import math
from collections.abc import Iterator
from typing import Literal, TypeAlias

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from brax import contact as brax_contact
from brax.base import State as BraxState
from brax.base import Transform
from brax.envs.base import Env as BraxEnv
from brax.envs.base import PipelineEnv, State
from brax.io import html
from jaxtyping import Array, Float

from ..core.types import Bounds, Key, Rollout


@contextlib.contextmanager
def brax_numerics() -> Iterator[None]:
    """JAX's default promotion rules, which Brax's and Playground's code rely on (tests make them strict)."""
    with jax.numpy_dtype_promotion("standard"), jax.numpy_rank_promotion("allow"):
        yield


Backend: TypeAlias = Literal["spring", "mjx", "generalized", "positional"]
"""Brax physics pipelines a physics task can run on."""


class AbstractBraxTask(eqx.Module, BraxEnv):
    """A Brax ``PipelineEnv`` plus the task's observation prefix, reward, and extras.

    Subclasses hold ``inner`` and ``episode_length`` and may override
    ``observation_prefix`` (prepended to Brax's observation) and ``task_reward``
    (replaces Brax's reward after each step). ``contact_links`` lists the links
    whose floor contacts are recorded as the ``"feet"`` extra (1 where the link
    touches anything at that step, else 0), taken from the simulator's contacts.
    ``observation_size`` is read once, from the shapes of a traced reset.
    """

    inner: eqx.AbstractVar[PipelineEnv]
    episode_length: eqx.AbstractVar[int]
    contact_links: eqx.AbstractVar[tuple[int, ...]]
    _observation_size: int = eqx.field(static=True, init=False)

    def __post_init__(self) -> None:
        # A closure, not the bound method: this module cannot be hashed before the field is set.
        reset = jax.eval_shape(lambda key: self.reset(key), jax.random.key(0))
        self._observation_size = reset.obs.shape[0]

    def observation_prefix(self, position: Float[Array, " 2"]) -> Float[Array, " prefix"]:
        """Prepended to Brax's observation; nothing by default."""
        return jnp.zeros((0,))

    def task_reward(self, state: State, position: Float[Array, " 2"]) -> Float[Array, ""]:
        """The reward after a step; Brax's own by default."""
        return state.reward

    def reset(self, rng: Key) -> State:
        """Brax's reset, seen through the task."""
        with brax_numerics():
            return self._observe(self.inner.reset(rng))

    def step(self, state: State, action: Float[Array, " action"]) -> State:
        """Brax's step, seen through the task, with the task's reward."""
        with brax_numerics():
            after = self._observe(self.inner.step(state, action))
        return after.replace(reward=self.task_reward(after, after.info["position"]))

    def _observe(self, state: State) -> State:
        position = state.pipeline_state.x.pos[0, :2]
        info = {**state.info, "position": position}
        if self.contact_links:
            info["feet"] = self.touching(state.pipeline_state.x)
        obs = jnp.concatenate([self.observation_prefix(position), state.obs])
        return state.replace(obs=obs, info=info)

    def touching(self, x: Transform) -> Float[Array, " links"]:
        """1 for each of ``contact_links`` that touches anything in the links' pose ``x``, else 0."""
        contact = brax_contact.get(self.inner.sys, x)
        first, second = contact.link_idx
        links = jnp.asarray(self.contact_links)[:, None]
        involved = (first[None, :] == links) | (second[None, :] == links)
        return jnp.any(involved & (contact.dist[None, :] <= 0.0), axis=1).astype(jnp.float32)

    @property
    def observation_size(self) -> int:
        """Brax's observation size plus the prefix."""
        return self._observation_size

    @property
    def observation_bounds(self) -> Bounds:
        """Every coordinate unbounded (the occupancy descriptor squashes them with ``tanh``).

        Brax's joint limits are soft and its heights and angles are held only by
        the done rules, so no box holds an observation; a task that knows one says so.
        """
        return (-math.inf,) * self.observation_size, (math.inf,) * self.observation_size

    @property
    def action_size(self) -> int:
        """Brax's action size."""
        return self.inner.action_size

    @property
    def action_bounds(self) -> Bounds:
        """Each actuator's control range, to which every Brax pipeline clips the action ([-1, 1] here)."""
        low, high = np.asarray(self.inner.sys.actuator.ctrl_range).T
        return tuple(map(float, low)), tuple(map(float, high))

    @property
    def backend(self) -> str:
        """The Brax pipeline."""
        return self.inner.backend

    @property
    def rollout_extras(self) -> tuple[str, ...]:
        """The torso's position, and the feet's contacts where recorded."""
        return ("position", "feet") if self.contact_links else ("position",)

    def fitness(self, rollout: Rollout) -> Float[Array, " batch"]:
        """Sum of the rewards of the valid steps (the paper's fitness but on Ant-Maze)."""
        return rollout.returns

    def viewer(self, states: BraxState) -> str:
        """Brax's HTML viewer (``brax.io.html``) of pipeline ``states`` stacked over time, one frame each.

        The system's time step is set to the env's (physics steps per env step
        included), so the viewer plays the episode at its real pace; the page
        is the viewer alone, filling the browser's window.
        """
        system = self.inner.sys.tree_replace({"opt.timestep": self.inner.dt})
        frames = jax.tree.map(np.asarray, states)
        count = jax.tree.leaves(frames)[0].shape[0]
        return html.render(
            system,
            [jax.tree.map(lambda leaf, t=t: leaf[t], frames) for t in range(count)],
            height="100vh",
            colab=False,
        )
