"""``qdframe show``: replay an elite of a finished run and draw its episode."""

from __future__ import annotations

import argparse
from pathlib import Path

from ...analysis.finished_run import load_run, write_elite
from .options import compile_cache_options

NAME = "show"
HELP = "replay an elite of a finished run and draw its episode"


def add_arguments(command: argparse.ArgumentParser) -> None:
    """The run, which of its elites, and where the drawings go."""
    command.add_argument("directory", metavar="DIR", help="the run's output directory")
    command.add_argument(
        "--elite",
        type=elite_choice,
        default="best",
        metavar="best|INDEX",
        help="the elite of highest fitness (default) or the archive cell INDEX",
    )
    command.add_argument(
        "--out", default=None, metavar="DIR", help="where elite-<index>.png/.html go (default: the run's DIR)"
    )
    compile_cache_options(command)


def handle(arguments: argparse.Namespace) -> int:
    """Replay an elite of a finished run, print its fitness and draw its episode.

    See `qdframe.analysis.finished_run`. Where the directory holds no finished run, or
    the archive no such elite, a `FinishedRunError` says so.
    """
    run = load_run(arguments.directory)
    elite = run.replay(arguments.elite)
    written = write_elite(run, elite, run.directory if arguments.out is None else Path(arguments.out))
    best = " (best)" if arguments.elite == "best" else ""
    print(
        f"elite {elite.index}{best}: stored fitness {elite.stored_fitness:.6g}, replayed {elite.fitness:.6g}"
    )
    for path in written:
        print(f"wrote {path}")
    if not written:
        print(f"nothing to draw: {run.experiment.env.name} has no floor plan and is no Brax task")
    return 0


def elite_choice(text: str) -> int | str:
    """``--elite``: ``best`` or an archive cell's index."""
    if text == "best":
        return text
    try:
        return int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expects best or a cell index, got {text!r}") from None
