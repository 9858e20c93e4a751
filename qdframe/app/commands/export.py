"""``qdframe export``: a finished run's archive as a table file, one row per elite."""

from __future__ import annotations

import argparse

from ...analysis.finished_run import load_run
from .options import output_file, output_file_options

NAME = "export"
HELP = "write a finished run's archive as a CSV or Parquet table"
FORMATS = ("csv", "parquet")


def add_arguments(command: argparse.ArgumentParser) -> None:
    """The run, the format, where the file goes, whether genotypes come with it."""
    command.add_argument("directory", metavar="DIR", help="the run's output directory")
    command.add_argument("--format", choices=FORMATS, default="csv", help="the table's format (default: csv)")
    command.add_argument("--genotypes", action="store_true", help="add each genotype's parameters as columns")
    output_file_options(command, "DIR/archive.FORMAT")


def handle(arguments: argparse.Namespace) -> int:
    """Write `FinishedRun.data` to the file; an existing file is refused unless ``--overwrite``."""
    run = load_run(arguments.directory)
    out = output_file(arguments, run.directory / f"archive.{arguments.format}")
    table = run.data(genotypes=arguments.genotypes)
    if arguments.format == "csv":
        table.to_csv(out)
    else:
        table.to_parquet(out)
    print(f"wrote {len(table)} elites, {table.shape[1]} columns, to {out}")
    return 0
