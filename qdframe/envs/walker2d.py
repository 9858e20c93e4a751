"""Walker 2D: Brax's planar biped, rewarded for walking forward without falling.

The task is Brax's walker2d as it is; qdframe adds the two feet's per-step
ground contacts (the ``"feet"`` extra, for the ``foot-contact`` descriptor)
and the torso's position.
"""

from __future__ import annotations

from typing import ClassVar, Literal

import equinox as eqx
from brax.envs.base import PipelineEnv
from brax.envs.walker2d import Walker2d
from pydantic import PositiveInt

from ..core.config import EnvConfig
from ..core.types import TaskFacts
from ._brax_task import AbstractBraxTask, Backend

FEET = ("foot", "foot_left")


class Walker2D(AbstractBraxTask):
    """Walker 2D: Brax's observation, reward and done rule; fitness the return.

    ``position`` is the torso's ``(x, y)``; the walker moves in the x-z plane,
    so y stays 0 and only x (the distance walked) varies. Every observation is
    unbounded (`AbstractBraxTask.observation_bounds`): current Brax clips the
    velocities to [-10, 10], but the paper's engine (``brax.v1``) did not, and
    mapping [-10, 10] affinely onto the bins' cube would crowd the usual
    velocities into a few of them (``benchmarks/occupancy_bins.py`` measures it).
    """

    inner: PipelineEnv = eqx.field(static=True)
    contact_links: tuple[int, ...] = eqx.field(static=True)
    episode_length: int = eqx.field(static=True)

    @property
    def facts(self) -> TaskFacts:
        """Solved from 1300 (the paper's bar), the paper's QD-score offset -48.15, positions x in
        [-5, 35] (an episode lasts 8 s) and y in [-1, 1]; no floor plan (it walks along a line)."""
        return TaskFacts(
            solved_threshold=1300.0, fitness_offset=-48.15, position_bounds=((-5.0, -1.0), (35.0, 1.0))
        )


class Walker2DConfig(EnvConfig):
    """Walker 2D: Brax pipeline and episode length (1000 in the paper).

    ``generalized`` by default: ``spring`` is 3.5x faster per PGA generation but
    its walker falls several times more slowly than ``generalized``'s, ``mjx``'s
    and the paper's ``brax.v1`` one, and its elites do not carry over
    (``scripts/walker_pipelines.py``; the tasks page has the figures).
    """

    name: Literal["walker2d"] = "walker2d"
    records: ClassVar[tuple[str, ...]] = ("position", "feet")
    backend: Backend = "generalized"
    episode_length: PositiveInt = 1000

    def build(self) -> Walker2D:
        """The task, recording the contacts of the links Brax names ``foot`` and ``foot_left``."""
        inner = Walker2d(backend=self.backend)
        links = tuple(inner.sys.link_names.index(name) for name in FEET)
        return Walker2D(inner=inner, contact_links=links, episode_length=self.episode_length)
