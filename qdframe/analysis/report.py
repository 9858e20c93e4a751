"""Reports over finished runs: the paper's tables, significance tests and figures, nothing rerun.

`discover` finds every run under some directories (a directory holding
``config.json`` and ``metrics.csv``) and labels it with its method; a `Study`
groups the runs by task and method; `write_report` writes the paper's tables 1, 2
and 3, pairwise Mann-Whitney U tests of the runs' best fitness, the paper's
figures 9 and 10 and best fitness over the budget, as ``report.md``, CSV and LaTeX
tables and PNG figures. Everything comes from the files the runs wrote; only the
tasks are built (once each) for their solved threshold and QD-score offset.
With ``paper=True`` each table also shows the paper's numbers (shipped in
``qdframe/data/paper_tables.json``) and the difference.
"""

from __future__ import annotations

import csv
import json
import math
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any, cast

import numpy as np
from scipy.stats import mannwhitneyu

from ..engine.plots import SIGNIFICANCE_LEVELS, plot_best_over_seeds, plot_p_values, plot_scaled_best

Cell = float | int | str | None
"""A table cell: a number, text (``""`` where there is nothing to compare), or ``None`` for n/a."""

PAPER_TABLES = resources.files("qdframe") / "data" / "paper_tables.json"
"""The paper's tables 1, 2 and 3, keyed by the paper's method and task names."""

PAPER_TASKS = {
    "walker2d": "Walker 2D",
    "point-maze": "Point-Maze",
    "ant-trap": "Ant-Trap",
    "ant-maze": "Ant-Maze",
}
"""qdframe's env names of the paper's tasks, in the paper's column order."""

PAPER_METHODS = {
    "occupancy": "CVT-ME, Occupancy",
    "custom": "ME, Custom",
    "snapshots": "CVT-ME, Snapshots",
    "aurora": "Aurora",
    "random": "ME, Random",
    "ppo": "PPO",
}
"""The paper's methods by qdframe's descriptor (PPO by its algorithm), in the paper's row order."""

PAPER_DESCRIPTORS = {
    "occupancy": "occupancy",
    "last-position": "custom",
    "foot-contact": "custom",
    "snapshots": "snapshots",
    "autoencoder": "aurora",
    "random": "random",
}
"""The `PAPER_METHODS` key of each descriptor the paper compares (custom: its task's own descriptor)."""

KEY_FIGURES = ("top score", "s/gen", "QD score", "mean score", "coverage (%)")
"""The columns of the paper's table 3."""

SEED_DIRECTORY = re.compile(r"seed\d+")
"""The name of a seed's directory in a multi-seed run (``runs/X/seed0``)."""

BUDGET_AXIS = "transitions / (batch x episode)"
"""The x axis of best fitness over the budget: a QD generation's transitions are one unit."""


class ReportError(ValueError):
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

    @property
    def best_fitness(self) -> float:
        """The last row's ``max_fitness``: the best fitness found in the run."""
        return float(self.metrics["max_fitness"][-1])

    @property
    def budget(self) -> np.ndarray:
        """Each row's transitions so far, in units of ``batch_size x episode_length``.

        A QD row of generation ``g`` has seen the initial population and ``g``
        generations, ``g + 1`` units; PPO's ``generation`` already counts them.
        """
        generation = self.metrics["generation"]
        return generation if self.algorithm == "ppo" else generation + 1

    @property
    def paper_method(self) -> str | None:
        """The paper's method this run is one of: PPO, or the paper's method of its descriptor."""
        if self.algorithm == "ppo":
            return PAPER_METHODS["ppo"]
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


