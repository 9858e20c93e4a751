"""The ``qdframe`` command: ``run`` a config or preset, ``study``, ``report``, ``show`` an elite, ``list``."""

from __future__ import annotations

import argparse
import os
import shlex
import sys
from pathlib import Path

from pydantic import ValidationError

from ..engine.assembly import ComponentBuildError
from ..engine.checkpoint import ResumeError
from ..engine.devices import DeviceCountError, expose_cpu_cores
from ..engine.distributed import DistributedError, initialize, is_writer
from ..engine.memory import OutOfMemoryError
from ..engine.outputs import OutputDirectoryError
from ..engine.reevaluation import REEVALUATIONS
from ..loggers import MissingPackageError
from .sources import ConfigError, apply_override, format_validation_error, load_raw, parse_seeds, preset_names

RUN_ERRORS = (
    ComponentBuildError,
    OutputDirectoryError,
    MissingPackageError,
    DeviceCountError,
    DistributedError,
    OutOfMemoryError,
    ResumeError,
)
"""What a run refuses before it starts, said in one line (exit status 2)."""

COMPILE_CACHE = Path(os.environ.get("QDFRAME_COMPILE_CACHE", Path.home() / ".cache" / "qdframe" / "compiled"))
"""Where ``qdframe run`` keeps compiled programs (``QDFRAME_COMPILE_CACHE`` moves it)."""


def command_run(arguments: argparse.Namespace) -> int:
    """``qdframe run``: validate each config with its overrides, run it, print a summary.

    One config without ``--seeds`` runs once. Otherwise every config runs once per
    seed (its own seed if ``--seeds`` is not given), seeds side by side as one
    mapped program, and a summary over seeds and configs is written.
    """
    from ..experiment import Experiment

    if arguments.compile_cache is not None:
        use_compile_cache(arguments.compile_cache)
    several = len(arguments.config) > 1
    seeds = parse_seeds(arguments.seeds) if arguments.seeds is not None else None
    if arguments.parallel_seeds is not None and arguments.parallel_seeds < 1:
        raise ConfigError(f"--parallel-seeds must be at least 1, got {arguments.parallel_seeds}")
    base = Path(arguments.out) if arguments.out is not None else None
    experiments = {}
    for config, name in zip(arguments.config, run_names(arguments.config), strict=True):
        raw = load_raw(config)
        for assignment in arguments.set:
            apply_override(raw, assignment)
        if base is not None:
            raw["output_dir"] = str(base / name if several else base)
        raw.setdefault("output_dir", str(Path("runs") / name))
        try:
            experiments[name] = Experiment.model_validate(raw)
        except ValidationError as error:
            print(f"{config}: {format_validation_error(error)}", file=sys.stderr)
            return 2
    try:
        return _run(experiments, arguments, seeds, base)
    except RUN_ERRORS as error:
        print(f"error: {error}", file=sys.stderr)
        return 2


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
    from ..analysis.summary import write_summary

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


def use_compile_cache(directory: Path) -> None:
    """Keep XLA's compiled programs in ``directory``, JAX's persistent compilation cache.

    Compiling is most of a short run's time (a Brax task's step compiles for
    minutes on a CPU); with the cache, a rerun of the same program (a resumed
    run, the same preset again) loads it instead. Takes effect only before the
    process's first compile.
    """
    import jax

    jax.config.update("jax_compilation_cache_dir", str(directory))
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.0)


def command_list(arguments: argparse.Namespace) -> int:
    """``qdframe list``: every registered component by protocol, then the presets."""
    from ..core.registry import GROUPS, components

    for group in GROUPS:
        print(f"{group}:")
        for name, config in components(group).items():
            summary = (config.__doc__ or "").strip().splitlines()
            print(f"  {name:<16} {summary[0] if summary else ''}")
    print("presets:")
    for name in preset_names():
        print(f"  {name}")
    return 0


def command_study(arguments: argparse.Namespace) -> int:
    """``qdframe study``: run (a shard of) a study; finished runs are skipped, partial ones resumed."""
    from .study import StudyError, StudySpec, parse_shard, run_study

    if arguments.compile_cache is not None:
        use_compile_cache(arguments.compile_cache)
    part = parse_shard(arguments.shard) if arguments.shard is not None else (0, 1)
    try:
        spec = StudySpec.from_file(arguments.study)
    except ValidationError as error:
        print(f"{arguments.study}: {format_validation_error(error)}", file=sys.stderr)
        return 2
    try:
        groups = run_study(
            spec,
            part=part,
            methods=arguments.method,
            parallel=arguments.parallel_seeds,
            progress=not arguments.quiet,
        )
    except (StudyError, *RUN_ERRORS) as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    runs = sum(len(group.seeds) for group in groups)
    print(f"{runs} runs of study {spec.name} in {spec.output_dir}; tables: qdframe report {spec.output_dir}")
    return 0


