"""PPO against PGA-MAP-Elites on one transition budget: best fitness and wall time, seed by seed.

For a task (default Point-Maze) it runs, for each seed in turn, the PGA-ME preset
with the custom descriptor for ``--generations`` generations and then the task's
PPO preset on that budget, ``(1 + generations) x batch x episode`` transitions
(the two of a seed back to back, so that both see the same machine load), and
prints each run's best fitness, wall time (compiling included) and the load
average around it, then the mean over seeds and each seed's PPO/PGA-ME ratio.

Each finished run is appended to ``--results`` (committed with the project) and
skipped when the benchmark is started again with the same task and budget, so a
measurement that takes longer than one sitting goes on pair by pair, on this
machine or a fresh one; killing it loses only the run in progress. Runs write
their directories under ``--out``.

    # docs/benchmarks/physics-and-baselines.md has the figures
    python benchmarks/ppo_budget.py --generations 1000 --seeds 0 1 2
    python benchmarks/ppo_budget.py --task walker2d --generations 100
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import time
from pathlib import Path

import numpy as np

from qdframe import Experiment
from qdframe.app.sources import load_raw
from qdframe.engine.devices import expose_cpu_cores

PRESETS = {
    "pointmaze": ("pointmaze-pga-custom", "pointmaze-ppo"),
    "walker2d": ("walker2d-custom", "walker2d-ppo"),
    "ant-trap": ("ant-trap-custom", "ant-trap-ppo"),
    "ant-maze": ("ant-maze-custom", "ant-maze-ppo"),
}


COMMIT = subprocess.run(
    ["git", "describe", "--always", "--dirty"], capture_output=True, text=True, check=False
).stdout.strip()
"""The commit whose code this process runs (read when it starts; a later checkout does not change it)."""


def measure(name: str, seed: int, generations: int, out: Path) -> dict:
    """Run preset ``name`` for ``seed`` on the budget of ``generations`` and return its record."""
    raw = load_raw(name) | {"generations": generations, "seed": seed}
    raw["output_dir"] = str(out / name / f"seed{seed}")
    experiment = Experiment.model_validate(raw)
    load_before = os.getloadavg()[0]
    start = time.perf_counter()
    result = experiment.run(progress=False, overwrite=True)
    seconds = time.perf_counter() - start
    return {
        "preset": name,
        "seed": seed,
        "generations": generations,
        "best": float(result.best_fitness),
        "seconds": seconds,
        "load_before": load_before,
        "load_after": os.getloadavg()[0],
        "finished": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
        "commit": COMMIT,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--task", choices=sorted(PRESETS), default="pointmaze")
    parser.add_argument("--generations", type=int, default=100)
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument("--out", type=Path, default=Path("runs/ppo-budget"))
    parser.add_argument("--results", type=Path, default=Path("docs/results/ppo-budget.jsonl"))
    args = parser.parse_args()
    expose_cpu_cores(1)  # one device, as a lone QD seed and PPO's default both use
    log = args.results
    log.parent.mkdir(parents=True, exist_ok=True)
    records = [json.loads(line) for line in log.read_text().splitlines()] if log.exists() else []
    done = {(r["preset"], r["seed"], r["generations"]): r for r in records}
    for seed in args.seeds:
        for name in PRESETS[args.task]:
            record = done.get((name, seed, args.generations))
            if record is None:
                record = done[name, seed, args.generations] = measure(name, seed, args.generations, args.out)
                with log.open("a") as file:
                    file.write(json.dumps(record) + "\n")
            print(
                f"{name} seed {seed}: best {record['best']:.2f} in {record['seconds']:.0f} s "
                f"(load {record['load_before']:.1f} -> {record['load_after']:.1f}, {record['finished']}, "
                f"commit {record['commit']})",
                flush=True,
            )
    threshold = Experiment.model_validate(load_raw(PRESETS[args.task][0])).env.build().facts.solved_threshold
    qd, ppo = ([done[name, seed, args.generations] for seed in args.seeds] for name in PRESETS[args.task])
    for name, runs in zip(PRESETS[args.task], (qd, ppo), strict=True):
        best = np.array([run["best"] for run in runs])
        seconds = np.array([run["seconds"] for run in runs])
        error = best.std(ddof=1) / np.sqrt(best.size) if best.size > 1 else 0.0
        print(
            f"{name}: best {best.mean():.2f} +- {error:.2f} "
            f"(max {best.max():.2f}, solved {int(np.sum(best >= threshold))}/{best.size}), "
            f"{seconds.mean():.0f} s per run"
        )
    ratios = (f"seed {q['seed']} {p['seconds'] / q['seconds']:.2f}" for q, p in zip(qd, ppo, strict=True))
    print(f"wall time PPO / PGA-ME, seed by seed: {', '.join(ratios)}")


if __name__ == "__main__":
    main()
