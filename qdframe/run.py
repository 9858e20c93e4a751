"""The host side of a run: compiled chunks of generations, progress, files, plots.

Generations run ``log_every`` at a time inside one compiled ``lax.scan``; the
host only wakes between chunks to append to ``metrics.csv`` (flushed, so a
killed run keeps every finished chunk) and to update the progress bar.
"""

from __future__ import annotations

import csv
import json
import os
import time
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Int, PyTree
from tqdm.auto import tqdm

from .archive_io import save_archive
from .checkpoint import checkpoints, load_latest, save_checkpoint
from .devices import shard_seeds
from .map_elites import MAPElites, QDState, run_compiled
from .plots import plot_archive, plot_arena, plot_progress
from .spaces import Box
from .types import Genotypes, Key, Rollout

if TYPE_CHECKING:
    from .experiment import Experiment
    from .protocols import Archive, Env, Scorer

METRIC_COLUMNS = (
    "generation",
    "max_fitness",
    "mean_fitness",
    "qd_score",
    "coverage",
    "rejected",
    "seconds",
)
"""The columns of every run's ``metrics.csv``; an archive's further metrics follow them (`metric_columns`)."""


def metric_columns(archive: Archive) -> tuple[str, ...]:
    """`METRIC_COLUMNS`, then any further metrics ``archive`` reports (AURORA's threshold)."""
    reported = jax.eval_shape(lambda: archive.metrics(0.0))
    return METRIC_COLUMNS + tuple(sorted(set(reported) - set(METRIC_COLUMNS)))


@dataclass(frozen=True)
class RunResult:
    """The final state of a run and one row of metrics per generation.

    ``state`` is MAP-Elites' `QDState`, or the algorithm's own final state (PPO's
    network parameters).
    """

    state: PyTree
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


def run_experiment(
    experiment: Experiment, *, progress: bool = True, resume: bool = False, overwrite: bool = False
) -> RunResult:
    """Build ``experiment``, run its generations in compiled chunks, and write its results."""
    return run_together([experiment], progress=progress, resume=resume, overwrite=overwrite)[0]


def run_seeds(
    experiment: Experiment,
    seeds: list[int],
    *,
    parallel: int | None = None,
    progress: bool = True,
    resume: bool = False,
    overwrite: bool = False,
) -> list[RunResult]:
    """``experiment`` once per seed, ``parallel`` seeds at a time as one vmapped program.

    Each seed writes to ``output_dir/seed<k>``. ``parallel`` defaults to as many
    seeds as `seeds_that_fit` in memory, rounded down to a multiple of the
    device count so that every batch splits evenly over the devices. All
    batches share one built env.
    """
    env = experiment.env.build()
    copies = [
        experiment.model_copy(
            update={
                "seed": seed,
                "output_dir": None
                if experiment.output_dir is None
                else experiment.output_dir / f"seed{seed}",
            }
        )
        for seed in seeds
    ]
    if parallel is None:
        parallel = min(seeds_that_fit(experiment, env), len(seeds))
        devices = len(jax.local_devices())
        parallel = max(1, parallel - parallel % devices) if parallel >= devices else parallel
    results: list[RunResult] = []
    for begin in range(0, len(copies), parallel):
        group = copies[begin : begin + parallel]
        results += run_together(group, env=env, progress=progress, resume=resume, overwrite=overwrite)
    return results