def _compile_cache_options(command: argparse.ArgumentParser) -> None:
    cache = command.add_mutually_exclusive_group()
    cache.add_argument(
        "--compile-cache",
        type=Path,
        default=COMPILE_CACHE,
        metavar="DIR",
        help=f"keep compiled programs here for later runs (default: {COMPILE_CACHE})",
    )
    cache.add_argument(
        "--no-compile-cache", dest="compile_cache", action="store_const", const=None, help="compile afresh"
    )


def _distributed_options(command: argparse.ArgumentParser) -> None:
    hosts = command.add_argument_group(
        "several hosts", "one run over several processes, which process 0 writes (docs/scaling.md)"
    )
    hosts.add_argument("--coordinator", metavar="HOST:PORT", help="process 0's address, the same for all")
    hosts.add_argument("--num-processes", type=int, metavar="N", help="how many processes the run has")
    hosts.add_argument("--process-id", type=int, metavar="I", help="this process's index, 0 to N-1")
    hosts.add_argument(
        "--distributed",
        action="store_true",
        help="find the other processes in the cluster's environment (SLURM, Open MPI, TPU pods)",
    )


def join_processes(arguments: argparse.Namespace) -> None:
    """Join the run's other processes if the flags ask for it (`qdframe.engine.distributed.initialize`)."""
    given = [getattr(arguments, name, None) for name in ("coordinator", "num_processes", "process_id")]
    if getattr(arguments, "distributed", False) or any(value is not None for value in given):
        initialize(*given)


def command_report(arguments: argparse.Namespace) -> int:
    """``qdframe report``: tables and figures over the finished runs under the directories.

    See `qdframe.analysis.report`; nothing is rerun. Exits with 2, saying why, where there
    is no run, a run cannot be read, or two runs share method, task and seed.
    """
    from ..analysis.report import ReportError, Study, discover, unfinished, write_report

    command = ["qdframe", "report", *arguments.directories, "--out", arguments.out]
    if arguments.paper:
        command.append("--paper")
    if arguments.versus is not None:
        command += ["--versus", *arguments.versus]
    for pair in arguments.pair:
        command += ["--pair", "=".join(pair)]
    try:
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
    except ReportError as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    print(study.size() + (f"; {len(skipped)} unfinished runs left out" if skipped else ""))
    print(f"report in {written}")
    return 0


def command_reevaluate(arguments: argparse.Namespace) -> int:
    """``qdframe reevaluate``: corrected metrics of every finished MAP-Elites run under the directories.

    See `qdframe.analysis.finished_run.reevaluate_run`; a run that already holds them for the
    same ``--times`` and ``--seed`` is skipped. Exits with 2, saying why, where a run cannot be read.
    """
    from ..analysis.finished_run import FinishedRunError, load_run, reevaluate_run
    from ..analysis.report import ReportError, discover

    if arguments.compile_cache is not None:
        use_compile_cache(arguments.compile_cache)
    try:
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
    except (ReportError, FinishedRunError) as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    return 0


def method_pair(text: str) -> tuple[str, str]:
    """``--pair``: ``METHOD=BASELINE_METHOD``."""
    method, sep, other = text.partition("=")
    if not (sep and method and other):
        raise argparse.ArgumentTypeError(f"expects METHOD=BASELINE_METHOD, got {text!r}")
    return method, other


def elite_choice(text: str) -> int | str:
    """``--elite``: ``best`` or an archive cell's index."""
    if text == "best":
        return text
    try:
        return int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expects best or a cell index, got {text!r}") from None


def command_show(arguments: argparse.Namespace) -> int:
    """``qdframe show``: replay an elite of a finished run, print its fitness and draw its episode.

    See `qdframe.analysis.finished_run`. Exits with 2, saying why, where the directory
    holds no finished run or the archive no such elite.
    """
    from ..analysis.finished_run import FinishedRunError, load_run, write_elite

    if arguments.compile_cache is not None:
        use_compile_cache(arguments.compile_cache)
    try:
        run = load_run(arguments.directory)
        elite = run.replay(arguments.elite)
        written = write_elite(run, elite, run.directory if arguments.out is None else Path(arguments.out))
    except FinishedRunError as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    best = " (best)" if arguments.elite == "best" else ""
    print(
        f"elite {elite.index}{best}: stored fitness {elite.stored_fitness:.6g}, replayed {elite.fitness:.6g}"
    )
    for path in written:
        print(f"wrote {path}")
    if not written:
        print(f"nothing to draw: {run.experiment.env.name} has no floor plan and is no Brax task")
    return 0


