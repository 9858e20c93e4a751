"""``qdframe run``: one or more configs or presets, each once or once per seed."""

from __future__ import annotations

import argparse
from pathlib import Path

from ...analysis.summary import write_summary
from ...engine.distributed import is_writer
from ...experiment import Experiment
from ..errors import validating
from ..sources import ConfigError, load_overridden, parse_seeds
from .options import compile_cache_options, distributed_options, quiet_option

NAME = "run"
HELP = "run an experiment from a YAML/JSON file or a preset"


def add_arguments(command: argparse.ArgumentParser) -> None:
    """The configs, their overrides and outputs, the seeds, and how the run starts."""
    command.add_argument("config", nargs="+", help="config files or preset names (see 'qdframe list')")
    command.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="PATH=VALUE",
        help="override a field, e.g. generations=50 or descriptor.bins=256 (repeatable)",
    )
    command.add_argument("--out", default=None, help="output directory (default: runs/<config name>)")
    command.add_argument("--seeds", default=None, help="run each config once per seed, e.g. 0-9 or 0,3,5")
    command.add_argument(
        "--parallel-seeds",
        type=int,
        default=None,
        metavar="N",
        help="seeds side by side in one program (default: what fits)",
    )
    command.add_argument(
        "--resume", action="store_true", help="continue from the newest readable checkpoint in the output"
    )
    command.add_argument(
        "--overwrite", action="store_true", help="replace an output directory that holds another run"
    )
    quiet_option(command)
    compile_cache_options(command)
    distributed_options(command)


def handle(arguments: argparse.Namespace) -> int:
    """Validate each config with its overrides, run it, print a summary.

    One config without ``--seeds`` runs once. Otherwise every config runs once per
    seed (its own seed if ``--seeds`` is not given), seeds side by side as one
    mapped program, and a summary over seeds and configs is written.
    """
    several = len(arguments.config) > 1
    seeds = parse_seeds(arguments.seeds) if arguments.seeds is not None else None
    if arguments.parallel_seeds is not None and arguments.parallel_seeds < 1:
        raise ConfigError(f"--parallel-seeds must be at least 1, got {arguments.parallel_seeds}")
    base = Path(arguments.out) if arguments.out is not None else None
    experiments = {}
    for config, name in zip(arguments.config, run_names(arguments.config), strict=True):
        raw = load_overridden(config, arguments.set)
        if base is not None:
            raw["output_dir"] = str(base / name if several else base)
        raw.setdefault("output_dir", str(Path("runs") / name))
        with validating(config):
            experiments[name] = Experiment.model_validate(raw)
    return _run(experiments, arguments, seeds, base)


def run_names(configs: list[str]) -> list[str]:
    """A distinct name per config, its output folder: the file's stem, or more of its path where stems clash.

    ``a/x.yaml b/x.yaml`` -> ``a-x``, ``b-x``; one config given twice is refused.
    """
    paths = [Path(config).with_suffix("") if Path(config).is_file() else Path(config) for config in configs]
    twice = sorted({config for config in configs if configs.count(config) > 1})
    if twice:
        raise ConfigError(f"{', '.join(twice)} given more than once")
    for depth in range(1, max(len(path.parts) for path in paths) + 1):
        names = ["-".join(path.parts[-depth:]) for path in paths]
        if len(set(names)) == len(names):
            return names
    resolved = [str(Path(config).resolve()) for config in configs]
    raise ConfigError(f"{' and '.join(configs)} are the same file ({resolved[0]})")


def _run(experiments: dict, arguments: argparse.Namespace, seeds: list[int] | None, base: Path | None) -> int:
    """Run validated experiments: one alone, or each once per seed followed by a summary."""
    options = {"progress": not arguments.quiet, "resume": arguments.resume, "overwrite": arguments.overwrite}
    if seeds is None and len(experiments) == 1:
        [experiment] = experiments.values()
        result = experiment.run(**options)
        coverage = float(result.metrics["coverage"][-1])  # NaN for an algorithm without an archive
        shown = f", coverage {100 * coverage:.1f}%" if coverage == coverage else ""
        print(f"best fitness {result.best_fitness:.2f}{shown}")
        solved = result.solved_generation
        print(f"solved at generation {solved}" if solved is not None else "not solved")
        print(f"results in {result.output_dir}")
        return 0
    runs = {}
    for name, experiment in experiments.items():
        chosen = seeds if seeds is not None else [experiment.seed]
        results = experiment.run_seeds(chosen, parallel=arguments.parallel_seeds, **options)
        runs[name] = (chosen, results)
    summary_dir = base if base is not None else Path("runs") / "-vs-".join(experiments)
    if is_writer():
        print(write_summary(summary_dir, runs))
        print(f"results in {summary_dir}")
    return 0
