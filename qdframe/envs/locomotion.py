"""QDax's Brax QD-RL suite: seven locomotion tasks, each with its feet-contact or final-position descriptor.

``*-uni`` tasks (ant, walker2d, halfcheetah, hopper, humanoid) keep Brax's reward and
record each foot's ground contact (the ``foot-contact`` descriptor's proportion);
``*-omni`` tasks (ant, humanoid) drop the forward term of the reward and record the
torso's x-y position, whose final value in [-30, 30]^2 is the ``last-position``
descriptor. They follow QDax 0.5.0's ``qdax.tasks.brax.v2``:

- the spring pipeline by default, any Brax pipeline as an option;
- the QD-score offset is QDax's reward offset per step times the episode length;
- a step records the descriptor of the state its action was taken in, as QDax's
  transitions do (its descriptors read ``state_desc``), so ``foot-contact`` and
  ``last-position`` give QDax's values: the reset state counts, the state after the
  episode's last action does not;
- ``fixed_start`` is QDax's ``FixedInitialStateWrapper``: Brax's initial pose, at rest.

One deliberate difference: QDax names the ant's feet ``$ Body 4, 7, 10, 13`` (the
``brax.v1`` names), which no link of current Brax's ant carries, so its ``ant_uni``
descriptor is empty; here the ant's feet are its four lower legs, the links that
touch the ground (``tests/envs/test_locomotion.py`` checks both).
"""

from __future__ import annotations

import math
from typing import ClassVar, Literal, NamedTuple

import equinox as eqx
import jax.numpy as jnp
from brax.envs import get_environment
from brax.envs.base import PipelineEnv, State
from jaxtyping import Array, Float
from pydantic import PositiveInt

from ..core.config import EnvConfig
from ..core.types import Bounds, Key, TaskFacts
from ._brax_task import AbstractBraxTask, Backend, brax_numerics

OMNI_BOUND = 30.0
"""Half-width of the box of final x-y positions of the omni tasks (QDax's [-30, 30]^2)."""

ANT_FEET = (2, 4, 6, 8)
"""The ant's lower-leg links (Brax leaves them unnamed), after ``aux_1`` to ``aux_4``."""


class Robot(NamedTuple):
    """What the suite reads of one Brax robot: its feet, the metric of its forward reward, and
    whether its observation needs the last action (the humanoid's does)."""

    brax_name: str
    feet: tuple[str | int, ...]
    forward_metric: str
    obs_takes_action: bool = False


ROBOTS = {
    "ant": Robot("ant", ANT_FEET, "reward_forward"),
    "walker2d": Robot("walker2d", ("foot", "foot_left"), "reward_forward"),
    "halfcheetah": Robot("halfcheetah", ("bfoot", "ffoot"), "reward_run"),
    "hopper": Robot("hopper", ("foot",), "reward_forward"),
    "humanoid": Robot("humanoid", ("left_shin", "right_shin"), "reward_linvel", obs_takes_action=True),
}


class LocomotionTask(AbstractBraxTask):
    """A robot of the suite: Brax's dynamics, with the uni or omni reward and the descriptor's extra.

    ``position`` and (uni) ``feet`` after a step are those of the state the step
    started from; the current state's ride in ``info`` as ``now_position`` and
    ``now_feet``. ``reward_offset`` is QDax's per-step offset; the QD score
    subtracts ``-reward_offset * episode_length`` from each elite's fitness.
    """

    inner: PipelineEnv = eqx.field(static=True)
    contact_links: tuple[int, ...] = eqx.field(static=True)
    episode_length: int = eqx.field(static=True)
    omni: bool = eqx.field(static=True)
    robot: Robot = eqx.field(static=True)
    reward_offset: float = eqx.field(static=True)
    fixed_start: bool = eqx.field(static=True)

    @property
    def facts(self) -> TaskFacts:
        """No solved bar (QDax sets none); QDax's QD-score offset; positions in [-30, 30]^2.

        The box is the omni tasks'; a uni task keeps it for a final-position
        descriptor one may choose there (QDax's ``XYPositionWrapper`` on it).
        """
        return TaskFacts(
            solved_threshold=math.inf,
            fitness_offset=-self.reward_offset * self.episode_length,
            position_bounds=((-OMNI_BOUND, -OMNI_BOUND), (OMNI_BOUND, OMNI_BOUND)),
        )

    @property
    def action_bounds(self) -> Bounds:
        """[-1, 1] per actuator, the policy's ``tanh`` range, as QDax's policies act.

        Brax clips each action to its actuator's control range, which is [-1, 1]
        but for the humanoid's [-0.4, 0.4]: its actions beyond are taken at the range's end.
        """
        return (-1.0,) * self.action_size, (1.0,) * self.action_size

    def reset(self, rng: Key) -> State:
        """Brax's reset (Brax's initial pose at rest where ``fixed_start``); the start's extras."""
        state = self._start(rng) if self.fixed_start else super().reset(rng)
        return state.replace(info={**state.info, **self._now(state)})

    def _start(self, rng: Key) -> State:
        """QDax's fixed initial state: Brax's reset with its pose replaced by ``init_q`` and zero velocity."""
        with brax_numerics():
            state = self.inner.reset(rng)
            system = self.inner.sys
            pipeline = self.inner.pipeline_init(system.init_q, jnp.zeros(system.qd_size()))
            parts = (
                (pipeline, jnp.zeros(self.inner.action_size)) if self.robot.obs_takes_action else (pipeline,)
            )
            obs = self.inner._get_obs(*parts)
            return self._observe(state.replace(pipeline_state=pipeline, obs=obs))

    def step(self, state: State, action: Float[Array, " action"]) -> State:
        """Brax's step with the task's reward; the extras of the state ``action`` was taken in."""
        after = super().step(state, action)
        now = self._now(after)
        before = {name.removeprefix("now_"): state.info[name] for name in now}
        return after.replace(info={**after.info, **now, **before})

    def _now(self, state: State) -> dict[str, Array]:
        """The just-observed extras, renamed ``now_*`` so that the next step can record them."""
        return {f"now_{name}": state.info[name] for name in self.rollout_extras}

    def task_reward(self, state: State, position: Float[Array, " 2"]) -> Float[Array, ""]:
        """Brax's reward; without its forward term on an omni task."""
        if self.omni:
            return state.reward - state.metrics[self.robot.forward_metric]
        return state.reward


