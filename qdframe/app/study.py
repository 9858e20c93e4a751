"""Studies: a grid of methods x tasks x seeds from one YAML file, resumable and splittable into shards.

A study names its methods (a preset or config file, or one per task, with
``set`` overrides), its seeds and an output directory. Every run of the grid goes
to ``<output_dir>/<task>/<method>/seed<k>``; the seeds of one method and task run
side by side as one program (`Experiment.run_seeds`), and ``method.txt`` labels
them for `qdframe report`. Rerunning the study skips the finished runs and
resumes the others from their checkpoints; ``--shard i/n`` runs every n-th run
only, so that a scheduler can spread a study over machines whose output
directories are merged afterwards.
"""

from __future__ import annotations

import csv
import json
import math
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    PositiveInt,
    ValidationError,
    field_validator,
    model_validator,
)
from tqdm.auto import tqdm

from ..analysis.report import finished as has_results
from ..engine.checkpoint import checkpoints
from ..engine.distributed import barrier, is_writer
from ..experiment import Experiment
from .sources import ConfigError, apply_override, format_validation_error, load_raw, parse_seeds, read_yaml

PLAN = "study.json"
"""The resolved grid, written to the study's output directory: every run's label and config."""

LABEL = "method.txt"


class StudyError(ValueError):
    """A study file that cannot run: an invalid method, or a grid that differs from the one already run."""


class Method(BaseModel):
    """One method of a study: ``config`` for one task, or ``configs`` by task; ``set`` overrides both."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    name: str = Field(pattern=r"^[A-Za-z0-9][A-Za-z0-9._-]*$")
    config: str | None = None
    configs: dict[str, str] | None = None
    set: dict[str, Any] = Field(default_factory=dict, description="dotted path -> value, as --set")
    seeds: list[int] | None = Field(default=None, description="this method's seeds, if not the study's")

    @model_validator(mode="after")
    def _one_source(self) -> Method:
        if (self.config is None) == (self.configs is None):
            raise ValueError("give either config (one task) or configs (a config per task)")
        return self

    @field_validator("seeds", mode="before")
    @classmethod
    def _seed_text(cls, seeds: Any) -> Any:
        return parse_seeds(seeds) if isinstance(seeds, str) else seeds


class StudySpec(BaseModel):
    """A study file: its methods, seeds (``0-9`` or a list) and output directory."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    name: str
    output_dir: Path
    seeds: list[int]
    methods: list[Method] = Field(min_length=1)
    checkpoints: PositiveInt = Field(
        default=10, description="checkpoints per QD run that sets none (so that a killed study resumes)"
    )

    @field_validator("seeds", mode="before")
    @classmethod
    def _seed_text(cls, seeds: Any) -> Any:
        return parse_seeds(str(seeds)) if isinstance(seeds, str | int) else seeds

    @model_validator(mode="after")
    def _unique_methods(self) -> StudySpec:
        names = [method.name for method in self.methods]
        repeated = sorted({name for name in names if names.count(name) > 1})
        if repeated:
            raise ValueError(f"method names must be unique; repeated: {', '.join(repeated)}")
        return self

    @classmethod
    def from_file(cls, path: str | Path) -> StudySpec:
        """Load and validate a study's YAML file; a file that cannot be read is a `ConfigError`."""
        try:
            text = Path(path).read_text()
        except OSError as error:
            raise ConfigError(f"cannot read the study file {path}: {error.strerror}") from None
        return cls.model_validate(read_yaml(text, path))


@dataclass(frozen=True)
class Group:
    """One method on one task: the experiment (its seed and output directory aside) and its seeds."""

    method: str
    task: str
    experiment: Experiment
    seeds: tuple[int, ...]

    @property
    def directory(self) -> Path:
        """Where its seeds' run directories go."""
        return self.experiment.output_dir


def plan(spec: StudySpec) -> list[Group]:
    """The study's grid, each method on each of its tasks, validated before anything runs.

    An invalid config fails with the method, the task and the field's path.
    """
    groups = []
    for method in spec.methods:
        sources = {None: method.config} if method.configs is None else method.configs
        for task, source in sources.items():
            raw = load_raw(source)
            for path, value in method.set.items():
                apply_override(raw, f"{path}={json.dumps(value)}")
            try:
                experiment = Experiment.model_validate(raw)
                task = task or experiment.env.name
                directory = spec.output_dir / task / method.name
                every = _checkpoint_every(experiment, spec.checkpoints)
                experiment = experiment.replace(output_dir=directory, checkpoint_every=every)
            except ValidationError as error:
                where = f"{method.name}" + ("" if task is None else f" on {task}")
                raise StudyError(f"method {where} ({source}): {format_validation_error(error)}") from error
            seeds = tuple(method.seeds if method.seeds is not None else spec.seeds)
            groups.append(Group(method=method.name, task=task, experiment=experiment, seeds=seeds))
    return groups


