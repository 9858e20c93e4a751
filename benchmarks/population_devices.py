"""One population over 1 and 2 devices: seconds per generation side by side.

For each preset, the same experiment runs its batch on each device count in
turn (`algorithm.devices`), chunks of ``--generations`` generations timed
after compiling, and the median seconds per generation and the speed-up over
one device are printed. On this CPU, a device is a core (`expose_cpu_cores`).

    python benchmarks/population_devices.py --preset pointmaze-occupancy ant-trap-smoke
"""

from __future__ import annotations

import argparse

from qdframe.engine.devices import expose_cpu_cores

expose_cpu_cores()  # before JAX starts: every core a device

from qdframe import Experiment  # noqa: E402
from qdframe.app.sources import load_raw  # noqa: E402
from qdframe.engine.map_elites import run_compiled  # noqa: E402

from timing import interleaved_median_seconds  # noqa: E402


def chunk(experiment: Experiment, generations: int):
    """A call that runs the next ``generations`` generations of ``experiment`` (its state carried over)."""
    assembly = experiment.build()
    carried = {"state": assembly.state}

    def call():
        carried["state"], metrics = run_compiled(assembly.algorithm, carried["state"], generations)
        return metrics

    return call


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--preset", nargs="+", default=["pointmaze-occupancy", "ant-trap-smoke"])
    parser.add_argument("--devices", type=int, nargs="+", default=[1, 2])
    parser.add_argument("--generations", type=int, default=5, help="generations per timed chunk")
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    print(f"{'preset':<22}{'devices':>8}{'s/gen':>10}{'speed-up':>10}")
    for preset in args.preset:
        raw = load_raw(preset)
        calls = {
            devices: chunk(
                Experiment.model_validate(raw | {"algorithm": {"name": "map-elites", "devices": devices}}),
                args.generations,
            )
            for devices in args.devices
        }
        seconds = interleaved_median_seconds(calls, args.repeats)
        for devices, chunk_seconds in seconds.items():
            per_generation = chunk_seconds / args.generations
            speed_up = seconds[args.devices[0]] / chunk_seconds
            print(f"{preset:<22}{devices:>8}{per_generation:>10.3f}{speed_up:>10.2f}", flush=True)


if __name__ == "__main__":
    main()
