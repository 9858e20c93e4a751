"""Loggers: csv required with an output dir, install hints, TensorBoard and W&B against fake packages."""

import csv
import json
import sys
import types
from pathlib import Path

import numpy as np
import pytest
from pydantic import ValidationError

from qdframe import Experiment
from qdframe.app.cli import main
from qdframe.app.study import StudySpec, plan, reconcile
from qdframe.core.protocols import Logger
from qdframe.core.registry import components
from qdframe.engine.metrics_log import RunLog
from qdframe.engine.outputs import claim_output
from qdframe.loggers import MissingPackageError, TensorBoardLoggerConfig, WandbLoggerConfig
from qdframe.loggers._base import scalar_rows
from qdframe.loggers.wandb import run_id

TINY = {
    "env": {"name": "point-maze", "episode_length": 30},
    "policy": {"name": "mlp", "hidden": [8]},
    "descriptor": {"name": "last-position"},
    "archive": {"name": "cvt", "centroids": 16, "samples": 500},
    "batch_size": 8,
    "generations": 4,
    "log_every": 2,
    "checkpoint_every": 2,
}
CSV, TENSORBOARD, WANDB = {"name": "csv"}, {"name": "tensorboard"}, {"name": "wandb"}


class FakeSummaryWriter:
    """tensorboardX's ``SummaryWriter`` as far as the logger uses it, recording what it is told."""

    def __init__(self, logdir, purge_step=None):
        self.logdir, self.purge_step = logdir, purge_step
        self.scalars, self.flushes, self.closed = [], 0, False

    def add_scalar(self, tag, value, global_step):
        self.scalars.append((tag, value, global_step))

    def flush(self):
        self.flushes += 1

    def close(self):
        self.closed = True


class FakeRun:
    """A W&B run as far as the logger uses it."""

    def __init__(self, init):
        self.init, self.logged, self.finished = init, [], False

    def log(self, values, step):
        self.logged.append((step, values))

    def finish(self):
        self.finished = True


@pytest.fixture
def writers(monkeypatch):
    """A fake ``tensorboardX``; the writers made with it, in order."""
    made = []
    module = types.ModuleType("tensorboardX")

    def summary_writer(**options):
        made.append(FakeSummaryWriter(**options))
        return made[-1]

    module.SummaryWriter = summary_writer
    monkeypatch.setitem(sys.modules, "tensorboardX", module)
    return made


@pytest.fixture
def runs(monkeypatch):
    """A fake ``wandb``; the runs made with it, in order."""
    made = []
    module = types.ModuleType("wandb")

    def init(**options):
        made.append(FakeRun(options))
        return made[-1]

    module.init = init
    monkeypatch.setitem(sys.modules, "wandb", module)
    return made


def rows_of(generations, **columns):
    return {"generation": np.asarray(generations)} | {name: np.asarray(v) for name, v in columns.items()}


@pytest.mark.parametrize("name", sorted(components("loggers")))
def test_loggers_implement_the_protocol(name, writers, runs, tmp_path):
    logger = components("loggers")[name]().build(Experiment(), tmp_path)
    assert isinstance(logger, Logger)


def test_an_output_dir_needs_the_csv_logger_and_says_why(tmp_path):
    with pytest.raises(ValidationError) as caught:
        Experiment.model_validate({"output_dir": str(tmp_path), "loggers": [TENSORBOARD]})
    [problem] = caught.value.errors()
    assert problem["loc"] == ("loggers",)
    assert "csv" in problem["msg"] and "metrics.csv" in problem["msg"] and "resume" in problem["msg"]
    assert Experiment.model_validate({"loggers": [TENSORBOARD]}).output_dir is None
    assert [logger.name for logger in Experiment().loggers] == ["csv"]


def test_an_unknown_logger_lists_the_known_ones_and_none_is_given_twice():
    with pytest.raises(ValidationError, match="(?s)loggers.*'csv', 'tensorboard', 'wandb'"):
        Experiment.model_validate({"loggers": [CSV, {"name": "nope"}]})
    with pytest.raises(ValidationError, match="(?s)loggers.*csv given more than once"):
        Experiment.model_validate({"loggers": [CSV, CSV]})


@pytest.mark.parametrize(("config", "module"), [(TENSORBOARD, "tensorboardX"), (WANDB, "wandb")])
def test_a_missing_package_fails_at_build_naming_the_extra_before_anything_is_written(
    config, module, monkeypatch, tmp_path, capsys
):
    monkeypatch.setitem(sys.modules, module, None)
    hint = f"pip install 'qdframe[{config['name']}]'"
    out = tmp_path / "run"
    experiment = Experiment.model_validate(TINY | {"output_dir": str(out), "loggers": [CSV, config]})
    with pytest.raises(MissingPackageError, match=f"{module}.*{hint}".replace("[", r"\[")):
        experiment.run(progress=False)
    assert not out.exists()
    setting = f"loggers=[{{name: csv}}, {{name: {config['name']}}}]"
    assert main(["run", "pointmaze-custom", "--set", setting, "--out", str(out), "--quiet"]) == 2
    assert hint in capsys.readouterr().err and not out.exists()
    assert RunLog(experiment.model_copy(update={"output_dir": None})).loggers == []


