"""Finished runs read back from their directories: discovery, method labels, ``metrics.csv``, and a
`Study` grouping the runs by task and method, each task built once for its threshold and offset."""

from __future__ import annotations

import csv
import json
import math
import re
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, cast

import numpy as np

from ...core.config import AlgorithmConfig, EnvConfig
from ...core.errors import UserError
from ...core.registry import lookup
from ...engine.reevaluation import REEVALUATION_FILE
from ...engine.scores import SCORES_FILE
from ..run_record import RECORD_FILE
from .paper import PAPER_DESCRIPTORS, PAPER_METHODS, PAPER_TASKS

SEED_DIRECTORY = re.compile(r"seed\d+")
"""The name of a seed's directory in a multi-seed run (``runs/X/seed0``)."""


class ReportError(ValueError, UserError):
    """No runs to report on, a run whose files cannot be read, or two runs in the same place."""


@dataclass(frozen=True)
class Run:
    """A finished run as its directory records it: labels, the env section and ``metrics.csv``."""

    path: Path
    method: str
    task: str
    seed: int
    algorithm: str
    descriptor: str | None
    env: dict[str, Any] = field(repr=False)
    metrics: dict[str, np.ndarray] = field(repr=False)
    repeats: int = 1
    """Rollouts per policy (the scorer's ``repeats``): each generation's episodes, in batches."""
    corrected: dict[str, float] | None = field(default=None, repr=False)
    """Its re-evaluated elites' corrected metrics (`REEVALUATION_FILE`), if ``qdframe reevaluate`` ran."""
    scores: dict[str, float | None] | None = field(default=None, repr=False)
    """Its final archive's scores (`SCORES_FILE`: normalised QD score, CQD score), if the run wrote them."""

    @property
    def best_fitness(self) -> float:
        """The last row's ``max_fitness``: the best fitness found in the run."""
        return float(self.metrics["max_fitness"][-1])

    @property
    def budget(self) -> np.ndarray:
        """Each row's transitions so far, in units of ``batch_size x episode_length``.

        As its algorithm counts them (`qdframe.core.config.AlgorithmConfig.budget`).
        """
        return self.kind.budget(self.metrics["generation"], self.repeats)

    @property
    def kind(self) -> type[AlgorithmConfig]:
        """The config class of the run's algorithm: what it produces and how it counts its budget."""
        return cast(type[AlgorithmConfig], lookup("algorithms", self.algorithm))

    @property
    def keeps_archive(self) -> bool:
        """Whether the run ended with an archive of elites (not one trained policy, as PPO's)."""
        return self.kind.keeps_archive

    @property
    def paper_method(self) -> str | None:
        """The paper's method this run is one of: its algorithm's (PPO), or its descriptor's."""
        if not self.keeps_archive:
            return PAPER_METHODS.get(self.algorithm)
        key = PAPER_DESCRIPTORS.get(self.descriptor or "")
        return None if key is None else PAPER_METHODS[key]

    def final(self, column: str) -> float:
        """The last row's value of ``column`` (NaN where the cell is empty, as PPO's QD columns are)."""
        return float(self.metrics[column][-1])


@dataclass(frozen=True)
class Task:
    """What the report needs of a task: its solved threshold and QD-score offset, from the built env."""

    name: str
    solved_threshold: float
    fitness_offset: float

    @property
    def paper_name(self) -> str | None:
        """The paper's name of the task, if it is one of the paper's."""
        return PAPER_TASKS.get(self.name)


def method_label(directory: Path) -> str:
    """A run's method: ``method.txt`` if there is one, else the directory's name.

    A seed's directory (``seed<k>``, as ``qdframe run X --seeds`` writes) takes its
    parent's name, and its parent's ``method.txt`` where it has none of its own.
    """
    directory = directory.resolve()
    seeded = SEED_DIRECTORY.fullmatch(directory.name) is not None
    owner = directory.parent if seeded else directory
    for place in (directory, owner):
        chosen = place / "method.txt"
        if chosen.is_file():
            label = chosen.read_text().strip()
            if not label:
                raise ReportError(f"{chosen} is empty: it should hold the run's method label")
            return label
    return owner.name


