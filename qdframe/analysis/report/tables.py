"""The report's tables as DataFrames (`report_table`): the paper's tables 1, 2 and 3, the
Mann-Whitney U tests, the tasks and runs read, and a study beside a baseline study."""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from typing import Any, cast

import numpy as np
import pandas as pd
from scipy.stats import mannwhitneyu

from ..plots import SIGNIFICANCE_LEVELS
from .paper import KEY_FIGURES
from .records import Run, Study, Task

Cell = float | int | str | None
"""A table cell: a number, text (``""`` where there is nothing to compare), or ``None`` for n/a."""


def report_table(
    name: str,
    title: str,
    columns: Sequence[str],
    rows: Sequence[Sequence[Cell]],
    formats: Mapping[str, str] | None = None,
    note: str = "",
) -> pd.DataFrame:
    """A table for ``report.md``, ``tables/<name>.csv`` and ``tables/<name>.tex``: a DataFrame of the cells.

    Cells keep their Python values at full precision (object columns: a column may
    mix numbers and text); ``attrs`` holds the ``name``, ``title``, ``note`` (what the
    numbers are, in ``report.md``) and ``formats``, the format of a column's numbers
    in Markdown and LaTeX (where not given ``.2f``, and ``+.2f`` for a ``(diff)``
    column), which `qdframe.analysis.report.rendering` reads.
    """
    table = pd.DataFrame([list(row) for row in rows], columns=list(columns), dtype=object)
    table.attrs = {"name": name, "title": title, "note": note, "formats": dict(formats or {})}
    return table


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


def solved_table(study: Study, paper: Mapping[str, Any] | None = None) -> pd.DataFrame:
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
    return report_table(
        "solved",
        "Table 1: runs solved (best fitness at least the task's solved threshold)",
        columns,
        tuple(rows),
        {column: "+.0f" for column in columns if column.endswith("(diff, pp)")},
        "A run is solved when its best fitness (the last row's `max_fitness`) reaches the task's "
        "solved threshold. Beside the paper, the difference is in the share of runs solved, in "
        "percentage points.",
    )


