"""Small builders shared by the tests, and a walk over a program's equations."""

from collections.abc import Iterator

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from qdframe.archives import CVTArchive, CVTArchiveConfig, UnstructuredArchive, UnstructuredArchiveConfig
from qdframe.core.config import ComponentConfig
from qdframe.core.spaces import Box
from qdframe.core.types import Evaluation, Rollout, policy_keys
from qdframe.descriptors.occupancy import Occupancy, OccupancyConfig

ARENA = Box(-jnp.ones(2), jnp.ones(2))
"""Point-Maze's arena as a descriptor space (the custom descriptor's): what emitters are built seeing."""


def defaults(config: type, *fields: str, **changes) -> dict:
    """The defaults of ``config``'s (pydantic) ``fields``, with ``changes``: the one source of each.

    For tests that make a module directly, since a module's fields have no defaults of their own.
    """
    values = {name: config.model_fields[name].get_default(call_default_factory=True) for name in fields}
    return values | changes


def make_rollout(
    observations, actions, mask, *, positions=None, repeats=1, rewards=None, dones=None
) -> Rollout:
    """A `Rollout` from NumPy-like arrays (``batch time ...``); rewards and dones default to zeros.

    Built in NumPy and then put on the device: an eager JAX op would compile a program
    for each new shape.
    """
    observations = np.asarray(observations, dtype=np.float32)
    mask = np.asarray(mask, dtype=bool)
    batch, time = mask.shape
    zeros = np.zeros((batch, time))
    arrays = {
        "observations": observations,
        "actions": np.asarray(actions, dtype=np.float32),
        "rewards": np.asarray(zeros if rewards is None else rewards, np.float32),
        "dones": np.asarray(zeros if dones is None else dones, bool),
        "mask": mask,
        "final_observations": observations[:, -1],
        "extras": {} if positions is None else {"position": np.asarray(positions, dtype=np.float32)},
    }
    return Rollout(**jax.tree.map(jnp.asarray, arrays), repeats=repeats)


def prefix_mask(lengths, time) -> np.ndarray:
    """``mask[b, t] = t < lengths[b]``."""
    return np.arange(time)[None, :] < np.asarray(lengths)[:, None]


def make_evaluation(genotypes, rollout, *, fitness=None, descriptors=None, status=None) -> Evaluation:
    """An `Evaluation` of ``rollout``'s policies; fitness, descriptors (1-d) and status default to zeros.

    The improvement is the fitness (every niche empty), as for a first insertion.
    """
    policies = rollout.policies
    fitness = np.zeros(policies, np.float32) if fitness is None else np.asarray(fitness, np.float32)
    descriptors = np.zeros((policies, 1), np.float32) if descriptors is None else np.asarray(descriptors)
    status = np.zeros(policies, np.int32) if status is None else np.asarray(status, np.int32)
    arrays = {"fitness": fitness, "descriptors": descriptors, "status": status, "improvement": fitness}
    return Evaluation(genotypes=genotypes, trace=rollout, **jax.tree.map(jnp.asarray, arrays))


def describe(descriptor, rollout: Rollout, state=None):
    """``descriptor``'s descriptors of ``rollout``, one key per policy drawn from key 0."""
    return descriptor(
        state,
        rollout,
        keys=policy_keys(jax.random.key(0), rollout.policies),
    )


def equations(jaxpr: jax.extend.core.Jaxpr) -> Iterator[jax.extend.core.JaxprEqn]:
    """Every equation of ``jaxpr``, those of inner jaxprs (``lax.map``'s scan, a ``pjit``) included."""
    for equation in jaxpr.eqns:
        yield equation
        for value in equation.params.values():
            inner = getattr(value, "jaxpr", value)
            if hasattr(inner, "eqns"):
                yield from equations(inner)


def primitive_names(function, *arguments) -> set[str]:
    """The names of the primitives ``function(*arguments)`` traces to."""
    return {equation.primitive.name for equation in equations(jax.make_jaxpr(function)(*arguments).jaxpr)}


def cvt_archive(centroids, genotype_example, extras_example=None) -> CVTArchive:
    """An empty `CVTArchive` over ``centroids`` with the ``cvt`` config's search."""
    options = defaults(CVTArchiveConfig, "search", "recall_target")
    return CVTArchive(centroids, genotype_example, extras_example, **options, transport=None)


def unstructured_archive(capacity, descriptor_size, genotype_example, extras_example=None, **options):
    """An empty `UnstructuredArchive` with the ``unstructured`` config's defaults, but for ``options``."""
    fields = ("threshold", "target_size", "control", "control_every", "gain")
    settings = defaults(UnstructuredArchiveConfig, *fields, **options)
    return UnstructuredArchive(capacity, descriptor_size, genotype_example, extras_example, **settings)


def occupancy(bins, bounds, **options) -> Occupancy:
    """An `Occupancy` descriptor over ``bins`` with the ``occupancy`` config's defaults but ``options``."""
    fields = ("parts", "squash", "chunk_size", "search", "recall_target", "discount")
    return Occupancy(bins, bounds, **defaults(OccupancyConfig, *fields, **options))


def extra_marks(config: type[ComponentConfig]) -> list[pytest.MarkDecorator]:
    """A test of ``config``'s component: unmarked, or, for a component of an optional extra, marked
    ``extra`` and skipped where the extra is not installed (``make test-extras`` installs them)."""
    if config.extra is None:
        return []
    missing = not config.extra.installed()
    return [pytest.mark.extra, pytest.mark.skipif(missing, reason=f"needs {config.extra.install}")]


def rows_of(table) -> tuple[tuple, ...]:
    """A report table's rows (a DataFrame's), as tuples of its cells."""
    return tuple(table.itertuples(index=False, name=None))
