"""Seeds side by side in one program, mapped (as `qdframe run --seeds`) or vmapped, against one by one.

The three ways run the same config and seeds for ``--generations`` generations
without writing files, from the same built components: each way is timed on
its first call (compile included), then all three are timed ``--repeats``
times, interleaved. Prints the seconds per seed and the median speed-up of
each side-by-side way after compile. Like the ``qdframe``
command, it shows every CPU core to JAX as a device, so that the seeds run
together are split over the cores (`qdframe.engine.devices`).

    python benchmarks/seeds_together.py --preset pointmaze-custom --seeds 4
"""

from __future__ import annotations

import argparse
import time

import jax
import jax.numpy as jnp
import numpy as np

from qdframe import Experiment
from qdframe.app.sources import load_raw
from qdframe.engine.devices import devices_for, expose_cpu_cores, shard_seeds
from qdframe.engine.map_elites import run_compiled
from qdframe.engine.run import run_mapped, run_vmapped, stack_trees


def main() -> None:
    expose_cpu_cores()
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--preset", default="pointmaze-custom")
    parser.add_argument("--seeds", type=int, default=4)
    parser.add_argument("--generations", type=int, default=100)
    parser.add_argument("--repeats", type=int, default=3, help="interleaved timed pairs after compile")
    parser.add_argument("--set", nargs="*", default=[], metavar="FIELD=VALUE", help="top-level overrides")
    arguments = parser.parse_args()
    raw = load_raw(arguments.preset) | {"output_dir": None, "generations": arguments.generations}
    for assignment in arguments.set:
        field, _, value = assignment.partition("=")
        raw[field] = int(value)
    seeds = list(range(arguments.seeds))
    experiments = [Experiment.model_validate(raw | {"seed": seed}) for seed in seeds]
    assemblies = [experiment.build() for experiment in experiments]

    def copy(tree):
        return jax.tree.map(jnp.copy, tree)

    def one_after_another() -> None:
        for assembly in assemblies:
            jax.block_until_ready(
                run_compiled(assembly.algorithm, copy(assembly.state), arguments.generations)
            )

    algorithms = shard_seeds(stack_trees([assembly.algorithm for assembly in assemblies]), len(seeds))
    states = shard_seeds(stack_trees([assembly.state for assembly in assemblies]), len(seeds))

    split = devices_for(len(seeds))

    def mapped() -> None:
        jax.block_until_ready(run_mapped(algorithms, copy(states), arguments.generations, split))

    def vmapped() -> None:
        jax.block_until_ready(run_vmapped(algorithms, copy(states), arguments.generations))

    print(f"{len(seeds)} seeds together: split over {split} of {len(jax.devices())} devices")
    ways = {
        "one after another": one_after_another,
        "together (mapped)": mapped,
        "together (vmapped)": vmapped,
    }
    for name, call in ways.items():
        began = time.perf_counter()
        call()
        first = (time.perf_counter() - began) / len(seeds)
        print(f"{name:<20} first call (compile included) {first:7.2f} s/seed")
    # Interleaved, so that every way sees the same drift in the machine's other load.
    timings: dict[str, list[float]] = {name: [] for name in ways}
    for _ in range(arguments.repeats):
        for name, call in ways.items():
            began = time.perf_counter()
            call()
            timings[name].append(time.perf_counter() - began)
    for name, seconds in timings.items():
        print(f"{name:<20} after compile {np.median(seconds) / len(seeds):7.2f} s/seed (median)")
    alone = timings["one after another"]
    for name in ("together (mapped)", "together (vmapped)"):
        ratios = [a / b for a, b in zip(alone, timings[name], strict=True)]
        print(
            f"{arguments.preset}, {len(seeds)} seeds x {arguments.generations} generations: {name} is "
            f"{np.median(ratios):.2f}x faster per seed (median of {len(ratios)} interleaved runs; "
            f"range {min(ratios):.2f}-{max(ratios):.2f})"
        )


if __name__ == "__main__":
    main()
