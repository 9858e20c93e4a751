"""Which way a study's long runs finish soonest here: one run alone, two side by side, or two as one program.

Runs ``--preset`` for ``--generations`` generations three ways, one way after
the other and nothing else beside them: ``alone`` (one process, one seed, every
core), ``two-processes`` (two processes started together, a seed each, as
``qdframe study --shard 0/2`` and ``--shard 1/2`` would) and ``one-program`` (one
process, two seeds side by side in one program, a core each, as ``qdframe run
--seeds 0-1``). Each run logs every 5 generations; the steady seconds per
generation are read from ``metrics.csv`` between the first and the last row
(compiling excluded); a seed's ``seconds`` are its share of its program's, so a
program's seconds per generation are the shares' sum. Prints each way's wall
time, its programs' seconds per generation, and the seeds it would finish per
hour at ``--budget`` generations.

    python benchmarks/study_schedule.py --preset pointmaze-authors-pga-occupancy
"""

from __future__ import annotations

import argparse
import csv
import subprocess
import sys
import tempfile
import time
from pathlib import Path

QDFRAME = [sys.executable, "-m", "qdframe"]
LOG_EVERY = 5


def steady_seconds(metrics: Path) -> float:
    """Seconds per generation between the first and the last logged row of ``metrics``."""
    with metrics.open() as handle:
        rows = list(csv.DictReader(handle))
    first, last = rows[0], rows[-1]
    generations = float(last["generation"]) - float(first["generation"])
    return (float(last["seconds"]) - float(first["seconds"])) / generations


def launch(preset: str, generations: int, out: Path, seeds: str) -> subprocess.Popen:
    """``qdframe run`` of ``preset`` for ``seeds`` into ``out``, quiet."""
    command = [*QDFRAME, "run", preset, "--seeds", seeds, "--out", str(out), "--overwrite"]
    command += ["--set", f"generations={generations}", "--set", f"log_every={LOG_EVERY}"]
    return subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)


def finish(processes: list[subprocess.Popen]) -> None:
    """Wait for every process; stop with its error output if one failed."""
    for process in processes:
        _, error = process.communicate()
        if process.returncode:
            sys.exit(f"a run failed:\n{error}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--preset", default="pointmaze-authors-pga-occupancy")
    parser.add_argument("--generations", type=int, default=20)
    parser.add_argument("--budget", type=int, default=1000, help="a run's generations, for seeds per hour")
    arguments = parser.parse_args()
    root = Path(tempfile.mkdtemp(prefix="study-schedule-"))
    ways = {
        "alone": [("0", root / "alone")],
        "two-processes": [("0", root / "shard0"), ("1", root / "shard1")],
        "one-program": [("0-1", root / "together")],
    }
    print(f"{arguments.preset}, {arguments.generations} generations per run")
    print(f"{'way':<14} {'wall s':>8} {'program s/gen':>14} {'seeds/hour':>11}")
    for way, runs in ways.items():
        begin = time.perf_counter()
        finish([launch(arguments.preset, arguments.generations, out, seeds) for seeds, out in runs])
        wall = time.perf_counter() - begin
        programs = [[steady_seconds(path) for path in sorted(out.rglob("metrics.csv"))] for _, out in runs]
        per_generation = [sum(shares) for shares in programs]
        seeds = sum(len(shares) for shares in programs)
        # the programs run at once, so the slowest decides when the seeds are done
        per_hour = seeds * 3600 / (max(per_generation) * arguments.budget)
        shown = " ".join(f"{seconds:.3f}" for seconds in per_generation)
        print(f"{way:<14} {wall:>8.1f} {shown:>14} {per_hour:>11.2f}")


if __name__ == "__main__":
    main()
