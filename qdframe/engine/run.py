"""The public run API: an experiment's generations in compiled chunks, one seed or several side by side.

Generations run ``log_every`` at a time inside one compiled ``lax.scan``; the
host only wakes between chunks, where each job is a step of
`qdframe.engine.host_steps`: the loggers (``metrics.csv``, flushed, so a killed
run keeps every finished chunk), checkpoints, the progress bar, the memory check
and the finished run's files. Their machinery has its own modules:
`qdframe.engine.metrics_log` (the columns and the loggers, `qdframe.loggers`),
`qdframe.engine.checkpoint` (checkpoints and resume), `qdframe.engine.outputs` (the output
directory and a finished run's files), `qdframe.engine.memory` (how many seeds fit) and
`qdframe.engine.devices` (seeds over devices).
"""

from __future__ import annotations

import time
from typing import TYPE_CHECKING

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jax.sharding import PartitionSpec
from jaxtyping import Array, Int, PyTree

from ..core.cvt import CellIndex
from ..core.results import RunOptions, RunResult
from .assembly import assemble
from .checkpoint import resume_runs
from .devices import SEED, device_count, devices_for, place_like, seed_mesh, shard_seeds
from .distributed import local
from .host_steps import CheckMemory, Checkpoint, HostStep, Log, Progress, Together, WriteResults
from .map_elites import MAPElites, QDState, run_compiled
from .memory import ProgramMemory, seeds_that_fit
from .metrics_log import RunLog, metric_columns
from .outputs import claim_output

if TYPE_CHECKING:
    from ..core.protocols import Task
    from ..experiment import Experiment


def run_experiment(experiment: Experiment, options: RunOptions) -> RunResult:
    """Build ``experiment``, run its generations in compiled chunks, and write its results."""
    return run_together([experiment], options)[0]


