"""Where a generation's batch is computed: on one device, or split by policy over a mesh's devices.

`Placement` is the layer around evaluation that the QD step calls without
knowing about devices: `Placement.per_policy` runs a function of a batch on
each device's share of it, and `Placement.spread` lays out state whose rows the
devices hold apart. A component whose state splits that way says how itself
(`qdframe.core.protocols.SplitsByRow`, e.g. the replay buffer), so the loop
names no component.
"""

from __future__ import annotations

import functools
from collections.abc import Callable

import equinox as eqx
import jax
from jax.sharding import Mesh, NamedSharding, PartitionSpec
from jaxtyping import PyTree

from ..core.protocols import SplitsByRow

POPULATION = "population"
"""The mesh axis a batch of offspring is split along."""


class Placement(eqx.Module):
    """The devices each generation's batch is split over: ``mesh`` (along `POPULATION`), or none.

    The result does not depend on the device count, since every policy's
    randomness comes from its own key and a device's share never meets another's.
    """

    mesh: Mesh | None = eqx.field(static=True, default=None)

    @property
    def devices(self) -> int:
        """Devices a batch is split over (the size of ``mesh``, or 1)."""
        return 1 if self.mesh is None else self.mesh.size

    def per_policy(self, share: Callable, replicated: int = 0) -> Callable:
        """``share`` as it runs here: alone, or on each device of ``mesh`` for its part of the batch.

        The arguments are split along their leading (policy) axis, but for the
        last ``replicated`` ones, which every device sees whole. Inside
        `qdframe.engine.run.run_mapped`'s grid (seeds side by side, each over its
        row of devices), every device already runs its own program: it takes its
        part by its index along `POPULATION` and gathers the row's parts back.
        """
        if self.mesh is None:
            return share
        if _inside_grid():
            return functools.partial(_on_this_device, share, replicated)
        split, whole = PartitionSpec(POPULATION), PartitionSpec()

        def sharded(*arguments):
            specs = tuple(split if i < len(arguments) - replicated else whole for i in range(len(arguments)))
            # No collectives: a device's share never meets another's, so the replication checks are moot.
            return jax.shard_map(share, mesh=self.mesh, in_specs=specs, out_specs=split, check_vma=False)(
                *arguments
            )

        return sharded

    def spread(self, tree: PyTree) -> PyTree:
        """``tree`` with every `SplitsByRow` node's rows split over ``mesh``, as the node says.

        Inside `qdframe.engine.run.run_mapped`'s grid each device of a row keeps its seed's whole state.
        """
        if self.mesh is None or _inside_grid():
            return tree
        rows = NamedSharding(self.mesh, PartitionSpec(POPULATION))

        def split(node: PyTree) -> PyTree:
            return node.split_rows(rows) if isinstance(node, SplitsByRow) else node

        return jax.tree.map(split, tree, is_leaf=lambda node: isinstance(node, SplitsByRow))


def _inside_grid() -> bool:
    """Whether this is traced inside `run_mapped`'s grid, where every device already runs its own part."""
    return POPULATION in jax.sharding.get_abstract_mesh().manual_axes


def _on_this_device(share: Callable, replicated: int, *arguments):
    """``share`` on this device's part of the arguments (all but the last ``replicated``), gathered whole.

    For a program already split along `POPULATION` by hand: the part is the
    device's index along that axis; the gather puts the parts back in order.
    """
    index, parts = jax.lax.axis_index(POPULATION), jax.lax.axis_size(POPULATION)

    def mine(leaf: jax.Array) -> jax.Array:
        size = leaf.shape[0] // parts
        return jax.lax.dynamic_slice_in_dim(leaf, index * size, size)

    split = len(arguments) - replicated
    outputs = share(*jax.tree.map(mine, arguments[:split]), *arguments[split:])
    return jax.tree.map(lambda leaf: jax.lax.all_gather(leaf, POPULATION, tiled=True), outputs)
