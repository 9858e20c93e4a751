"""Several processes as one run: two CPU processes on localhost find the one-process archive, and resume.

Each process is a ``qdframe run`` of its own with one CPU device, the two joined
by ``--coordinator``; gloo carries their collectives. Each runs in a working
directory of its own, so that what process 1 writes would show in its own.
"""

import contextlib
import csv
import os
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from compiling import OLDER_EMITTERS

from qdframe.app.cli import main

SETTINGS = (
    "algorithm.name=map-elites",
    "algorithm.devices=all",
    "batch_size=8",
    "generations=10",
    "log_every=5",
    "checkpoint_every=5",
    "env.episode_length=50",
    "descriptor.bins=16",
    "descriptor.samples=500",
    "archive.centroids=32",
)
TIMEOUT = 300
"""Seconds both processes of a run may take together; a hang fails the test instead of blocking it."""


def arguments(*extra: str) -> list[str]:
    """``qdframe run``'s arguments for the small Point-Maze run, into ``run`` in the working directory."""
    command = ["run", "pointmaze-occupancy", "--out", "run", "--quiet", "--no-compile-cache", *extra]
    for setting in SETTINGS:
        command += ["--set", setting]
    return command


def free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("localhost", 0))
        return probe.getsockname()[1]


def without_cluster() -> dict[str, str]:
    """This environment without what a cluster scheduler sets, and with one CPU device per process.

    The processes compile as the tests do (`compiling`), so that their archive is
    the one the run alone in the test's process finds.
    """
    cluster = ("SLURM_", "OMPI_", "PMI_", "JAX_COORDINATOR", "JAX_NUM_PROCESSES", "JAX_PROCESS_ID")
    kept = {name: value for name, value in os.environ.items() if not name.startswith(cluster)}
    flags = f"--xla_force_host_platform_device_count=1 {OLDER_EMITTERS}"
    return kept | {"XLA_FLAGS": flags, "JAX_PLATFORMS": "cpu"}


def python(directory: Path, *command: str) -> subprocess.Popen:
    """``python *command`` in ``directory``, its output (and errors) piped."""
    return subprocess.Popen(
        [sys.executable, *command],
        cwd=directory,
        env=without_cluster(),
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )


def finish(processes: list[subprocess.Popen]) -> list[str]:
    """The outputs of ``processes`` once all have ended, within `TIMEOUT` seconds (else they are killed)."""
    deadline = time.monotonic() + TIMEOUT
    try:
        return [process.communicate(timeout=max(1, deadline - time.monotonic()))[0] for process in processes]
    finally:
        for process in processes:
            process.kill()


def join_two(directories: list[Path], *command: str) -> list[str]:
    """``python *command`` as processes 0 and 1 of one run, each in its directory; their outputs.

    Each gets ``--coordinator HOST:PORT --num-processes 2 --process-id I`` after ``command``.
    """
    joined = ["--coordinator", f"localhost:{free_port()}", "--num-processes", "2", "--process-id"]
    processes = [
        python(directory, *command, *joined, str(index)) for index, directory in enumerate(directories)
    ]
    outputs = finish(processes)
    for process, output in zip(processes, outputs, strict=True):
        assert process.returncode == 0, output
    return outputs


def metrics(run: Path) -> list[dict[str, str]]:
    with (run / "metrics.csv").open() as handle:
        return list(csv.DictReader(handle))


def assert_same_archive(one: Path, other: Path) -> None:
    with np.load(one / "archive.npz") as a, np.load(other / "archive.npz") as b:
        assert sorted(a.files) == sorted(b.files)
        for name in a.files:
            np.testing.assert_array_equal(a[name], b[name], err_msg=name, strict=True)


GATHER = """
import sys
import jax
import numpy as np
from jax.sharding import Mesh, NamedSharding, PartitionSpec
from qdframe.engine.distributed import initialize, local
initialize(sys.argv[2], int(sys.argv[4]), int(sys.argv[6]))
mesh = Mesh(np.asarray(jax.devices()), ("process",))
values = np.arange(6.0).reshape(2, 3)
rows = NamedSharding(mesh, PartitionSpec("process"))
split = jax.make_array_from_callback(values.shape, rows, values.__getitem__)
whole = jax.device_put(values, NamedSharding(mesh, PartitionSpec()))
assert not split.is_fully_addressable and not whole.is_fully_addressable
np.testing.assert_array_equal(local(split), values)
np.testing.assert_array_equal(local(whole), values)
print("same")
"""
"""Each process puts its row of an array split over both, then takes all of it (and of a replicated one)."""


@pytest.mark.slow
def test_each_process_takes_the_whole_of_an_array_split_over_processes(tmp_path):
    outputs = join_two([tmp_path, tmp_path], "-c", GATHER)
    assert [output.splitlines()[-1] for output in outputs] == ["same", "same"]


@pytest.fixture(scope="module")
def runs(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """The run alone on the session's two CPU devices, and as two processes of one device each."""
    alone, first, second = (tmp_path_factory.mktemp(name) for name in ("alone", "process0", "process1"))
    with contextlib.chdir(alone):
        assert main(arguments()) == 0
    outputs = join_two([first, second], "-m", "qdframe", *arguments())
    assert outputs[0].splitlines()[-3:] == outputs[1].splitlines()[-3:]  # the same best fitness
    return {"alone": alone / "run", "process0": first, "process1": second}


@pytest.mark.slow
def test_two_processes_find_the_archive_of_one_and_only_process_0_writes(runs):
    assert_same_archive(runs["alone"], runs["process0"] / "run")
    columns = [name for name in metrics(runs["alone"])[0] if name != "seconds"]
    rows = [[row[name] for name in columns] for row in metrics(runs["process0"] / "run")]
    assert rows == [[row[name] for name in columns] for row in metrics(runs["alone"])]
    assert list(runs["process1"].iterdir()) == []


@pytest.mark.slow
def test_both_processes_resume_from_the_checkpoint_they_share(runs):
    run = runs["process0"] / "run"
    before = metrics(run)
    (run / "checkpoints" / "generation-000000010.npz").unlink()
    (run / "archive.npz").unlink()
    (runs["process1"] / "run").symlink_to(run)  # a filesystem both processes share
    join_two([runs["process0"], runs["process1"]], "-m", "qdframe", *arguments("--resume"))
    assert_same_archive(runs["alone"], run)
    after = metrics(run)
    assert [row["generation"] for row in after] == [str(generation) for generation in range(1, 11)]
    # Generations 1-5 come from the checkpoint, times and all; 6-10 ran again.
    assert after[:5] == before[:5] and after[5]["seconds"] != before[5]["seconds"]


@pytest.mark.parametrize(
    ("flags", "message"),
    [
        (["--coordinator", "localhost:1"], "go together"),
        (["--coordinator", "localhost:1", "--num-processes", "2", "--process-id", "2"], "0..1"),
        (["--coordinator", "localhost:1", "--num-processes", "0", "--process-id", "0"], "at least 1"),
    ],
)
def test_flags_that_cannot_join_processes_exit_with_one_line(flags, message, capsys):
    assert main(["run", "pointmaze-occupancy", *flags]) == 2
    error = capsys.readouterr().err
    assert error.startswith("error: ") and message in error and error.count("\n") == 1


@pytest.mark.slow
def test_distributed_without_a_cluster_exits_with_one_line(tmp_path):
    process = python(tmp_path, "-m", "qdframe", "run", "pointmaze-occupancy", "--distributed")
    [output] = finish([process])
    assert process.returncode == 2, output
    assert output.startswith("error: cannot join the other processes") and output.count("\n") == 1
    assert list(tmp_path.iterdir()) == []
