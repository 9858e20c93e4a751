"""Memory: a compiled chunk's peak per device is said before a run, and what cannot fit is refused."""

import jax
import pytest

from qdframe.cli import main
from qdframe.memory import ProgramMemory, ProgramTooLargeError, check_fits, free_memory_bytes

SMALL = ["batch_size=8", "generations=2", "env.episode_length=20", "archive.centroids=32"]


def test_a_peak_that_fits_is_said_and_one_that_does_not_is_refused():
    devices = jax.devices()
    small = ProgramMemory(arguments=2**20, outputs=2**20, temporaries=2**21, aliased=2**20)
    assert small.peak == 3 * 2**20
    line = check_fits(small, devices, "a 5-generation chunk")
    assert line.startswith(f"memory: 0.00 GiB per device on {len(devices)} cpu device(s) for a 5-generation")
    # CPU devices share the host's RAM: their peaks add up against it
    share = free_memory_bytes() // len(devices) + 2**30
    with pytest.raises(ProgramTooLargeError, match="does not fit; lower batch_size"):
        check_fits(ProgramMemory(arguments=0, outputs=0, temporaries=share, aliased=0), devices, "a chunk")


def test_a_run_prints_its_chunks_memory_before_it_starts(tmp_path, capsys):
    overrides = [argument for value in [*SMALL, "archive.samples=1000"] for argument in ("--set", value)]
    assert main(["run", "pointmaze-custom", *overrides, "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "memory: " in out and "per device on 1 cpu device(s) for a 2-generation chunk" in out
