"""The scores the field reports of an archive beside qdframe's own metrics: pyribs' normalised QD score
and the CQD score of Kent et al. 2022.

Both read plain arrays (an archive's ``fitness``, ``descriptors`` and ``filled``), so
they score a finished run's archive, a QDax repertoire or any table of elites alike,
and both follow pyribs 0.12 to its numbers (``tests/data/cqd_ribs.npz`` records
pyribs' own). A row counts where it is filled and its fitness (and, for the CQD
score, every descriptor coordinate) is finite: a NaN is never counted, whatever the
mask says. `run_scores` scores a run's final archive at the settings every run uses,
which each run writes as `SCORES_FILE` and the report reads.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Bool, Float

from ..core.errors import UserError
from ..core.protocols import Archive
from ..core.spaces import AbstractSpace, Box
from ..core.types import Key, TaskFacts

SCORES_FILE = "scores.json"
"""Where a run writes its final archive's `run_scores`, in its directory."""

CQD_ITERATIONS, CQD_TARGETS, CQD_PENALTIES = 5, 1000, 5
"""The CQD score of a run: 5 sets of 1000 target points uniform in the descriptor box, 5 penalties
in [0, 1]; the same for every run (the targets drawn from key 0), so that runs compare."""

CQD_MAX_DIMENSIONS = 16
"""The largest descriptor box a run's CQD score is computed on: its targets cover a box of a few
dimensions; on a 501-bin occupancy simplex they would be meaningless (and its distances large)."""


class ScoreInputError(ValueError, UserError):
    """Inputs of a score that do not fit together; the message names which and what would do."""


def counted(
    fitness: Float[Array, " niche"],
    filled: Bool[Array, " niche"],
    descriptors: Float[Array, "niche descriptor"] | None = None,
) -> Bool[Array, " niche"]:
    """The rows a score counts: filled, with a finite fitness and (if given) finite descriptors."""
    valid = filled & jnp.isfinite(fitness)
    if descriptors is None:
        return valid
    return valid & jnp.all(jnp.isfinite(descriptors), axis=1)


def normalised_qd_score(
    fitness: Float[Array, " niche"], filled: Bool[Array, " niche"], offset: float
) -> Float[Array, ""]:
    """The QD score (the sum of ``fitness - offset`` over the counted rows) divided by the number of niches.

    pyribs' ``archive.stats.norm_qd_score``: dividing by the archive's size, not by
    its elites, keeps archives of different sizes comparable, and like the QD score
    it grows with both coverage and quality. 0 for an empty archive.
    """
    total = jnp.sum(jnp.where(counted(fitness, filled), fitness - offset, 0.0))
    return total / fitness.shape[0]


class CQDScore(NamedTuple):
    """A CQD score: its ``mean`` over the iterations (the one to report) and each iteration's ``scores``."""

    mean: Float[Array, ""]
    scores: Float[Array, " iteration"]


