"""The authors' notebook's bin rule against nearest-centroid binning: same rollouts, then a short run each.

The notebook of the paper's authors (QDax pull request #240, `pgame_occupancy.ipynb`)
gives a state-action pair y the bin ``argmin_c |c|^2 + |y|^2 (c . y)``; the nearest
centroid is ``argmin_c |c|^2 - 2 (c . y)``. The notebook's rule is the nearest centroid
of ``-(|y|^2 / 2) y``: the pair reflected through the origin and shrunk by ``|y|^2 / 2``,
so pairs inside the unit ball crowd into the bins nearest the origin.

On Point-Maze at the authors' settings (`pointmaze-authors-occupancy`, with the
notebook's ``tanh`` on every coordinate by default) this prints, per rule:
- on one generation of random policies (the run's first population, same rollouts
  for both rules): the effective number of bins (exp of the entropy of the pooled
  counts) and the share of bins visited;
- after ``--generations`` of MAP-Elites whose occupancy descriptor bins with that
  rule (same bins, keys and everything else): the coverage of the 1001-centroid
  Dirichlet archive, which the paper reports as 13.8% for occupancy on Point-Maze.
It stays a script: no component option reproduces the notebook's rule.

    python benchmarks/notebook_binning.py [--generations 500] [--squash all] [--seed 0]
"""

from __future__ import annotations

import argparse
import time
from typing import get_args

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float, Int
from occupancy_bins import effective_bins

from qdframe import Experiment
from qdframe.app.sources import load_raw
from qdframe.core.spaces import Simplex
from qdframe.core.types import Descriptors, Keys, Rollout, policy_keys, population_size
from qdframe.descriptors._cube import Squash
from qdframe.descriptors._fixed import AbstractFixedDescriptor
from qdframe.descriptors.occupancy import Occupancy
from qdframe.engine.assembly import draw_population
from qdframe.engine.map_elites import MAPElites, run_compiled


def notebook_bins(
    points: Float[Array, "points dim"], bins: Float[Array, "bins dim"]
) -> Int[Array, " points"]:
    """The notebook's bin of every point, ``argmin_c |c|^2 + |y|^2 (c . y)``, as it writes it."""
    squared_bins = jnp.sum(bins**2, axis=1)[None, :]
    squared_points = jnp.sum(points**2, axis=1, keepdims=True)
    products = jnp.matmul(points, bins.T, precision=jax.lax.Precision.HIGHEST)
    return jnp.argmin(squared_bins + squared_points * products, axis=1)


class NotebookRuleOccupancy(AbstractFixedDescriptor):
    """`Occupancy` (same bins, cube and normalised counts) with the notebook's bin rule."""

    occupancy: Occupancy
    space: Simplex

    def __init__(self, occupancy: Occupancy):
        self.occupancy, self.space = occupancy, occupancy.space

    def bin_indices(self, rollout: Rollout) -> Int[Array, "batch time"]:
        """The notebook's bin of every step's (state, action) pair, valid or not."""
        points = jnp.concatenate([rollout.observations, rollout.actions], axis=-1)
        batch, steps, dim = points.shape
        flat = self.occupancy.to_cube(points.reshape(batch * steps, dim))
        return notebook_bins(flat, self.occupancy.bins).reshape(batch, steps)

    def __call__(self, state: None, rollout: Rollout, *, keys: Keys) -> Descriptors:
        """Occupancy histograms, one row per policy, each summing to 1."""
        counts = jax.vmap(lambda index, weight: jnp.zeros(self.size).at[index].add(weight))(
            self.bin_indices(rollout), rollout.mask.astype(jnp.float32)
        )
        return counts / jnp.sum(counts, axis=1, keepdims=True)


def measure(experiment: Experiment, rule: str, generations: int) -> dict:
    """Bins of the first population's pairs, and coverage after ``generations``, with ``rule``'s binning."""
    assembly = experiment.build()
    euclidean = assembly.algorithm.descriptor
    descriptor = NotebookRuleOccupancy(euclidean) if rule == "notebook" else euclidean
    algorithm = eqx.tree_at(lambda a: a.descriptor, assembly.algorithm, descriptor)
    keys = experiment.keys()
    make_policy = experiment.policy.build(assembly.env)
    population, _ = draw_population(make_policy, keys["population"], experiment.batch_size)
    _, rollout = eqx.filter_jit(algorithm.scorer)(
        population, keys=policy_keys(keys["run"], population_size(population))
    )
    index = np.asarray(eqx.filter_jit(descriptor.bin_indices)(rollout)).reshape(-1)
    counts = np.bincount(index, weights=np.asarray(rollout.mask).reshape(-1), minlength=descriptor.size)
    archive = experiment.archive.build(descriptor, make_policy(keys["population"]), {}, key=keys["archive"])
    state = eqx.filter_jit(MAPElites.init)(algorithm, archive, population, key=keys["run"])
    start = time.perf_counter()
    state, metrics = run_compiled(algorithm, state, generations)
    coverage = float(metrics["coverage"][-1])
    return {
        "effective bins": effective_bins(counts),
        "bins visited": 100 * float(np.mean(counts > 0)),
        "coverage": 100 * coverage,
        "max fitness": float(metrics["max_fitness"][-1]),
        "seconds": time.perf_counter() - start,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--generations", type=int, default=500)
    parser.add_argument("--squash", choices=get_args(Squash), default="all", help="the notebook's: all")
    parser.add_argument("--seed", type=int, default=0)
    arguments = parser.parse_args()
    raw = load_raw("pointmaze-authors-occupancy") | {"seed": arguments.seed, "output_dir": None}
    raw["descriptor"] = raw["descriptor"] | {"squash": arguments.squash}
    experiment = Experiment.model_validate(raw)
    print(
        f"pointmaze-authors-occupancy, squash {arguments.squash}, {experiment.descriptor.bins} bins, "
        f"{experiment.archive.centroids} archive centroids, seed {arguments.seed}, "
        f"{arguments.generations} generations",
        flush=True,
    )
    columns = ("effective bins", "bins visited", "coverage", "max fitness", "s")
    print(f"{'rule':<10} " + " ".join(f"{name:>{max(len(name), 9)}}" for name in columns))
    for rule in ("euclidean", "notebook"):
        result = measure(experiment, rule, arguments.generations)
        print(
            f"{rule:<10} {result['effective bins']:14.1f} {result['bins visited']:11.1f}% "
            f"{result['coverage']:8.1f}% {result['max fitness']:11.2f} {result['seconds']:9.0f}",
            flush=True,
        )


if __name__ == "__main__":
    main()
