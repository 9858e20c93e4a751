"""Ant-Maze: Brax's ant must find its way through a walled maze to a target.

The target at (35, 0) lies behind a wall that runs from the bottom edge almost
to the middle: heading straight for it leads into a dead end (the paper's
deceptive navigation task). ``ant-maze-nojump`` stacks a second row of walls so
that a policy cannot hop over them.
"""

from __future__ import annotations

from typing import ClassVar, Literal

import equinox as eqx
import jax.numpy as jnp
from brax.envs.base import PipelineEnv, State
from jaxtyping import Array, Float
from pydantic import PositiveInt

from ..core.config import EnvConfig
from ..core.types import Layout, Rollout, TaskFacts
from ._ant_arena import AbstractAntArena, Wall, walled_ant
from ._brax_task import Backend

OUTER = (
    Wall(17.5, -5.0, "x", 46.0),
    Wall(17.5, 40.0, "x", 46.0),
    Wall(-5.0, 17.5, "y", 44.0),
    Wall(40.0, 17.5, "y", 44.0),
)
INNER = (Wall(20.0, 7.5, "y", 24.0), Wall(15.0, 7.5, "x", 9.0), Wall(10.0, 30.0, "y", 19.5))
TARGET = (35.0, 0.0)


class AntMaze(AbstractAntArena):
    """Ant-Maze: reward minus the torso's distance to the target, fitness that distance at the end.

    Observation: the torso's ``((x, y) - 17.5) / 22.5`` then Brax's ant
    observation. Done when the torso's height leaves [0.2, 5]. The per-step
    reward drives policy-gradient learning; the archive scores the last valid
    step only, as the paper does.
    """

    inner: PipelineEnv = eqx.field(static=True)
    walls: tuple[Wall, ...] = eqx.field(static=True)
    episode_length: int = eqx.field(static=True)
    contact_links: tuple[int, ...] = eqx.field(static=True, default=(), kw_only=True)
    position_centre: ClassVar[tuple[float, float]] = (17.5, 17.5)
    position_scale: ClassVar[tuple[float, float]] = (22.5, 22.5)

    def task_reward(self, state: State, position: Float[Array, " 2"]) -> Float[Array, ""]:
        """Minus the distance from the torso to the target."""
        return -jnp.linalg.norm(position - jnp.asarray(TARGET))

    def fitness(self, rollout: Rollout) -> Float[Array, " batch"]:
        """Minus the distance to the target after the last valid step."""
        final = rollout.at_last_valid_step(rollout.extras["position"])
        return -jnp.linalg.norm(final - jnp.asarray(TARGET)[None, :], axis=1)

    @property
    def facts(self) -> TaskFacts:
        """Solved from -4 (ended within 4 units of the target), the paper's QD-score offset -55.05,
        the best fitness 0 (on the target), positions in the maze [-5, 40]^2, walls and target
        seen from above."""
        return TaskFacts(
            solved_threshold=-4.0,
            fitness_offset=-55.05,
            position_bounds=((-5.0, -5.0), (40.0, 40.0)),
            fitness_max=0.0,
            layout=Layout(
                bounds=(-5.5, 40.5, -5.5, 40.5),
                walls=tuple(wall.rectangle() for wall in self.walls),
                goal=TARGET,
                goal_size=1.0,
            ),
        )


class AntMazeConfig(EnvConfig):
    """Ant-Maze: Brax pipeline, episode length (3000 in the paper), and whether the walls are there."""

    name: Literal["ant-maze"] = "ant-maze"
    records: ClassVar[tuple[str, ...]] = ("position",)
    backend: Backend = "spring"
    episode_length: PositiveInt = 3000
    walls: bool = True
    rows: ClassVar[int] = 1

    def build(self) -> AntMaze:
        """The task."""
        walls = OUTER + INNER if self.walls else ()
        inner = walled_ant(walls, rows=self.rows, backend=self.backend, healthy_z_range=(0.2, 5.0))
        return AntMaze(inner=inner, walls=walls, episode_length=self.episode_length)


class AntMazeNoJumpConfig(AntMazeConfig):
    """Ant-Maze with every wall doubled in height (a second row stacked on the first)."""

    name: Literal["ant-maze-nojump"] = "ant-maze-nojump"  # type: ignore[assignment]
    rows: ClassVar[int] = 2