def best_table(study: Study, paper: Mapping[str, Any] | None = None) -> pd.DataFrame:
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
    return report_table(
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


def key_figures_table(study: Study, paper: Mapping[str, Any] | None = None) -> pd.DataFrame:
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
    return report_table(
        "key_figures",
        "Table 3: key figures at the end of the runs, means over runs",
        tuple(columns),
        tuple(rows),
        note="Means over runs of the last row: top score `max_fitness`, s/gen `seconds` / `generation`, "
        "QD score `qd_score`, mean score `mean_fitness`, coverage 100 x `coverage`; n/a where the runs "
        "have no value (PPO has no archive).",
    )


def corrected_table(study: Study) -> pd.DataFrame:
    """Per task and method, the ordinary figures beside the corrected ones of its re-evaluated runs.

    Only runs that ``qdframe reevaluate`` went over count (``runs``); solved counts
    use the corrected best fitness. Means over those runs.
    """
    columns = (
        "task",
        "method",
        "runs",
        "solved",
        "solved (corrected)",
        "max fitness",
        "max fitness (corrected)",
        "QD score",
        "QD score (corrected)",
        "coverage %",
        "coverage % (corrected)",
        "descriptor spread",
    )
    rows = []
    for name in study.tasks:
        for method in study.methods_of(name):
            runs = [run for run in study.runs_of(method, name) if run.corrected is not None]
            if not runs:
                continue
            corrected = [cast(dict, run.corrected) for run in runs]

            def mean(values: Sequence[float]) -> float:
                return float(np.mean(values))

            rows.append(
                (
                    name,
                    method,
                    len(runs),
                    f"{sum(study.solved(run) for run in runs)}/{len(runs)}",
                    f"{sum(bool(study.solved_corrected(run)) for run in runs)}/{len(runs)}",
                    mean([run.best_fitness for run in runs]),
                    mean([c["max_fitness"] for c in corrected]),
                    mean([run.final("qd_score") for run in runs]),
                    mean([c["qd_score"] for c in corrected]),
                    mean([100 * run.final("coverage") for run in runs]),
                    mean([100 * c["coverage"] for c in corrected]),
                    mean([c["descriptor_spread"] for c in corrected]),
                )
            )
    times = sorted({int(run.corrected["times"]) for run in study.runs if run.corrected is not None})
    return report_table(
        "corrected",
        "Corrected metrics: every final elite re-evaluated",
        columns,
        tuple(rows),
        {"descriptor spread": ".3f"},
        f"Each run's final elites were scored {' or '.join(map(str, times)) or 'N'} times more "
        "(`qdframe reevaluate`) and put, at their mean fitness and mean descriptor, into an empty copy "
        "of the archive (Flageat et al. 2022): the corrected columns are that archive's, beside the "
        "run's own last row. Descriptor spread: the elites' mean root-mean-square distance of their "
        "re-evaluated descriptors from their mean. Means over the re-evaluated runs.",
    )


def scores_table(study: Study) -> pd.DataFrame:
    """Per task and method, the means of its runs' final scores (`qdframe.engine.scores.run_scores`).

    Only runs that wrote them count (``runs``); n/a where no run has a CQD score.
    """
    rows = []
    for name in study.tasks:
        for method in study.methods_of(name):
            scores = [run.scores for run in study.runs_of(method, name) if run.scores is not None]
            if not scores:
                continue
            means = []
            for score in ("normalised_qd_score", "cqd_score"):
                values = [s[score] for s in scores if s[score] is not None]
                means.append(float(np.mean(values)) if values else None)
            rows.append((name, method, len(scores), *means))
    return report_table(
        "scores",
        "Scores the field reports: normalised QD score and CQD score",
        ("task", "method", "runs", "normalised QD score", "CQD score"),
        rows,
        {"normalised QD score": ".4g", "CQD score": ".4g"},
        "Means over the runs of their final archive's scores: the QD score over the number of niches "
        "(pyribs' `norm_qd_score`), and the CQD score (Kent et al. 2022, as pyribs computes it) over 5 x "
        "1000 targets uniform in the descriptor box and 5 penalties, the fitness normalised between the "
        "task's QD-score offset and its best fitness; n/a where the task has no best fitness or the "
        "descriptor no box of at most 16 coordinates.",
    )


def _stars(p: float) -> str:
    """``***``, ``**``, ``*`` below the `SIGNIFICANCE_LEVELS`, ``""`` above them."""
    return "*" * sum(p < level for level in SIGNIFICANCE_LEVELS)


def best_fitness(run: Run) -> float:
    """A run's best fitness: what the paper's tests compare."""
    return run.best_fitness


def corrected_qd_score(run: Run) -> float | None:
    """A re-evaluated run's corrected QD score (``None`` where it was not re-evaluated)."""
    return None if run.corrected is None else run.corrected["qd_score"]


def mann_whitney(
    study: Study, measure: Callable[[Run], float | None] = best_fitness
) -> dict[str, list[tuple[str, str, int, int, float, float]]]:
    """Per task, every pair of its methods: ``(a, b, runs a, runs b, U, p)`` of the two-sided
    Mann-Whitney U test.

    The samples are each run's ``measure`` (its best fitness unless told; runs
    it gives ``None`` are left out, and so is a pair with an empty sample);
    ``U`` is the statistic of ``a``'s sample (scipy's ``mannwhitneyu``).
    """
    tests: dict[str, list[tuple[str, str, int, int, float, float]]] = {}
    for name in study.tasks:
        methods = study.methods_of(name)
        samples = {
            method: [v for v in map(measure, study.runs_of(method, name)) if v is not None]
            for method in methods
        }
        tests[name] = []
        for i, first in enumerate(methods):
            for second in methods[i + 1 :]:
                a, b = samples[first], samples[second]
                if not (a and b):
                    continue
                result = mannwhitneyu(a, b, alternative="two-sided")
                tests[name].append(
                    (first, second, len(a), len(b), float(result.statistic), float(result.pvalue))
                )
    return tests


def mann_whitney_table(
    study: Study,
    measure: Callable[[Run], float | None] = best_fitness,
    name: str = "mann_whitney",
    what: str = "the runs' best fitness",
) -> pd.DataFrame:
    """The pairwise tests of `mann_whitney` of ``what`` (``measure``) with sample sizes and stars."""
    rows = tuple(
        (task, first, second, runs_a, runs_b, u, p, _stars(p))
        for task, pairs in mann_whitney(study, measure).items()
        for first, second, runs_a, runs_b, u, p in pairs
    )
    return report_table(
        name,
        f"Mann-Whitney U tests of {what} (two-sided)",
        ("task", "method a", "method b", "runs a", "runs b", "U", "p", "significance"),
        rows,
        {"U": ".1f", "p": ".3g"},
        f"Two-sided tests of {what} between every two methods of a task; U is method "
        "a's statistic; * p < 0.05, ** p < 0.01, *** p < 0.001.",
    )


def tasks_table(study: Study) -> pd.DataFrame:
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
    return report_table(
        "tasks",
        "Tasks",
        ("task", "paper task", "solved threshold", "QD-score offset", "methods", "runs"),
        rows,
        {"solved threshold": "g", "QD-score offset": "g"},
        "Each task as its env reports it (built once from the first run's env section); the QD score "
        "counts each elite's fitness minus the offset.",
    )


def runs_table(study: Study) -> pd.DataFrame:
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
    return report_table(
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


def versus_table(study: Study, baseline: Study, pairs: Sequence[tuple[str, str]]) -> pd.DataFrame:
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
    return report_table(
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
