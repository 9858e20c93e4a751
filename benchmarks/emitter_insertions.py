"""Which part of PGA-MAP-Elites' batch the archive takes: insertions per slice, generation by generation.

PGA-ME's batch is a `Mixture` of the TD3 emitter (its policy-gradient offspring,
then the greedy actor as its last one) and the iso-line GA. This runs a PGA
preset exactly as ``qdframe run`` would (same keys, same trajectory), with the
mixture wrapped so that its state also counts, per slice, the offspring that
filled a new niche and those that improved one. Every ``--every`` generations
it prints those counts for the span, with the archive's best fitness and
coverage, and at the end the totals per offspring of each slice.

    python benchmarks/emitter_insertions.py --preset pointmaze-pga-custom --seed 0 --generations 1000
"""

from __future__ import annotations

import argparse

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Int, PyTree

from qdframe import Experiment
from qdframe.app.sources import apply_override, load_raw
from qdframe.core.protocols import Archive
from qdframe.core.types import Evaluation, Genotypes, Key
from qdframe.emitters.mixture import Mixture
from qdframe.engine.map_elites import run_compiled

SLICES = ("pg", "greedy", "ga")
"""PGA-ME's batch in order: TD3's policy-gradient offspring, its greedy actor, the GA's offspring."""


class CountedMixture(eqx.Module):
    """``mixture`` with, beside its state, how many offspring of each slice the archive took.

    The count is an array ``[slice, kind]``: kind 0 improved a niche, 1 filled a new one.
    """

    mixture: Mixture
    bounds: tuple[int, ...] = eqx.field(static=True)

    @property
    def batch_size(self) -> int:
        return self.mixture.batch_size

    def init(self, archive: Archive, evaluation: Evaluation, *, key: Key) -> tuple[PyTree, Int[Array, "3 2"]]:
        return self.mixture.init(archive, evaluation, key=key), jnp.zeros((len(SLICES), 2), jnp.int32)

    def ask(self, state: tuple, archive: Archive, *, key: Key) -> Genotypes:
        return self.mixture.ask(state[0], archive, key=key)

    def tell(self, state: tuple, archive: Archive, evaluation: Evaluation, *, key: Key) -> tuple:
        inner, counts = state
        status = evaluation.status
        taken = jnp.stack(
            [
                jnp.stack([jnp.sum(status[low:high] == 1), jnp.sum(status[low:high] == 2)])
                for low, high in zip(self.bounds[:-1], self.bounds[1:], strict=True)
            ]
        )
        return self.mixture.tell(inner, archive, evaluation, key=key), counts + taken.astype(jnp.int32)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--preset", default="pointmaze-pga-custom")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--generations", type=int, default=1000)
    parser.add_argument("--every", type=int, default=50, help="generations per printed row")
    parser.add_argument("--set", action="append", default=[], metavar="PATH=VALUE", help="as in qdframe run")
    args = parser.parse_args()
    raw = load_raw(args.preset)
    for assignment in args.set:
        apply_override(raw, assignment)
    raw |= {"seed": args.seed, "output_dir": None}
    assembly = Experiment.model_validate(raw).build()
    mixture = assembly.algorithm.emitter
    td3_size = mixture.emitters[0].batch_size
    bounds = (0, td3_size - 1, td3_size, mixture.batch_size)
    algorithm = eqx.tree_at(lambda a: a.emitter, assembly.algorithm, CountedMixture(mixture, bounds))
    state = eqx.tree_at(
        lambda s: s.emitter_state,
        assembly.state,
        (assembly.state.emitter_state, jnp.zeros((len(SLICES), 2), jnp.int32)),
    )
    sizes = np.diff(bounds)
    print(f"{args.preset} seed {args.seed}: slices {dict(zip(SLICES, sizes.tolist(), strict=True))}")
    print("generation  best  coverage  " + "  ".join(f"{s}:improved/new" for s in SLICES))
    done, before = 0, np.zeros((len(SLICES), 2), int)
    while done < args.generations:
        span = min(args.every, args.generations - done)
        state, metrics = run_compiled(algorithm, state, span)
        done += span
        counts = np.asarray(jax.device_get(state.emitter_state[1]))
        row = "  ".join(f"{i:>5d}/{n:<5d}" for i, n in counts - before)
        best, coverage = float(metrics["max_fitness"][-1]), float(metrics["coverage"][-1])
        print(f"{done:>10d}  {best:8.2f}  {coverage:.3f}  {row}", flush=True)
        before = counts
    per_offspring = before.sum(axis=1) / (sizes * args.generations)
    print(
        "taken per offspring over the run: "
        + ", ".join(f"{s} {p:.4f}" for s, p in zip(SLICES, per_offspring, strict=True))
    )


if __name__ == "__main__":
    main()