def parser() -> argparse.ArgumentParser:
    """The argument parser of the ``qdframe`` command."""
    root = argparse.ArgumentParser(prog="qdframe", description=__doc__)
    sub = root.add_subparsers(dest="command", required=True)
    run = sub.add_parser("run", help="run an experiment from a YAML/JSON file or a preset")
    run.add_argument("config", nargs="+", help="config files or preset names (see 'qdframe list')")
    run.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="PATH=VALUE",
        help="override a field, e.g. generations=50 or descriptor.bins=256 (repeatable)",
    )
    run.add_argument("--out", default=None, help="output directory (default: runs/<config name>)")
    run.add_argument("--seeds", default=None, help="run each config once per seed, e.g. 0-9 or 0,3,5")
    run.add_argument(
        "--parallel-seeds",
        type=int,
        default=None,
        metavar="N",
        help="seeds side by side in one program (default: what fits)",
    )
    run.add_argument(
        "--resume", action="store_true", help="continue from the newest readable checkpoint in the output"
    )
    run.add_argument(
        "--overwrite", action="store_true", help="replace an output directory that holds another run"
    )
    run.add_argument("--quiet", action="store_true", help="no progress bar")
    _compile_cache_options(run)
    _distributed_options(run)
    run.set_defaults(handler=command_run)
    study = sub.add_parser("study", help="run a study's grid of methods, tasks and seeds (resumable)")
    study.add_argument("study", help="the study's YAML file (see studies/)")
    study.add_argument("--shard", default=None, metavar="I/N", help="run only the I-th of N disjoint parts")
    study.add_argument(
        "--method", action="append", default=[], metavar="NAME", help="run only this method (repeatable)"
    )
    study.add_argument(
        "--parallel-seeds",
        type=int,
        default=None,
        metavar="N",
        help="seeds of a method side by side in one program (default: what fits); each records as it ends",
    )
    study.add_argument("--quiet", action="store_true", help="no progress bar")
    _compile_cache_options(study)
    _distributed_options(study)
    study.set_defaults(handler=command_study)
    listing = sub.add_parser("list", help="list registered components and presets")
    listing.set_defaults(handler=command_list)
    report = sub.add_parser("report", help="tables and figures over finished runs, as in the paper")
    report.add_argument(
        "directories", nargs="+", metavar="DIR", help="directories searched (recursively) for runs"
    )
    report.add_argument("--out", default="report", help="where the report goes (default: report)")
    report.add_argument(
        "--paper", action="store_true", help="show the paper's tables 1-3 and the difference beside ours"
    )
    report.add_argument(
        "--versus",
        nargs="+",
        metavar="DIR",
        help="a baseline study's directories: each method beside the baseline's of the same label",
    )
    report.add_argument(
        "--pair",
        action="append",
        type=method_pair,
        default=[],
        metavar="METHOD=BASELINE",
        help="with --versus, also set METHOD beside the baseline's BASELINE (repeatable)",
    )
    report.set_defaults(handler=command_report)
    reevaluation = sub.add_parser(
        "reevaluate", help="score every elite of finished runs many times: corrected metrics of noisy tasks"
    )
    reevaluation.add_argument(
        "directories", nargs="+", metavar="DIR", help="directories searched (recursively) for runs"
    )
    reevaluation.add_argument(
        "--times", type=int, default=REEVALUATIONS, help=f"passes over each archive (default {REEVALUATIONS})"
    )
    reevaluation.add_argument("--seed", type=int, default=0, help="seed of the passes' keys (default 0)")
    _compile_cache_options(reevaluation)
    reevaluation.set_defaults(handler=command_reevaluate)
    show = sub.add_parser("show", help="replay an elite of a finished run and draw its episode")
    show.add_argument("directory", metavar="DIR", help="the run's output directory")
    show.add_argument(
        "--elite",
        type=elite_choice,
        default="best",
        metavar="best|INDEX",
        help="the elite of highest fitness (default) or the archive cell INDEX",
    )
    show.add_argument(
        "--out", default=None, metavar="DIR", help="where elite-<index>.png/.html go (default: the run's DIR)"
    )
    _compile_cache_options(show)
    show.set_defaults(handler=command_show)
    return root


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``qdframe`` command; returns the exit status.

    Every CPU core is shown to JAX as a device, so that seeds run side by side
    are spread over the cores (see `qdframe.engine.devices`); then, if asked, the
    process joins the others of a run over several hosts, before JAX computes.
    """
    expose_cpu_cores()
    arguments = parser().parse_args(argv)
    try:
        join_processes(arguments)
    except DistributedError as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    try:
        return arguments.handler(arguments)
    except ConfigError as error:
        print(f"error: {error}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
