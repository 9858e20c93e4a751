"""What plain MAP-Elites (iso-line GA, no policy gradients) reaches on Point-Maze per descriptor.

Runs each ``pointmaze-*`` preset for ``--generations`` over ``--seeds`` and
prints, per run, the best fitness, the final coverage and the first generation
whose best fitness reached the solved threshold (-30); then per descriptor the
number of solved seeds, the best fitness (mean and standard error), the mean
final coverage and the median first solved generation. Results go to ``--out/<preset>-seed<k>`` as usual.

    python benchmarks/pointmaze_descriptors.py --generations 5000 --seeds 0 1 2
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from qdframe import Experiment
from qdframe.app.sources import load_raw

PRESETS = ("pointmaze-occupancy", "pointmaze-custom", "pointmaze-snapshots", "pointmaze-random")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--generations", type=int, default=5000)
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument("--presets", nargs="+", default=list(PRESETS))
    parser.add_argument("--out", type=Path, default=Path("runs/pointmaze-descriptors"))
    arguments = parser.parse_args()
    summary: dict[str, list[tuple[int, float, float, int | None, float]]] = {}
    for preset in arguments.presets:
        for seed in arguments.seeds:
            raw = load_raw(preset) | {
                "generations": arguments.generations,
                "seed": seed,
                "log_every": 250,
                "output_dir": str(arguments.out / f"{preset}-seed{seed}"),
            }
            result = Experiment.model_validate(raw).run(progress=False)
            row = (
                seed,
                result.best_fitness,
                float(result.metrics["coverage"][-1]),
                result.solved_generation,
                float(result.metrics["seconds"][-1]),
            )
            summary.setdefault(preset, []).append(row)
            print(
                f"{preset:<22} seed {seed}: best {row[1]:8.2f}  coverage {100 * row[2]:5.1f}%  "
                f"solved at {row[3] if row[3] is not None else '-':>5}  ({row[4]:.0f} s)",
                flush=True,
            )
    print(f"\n{'preset':<22} solved  best (mean +- s.e.)  coverage  first solved (median)")
    for preset, rows in summary.items():
        best = np.array([row[1] for row in rows])
        solved = [row[3] for row in rows if row[3] is not None]
        error = best.std(ddof=1) / np.sqrt(len(best)) if len(best) > 1 else 0.0
        print(
            f"{preset:<22} {len(solved)}/{len(rows)}    {best.mean():8.2f} +- {error:5.2f}    "
            f"{100 * np.mean([row[2] for row in rows]):5.1f}%   "
            f"{int(np.median(solved)) if solved else '-'}"
        )


if __name__ == "__main__":
    main()
