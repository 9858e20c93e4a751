"""Shared array types and the `Rollout` pytree that every component speaks.

Shapes are named once here so that signatures read like documentation and are
checked at test time by the jaxtyping import hook:

- ``batch``: individuals scored together (times ``repeats`` inside a `Rollout`),
- ``time``: steps of an episode, ``obs`` / ``action``: the task's sizes,
- ``niche``: cells of an archive, ``descriptor``: size of a behaviour descriptor.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import NamedTuple, TypeAlias

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Bool, Float, Int, PRNGKeyArray, PyTree
from jaxtyping import Key as KeyArray

Key: TypeAlias = PRNGKeyArray
"""A JAX random key (typed or raw ``uint32[2]``)."""

Keys: TypeAlias = KeyArray[Array, " batch"]
"""One typed key per policy: its randomness is its own, whichever policies are computed beside it
(on one device or split over several), so results do not depend on how a batch is split."""

Genotypes: TypeAlias = PyTree[Array]
"""A population: any pytree of arrays whose leaves share a leading batch axis."""


def population_size(genotypes: Genotypes) -> int:
    """Policies in ``genotypes``: the leading axis its leaves share."""
    return jax.tree.leaves(genotypes)[0].shape[0]


def policy_keys(key: Key, policies: int) -> Keys:
    """``policies`` keys drawn from ``key``, one per policy, as a `Scorer` and a `Descriptor` take them."""
    return jax.random.split(key, policies)


Fitness: TypeAlias = Float[Array, " batch"]
Descriptors: TypeAlias = Float[Array, "batch descriptor"]
Scalar: TypeAlias = Float[Array, ""]

Bounds: TypeAlias = tuple[tuple[float, ...], tuple[float, ...]]
"""``(low, high)``, one float per coordinate each; ``-inf`` / ``inf`` where a coordinate is unbounded."""


class Rollout(eqx.Module):
    """What a scorer saw while rolling out a batch of policies for one episode.

    Step ``t`` holds the observation the policy acted on, its action, the reward
    and ``done`` flag that followed. ``mask[:, t]`` is True while the episode is
    still running at step ``t`` (the step on which ``done`` fires is valid,
    everything after it is not). ``extras`` holds task quantities recorded
    after each step, such as ``"position"`` (``batch time 2``).

    With ``repeats = K`` every policy was rolled out K times and the batch axis
    is ordered policy-major: rows ``b*K ... b*K + K - 1`` belong to policy ``b``.
    """

    observations: Float[Array, "batch time obs"]
    actions: Float[Array, "batch time action"]
    rewards: Float[Array, "batch time"]
    dones: Bool[Array, "batch time"]
    mask: Bool[Array, "batch time"]
    final_observations: Float[Array, "batch obs"]
    extras: dict[str, Float[Array, "batch time *rest"]]
    repeats: int = eqx.field(static=True, default=1)

    @property
    def policies(self) -> int:
        """Policies rolled out: the batch axis over ``repeats``."""
        return self.final_observations.shape[0] // self.repeats

    @property
    def lengths(self) -> Int[Array, " batch"]:
        """Number of valid steps of each rollout (at least 1)."""
        return jnp.sum(self.mask, axis=1)

    @property
    def returns(self) -> Float[Array, " batch"]:
        """Sum of the rewards of each rollout's valid steps."""
        return jnp.sum(jnp.where(self.mask, self.rewards, 0.0), axis=1)

    def next_observations(self) -> Float[Array, "batch time obs"]:
        """Observation after each step: the next step's, or the final one."""
        return jnp.concatenate([self.observations[:, 1:], self.final_observations[:, None]], axis=1)

    def at_last_valid_step(self, values: Float[Array, "batch time *rest"]) -> Float[Array, "batch *rest"]:  # noqa: F821
        """Pick each rollout's entry of ``values`` at its last valid step."""
        index = self.lengths - 1
        return jnp.take_along_axis(values, index.reshape((-1,) + (1,) * (values.ndim - 1)), axis=1).squeeze(1)

    def per_policy(self, values: Float[Array, "batch *rest"]) -> Float[Array, "policies *rest"]:  # noqa: F821
        """Average per-rollout ``values`` over the ``repeats`` rollouts of each policy."""
        return jnp.mean(values.reshape((-1, self.repeats) + values.shape[1:]), axis=1)


