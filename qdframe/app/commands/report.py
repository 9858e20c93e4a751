"""``qdframe report``: tables and figures over finished runs, as in the paper."""

from __future__ import annotations

import argparse
import shlex
from pathlib import Path

from ...analysis.report import Study, discover, unfinished, write_report
from .options import run_directories

NAME = "report"
HELP = "tables and figures over finished runs, as in the paper"


def add_arguments(command: argparse.ArgumentParser) -> None:
    """Where the runs are and the report goes, and what it sets each method beside."""
    run_directories(command)
    command.add_argument("--out", default="report", help="where the report goes (default: report)")
    command.add_argument(
        "--paper", action="store_true", help="show the paper's tables 1-3 and the difference beside ours"
    )
    command.add_argument(
        "--versus",
        nargs="+",
        metavar="DIR",
        help="a baseline study's directories: each method beside the baseline's of the same label",
    )
    command.add_argument(
        "--pair",
        action="append",
        type=method_pair,
        default=[],
        metavar="METHOD=BASELINE",
        help="with --versus, also set METHOD beside the baseline's BASELINE (repeatable)",
    )


def handle(arguments: argparse.Namespace) -> int:
    """Tables and figures over the finished runs under the directories.

    See `qdframe.analysis.report`; nothing is rerun. Where there is no run, a run cannot
    be read, or two runs share method, task and seed, a `ReportError` says so.
    """
    command = ["qdframe", "report", *arguments.directories, "--out", arguments.out]
    if arguments.paper:
        command.append("--paper")
    if arguments.versus is not None:
        command += ["--versus", *arguments.versus]
    for pair in arguments.pair:
        command += ["--pair", "=".join(pair)]
    directories = [Path(directory) for directory in arguments.directories]
    runs, skipped = discover(directories), unfinished(directories)
    study = Study.of(runs)
    baseline = None
    if arguments.versus is not None:
        baseline = Study.of(discover([Path(directory) for directory in arguments.versus]))
    written = write_report(
        study,
        Path(arguments.out),
        paper=arguments.paper,
        command=shlex.join(command),
        baseline=baseline,
        pairs=arguments.pair,
        skipped=skipped,
    )
    print(study.size() + (f"; {len(skipped)} unfinished runs left out" if skipped else ""))
    print(f"report in {written}")
    return 0


def method_pair(text: str) -> tuple[str, str]:
    """``--pair``: ``METHOD=BASELINE_METHOD``."""
    method, sep, other = text.partition("=")
    if not (sep and method and other):
        raise argparse.ArgumentTypeError(f"expects METHOD=BASELINE_METHOD, got {text!r}")
    return method, other
