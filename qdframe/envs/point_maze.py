"""Point-Maze: a particle in [-1, 1]^2 that must pass two walls to reach a goal.

Pure JAX (no physics engine) and a Brax ``Env``, so Brax's wrappers and PPO run
on it unchanged. The facts (walls, start, goal, reward, done) are those of the
QDax task the paper used.
"""

from __future__ import annotations

from typing import ClassVar, Literal, NamedTuple

import equinox as eqx
import jax
import jax.numpy as jnp
from brax.envs.base import Env as BraxEnv
from brax.envs.base import State
from jaxtyping import Array, Float
from pydantic import PositiveInt

from ..core.config import EnvConfig
from ..core.types import Bounds, Key, Layout, Rollout, TaskFacts


class Wall(NamedTuple):
    """A horizontal wall between ``y_low`` and ``y_high`` from ``x_min`` to ``x_max``."""

    x_min: float
    x_max: float
    y_low: float
    y_high: float


# Bottom-up. The lower wall opens on the left, the upper wall on the right.
WALLS = (Wall(-0.5, 1.0, -0.5, -0.49), Wall(-1.0, 0.5, 0.2, 0.21))
GOAL = (-0.5, 0.8)
GOAL_SIZE = 0.1
ACTION_DIVISOR = 10.0
ARENA: Bounds = ((-1.0, -1.0), (1.0, 1.0))


class PointMaze(eqx.Module, BraxEnv):
    """The Point-Maze task: observation and action are both ``(x, y)``-sized.

    A step clips the action to [-1, 1] and divides it by 10, stops the move at
    a wall it crosses (keeping x; `_stop_at_walls` has QDax 0.5.0's exact
    rule), then clips the position to the arena. Reward: minus the distance to
    the goal; done once inside the goal square. Step for step this is QDax
    0.5.0's task (``tests/envs/test_point_maze.py`` replays its recorded episodes).
    """

    episode_length: int = eqx.field(static=True)

    def reset(self, rng: Key) -> State:
        """Start at x ~ U[-0.1, 0.1], y ~ U[-1, -0.7]."""
        unit = jax.random.uniform(rng, (2,), minval=-1.0, maxval=1.0)
        position = jnp.stack([unit[0] / ACTION_DIVISOR, -0.85 + 0.15 * unit[1]])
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
        new = jnp.clip(_stop_at_walls(old, old + jnp.clip(action, -1.0, 1.0) / ACTION_DIVISOR), -1.0, 1.0)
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
    def facts(self) -> TaskFacts:
        """Solved from -30 (the best fitness of a policy that passed both walls), the paper's
        QD-score offset -444.81, the best fitness 0 (rewards are minus distances), positions in the
        arena [-1, 1]^2, walls and goal for plots."""
        return TaskFacts(
            solved_threshold=-30.0,
            fitness_offset=-444.81,
            position_bounds=ARENA,
            fitness_max=0.0,
            layout=Layout(bounds=(-1.0, 1.0, -1.0, 1.0), walls=WALLS, goal=GOAL, goal_size=GOAL_SIZE),
        )

    @property
    def observation_bounds(self) -> Bounds:
        """The arena, [-1, 1]^2: the observation is the position, clipped to it."""
        return ARENA

    @property
    def action_bounds(self) -> Bounds:
        """[-1, 1]^2, the policy's ``tanh`` output.

        A step clips the action to it.
        """
        return (-1.0, -1.0), (1.0, 1.0)

    @property
    def rollout_extras(self) -> tuple[str, ...]:
        """The position after each step."""
        return ("position",)

    def fitness(self, rollout: Rollout) -> Float[Array, " batch"]:
        """Sum of the rewards of the valid steps."""
        return rollout.returns


def _stop_at_walls(old: Float[Array, " 2"], new: Float[Array, " 2"]) -> Float[Array, " 2"]:
    """Stop a move at the first wall face it crosses, keeping its x (QDax 0.5.0's rule, exactly).

    The walls are tested bottom-up, each seeing the y the previous one left.
    A wall is hit where the move meets the line of its LOWER edge, for moves
    from either side, at an unclipped x; only its open end is compared (its
    other end lies on the border, where the arena's clip takes over). A move
    from above a wall counts only if it starts below the next wall's lower
    edge, and one from below only if it starts above the previous wall's.
    """
    x0, y0, x1 = old[0], old[1], new[0]
    y = new[1]
    for index, wall in enumerate(WALLS):
        below = WALLS[index - 1].y_low if index > 0 else -jnp.inf
        above = WALLS[index + 1].y_low if index + 1 < len(WALLS) else jnp.inf
        # A move that keeps its y crosses no wall; 1 stands in to avoid dividing by zero.
        dy = jnp.where(y == y0, 1.0, y - y0)
        crossing = (wall.y_low - y0) / dy * (x1 - x0) + x0
        covers = jnp.ones((), bool)
        if wall.x_min > -1.0:
            covers &= crossing >= wall.x_min
        if wall.x_max < 1.0:
            covers &= crossing <= wall.x_max
        from_below = covers & (y0 <= wall.y_low) & (y > wall.y_low) & (y0 > below)
        from_above = covers & (y0 >= wall.y_high) & (y < wall.y_high) & (y0 < above)
        y = jnp.where(from_below, wall.y_low, jnp.where(from_above, wall.y_high, y))
    return jnp.stack([x1, y])


class PointMazeConfig(EnvConfig):
    """Point-Maze: episode length (200 in the paper)."""

    name: Literal["point-maze"] = "point-maze"
    records: ClassVar[tuple[str, ...]] = ("position",)
    episode_length: PositiveInt = 200

    def build(self) -> PointMaze:
        """The task."""
        return PointMaze(episode_length=self.episode_length)