@dataclass(frozen=True)
class Table:
    """A table for ``report.md``, ``tables/<name>.csv`` and ``tables/<name>.tex``.

    Cells keep full precision (the CSV file); ``formats`` gives the format of a
    column's numbers in Markdown and LaTeX (where not given ``.2f``, and ``+.2f``
    for a ``(diff)`` column); ``note`` says in ``report.md`` what the numbers are.
    """

    name: str
    title: str
    columns: tuple[str, ...]
    rows: tuple[tuple[Cell, ...], ...]
    formats: Mapping[str, str] = field(default_factory=dict)
    note: str = ""

    def texts(self) -> list[list[str]]:
        """The cells as Markdown and LaTeX show them: formatted numbers, ``n/a`` for none."""
        return [
            [self._text(cell, column) for cell, column in zip(row, self.columns, strict=True)]
            for row in self.rows
        ]

    def _text(self, cell: Cell, column: str) -> str:
        if isinstance(cell, str):
            return cell
        if cell is None or (isinstance(cell, float) and math.isnan(cell)):
            return "n/a"
        if isinstance(cell, int):
            return str(cell)
        return format(cell, self.formats.get(column, "+.2f" if column.endswith("(diff)") else ".2f"))

    def numeric(self, column: int) -> bool:
        """Whether a column holds numbers (right-aligned)."""
        return any(isinstance(row[column], int | float) for row in self.rows)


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
        descriptor=None if algorithm == "ppo" else config.get("descriptor", {}).get("name"),
        env=env,
        metrics=read_metrics(directory / "metrics.csv"),
    )


RESULT_FILES = ("archive.npz", "policy.npz")
"""What a run writes once its last generation is done: a MAP-Elites archive, or PPO's policy."""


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


def load_paper_tables() -> dict[str, Any]:
    """The paper's tables 1 (``solved``), 2 (``best``) and 3 (``key_figures``), as shipped."""
    return json.loads(PAPER_TABLES.read_text())


def build_tasks(runs: Sequence[Run]) -> dict[str, Task]:
    """Each task of ``runs``, built once from the first run's env section, in the paper's order."""
    from ..core.config import EnvConfig
    from ..core.registry import lookup

    tasks: dict[str, Task] = {}
    for run in runs:
        if run.task in tasks:
            continue
        try:
            # the registry admits only EnvConfig subclasses to the "envs" group
            env = cast(EnvConfig, lookup("envs", run.task).model_validate(run.env)).build()
        except ValueError as error:
            raise ReportError(f"{run.path}: cannot build its task {run.task!r}: {error}") from None
        tasks[run.task] = Task(run.task, float(env.solved_threshold), float(env.fitness_offset))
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


def _minus(ours: Cell, theirs: Cell) -> Cell:
    """``ours - theirs`` where both are numbers (n/a otherwise)."""
    if isinstance(ours, int | float) and isinstance(theirs, int | float):
        return float(ours) - float(theirs)
    return None


def _per_task_columns(study: Study, paper: Mapping[str, Any] | None, difference: str) -> tuple[str, ...]:
    """``method`` and a column per task, with ``(paper)`` and ``(<difference>)`` after each paper task."""
    columns = ["method"]
    for name, task in study.tasks.items():
        columns.append(name)
        if paper is not None and task.paper_name is not None:
            columns += [f"{name} (paper)", f"{name} ({difference})"]
    return tuple(columns)


def _paper_entry(table: Mapping[str, Any], mapped: str | None, task: Task) -> Any:
    """The paper's entry for its method ``mapped`` on ``task`` in a table by method, then task; or ``""``."""
    return "" if mapped is None else table[mapped][task.paper_name]


def solved_table(study: Study, paper: Mapping[str, Any] | None = None) -> Table:
    """Table 1: per method and task, ``k/N``: ``k`` of the ``N`` runs reached the solved threshold.

    Beside the paper, the difference is the share of runs solved minus the
    paper's (10 runs each), in percentage points.
    """
    rows = []
    for method in study.methods:
        row: list[Cell] = [method]
        for name, task in study.tasks.items():
            runs = study.runs_of(method, name)
            solved = sum(study.solved(run) for run in runs)
            row.append(f"{solved}/{len(runs)}" if runs else "")
            if paper is None or task.paper_name is None:
                continue
            theirs = _paper_entry(paper["solved"], study.paper_methods[method], task)
            if theirs == "" or not runs:
                row += [f"{theirs}/{paper['runs']}" if theirs != "" else "", ""]
            else:
                row += [f"{theirs}/{paper['runs']}", 100 * (solved / len(runs) - theirs / paper["runs"])]
        rows.append(tuple(row))
    columns = _per_task_columns(study, paper, "diff, pp")
    return Table(
        "solved",
        "Table 1: runs solved (best fitness at least the task's solved threshold)",
        columns,
        tuple(rows),
        {column: "+.0f" for column in columns if column.endswith("(diff, pp)")},
        "A run is solved when its best fitness (the last row's `max_fitness`) reaches the task's "
        "solved threshold. Beside the paper, the difference is in the share of runs solved, in "
        "percentage points.",
    )


