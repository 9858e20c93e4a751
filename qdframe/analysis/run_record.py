"""A finished run's record: the little of a run directory that its report and its study need, to commit.

A run directory holds checkpoints, genotypes and pictures, tens of megabytes that
live on the machine that ran it. Its record is a directory of its own, small
enough for a repository: ``config.json`` and ``metrics.csv`` as the run wrote
them (the last row is the run's summary), the re-evaluated metrics where
``qdframe reevaluate`` ran, the final scores where the run wrote them, and
`RECORD_FILE` with the final archive's elites (their niches, fitness and
descriptors; no genotypes). `qdframe report` reads a
record as it reads a run, and `qdframe study` counts a run whose record exists as
finished, so a study goes on from its committed records on a fresh machine.
"""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
from jaxtyping import Float, Int

from ..core.errors import UserError
from ..engine.reevaluation import REEVALUATION_FILE
from ..engine.scores import SCORES_FILE

RECORD_FILE = "elites.npz"
"""The record's final elites: ``niche`` (int32), ``fitness`` (float32), ``descriptors`` (float32)."""

COPIED = ("config.json", "metrics.csv", REEVALUATION_FILE, SCORES_FILE)
"""The run's files a record keeps as they are (the last two only where the run has them)."""


class RecordError(ValueError, UserError):
    """A run directory that cannot be recorded (it has not finished), or a record that cannot be read."""


def write_record(run: Path, record: Path) -> int:
    """Record the finished run in ``run`` into ``record`` (created or replaced); returns its bytes.

    The elites are those of ``archive.npz``'s filled niches (fitness above
    ``-inf``), compressed; a run without an archive (PPO) records none.
    """
    missing = [name for name in COPIED[:2] if not (run / name).is_file()]
    if missing:
        raise RecordError(f"{run} is not a finished run: it has no {' or '.join(missing)}")
    record.mkdir(parents=True, exist_ok=True)
    for name in COPIED:
        if (run / name).is_file():
            shutil.copyfile(run / name, record / name)
    niche, fitness, descriptors = _elites(run / "archive.npz")
    np.savez_compressed(record / RECORD_FILE, niche=niche, fitness=fitness, descriptors=descriptors)
    return record_bytes(record)


def _elites(
    archive: Path,
) -> tuple[Int[np.ndarray, " elite"], Float[np.ndarray, " elite"], Float[np.ndarray, "elite descriptor"]]:
    """The filled niches of the archive file ``archive`` (none if there is no such file)."""
    if not archive.is_file():
        return np.zeros(0, np.int32), np.zeros(0, np.float32), np.zeros((0, 0), np.float32)
    with np.load(archive) as data:
        fitness = np.asarray(data["fitness"], np.float32)
        descriptors = np.asarray(data["descriptors"], np.float32)
    niche = np.flatnonzero(np.isfinite(fitness)).astype(np.int32)
    return niche, fitness[niche], descriptors[niche]


def record_bytes(record: Path) -> int:
    """The bytes of every file in the record ``record``."""
    return sum(path.stat().st_size for path in record.iterdir() if path.is_file())


def read_elites(
    record: Path,
) -> tuple[Int[np.ndarray, " elite"], Float[np.ndarray, " elite"], Float[np.ndarray, "elite descriptor"]]:
    """The niches, fitness and descriptors that ``record`` holds of its run's final archive."""
    path = record / RECORD_FILE
    if not path.is_file():
        raise RecordError(f"{record} is not a run's record: it has no {RECORD_FILE}")
    with np.load(path) as data:
        return data["niche"], data["fitness"], data["descriptors"]
