"""The figures every run writes: progress, the arena with elite paths, 2-D archives.

Every figure is a `matplotlib.figure.Figure` saved straight to a file, never a pyplot
figure: importing qdframe leaves matplotlib's backend and pyplot's state as the user set them.
The figures that compare finished runs are `qdframe.analysis.plots`'.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.patches import Rectangle

from ..core.types import Layout


def plot_progress(metrics: Mapping[str, np.ndarray], solved_threshold: float, path: Path) -> None:
    """Best fitness (with the task's solved threshold) and coverage over generations."""
    figure = Figure(figsize=(10, 3.8), layout="constrained")
    best, coverage = figure.subplots(1, 2)
    generation = metrics["generation"]
    best.plot(generation, metrics["max_fitness"], color="tab:blue", label="best fitness")
    best.axhline(solved_threshold, color="tab:green", linestyle="--", label=f"solved ({solved_threshold:g})")
    best.set(xlabel="generation", ylabel="best fitness", title="Best fitness")
    best.legend(loc="lower right")
    coverage.plot(generation, 100 * metrics["coverage"], color="tab:orange")
    coverage.set(xlabel="generation", ylabel="coverage (%)", title="Archive coverage")
    if not np.any(np.isfinite(metrics["coverage"])):
        coverage.text(
            0.5, 0.5, "no archive (not a QD run)", ha="center", va="center", transform=coverage.transAxes
        )
    for axes in (best, coverage):
        axes.grid(alpha=0.3)
    figure.savefig(path, dpi=120)


def plot_arena(
    layout: Layout,
    paths: Sequence[np.ndarray],
    best: int,
    path: Path,
    *,
    title: str | None = None,
    best_label: str = "best elite",
) -> None:
    """The arena from above: walls, goal, every elite's path (grey) and the best (red)."""
    figure = Figure(figsize=(5.5, 5.5), layout="constrained")
    axes = figure.subplots()
    for trajectory in paths:
        axes.plot(trajectory[:, 0], trajectory[:, 1], color="0.55", alpha=0.35, linewidth=0.7)
    if paths:
        axes.plot(paths[best][:, 0], paths[best][:, 1], color="tab:red", linewidth=2.0, label=best_label)
        axes.plot(*paths[best][-1], "o", color="tab:red")
    draw_layout(axes, layout)
    axes.set(title=title or f"paths of {len(paths)} elites")
    axes.legend(loc="lower right")
    figure.savefig(path, dpi=120)


def draw_layout(axes: Axes, layout: Layout) -> None:
    """The floor plan on ``axes``: its walls (black), its goal (green) and its bounds as the limits."""
    x_min, x_max, y_min, y_max = layout.bounds
    for wx0, wx1, wy0, wy1 in layout.walls:
        axes.add_patch(Rectangle((wx0, wy0), wx1 - wx0, max(wy1 - wy0, 0.012), color="black"))
    if layout.goal is not None:
        half = layout.goal_size / 2
        corner = (layout.goal[0] - half, layout.goal[1] - half)
        axes.add_patch(Rectangle(corner, 2 * half, 2 * half, color="tab:green", alpha=0.6, label="goal"))
    axes.set(xlim=(x_min, x_max), ylim=(y_min, y_max), aspect="equal")


def plot_archive(
    descriptors: np.ndarray, fitness: np.ndarray, lower: np.ndarray, upper: np.ndarray, path: Path
) -> None:
    """The elites of a 2-D descriptor space, coloured by fitness (e.g. Walker 2D's foot contacts)."""
    figure = Figure(figsize=(5.5, 4.8), layout="constrained")
    axes = figure.subplots()
    points = axes.scatter(descriptors[:, 0], descriptors[:, 1], c=fitness, cmap="viridis", s=14)
    figure.colorbar(points, ax=axes, label="fitness")
    axes.set(
        xlim=(lower[0], upper[0]),
        ylim=(lower[1], upper[1]),
        xlabel="descriptor 1",
        ylabel="descriptor 2",
        title=f"{len(fitness)} elites in descriptor space",
    )
    axes.grid(alpha=0.3)
    figure.savefig(path, dpi=120)