class LocomotionConfig(EnvConfig):
    """A task of QDax's suite: Brax pipeline, episode length, fixed start.

    ``spring`` and 1000 steps are QDax's ``environments.create`` defaults; QDax's
    examples run 100 (MAP-Elites) or 250 (PGA-ME, DCRL-ME) steps, as the presets do.
    """

    robot: ClassVar[str]
    omni: ClassVar[bool]
    reward_offset: ClassVar[float]
    backend: Backend = "spring"
    episode_length: PositiveInt = 1000
    fixed_start: bool = False

    @classmethod
    def __pydantic_init_subclass__(cls, **kwargs: object) -> None:
        """A task's ``records`` follow from its kind: an omni task records no feet."""
        super().__pydantic_init_subclass__(**kwargs)
        cls.records = ("position",) if cls.omni else ("position", "feet")

    def build(self) -> LocomotionTask:
        """The task on Brax's robot, recording the feet's contacts where it is a uni task."""
        robot = ROBOTS[self.robot]
        inner = get_environment(robot.brax_name, backend=self.backend)
        names = inner.sys.link_names
        feet = (
            ()
            if self.omni
            else tuple(sorted(names.index(f) if isinstance(f, str) else f for f in robot.feet))
        )
        return LocomotionTask(
            inner=inner,
            contact_links=feet,
            episode_length=self.episode_length,
            omni=self.omni,
            robot=robot,
            reward_offset=self.reward_offset,
            fixed_start=self.fixed_start,
        )


class AntUniConfig(LocomotionConfig):
    """``ant_uni``: the ant's four feet's contact proportions; reward offset 3.24."""

    name: Literal["ant-uni"] = "ant-uni"
    robot: ClassVar[str] = "ant"
    omni: ClassVar[bool] = False
    reward_offset: ClassVar[float] = 3.24


class AntOmniConfig(LocomotionConfig):
    """``ant_omni``: the ant's final x-y position, no forward reward; reward offset 3.0."""

    name: Literal["ant-omni"] = "ant-omni"
    robot: ClassVar[str] = "ant"
    omni: ClassVar[bool] = True
    reward_offset: ClassVar[float] = 3.0


class Walker2DUniConfig(LocomotionConfig):
    """``walker2d_uni``: the walker's two feet's contact proportions; reward offset 1.413."""

    name: Literal["walker2d-uni"] = "walker2d-uni"
    robot: ClassVar[str] = "walker2d"
    omni: ClassVar[bool] = False
    reward_offset: ClassVar[float] = 1.413


class HalfCheetahUniConfig(LocomotionConfig):
    """``halfcheetah_uni``: the cheetah's two feet's contact proportions; reward offset 9.231."""

    name: Literal["halfcheetah-uni"] = "halfcheetah-uni"
    robot: ClassVar[str] = "halfcheetah"
    omni: ClassVar[bool] = False
    reward_offset: ClassVar[float] = 9.231


class HopperUniConfig(LocomotionConfig):
    """``hopper_uni``: the hopper's foot's contact proportion; reward offset 0.9."""

    name: Literal["hopper-uni"] = "hopper-uni"
    robot: ClassVar[str] = "hopper"
    omni: ClassVar[bool] = False
    reward_offset: ClassVar[float] = 0.9


class HumanoidUniConfig(LocomotionConfig):
    """``humanoid_uni``: the humanoid's two shins' contact proportions; reward offset 0."""

    name: Literal["humanoid-uni"] = "humanoid-uni"
    robot: ClassVar[str] = "humanoid"
    omni: ClassVar[bool] = False
    reward_offset: ClassVar[float] = 0.0


class HumanoidOmniConfig(LocomotionConfig):
    """``humanoid_omni``: the humanoid's final x-y position, no forward reward; reward offset 0."""

    name: Literal["humanoid-omni"] = "humanoid-omni"
    robot: ClassVar[str] = "humanoid"
    omni: ClassVar[bool] = True
    reward_offset: ClassVar[float] = 0.0
