"""PPO against PGA-MAP-Elites on one transition budget: best fitness and wall time, seed by seed.

For a task (default Point-Maze) it runs, for each seed in turn, the PGA-ME preset
with the custom descriptor for ``--generations`` generations and then the task's
PPO preset on that budget, ``(1 + generations) x batch x episode`` transitions
(the two alternate, so that both see the same machine load), and prints each
run's best fitness and wall time (compiling included), then the mean over seeds.
Runs write to ``--out``.

    python benchmarks/ppo_budget.py --generations 100 --seeds 0 1 2
    python benchmarks/ppo_budget.py --task walker2d --generations 100
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from qdframe import Experiment
from qdframe.cli import load_raw
from qdframe.devices import expose_cpu_cores

PRESETS = {
    "pointmaze": ("pointmaze-pga-custom", "pointmaze-ppo"),
    "walker2d": ("walker2d-custom", "walker2d-ppo"),
    "ant-trap": ("ant-trap-custom", "ant-trap-ppo"),
    "ant-maze": ("ant-maze-custom", "ant-maze-ppo"),
}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--task", choices=sorted(PRESETS), default="pointmaze")
    parser.add_argument("--generations", type=int, default=100)
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument("--out", type=Path, default=Path("runs/ppo-budget"))
    args = parser.parse_args()
    expose_cpu_cores(1)  # one device, as a lone QD seed and PPO's default both use
    results: dict[str, list[tuple[float, float]]] = {name: [] for name in PRESETS[args.task]}
    for seed in args.seeds:
        for name in PRESETS[args.task]:
            raw = load_raw(name) | {"generations": args.generations, "seed": seed}
            raw["output_dir"] = str(args.out / name / f"seed{seed}")
            experiment = Experiment.model_validate(raw)
            start = time.perf_counter()
            result = experiment.run(progress=False, overwrite=True)
            seconds = time.perf_counter() - start
            results[name].append((result.best_fitness, seconds))
            print(f"{name} seed {seed}: best {result.best_fitness:.2f} in {seconds:.0f} s", flush=True)
    threshold = Experiment.model_validate(load_raw(PRESETS[args.task][0])).env.build().solved_threshold
    for name, runs in results.items():
        best = np.array([run[0] for run in runs])
        seconds = np.array([run[1] for run in runs])
        error = best.std(ddof=1) / np.sqrt(best.size) if best.size > 1 else 0.0
        print(
            f"{name}: best {best.mean():.2f} +- {error:.2f} "
            f"(max {best.max():.2f}, solved {int(np.sum(best >= threshold))}/{best.size}), "
            f"{seconds.mean():.0f} s per run"
        )


if __name__ == "__main__":
    main()
