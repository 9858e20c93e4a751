"""How many of the occupancy descriptor's bins one generation of random policies uses, per squash setting.

For each task (Point-Maze and Walker 2D by default) it rolls out ``--batch``
random initial policies (the task's occupancy preset's MLP, built as an
experiment builds it) for one episode, bins every valid state-action pair into
``--bins`` bins under each ``squash`` setting (same bins, same rollouts), and
prints the effective number of bins used, exp of the entropy of the bin counts
pooled over the generation, and the share of bins with any visit.

    python benchmarks/occupancy_bins.py [--tasks point-maze walker2d] [--episode-length 200]
"""

from __future__ import annotations

import argparse
import time
from typing import get_args

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from qdframe import Experiment
from qdframe.app.sources import load_raw
from qdframe.core.types import policy_keys
from qdframe.descriptors.occupancy import OccupancyConfig, Squash
from qdframe.engine.assembly import draw_population

PRESETS = {"point-maze": "pointmaze-occupancy", "walker2d": "walker2d-occupancy"}


def pooled_counts(task: str, batch: int, bins: int, episode_length: int | None, seed: int) -> dict:
    """Per squash setting, the generation's bin counts over its valid pairs, and the rollout's seconds."""
    raw = load_raw(PRESETS[task]) | {"batch_size": batch, "output_dir": None}
    if episode_length is not None:
        raw["env"] = raw["env"] | {"episode_length": episode_length}
    experiment = Experiment.model_validate(raw)
    env = experiment.env.build()
    names = ("start", "bins", "population", "run")
    keys = dict(zip(names, jax.random.split(jax.random.key(seed), len(names)), strict=True))
    population, _ = draw_population(experiment.policy.build(env), keys["population"], batch)
    scorer = experiment.scorer.build(env, key=keys["start"])
    rollout_keys = policy_keys(keys["run"], batch)
    start = time.perf_counter()
    _, rollout = jax.block_until_ready(eqx.filter_jit(scorer)(population, keys=rollout_keys))
    seconds = time.perf_counter() - start
    counts = {}
    for squash in get_args(Squash):
        config = OccupancyConfig(bins=bins, parts=experiment.descriptor.parts, squash=squash)
        descriptor = config.build(env, key=keys["bins"])
        index = eqx.filter_jit(descriptor.bin_indices)(rollout)
        counts[squash] = np.asarray(
            jnp.zeros(bins).at[index.reshape(-1)].add(rollout.mask.reshape(-1).astype(jnp.float32))
        )
    return {"counts": counts, "pairs": int(rollout.mask.sum()), "seconds": seconds}


def effective_bins(counts: np.ndarray) -> float:
    """exp of the entropy of the normalised counts: the number of equally used bins it equals."""
    share = counts[counts > 0] / counts.sum()
    return float(np.exp(-np.sum(share * np.log(share))))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tasks", nargs="+", choices=list(PRESETS), default=list(PRESETS))
    parser.add_argument("--batch", type=int, default=128)
    parser.add_argument("--bins", type=int, default=501)
    parser.add_argument("--episode-length", type=int, default=None, help="default: the task's")
    parser.add_argument("--seed", type=int, default=0)
    arguments = parser.parse_args()
    results = {}
    for task in arguments.tasks:
        results[task] = pooled_counts(
            task, arguments.batch, arguments.bins, arguments.episode_length, arguments.seed
        )
        print(
            f"{task}: {results[task]['pairs']} valid pairs, rolled out in "
            f"{results[task]['seconds']:.0f} s (compiling included)",
            flush=True,
        )
    print(f"\n{'task':<11} {'squash':<10} {'effective bins':>14} {'bins visited':>13}")
    for task, result in results.items():
        for squash, counts in result["counts"].items():
            visited = 100 * np.mean(counts > 0)
            print(f"{task:<11} {squash:<10} {effective_bins(counts):14.1f} {visited:12.1f}%")


if __name__ == "__main__":
    main()
