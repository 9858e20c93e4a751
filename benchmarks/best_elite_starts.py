"""Each finished run's best elite scored again from many fresh starts: is a solved run solved from any start?

With ``scorer.random_starts`` an elite's stored fitness is one evaluation from one
drawn start, and a run counts as solved when that single evaluation reached the
task's threshold. This re-scores the best elite of every finished run under the
directories from ``--starts`` starts drawn from the task's start distribution (the
same starts for every run, from ``--seed``), and prints per run the stored fitness,
the mean and worst fitness over the starts and the share of starts from which it
solves; then per method (a run's parent directory) the runs solved as stored and the
runs whose best elite solves from at least half the starts, and from every one.

    python benchmarks/best_elite_starts.py runs/studies/pointmaze-authors [--starts 100] [--seed 0]
"""

from __future__ import annotations

import argparse
from collections import defaultdict
from pathlib import Path

import equinox as eqx
import jax
import numpy as np

from qdframe.analysis.finished_run import load_run
from qdframe.core.types import policy_keys
from qdframe.scorers.rollout import RolloutScorerConfig


def rescore(directory: Path, starts: int, seed: int) -> dict:
    """The stored fitness of the run's best elite and its fitness from each of ``starts`` fresh starts."""
    run = load_run(directory)
    index = run.elite("best")
    archive = run.archive
    elite = jax.tree.map(lambda leaf: leaf[index : index + 1], archive.genotypes)
    scorer = RolloutScorerConfig(random_starts=True, repeats=starts).build(run.env, key=jax.random.key(seed))
    _, rollout = eqx.filter_jit(scorer)(elite, keys=policy_keys(jax.random.key(seed), 1))
    return {
        "stored": float(archive.fitness[index]),
        "fitness": np.asarray(run.env.fitness(rollout)),
        "threshold": float(run.env.facts.solved_threshold),
        "random starts": run.experiment.scorer.random_starts,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("directories", nargs="+", type=Path)
    parser.add_argument("--starts", type=int, default=100)
    parser.add_argument("--seed", type=int, default=0)
    arguments = parser.parse_args()
    runs = sorted(
        path.parent for directory in arguments.directories for path in directory.rglob("archive.npz")
    )
    by_method = defaultdict(list)
    print(f"{'run':<60} {'starts':>6} {'stored':>8} {'mean':>8} {'worst':>8} {'solves':>7}")
    for directory in runs:
        result = rescore(directory, arguments.starts, arguments.seed)
        fitness, threshold = result["fitness"], result["threshold"]
        share = float(np.mean(fitness >= threshold))
        by_method[directory.parent].append((result["stored"] >= threshold, share))
        rule = "random" if result["random starts"] else "fixed"
        print(
            f"{str(directory):<60} {rule:>6} {result['stored']:8.2f} {fitness.mean():8.2f} "
            f"{fitness.min():8.2f} {100 * share:6.0f}%",
            flush=True,
        )
    print(
        f"\n{'method':<50} {'runs':>4} {'solved as stored':>16} {'from half the starts':>20} {'from all':>8}"
    )
    for method, results in by_method.items():
        stored = sum(solved for solved, _ in results)
        half = sum(share >= 0.5 for _, share in results)
        everywhere = sum(share == 1.0 for _, share in results)
        print(f"{str(method):<50} {len(results):>4} {stored:>16} {half:>20} {everywhere:>8}")


if __name__ == "__main__":
    main()