def best_table(study: Study, paper: Mapping[str, Any] | None = None) -> Table:
    """Table 2: per method and task, the best fitness of all its runs."""
    rows = []
    for method in study.methods:
        row: list[Cell] = [method]
        for name, task in study.tasks.items():
            runs = study.runs_of(method, name)
            best: Cell = max(run.best_fitness for run in runs) if runs else ""
            row.append(best)
            if paper is not None and task.paper_name is not None:
                theirs = _paper_entry(paper["best"], study.paper_methods[method], task)
                row += [theirs, _minus(best, theirs) if theirs != "" else ""]
        rows.append(tuple(row))
    return Table(
        "best",
        "Table 2: best fitness over all runs",
        _per_task_columns(study, paper, "diff"),
        tuple(rows),
        note="The best of the runs' best fitness (the last row's `max_fitness`).",
    )


def key_figures(runs: Sequence[Run]) -> list[float]:
    """Table 3's figures, means over ``runs`` at their end: top score, s/gen, QD score, mean score, coverage.

    The top score is the final ``max_fitness``, s/gen the final ``seconds`` over the
    final ``generation``, coverage in per cent. NaN where a run has no value (PPO's
    empty QD columns).
    """

    def per_generation(run: Run) -> float:
        generation = run.final("generation")
        return run.final("seconds") / generation if generation > 0 else math.nan

    return [
        float(np.mean(values))
        for values in (
            [run.best_fitness for run in runs],
            [per_generation(run) for run in runs],
            [run.final("qd_score") for run in runs],
            [run.final("mean_fitness") for run in runs],
            [100 * run.final("coverage") for run in runs],
        )
    ]


def key_figures_table(study: Study, paper: Mapping[str, Any] | None = None) -> Table:
    """Table 3: per task and method, the runs' `key_figures`; beside the paper, its method's too."""
    columns = ["task", "method", "runs"]
    if paper is not None:
        columns.append("paper method")
    for figure in KEY_FIGURES:
        columns += [figure] if paper is None else [figure, f"{figure} (paper)", f"{figure} (diff)"]
    rows = []
    for name, task in study.tasks.items():
        for method in study.methods_of(name):
            runs = study.runs_of(method, name)
            ours = key_figures(runs)
            row: list[Cell] = [name, method, len(runs)]
            if paper is None:
                rows.append((*row, *ours))
                continue
            mapped = study.paper_methods[method] if task.paper_name is not None else None
            row.append(mapped or "")
            theirs = None if mapped is None else paper["key_figures"][task.paper_name][mapped]
            for i, value in enumerate(ours):
                row += [value, "", ""] if theirs is None else [value, theirs[i], _minus(value, theirs[i])]
            rows.append(tuple(row))
    return Table(
        "key_figures",
        "Table 3: key figures at the end of the runs, means over runs",
        tuple(columns),
        tuple(rows),
        note="Means over runs of the last row: top score `max_fitness`, s/gen `seconds` / `generation`, "
        "QD score `qd_score`, mean score `mean_fitness`, coverage 100 x `coverage`; n/a where the runs "
        "have no value (PPO has no archive).",
    )


def _stars(p: float) -> str:
    """``***``, ``**``, ``*`` below the `SIGNIFICANCE_LEVELS`, ``""`` above them."""
    return "*" * sum(p < level for level in SIGNIFICANCE_LEVELS)


def mann_whitney(study: Study) -> dict[str, list[tuple[str, str, float, float]]]:
    """Per task, every pair of its methods: ``(a, b, U, p)`` of the two-sided Mann-Whitney U test.

    The samples are the runs' best fitness; ``U`` is the statistic of ``a``'s
    sample (scipy's ``mannwhitneyu``).
    """
    tests: dict[str, list[tuple[str, str, float, float]]] = {}
    for name in study.tasks:
        methods = study.methods_of(name)
        best = {method: [run.best_fitness for run in study.runs_of(method, name)] for method in methods}
        tests[name] = []
        for i, first in enumerate(methods):
            for second in methods[i + 1 :]:
                result = mannwhitneyu(best[first], best[second], alternative="two-sided")
                tests[name].append((first, second, float(result.statistic), float(result.pvalue)))
    return tests