def seeds_that_fit(experiment: Experiment, env: Env | None = None, *, memory_share: float = 0.5) -> int:
    """How many seeds of ``experiment`` fit together in ``memory_share`` of the free memory.

    An estimate: a seed's state (archive, emitter and descriptor state) and its
    rollout, each counted three times (input, output, temporaries). ``env`` is
    the experiment's built env, built here if not given.
    """
    env = experiment.env.build() if env is None else env
    state = jax.eval_shape(lambda: experiment.build(env).state)
    state_bytes = sum(leaf.size * leaf.dtype.itemsize for leaf in jax.tree.leaves(state))
    rollout_bytes = (
        4 * experiment.batch_size * env.episode_length * (2 * env.observation_size + env.action_size + 8)
    )
    available = _free_memory_bytes()
    return max(1, int(memory_share * available // (3 * (state_bytes + rollout_bytes))))


def _free_memory_bytes() -> int:
    device = jax.devices()[0]
    stats = device.memory_stats() if device.platform != "cpu" else None
    if stats and "bytes_limit" in stats:
        return int(stats["bytes_limit"] - stats.get("bytes_in_use", 0))
    return os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")


@eqx.filter_jit(donate="all-except-first")
def run_vmapped(algorithms: MAPElites, states: QDState, generations: int):
    """`MAPElites.run` vmapped over a leading seed axis of ``algorithms`` and ``states`` (donated).

    Seeds run side by side are always at the same generation, so the counter
    enters the vmapped program once, unbatched: a branch taken on it alone (a
    learned descriptor's training schedule) stays a branch instead of becoming
    a computation of both sides for every seed.
    """

    def run(algorithm: MAPElites, state: QDState, generation: Int[Array, ""]) -> tuple[QDState, dict]:
        return algorithm.run(eqx.tree_at(lambda s: s.generation, state, generation), generations)

    return eqx.filter_vmap(run, in_axes=(0, 0, None))(algorithms, states, states.generation[0])


def stack_trees(trees: list) -> object:
    """Stack the arrays of structurally equal pytrees along a new leading axis (static parts shared)."""
    arrays = [eqx.filter(tree, eqx.is_array) for tree in trees]
    static = eqx.filter(trees[0], eqx.is_array, inverse=True)
    return eqx.combine(jax.tree.map(lambda *leaves: jnp.stack(leaves), *arrays), static)


def _index(tree: object, i: int) -> object:
    return jax.tree.map(lambda leaf: leaf[i], tree)


RUN_FILES = (
    "config.json",
    "metrics.csv",
    "archive.npz",
    "policy.npz",
    "progress.png",
    "arena.png",
    "archive.png",
)
"""What a run writes into its output directory (besides ``checkpoints/``); ``overwrite`` removes them."""


class OutputDirectoryError(ValueError):
    """An output directory already holds another run, or a run that should be resumed."""


def run_together(
    experiments: list[Experiment],
    *,
    env: Env | None = None,
    progress: bool = True,
    resume: bool = False,
    overwrite: bool = False,
) -> list[RunResult]:
    """Run experiments that differ only in seed and output directory side by side.

    One experiment runs as it is; several run as one program vmapped over seeds,
    with the seed axis split over the devices (`shard_seeds`). Generations run
    ``log_every`` at a time; after each chunk every run's ``metrics.csv`` is
    appended and flushed, and every ``checkpoint_every`` generations each run
    writes a checkpoint. ``resume`` continues from the newest checkpoint all
    runs have; ``overwrite`` replaces an output directory holding another run.
    ``env`` is the experiments' built env, built here if not given.
    """
    start = time.perf_counter()
    first = experiments[0]
    for experiment in experiments:
        claim_output(experiment, resume=resume, overwrite=overwrite)
    env = first.env.build() if env is None else env
    assemblies = [experiment.build(env) for experiment in experiments]
    states = [assembly.state for assembly in assemblies]
    history: list[dict[str, np.ndarray]] = [{} for _ in experiments]
    columns = metric_columns(states[0].archive)
    if resume:
        states, history = _resume(experiments, states, columns)
    done = int(states[0].generation)
    if len(assemblies) == 1:
        algorithm, state = assemblies[0].algorithm, states[0]
        advance = run_compiled
    else:
        algorithm = shard_seeds(stack_trees([assembly.algorithm for assembly in assemblies]), len(assemblies))
        state = shard_seeds(stack_trees(states), len(assemblies))
        advance = run_vmapped
    writers = [MetricsWriter(e, rows, columns) for e, rows in zip(experiments, history, strict=True)]
    label = f"{len(experiments)} seeds" if len(experiments) > 1 else None
    bar = tqdm(
        total=first.generations,
        initial=done,
        disable=not progress,
        unit="gen",
        dynamic_ncols=True,
        desc=label,
    )
    while done < first.generations:
        chunk = min(first.log_every, first.generations - done)
        state, metrics = advance(algorithm, state, chunk)
        metrics = {
            name: np.asarray(value).reshape(len(experiments), chunk) for name, value in metrics.items()
        }
        elapsed = time.perf_counter() - start
        metrics["generation"] = np.broadcast_to(
            np.arange(done + 1, done + chunk + 1), (len(experiments), chunk)
        )
        metrics["seconds"] = np.full((len(experiments), chunk), elapsed)
        done += chunk
        for i, (experiment, writer) in enumerate(zip(experiments, writers, strict=True)):
            rows = {name: metrics[name][i] for name in columns}
            history[i] = {
                name: np.concatenate([history[i][name], rows[name]]) if history[i] else rows[name]
                for name in columns
            }
            writer.append(rows)
            every = experiment.checkpoint_every
            if experiment.output_dir is not None and every is not None and done % every == 0:
                own = state if len(experiments) == 1 else _index(state, i)
                save_checkpoint(experiment.output_dir, own, history[i], experiment.checkpoint_keep)
        bar.update(chunk)
        bar.set_postfix(
            best=f"{metrics['max_fitness'][:, -1].max():.2f}",
            coverage=f"{100 * metrics['coverage'][:, -1].mean():.1f}%",
        )
    bar.close()
    results = []
    for i, (experiment, writer) in enumerate(zip(experiments, writers, strict=True)):
        final = state if len(experiments) == 1 else _index(state, i)
        own = algorithm if len(experiments) == 1 else _index(algorithm, i)
        writer.close()
        if experiment.output_dir is not None:
            _write_results(experiment.output_dir, env, own, final, history[i], experiment.batch_size)
        results.append(
            RunResult(
                state=final,
                metrics=history[i],
                solved_threshold=env.solved_threshold,
                output_dir=experiment.output_dir,
            )
        )
    return results


def claim_output(experiment: Experiment, *, resume: bool, overwrite: bool) -> None:
    """Refuse an output directory holding another run (or a resumable one) unless told what to do."""
    out = experiment.output_dir
    if out is None or not (out / "config.json").exists():
        if resume:
            raise OutputDirectoryError(f"--resume: {out} holds no run to resume")
        return
    if overwrite:
        for old in [*checkpoints(out), *(out / name for name in RUN_FILES)]:
            old.unlink(missing_ok=True)
        return
    held = json.loads((out / "config.json").read_text())
    wanted = json.loads(experiment.model_dump_json())
    if held != wanted:
        changed = sorted(key for key in held.keys() | wanted.keys() if held.get(key) != wanted.get(key))
        raise OutputDirectoryError(
            f"{out} holds a different run (fields that differ: {', '.join(changed)}); "
            "choose another output directory or pass --overwrite"
        )
    if not resume and checkpoints(out):
        raise OutputDirectoryError(
            f"{out} holds checkpoints of this run: pass --resume to continue it or --overwrite to start over"
        )


def _resume(
    experiments: list[Experiment], states: list[QDState], columns: tuple[str, ...]
) -> tuple[list[QDState], list[dict[str, np.ndarray]]]:
    """States and metrics from the newest checkpoint that every run has (fresh ones if none)."""
    fresh: list[dict[str, np.ndarray]] = [{} for _ in experiments]
    latest = [load_latest(e.output_dir, s, columns) for e, s in zip(experiments, states, strict=True)]
    if any(found is None for found in latest):
        warnings.warn("no readable checkpoint for every run: starting from generation 0", stacklevel=3)
        return states, fresh
    generation = min(int(found[0].generation) for found in latest)
    if any(int(found[0].generation) != generation for found in latest):
        latest = [
            load_latest(e.output_dir, s, columns, at_most=generation)
            for e, s in zip(experiments, states, strict=True)
        ]
        if any(found is None or int(found[0].generation) != generation for found in latest):
            warnings.warn("the runs have no checkpoint in common: starting from generation 0", stacklevel=3)
            return states, fresh
    return [found[0] for found in latest], [found[1] for found in latest]


class MetricsWriter:
    """Writes ``config.json`` at once and ``metrics.csv`` chunk by chunk (nothing if no output dir).

    ``rows`` are the metrics of generations already run (from a checkpoint);
    ``metrics.csv`` is rewritten with them, dropping rows a killed run wrote after
    its last checkpoint.
    """

    def __init__(self, experiment: Experiment, rows: dict[str, np.ndarray], columns: tuple[str, ...]):
        self.file, self.columns = None, columns
        out = experiment.output_dir
        if out is not None:
            out.mkdir(parents=True, exist_ok=True)
            (out / "config.json").write_text(experiment.model_dump_json(indent=2))
            self.file = (out / "metrics.csv").open("w", newline="")
            self.writer = csv.writer(self.file)
            self.writer.writerow(columns)
            self.append(rows)

    def append(self, metrics: dict[str, np.ndarray | list]) -> None:
        """Rows of ``metrics`` (one sequence per column; ``None`` writes an empty cell), flushed."""
        if self.file is not None and metrics:
            self.writer.writerows(zip(*(metrics[column] for column in self.columns), strict=True))
            self.file.flush()

    def close(self) -> None:
        if self.file is not None:
            self.file.close()


def _write_results(
    out: Path, env: Env, algorithm: MAPElites, state: QDState, history: dict, batch_size: int
) -> None:
    save_archive(out / "archive.npz", state.archive)
    plot_progress(history, env.solved_threshold, out / "progress.png")
    space = algorithm.descriptor.space
    if isinstance(space, Box) and space.size == 2:
        filled = np.asarray(state.archive.filled)
        plot_archive(
            np.asarray(state.archive.descriptors)[filled],
            np.asarray(state.archive.fitness)[filled],
            np.asarray(space.lower),
            np.asarray(space.upper),
            out / "archive.png",
        )
    scorer = algorithm.scorer
    if env.layout is not None and "position" in env.rollout_extras:
        paths, best = elite_paths(scorer, state.archive, batch_size)
        plot_arena(env.layout, paths, best, out / "arena.png")


def elite_paths(scorer: Scorer, archive: Archive, batch_size: int) -> tuple[list[np.ndarray], int]:
    """Replay every elite once and return its valid ``(x, y)`` path and the best elite's index.

    Elites are scored ``batch_size`` at a time (padded), so one compile serves
    all of them, and every seed of a multi-seed run.
    """
    index = np.flatnonzero(np.asarray(archive.filled))
    fitness = np.asarray(archive.fitness)[index]
    paths: list[np.ndarray] = []
    for begin in range(0, index.size, batch_size):
        chunk = index[begin : begin + batch_size]
        padded = jnp.asarray(np.pad(chunk, (0, batch_size - chunk.size), mode="edge"))
        genotypes = jax.tree.map(lambda leaf, rows=padded: leaf[rows], archive.genotypes)
        rollout = _replay(scorer, genotypes, jax.random.key(0))
        positions = np.asarray(rollout.extras["position"])[:: rollout.repeats]
        mask = np.asarray(rollout.mask)[:: rollout.repeats]
        paths.extend(positions[i][mask[i]] for i in range(chunk.size))
    return paths, int(np.argmax(fitness))


@eqx.filter_jit
def _replay(scorer: Scorer, genotypes: Genotypes, key: Key) -> Rollout:
    return scorer(genotypes, key=key)[1]
