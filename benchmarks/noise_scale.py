"""How unreliable one rollout's final position is on Point-Maze, per scale of action noise.

Evolves an archive of last-position elites without noise (`pointmaze-authors-custom`:
random starts, ``--generations``), then rolls every elite out ``--rollouts`` times
with each ``--scales`` of action noise (the scorer's ``action_noise``) and prints,
over the elites:
- ``rms``: the median root-mean-square distance of an elite's final positions from
  their mean, in the arena's units (the arena is [-1, 1]^2);
- ``same niche``: the share of single rollouts whose final position falls in the
  archive niche of the elite's mean final position;
- ``kept``: the share of elites whose mean final position is still in their own niche.
At seed 0, 500 generations, random starts alone (scale 0) spread the final
positions by 0.055 and leave 40% of single rollouts in the mean's niche; scale 0.1
spreads them by 0.19 (a tenth of the arena's side) and leaves 11%: the scale of the
``noisy-pointmaze`` study (`studies/noisy-pointmaze.yaml`).

    python benchmarks/noise_scale.py [--scales 0 0.05 0.1 0.2 0.3 0.5] [--rollouts 32]
"""

from __future__ import annotations

import argparse
import dataclasses

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from qdframe import Experiment
from qdframe.app.sources import load_raw
from qdframe.core.types import policy_keys
from qdframe.engine.map_elites import run_compiled


@eqx.filter_jit
def final_positions(scorer, genotypes, key, rollouts: int):
    """``rollouts x elites x 2``: each elite's final position in each of ``rollouts`` passes."""
    size = jax.tree.leaves(genotypes)[0].shape[0]

    def one_pass(key):
        _, rollout = scorer(genotypes, keys=policy_keys(key, size))
        return rollout.at_last_valid_step(rollout.extras["position"])

    return jax.lax.map(one_pass, jax.random.split(key, rollouts))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scales", type=float, nargs="+", default=[0.0, 0.05, 0.1, 0.2, 0.3, 0.5])
    parser.add_argument("--rollouts", type=int, default=32)
    parser.add_argument("--generations", type=int, default=500)
    parser.add_argument("--seed", type=int, default=0)
    arguments = parser.parse_args()
    raw = load_raw("pointmaze-authors-custom") | {"seed": arguments.seed, "output_dir": None}
    experiment = Experiment.model_validate(raw)
    assembly = experiment.build()
    state, _ = run_compiled(assembly.algorithm, assembly.state, arguments.generations)
    archive = state.archive
    filled = np.asarray(archive.filled)
    elites = jax.tree.map(lambda leaf: leaf[filled], archive.genotypes)
    niches = np.flatnonzero(filled)
    print(
        f"pointmaze-authors-custom, seed {arguments.seed}: {filled.sum()} elites after "
        f"{arguments.generations} generations, {arguments.rollouts} rollouts each"
    )
    print(f"{'noise':>6} {'rms':>7} {'same niche':>11} {'kept':>6}")
    for scale in arguments.scales:
        scorer = dataclasses.replace(assembly.algorithm.scorer, action_noise=scale)
        positions = final_positions(scorer, elites, jax.random.key(arguments.seed + 1), arguments.rollouts)
        positions = np.asarray(positions)
        mean = positions.mean(axis=0)
        rms = np.sqrt(np.mean(np.sum((positions - mean[None]) ** 2, axis=-1), axis=0))
        niche_of = eqx.filter_jit(lambda points: archive.niche_of(points))
        home = np.asarray(niche_of(jnp.asarray(mean)))
        single = np.asarray(niche_of(jnp.asarray(positions.reshape(-1, 2)))).reshape(positions.shape[:2])
        same = float(np.mean(single == home[None]))
        kept = float(np.mean(home == niches))
        print(f"{scale:6.2f} {np.median(rms):7.3f} {100 * same:10.1f}% {100 * kept:5.1f}%", flush=True)


if __name__ == "__main__":
    main()
