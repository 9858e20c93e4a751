"""Environment steps per second of the Brax tasks at batch 128, with and without their walls.

Each task is stepped ``--steps`` steps under uniform random actions, vmapped
over the batch and scanned over time, compiled once and timed as the median
of ``--repeats`` calls. The walls' cost is the ratio of the two figures
measured one after the other in this process. With ``--generation`` it also
times one generation (after compile) of each task's paper-scale occupancy
preset, the number that tells how long a run here takes.

Where ``qdframe[playground]`` is installed, MuJoCo Playground's walker, hopper,
cheetah and humanoid (``playground-*``) are stepped too, through qdframe's
adapter and, in the column beside, as Playground's own env: the adapter's
cost, which is recomputing the state's poses and contacts for the extras.

    python benchmarks/physics_steps.py
    python benchmarks/physics_steps.py --backend mjx --generation
    python benchmarks/physics_steps.py --backend spring --tasks walker2d
    python benchmarks/physics_steps.py --tasks walker2d playground-walker   # in the extras' venv
"""

from __future__ import annotations

import argparse

import jax
import jax.numpy as jnp

from qdframe import Experiment
from qdframe.app.sources import load_raw
from qdframe.engine.map_elites import run_compiled
from qdframe.envs._brax_task import brax_numerics
from qdframe.envs.ant_maze import AntMazeConfig, AntMazeNoJumpConfig
from qdframe.envs.ant_trap import AntTrapConfig
from qdframe.envs.playground import FAMILIES, PLAYGROUND, PlaygroundConfig
from qdframe.envs.walker2d import Walker2DConfig

from timing import median_seconds, random_rollout


def steps_per_second(env, batch: int, steps: int, repeats: int) -> float:
    keys = jax.random.split(jax.random.key(0), batch)
    with brax_numerics():  # for Playground's own env; qdframe's tasks set it themselves
        rollout = random_rollout(env, keys, steps)
        return batch * steps / median_seconds(rollout, repeats)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--backend", default=None, help="Brax pipeline (default: each task's own)")
    parser.add_argument("--batch", type=int, default=128)
    parser.add_argument("--steps", type=int, default=200)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--generation", action="store_true", help="also time one paper-scale generation")
    parser.add_argument("--tasks", nargs="+", default=None, help="only these tasks (default: all)")
    arguments = parser.parse_args()
    pipeline = {} if arguments.backend is None else {"backend": arguments.backend}
    tasks = {
        "walker2d": (Walker2DConfig(**pipeline), None),
        "ant-trap": (AntTrapConfig(**pipeline), AntTrapConfig(walls=False, **pipeline)),
        "ant-maze": (AntMazeConfig(**pipeline), AntMazeConfig(walls=False, **pipeline)),
        "ant-maze-nojump": (AntMazeNoJumpConfig(**pipeline), None),
    }
    if PLAYGROUND.installed():
        tasks |= {
            f"playground-{name}": (PlaygroundConfig(task=family.tasks[-1]), "own")
            for name, family in FAMILIES.items()
        }
    print(f"batch {arguments.batch}, {arguments.steps} steps per call, on {jax.devices()[0].device_kind}")
    print(f"{'task':<20}{'pipeline':<12}{'steps/s':>10}{'no walls':>12}{'walls cost':>12}")
    print(f"{'':<20}{'':<12}{'':>10}{'(Playground:':>12}{'adapter cost)':>14}")
    chosen = arguments.tasks or list(tasks)
    if unknown := sorted(set(chosen) - set(tasks)):
        parser.error(f"unknown tasks {', '.join(unknown)}; known: {', '.join(tasks)}")
    for name in chosen:
        config, open_config = tasks[name]
        env = config.build()
        rate = steps_per_second(env, arguments.batch, arguments.steps, arguments.repeats)
        line = f"{name:<20}{getattr(env, 'backend', 'mjx (jax)'):<12}{rate:10.0f}"
        if open_config is not None:
            bare = env.inner if open_config == "own" else open_config.build()
            free = steps_per_second(bare, arguments.batch, arguments.steps, arguments.repeats)
            line += f"{free:12.0f}{free / rate:11.2f}x"
        print(line, flush=True)
    if arguments.generation:
        for preset in (
            f"{name}-occupancy" for name in chosen if name in ("walker2d", "ant-trap", "ant-maze")
        ):
            raw = load_raw(preset) | {"output_dir": None}
            if arguments.backend is not None:
                raw["env"] = raw["env"] | pipeline
            assembly = Experiment.model_validate(raw).build()
            seconds = median_seconds(
                lambda assembly=assembly: run_compiled(
                    assembly.algorithm, jax.tree.map(jnp.copy, assembly.state), 1
                ),
                1,
            )
            print(f"{preset}: one generation (batch 128, paper scale) {seconds:.1f} s", flush=True)


if __name__ == "__main__":
    main()
