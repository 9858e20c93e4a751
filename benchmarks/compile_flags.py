"""What XLA's compile settings cost and buy on this CPU: compile and run seconds of one chunk.

The tests compile with most optimisation off and XLA's older CPU emitters
(``tests/conftest.py``, ``tests/compiling.py``), because most of a test's time is
compiling; under the older emitters seeds side by side over devices no longer keep
each seed's archive bit for bit. This measures both settings, each combination in a
fresh process (XLA reads its flags once), one after the other in one run:

- *compile*: a small preset's chunk of 2 generations (batch 8, 30 steps), for
  ``pointmaze-custom``, PGA-ME occupancy and AURORA at the tests' sizes;
- *run*: one chunk of 20 generations of ``pointmaze-occupancy`` at its own sizes
  (batch 128, 200 steps), after compile.

    python benchmarks/compile_flags.py
"""

from __future__ import annotations

import json
import os
import subprocess
import sys

SMALL = ["generations=4", "log_every=2", "batch_size=8", "env.episode_length=30"]
TD3 = [
    f"emitter.td3.{option}"
    for option in ("critic_training_steps=4", "pg_training_steps=3", "replay_size=4000", "critic_hidden=[8]")
]
COMPILED = {
    "pointmaze-custom": [*SMALL, "archive.centroids=32", "archive.samples=1000"],
    "pointmaze-pga-occupancy": [*SMALL, "descriptor.bins=16", "archive.centroids=32", *TD3],
    "pointmaze-aurora": [*SMALL, "archive.capacity=32"],
}
RUN = ("pointmaze-occupancy", [], 20)
SETTINGS = {
    "full optimisation, fusion emitters (runs)": ("0", ""),
    "full optimisation, older emitters": ("0", "--xla_cpu_use_fusion_emitters=false"),
    "most optimisation off, fusion emitters": ("1", ""),
    "most optimisation off, older emitters (tests)": ("1", "--xla_cpu_use_fusion_emitters=false"),
}

CHILD = """
import json, sys, time
import jax
from qdframe import Experiment
from qdframe.app.sources import apply_override, load_raw
from qdframe.engine.map_elites import run_compiled

def chunk(preset, settings, generations):
    raw = load_raw(preset) | {"output_dir": None}
    for setting in settings:
        apply_override(raw, setting)
    assembly = Experiment.model_validate(raw).build()
    begin = time.perf_counter()
    compiled = run_compiled.lower(assembly.algorithm, assembly.state, generations).compile()
    compiling = time.perf_counter() - begin
    begin = time.perf_counter()
    jax.block_until_ready(compiled(assembly.algorithm, assembly.state, generations))
    return compiling, time.perf_counter() - begin

compiled, (preset, settings, generations) = json.loads(sys.argv[1]), json.loads(sys.argv[2])
result = {name: chunk(name, options, 2)[0] for name, options in compiled.items()}
result["run"] = chunk(preset, settings, generations)[1]
print(json.dumps(result))
"""


def measure(disable_optimisations: str, flags: str) -> dict[str, float]:
    """Compile seconds per small preset and the run's seconds, in a process with these settings."""
    env = os.environ | {"JAX_DISABLE_MOST_OPTIMIZATIONS": disable_optimisations, "XLA_FLAGS": flags}
    done = subprocess.run(
        [sys.executable, "-c", CHILD, json.dumps(COMPILED), json.dumps(RUN)],
        env=env,
        capture_output=True,
        text=True,
        check=True,
    )
    return json.loads(done.stdout.splitlines()[-1])


def main() -> None:
    columns = [*COMPILED, "run"]
    header = [*(f"compile {name}" for name in COMPILED), f"run {RUN[0]} x{RUN[2]}"]
    print("| setting | " + " | ".join(header) + " |")
    print("| --- |" + " ---: |" * len(columns))
    for label, (disable, flags) in SETTINGS.items():
        seconds = measure(disable, flags)
        print(f"| {label} | " + " | ".join(f"{seconds[name]:.2f} s" for name in columns) + " |", flush=True)


if __name__ == "__main__":
    main()