def read_metrics(path: Path) -> dict[str, np.ndarray]:
    """``metrics.csv`` as one float array per column; empty cells (PPO's QD columns) are NaN."""
    with path.open(newline="") as handle:
        header, *body = list(csv.reader(handle)) or [[]]
    missing = {"generation", "max_fitness", "seconds"} - set(header)
    if missing:
        raise ReportError(f"{path} lacks the column(s) {', '.join(sorted(missing))}")
    if not body:
        raise ReportError(f"{path} has no rows: the run finished no generation")
    try:
        values = np.array([[float(cell) if cell else np.nan for cell in row] for row in body])
    except ValueError as error:
        raise ReportError(f"{path} is not a table of numbers ({error})") from None
    if values.shape != (len(body), len(header)):
        raise ReportError(f"{path} has rows of other lengths than its header")
    return {name: values[:, i] for i, name in enumerate(header)}


def read_run(directory: Path) -> Run:
    """The run in ``directory`` (which holds ``config.json`` and ``metrics.csv``)."""
    try:
        config = json.loads((directory / "config.json").read_text())
        env, seed = config["env"], int(config["seed"])
        task, algorithm = str(env["name"]), str(config.get("algorithm", {}).get("name", "map-elites"))
    except (ValueError, KeyError, TypeError, AttributeError) as error:
        raise ReportError(f"{directory / 'config.json'} names no env and seed ({error!r})") from None
    return Run(
        path=directory,
        method=method_label(directory),
        task=task,
        seed=seed,
        algorithm=algorithm,
        descriptor=config.get("descriptor", {}).get("name"),
        env=env,
        metrics=read_metrics(directory / "metrics.csv"),
        repeats=int(config.get("scorer", {}).get("repeats", 1)),
        corrected=_corrected(directory / REEVALUATION_FILE),
        scores=_scores(directory / SCORES_FILE),
    )


def _corrected(path: Path) -> dict[str, float] | None:
    """The corrected metrics in ``path``, or ``None`` where the run was not re-evaluated."""
    if not path.is_file():
        return None
    try:
        record = json.loads(path.read_text())
        return {name: float(record[name]) for name in CORRECTED}
    except (ValueError, KeyError, TypeError) as error:
        raise ReportError(
            f"{path} holds no corrected metrics ({error!r}): run qdframe reevaluate again"
        ) from None


def _scores(path: Path) -> dict[str, float | None] | None:
    """The final scores in ``path``, or ``None`` where the run wrote none (older runs)."""
    if not path.is_file():
        return None
    try:
        record = json.loads(path.read_text())
        return {name: None if record[name] is None else float(record[name]) for name in SCORES}
    except (ValueError, KeyError, TypeError) as error:
        raise ReportError(f"{path} holds no scores ({error!r})") from None


SCORES = ("normalised_qd_score", "cqd_score")
"""What a run's `SCORES_FILE` holds (`qdframe.engine.scores.run_scores`)."""


CORRECTED = ("max_fitness", "mean_fitness", "qd_score", "coverage", "descriptor_spread", "times", "seed")
"""What a run's `REEVALUATION_FILE` holds: the corrected archive's metrics, the spread, the passes and
their seed."""


RESULT_FILES = ("archive.npz", "policy.npz", RECORD_FILE)
"""What a run writes once its last generation is done: a MAP-Elites archive, or PPO's policy; a run's
record (`qdframe.analysis.run_record`) holds its elites instead."""


def _run_directories(directories: Sequence[Path]) -> list[Path]:
    """Each directory under ``directories`` (they included) holding ``config.json`` and ``metrics.csv``."""
    found: dict[Path, Path] = {}
    for directory in directories:
        if not directory.is_dir():
            raise ReportError(f"{directory} is not a directory")
        for config in sorted(directory.rglob("config.json")):
            if (config.parent / "metrics.csv").is_file():
                found.setdefault(config.parent.resolve(), config.parent)
    return list(found.values())


def finished(directory: Path) -> bool:
    """Whether the run in ``directory`` has written its results (`RESULT_FILES`) after its last generation."""
    return any((directory / name).is_file() for name in RESULT_FILES)


def unfinished(directories: Sequence[Path]) -> list[Path]:
    """The runs under ``directories`` not finished (running, or killed), which `discover` leaves out."""
    return [directory for directory in _run_directories(directories) if not finished(directory)]