def run_seeds(
    experiment: Experiment,
    seeds: list[int],
    options: RunOptions,
) -> list[RunResult]:
    """``experiment`` once per seed, ``options.parallel`` seeds at a time as one program (`run_mapped`).

    Each seed writes to ``output_dir/seed<k>``. ``parallel`` defaults to as many
    seeds as `seeds_that_fit` in memory, rounded down to a multiple of the
    device groups so that every group gets as many seeds: a group is one device,
    or the ``algorithm.devices`` that each seed's batch is split over. A
    population over several processes takes every device, so its seeds run one
    after another. All batches share one built env.
    """
    env = experiment.env.build()
    copies = [experiment.for_seed(seed) for seed in seeds]
    devices, parallel = experiment.algorithm.devices, options.parallel
    if jax.process_count() > 1 and devices != 1:
        parallel = 1
    if parallel is None:
        parallel = min(seeds_that_fit(experiment, env), len(seeds))
        groups = max(1, len(jax.local_devices()) // device_count(devices))
        parallel = max(1, parallel - parallel % groups) if parallel >= groups else parallel
    results: list[RunResult] = []
    for begin in range(0, len(copies), parallel):
        group = copies[begin : begin + parallel]
        results += run_together(group, options, env=env)
    return results


@eqx.filter_jit(donate="all-except-first")
def run_vmapped(algorithms: MAPElites, states: QDState, generations: int):
    """`MAPElites.run` vmapped over a leading seed axis of ``algorithms`` and ``states`` (donated).

    Seeds run side by side are always at the same generation, so the counter
    enters the vmapped program once, unbatched: a branch taken on it alone (a
    learned descriptor's training schedule) stays a branch instead of becoming
    a computation of both sides for every seed.
    """

    def run(algorithm: MAPElites, state: QDState, generation: Int[Array, ""]) -> tuple[QDState, dict]:
        return algorithm.run(eqx.tree_at(lambda s: s.generation, state, generation), generations)

    return eqx.filter_vmap(run, in_axes=(0, 0, None))(algorithms, states, states.generation[0])


@eqx.filter_jit(donate="all-except-first")
def run_mapped(algorithms: MAPElites, states: QDState, generations: int, devices: int = 1):
    """`MAPElites.run` for each seed of a leading seed axis in turn, ``devices`` device groups sharing them.

    Every seed runs the very program it runs alone (`run_compiled`'s shapes), so
    its result does not depend on which seeds run beside it or on how they are
    split over devices; `run_vmapped` is faster on an accelerator but rounds a
    seed's floats by the group's shapes, which MAP-Elites amplifies. Each group
    runs its own block of seeds (``jax.shard_map`` along `SEED`, no communication);
    a group is one device, or the devices a seed's batch is split over
    (``algorithm.devices``): the rows of a `seed_mesh`.
    """
    arrays, static = eqx.partition((algorithms, states), eqx.is_array)
    static_state = eqx.filter(states, eqx.is_array, inverse=True)

    def one(seed: PyTree) -> tuple[PyTree, dict]:
        algorithm, state = eqx.combine(seed, static)
        final, metrics = algorithm.run(state, generations)
        return eqx.filter(final, eqx.is_array), metrics

    def block(seeds: PyTree) -> tuple[PyTree, dict]:
        return jax.lax.map(one, seeds)

    population = algorithms.placement.devices
    if devices * population > 1:
        seeds = PartitionSpec(SEED)
        # Every device its own program (both axes manual); seeds of different rows never meet,
        # and a row's devices only gather their parts of a batch, so the replication checks are moot.
        mesh = seed_mesh(devices, population)
        block = jax.shard_map(block, mesh=mesh, in_specs=seeds, out_specs=seeds, check_vma=False)
    final, metrics = block(arrays)
    return eqx.combine(final, static_state), metrics


def stack_trees(trees: list) -> object:
    """Stack the arrays of structurally equal pytrees along a new leading axis (static parts shared).

    Cell indices (`CellIndex`, e.g. each seed's occupancy bins) are first widened
    to the widest among the trees, so that their candidate tables stack.
    """
    widths = [
        node.width for tree in trees for node in jax.tree.leaves(tree, is_leaf=_is_cells) if _is_cells(node)
    ]
    if widths:
        widest = max(widths)
        trees = [
            jax.tree.map(
                lambda node: node.widened(widest) if _is_cells(node) else node, tree, is_leaf=_is_cells
            )
            for tree in trees
        ]
    arrays = [eqx.filter(tree, eqx.is_array) for tree in trees]
    static = eqx.filter(trees[0], eqx.is_array, inverse=True)
    return eqx.combine(jax.tree.map(lambda *leaves: jnp.stack(leaves), *arrays), static)


def _is_cells(node: object) -> bool:
    return isinstance(node, CellIndex)


def _index(tree: object, i: int) -> object:
    return jax.tree.map(lambda leaf: leaf[i], tree)


class Chunks:
    """A chunk program (`run_compiled` or `run_mapped`) with its options, and the memory of its executable.

    ``memory`` compiles the program for a chunk length ahead of time (or takes
    it from the persistent compile cache where that is on); the chunks of that
    length then run the same executable, which JAX keeps, without compiling again.
    """

    def __init__(self, program, **options: int):
        self.program, self.options = program, options

    def memory(self, algorithm: PyTree, state: PyTree, generations: int) -> ProgramMemory:
        """Per-device memory of the ``generations``-long chunk from ``state``, compiled now if not yet."""
        lowered = self.program.lower(algorithm, state, generations, **self.options)
        return ProgramMemory.of(lowered.compile().compiled)

    def __call__(self, algorithm: PyTree, state: PyTree, generations: int) -> tuple[PyTree, dict]:
        """``generations`` generations from ``state`` (donated): the new state and its metrics."""
        return self.program(algorithm, state, generations, **self.options)


def run_together(
    experiments: list[Experiment],
    options: RunOptions,
    *,
    env: Task | None = None,
) -> list[RunResult]:
    """Run experiments that differ only in seed and output directory side by side.

    One experiment runs as it is; several run as one program that maps over the
    seeds (`run_mapped`: each seed computes what it computes alone), with the seed
    axis split over the devices (`shard_seeds`). Generations run
    ``log_every`` at a time; around the chunks the host steps of
    `qdframe.engine.host_steps` do the rest: the memory check, the loggers
    (``metrics.csv`` appended and flushed), checkpoints every
    ``checkpoint_every`` generations, the progress bar and the finished runs'
    files. ``options.resume`` continues from the newest checkpoint all runs have;
    ``options.overwrite`` replaces an output directory holding another run.
    ``env`` is the experiments' built env, built here if not given.
    """
    start = time.perf_counter()
    first = experiments[0]
    # Loggers first: one whose package is missing fails before any output is claimed or compiled.
    logs = [RunLog(experiment) for experiment in experiments]
    for experiment in experiments:
        claim_output(experiment, options)
    env = first.env.build() if env is None else env
    assemblies = [assemble(experiment, env) for experiment in experiments]
    states = [assembly.state for assembly in assemblies]
    history: list[dict[str, np.ndarray]] = [{} for _ in experiments]
    columns = metric_columns(states[0].archive)
    if options.resume:
        states, history = resume_runs(experiments, states, columns)
    done = int(states[0].generation)
    # seconds: each run's share of the wall time, added to what a resumed run had already taken
    taken = np.array([rows["seconds"][-1] if rows else 0.0 for rows in history])[:, None]
    if len(assemblies) == 1:
        algorithm = assemblies[0].algorithm
        state = place_like(states[0], assemblies[0].state)  # a checkpoint's arrays come back on the host
        chunks = Chunks(run_compiled)
    else:
        population = assemblies[0].algorithm.placement.devices
        algorithm = stack_trees([assembly.algorithm for assembly in assemblies])
        algorithm = shard_seeds(algorithm, len(assemblies), population)
        state = shard_seeds(stack_trees(states), len(assemblies), population)
        chunks = Chunks(run_mapped, devices=devices_for(len(assemblies), population))
    runs = Together(experiments, env, algorithm, state, history, done, columns, index=_index)
    steps: list[HostStep] = []
    if done < first.generations:  # the first chunk's program, compiled here (its run reuses it), must fit
        chunk = min(first.log_every, first.generations - done)
        mine = jax.tree.leaves(state)[0].sharding.addressable_devices  # whose memory this process uses
        devices = sorted(mine, key=lambda device: device.id)
        memory = chunks.memory(algorithm, state, chunk)
        steps.append(CheckMemory(memory, devices, f"a {chunk}-generation chunk", show=options.progress))
    steps += [Log(logs), Checkpoint(), Progress(show=options.progress), WriteResults()]
    for step in steps:
        step.start(runs)
    while runs.done < first.generations:
        chunk = min(first.log_every, first.generations - runs.done)
        runs.state, metrics = chunks(algorithm, runs.state, chunk)
        metrics = {
            name: np.asarray(value).reshape(len(experiments), chunk) for name, value in local(metrics).items()
        }
        elapsed = time.perf_counter() - start
        metrics["generation"] = np.broadcast_to(
            np.arange(runs.done + 1, runs.done + chunk + 1), (len(experiments), chunk)
        )
        metrics["seconds"] = np.broadcast_to(taken + elapsed / len(experiments), (len(experiments), chunk))
        runs.done += chunk
        rows = [{name: metrics[name][i] for name in columns} for i in range(len(experiments))]
        runs.history = [
            {name: np.concatenate([old[name], new[name]]) if old else new[name] for name in columns}
            for old, new in zip(runs.history, rows, strict=True)
        ]
        for step in steps:
            step.after_chunk(runs, rows)
    for step in steps:
        step.end(runs)
    return [
        RunResult(
            state=runs.own(runs.state, i),
            metrics=runs.history[i],
            solved_threshold=env.facts.solved_threshold,
            output_dir=experiment.output_dir,
        )
        for i, experiment in enumerate(experiments)
    ]
