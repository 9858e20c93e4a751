"""Several processes as one run: JAX's distributed runtime, one writer, and this process's copy of an array.

A run over several hosts is one SPMD program: every process runs the same
generations on its own devices of one mesh (``algorithm.devices: all``), the
processes meeting in JAX's collectives (gloo between CPUs). Every process thus
holds the whole state, and can resume from a checkpoint; only the writer,
process 0, writes files, to a filesystem that every process shares.
"""

from __future__ import annotations

from typing import TypeVar

import jax
import jax.numpy as jnp
from jax.experimental import multihost_utils

from ..core.errors import UserError

Tree = TypeVar("Tree")


class DistributedError(ValueError, UserError):
    """A run over several processes that cannot start: flags that do not fit, no cluster, PPO."""


def initialize(
    coordinator: str | None = None, num_processes: int | None = None, process_id: int | None = None
) -> None:
    """Join the run's other processes through ``jax.distributed``; call it before any JAX computation.

    ``coordinator`` is process 0's ``host:port``. Given none of the three, JAX
    detects them from a cluster's environment (SLURM, Open MPI, TPU pods); else
    all three are needed. CPU devices of different processes talk through gloo.
    """
    given = [value is not None for value in (coordinator, num_processes, process_id)]
    if any(given) and not all(given):
        raise DistributedError(
            "--coordinator, --num-processes and --process-id go together "
            "(or --distributed alone, to detect them from the cluster)"
        )
    if num_processes is not None and num_processes < 1:
        raise DistributedError(f"--num-processes must be at least 1, got {num_processes}")
    if num_processes is not None and not 0 <= process_id < num_processes:
        raise DistributedError(f"--process-id must be in 0..{num_processes - 1}, got {process_id}")
    jax.config.update("jax_cpu_collectives_implementation", "gloo")
    try:
        jax.distributed.initialize(coordinator, num_processes, process_id)
    except (ValueError, RuntimeError) as error:
        found = "" if all(given) else " (no SLURM, Open MPI or TPU environment detected?)"
        reason = str(error).strip().splitlines()[0] if str(error).strip() else type(error).__name__
        raise DistributedError(f"cannot join the other processes{found}: {reason}") from None


def is_writer() -> bool:
    """Whether this process writes the run's files: process 0, the only process of a one-process run."""
    return jax.process_index() == 0


def barrier(name: str) -> None:
    """Wait until every process of the run has reached the barrier ``name`` (at once in one process)."""
    if jax.process_count() > 1:
        multihost_utils.sync_global_devices(name)


def local(tree: Tree) -> Tree:
    """``tree`` with each array as this process's own copy of it, which NumPy and one-device code can use.

    An array replicated over several processes' devices has a copy here already,
    taken without communication; one split over them is gathered, which every
    process must then do at the same point. Arrays on this process's devices,
    and leaves that are not arrays, are left as they are.
    """
    return jax.tree.map(_local, tree)


def _local(leaf: object) -> object:
    if not isinstance(leaf, jax.Array) or leaf.is_fully_addressable:
        return leaf
    if leaf.sharding.is_fully_replicated:
        return leaf.addressable_data(0)
    return jnp.asarray(multihost_utils.process_allgather(leaf, tiled=True))
