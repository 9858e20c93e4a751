"""MuJoCo Playground's DM Control Suite locomotion tasks, as qdframe tasks (``qdframe[playground]``).

MuJoCo Playground is where Brax's environments moved. Its wheel ships the DM
Control Suite's models; the walker, hopper, cheetah and humanoid tasks are
adapted here, each recording its feet's floor contacts (``foot-contact``) and
the torso's x-y position (``last-position``). Playground does the physics (MJX),
reward and NaN-only done rule; the adapter gives its states Brax's ``State``
shape (MJX's data as the ``pipeline_state``), so qdframe's scorers and Brax's
wrappers run on it unchanged.

MJX's JAX implementation steps it (``impl="jax"``): Playground's default,
MuJoCo Warp, also runs on a CPU but took 8x longer per step here and warns that
its solver runs out of iterations (the tasks page has the figures).
"""

from __future__ import annotations

import math
from typing import Any, ClassVar, Literal, NamedTuple, TypeAlias

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from brax.envs.base import State
from jaxtyping import Array, Float
from mujoco import mjx
from pydantic import PositiveInt

from ..core.config import EnvConfig
from ..core.optional import Extra
from ..core.types import Bounds, Key, Rollout, TaskFacts
from ._brax_task import brax_numerics

PLAYGROUND = Extra("playground", "mujoco_playground")

PLANE = 0
"""MuJoCo's geom type of a plane (``mujoco.mjtGeom.mjGEOM_PLANE``): the floor of each model here."""


class Family(NamedTuple):
    """A robot of the suite: the bodies that are its feet, and its Playground tasks."""

    feet: tuple[str, ...]
    tasks: tuple[str, ...]


FAMILIES = {
    "walker": Family(("left_foot", "right_foot"), ("WalkerStand", "WalkerWalk", "WalkerRun")),
    "hopper": Family(("foot",), ("HopperStand", "HopperHop")),
    "cheetah": Family(("bfoot", "ffoot"), ("CheetahRun",)),
    "humanoid": Family(("left_foot", "right_foot"), ("HumanoidStand", "HumanoidWalk", "HumanoidRun")),
}
"""The DM Control Suite robots that walk, and their feet (bodies; the humanoid's have two geoms each)."""

PlaygroundTaskName: TypeAlias = Literal[
    "WalkerStand",
    "WalkerWalk",
    "WalkerRun",
    "HopperStand",
    "HopperHop",
    "CheetahRun",
    "HumanoidStand",
    "HumanoidWalk",
    "HumanoidRun",
]
"""Playground's registry names of the tasks adapted here."""


