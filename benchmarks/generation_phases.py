"""Where a Point-Maze generation's time goes, per descriptor (batch 128, the presets' sizes).

For each preset it prints the seconds per generation of the compiled loop
(``--generations`` generations per call, median of ``--repeats`` calls, after
compile) and the same generation split into its phases, each compiled and timed
alone (median of ``--repeats``): emit (the emitter's ask), rollout (scoring),
describe, insert (archive add, with the archive donated as in the loop). The
last line gives each loop's cost relative to last-position, measured in the same
process one after the other.

    python benchmarks/generation_phases.py
"""

from __future__ import annotations

import argparse

import equinox as eqx
import jax
import jax.numpy as jnp

from qdframe import Experiment
from qdframe.app.sources import load_raw
from qdframe.core.types import policy_keys, population_size
from qdframe.engine.map_elites import run_compiled

from timing import median_seconds

PRESETS = ("pointmaze-custom", "pointmaze-occupancy", "pointmaze-snapshots", "pointmaze-random")


def copy(tree):
    return jax.tree.map(jnp.copy, tree)


def measure(preset: str, generations: int, repeats: int) -> dict[str, float]:
    raw = load_raw(preset) | {"output_dir": None}
    assembly = Experiment.model_validate(raw).build()
    algorithm, state = assembly.algorithm, assembly.state
    key = jax.random.key(1)

    ask = eqx.filter_jit(lambda a, s, k: a.emitter.ask(s.emitter_state, s.archive, key=k))
    score = eqx.filter_jit(lambda a, g, k: a.scorer(g, keys=policy_keys(k, population_size(g))))
    describe = eqx.filter_jit(lambda a, s, r, k: a.describe(s.descriptor_state, r, key=k))
    # The archive (second argument) is donated, as in the loop; the candidates are not.
    insert = eqx.filter_jit(
        lambda candidates, archive: archive.add(*candidates)[0], donate="all-except-first"
    )

    offspring = ask(algorithm, state, key)
    fitness, rollout = score(algorithm, offspring, key)
    descriptors = describe(algorithm, state, rollout, key)
    held = {"archive": copy(state.archive), "state": copy(state)}

    def fresh_archive() -> None:
        held["archive"] = copy(state.archive)

    def fresh_state() -> None:
        held["state"] = copy(state)

    figures = {
        "emit": median_seconds(lambda: ask(algorithm, state, key), repeats),
        "rollout": median_seconds(lambda: score(algorithm, offspring, key), repeats),
        "describe": median_seconds(lambda: describe(algorithm, state, rollout, key), repeats),
        "insert": median_seconds(
            lambda: insert((offspring, fitness, descriptors), held["archive"]), repeats, fresh_archive
        ),
        "generation": median_seconds(
            lambda: run_compiled(algorithm, held["state"], generations), repeats, fresh_state
        )
        / generations,
    }
    return figures


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--generations", type=int, default=20, help="generations per compiled call")
    parser.add_argument("--repeats", type=int, default=7)
    parser.add_argument("--presets", nargs="+", default=list(PRESETS))
    arguments = parser.parse_args()
    print(f"JAX {jax.__version__} on {jax.devices()[0].device_kind}, {jax.device_count()} device(s)")
    print(f"{'preset':<22}{'ms/gen':>9}{'emit':>9}{'rollout':>9}{'describe':>10}{'insert':>9}")
    results = {}
    for preset in arguments.presets:
        figures = measure(preset, arguments.generations, arguments.repeats)
        results[preset] = figures
        print(
            f"{preset:<22}{1e3 * figures['generation']:9.2f}{1e3 * figures['emit']:9.2f}"
            f"{1e3 * figures['rollout']:9.2f}{1e3 * figures['describe']:10.2f}{1e3 * figures['insert']:9.2f}",
            flush=True,
        )
    if "pointmaze-custom" in results:
        base = results["pointmaze-custom"]["generation"]
        ratios = ", ".join(
            f"{name}: {figures['generation'] / base:.2f}x" for name, figures in results.items()
        )
        print(f"generation cost relative to last-position (pointmaze-custom): {ratios}")


if __name__ == "__main__":
    main()
