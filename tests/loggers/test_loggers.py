"""Loggers: csv needed with an output dir, install hints, TensorBoard and W&B (offline) read from files."""

import csv
import json
import struct
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from pydantic import ValidationError
from tensorboardX.proto.event_pb2 import Event, SessionLog
from wandb.proto import wandb_internal_pb2 as wandb_pb

from qdframe import Experiment
from qdframe.app.cli import main
from qdframe.app.study import StudySpec, plan, reconcile
from qdframe.core.protocols import Logger
from qdframe.core.registry import components
from qdframe.core.results import RunOptions
from qdframe.engine.metrics_log import RunLog
from qdframe.engine.outputs import claim_output
from qdframe.loggers import MissingPackageError, TensorBoardLoggerConfig, WandbLoggerConfig
from qdframe.loggers._base import scalar_rows
from qdframe.loggers.wandb import run_id

from tiny import TINY as BASE

TINY = BASE | {"checkpoint_every": 2}
CSV, TENSORBOARD, WANDB = {"name": "csv"}, {"name": "tensorboard"}, {"name": "wandb"}


def tensorboard_events(logdir: Path) -> list[list[Event]]:
    """The events of each tensorboardX file in ``logdir``, oldest file first, read from its records.

    A record is the data's length (8 bytes), a checksum (4), the data (an ``Event``) and a checksum (4).
    """
    files = []
    for path in sorted(logdir.glob("events.out.tfevents.*"), key=lambda path: path.stat().st_mtime_ns):
        data, position, events = path.read_bytes(), 0, []
        while position < len(data):
            (length,) = struct.unpack("<Q", data[position : position + 8])
            events.append(Event.FromString(data[position + 12 : position + 12 + length]))
            position += 16 + length
        files.append(events)
    return files


def scalars(events: list[Event]) -> list[tuple[str, float, int]]:
    return [(value.tag, value.simple_value, event.step) for event in events for value in event.summary.value]


def purge_steps(events: list[Event]) -> list[int]:
    """The steps from which TensorBoard hides older events (tensorboardX's ``purge_step``)."""
    return [event.step for event in events if event.session_log.status == SessionLog.START]


def wandb_records(run_directory: Path, timeout: float = 60.0) -> list[wandb_pb.Record]:
    """The records of a finished offline W&B run, read from its ``.wandb`` file.

    W&B's service writes the file in its own process and may still be writing after
    ``finish`` returns (on a loaded CI machine the file had no run record yet), so this reads again
    until the last record is the run's exit, for at most ``timeout`` seconds.
    """
    deadline = time.monotonic() + timeout
    while True:
        records = [record for path in run_directory.glob("*.wandb") for record in read_records(path)]
        if (records and records[-1].WhichOneof("record_type") == "exit") or time.monotonic() > deadline:
            return records
        time.sleep(0.1)


def read_records(path: Path) -> list[wandb_pb.Record]:
    """The whole records in a ``.wandb`` file: a 7-byte header, then 32 KiB blocks of chunks,
    each behind a 7-byte header (checksum, length, kind: 1 whole, 2 first, 3 middle, 4 last
    part of a record)."""
    data, position, records, pending = path.read_bytes(), 7, [], b""
    while position + 7 <= len(data):
        room = 32768 - position % 32768
        _, length, kind = struct.unpack("<IHB", data[position : position + 7])
        if room < 7 or (kind, length) == (0, 0):  # the rest of the block is padding
            position += room
            continue
        if position + 7 + length > len(data):  # a chunk still being written
            break
        pending += data[position + 7 : position + 7 + length]
        position += 7 + length
        if kind in (1, 4):
            records.append(wandb_pb.Record.FromString(pending))
            pending = b""
    return records


def wandb_history(records: list[wandb_pb.Record]) -> list[tuple[int, dict[str, float]]]:
    """Each logged row as (step, values), W&B's own columns (``_step``, ``_runtime``, ...) left out."""
    rows = []
    for record in records:
        if record.WhichOneof("record_type") == "history":
            items = record.history.item
            values = {item.key or "/".join(item.nested_key): json.loads(item.value_json) for item in items}
            rows.append((values["_step"], {k: v for k, v in values.items() if not k.startswith("_")}))
    return rows


@pytest.fixture
def offline_wandb(monkeypatch, tmp_path):
    """W&B in offline mode: runs are written to their ``dir`` and nothing leaves the machine."""
    monkeypatch.setenv("WANDB_MODE", "offline")
    monkeypatch.setenv("WANDB_SILENT", "true")
    for setting in ("WANDB_CONFIG_DIR", "WANDB_CACHE_DIR", "WANDB_DATA_DIR"):
        monkeypatch.setenv(setting, str(tmp_path / "wandb-home"))


def rows_of(generations, **columns):
    return {"generation": np.asarray(generations)} | {name: np.asarray(v) for name, v in columns.items()}


