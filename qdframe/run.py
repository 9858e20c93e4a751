"""The host side of a run: compiled chunks of generations, progress, files, plots.

Generations run ``log_every`` at a time inside one compiled ``lax.scan``; the
host only wakes between chunks to append to ``metrics.csv`` (flushed, so a
killed run keeps every finished chunk) and to update the progress bar.
"""

from __future__ import annotations

import csv
import time
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from tqdm.auto import tqdm

from .archive_io import save_archive
from .map_elites import QDState, run_compiled
from .plots import plot_arena, plot_progress

if TYPE_CHECKING:
    from .experiment import Experiment
    from .protocols import Archive, Scorer

METRIC_COLUMNS = ("generation", "max_fitness", "mean_fitness", "qd_score", "coverage", "seconds")


@dataclass(frozen=True)
class RunResult:
    """The final state of a run and one row of metrics per generation."""

    state: QDState
    metrics: dict[str, np.ndarray]
    solved_threshold: float
    output_dir: Path | None

    @property
    def best_fitness(self) -> float:
        """The archive's best fitness after the last generation."""
        return float(self.metrics["max_fitness"][-1])

    @property
    def solved_generation(self) -> int | None:
        """The first generation whose best fitness reached the task's solved threshold, if any."""
        hits = np.flatnonzero(self.metrics["max_fitness"] >= self.solved_threshold)
        return int(self.metrics["generation"][hits[0]]) if hits.size else None


def run_experiment(experiment: Experiment, *, progress: bool = True) -> RunResult:
    """Build ``experiment``, run its generations in compiled chunks, and write its results."""
    start = time.perf_counter()
    assembly = experiment.build()
    algorithm, state = assembly.algorithm, assembly.state
    out = experiment.output_dir
    writer = None
    if out is not None:
        out.mkdir(parents=True, exist_ok=True)
        (out / "config.json").write_text(experiment.model_dump_json(indent=2))
        csv_file = (out / "metrics.csv").open("w", newline="")
        writer = csv.writer(csv_file)
        writer.writerow(METRIC_COLUMNS)
    rows: list[dict[str, np.ndarray]] = []
    bar = tqdm(total=experiment.generations, disable=not progress, unit="gen", dynamic_ncols=True)
    done = 0
    while done < experiment.generations:
        chunk = min(experiment.log_every, experiment.generations - done)
        state, metrics = run_compiled(algorithm, state, chunk)
        metrics = {name: np.asarray(value) for name, value in metrics.items()}
        elapsed = time.perf_counter() - start
        metrics["generation"] = np.arange(done + 1, done + chunk + 1)
        metrics["seconds"] = np.full(chunk, elapsed)
        rows.append(metrics)
        if writer is not None:
            writer.writerows(zip(*(metrics[column] for column in METRIC_COLUMNS), strict=True))
            csv_file.flush()
        done += chunk
        bar.update(chunk)
        bar.set_postfix(
            best=f"{metrics['max_fitness'][-1]:.2f}",
            coverage=f"{100 * metrics['coverage'][-1]:.1f}%",
        )
    bar.close()
    history = {name: np.concatenate([row[name] for row in rows]) for name in METRIC_COLUMNS}
    if out is not None:
        csv_file.close()
        save_archive(out / "archive.npz", state.archive)
        plot_progress(history, assembly.env.solved_threshold, out / "progress.png")
        layout = assembly.env.layout
        if layout is not None and "position" in assembly.env.rollout_extras:
            paths, best = elite_paths(algorithm.scorer, state.archive, experiment.batch_size)
            plot_arena(layout, paths, best, out / "arena.png")
    return RunResult(
        state=state, metrics=history, solved_threshold=assembly.env.solved_threshold, output_dir=out
    )


def elite_paths(scorer: Scorer, archive: Archive, batch_size: int) -> tuple[list[np.ndarray], int]:
    """Replay every elite once and return its valid ``(x, y)`` path and the best elite's index.

    Elites are scored ``batch_size`` at a time (padded), so one compile serves all.
    """
    index = np.flatnonzero(np.asarray(archive.filled))
    fitness = np.asarray(archive.fitness)[index]
    replay = eqx.filter_jit(lambda genotypes, key: scorer(genotypes, key=key)[1])
    paths: list[np.ndarray] = []
    for begin in range(0, index.size, batch_size):
        chunk = index[begin : begin + batch_size]
        padded = jnp.asarray(np.pad(chunk, (0, batch_size - chunk.size), mode="edge"))
        genotypes = jax.tree.map(lambda leaf, rows=padded: leaf[rows], archive.genotypes)
        rollout = replay(genotypes, jax.random.key(0))
        positions = np.asarray(rollout.extras["position"])[:: rollout.repeats]
        mask = np.asarray(rollout.mask)[:: rollout.repeats]
        paths.extend(positions[i][mask[i]] for i in range(chunk.size))
    return paths, int(np.argmax(fitness))
