"""Point-Maze: a particle in [-1, 1]^2 that must pass two walls to reach a goal.

Pure JAX (no physics engine) and a Brax ``Env``, so Brax's wrappers and PPO run
on it unchanged. The facts (walls, start, goal, reward, done) are those of the
QDax task the paper used.
"""

from __future__ import annotations

from typing import Literal

import equinox as eqx
import jax
import jax.numpy as jnp
from brax.envs.base import Env as BraxEnv
from brax.envs.base import State
from jaxtyping import Array, Bool, Float
from pydantic import PositiveInt

from ..config import EnvConfig
from ..types import Key, Layout, Rollout

# Each wall: (x_min, x_max, y_low, y_high). The lower wall opens on the left,
# the upper wall on the right.
WALLS = ((-0.5, 1.0, -0.5, -0.49), (-1.0, 0.5, 0.2, 0.21))
GOAL = (-0.5, 0.8)
GOAL_SIZE = 0.1
STEP_SCALE = 0.1


class PointMaze(eqx.Module, BraxEnv):
    """The Point-Maze task: observation and action are both ``(x, y)``-sized.

    A step clips the action to [-1, 1], scales it by 0.1 (``actions="clipped"``
    instead clips it to [-0.1, 0.1], as QDax's implementation does, so that most
    tanh outputs move at full speed), stops the move at the
    face of any wall the segment crosses (keeping x), and clips to the arena.
    The crossing point is clipped to the arena before it is compared with a
    wall's span, so a wall that meets the border cannot be passed by stepping
    past the border.
    Reward: minus the distance to the goal; done once inside the goal square.
    """

    episode_length: int = eqx.field(static=True, default=200)
    actions: Literal["scaled", "clipped"] = eqx.field(static=True, default="scaled")

    def reset(self, rng: Key) -> State:
        """Start at x ~ U[-0.1, 0.1], y ~ U[-1, -0.7]."""
        unit = jax.random.uniform(rng, (2,), minval=-1.0, maxval=1.0)
        position = jnp.stack([unit[0] * STEP_SCALE, -0.85 + 0.15 * unit[1]])
        zero = jnp.zeros(())
        return State(
            pipeline_state=position,
            obs=position,
            reward=zero,
            done=zero,
            metrics={},
            info={"position": position},
        )

    def step(self, state: State, action: Float[Array, " 2"]) -> State:
        """Move, stop at walls, clip, reward and check the goal."""
        old = state.obs
        if self.actions == "scaled":
            move = jnp.clip(action, -1.0, 1.0) * STEP_SCALE
        else:
            move = jnp.clip(action, -STEP_SCALE, STEP_SCALE)
        new = old + move
        for wall in WALLS:
            new = _stop_at_wall(old, new, wall)
        new = jnp.clip(new, -1.0, 1.0)
        goal = jnp.asarray(GOAL)
        reward = -jnp.linalg.norm(new - goal)
        done = jnp.all(jnp.abs(new - goal) <= GOAL_SIZE / 2)
        return state.replace(
            pipeline_state=new,
            obs=new,
            reward=reward,
            done=done.astype(jnp.float32),
            info={**state.info, "position": new},
        )

    @property
    def observation_size(self) -> int:
        """2: the position."""
        return 2

    @property
    def action_size(self) -> int:
        """2: the move."""
        return 2

    @property
    def backend(self) -> str:
        """Pure JAX, no physics pipeline."""
        return "jax"

    @property
    def solved_threshold(self) -> float:
        """-30: the best fitness of a policy that passed both walls."""
        return -30.0

    @property
    def fitness_offset(self) -> float:
        """The paper's QD-score offset, -444.81."""
        return -444.81

    @property
    def position_bounds(self) -> tuple[tuple[float, ...], tuple[float, ...]]:
        """The arena, [-1, 1]^2."""
        return (-1.0, -1.0), (1.0, 1.0)

    @property
    def rollout_extras(self) -> tuple[str, ...]:
        """The position after each step."""
        return ("position",)

    @property
    def layout(self) -> Layout:
        """Walls and goal, for plots."""
        return Layout(bounds=(-1.0, 1.0, -1.0, 1.0), walls=WALLS, goal=GOAL, goal_size=GOAL_SIZE)

    def fitness(self, rollout: Rollout) -> Float[Array, " batch"]:
        """Sum of the rewards of the valid steps."""
        return rollout.returns


def _stop_at_wall(
    old: Float[Array, " 2"], new: Float[Array, " 2"], wall: tuple[float, float, float, float]
) -> Float[Array, " 2"]:
    """Stop a move at the face of ``wall`` it crosses, keeping its x."""
    x_min, x_max, y_low, y_high = wall
    dx, dy = new[0] - old[0], new[1] - old[1]
    safe_dy = jnp.where(dy == 0.0, 1.0, dy)

    def crossing_x(face: float) -> Float[Array, ""]:
        # Clipped to the arena: a wall that meets the border also blocks moves
        # that would cross its face just outside the arena before clipping.
        return jnp.clip(old[0] + (face - old[1]) / safe_dy * dx, -1.0, 1.0)

    def within(x: Float[Array, ""]) -> Bool[Array, ""]:
        return (x >= x_min) & (x <= x_max)

    from_below = (old[1] <= y_low) & (new[1] > y_low) & within(crossing_x(y_low))
    from_above = (old[1] >= y_high) & (new[1] < y_high) & within(crossing_x(y_high))
    y = jnp.where(from_below, y_low, jnp.where(from_above, y_high, new[1]))
    return jnp.stack([new[0], y])


class PointMazeConfig(EnvConfig):
    """Point-Maze: episode length (200 in the paper) and how actions become moves."""

    name: Literal["point-maze"] = "point-maze"
    episode_length: PositiveInt = 200
    actions: Literal["scaled", "clipped"] = "scaled"

    def build(self) -> PointMaze:
        """The task."""
        return PointMaze(episode_length=self.episode_length, actions=self.actions)
