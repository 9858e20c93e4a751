"""A finished run opened again: its experiment, archive and metrics, and its elites replayed.

`load_run` reads what a run wrote (``config.json``, ``metrics.csv``,
``archive.npz``) into a `FinishedRun`. The archive's structure comes from the
experiment itself (its build traced, nothing computed), so no template has to
be rebuilt by hand. `FinishedRun.replay` rolls an elite out again with the run's
own scorer, and `write_elite` draws the replayed episode: the arena with its
path where the task has a floor plan, Brax's HTML viewer where it is a physics task.
`reevaluate_run` scores every elite many times more and writes the corrected
metrics of an uncertain task (`REEVALUATION_FILE`), which the report shows.
"""

from __future__ import annotations

import json
import zipfile
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import jax
import numpy as np
import pandas as pd
from brax.envs.base import State
from pydantic import ValidationError

from ..core.errors import UserError
from ..core.protocols import Archive, Scorer, Task
from ..core.types import Genotypes, Rollout
from ..engine import outputs
from ..engine.archive_io import load_archive
from ..engine.archive_table import archive_table
from ..engine.assembly import assemble
from ..engine.plots import plot_arena
from ..engine.reevaluation import REEVALUATION_FILE, REEVALUATIONS, reevaluate
from ..envs._brax_task import AbstractBraxTask
from ..experiment import Experiment
from ..scorers.rollout import RolloutScorer

EliteChoice = int | Literal["best"]
"""An archive cell, or ``"best"``: the elite of highest fitness."""


class FinishedRunError(ValueError, UserError):
    """A directory that holds no finished run (a file missing or unreadable), or an elite it does not hold."""


@dataclass(frozen=True)
class ReplayedElite:
    """An elite rolled out again: its cell, the fitness its archive holds, the replay's fitness and `Rollout`.

    The two fitnesses agree for a fixed-start scorer (the default); with
    ``random_starts`` the replay draws other starts than the run did. ``states``
    holds the env's state after each valid step of the first replayed episode
    (NumPy arrays stacked over the steps, a Brax task's ``pipeline_state`` among
    them, for a viewer), or ``None`` for a scorer other than the rollout scorer.
    """

    index: int
    stored_fitness: float
    fitness: float
    rollout: Rollout
    states: State | None


@dataclass(frozen=True)
class FinishedRun:
    """What a finished run left in ``directory``, loaded: validated experiment, archive, metrics.

    ``env`` and ``scorer`` are built from the experiment as the run built them,
    to replay elites with. ``metrics`` holds the columns of ``metrics.csv`` (empty
    cells NaN). ``archive`` is ``None`` for an algorithm that keeps no archive
    (PPO): such a run's trained parameters are in ``policy.npz``, its best
    evaluation's in ``best-policy.npz`` and that policy's path in ``arena.png``,
    but it has no elites to replay.
    """

    directory: Path
    experiment: Experiment
    env: Task
    scorer: Scorer
    archive: Archive | None
    metrics: dict[str, np.ndarray]

    def elite(self, choice: EliteChoice = "best") -> int:
        """The archive cell of ``choice``; a `FinishedRunError` for a cell out of range or empty."""
        filled = np.asarray(self._archive().filled)
        if not filled.any():
            raise FinishedRunError(f"{self.directory}: the archive holds no elite")
        if choice == "best":
            return int(np.argmax(np.where(filled, np.asarray(self._archive().fitness), -np.inf)))
        if not 0 <= choice < filled.size:
            raise FinishedRunError(
                f"elite {choice} is out of range: the archive's cells are 0 to {filled.size - 1}"
            )
        if not filled[choice]:
            held = np.flatnonzero(filled)
            shown = ", ".join(map(str, held[:5])) + (", ..." if held.size > 5 else "")
            raise FinishedRunError(
                f"cell {choice} is empty: {held.size} of the {filled.size} cells hold an elite ({shown})"
            )
        return choice

    def data(self, *, genotypes: bool = False) -> pd.DataFrame:
        """The archive as a table, one row per elite (`qdframe.engine.archive_table.archive_table`)."""
        return archive_table(self._archive(), genotypes=genotypes)

    def replay(self, choice: EliteChoice = "best") -> ReplayedElite:
        """Roll the elite of ``choice`` out again with the run's scorer (`qdframe.engine.outputs.replay`).

        A rollout scorer's replay keeps the env's states too, in the same compiled program.
        """
        index = self.elite(choice)
        archive = self._archive()
        genotypes = _rows(archive.genotypes, index, index + 1)
        stored = float(archive.fitness[index])
        if not isinstance(self.scorer, RolloutScorer):
            fitness, rollout = outputs.replay(self.scorer, genotypes)
            return ReplayedElite(index, stored, float(fitness[0]), rollout, None)
        fitness, rollout, states = outputs.replay_with_states(self.scorer, genotypes)
        valid = np.asarray(rollout.mask[0])
        first = jax.tree.map(lambda leaf: np.asarray(leaf[0])[valid], states)
        return ReplayedElite(index, stored, float(fitness[0]), rollout, first)

    def _archive(self) -> Archive:
        if self.archive is None:
            name = self.experiment.algorithm.name
            raise FinishedRunError(f"{self.directory} is a {name} run, which keeps no archive of elites")
        return self.archive