@pytest.mark.parametrize("name", sorted(components("loggers")))
def test_loggers_implement_the_protocol(name, tmp_path):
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


def test_tensorboard_logs_each_column_at_its_generation_and_purges_after_the_checkpoint(tmp_path):
    logger = TensorBoardLoggerConfig().build(Experiment(), tmp_path)
    columns = ("generation", "max_fitness", "coverage")
    logger.start(columns, {})
    logger.log(rows_of([1, 2], max_fitness=[-5.0, -4.0], coverage=[0.125, 0.25]))
    logger.close()
    resumed = TensorBoardLoggerConfig().build(Experiment(), tmp_path)
    resumed.start(columns, rows_of([1, 2, 3, 4], max_fitness=[-5.0] * 4, coverage=[0.125] * 4))
    resumed.close()
    fresh, again = tensorboard_events(tmp_path / "tensorboard")
    assert purge_steps(fresh) == [0] and purge_steps(again) == [5]
    assert scalars(fresh) == [
        ("max_fitness", -5.0, 1),
        ("coverage", 0.125, 1),
        ("max_fitness", -4.0, 2),
        ("coverage", 0.25, 2),
    ]
    assert scalars(again) == []


def test_wandb_resumes_its_output_dirs_run_logs_at_generations_and_finishes(
    offline_wandb, tmp_path, monkeypatch
):
    out = tmp_path / "run"
    experiment = Experiment.model_validate({"output_dir": str(out), "loggers": [CSV, WANDB]})
    logger = WandbLoggerConfig(project="maze", run_name="first").build(experiment, out)
    logger.start(("generation", "max_fitness"), {})
    assert dict(logger.run.config) == json.loads(experiment.model_dump_json())
    logger.log(rows_of([1, 2], max_fitness=[-5.0, -4.0]))
    logger.close()
    [directory] = (out / "wandb").glob(f"offline-run-*-{run_id(out)}")
    records = wandb_records(directory)
    [run] = [record.run for record in records if record.WhichOneof("record_type") == "run"]
    assert (run.run_id, run.project, run.display_name) == (run_id(out), "maze", "first")
    assert wandb_history(records) == [(1, {"max_fitness": -5.0}), (2, {"max_fitness": -4.0})]
    assert records[-1].WhichOneof("record_type") == "exit"  # finished
    monkeypatch.chdir(tmp_path)
    again = WandbLoggerConfig().build(experiment, Path("run"))
    again.start(("generation",), {})
    assert (again.run.id, again.run.name) == (run_id(out), "run")
    again.close()
    assert run_id(tmp_path / "other") != run_id(out)


def test_another_logger_list_is_the_same_run_for_an_output_dir_and_a_study(tmp_path):
    out = tmp_path / "run"
    out.mkdir()
    experiment = Experiment.model_validate(TINY | {"output_dir": str(out), "loggers": [CSV, TENSORBOARD]})
    written_before_loggers = json.loads(experiment.model_dump_json())
    del written_before_loggers["loggers"]
    (out / "config.json").write_text(json.dumps(written_before_loggers))
    claim_output(experiment, RunOptions())
    study = {"name": "tiny", "output_dir": str(tmp_path / "study"), "seeds": [0]}
    method = {"name": "custom", "config": "pointmaze-custom", "set": {"generations": 2}}
    reconcile(tmp_path / "study", plan(StudySpec.model_validate(study | {"methods": [method]})))
    method["set"] |= {"loggers": [CSV, WANDB]}
    reconcile(tmp_path / "study", plan(StudySpec.model_validate(study | {"methods": [method]})))


@pytest.mark.slow
def test_a_run_logs_every_generation_to_csv_and_tensorboard_and_a_resume_purges_after_it(tmp_path):
    out = tmp_path / "run"
    experiment = Experiment.model_validate(TINY | {"output_dir": str(out), "loggers": [CSV, TENSORBOARD]})
    result = experiment.run(progress=False)
    experiment.run(progress=False, resume=True)
    fresh, resumed = tensorboard_events(out / "tensorboard")
    assert purge_steps(fresh) == [0] and purge_steps(resumed) == [5] and scalars(resumed) == []
    with (out / "metrics.csv").open() as file:
        written = list(csv.DictReader(file))
    assert [int(row["generation"]) for row in written] == [1, 2, 3, 4]
    logged = {(tag, step): value for tag, value, step in scalars(fresh)}
    assert {step for _, step in logged} == {1, 2, 3, 4}
    for row in written:
        for column in ("max_fitness", "coverage", "qd_score"):
            assert logged[column, int(row["generation"])] == pytest.approx(float(row[column]))
    np.testing.assert_allclose([logged["max_fitness", g] for g in range(1, 5)], result.metrics["max_fitness"])