def mann_whitney_table(study: Study) -> Table:
    """The pairwise tests of `mann_whitney` with the sample sizes and significance stars."""
    rows = tuple(
        (
            name,
            first,
            second,
            len(study.runs_of(first, name)),
            len(study.runs_of(second, name)),
            u,
            p,
            _stars(p),
        )
        for name, pairs in mann_whitney(study).items()
        for first, second, u, p in pairs
    )
    return Table(
        "mann_whitney",
        "Mann-Whitney U tests of the runs' best fitness (two-sided)",
        ("task", "method a", "method b", "runs a", "runs b", "U", "p", "significance"),
        rows,
        {"U": ".1f", "p": ".3g"},
        "Two-sided tests of the runs' best fitness between every two methods of a task; U is method "
        "a's statistic; * p < 0.05, ** p < 0.01, *** p < 0.001.",
    )


def tasks_table(study: Study) -> Table:
    """The tasks read: the paper's name, solved threshold, QD-score offset, methods and runs."""
    rows = tuple(
        (
            name,
            task.paper_name or "",
            task.solved_threshold,
            task.fitness_offset,
            len(study.methods_of(name)),
            sum(run.task == name for run in study.runs),
        )
        for name, task in study.tasks.items()
    )
    return Table(
        "tasks",
        "Tasks",
        ("task", "paper task", "solved threshold", "QD-score offset", "methods", "runs"),
        rows,
        {"solved threshold": "g", "QD-score offset": "g"},
        "Each task as its env reports it (built once from the first run's env section); the QD score "
        "counts each elite's fitness minus the offset.",
    )


def runs_table(study: Study) -> Table:
    """Every run read: labels, seed, algorithm, last row, best fitness, whether solved, directory."""
    rows = tuple(
        (
            run.method,
            run.task,
            run.seed,
            run.algorithm,
            run.final("generation"),
            run.best_fitness,
            "yes" if study.solved(run) else "no",
            study.first_solved(run),
            100 * run.final("coverage"),
            str(run.path),
        )
        for run in study.runs
    )
    return Table(
        "runs",
        "Runs read",
        (
            "method",
            "task",
            "seed",
            "algorithm",
            "generation",
            "best fitness",
            "solved",
            "first solved",
            "coverage (%)",
            "directory",
        ),
        rows,
        {"generation": "g", "first solved": "g", "coverage (%)": ".1f"},
        "Every run read, its method label and the last row of its `metrics.csv`; first solved is the "
        "first logged generation whose best fitness reached the threshold (n/a: never).",
    )


def _median(values: Sequence[float]) -> float:
    """The median of the values that are not NaN; NaN if there are none."""
    present = [value for value in values if not math.isnan(value)]
    return float(np.median(present)) if present else math.nan


def versus_table(study: Study, baseline: Study, pairs: Sequence[tuple[str, str]]) -> Table:
    """Each ``(method, baseline method)`` pair on every task both ran, side by side.

    Per side: runs solved, the median of the runs' best fitness, mean final
    coverage and the median first solved generation of the solved runs; then the
    two-sided Mann-Whitney U test of the two sides' best fitness (U is the
    method's statistic).
    """
    rows = []
    for name in study.tasks:
        for method, other in pairs:
            ours, theirs = study.runs_of(method, name), baseline.runs_of(other, name)
            if not ours or not theirs:
                continue
            sides = []
            for runs, of in ((ours, study), (theirs, baseline)):
                sides.append(
                    (
                        f"{sum(of.solved(run) for run in runs)}/{len(runs)}",
                        _median([run.best_fitness for run in runs]),
                        float(np.mean([100 * run.final("coverage") for run in runs])),
                        _median([of.first_solved(run) for run in runs]),
                    )
                )
            test = mannwhitneyu(
                [run.best_fitness for run in ours],
                [run.best_fitness for run in theirs],
                alternative="two-sided",
            )
            interleaved = [cell for both in zip(*sides, strict=True) for cell in both]
            p = float(test.pvalue)
            rows.append((name, method, other, *interleaved, float(test.statistic), p, _stars(p)))
    figures = ("solved", "median best", "coverage (%)", "first solved")
    return Table(
        "versus",
        "Beside the baseline study, method by method",
        (
            "task",
            "method",
            "baseline method",
            *(f"{f}{side}" for f in figures for side in ("", " (baseline)")),
        )
        + ("U", "p", "significance"),
        tuple(rows),
        {"U": ".1f", "p": ".3g", "first solved": "g", "first solved (baseline)": "g"},
        "Each method beside a method of the baseline study on the same task: runs solved, median best "
        "fitness, mean coverage at the end, median first solved generation of the solved runs (n/a: none "
        "solved), and the two-sided Mann-Whitney U test of the two samples of best fitness (U is the "
        "method's); * p < 0.05, ** p < 0.01, *** p < 0.001.",
    )


