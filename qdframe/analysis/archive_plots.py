"""Archives as pictures: grid and CVT heatmaps, parallel axes, occupancy bins, several runs' curves.

Each ``plot_*`` function takes plain NumPy arrays and the file to write; `plot_run`
draws a `FinishedRun` as the picture of a kind (`KINDS`) that fits it
(`fitting_kinds`; `default_kind` picks the one for its archive), and
`plot_run_curves` puts several runs' QD score, coverage and best fitness side by
side. Colours follow pyribs' heatmaps: ``magma``, a colorbar of the fitness, empty
niches left blank. As for every qdframe figure, each is a `matplotlib.figure.Figure`
saved straight to its file, leaving pyplot's state alone.
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Literal, get_args

import numpy as np
from jaxtyping import Bool, Float, Int
from matplotlib.axes import Axes
from matplotlib.collections import LineCollection, PolyCollection
from matplotlib.colors import Normalize
from matplotlib.figure import Figure
from scipy.spatial import QhullError, Voronoi

from ..archives.cvt import CVTArchive
from ..archives.grid import GridArchive
from ..core.errors import UserError
from ..core.protocols import Archive
from ..core.types import Layout
from ..descriptors._cube import from_cube
from ..engine.archive_table import archive_of_elites
from ..engine.plots import draw_layout
from .finished_run import FinishedRun

Kind = Literal["grid-heatmap", "cvt-heatmap", "parallel-axes", "occupancy-bins", "curves"]
KINDS: tuple[Kind, ...] = get_args(Kind)
"""The pictures of a run, in the order `default_kind` prefers them."""

COLORMAP = "magma"
"""pyribs' heatmap colours; empty niches (NaN) are left transparent."""

CURVES = (
    ("qd_score", "QD score", 1.0),
    ("coverage", "coverage (%)", 100.0),
    ("max_fitness", "best fitness", 1.0),
)
"""The columns of ``metrics.csv`` that `plot_curves` draws: column, axis label, scale."""


class PictureError(ValueError, UserError):
    """A picture that does not fit a run (its archive or descriptor), or a file it must not overwrite."""


def nested_grid(values: Float[np.ndarray, " niche"], cells: tuple[int, ...]) -> Float[np.ndarray, "x y"]:
    """A grid archive's flat ``values`` as one image, by QDax's nesting of 2-D slices.

    Descriptor axes 1, 3, 5, ... (counted from 1) run along x and 2, 4, 6, ...
    along y, the first of each outermost: each cell of axes (1, 2) holds the
    whole slice of axes (3, 4), and so on. One axis gives a strip of height 1,
    two the plain image. ``values`` are in the archive's order (row-major over ``cells``).
    """
    order = (*range(0, len(cells), 2), *range(1, len(cells), 2))
    return values.reshape(cells).transpose(order).reshape(math.prod(cells[0::2]), math.prod(cells[1::2]))


def plot_grid_heatmap(
    fitness: Float[np.ndarray, " niche"],
    low: Float[np.ndarray, " descriptor"],
    high: Float[np.ndarray, " descriptor"],
    cells: tuple[int, ...],
    path: str | Path,
) -> None:
    """A grid archive coloured by fitness (``-inf``: empty, left blank) over its box ``[low, high]``.

    One descriptor axis: a strip; two: an image over the box; more: QDax's nested
    2-D slices (`nested_grid`), the outer slices' borders drawn thicker and
    labelled by the outermost axes' cell bounds.
    """
    image = nested_grid(np.where(np.isfinite(fitness), fitness, np.nan), cells)
    dimensions = len(cells)
    nested_width = 1.4 + 4.6 * image.shape[0] / image.shape[1]  # square cells beside the colorbar
    width = {1: 7.0, 2: 6.2}.get(dimensions, nested_width)
    figure = Figure(figsize=(width, 2.2 if dimensions == 1 else 5.2), layout="constrained")
    axes = figure.subplots()
    if dimensions <= 2:
        y_range = (low[1], high[1]) if dimensions == 2 else (0.0, 1.0)
        extent = (low[0], high[0], *y_range)
    else:
        extent = (0, image.shape[0], 0, image.shape[1])
    shown = axes.imshow(
        image.T,
        origin="lower",
        extent=extent,
        aspect="auto",
        cmap=COLORMAP,
        norm=_fitness_norm(fitness),
        interpolation="nearest",
    )
    figure.colorbar(shown, ax=axes, label="fitness")
    axes.set(xlabel="descriptor 1", title=_elites_title(fitness, "grid"))
    if dimensions == 1:
        axes.set_yticks([])
    elif dimensions == 2:
        axes.set(ylabel="descriptor 2")
    else:
        _nested_axes(axes, cells, low, high)
    figure.savefig(path, dpi=120)