class Measurements(eqx.Module):
    """What a scorer saw of a black-box task: the measures its function returned, one row per evaluation.

    A black-box task has no episode, so its scorer reports these instead of a
    `Rollout`; the ``measures`` descriptor reads them. With ``repeats = K`` rows
    are policy-major, as in a `Rollout`.
    """

    values: Float[Array, "batch measure"]
    repeats: int = eqx.field(static=True, default=1)

    @property
    def policies(self) -> int:
        """Solutions evaluated: the batch axis over ``repeats``."""
        return self.values.shape[0] // self.repeats

    def per_policy(self, values: Float[Array, "batch *rest"]) -> Float[Array, "policies *rest"]:  # noqa: F821
        """Average per-evaluation ``values`` over the ``repeats`` evaluations of each solution."""
        return jnp.mean(values.reshape((-1, self.repeats) + values.shape[1:]), axis=1)


Trace: TypeAlias = Rollout | Measurements
"""What a `Scorer` saw of a batch: an episode's `Rollout`, or a black-box task's `Measurements`."""


class Layout(NamedTuple):
    """A task's floor plan for plots: arena bounds, wall rectangles and goal."""

    bounds: tuple[float, float, float, float]
    """``(x_min, x_max, y_min, y_max)`` of the arena."""
    walls: tuple[tuple[float, float, float, float], ...]
    """Each wall as ``(x_min, x_max, y_min, y_max)``."""
    goal: tuple[float, float] | None = None
    goal_size: float = 0.0


class TaskFacts(NamedTuple):
    """What a benchmark states about a task besides its dynamics; reports, descriptors and plots read it.

    ``solved_threshold`` is the best fitness from which a run counts as solved;
    ``fitness_offset`` is subtracted from each elite's fitness in the QD score, so
    that filled niches count positively; ``position_bounds`` is the box of the
    ``position`` extra (the custom descriptor's), ``None`` for a task that records
    none; ``layout`` is the floor plan for plots, ``None`` for none. ``fitness_max``
    is the best fitness the task allows where it has one (Point-Maze's 0, a
    normalised function's 100), ``None`` where it is open: with the offset as the
    floor, it normalises the CQD score (`qdframe.engine.scores`).
    """

    solved_threshold: float
    fitness_offset: float
    position_bounds: Bounds | None = None
    layout: Layout | None = None
    fitness_max: float | None = None


AddStatus: TypeAlias = Int[Array, " batch"]
"""What an archive did with each candidate: 0 not added, 1 improved a niche, 2 new niche."""

Improvement: TypeAlias = Float[Array, " batch"]
"""How much each candidate beat its niche's elite, as pyribs reports it.

The fitness minus that of the elite its niche held before the batch, or the
fitness itself where the niche was empty; 0 where the fitness or a descriptor
coordinate is not finite (never a contender). As it is measured against the
archive before the batch, a candidate beaten by a sibling of its batch can have
status 0 and a positive improvement; status 1 always comes with a positive one.
"""


class Elites(eqx.Module):
    """Rows of an archive, each an elite's genotype, fitness and descriptor: what `Archive.sample` draws."""

    genotypes: Genotypes
    fitness: Fitness
    descriptors: Descriptors


class Evaluation(eqx.Module):
    """One batch of candidates and how they fared: what emitters and learned descriptors are told.

    ``trace`` is what the batch's evaluation saw: its `Rollout` (policy-major,
    ``trace.repeats`` rows per candidate), or a black-box task's
    `Measurements`; ``descriptors`` are the candidates' descriptors when they
    were inserted, ``status`` what the archive did with each (`AddStatus`) and
    ``improvement`` how much each beat its niche's elite (`Improvement`).

    Components read these fields by name, so fields can be added without breaking them.
    """

    genotypes: Genotypes
    fitness: Fitness
    descriptors: Descriptors
    trace: Trace
    status: AddStatus
    improvement: Improvement

    def slice(self, start: int, size: int) -> Evaluation:
        """Candidates ``start ... start + size - 1``: trace rows ``start*K ... (start+size)*K - 1``.

        Every field has a leading candidate axis (the trace ``K = repeats`` rows
        per candidate), so fields added later are sliced too.
        """

        def rows(node: PyTree) -> PyTree:
            k = node.repeats if isinstance(node, Rollout | Measurements) else 1
            return jax.tree.map(lambda leaf: leaf[start * k : (start + size) * k], node)

        return jax.tree.map(rows, self, is_leaf=lambda node: isinstance(node, Rollout | Measurements))


Metrics: TypeAlias = dict[str, Float[Array, "*generations"]]

MetricRows: TypeAlias = Mapping[str, np.ndarray | list]
"""Metrics back on the host: one sequence per column, all of one length (a row per generation).

``None`` in a list is a value the run does not have (PPO's archive columns); loggers leave it out.
"""