def discover(directories: Sequence[Path]) -> list[Run]:
    """Every finished run under ``directories`` (recursively, each directory included), each read once.

    A run still running (or killed) has no results yet and is left out (`unfinished`
    lists them), so a study can be reported while it runs. Refuses directories
    without finished runs, and two runs of the same method, task and seed, naming both.
    """
    found = [directory for directory in _run_directories(directories) if finished(directory)]
    if not found:
        where = ", ".join(str(directory) for directory in directories)
        raise ReportError(
            f"no finished runs under {where} (a run is a directory holding config.json and metrics.csv, "
            f"finished once it holds {' or '.join(RESULT_FILES)})"
        )
    runs: list[Run] = []
    places: dict[tuple[str, str, int], Path] = {}
    for directory in found:
        run = read_run(directory)
        place = (run.method, run.task, run.seed)
        if place in places:
            raise ReportError(
                f"two runs of method {run.method!r}, task {run.task!r}, seed {run.seed}: "
                f"{places[place]} and {directory} (give one a method.txt with another label)"
            )
        places[place] = directory
        runs.append(run)
    return runs


def paper_method(runs: Sequence[Run]) -> str | None:
    """The paper's method that all ``runs`` (one method's) are runs of, if they agree on one."""
    methods = {run.paper_method for run in runs}
    return methods.pop() if len(methods) == 1 else None


def build_tasks(runs: Sequence[Run]) -> dict[str, Task]:
    """Each task of ``runs``, built once from the first run's env section, in the paper's order."""
    tasks: dict[str, Task] = {}
    for run in runs:
        if run.task in tasks:
            continue
        try:
            # the registry admits only EnvConfig subclasses to the "envs" group
            env = cast(EnvConfig, lookup("envs", run.task).model_validate(run.env)).build()
        except ValueError as error:
            raise ReportError(f"{run.path}: cannot build its task {run.task!r}: {error}") from None
        tasks[run.task] = Task(run.task, float(env.facts.solved_threshold), float(env.facts.fitness_offset))
    paper_order = list(PAPER_TASKS)
    ordered = sorted(tasks, key=lambda name: (paper_order.index(name) if name in paper_order else 99, name))
    return {name: tasks[name] for name in ordered}


@dataclass(frozen=True)
class Study:
    """Runs grouped by task and method; methods in the paper's row order, then by label."""

    runs: tuple[Run, ...]
    tasks: dict[str, Task]
    methods: tuple[str, ...]
    paper_methods: dict[str, str | None]
    """Each method's paper method (`paper_method`), from what its runs ran, not from its label."""

    @classmethod
    def of(cls, runs: Sequence[Run]) -> Study:
        """The study of ``runs``, its tasks built (`build_tasks`)."""
        rows = list(PAPER_METHODS.values())
        labels = {run.method for run in runs}
        mapped = {label: paper_method([run for run in runs if run.method == label]) for label in labels}

        def order(label: str) -> tuple[int, str]:
            paper = mapped[label]
            return (rows.index(paper) if paper is not None else len(rows), label)

        methods = tuple(sorted(labels, key=order))
        ordered = sorted(runs, key=lambda run: (order(run.method), run.task, run.seed))
        return cls(tuple(ordered), build_tasks(runs), methods, {label: mapped[label] for label in methods})

    def runs_of(self, method: str, task: str) -> list[Run]:
        """The runs of ``method`` on ``task``, by seed."""
        return [run for run in self.runs if run.method == method and run.task == task]

    def methods_of(self, task: str) -> list[str]:
        """The methods with runs on ``task``."""
        return [method for method in self.methods if self.runs_of(method, task)]

    def solved(self, run: Run) -> bool:
        """Whether ``run``'s best fitness reached its task's solved threshold."""
        return run.best_fitness >= self.tasks[run.task].solved_threshold

    def solved_corrected(self, run: Run) -> bool | None:
        """Whether ``run``'s corrected best fitness (its elites' mean over re-evaluations) reached the
        threshold; ``None`` for a run not re-evaluated."""
        if run.corrected is None:
            return None
        return run.corrected["max_fitness"] >= self.tasks[run.task].solved_threshold

    def first_solved(self, run: Run) -> float:
        """The first logged generation at which ``run``'s best fitness reached the threshold; NaN if none."""
        reached = np.flatnonzero(run.metrics["max_fitness"] >= self.tasks[run.task].solved_threshold)
        return float(run.metrics["generation"][reached[0]]) if reached.size else math.nan

    def size(self) -> str:
        """How many runs, methods and tasks, in words: ``73 runs of 8 methods on 1 task``."""

        def counted(number: int, noun: str) -> str:
            return f"{number} {noun}" if number == 1 else f"{number} {noun}s"

        return (
            f"{counted(len(self.runs), 'run')} of {counted(len(self.methods), 'method')}"
            f" on {counted(len(self.tasks), 'task')}"
        )