def _checkpoint_every(experiment: Experiment, count: int) -> int | None:
    """Its ``checkpoint_every``, or about ``count`` checkpoints for a MAP-Elites run that sets none."""
    if experiment.algorithm.name != "map-elites" or experiment.checkpoint_every is not None:
        return experiment.checkpoint_every
    return experiment.log_every * max(1, math.ceil(experiment.generations / (count * experiment.log_every)))


def shard(groups: list[Group], index: int, count: int) -> list[Group]:
    """The ``index``-th of ``count`` disjoint parts: every ``count``-th run of the grid, in grid order."""
    runs = [(group, seed) for group in groups for seed in group.seeds]
    mine = {(group.method, group.task, seed) for group, seed in runs[index::count]}
    parts = []
    for group in groups:
        seeds = tuple(seed for seed in group.seeds if (group.method, group.task, seed) in mine)
        if seeds:
            parts.append(Group(group.method, group.task, group.experiment, seeds))
    return parts


def _resolved(groups: list[Group]) -> dict[str, Any]:
    """Every run's config, keyed ``task/method/seed<k>``, as `PLAN` records it."""
    return {
        f"{group.task}/{group.method}/seed{seed}": json.loads(group.experiment.model_dump_json())
        | {"seed": seed, "output_dir": None}
        for group in groups
        for seed in group.seeds
    }


def reconcile(output_dir: Path, groups: list[Group]) -> None:
    """Refuse a grid whose runs differ from those the output directory already planned; record it.

    Runs added since (new methods, tasks or seeds) are welcome; a run whose
    config changed is refused, naming it, since its directory holds the old one.
    Every process of a study run checks; the writer records once all have read.
    """
    path = output_dir / PLAN
    new = _resolved(groups)
    old = json.loads(path.read_text()) if path.exists() else {}
    changed = sorted(
        run for run in new.keys() & old.keys() if Experiment.model_validate(new[run]).differs_from(old[run])
    )
    if changed:
        shown = ", ".join(changed[:5]) + (f" and {len(changed) - 5} more" if len(changed) > 5 else "")
        raise StudyError(
            f"{output_dir} holds a study whose runs {shown} had another config; restore the study file, "
            "or give the study another output_dir"
        )
    barrier(f"read {path}")
    if is_writer():
        output_dir.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(old | new, indent=2, sort_keys=True))


def finished(run_dir: Path, experiment: Experiment) -> bool:
    """Whether a run directory holds a finished run: its final files and its last generation logged."""
    if not has_results(run_dir):
        return False
    with (run_dir / "metrics.csv").open() as file:
        rows = list(csv.DictReader(file))
    return bool(rows) and float(rows[-1]["generation"]) >= experiment.generations


def run_study(spec: StudySpec, *, part: tuple[int, int] = (0, 1), progress: bool = True) -> list[Group]:
    """Run (this shard of) the study, skipping finished runs and resuming checkpointed ones.

    Returns the groups of this shard. Seeds of a group that have checkpoints resume
    together; seeds with neither results nor checkpoints start over.
    """
    groups = shard(plan(spec), *part)
    reconcile(spec.output_dir, groups)
    total = sum(len(group.seeds) for group in groups)
    todo = [
        (group, [s for s in group.seeds if not finished(group.directory / f"seed{s}", group.experiment)])
        for group in groups
    ]
    bar = tqdm(total=total, initial=total - sum(len(s) for _, s in todo), disable=not progress, unit="run")
    bar.set_description(spec.name)
    for group, seeds in todo:
        if not seeds:
            continue
        if is_writer():
            group.directory.mkdir(parents=True, exist_ok=True)
            (group.directory / LABEL).write_text(group.method + "\n")
        resumable = [s for s in seeds if checkpoints(group.directory / f"seed{s}")]
        fresh = [s for s in seeds if s not in resumable]
        bar.set_postfix(run=f"{group.task}/{group.method}")
        if resumable:
            group.experiment.run_seeds(resumable, progress=False, resume=True)
            bar.update(len(resumable))
        if fresh:
            group.experiment.run_seeds(fresh, progress=False, overwrite=True)
            bar.update(len(fresh))
    bar.close()
    return groups


def parse_shard(text: str) -> tuple[int, int]:
    """``i/n`` (``0 <= i < n``) as ``(i, n)``."""
    match = re.fullmatch(r"(\d+)/(\d+)", text)
    if not match or not int(match[1]) < int(match[2]):
        raise ConfigError(f"--shard expects i/n with 0 <= i < n, e.g. 0/4; got {text!r}")
    return int(match[1]), int(match[2])
