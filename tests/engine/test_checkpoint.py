"""Runs that survive: checkpoints, exact resume after SIGKILL or a corrupt file, guarded outputs."""

import csv
import os
import shutil
import signal
import subprocess
import sys
import time

import jax
import jax.numpy as jnp
import numpy as np
import pytest
import yaml

from qdframe import Experiment, QDState
from qdframe.app.cli import main
from qdframe.engine.checkpoint import ResumeError, checkpoints, load_latest, save_checkpoint
from qdframe.engine.outputs import OutputDirectoryError
from qdframe.nn.replay import ReplayBuffer

from helpers import cvt_archive
from tiny import TINY as BASE

TINY = BASE | {"generations": 8, "checkpoint_every": 2, "checkpoint_keep": 3}

TINY_AURORA = TINY | {
    "descriptor": {"name": "autoencoder", "epochs": 3, "late_epochs": 1, "late_after": 100, "batch_size": 8},
    "archive": {"name": "unstructured", "capacity": 32, "control_every": 2},
}
"""AURORA: the encoder, its optimizer and the archive's threshold are part of the state too."""


def metrics_without_time(out):
    with (out / "metrics.csv").open() as file:
        rows = list(csv.DictReader(file))
    return [{name: value for name, value in row.items() if name != "seconds"} for row in rows]


def archive_arrays(out):
    with np.load(out / "archive.npz") as data:
        return {name: data[name] for name in data.files}


def assert_same_run(one, other):
    assert metrics_without_time(one) == metrics_without_time(other)
    first, second = archive_arrays(one), archive_arrays(other)
    assert first.keys() == second.keys()
    for name in first:
        np.testing.assert_array_equal(first[name], second[name], err_msg=name)


def test_checkpoint_every_must_fall_on_chunk_ends():
    with pytest.raises(ValueError, match="(?s)checkpoint_every.*multiple of log_every"):
        Experiment.model_validate(TINY | {"checkpoint_every": 3})


def test_a_checkpoint_of_an_older_state_layout_is_skipped_with_a_clear_warning(tmp_path):
    # Replay buffers gained ``truncations``: a checkpoint written before has no such array.
    state = QDState(
        archive=cvt_archive(jnp.eye(2), {"w": jnp.zeros(3)}),
        emitter_state=ReplayBuffer(4, 2, 1),
        descriptor_state=None,
        key=jax.random.key(0),
        generation=jnp.asarray(2, jnp.int32),
    )
    path = save_checkpoint(tmp_path, state, {"generation": np.arange(1, 3)}, keep=1)
    with np.load(path) as data:
        old = {name: data[name] for name in data.files if not name.endswith("/truncations")}
    np.savez(path, **old)
    match = "skipping unreadable checkpoint.*no arrays for emitter_state/data/truncations.*another layout"
    with pytest.warns(UserWarning, match=match):
        assert load_latest(tmp_path, state, ("generation",)) is None


@pytest.mark.slow
@pytest.mark.parametrize("tiny", [TINY, TINY_AURORA], ids=["last-position", "aurora"])
def test_a_run_stopped_after_a_broken_checkpoint_resumes_to_the_very_same_result(tmp_path, tiny):
    """As a kill leaves a run: newer rows than its newest readable checkpoint, no results."""
    whole, broken = tmp_path / "whole", tmp_path / "broken"
    experiment = Experiment.model_validate(tiny | {"output_dir": str(broken)})
    experiment.run(progress=False)
    shutil.copytree(broken, whole)
    kept = checkpoints(broken)
    assert [path.name for path in kept] == [f"generation-00000000{g}.npz" for g in (4, 6, 8)]
    kept[-1].write_bytes(kept[-1].read_bytes()[:200])
    (broken / "archive.npz").unlink()
    with pytest.warns(UserWarning, match="skipping unreadable checkpoint.*generation-000000008"):
        result = experiment.run(progress=False, resume=True)
    assert result.metrics["generation"].tolist() == list(range(1, 9))
    assert_same_run(whole, broken)
    # the resumed process's time adds to the time the run had taken up to its checkpoint
    assert np.all(np.diff(result.metrics["seconds"]) >= 0)