def markdown(table: Table) -> str:
    """``table`` as a Markdown table, numbers right-aligned."""

    def line(cells: Sequence[str]) -> str:
        return "| " + " | ".join(cell.replace("|", "\\|") for cell in cells) + " |"

    rule = ["---:" if table.numeric(i) else "---" for i in range(len(table.columns))]
    return "\n".join([line(table.columns), "| " + " | ".join(rule) + " |", *map(line, table.texts())])


LATEX_SPECIAL = re.compile(r"[\\&%$#_{}~^]")
LATEX_ESCAPES = {"\\": r"\textbackslash{}", "~": r"\textasciitilde{}", "^": r"\textasciicircum{}"}


def _latex_text(text: str) -> str:
    return LATEX_SPECIAL.sub(lambda match: LATEX_ESCAPES.get(match[0], "\\" + match[0]), text)


def latex(table: Table) -> str:
    """``table`` as a LaTeX ``tabular`` in booktabs style (``\\usepackage{booktabs}``)."""

    def line(cells: Sequence[str]) -> str:
        return " & ".join(_latex_text(cell) for cell in cells) + r" \\"

    align = "".join("r" if table.numeric(i) else "l" for i in range(len(table.columns)))
    return "\n".join(
        [
            f"% {table.title}; needs \\usepackage{{booktabs}}",
            f"\\begin{{tabular}}{{{align}}}",
            r"\toprule",
            line(table.columns),
            r"\midrule",
            *map(line, table.texts()),
            r"\bottomrule",
            r"\end{tabular}",
            "",
        ]
    )