def cqd_score(
    fitness: Float[Array, " niche"],
    descriptors: Float[Array, "niche descriptor"],
    filled: Bool[Array, " niche"],
    *,
    target_points: Float[Array, "iteration target descriptor"],
    penalties: int | Float[Array, " penalty"],
    fitness_min: float,
    fitness_max: float,
    distance_max: float,
    distance_ord: float = 2.0,
) -> CQDScore:
    """The Continuous QD score (Kent et al. 2022) of the counted rows, as pyribs 0.12 computes it.

    For each iteration ``i``, the sum over the ``penalties`` ``p`` and the target points
    ``t`` of ``target_points[i]`` of the best ``fitness / (fitness_max - fitness_min) - p *
    |descriptor - t| / distance_max`` over the elites; ``mean`` is the mean over the
    iterations. Unlike coverage, it needs no tessellation: an elite near a target
    scores there, discounted by its distance. ``penalties`` is a count (spread evenly
    over ``[0, 1]``) or the values themselves; ``|.|`` is the ``distance_ord``-norm
    (``numpy.linalg.norm``'s ``ord``: ``1``, ``2``, ``inf``, any ``p >= 1``).

    It follows pyribs, ``ribs.archives.cqd_score``, where pyribs departs from the
    paper's normalisation too: the fitness is divided by ``fitness_max -
    fitness_min`` with ``fitness_min`` not subtracted, which lowers each iteration's
    score by ``targets * penalties * fitness_min / (fitness_max - fitness_min)``
    against ``(fitness - fitness_min) / (fitness_max - fitness_min)`` (they agree
    for ``fitness_min = 0``). It differs from pyribs on an empty archive, where
    pyribs fails on a maximum over no elites: each target's best is then ``-inf``, as
    an empty archive's ``max_fitness`` is, and so is the score. The number of
    iterations is ``target_points``' first axis (pyribs takes it again, as
    ``iterations``); pass the target points of a pyribs call to get its score.
    """
    penalties = _penalties(penalties)
    if target_points.ndim != 3 or target_points.shape[2] != descriptors.shape[1]:
        raise ScoreInputError(
            f"target_points has shape {target_points.shape}; expected (iterations, targets, "
            f"{descriptors.shape[1]}): one set of target points per iteration, in the descriptors' space"
        )
    if not fitness_max > fitness_min:
        raise ScoreInputError(f"fitness_max ({fitness_max}) must exceed fitness_min ({fitness_min})")
    if not distance_max > 0.0:
        raise ScoreInputError(f"distance_max ({distance_max}) must be positive: the largest distance")
    if not distance_ord >= 1.0:
        raise ScoreInputError(f"distance_ord {distance_ord} is no norm's order; use 1, 2, inf or any p >= 1")
    use = counted(fitness, filled, descriptors)
    normalised_fitness = fitness / (fitness_max - fitness_min)

    def iteration_score(targets: Float[Array, "target descriptor"]) -> Float[Array, ""]:
        offsets = descriptors[:, None, :] - targets[None, :, :]
        distances = jnp.linalg.norm(offsets, ord=distance_ord, axis=2) / distance_max

        def penalised(penalty: Float[Array, ""]) -> Float[Array, ""]:
            values = jnp.where(use[:, None], normalised_fitness[:, None] - penalty * distances, -jnp.inf)
            return jnp.sum(jnp.max(values, axis=0))

        return jnp.sum(jax.lax.map(penalised, penalties))

    scores = jax.lax.map(iteration_score, jnp.asarray(target_points, fitness.dtype))
    return CQDScore(jnp.mean(scores), scores)


def _penalties(penalties: int | Float[Array, " penalty"]) -> Float[Array, " penalty"]:
    """The penalty values: ``penalties`` of them evenly over ``[0, 1]`` for a count, else the given ones."""
    if isinstance(penalties, int):
        return jnp.linspace(0.0, 1.0, penalties)
    if jnp.ndim(penalties) != 1:
        raise ScoreInputError(f"penalties has shape {jnp.shape(penalties)}; give a count or a 1-d array")
    return jnp.asarray(penalties)


def run_scores(
    archive: Archive, space: AbstractSpace, facts: TaskFacts, *, key: Key
) -> dict[str, float | None]:
    """A run's final scores: the normalised QD score, and the CQD score where it is defined.

    The CQD score needs a bounded fitness (the task's offset as its floor, its
    ``fitness_max`` as its ceiling) and a descriptor box of at most
    `CQD_MAX_DIMENSIONS` coordinates; ``None`` otherwise. Its distances are
    divided by the box's diagonal; its targets are drawn from ``key``.
    """
    # On the host's default device: a seed-sharded archive's arrays span devices, and eager
    # reductions over them would wait on cross-device collectives after the run.
    fitness, descriptors, filled = (
        jnp.asarray(np.asarray(leaf)) for leaf in (archive.fitness, archive.descriptors, archive.filled)
    )
    scores: dict[str, float | None] = {
        "normalised_qd_score": float(normalised_qd_score(fitness, filled, facts.fitness_offset)),
        "cqd_score": None,
    }
    if facts.fitness_max is None or not isinstance(space, Box) or space.size > CQD_MAX_DIMENSIONS:
        return scores
    low, high = jnp.asarray(np.asarray(space.lower)), jnp.asarray(np.asarray(space.upper))
    targets = jax.random.uniform(
        key, (CQD_ITERATIONS, CQD_TARGETS, space.size), minval=low, maxval=high, dtype=fitness.dtype
    )
    diagonal = float(jnp.linalg.norm(high - low))
    if not (math.isfinite(diagonal) and diagonal > 0.0):
        return scores
    cqd = cqd_score(
        fitness,
        descriptors,
        filled,
        target_points=targets,
        penalties=CQD_PENALTIES,
        fitness_min=facts.fitness_offset,
        fitness_max=facts.fitness_max,
        distance_max=diagonal,
    )
    scores["cqd_score"] = float(cqd.mean)
    return scores