@pytest.mark.slow
def test_a_run_killed_mid_way_resumes_to_the_very_same_result(tmp_path):
    """A real SIGKILL; the later runs load the first run's compiled programs, which must change nothing."""
    config = tmp_path / "config.yaml"
    config.write_text(yaml.safe_dump(TINY | {"generations": 400, "checkpoint_every": 4, "log_every": 2}))
    cache = tmp_path / "compiled"

    def command(out, *extra):
        return [
            *(sys.executable, "-m", "qdframe", "run", str(config), "--out", str(out), "--quiet"),
            *("--compile-cache", str(cache), *extra),
        ]

    whole, killed = tmp_path / "whole", tmp_path / "killed"
    subprocess.run(command(whole), check=True, capture_output=True)
    assert any(cache.iterdir())
    process = subprocess.Popen(command(killed), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + 300
    while not any(int(path.stem[-9:]) >= 40 for path in checkpoints(killed)):
        assert process.poll() is None, "the run ended before it could be killed"
        assert time.monotonic() < deadline
        time.sleep(0.05)
    os.kill(process.pid, signal.SIGKILL)
    process.wait()
    assert not (killed / "archive.npz").exists()
    done = int(checkpoints(killed)[-1].stem[-9:])
    assert done < 400
    subprocess.run(command(killed, "--resume"), check=True, capture_output=True)
    assert_same_run(whole, killed)


@pytest.mark.slow
def test_an_output_directory_holding_another_run_is_not_overwritten_without_asking(tmp_path):
    out = tmp_path / "run"
    Experiment.model_validate(TINY | {"output_dir": str(out)}).run(progress=False)
    other = Experiment.model_validate(TINY | {"output_dir": str(out), "batch_size": 16})
    with pytest.raises(OutputDirectoryError, match="different run.*batch_size.*--overwrite"):
        other.run(progress=False)
    same = Experiment.model_validate(TINY | {"output_dir": str(out)})
    with pytest.raises(OutputDirectoryError, match="--resume"):
        same.run(progress=False)
    other.run(progress=False, overwrite=True)
    assert metrics_without_time(out)[0]["generation"] == "1"
    with pytest.raises(OutputDirectoryError, match="no run to resume"):
        Experiment.model_validate(TINY | {"output_dir": str(tmp_path / "empty")}).run(
            progress=False, resume=True
        )


@pytest.mark.slow
def test_seeds_run_together_resume_from_the_newest_generation_they_all_have(tmp_path):
    experiment = Experiment.model_validate(TINY | {"output_dir": str(tmp_path)})
    first = experiment.run_seeds([0, 1], parallel=2, progress=False)
    newest = checkpoints(tmp_path / "seed1")[-1]
    newest.write_bytes(b"")
    with pytest.warns(UserWarning, match="skipping unreadable checkpoint"):
        again = experiment.run_seeds([0, 1], parallel=2, progress=False, resume=True)
    for before, after in zip(first, again, strict=True):
        np.testing.assert_array_equal(before.metrics["max_fitness"], after.metrics["max_fitness"])
        np.testing.assert_array_equal(before.state.archive.fitness, after.state.archive.fitness)


def files_of(directory):
    return {path.relative_to(directory): path.read_bytes() for path in directory.rglob("*") if path.is_file()}


@pytest.mark.slow
def test_a_resume_without_a_readable_checkpoint_stops_in_one_line_and_changes_nothing(tmp_path, capsys):
    config = tmp_path / "config.yaml"
    config.write_text(yaml.safe_dump({k: v for k, v in TINY.items() if k != "checkpoint_every"}))
    out = tmp_path / "run"
    assert main(["run", str(config), "--out", str(out), "--quiet"]) == 0
    before = files_of(out)
    capsys.readouterr()
    assert main(["run", str(config), "--out", str(out), "--quiet", "--resume"]) == 2
    error = capsys.readouterr().err.strip()
    assert error.startswith("error: cannot resume: no readable checkpoint in") and "\n" not in error
    assert files_of(out) == before


@pytest.mark.slow
def test_seeds_without_a_checkpoint_in_common_refuse_to_resume_and_keep_their_files(tmp_path):
    experiment = Experiment.model_validate(TINY | {"output_dir": str(tmp_path), "checkpoint_keep": 2})
    experiment.run_seeds([0, 1], parallel=2, progress=False)
    # seed 0 keeps only generation 8, seed 1 only generation 6
    (seed0_6, _), (_, seed1_8) = checkpoints(tmp_path / "seed0"), checkpoints(tmp_path / "seed1")
    seed0_6.unlink()
    seed1_8.unlink()
    before = files_of(tmp_path)
    with pytest.raises(ResumeError, match="no readable checkpoint of one generation in common"):
        experiment.run_seeds([0, 1], parallel=2, progress=False, resume=True)
    assert files_of(tmp_path) == before
