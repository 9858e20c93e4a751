"""A run's output directory: whether a run may write there, and the files a finished MAP-Elites run leaves."""

from __future__ import annotations

import json
from pathlib import Path
from typing import TYPE_CHECKING, Any

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from .archive_io import save_archive
from .checkpoint import checkpoints
from .plots import plot_archive, plot_arena, plot_progress
from .spaces import Box
from .types import Genotypes, Key, Rollout

if TYPE_CHECKING:
    from .experiment import Experiment
    from .map_elites import MAPElites, QDState
    from .protocols import Archive, Env, Scorer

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

LOGGING_FIELDS = ("loggers",)
"""Experiment fields that say where a run is logged, not what it computes."""


class OutputDirectoryError(ValueError):
    """An output directory already holds another run, or a run that should be resumed."""


def run_identity(config: dict[str, Any]) -> dict[str, Any]:
    """An experiment's JSON without its `LOGGING_FIELDS`: what two configs of one run share.

    A run resumed with other loggers, or written before they existed, is the same run.
    """
    return {key: value for key, value in config.items() if key not in LOGGING_FIELDS}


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
    held = run_identity(json.loads((out / "config.json").read_text()))
    wanted = run_identity(json.loads(experiment.model_dump_json()))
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


def write_results(
    out: Path, env: Env, algorithm: MAPElites, state: QDState, history: dict, batch_size: int
) -> None:
    """``archive.npz``, ``progress.png``, ``archive.png`` (2-d boxes) and ``arena.png`` (a floor plan)."""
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