def _nested_axes(
    axes: Axes,
    cells: tuple[int, ...],
    low: Float[np.ndarray, " descriptor"],
    high: Float[np.ndarray, " descriptor"],
) -> None:
    """The borders of `nested_grid`'s slices, thinner inwards, and the outermost axes' ticks."""
    for along, descriptor_axes in ((0, range(0, len(cells), 2)), (1, range(1, len(cells), 2))):
        sizes = [cells[axis] for axis in descriptor_axes]
        total = math.prod(sizes)
        for depth in range(1, len(sizes)):
            step = math.prod(sizes[depth:])
            borders = np.arange(0, total + 1, step)
            draw = axes.axvline if along == 0 else axes.axhline
            for border in borders:
                draw(border, color="0.2", linewidth=2.0 / depth, alpha=0.8)
        outer = descriptor_axes[0]
        ticks = np.arange(0, total + 1, total // cells[outer])
        labels = [f"{value:.3g}" for value in np.linspace(low[outer], high[outer], cells[outer] + 1)]
        inner = ", ".join(str(axis + 1) for axis in descriptor_axes[1:])
        shown = f"descriptor {outer + 1}" + (f" (outer), inner: {inner}" if inner else "")
        if along == 0:
            axes.set_xticks(ticks, labels)
            axes.set_xlabel(shown)
        else:
            axes.set_yticks(ticks, labels)
            axes.set_ylabel(shown)
    axes.set_aspect("equal")


def voronoi_cells(
    centroids: Float[np.ndarray, "niche 2"], low: Float[np.ndarray, " 2"], high: Float[np.ndarray, " 2"]
) -> list[Float[np.ndarray, "corner 2"]]:
    """Each centroid's Voronoi cell clipped to the box ``[low, high]``, as a polygon (corners in order).

    The box is cut by the bisector of each Voronoi neighbour (`scipy.spatial.Voronoi`'s
    ridges; every other centroid where Qhull finds no diagram, as for fewer than
    three or collinear centroids), so unbounded cells end at the box.
    """
    box = np.array([[low[0], low[1]], [high[0], low[1]], [high[0], high[1]], [low[0], high[1]]], dtype=float)
    neighbours: list[set[int]] = [set() for _ in centroids]
    try:
        for i, j in Voronoi(centroids).ridge_points:
            neighbours[i].add(int(j))
            neighbours[j].add(int(i))
    except QhullError:
        neighbours = [set(range(len(centroids))) - {i} for i in range(len(centroids))]
    cells = []
    for i, centre in enumerate(centroids):
        polygon = box
        for j in sorted(neighbours[i]):
            polygon = _closer_part(polygon, centre, centroids[j])
        cells.append(polygon)
    return cells


def _closer_part(
    polygon: Float[np.ndarray, "corner 2"], centre: Float[np.ndarray, " 2"], other: Float[np.ndarray, " 2"]
) -> Float[np.ndarray, "kept 2"]:
    """The part of a convex ``polygon`` at least as close to ``centre`` as to ``other`` (one clip step)."""
    normal = other - centre
    side = polygon @ normal - normal @ (centre + other) / 2  # <= 0: closer to centre
    kept = []
    for k in range(len(polygon)):
        after = (k + 1) % len(polygon)
        if side[k] <= 0:
            kept.append(polygon[k])
        if side[k] * side[after] < 0:
            kept.append(polygon[k] + (polygon[after] - polygon[k]) * side[k] / (side[k] - side[after]))
    return np.array(kept, dtype=float).reshape(-1, 2)


def plot_cvt_heatmap(
    centroids: Float[np.ndarray, "niche 2"],
    fitness: Float[np.ndarray, " niche"],
    low: Float[np.ndarray, " 2"],
    high: Float[np.ndarray, " 2"],
    path: str | Path,
) -> None:
    """A 2-D CVT archive: each centroid's Voronoi cell within ``[low, high]`` filled by its fitness.

    Empty cells (``-inf``) are outlined only.
    """
    figure = Figure(figsize=(6.2, 5.2), layout="constrained")
    axes = figure.subplots()
    cells = PolyCollection(
        voronoi_cells(centroids, low, high),
        array=np.where(np.isfinite(fitness), fitness, np.nan),
        cmap=COLORMAP,
        norm=_fitness_norm(fitness),
        edgecolors="0.6",
        linewidths=0.4,
    )
    axes.add_collection(cells)
    figure.colorbar(cells, ax=axes, label="fitness")
    axes.set(
        xlim=(low[0], high[0]),
        ylim=(low[1], high[1]),
        xlabel="descriptor 1",
        ylabel="descriptor 2",
        title=_elites_title(fitness, "CVT"),
    )
    figure.savefig(path, dpi=120)


def plot_parallel_axes(
    descriptors: Float[np.ndarray, "elite descriptor"],
    fitness: Float[np.ndarray, " elite"],
    path: str | Path,
    *,
    low: Float[np.ndarray, " descriptor"] | None = None,
    high: Float[np.ndarray, " descriptor"] | None = None,
) -> None:
    """Each elite as a polyline over its descriptor coordinates, coloured by fitness, the fittest on top.

    Each axis is scaled from ``low`` to ``high`` (default: the elites' own range
    on it), which the ends of the axes show where there are few enough.
    """
    low = descriptors.min(axis=0, initial=np.inf) if low is None else low
    high = descriptors.max(axis=0, initial=-np.inf) if high is None else high
    width = np.where(high > low, high - low, 1.0)
    scaled = (descriptors - low) / width
    order = np.argsort(fitness)
    dimensions = descriptors.shape[1]
    lines = LineCollection(
        [np.column_stack([np.arange(dimensions), row]) for row in scaled[order]],
        array=fitness[order],
        cmap=COLORMAP,
        norm=_fitness_norm(fitness),
        linewidths=0.8,
        alpha=0.7,
    )
    figure = Figure(figsize=(max(6.0, min(0.5 * dimensions, 14.0)), 4.2), layout="constrained")
    axes = figure.subplots()
    axes.add_collection(lines)
    figure.colorbar(lines, ax=axes, label="fitness")
    for axis in range(dimensions):
        axes.axvline(axis, color="0.5", linewidth=0.6)
    if dimensions <= 12:
        axes.set_xticks(range(dimensions), [str(axis + 1) for axis in range(dimensions)])
        for axis in range(dimensions):  # each axis' range at its ends, inside the frame
            axes.text(axis, -0.04, f"{low[axis]:.3g}", ha="center", va="top", fontsize="small")
            axes.text(axis, 1.04, f"{high[axis]:.3g}", ha="center", va="bottom", fontsize="small")
    axes.set(
        xlim=(-0.3, max(dimensions - 0.7, 0.3)),
        ylim=(-0.12, 1.12),
        yticks=[],
        ylabel="each axis from its low to its high",
        xlabel="descriptor coordinate",
        title=f"{fitness.size} elites over {dimensions} descriptor coordinates",
    )
    figure.savefig(path, dpi=120)


def bin_visits(descriptors: Float[np.ndarray, "elite bin"]) -> Int[np.ndarray, " bin"]:
    """How many elites visit each occupancy bin: those whose occupancy there is positive."""
    return np.sum(descriptors > 0, axis=0)


def plot_occupancy_bins(
    positions: Float[np.ndarray, "bin 2"],
    visits: Int[np.ndarray, " bin"],
    elites: int,
    path: str | Path,
    *,
    layout: Layout | None = None,
) -> None:
    """Each occupancy bin at its state position, coloured by how many of the ``elites`` visit it.

    Bins no elite visits are hollow. ``positions`` are the bins' first two state
    coordinates in the task's own units (`occupancy_bin_positions`); with a
    ``layout`` (Point-Maze's floor plan) they are drawn over the arena.
    """
    figure = Figure(figsize=(6.2, 5.2), layout="constrained")
    axes = figure.subplots()
    visited = visits > 0
    axes.scatter(*positions[~visited].T, s=18, facecolors="none", edgecolors="0.6", linewidths=0.6)
    order = np.argsort(visits[visited])
    points = axes.scatter(
        *positions[visited][order].T,
        c=visits[visited][order],
        s=22,
        cmap=COLORMAP,
        norm=Normalize(0, max(visits.max(initial=0), 1)),
        edgecolors="0.2",
        linewidths=0.3,
    )
    figure.colorbar(points, ax=axes, label="elites visiting")
    if layout is not None:
        draw_layout(axes, layout)
        if layout.goal is not None:
            axes.legend(loc="lower right")
    axes.set(
        xlabel="state 1",
        ylabel="state 2",
        title=f"{visited.sum()} of {visits.size} bins visited by {elites} elites",
    )
    figure.savefig(path, dpi=120)


def plot_curves(runs: Mapping[str, Mapping[str, np.ndarray]], path: str | Path) -> None:
    """QD score, coverage and best fitness over generations, a line per run (``runs``: label to metrics).

    Each run's metrics are the columns of its ``metrics.csv`` (`FinishedRun.metrics`).
    """
    figure = Figure(figsize=(13, 3.9), layout="constrained")
    for axes, (column, label, scale) in zip(figure.subplots(1, len(CURVES)), CURVES, strict=True):
        for name, metrics in runs.items():
            axes.plot(metrics["generation"], scale * metrics[column], label=name)
        axes.set(xlabel="generation", ylabel=label, title=label)
        axes.grid(alpha=0.3)
    figure.legend(*axes.get_legend_handles_labels(), loc="outside lower center", ncols=min(len(runs), 5))
    figure.savefig(path, dpi=120)


def _fitness_norm(fitness: Float[np.ndarray, " niche"]) -> Normalize:
    """The colour scale over the finite (held) fitness values."""
    held = fitness[np.isfinite(fitness)]
    return Normalize(*(held.min(), held.max()) if held.size else (0.0, 1.0))


def _elites_title(fitness: Float[np.ndarray, " niche"], archive: str) -> str:
    return f"{np.isfinite(fitness).sum()} elites in {fitness.size} {archive} cells"


def why_not(run: FinishedRun, kind: Kind) -> str | None:
    """Why ``kind`` does not fit ``run`` (``None``: it does); the reason names what the picture needs."""
    if kind == "curves":
        return None
    if run.archive is None:
        return f"a {run.experiment.algorithm.name} run keeps no archive"
    niches = archive_of_elites(run.archive)
    described = f"its {run.experiment.archive.name} archive"
    if kind == "grid-heatmap" and not isinstance(niches, GridArchive):
        return f"it needs a grid archive (or a threshold archive over one), and {described} is not one"
    if kind == "cvt-heatmap":
        if not isinstance(niches, CVTArchive):
            return f"it needs a CVT archive (or a threshold archive over one), and {described} is not one"
        if niches.centroids.shape[1] != 2:
            return f"it needs 2-d descriptors, and {described}'s are {niches.centroids.shape[1]}-d"
    if kind == "occupancy-bins":
        descriptor = run.experiment.descriptor
        if descriptor.name != "occupancy":
            return f"it needs the occupancy descriptor, and the run's is {descriptor.name}"
        if descriptor.prior != "uniform":
            return "it needs the occupancy's uniform bins; bins fitted to the first population are not saved"
        if descriptor.parts == "action" or run.env.observation_size < 2:
            return "it needs bins over two state coordinates or more (parts: state or state-action)"
    return None


def fitting_kinds(run: FinishedRun) -> tuple[Kind, ...]:
    """The kinds of picture that fit ``run``, in `KINDS`' order."""
    return tuple(kind for kind in KINDS if why_not(run, kind) is None)


def default_kind(run: FinishedRun) -> Kind:
    """The picture of the run's archive: the bins of an occupancy descriptor (whose hundreds of
    coordinates no parallel-axes plot makes readable), a grid's or 2-D CVT's heatmap (also wrapped
    in a threshold archive), parallel axes for any other; the curves of a run without an archive."""
    fitting = fitting_kinds(run)
    return "occupancy-bins" if "occupancy-bins" in fitting else fitting[0]


def held_elites(
    archive: Archive,
) -> tuple[Float[np.ndarray, "elite descriptor"], Float[np.ndarray, " elite"]]:
    """The descriptors and fitness of the niches that hold an elite."""
    filled: Bool[np.ndarray, " niche"] = np.asarray(archive.filled)
    return np.asarray(archive.descriptors)[filled], np.asarray(archive.fitness)[filled]


def occupancy_bin_positions(run: FinishedRun) -> Float[np.ndarray, "bin 2"]:
    """The run's occupancy bins at their first two state coordinates, in the task's units (`from_cube`).

    The state's coordinates come first in a state-action bin. A run whose
    descriptor is not occupancy over uniform bins of the state is a `PictureError`.
    """
    check_fits(run, "occupancy-bins")
    experiment = run.experiment
    occupancy = experiment.descriptor.build(run.env, key=experiment.keys()["descriptor"])
    low, high = (np.asarray(bound)[:2] for bound in occupancy.bounds)
    return from_cube(np.asarray(occupancy.bins)[:, :2], low, high, occupancy.squash)


def check_fits(run: FinishedRun, kind: Kind) -> None:
    """A `PictureError` where ``kind`` does not fit ``run``: why, and the kinds that do."""
    problem = why_not(run, kind)
    if problem is not None:
        fits = ", ".join(fitting_kinds(run))
        raise PictureError(f"{run.directory}: no {kind} picture: {problem}; the kinds that fit it: {fits}")


def plot_run(run: FinishedRun, kind: Kind, path: str | Path) -> None:
    """Draw ``run`` as the picture ``kind`` into ``path``; a `PictureError` if the kind does not fit it."""
    check_fits(run, kind)
    if kind == "curves":
        plot_run_curves([run], path)
        return
    assert run.archive is not None  # why_not refuses a run without one
    niches = archive_of_elites(run.archive)
    fitness = np.asarray(niches.fitness)
    if kind == "grid-heatmap":
        plot_grid_heatmap(fitness, np.asarray(niches.low), np.asarray(niches.high), niches.cells, path)
    elif kind == "cvt-heatmap":
        centroids = np.asarray(niches.centroids)
        plot_cvt_heatmap(centroids, fitness, *_cvt_box(run, centroids), path)
    elif kind == "parallel-axes":
        descriptors, held = held_elites(niches)
        grid = isinstance(niches, GridArchive)
        low, high = (np.asarray(niches.low), np.asarray(niches.high)) if grid else (None, None)
        plot_parallel_axes(descriptors, held, path, low=low, high=high)
    else:
        descriptors, held = held_elites(niches)
        layout = run.env.facts.layout
        plot_occupancy_bins(
            occupancy_bin_positions(run), bin_visits(descriptors), held.size, path, layout=layout
        )


def _cvt_box(run: FinishedRun, centroids: Float[np.ndarray, "niche 2"]) -> tuple[np.ndarray, np.ndarray]:
    """The descriptor space's box of a CVT heatmap; the centroids' and elites' range where it is unbounded."""
    experiment = run.experiment
    descriptor = experiment.descriptor.build(run.env, key=experiment.keys()["descriptor"])
    try:
        box = descriptor.space.bounding_box(descriptor=type(descriptor).__name__)
        low, high = (np.asarray(bound, dtype=float) for bound in box)
    except ValueError:  # an unbounded space
        low, high = np.full(2, -np.inf), np.full(2, np.inf)
    points = np.concatenate([centroids, held_elites(run.archive)[0]])
    return (
        np.where(np.isfinite(low), low, points.min(axis=0)),
        np.where(np.isfinite(high), high, points.max(axis=0)),
    )


def plot_run_curves(runs: Sequence[FinishedRun], path: str | Path) -> None:
    """`plot_curves` of finished runs, each labelled by `run_labels`."""
    labels = run_labels([run.directory for run in runs])
    plot_curves({label: run.metrics for label, run in zip(labels, runs, strict=True)}, path)


def run_labels(directories: Sequence[Path]) -> list[str]:
    """Each run directory's name, or where names repeat (``a/seed0``, ``b/seed0``) its path below theirs."""
    names = [directory.name for directory in directories]
    if len(set(names)) == len(names):
        return names
    absolute = [directory.resolve() for directory in directories]
    common = os.path.commonpath(absolute)
    return [str(directory.relative_to(common)) for directory in absolute]