def write_table(table: Table, directory: Path) -> None:
    """``<name>.csv`` (full precision, ``n/a`` for none) and ``<name>.tex`` in ``directory``."""
    directory.mkdir(parents=True, exist_ok=True)

    def value(cell: Cell) -> str:
        if cell is None or (isinstance(cell, float) and math.isnan(cell)):
            return "n/a"
        return repr(cell) if isinstance(cell, float) else str(cell)

    with (directory / f"{table.name}.csv").open("w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(table.columns)
        writer.writerows([value(cell) for cell in row] for row in table.rows)
    (directory / f"{table.name}.tex").write_text(latex(table))


def on_common_grid(curves: Sequence[tuple[np.ndarray, np.ndarray]]) -> tuple[np.ndarray, np.ndarray]:
    """Step functions ``(x, y)`` (best so far) on one grid: ``grid`` and ``curves x grid`` values.

    The grid is every ``x`` of any curve from the latest first ``x`` on (where all
    curves have a value); each curve holds its last value up to the next of its
    own ``x``, and after its end.
    """
    start = max(x[0] for x, _ in curves)
    grid = np.unique(np.concatenate([x for x, _ in curves]))
    grid = grid[grid >= start]
    return grid, np.stack([y[np.searchsorted(x, grid, side="right") - 1] for x, y in curves])


def scaled_best(study: Study, task: str) -> dict[str, np.ndarray]:
    """Per method, its runs' best fitness min-max scaled over all runs of ``task`` (all 1 if equal)."""
    best = {
        method: np.array([run.best_fitness for run in study.runs_of(method, task)])
        for method in study.methods_of(task)
    }
    every = np.concatenate(list(best.values()))
    low, high = every.min(), every.max()
    return {
        method: (values - low) / (high - low) if high > low else np.ones_like(values)
        for method, values in best.items()
    }


def write_figures(study: Study, directory: Path) -> list[tuple[str, str]]:
    """The report's PNGs in ``directory``; returns each figure's caption and file name.

    Best fitness over the budget per task, the p-values of `mann_whitney` (the
    paper's figure 9, where some task has two methods) and `scaled_best` (its
    figure 10).
    """
    directory.mkdir(parents=True, exist_ok=True)
    written = []
    for name, task in study.tasks.items():
        curves = {
            method: on_common_grid(
                [(run.budget, run.metrics["max_fitness"]) for run in study.runs_of(method, name)]
            )
            for method in study.methods_of(name)
        }
        file = f"best_fitness_{name}.png"
        plot_best_over_seeds(
            curves,
            task.solved_threshold,
            directory / file,
            xlabel=BUDGET_AXIS,
            title=f"{name}: best fitness, mean +- standard error over seeds",
        )
        written.append((f"{name}: best fitness over the budget", file))
    p_values = {}
    for name, pairs in mann_whitney(study).items():
        if pairs:
            methods = study.methods_of(name)
            matrix = np.full((len(methods), len(methods)), np.nan)
            for first, second, _, p in pairs:
                i, j = methods.index(first), methods.index(second)
                matrix[i, j] = matrix[j, i] = p
            p_values[name] = (methods, matrix)
    if p_values:
        plot_p_values(p_values, directory / "mann_whitney.png")
        written.append(("Mann-Whitney U p-values per task (the paper's figure 9)", "mann_whitney.png"))
    plot_scaled_best({name: scaled_best(study, name) for name in study.tasks}, directory / "scaled_best.png")
    written.append(("min-max-scaled best fitness per task (the paper's figure 10)", "scaled_best.png"))
    return written


def write_report(
    study: Study,
    out: Path,
    *,
    paper: bool = False,
    command: str | None = None,
    baseline: Study | None = None,
    pairs: Sequence[tuple[str, str]] = (),
    skipped: Sequence[Path] = (),
) -> Path:
    """Write the report of ``study`` into ``out``: ``report.md``, ``tables/`` and ``figures/``.

    ``paper`` puts the paper's numbers and the difference beside tables 1, 2 and 3;
    ``baseline``, another study, adds `versus_table` over ``pairs`` and every method
    the two share by label; ``command``, the command that made the report, and
    ``skipped``, unfinished runs left out, are recorded in ``report.md``. Returns
    the path of ``report.md``.
    """
    reference = load_paper_tables() if paper else None
    results = [
        tasks_table(study),
        solved_table(study, reference),
        best_table(study, reference),
        key_figures_table(study, reference),
        mann_whitney_table(study),
    ]
    if baseline is not None:
        shared = [(method, method) for method in study.methods if method in baseline.methods]
        results.append(versus_table(study, baseline, [*shared, *(p for p in pairs if p not in shared)]))
    runs = runs_table(study)
    for table in [*results, runs]:
        write_table(table, out / "tables")
    figures = write_figures(study, out / "figures")
    made = f", made by `{command}`" if command else ""
    lines = ["# qdframe report", ""]
    lines += [
        f"{study.size()}{made}.",
        "",
    ]
    if skipped:
        shown = ", ".join(f"`{path}`" for path in skipped)
        lines += [f"Left out, not finished when the report was made ({len(skipped)}): {shown}.", ""]
    if paper:
        lines += [
            "Beside tables 1, 2 and 3: the paper's numbers (10 runs per method and task) and ours minus "
            "the paper's; blank where the paper has no such method or task.",
            "",
        ]

    def section(table: Table) -> list[str]:
        files = f"[CSV](tables/{table.name}.csv), [LaTeX](tables/{table.name}.tex)"
        return [
            f"## {table.title}",
            "",
            table.note,
            "",
            markdown(table) if table.rows else "(none)",
            "",
            files,
            "",
        ]

    for table in results:
        lines += section(table)
    lines += ["## Figures", ""]
    for caption, file in figures:
        lines += [f"### {caption}", "", f"![{caption}](figures/{file})", ""]
    lines += section(runs)
    (out / "report.md").write_text("\n".join(lines))
    return out / "report.md"