def test_scalar_rows_step_at_the_whole_generation_and_leave_missing_values_out():
    rows = {"generation": [0.0, 0.8, 1.6], "max_fitness": [-9.0, -8.0, -7.0], "coverage": [None] * 3}
    assert list(scalar_rows(rows)) == [
        (0, {"max_fitness": -9.0}),
        (0, {"max_fitness": -8.0}),
        (1, {"max_fitness": -7.0}),
    ]


def test_tensorboard_logs_each_column_at_its_generation_and_purges_after_the_checkpoint(writers, tmp_path):
    logger = TensorBoardLoggerConfig().build(Experiment(), tmp_path)
    columns = ("generation", "max_fitness", "coverage")
    logger.start(columns, {})
    logger.log(rows_of([1, 2], max_fitness=[-5.0, -4.0], coverage=[0.1, 0.2]))
    logger.close()
    [fresh] = writers
    assert (fresh.logdir, fresh.purge_step) == (str(tmp_path / "tensorboard"), 0)
    assert fresh.scalars == [
        ("max_fitness", -5.0, 1),
        ("coverage", 0.1, 1),
        ("max_fitness", -4.0, 2),
        ("coverage", 0.2, 2),
    ]
    assert fresh.flushes == 1 and fresh.closed
    resumed = TensorBoardLoggerConfig().build(Experiment(), tmp_path)
    resumed.start(columns, rows_of([1, 2, 3, 4], max_fitness=[-5.0] * 4, coverage=[0.1] * 4))
    assert writers[1].purge_step == 5 and writers[1].scalars == []


def test_wandb_resumes_its_output_dirs_run_logs_at_generations_and_finishes(runs, tmp_path, monkeypatch):
    experiment = Experiment.model_validate({"output_dir": str(tmp_path / "run"), "loggers": [CSV, WANDB]})
    config = WandbLoggerConfig(project="maze", run_name="first")
    logger = config.build(experiment, tmp_path / "run")
    logger.start(("generation", "max_fitness"), {})
    logger.log(rows_of([1, 2], max_fitness=[-5.0, -4.0]))
    logger.close()
    [run] = runs
    assert run.init == {
        "project": "maze",
        "name": "first",
        "id": run_id(tmp_path / "run"),
        "config": json.loads(experiment.model_dump_json()),
        "dir": str(tmp_path / "run"),
        "resume": "allow",
        "reinit": "create_new",
    }
    assert run.logged == [(1, {"max_fitness": -5.0}), (2, {"max_fitness": -4.0})] and run.finished
    monkeypatch.chdir(tmp_path)
    WandbLoggerConfig().build(experiment, Path("run")).start(("generation",), {})
    assert runs[1].init["id"] == run.init["id"] and runs[1].init["name"] == "run"
    assert run_id(tmp_path / "other") != run.init["id"]


def test_another_logger_list_is_the_same_run_for_an_output_dir_and_a_study(tmp_path):
    out = tmp_path / "run"
    out.mkdir()
    experiment = Experiment.model_validate(TINY | {"output_dir": str(out), "loggers": [CSV, TENSORBOARD]})
    written_before_loggers = json.loads(experiment.model_dump_json())
    del written_before_loggers["loggers"]
    (out / "config.json").write_text(json.dumps(written_before_loggers))
    claim_output(experiment, resume=False, overwrite=False)
    study = {"name": "tiny", "output_dir": str(tmp_path / "study"), "seeds": [0]}
    method = {"name": "custom", "config": "pointmaze-custom", "set": {"generations": 2}}
    reconcile(tmp_path / "study", plan(StudySpec.model_validate(study | {"methods": [method]})))
    method["set"] |= {"loggers": [CSV, WANDB]}
    reconcile(tmp_path / "study", plan(StudySpec.model_validate(study | {"methods": [method]})))


@pytest.mark.slow
def test_a_run_logs_every_generation_to_csv_and_tensorboard_and_a_resume_purges_after_it(writers, tmp_path):
    out = tmp_path / "run"
    experiment = Experiment.model_validate(TINY | {"output_dir": str(out), "loggers": [CSV, TENSORBOARD]})
    result = experiment.run(progress=False)
    [writer] = writers
    assert writer.purge_step == 0 and writer.closed
    with (out / "metrics.csv").open() as file:
        written = list(csv.DictReader(file))
    assert [int(row["generation"]) for row in written] == [1, 2, 3, 4]
    logged = {(tag, step): value for tag, value, step in writer.scalars}
    assert {step for _, step in logged} == {1, 2, 3, 4}
    for row in written:
        for column in ("max_fitness", "coverage", "qd_score"):
            assert logged[column, int(row["generation"])] == pytest.approx(float(row[column]))
    np.testing.assert_allclose([logged["max_fitness", g] for g in range(1, 5)], result.metrics["max_fitness"])
    experiment.run(progress=False, resume=True)
    assert writers[1].purge_step == 5 and writers[1].scalars == []
