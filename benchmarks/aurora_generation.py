"""What AURORA costs per generation against the custom descriptor, and how much of it is training.

Builds a custom-descriptor preset and its AURORA twin (default ``pointmaze-custom``
and ``pointmaze-aurora``; ``--pga`` takes the PGA-MAP-Elites pair) and runs both
for ``--generations`` generations from the start, alternating chunks of
``--chunk`` generations so that both see the same machine load; it prints the
seconds per generation of each and their ratio. AURORA's trainings fall at
generations 10, 30, 60, ... inside those chunks; the autoencoder's training and
the archive's re-description are then timed alone (median of ``--repeats``
compiled calls) and multiplied by the number of trainings, to say which share of
AURORA's time is training.

    python benchmarks/aurora_generation.py [--pga] [--generations 200]
"""

from __future__ import annotations

import argparse
import time

import equinox as eqx
import jax
import jax.numpy as jnp

from qdframe import Experiment
from qdframe.app.sources import load_raw
from qdframe.engine.map_elites import run_compiled

from timing import median_seconds


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--pga", action="store_true", help="compare the PGA-MAP-Elites presets")
    parser.add_argument("--generations", type=int, default=200)
    parser.add_argument("--chunk", type=int, default=20)
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    prefix = "pointmaze-pga-" if args.pga else "pointmaze-"
    names = (prefix + "custom", prefix + "aurora")
    built = {name: Experiment.model_validate(load_raw(name)).build() for name in names}
    states = {name: assembly.state for name, assembly in built.items()}
    seconds = dict.fromkeys(names, 0.0)
    for name, assembly in built.items():  # compile, untimed, on a copy (the state passed in is donated)
        jax.block_until_ready(
            run_compiled(assembly.algorithm, jax.tree.map(jnp.copy, states[name]), args.chunk)
        )
    done = 0
    while done < args.generations:
        for name in names:
            start = time.perf_counter()
            states[name], metrics = run_compiled(built[name].algorithm, states[name], args.chunk)
            jax.block_until_ready(metrics)
            seconds[name] += time.perf_counter() - start
        done += args.chunk
    per_generation = {name: seconds[name] / done for name in names}
    for name in names:
        print(f"{name}: {per_generation[name]:.4f} s/gen over {done} generations")
    print(f"ratio {names[1]} / {names[0]}: {per_generation[names[1]] / per_generation[names[0]]:.2f}")

    aurora = built[names[1]].algorithm
    state = states[names[1]]
    descriptor = aurora.descriptor
    training = eqx.filter_jit(
        lambda d, s, a: d._train(
            s, a.extras["observations"], a.filled, jnp.asarray(d.epochs), jax.random.key(0)
        )
    )
    train = median_seconds(lambda: training(descriptor, state.descriptor_state, state.archive), args.repeats)
    redescribe = eqx.filter_jit(lambda a, s: a.redescribe(s.archive, s.descriptor_state))
    again = median_seconds(lambda: redescribe(aurora, state), args.repeats)
    trainings = sum(bool(descriptor.due(jnp.asarray(g))) for g in range(1, done + 1))
    share = trainings * (train + again) / seconds[names[1]]
    print(
        f"one training ({descriptor.epochs} epochs x {descriptor.steps_per_epoch} steps): {train:.3f} s; "
        f"one re-description of {state.archive.size} slots: {again:.4f} s; {trainings} trainings in "
        f"{done} generations: {100 * share:.1f}% of {names[1]}'s time"
    )
    print(f"elites: {int(state.archive.filled.sum())}, threshold {float(state.archive.threshold):.4f}")


if __name__ == "__main__":
    main()
