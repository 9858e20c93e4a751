"""Studies: a grid of methods x tasks x seeds from one YAML file, resumable and splittable into shards.

A study names its methods (a preset or config file, or one per task, with
``set`` overrides), its seeds and an output directory. Every run of the grid goes
to ``<output_dir>/<task>/<method>/seed<k>``; the seeds of one method and task run
side by side as one program (`Experiment.run_seeds`), and ``method.txt`` labels
them for `qdframe report`. Rerunning the study skips the finished runs and
resumes the others from their checkpoints; ``--shard i/n`` runs every n-th run
only, so that a scheduler can spread a study over machines whose output
directories are merged afterwards.

A study with ``records`` also writes each finished run's record
(`qdframe.analysis.run_record`) to ``<records>/<task>/<method>/seed<k>``, a
folder meant to be committed: a run whose record is there counts as finished,
so that a fresh clone goes on from the committed records alone.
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
from ..analysis.run_record import write_record
from ..core.errors import UserError
from ..engine.checkpoint import checkpoints
from ..engine.distributed import barrier, is_writer
from ..experiment import Experiment
from .sources import ConfigError, apply_override, format_validation_error, load_raw, parse_seeds, read_yaml

PLAN = "study.json"
"""The resolved grid, written to the study's output directory: every run's label and config."""

LABEL = "method.txt"


class StudyError(ValueError, UserError):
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
    records: Path | None = Field(
        default=None, description="where each finished run's record goes, to commit (none: no records)"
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

    def run_key(self, seed: int) -> str:
        """The run of ``seed``, as the plan (`PLAN`) and the records name it: ``task/method/seed<k>``."""
        return f"{self.task}/{self.method}/seed{seed}"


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


def select(groups: list[Group], methods: list[str]) -> list[Group]:
    """The groups of ``methods`` only (all for none); an unknown name is a `StudyError` naming the known."""
    known = list(dict.fromkeys(group.method for group in groups))
    unknown = [name for name in methods if name not in known]
    if unknown:
        raise StudyError(f"the study has no method {', '.join(unknown)}; its methods: {', '.join(known)}")
    return [group for group in groups if not methods or group.method in methods]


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
        group.run_key(seed): json.loads(group.experiment.model_dump_json())
        | {"seed": seed, "output_dir": None}
        for group in groups
        for seed in group.seeds
    }


def _recorded(records: Path | None, runs: dict[str, Any]) -> dict[str, Any]:
    """The configs of the ``runs`` that have a record under ``records``, keyed as `PLAN` keys them."""
    if records is None:
        return {}
    found = {}
    for run in runs:
        config = records / run / "config.json"
        if not config.is_file():
            continue
        try:
            found[run] = json.loads(config.read_text()) | {"output_dir": None}
        except (json.JSONDecodeError, TypeError) as error:
            raise StudyError(f"{config} holds no run's config ({error}); restore it from git") from None
    return found


def _changed(new: dict[str, Any], old: dict[str, Any]) -> str:
    """The runs of both ``new`` and ``old`` whose configs compute other runs, listed (empty: none)."""
    changed = sorted(
        run for run in new.keys() & old.keys() if Experiment.model_validate(new[run]).differs_from(old[run])
    )
    return ", ".join(changed[:5]) + (f" and {len(changed) - 5} more" if len(changed) > 5 else "")


def reconcile(output_dir: Path, groups: list[Group], records: Path | None = None) -> None:
    """Refuse a grid whose runs differ from those the output directory planned or ``records`` hold.

    Runs added since (new methods, tasks or seeds) are welcome; a run whose
    config changed is refused, naming it, since its directory or its record
    holds the old one. Every process of a study run checks; the writer records
    the plan once all have read.
    """
    path = output_dir / PLAN
    new = _resolved(groups)
    old = json.loads(path.read_text()) if path.exists() else {}
    changed = _changed(new, old)
    if changed:
        raise StudyError(
            f"{output_dir} holds a study whose runs {changed} had another config; restore the study file, "
            "or give the study another output_dir"
        )
    changed = _changed(new, _recorded(records, new))
    if changed:
        raise StudyError(
            f"{records} holds records of the runs {changed} with another config; restore the study file, "
            "or give the study other records"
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


def run_study(
    spec: StudySpec,
    *,
    part: tuple[int, int] = (0, 1),
    methods: list[str] | None = None,
    parallel: int | None = None,
    progress: bool = True,
) -> list[Group]:
    """Run (this shard of) the study, skipping finished runs and resuming checkpointed ones.

    Returns the groups of this shard (of ``methods`` only, if given). A run is
    finished when its directory or its record says so; a finished run without a
    record is recorded first. Seeds of a group that
    have checkpoints resume together; seeds with neither results nor checkpoints
    start over; ``parallel`` caps how many seeds run as one program, and each
    such program's runs are recorded as soon as it ends.
    """
    groups = shard(select(plan(spec), methods or []), *part)
    reconcile(spec.output_dir, groups, spec.records)
    for group in groups:
        _write_records(spec, group, [seed for seed in group.seeds if _unrecorded(spec, group, seed)])
    total = sum(len(group.seeds) for group in groups)
    todo = [(group, [s for s in group.seeds if not _done(spec, group, s)]) for group in groups]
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
        for chosen, resume in ((resumable, True), (fresh, False)):
            step = parallel or max(1, len(chosen))
            for begin in range(0, len(chosen), step):
                part_seeds = chosen[begin : begin + step]
                group.experiment.run_seeds(part_seeds, progress=False, resume=resume, overwrite=not resume)
                _write_records(spec, group, part_seeds)
                bar.update(len(part_seeds))
    bar.close()
    return groups


def _done(spec: StudySpec, group: Group, seed: int) -> bool:
    """Whether the run of ``seed`` in ``group`` is finished: in its directory, or in its record."""
    places = [group.directory / f"seed{seed}"]
    if spec.records is not None:
        places.append(spec.records / group.run_key(seed))
    return any(finished(place, group.experiment) for place in places)


def _unrecorded(spec: StudySpec, group: Group, seed: int) -> bool:
    """Whether the run of ``seed`` finished in its directory but has no record (its program stopped
    after the run ended and before recording it, as a killed or crashed study can)."""
    if spec.records is None or not finished(group.directory / f"seed{seed}", group.experiment):
        return False
    return not finished(spec.records / group.run_key(seed), group.experiment)


def _write_records(spec: StudySpec, group: Group, seeds: list[int]) -> None:
    """Record the just-finished runs of ``seeds`` (the writer only), if the study keeps records."""
    if spec.records is None or not is_writer():
        return
    for seed in seeds:
        write_record(group.directory / f"seed{seed}", spec.records / group.run_key(seed))


def parse_shard(text: str) -> tuple[int, int]:
    """``i/n`` (``0 <= i < n``) as ``(i, n)``."""
    match = re.fullmatch(r"(\d+)/(\d+)", text)
    if not match or not int(match[1]) < int(match[2]):
        raise ConfigError(f"--shard expects i/n with 0 <= i < n, e.g. 0/4; got {text!r}")
    return int(match[1]), int(match[2])
