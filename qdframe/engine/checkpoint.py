"""Checkpoints: a run's complete state, written atomically, the last few kept.

A checkpoint holds the whole `QDState` (archive, emitter state with its replay
buffer and optimizer moments, descriptor state, random key, generation) and
every metric so far, in ``<output_dir>/checkpoints/generation-<N>.npz``. It is
written to a temporary file, flushed to disk and renamed, so a run killed while
writing leaves the previous checkpoints intact. Loading goes from the newest
file back and skips, with a warning, any that cannot be read.
"""

from __future__ import annotations

import os
import warnings
import zipfile
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ..core.errors import UserError
from .archive_io import ArchiveFileError, load_tree, save_tree
from .distributed import is_writer, local
from .map_elites import QDState

if TYPE_CHECKING:
    from ..experiment import Experiment

DIRECTORY = "checkpoints"
METRIC_PREFIX = "metrics/"


def checkpoint_path(output_dir: Path, generation: int) -> Path:
    """Where the checkpoint after ``generation`` goes."""
    return output_dir / DIRECTORY / f"generation-{generation:09d}.npz"


def save_checkpoint(output_dir: Path, state: QDState, metrics: dict[str, np.ndarray], keep: int) -> Path:
    """Write ``state`` and ``metrics`` (one row per generation so far) atomically; keep the last ``keep``.

    Every process of a run calls it; only the writer writes (`qdframe.engine.distributed`).
    """
    state = local(state)
    path = checkpoint_path(output_dir, int(state.generation))
    if not is_writer():
        return path
    path.parent.mkdir(parents=True, exist_ok=True)
    partial = path.with_name(path.name + ".partial")
    with partial.open("wb") as file:
        save_tree(file, state, **{METRIC_PREFIX + name: value for name, value in metrics.items()})
        file.flush()
        os.fsync(file.fileno())
    os.replace(partial, path)
    for old in checkpoints(output_dir)[:-keep]:
        old.unlink()
    return path


def checkpoints(output_dir: Path) -> list[Path]:
    """The checkpoint files of a run, oldest first."""
    return sorted((output_dir / DIRECTORY).glob("generation-*.npz"))


def load_latest(
    output_dir: Path, like: QDState, columns: tuple[str, ...], *, at_most: int | None = None
) -> tuple[QDState, dict[str, np.ndarray]] | None:
    """The newest readable checkpoint (no later than generation ``at_most``), or ``None``.

    ``like`` is a freshly built state of the same experiment; unreadable or
    mismatching files are skipped with a warning naming them.
    """
    for path in reversed(checkpoints(output_dir)):
        generation = int(path.stem.removeprefix("generation-"))
        if at_most is not None and generation > at_most:
            continue
        try:
            state, extras = load_tree(path, like, tuple(METRIC_PREFIX + name for name in columns))
        except (OSError, EOFError, KeyError, ValueError, zipfile.BadZipFile) as error:
            reason = error if isinstance(error, ArchiveFileError) else f"{type(error).__name__}: {error}"
            warnings.warn(f"skipping unreadable checkpoint {path}: {reason}", stacklevel=2)
            continue
        return state, {name.removeprefix(METRIC_PREFIX): value for name, value in extras.items()}
    return None


class ResumeError(RuntimeError, UserError):
    """A resume that cannot resume: a run without a readable checkpoint, or runs without one in common.

    Raised before anything is written, so the runs' directories stay as they were.
    """


def resume_runs(
    experiments: list[Experiment], states: list[QDState], columns: tuple[str, ...]
) -> tuple[list[QDState], list[dict[str, np.ndarray]]]:
    """States and metrics from the newest checkpoint that every run has; `ResumeError` if there is none."""
    latest = [load_latest(e.output_dir, s, columns) for e, s in zip(experiments, states, strict=True)]
    missing = [str(e.output_dir) for e, found in zip(experiments, latest, strict=True) if found is None]
    if missing:
        raise ResumeError(
            f"cannot resume: no readable checkpoint in {', '.join(missing)}; nothing was changed "
            "(run without --resume, with --overwrite, to start over)"
        )
    generation = min(int(found[0].generation) for found in latest)
    if any(int(found[0].generation) != generation for found in latest):
        latest = [
            load_latest(e.output_dir, s, columns, at_most=generation)
            for e, s in zip(experiments, states, strict=True)
        ]
        if any(found is None or int(found[0].generation) != generation for found in latest):
            raise ResumeError(
                f"cannot resume: the runs in {', '.join(str(e.output_dir) for e in experiments)} have no "
                f"readable checkpoint of one generation in common (the oldest newest one is {generation}); "
                "nothing was changed (resume each seed alone)"
            )
    return [found[0] for found in latest], [found[1] for found in latest]
