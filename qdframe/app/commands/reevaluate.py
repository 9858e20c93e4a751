"""``qdframe reevaluate``: corrected metrics of noisy tasks, each elite of finished runs scored many times."""

from __future__ import annotations

import argparse
from pathlib import Path

from ...analysis.finished_run import load_run, reevaluate_run
from ...analysis.report import discover
from ...engine.reevaluation import REEVALUATIONS
from .options import compile_cache_options, run_directories

NAME = "reevaluate"
HELP = "score every elite of finished runs many times: corrected metrics of noisy tasks"


def add_arguments(command: argparse.ArgumentParser) -> None:
    """Where the runs are, how many passes over each archive, and their seed."""
    run_directories(command)
    command.add_argument(
        "--times", type=int, default=REEVALUATIONS, help=f"passes over each archive (default {REEVALUATIONS})"
    )
    command.add_argument("--seed", type=int, default=0, help="seed of the passes' keys (default 0)")
    compile_cache_options(command)


def handle(arguments: argparse.Namespace) -> int:
    """Corrected metrics of every finished MAP-Elites run under the directories.

    See `qdframe.analysis.finished_run.reevaluate_run`; a run that already holds them for the
    same ``--times`` and ``--seed`` is skipped. Where a run cannot be read, its error says why.
    """
    runs = [run for run in discover([Path(d) for d in arguments.directories]) if run.keeps_archive]
    for run in runs:
        done = run.corrected  # what discover read of the run's reevaluation.json
        if done is not None and (done["times"], done["seed"]) == (arguments.times, arguments.seed):
            print(f"{run.path}: done before")
            continue
        record = reevaluate_run(load_run(run.path), arguments.times, seed=arguments.seed)
        figures = ", ".join(
            f"{name} {record[name]:.4g}"
            for name in ("qd_score", "coverage", "max_fitness", "descriptor_spread")
        )
        print(f"{run.path}: corrected {figures}")
    return 0
