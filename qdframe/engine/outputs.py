"""A run's output directory: whether a run may write there, and the files a finished MAP-Elites run leaves."""

from __future__ import annotations

import json
from pathlib import Path
from typing import TYPE_CHECKING

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from brax.envs.base import State
from jaxtyping import Float

from ..core.errors import UserError
from ..core.spaces import Box
from ..core.types import Fitness, Genotypes, Key, Rollout, policy_keys, population_size
from .archive_io import save_archive
from .archive_table import save_archive_table
from .checkpoint import checkpoints
from .distributed import barrier, is_writer, local
from .plots import plot_archive, plot_arena, plot_progress
from .scores import SCORES_FILE, run_scores

if TYPE_CHECKING:
    from ..core.protocols import Archive, Env, Scorer, Task
    from ..core.results import RunOptions
    from ..experiment import Experiment
    from ..scorers.rollout import RolloutScorer
    from .map_elites import MAPElites, QDState

RUN_FILES = (
    "config.json",
    "metrics.csv",
    "archive.npz",
    "policy.npz",
    "best-policy.npz",
    "progress.png",
    "arena.png",
    "archive.png",
)
"""What a run writes into its output directory (besides ``checkpoints/``); ``overwrite`` removes them."""


REPLAY_SEED = 0
"""The seed of the key every replay of elites scores with (`replay`, `replay_with_states`)."""


class OutputDirectoryError(ValueError, UserError):
    """An output directory already holds another run, or a run that should be resumed."""


def claim_output(experiment: Experiment, options: RunOptions) -> None:
    """Refuse an output directory holding another run (or a resumable one) unless told what to do.

    Every process of a run checks, so that all refuse alike, then waits for the
    others before the writer clears the directory (``overwrite``) or writes to
    it: no process checks a directory that the writer has already begun to fill.
    """
    clear = _check_output(experiment, resume=options.resume, overwrite=options.overwrite)
    barrier(f"claimed {experiment.output_dir}")
    if clear and is_writer():
        out = experiment.output_dir
        for old in [*checkpoints(out), *(out / name for name in RUN_FILES)]:
            old.unlink(missing_ok=True)


def _check_output(experiment: Experiment, *, resume: bool, overwrite: bool) -> bool:
    """Raise where ``experiment`` may not use its output directory as asked; whether to clear it first."""
    out = experiment.output_dir
    if out is None or not (out / "config.json").exists():
        if resume:
            raise OutputDirectoryError(f"--resume: {out} holds no run to resume")
        return False
    if overwrite:
        return True
    changed = experiment.differs_from(json.loads((out / "config.json").read_text()))
    if changed:
        raise OutputDirectoryError(
            f"{out} holds a different run (fields that differ: {', '.join(changed)}); "
            "choose another output directory or pass --overwrite"
        )
    if not resume and checkpoints(out):
        raise OutputDirectoryError(
            f"{out} holds checkpoints of this run: pass --resume to continue it or --overwrite to start over"
        )
    return False


def write_results(
    out: Path, env: Task, algorithm: MAPElites, state: QDState, history: dict, batch_size: int
) -> None:
    """``archive.npz``, ``archive.parquet`` (the elites as a table: `archive_table`), ``scores.json``
    (`run_scores`), ``progress.png``, ``archive.png`` (2-d boxes) and ``arena.png`` (a floor plan).

    Every process of a run calls it; only the writer writes, from its own copy
    of the state (elites are replayed on its devices alone).
    """
    algorithm, state = local((algorithm, state))
    if not is_writer():
        return
    save_archive(out / "archive.npz", state.archive)
    save_archive_table(out / "archive.parquet", state.archive)
    scores = run_scores(state.archive, algorithm.descriptor.space, env.facts, key=jax.random.key(0))
    (out / SCORES_FILE).write_text(json.dumps(scores, indent=2) + "\n")
    plot_progress(history, env.facts.solved_threshold, out / "progress.png")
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
    if has_arena(env):
        paths, best = elite_paths(algorithm.scorer, state.archive, batch_size)
        plot_arena(env.facts.layout, paths, best, out / "arena.png")


def has_arena(env: Task) -> bool:
    """Whether ``env`` has a floor plan to draw its elites' paths on (a task with one records positions)."""
    return env.facts.layout is not None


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
        rollout = replay(scorer, genotypes)[1]
        positions = np.asarray(rollout.extras["position"])[:: rollout.repeats]
        mask = np.asarray(rollout.mask)[:: rollout.repeats]
        paths.extend(positions[i][mask[i]] for i in range(chunk.size))
    return paths, int(np.argmax(fitness))


def run_scorer(experiment: Experiment, env: Env) -> Scorer:
    """The scorer of ``experiment``'s run: its start state drawn from the key `Experiment.build` gives it.

    A replay with it starts where the run's scoring started, so a fixed-start
    scorer gives an elite back the fitness the archive holds.
    """
    return experiment.scorer.build(env, key=experiment.keys()["start"])


def replay(scorer: Scorer, genotypes: Genotypes) -> tuple[Fitness, Rollout]:
    """Score ``genotypes`` again, every replay with the same key (the key random starts are drawn with)."""
    return _replay(scorer, genotypes, jax.random.key(REPLAY_SEED))


def replay_with_states(scorer: RolloutScorer, genotypes: Genotypes) -> tuple[Fitness, Rollout, State]:
    """`replay`, also keeping the env's state after every step (`RolloutScorer.scored_states`)."""
    return _replay_with_states(scorer, genotypes, jax.random.key(REPLAY_SEED))


def episode_path(rollout: Rollout) -> Float[np.ndarray, "steps 2"]:
    """The ``(x, y)`` positions after each valid step of ``rollout``'s first episode."""
    return np.asarray(rollout.extras["position"][0])[np.asarray(rollout.mask[0])]


@eqx.filter_jit
def _replay(scorer: Scorer, genotypes: Genotypes, key: Key) -> tuple[Fitness, Rollout]:
    return scorer(genotypes, keys=policy_keys(key, population_size(genotypes)))


@eqx.filter_jit
def _replay_with_states(
    scorer: RolloutScorer, genotypes: Genotypes, key: Key
) -> tuple[Fitness, Rollout, State]:
    return scorer.scored_states(genotypes, keys=policy_keys(key, population_size(genotypes)))
