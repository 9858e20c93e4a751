"""The figures that compare finished runs: best fitness over seeds, the paper's figures 9 and 10.

Best fitness over the budget per method, the paper's figure 9 (Mann-Whitney
p-values) and figure 10 (min-max-scaled best fitness as box plots). As for a run's
own figures (`qdframe.engine.plots`), each is a `matplotlib.figure.Figure` saved
straight to a file, leaving pyplot's state alone.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path

import matplotlib as mpl
import numpy as np
from matplotlib.axes import Axes
from matplotlib.cm import ScalarMappable
from matplotlib.colors import BoundaryNorm, ListedColormap
from matplotlib.figure import Figure


def solved_lines(thresholds: float | Mapping[str, float]) -> list[tuple[float, str]]:
    """The solved lines to draw and their labels: one threshold, or each method's (one line per value).

    Methods on different tasks have different thresholds; a line shared by only
    some methods names them.
    """
    if not isinstance(thresholds, Mapping):
        return [(float(thresholds), f"solved ({thresholds:g})")]
    values = sorted(set(thresholds.values()))
    if len(values) == 1:
        return [(values[0], f"solved ({values[0]:g})")]
    return [
        (value, f"solved ({value:g}): {', '.join(m for m, v in thresholds.items() if v == value)}")
        for value in values
    ]


def plot_best_over_seeds(
    curves: Mapping[str, tuple[np.ndarray, np.ndarray]],
    solved_threshold: float | Mapping[str, float],
    path: Path,
    *,
    xlabel: str = "generation",
    title: str = "Best fitness, mean +- standard error over seeds",
) -> None:
    """Best fitness over generations per method: mean over seeds with a standard-error band.

    ``curves`` maps a method to ``(x, best)`` with ``best`` of shape ``seeds x len(x)``; ``x``
    is the generation unless ``xlabel`` says otherwise (a report's transitions).
    ``solved_threshold`` is one for all methods or each method's (`solved_lines`).
    """
    figure = Figure(figsize=(7, 4.2), layout="constrained")
    axes = figure.subplots()
    for name, (generation, best) in curves.items():
        mean = best.mean(axis=0)
        error = (
            best.std(axis=0, ddof=1) / np.sqrt(best.shape[0]) if best.shape[0] > 1 else np.zeros_like(mean)
        )
        axes.plot(generation, mean, label=f"{name} ({best.shape[0]} seeds)")
        axes.fill_between(generation, mean - error, mean + error, alpha=0.25)
    # black, not a colour of the cycle the methods' lines take theirs from
    for (value, label), style in zip(solved_lines(solved_threshold), ("--", ":", "-."), strict=False):
        axes.axhline(value, color="black", linestyle=style, label=label)
    axes.set(xlabel=xlabel, ylabel="best fitness", title=title)
    axes.grid(alpha=0.3)
    axes.legend(loc="best", fontsize="small")
    figure.savefig(path, dpi=120)


SIGNIFICANCE_LEVELS = (0.001, 0.01, 0.05)
"""The p-value bounds that `plot_p_values` tells apart (and the report's stars: ***, **, *)."""


def _panels(count: int, width: float, height: float) -> tuple[Figure, list[Axes]]:
    """A figure of ``count`` panels, two per row, the spare ones hidden."""
    columns = min(count, 2)
    rows = math.ceil(count / columns)
    figure = Figure(figsize=(width * columns, height * rows), layout="constrained")
    grid = figure.subplots(rows, columns, squeeze=False)
    panels = list(grid.ravel())
    for spare in panels[count:]:
        spare.set_visible(False)
    return figure, panels[:count]


def plot_p_values(p_values: Mapping[str, tuple[Sequence[str], np.ndarray]], path: Path) -> None:
    """The paper's figure 9: pairwise p-values per task, greens for significant, red for not.

    ``p_values`` maps a task to its methods and their symmetric ``methods x methods``
    p-values (NaN on the diagonal). Colours change at `SIGNIFICANCE_LEVELS`, so a
    cell's level reads off the colour bar; every cell also shows its value.
    """
    diverging = mpl.colormaps["RdYlGn"]
    colours = ListedColormap([diverging(0.95), diverging(0.8), diverging(0.65), diverging(0.12)])
    colours = colours.with_extremes(bad="0.9")
    bounds = (0.0, *SIGNIFICANCE_LEVELS, 1.0)
    norm = BoundaryNorm(bounds, colours.N)
    size = max(len(methods) for methods, _ in p_values.values())
    figure, panels = _panels(len(p_values), 1.0 + 0.9 * size, 0.6 + 0.8 * size)
    for axes, (task, (methods, values)) in zip(panels, p_values.items(), strict=True):
        axes.imshow(np.ma.masked_invalid(values), cmap=colours, norm=norm)
        for (row, column), p in np.ndenumerate(values):
            if not np.isnan(p):
                dark = p < SIGNIFICANCE_LEVELS[1]
                axes.text(
                    column,
                    row,
                    f"{p:.2g}",
                    ha="center",
                    va="center",
                    fontsize="small",
                    color="white" if dark else "black",
                )
        axes.set_xticks(range(len(methods)), methods, rotation=35, ha="right", fontsize="small")
        axes.set_yticks(range(len(methods)), methods, fontsize="small")
        axes.set_title(task)
    colour_bar = figure.colorbar(ScalarMappable(norm, colours), ax=panels, ticks=bounds, shrink=0.8)
    colour_bar.set_label("p (two-sided Mann-Whitney U)")
    colour_bar.ax.set_yticklabels([f"{bound:g}" for bound in bounds])
    figure.savefig(path, dpi=120)


def plot_scaled_best(scaled: Mapping[str, Mapping[str, np.ndarray]], path: Path) -> None:
    """The paper's figure 10: each run's min-max-scaled best fitness as box plots per method.

    ``scaled`` maps a task to its methods' scaled best fitness, one value per run
    (1 the best run of the task, 0 the worst); the runs are drawn over the boxes.
    """
    size = max(len(methods) for methods in scaled.values())
    figure, panels = _panels(len(scaled), 1.5 + 0.8 * size, 4.2)
    for axes, (task, methods) in zip(panels, scaled.items(), strict=True):
        values = list(methods.values())
        axes.boxplot(values, showfliers=True)
        for position, runs in enumerate(values, start=1):
            spread = np.linspace(-0.12, 0.12, runs.size) if runs.size > 1 else np.zeros(1)
            axes.plot(position + spread, runs, "o", color="tab:blue", alpha=0.5, markersize=4)
        axes.set_xticks(range(1, len(methods) + 1), list(methods), rotation=35, ha="right", fontsize="small")
        axes.set(ylim=(-0.05, 1.05), ylabel="scaled best fitness", title=task)
        axes.grid(alpha=0.3, axis="y")
    figure.savefig(path, dpi=120)
