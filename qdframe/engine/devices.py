"""Devices: CPU cores as JAX devices, seed batches split across devices, one batch over several.

On a CPU, one run of batch 128 cannot keep several cores busy: its steps are
many small operations. Several seeds vmapped into one program do the same small
operations on bigger arrays, which does not help either; what helps is giving
each core its own seeds. JAX can show every core as a device of its own, and a
seed-stacked state whose seed axis is sharded over those devices then runs each
device's seeds on its core, still as one compiled program.
"""

from __future__ import annotations

import os
from typing import TypeVar

import equinox as eqx
import jax
import numpy as np
from jax.sharding import Mesh, NamedSharding, PartitionSpec

from ..core.errors import UserError
from .distributed import DistributedError
from .placement import POPULATION

SEED = "seed"
"""The mesh axis seeds run side by side are split along (`seed_mesh`)."""

CPU_DEVICES_FLAG = "--xla_force_host_platform_device_count"
Tree = TypeVar("Tree")


def expose_cpu_cores(count: int | None = None) -> None:
    """Let JAX show ``count`` CPU devices (default: one per core), unless ``XLA_FLAGS`` already sets it.

    Only takes effect before JAX's first computation in the process; the
    ``qdframe`` command calls it first thing.
    """
    flags = os.environ.get("XLA_FLAGS", "")
    if CPU_DEVICES_FLAG not in flags:
        os.environ["XLA_FLAGS"] = f"{flags} {CPU_DEVICES_FLAG}={count or os.cpu_count() or 1}".strip()


def devices_for(seeds: int, population: int = 1) -> int:
    """How many groups of ``population`` devices ``seeds`` seeds are split over: the most that divide them.

    ``population`` is the devices each seed's batch is split over (``algorithm.devices``).
    """
    available = len(jax.local_devices()) // population
    return max(d for d in range(1, min(available, seeds) + 1) if seeds % d == 0)


def seed_mesh(groups: int, population: int) -> Mesh:
    """The first ``groups x population`` local devices as a grid, a row of `POPULATION` devices per group.

    Seeds are split along `SEED` (the rows); each seed's batch along
    `POPULATION` (the row's devices), as ``algorithm.devices`` splits it alone.
    """
    grid = np.asarray(jax.local_devices()[: groups * population]).reshape(groups, population)
    return Mesh(grid, (SEED, POPULATION))


def shard_seeds(tree: Tree, seeds: int, population: int = 1) -> Tree:
    """Place a seed-stacked pytree's arrays so that their leading (seed) axis is split over devices.

    Over `devices_for` groups of ``population`` devices (`seed_mesh`), each
    group's seeds whole on each of its devices; static parts stay as they are.
    """
    groups = devices_for(seeds, population)
    if groups * population == 1:
        return tree
    arrays, static = eqx.partition(tree, eqx.is_array)
    sharding = NamedSharding(seed_mesh(groups, population), PartitionSpec(SEED))
    return eqx.combine(jax.device_put(arrays, sharding), static)


class DeviceCountError(ValueError, UserError):
    """``algorithm.devices`` names more devices than there are, or a count the batch does not split over."""


def check_batch_splits(batch_size: int, devices: int) -> None:
    """Refuse a ``batch_size`` that ``devices`` devices cannot share evenly (at validation and at build)."""
    if batch_size % devices:
        raise DeviceCountError(
            f"algorithm.devices: batch_size {batch_size} does not split over {devices} devices"
        )


def device_count(devices: int | str) -> int:
    """``algorithm.devices`` as a count: ``"all"`` is every device of every process."""
    return len(jax.devices()) if devices == "all" else int(devices)


def population_mesh(devices: int | str, batch_size: int) -> Mesh | None:
    """The mesh that splits each generation's ``batch_size`` offspring over ``devices`` devices.

    ``devices`` is a count or ``"all"`` (every device of every process); ``None``
    for one device. The first devices are taken; the batch must split evenly. A
    run over several processes takes them all, so that each process has its part.
    """
    available = jax.devices()
    count = device_count(devices)
    if jax.process_count() > 1 and count != len(available):
        raise DistributedError(
            f"algorithm.devices: a run over {jax.process_count()} processes takes all their "
            f"{len(available)} devices (devices: all), got {count}"
        )
    if count > len(available):
        raise DeviceCountError(f"algorithm.devices: {count} devices asked for, {len(available)} available")
    check_batch_splits(batch_size, count)
    return Mesh(np.asarray(available[:count]), (POPULATION,)) if count > 1 else None


def replicate(tree: Tree, mesh: Mesh | None) -> Tree:
    """``tree`` with a copy of each array on every device of ``mesh`` (as it is without a mesh).

    Each process puts its own copies on its own devices, as `place_like` does.
    """
    if mesh is None:
        return tree
    sharding = NamedSharding(mesh, PartitionSpec())
    arrays, static = eqx.partition(tree, eqx.is_array)
    return eqx.combine(jax.tree.map(lambda leaf: _place(leaf, sharding), arrays), static)


def place_like(tree: Tree, like: Tree) -> Tree:
    """``tree``'s arrays laid out over the devices as ``like``'s are (a checkpoint's as a built state's).

    Each process puts the parts of its own devices, without communication: over
    several processes, every one must pass the same values (the same
    experiment, the same checkpoint), as the processes of one run do.
    """
    arrays, static = eqx.partition(tree, eqx.is_array)
    models = eqx.filter(like, eqx.is_array)
    return eqx.combine(jax.tree.map(lambda leaf, model: _place(leaf, model.sharding), arrays, models), static)


def _place(leaf: jax.Array, sharding: jax.sharding.Sharding) -> jax.Array:
    """``leaf`` laid out as ``sharding`` says, from the parts of this process's devices alone.

    ``jax.device_put`` would refuse a committed array for other processes'
    devices, and compare any other array across the processes first. The parts
    go in the order of the sharding's devices, which random keys need.
    """
    if isinstance(leaf, jax.core.Tracer) or leaf.sharding == sharding:  # a traced build: nothing to place
        return leaf
    parts = sharding.addressable_devices_indices_map(leaf.shape).items()
    return jax.make_array_from_single_device_arrays(
        leaf.shape, sharding, [jax.device_put(leaf[index], device) for device, index in parts]
    )
