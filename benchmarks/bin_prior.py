"""How many occupancy bins the final archives use, per method of a finished study: uniform or fitted bins.

For every finished run under the directories (`studies/bin-prior.yaml`'s), the
elites' occupancy histograms are pooled (summed over the filled niches): the
effective number of bins is exp of the pooled histogram's entropy (the number of
equally used bins it equals), beside the share of bins any elite visits at all.
Printed per method and task: the median over seeds, then the per-seed values.

    python benchmarks/bin_prior.py runs/studies/bin-prior
"""

from __future__ import annotations

import argparse
from collections import defaultdict
from pathlib import Path

import numpy as np
from occupancy_bins import effective_bins

from qdframe.analysis.finished_run import load_run
from qdframe.analysis.report import discover


def pooled_use(directory: Path) -> tuple[float, float]:
    """Effective bins and the share of bins visited, over the final archive's elites pooled."""
    archive = load_run(directory).archive
    filled = np.asarray(archive.filled)
    pooled = np.asarray(archive.descriptors)[filled].sum(axis=0)
    return effective_bins(pooled), float(np.mean(pooled > 0))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("directories", nargs="+", type=Path)
    arguments = parser.parse_args()
    found: dict[tuple[str, str], list[tuple[int, float, float]]] = defaultdict(list)
    for run in discover(arguments.directories):
        found[(run.task, run.method)].append((run.seed, *pooled_use(run.path)))
    print(f"{'task':<11} {'method':<24} {'effective bins':>14} {'bins visited':>12}  per seed")
    for (task, method), rows in sorted(found.items()):
        rows.sort()
        effective = np.median([row[1] for row in rows])
        visited = np.median([row[2] for row in rows])
        seeds = " ".join(f"{row[1]:.1f}" for row in rows)
        print(f"{task:<11} {method:<24} {effective:14.1f} {100 * visited:11.1f}%  {seeds}")


if __name__ == "__main__":
    main()
