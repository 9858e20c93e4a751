"""What the installed Brax needs from JAX and JAX no longer has: ``jax.device_put_replicated``.

brax 0.14.2's PPO trainer (``brax.training.agents.ppo.train``) places its
training state on the devices with ``jax.device_put_replicated``, which JAX
0.10 removed, so ``ppo.train`` fails before its first step. Brax fixed it
upstream (commit 303d89d, 2026-03: a ``Mesh`` and ``NamedSharding`` instead)
but has not released the fix. `replicated_shim` provides the function, with its
old contract, for the duration of a training, only where JAX lacks it (checked
by feature, not by version). Delete it once a released brax no longer calls
``jax.device_put_replicated``.

`brax_numpy` is the other thing Brax's trainer assumes: JAX's default NumPy
rules (standard dtype promotion, implicit rank promotion), which qdframe's tests
make strict.
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterator, Sequence

import jax
import jax.numpy as jnp
import numpy as np
from jax.sharding import Mesh, NamedSharding, PartitionSpec
from jaxtyping import PyTree

MISSING = "device_put_replicated"


def device_put_replicated(value: PyTree, devices: Sequence[jax.Device]) -> PyTree:
    """``value`` stacked once per device along a new leading axis, row ``i`` on device ``i``."""
    sharding = NamedSharding(Mesh(np.asarray(devices), ("device",)), PartitionSpec("device"))
    return jax.tree.map(lambda leaf: jax.device_put(jnp.stack([leaf] * len(devices)), sharding), value)


@contextlib.contextmanager
def brax_numpy() -> Iterator[None]:
    """Within this block JAX follows its default promotion rules, whatever the process chose."""
    with jax.numpy_dtype_promotion("standard"), jax.numpy_rank_promotion("allow"):
        yield


@contextlib.contextmanager
def replicated_shim() -> Iterator[None]:
    """Within this block ``jax.device_put_replicated`` exists (as JAX's was, if JAX has none)."""
    if hasattr(jax, MISSING):
        yield
        return
    setattr(jax, MISSING, device_put_replicated)
    try:
        yield
    finally:
        delattr(jax, MISSING)
