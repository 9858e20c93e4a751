"""Memory: a run says its compiled chunk's peak per device beside the free memory, and refuses a misfit."""

import jax
import pytest

from qdframe.app.cli import main
from qdframe.engine.memory import OutOfMemoryError, ProgramMemory, check_fits, free_memory_bytes, memory_line

SMALL = ["batch_size=8", "generations=2", "env.episode_length=20", "archive.centroids=32"]


def test_the_line_gives_the_peak_per_device_and_the_free_memory():
    devices = jax.devices()
    small = ProgramMemory(arguments=2**20, outputs=2**20, temporaries=2**31, aliased=2**20)
    assert small.peak == 2**31 + 2**20
    line = memory_line(small, devices, "a 5-generation chunk")
    assert line.startswith(f"memory: 2.00 GiB per device on {len(devices)} cpu device(s) for a 5-generation")
    assert "temporaries 2.00 GiB" in line and line.endswith("free in host RAM")


@pytest.mark.slow
def test_a_run_prints_its_chunks_memory(tmp_path, capsys):
    overrides = [argument for value in [*SMALL, "archive.samples=1000"] for argument in ("--set", value)]
    assert main(["run", "pointmaze-custom", *overrides, "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "memory: " in out and "per device on 1 cpu device(s) for a 2-generation chunk" in out


def test_a_chunk_that_does_not_fit_is_refused_before_it_runs(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr("qdframe.engine.memory._host_available_bytes", lambda: 2**20)
    overrides = [argument for value in [*SMALL, "archive.samples=1000"] for argument in ("--set", value)]
    assert main(["run", "pointmaze-custom", *overrides, "--out", str(tmp_path)]) == 2
    error = capsys.readouterr().err
    assert "a 2-generation chunk needs" in error and "0.00 GiB free in host RAM" in error
    assert "lower batch_size" in error
    assert not (tmp_path / "metrics.csv").exists()  # refused before the first generation ran


def test_an_accelerator_without_a_memory_limit_is_not_refused(monkeypatch):
    """A device whose ``memory_stats`` lacks ``bytes_limit`` has unknown free memory, not none."""
    device = jax.devices()[0]
    monkeypatch.setattr(type(device), "platform", property(lambda self: "gpu"))
    monkeypatch.setattr(type(device), "memory_stats", lambda self: {"bytes_in_use": 2**20})
    huge = ProgramMemory(arguments=2**40, outputs=0, temporaries=0, aliased=0)
    check_fits(huge, [device], "a 5-generation chunk")
    assert memory_line(huge, [device], "a 5-generation chunk").endswith("free memory unknown per device")
    assert free_memory_bytes() > 0  # the host's RAM stands in for the unknown
    monkeypatch.setattr(type(device), "memory_stats", lambda self: {"bytes_limit": 2**30, "bytes_in_use": 0})
    with pytest.raises(OutOfMemoryError, match="1.00 GiB free per device"):
        check_fits(huge, [device], "a 5-generation chunk")
