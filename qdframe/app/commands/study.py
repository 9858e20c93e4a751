"""``qdframe study``: (a shard of) a study's grid of methods, tasks and seeds."""

from __future__ import annotations

import argparse

from ..errors import validating
from ..study import StudySpec, parse_shard, run_study
from .options import compile_cache_options, distributed_options, quiet_option

NAME = "study"
HELP = "run a study's grid of methods, tasks and seeds (resumable)"


def add_arguments(command: argparse.ArgumentParser) -> None:
    """The study's file, which part of its grid runs, and how."""
    command.add_argument("study", help="the study's YAML file (see studies/)")
    command.add_argument("--shard", default=None, metavar="I/N", help="run only the I-th of N disjoint parts")
    command.add_argument(
        "--method", action="append", default=[], metavar="NAME", help="run only this method (repeatable)"
    )
    command.add_argument(
        "--parallel-seeds",
        type=int,
        default=None,
        metavar="N",
        help="seeds of a method side by side in one program (default: what fits); each records as it ends",
    )
    quiet_option(command)
    compile_cache_options(command)
    distributed_options(command)


def handle(arguments: argparse.Namespace) -> int:
    """Run (a shard of) a study; finished runs are skipped, partial ones resumed."""
    part = parse_shard(arguments.shard) if arguments.shard is not None else (0, 1)
    with validating(arguments.study):
        spec = StudySpec.from_file(arguments.study)
    groups = run_study(
        spec,
        part=part,
        methods=arguments.method,
        parallel=arguments.parallel_seeds,
        progress=not arguments.quiet,
    )
    runs = sum(len(group.seeds) for group in groups)
    print(f"{runs} runs of study {spec.name} in {spec.output_dir}; tables: qdframe report {spec.output_dir}")
    return 0
