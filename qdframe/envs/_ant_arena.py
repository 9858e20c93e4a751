"""Shared base of the ant tasks: Brax's ant in an arena of static capsule walls.

Brax's ``ant.xml`` collides nothing but the feet with the floor. The walls are
capsules in the world body with ``contype=0 conaffinity=2``, and the torso and
the four lower legs get ``contype=2``, so that exactly those parts hit the walls
on every pipeline (the feet keep colliding with the floor only). A wall of
length L (end caps included, as the old engine measured it) is a ``fromto``
segment of length L - 2r.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ElementTree
from typing import Literal, NamedTuple

import equinox as eqx
import jax.numpy as jnp
from brax.envs.ant import Ant
from brax.io import mjcf
from etils import epath
from jaxtyping import Array, Float

from ..core.types import Bounds
from ._brax_task import AbstractBraxTask, Backend

WALL_RADIUS = 0.5
WALL_HEIGHTS = (0.5, 1.5)
"""Heights of the wall axes: one row, or two rows for the tasks that forbid jumping."""
RESET_NOISE = 0.1
"""Brax's default: its ant reset adds uniform noise of this scale to every position, quaternion included."""
COLLIDING_GEOMS = (
    "torso_geom",
    "left_ankle_geom",
    "right_ankle_geom",
    "third_ankle_geom",
    "fourth_ankle_geom",
)


class Wall(NamedTuple):
    """A capsule wall of radius 0.5 lying along ``axis``, centred at ``(x, y)``, end caps included."""

    x: float
    y: float
    axis: Literal["x", "y"]
    length: float

    def segment(self, z: float) -> tuple[float, ...]:
        """The capsule's ``fromto``: its axis without the end caps, at height ``z``."""
        half = self.length / 2 - WALL_RADIUS
        dx, dy = (half, 0.0) if self.axis == "x" else (0.0, half)
        return (self.x - dx, self.y - dy, z, self.x + dx, self.y + dy, z)

    def rectangle(self) -> tuple[float, float, float, float]:
        """The wall seen from above, ``(x_min, x_max, y_min, y_max)``, for plots."""
        half = self.length / 2
        half_x, half_y = (half, WALL_RADIUS) if self.axis == "x" else (WALL_RADIUS, half)
        return (self.x - half_x, self.x + half_x, self.y - half_y, self.y + half_y)


def ant_xml(walls: tuple[Wall, ...], rows: int) -> str:
    """Brax's ant model with ``walls`` added in ``rows`` stacked rows, and the wall-colliding bits set."""
    path = epath.resource_path("brax") / "envs/assets/ant.xml"
    root = ElementTree.fromstring(path.read_text())
    world = root.find("worldbody")
    assert world is not None
    for geom in root.iter("geom"):
        if geom.get("name") in COLLIDING_GEOMS:
            geom.set("contype", "2")
    for row, z in enumerate(WALL_HEIGHTS[:rows]):
        for index, wall in enumerate(walls):
            ElementTree.SubElement(
                world,
                "geom",
                name=f"wall_{row}_{index}",
                type="capsule",
                size=str(WALL_RADIUS),
                fromto=" ".join(f"{value:g}" for value in wall.segment(z)),
                contype="0",
                conaffinity="2",
                rgba="0.6 0.6 0.7 1",
            )
    return ElementTree.tostring(root, encoding="unicode")


def walled_ant(
    walls: tuple[Wall, ...], rows: int, backend: Backend, healthy_z_range: tuple[float, float]
) -> Ant:
    """Brax's ``Ant`` on ``backend`` with the walls in its system.

    Brax tunes the ant's options per pipeline (time step, solver, gears) when it
    builds its own model; those tuned options and actuators are carried over to
    the walled model, whose walls change nothing else.
    """
    ant = Ant(backend=backend, healthy_z_range=healthy_z_range, reset_noise_scale=RESET_NOISE)
    walled = mjcf.loads(ant_xml(walls, rows))
    ant.sys = walled.replace(opt=ant.sys.opt, actuator=ant.sys.actuator)
    return ant


class AbstractAntArena(AbstractBraxTask):
    """An ant task: the torso's normalised ``(x, y)`` is prepended to Brax's ant observation.

    Subclasses give ``position_centre`` and ``position_scale`` (the observation's
    normalisation) and the ``walls`` for plots.
    """

    position_centre: eqx.AbstractClassVar[tuple[float, float]]
    position_scale: eqx.AbstractClassVar[tuple[float, float]]
    walls: eqx.AbstractVar[tuple[Wall, ...]]

    def observation_prefix(self, position: Float[Array, " 2"]) -> Float[Array, " 2"]:
        """``((x, y) - centre) / scale``."""
        return (position - jnp.asarray(self.position_centre)) / jnp.asarray(self.position_scale)

    @property
    def observation_bounds(self) -> Bounds:
        """Unbounded but for the torso's orientation quaternion, in [-1.1, 1.1]^4.

        The prefix is a normalised position, not a clipped one: Ant-Trap's arena
        is open and the ant starts on its edge (normalised x = -1), and Ant-Maze's
        single row of walls can be hopped over, so no box holds it. Brax's ant
        observation follows: the torso's height (held by the done rule only while
        an episode runs), its quaternion (a unit one after the first step, but
        the reset adds ``RESET_NOISE`` to it), eight joint angles (soft limits)
        and 14 unclipped velocities.
        """
        before, after = 3, self.observation_size - 7  # prefix and height; joints and velocities
        quaternion = 1.0 + RESET_NOISE
        return (
            (-math.inf,) * before + (-quaternion,) * 4 + (-math.inf,) * after,
            (math.inf,) * before + (quaternion,) * 4 + (math.inf,) * after,
        )
