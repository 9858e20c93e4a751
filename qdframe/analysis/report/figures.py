"""The report's PNG figures: best fitness over the budget, the Mann-Whitney U p-values (the paper's
figure 9) and min-max-scaled best fitness (its figure 10)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from ..plots import plot_best_over_seeds, plot_p_values, plot_scaled_best
from .records import Study
from .tables import mann_whitney

BUDGET_AXIS = "transitions / (batch x episode)"
"""The x axis of best fitness over the budget: one unit is a batch of episodes (a QD generation at K = 1)."""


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
            for first, second, _, _, _, p in pairs:
                i, j = methods.index(first), methods.index(second)
                matrix[i, j] = matrix[j, i] = p
            p_values[name] = (methods, matrix)
    if p_values:
        plot_p_values(p_values, directory / "mann_whitney.png")
        written.append(("Mann-Whitney U p-values per task (the paper's figure 9)", "mann_whitney.png"))
    plot_scaled_best({name: scaled_best(study, name) for name in study.tasks}, directory / "scaled_best.png")
    written.append(("min-max-scaled best fitness per task (the paper's figure 10)", "scaled_best.png"))
    return written
