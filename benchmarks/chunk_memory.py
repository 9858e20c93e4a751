"""A chunk's memory: the estimate a run prints before its first chunk, against the peak measured running it.

The estimate is XLA's accounting of the compiled chunk (`qdframe.engine.memory.ProgramMemory`:
arguments + outputs + temporaries - donated). The measurement is the process's
resident-memory high-water mark while the chunk runs (Linux's VmHWM, reset
just before), less what was resident before, plus the chunk's arguments
(resident already), on the chunk's first run. On a CPU the allocator reuses
memory freed by the compile, so the measurement can fall below the estimate;
above it would mean the estimate misses something.

    python benchmarks/chunk_memory.py --set env.episode_length=100 --set batch_size=32
"""

from __future__ import annotations

import argparse
from pathlib import Path

import jax

from qdframe import Experiment
from qdframe.app.sources import apply_override, load_raw
from qdframe.engine.map_elites import run_compiled
from qdframe.engine.memory import ProgramMemory


def resident_bytes(field: str) -> int:
    """``VmRSS`` or ``VmHWM`` of this process, in bytes."""
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith(f"{field}:"):
            return int(line.split()[1]) * 1024
    raise RuntimeError(f"/proc/self/status has no {field}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--preset", default="ant-maze-occupancy")
    parser.add_argument("--set", action="append", default=[], metavar="PATH=VALUE")
    parser.add_argument("--generations", type=int, default=2, help="generations in the chunk")
    args = parser.parse_args()
    raw = load_raw(args.preset)
    for assignment in args.set:
        apply_override(raw, assignment)
    experiment = Experiment.model_validate(raw)
    assembly = experiment.build()
    chunk = run_compiled.lower(assembly.algorithm, assembly.state, args.generations).compile()
    memory = ProgramMemory.of(chunk.compiled)
    Path("/proc/self/clear_refs").write_text("5")  # the high-water mark starts again from here
    before = resident_bytes("VmRSS")
    jax.block_until_ready(chunk(assembly.algorithm, assembly.state, args.generations))
    measured = resident_bytes("VmHWM") - before + memory.arguments
    gib = 2**30
    print(f"{args.preset} {' '.join(args.set)}, a {args.generations}-generation chunk on {jax.devices()[0]}")
    parts = {
        "arguments": memory.arguments,
        "outputs": memory.outputs,
        "temporaries": memory.temporaries,
        "donated": memory.aliased,
    }
    shown = ", ".join(f"{name} {size / gib:.3f}" for name, size in parts.items())
    print(f"estimate {memory.peak / gib:.3f} GiB ({shown})")
    print(f"measured {measured / gib:.3f} GiB; measured / estimate {measured / memory.peak:.2f}")


if __name__ == "__main__":
    main()
