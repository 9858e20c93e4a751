"""``qdframe plot``: draw finished runs' archives as pictures, or several runs' curves on one figure."""

from __future__ import annotations

import argparse
import os
from pathlib import Path

from ...analysis.archive_plots import (
    KINDS,
    Kind,
    PictureError,
    check_fits,
    default_kind,
    plot_run,
    plot_run_curves,
)
from ...analysis.finished_run import FinishedRun, load_run
from .options import ExistingOutputError, output_file_options

NAME = "plot"
HELP = "draw a finished run's archive (heatmap, parallel axes, occupancy bins) or runs' curves"


def add_arguments(command: argparse.ArgumentParser) -> None:
    """The runs, the kind of picture, and where it goes."""
    command.add_argument("directories", nargs="+", metavar="RUN", help="finished runs' output directories")
    command.add_argument(
        "--kind",
        choices=KINDS,
        default=None,
        help="the picture (default: the one that fits each run's archive); curves: all RUNs on one figure",
    )
    output_file_options(command, "RUN/<kind>.png; several runs' curves: curves.png in their common directory")


def handle(arguments: argparse.Namespace) -> int:
    """Draw each run's picture (or all runs' curves), refusing before drawing anything it must not write.

    A kind that does not fit a run or ``--out`` with several pictures to write is a
    `PictureError`; a file already there without ``--overwrite``, an `ExistingOutputError`.
    """
    runs = [load_run(directory) for directory in arguments.directories]
    pictures = _pictures(runs, arguments.kind, None if arguments.out is None else Path(arguments.out))
    existing = [str(path) for _, _, path in pictures if path.exists()]
    if existing and not arguments.overwrite:
        raise ExistingOutputError(f"{', '.join(existing)} exists: pass --overwrite to replace it, or --out")
    for drawn, kind, path in pictures:
        if kind == "curves":
            plot_run_curves(drawn, path)
        else:
            plot_run(drawn[0], kind, path)
        print(f"wrote {path}")
    return 0


def _pictures(
    runs: list[FinishedRun], kind: Kind | None, out: Path | None
) -> list[tuple[list[FinishedRun], Kind, Path]]:
    """What to draw: the runs of each picture, its kind and its file; a `PictureError` for a kind that
    does not fit a run, or ``--out`` for several pictures."""
    if kind == "curves":
        directories = [run.directory for run in runs]
        common = (
            directories[0] if len(runs) == 1 else Path(os.path.commonpath([d.resolve() for d in directories]))
        )
        return [(runs, kind, out or common / "curves.png")]
    if out is not None and len(runs) > 1:
        raise PictureError(f"--out names one file, and {len(runs)} runs each get a picture; give one RUN")
    pictures = []
    for run in runs:
        chosen = kind or default_kind(run)
        check_fits(run, chosen)
        pictures.append(([run], chosen, out or run.directory / f"{chosen}.png"))
    return pictures
