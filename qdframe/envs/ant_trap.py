"""Ant-Trap: Brax's ant facing a U-shaped trap that opens towards it.

Walking straight ahead earns forward reward until the trap's far wall stops the
torso 12 units ahead; the high scores lie around the trap, which only diverse
exploration finds (the paper's deceptive locomotion task).
"""

from __future__ import annotations

from typing import ClassVar, Literal

import equinox as eqx
from brax.envs.base import PipelineEnv
from pydantic import PositiveInt

from ..core.config import EnvConfig
from ..core.types import Layout, TaskFacts
from ._ant_arena import AbstractAntArena, Wall, walled_ant
from ._brax_task import Backend

TRAP = (Wall(12.0, 0.0, "y", 5.0), Wall(9.5, 3.0, "x", 6.0), Wall(9.5, -3.0, "x", 6.0))


class AntTrap(AbstractAntArena):
    """Ant-Trap: Brax's ant reward and done rule (healthy torso height 0.2 to 1.0), fitness the return.

    Observation: the torso's ``((x, y) - (15, 0)) / (15, 8)`` then Brax's ant
    observation. ``walls=False`` removes the trap (to measure its cost, or to
    show that it is what stops the ant).
    """

    inner: PipelineEnv = eqx.field(static=True)
    walls: tuple[Wall, ...] = eqx.field(static=True)
    episode_length: int = eqx.field(static=True)
    contact_links: tuple[int, ...] = eqx.field(static=True, default=(), kw_only=True)
    position_centre: ClassVar[tuple[float, float]] = (15.0, 0.0)
    position_scale: ClassVar[tuple[float, float]] = (15.0, 8.0)

    @property
    def facts(self) -> TaskFacts:
        """Solved from 1240 (about what walking straight into the trap's far wall scores), the
        paper's QD-score offset -3103.80, positions x in [0, 30] and y in [-8, 8], the walls seen
        from above."""
        return TaskFacts(
            solved_threshold=1240.0,
            fitness_offset=-3103.80,
            position_bounds=((0.0, -8.0), (30.0, 8.0)),
            layout=Layout(
                bounds=(0.0, 30.0, -8.0, 8.0), walls=tuple(wall.rectangle() for wall in self.walls)
            ),
        )


class AntTrapConfig(EnvConfig):
    """Ant-Trap: Brax pipeline, episode length (1000 in the paper), and whether the trap is there."""

    name: Literal["ant-trap"] = "ant-trap"
    records: ClassVar[tuple[str, ...]] = ("position",)
    backend: Backend = "spring"
    episode_length: PositiveInt = 1000
    walls: bool = True

    def build(self) -> AntTrap:
        """The task."""
        walls = TRAP if self.walls else ()
        inner = walled_ant(walls, rows=1, backend=self.backend, healthy_z_range=(0.2, 1.0))
        return AntTrap(inner=inner, walls=walls, episode_length=self.episode_length)