class PlaygroundTask(eqx.Module):
    """A Playground task seen as a qdframe `Env`: Brax's ``State`` around Playground's, plus extras.

    The extras are those of the state reached: MJX's data after a step holds
    the poses and contacts of its last substep's start, so the adapter computes
    them again at the new joint positions (kinematics and collision), on a copy
    that the dynamics never see. ``foot_of_geom`` maps each geom to the foot it
    belongs to (-1 for none); a foot touches where one of its geoms is in a
    penetrating contact (distance <= 0) with the floor (geom ``floor_geom``)
    among the contacts MJX keeps (its ``max_geom_pairs`` closest pairs; the
    hopper's foot also touches its calf, which does not count).
    ``torso`` is the body whose x-y is the ``position`` extra; ``floor`` the box
    of positions the floor spans.
    """

    inner: Any = eqx.field(static=True)
    """Playground's environment (an ``mujoco_playground.MjxEnv``); its model is a constant of the program."""
    inner_state: type = eqx.field(static=True)
    """Playground's ``State`` class, which its ``step`` takes."""
    episode_length: int = eqx.field(static=True)
    observation_size: int = eqx.field(static=True)
    """Read once, when built: Playground's own property traces a reset at every call."""
    foot_of_geom: tuple[int, ...] = eqx.field(static=True)
    feet: int = eqx.field(static=True)
    torso: int = eqx.field(static=True)
    floor_geom: int = eqx.field(static=True)
    floor: Bounds = eqx.field(static=True)

    def reset(self, rng: Key) -> State:
        """Playground's reset (a random pose: the DM Control Suite's), with the extras."""
        with brax_numerics():
            return self._brax_state(self.inner.reset(rng))

    def step(self, state: State, action: Float[Array, " action"]) -> State:
        """Playground's step from ``state``, with the extras of the state it reaches."""
        inner = self.inner_state(
            data=state.pipeline_state,
            obs=state.obs,
            reward=state.reward,
            done=state.done,
            metrics=state.metrics,
            info=state.info,
        )
        with brax_numerics():
            return self._brax_state(self.inner.step(inner, action))

    def _brax_state(self, inner: Any) -> State:
        model = self.inner.mjx_model
        posed = mjx.collision(model, mjx.kinematics(model, inner.data))
        info = {**inner.info, "position": posed.xpos[self.torso, :2], "feet": self.touching(posed)}
        data = inner.data
        return State(
            pipeline_state=data,
            obs=inner.obs,
            reward=inner.reward,
            done=inner.done,
            metrics=inner.metrics,
            info=info,
        )

    def touching(self, data: Any) -> Float[Array, " feet"]:
        """1 for each foot with a geom in a penetrating contact with the floor in MJX's ``data``, else 0."""
        contact = data._impl.contact  # MJX's JAX implementation keeps its contacts here
        on_floor = jnp.any(contact.geom == self.floor_geom, axis=1) & (contact.dist <= 0.0)
        owners = jnp.asarray(self.foot_of_geom)[contact.geom]  # (contacts, 2): the foot of each geom
        hits = (owners[:, :, None] == jnp.arange(self.feet)) & on_floor[:, None, None]
        return jnp.any(hits, axis=(0, 1)).astype(jnp.float32)

    @property
    def facts(self) -> TaskFacts:
        """No solved bar; rewards lie in [0, 1], so no QD-score offset; positions within the floor."""
        return TaskFacts(solved_threshold=math.inf, fitness_offset=0.0, position_bounds=self.floor)

    @property
    def observation_bounds(self) -> Bounds:
        """Every coordinate unbounded (velocities and orientations, held by no box)."""
        return (-math.inf,) * self.observation_size, (math.inf,) * self.observation_size

    @property
    def action_size(self) -> int:
        """Playground's action size (one per actuator)."""
        return self.inner.action_size

    @property
    def action_bounds(self) -> Bounds:
        """Each actuator's control range ([-1, 1] in every task here), to which MuJoCo clamps it."""
        low, high = np.asarray(self.inner.mj_model.actuator_ctrlrange).T
        return tuple(map(float, low)), tuple(map(float, high))

    @property
    def rollout_extras(self) -> tuple[str, ...]:
        """The torso's x-y position and the feet's contacts."""
        return ("position", "feet")

    def fitness(self, rollout: Rollout) -> Float[Array, " batch"]:
        """The return: the sum of the rewards of the valid steps."""
        return rollout.returns


class PlaygroundConfig(EnvConfig):
    """A walking task of MuJoCo Playground's DM Control Suite, by name, and its episode length.

    1000 steps is the suite's episode (25 s for the walker and humanoid, 20 s
    for the hopper, 10 s for the cheetah at their control steps).
    """

    name: Literal["playground"] = "playground"
    records: ClassVar[tuple[str, ...]] = ("position", "feet")
    extra: ClassVar[Extra | None] = PLAYGROUND
    task: PlaygroundTaskName = "WalkerWalk"
    episode_length: PositiveInt = 1000

    def build(self) -> PlaygroundTask:
        """Playground's task on MJX's JAX implementation; fails here, naming the extra, without it."""
        playground = PLAYGROUND.load(f"the playground task {self.task}")
        inner = playground.registry.load(
            self.task, config_overrides={"impl": "jax", "episode_length": self.episode_length}
        )
        with brax_numerics():
            observation_size = jax.eval_shape(inner.reset, jax.random.key(0)).obs.shape[0]
        model = inner.mj_model
        feet = next(family.feet for family in FAMILIES.values() if self.task in family.tasks)
        bodies = [model.body(name).id for name in feet]
        foot_of_geom = tuple(
            bodies.index(body) if body in bodies else -1 for body in map(int, model.geom_bodyid)
        )
        floor = int(np.flatnonzero(model.geom_type == PLANE)[0])
        centre, half = (
            np.asarray(model.geom_pos[floor, :2], float),
            np.asarray(model.geom_size[floor, :2], float),
        )
        box = (tuple(map(float, centre - half)), tuple(map(float, centre + half)))
        return PlaygroundTask(
            inner=inner,
            inner_state=playground.State,
            episode_length=self.episode_length,
            observation_size=observation_size,
            foot_of_geom=foot_of_geom,
            feet=len(feet),
            torso=model.body("torso").id,
            floor_geom=floor,
            floor=box,
        )