def reevaluate_run(run: FinishedRun, times: int = REEVALUATIONS, *, seed: int = 0) -> dict[str, float]:
    """Score every elite of ``run`` ``times`` times more, write the corrected metrics, and return them.

    The corrected archive (`qdframe.engine.reevaluation.reevaluate`) holds each
    elite at its mean fitness and mean descriptor; its ``qd_score``, ``coverage``,
    ``max_fitness`` and ``mean_fitness`` are written to ``REEVALUATION_FILE``
    with ``descriptor_spread`` (the elites' mean RMS distance of their descriptors
    from their mean), ``times`` and ``seed``. Each pass rolls every elite out
    once, also where the run pooled ``repeats`` rollouts per policy, so that
    runs of any ``repeats`` are corrected from the same episodes per elite. The
    passes draw their keys from ``seed`` and the run's own seed. Only fixed
    descriptors: a learned one's final state is not among what a run keeps.
    """
    archive = run._archive()
    experiment = run.experiment
    descriptor = experiment.descriptor.build(run.env, key=experiment.keys()["descriptor"])
    if descriptor.learned:
        raise FinishedRunError(
            f"{run.directory}: the {experiment.descriptor.name} descriptor is learned, and its final "
            "state is not saved with the archive; only runs of fixed descriptors are re-evaluated"
        )
    scoring = experiment.scorer
    if "repeats" in type(scoring).model_fields:  # one episode per pass, whatever the run pooled
        scoring = scoring.model_copy(update={"repeats": 1})
    scorer = scoring.build(run.env, key=experiment.keys()["start"])
    key = jax.random.fold_in(jax.random.key(seed), experiment.seed)
    result = reevaluate(scorer, descriptor, None, archive, times=times, key=key)
    metrics = result.corrected.metrics(run.env.facts.fitness_offset)
    record = {name: float(value) for name, value in metrics.items()}
    record |= {"descriptor_spread": float(result.descriptor_spread), "times": times, "seed": seed}
    (run.directory / REEVALUATION_FILE).write_text(json.dumps(record, indent=2) + "\n")
    return record


def _rows(genotypes: Genotypes, start: int, stop: int | None = None) -> Genotypes:
    """Row ``start`` of every leaf, or rows ``start:stop`` (keeping the batch axis)."""
    return jax.tree.map(lambda leaf: leaf[start] if stop is None else leaf[start:stop], genotypes)


def load_run(directory: str | Path) -> FinishedRun:
    """The run in ``directory``; a `FinishedRunError` names the file that is missing or bad.

    A MAP-Elites run is finished once it has written ``archive.npz`` (after its
    last generation); ``metrics.csv`` is read as the report reads it.
    """
    # Not at the top: the report's tables load scipy, which `import qdframe` need not.
    from .report import ReportError, read_metrics

    directory = Path(directory)
    experiment = _experiment(directory / "config.json")
    try:
        metrics = read_metrics(_existing(directory / "metrics.csv"))
    except ReportError as error:
        raise FinishedRunError(str(error)) from None
    env = experiment.env.build()
    archive = None
    if experiment.algorithm.keeps_archive:
        path = _existing(
            directory / "archive.npz", "the run did not finish: it writes it after its last generation"
        )
        like = jax.eval_shape(lambda: assemble(experiment, env).state.archive)
        try:
            archive = load_archive(path, like)
        except (
            OSError,
            EOFError,
            KeyError,
            ValueError,
            zipfile.BadZipFile,
        ) as error:  # ValueError: ArchiveFileError
            raise FinishedRunError(f"{path} does not hold this run's archive: {error}") from None
    return FinishedRun(directory, experiment, env, outputs.run_scorer(experiment, env), archive, metrics)


def _existing(path: Path, why: str = "") -> Path:
    if not path.is_file():
        raise FinishedRunError(
            f"{path.parent} is not a finished run: it has no {path.name}{f' ({why})' if why else ''}"
        )
    return path


def _experiment(path: Path) -> Experiment:
    """The validated experiment of ``config.json``."""
    try:
        raw = json.loads(_existing(path).read_text())
    except json.JSONDecodeError as error:
        raise FinishedRunError(f"{path} is not JSON: {error}") from None
    if not isinstance(raw, dict):
        raise FinishedRunError(f"{path} holds no mapping of experiment fields")
    try:
        return Experiment.model_validate(raw)
    except ValidationError as error:
        raise FinishedRunError(f"{path} is not a valid experiment: {error}") from None


def write_elite(run: FinishedRun, elite: ReplayedElite, out: Path) -> list[Path]:
    """Draw ``elite``'s replayed episode into ``out``; the files written (none for a task with neither).

    ``elite-<index>.png``: the arena with its path (Point-Maze, the ant tasks).
    ``elite-<index>.html``: Brax's viewer of the episode (the physics tasks); it
    loads its scripts from the web when opened.
    """
    out.mkdir(parents=True, exist_ok=True)
    written = []
    if outputs.has_arena(run.env):
        picture = out / f"elite-{elite.index}.png"
        title = f"elite {elite.index}: fitness {elite.fitness:.4g}"
        path = outputs.episode_path(elite.rollout)
        plot_arena(run.env.facts.layout, [path], 0, picture, title=title, best_label=f"elite {elite.index}")
        written.append(picture)
    if isinstance(run.env, AbstractBraxTask):
        viewer = out / f"elite-{elite.index}.html"
        if elite.states is None:
            raise FinishedRunError(f"the {run.experiment.scorer.name} scorer does not replay env states")
        viewer.write_text(run.env.viewer(elite.states.pipeline_state))
        written.append(viewer)
    return written
