"""Assembling a MAP-Elites run from an `Experiment`: every component built, the first population scored."""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING, Any

import equinox as eqx
import jax
from jaxtyping import PyTree

from ..core.errors import UserError
from ..core.protocols import Archive, Descriptor, Scorer, Task
from ..core.types import Genotypes, Key, policy_keys, population_size
from .devices import population_mesh, replicate
from .map_elites import MAPElites, QDState
from .placement import Placement

if TYPE_CHECKING:
    from ..experiment import Experiment


class Assembly(eqx.Module):
    """The built components of an experiment and the state to start the loop from."""

    env: Task
    algorithm: MAPElites
    state: QDState


class Parts(eqx.Module):
    """An experiment's components before anything is evaluated: what an ask/tell user starts from.

    ``archive`` is empty and ``population`` the initial genotypes; evaluate them and
    pass both to `MAPElites.start` with ``key`` (the experiment's ``run`` key, as `assemble` uses it).
    """

    env: Task
    algorithm: MAPElites
    archive: Archive
    population: Genotypes
    key: Key


def assemble(experiment: Experiment, env: Task | None = None) -> Assembly:
    """Build every component of a MAP-Elites ``experiment`` and its first state (its population scored).

    ``env``, if given, is the experiment's env already built: runs that differ only
    in seed share it, and so share their compiled programs (a Brax task is a static
    part of every program and compares by identity).
    """
    parts = build_parts(experiment, env)
    state = eqx.filter_jit(MAPElites.init)(parts.algorithm, parts.archive, parts.population, key=parts.key)
    return Assembly(env=parts.env, algorithm=parts.algorithm, state=state)


def build_parts(experiment: Experiment, env: Task | None = None) -> Parts:
    """Every component of a MAP-Elites ``experiment``, its empty archive and initial population (`Parts`)."""
    keys = experiment.keys()
    env = experiment.env.build() if env is None else env
    make_policy = experiment.policy.build(env)
    descriptor = _build("descriptor", lambda: experiment.descriptor.build(env, key=keys["descriptor"]))
    population, example = draw_population(make_policy, keys["population"], experiment.batch_size)
    scorer = experiment.scorer.build(env, key=keys["start"])
    extras_example = features_example(scorer, descriptor, population)
    archive: Archive = _build(
        "archive", lambda: experiment.archive.build(descriptor, example, extras_example, key=keys["archive"])
    )
    mesh = population_mesh(experiment.algorithm.devices, experiment.batch_size)
    algorithm = MAPElites(
        scorer=scorer,
        descriptor=descriptor,
        emitter=_build(
            "emitter", lambda: experiment.emitter.build(env, descriptor.space, experiment.batch_size)
        ),
        fitness_offset=env.facts.fitness_offset,
        placement=Placement(mesh),
    )
    algorithm, archive, population = replicate((algorithm, archive, population), mesh)
    return Parts(env=env, algorithm=algorithm, archive=archive, population=population, key=keys["run"])


@eqx.filter_jit
def draw_population(make_policy: Callable[[Key], PyTree], key: Key, size: int) -> tuple[Genotypes, PyTree]:
    """``size`` policies drawn from ``key``'s split, and one from ``key`` itself (the archive's example).

    One compiled program, shared by calls whose factories compare equal (the seeds of an
    experiment, for `MLPConfig`'s); drawn eagerly, each layer's weights took compiles of their own.
    """
    return eqx.filter_vmap(make_policy)(jax.random.split(key, size)), make_policy(key)


def features_example(scorer: Scorer, descriptor: Descriptor, population: Genotypes) -> PyTree:
    """Shapes and dtypes of one policy's ``descriptor.features``: what an archive keeps per elite.

    Found by tracing ``population``'s scoring (nothing runs). A fixed descriptor
    keeps no features (``{}``); its scoring, seconds to trace on a Brax task, is skipped.
    """
    if not descriptor.learned:
        return {}
    keys = policy_keys(jax.random.key(0), population_size(population))
    features = jax.eval_shape(lambda: descriptor.features(scorer(population, keys=keys)[1]))
    return jax.tree.map(lambda leaf: jax.ShapeDtypeStruct(leaf.shape[1:], leaf.dtype), features)


class ComponentBuildError(ValueError, UserError):
    """A component that refused what it was built with (a grid over the simplex), named by its field."""


def _build(field: str, make: Any) -> Any:
    """Run a component's build, prefixing a failure with the field it came from."""
    try:
        return make()
    except ValueError as error:
        raise ComponentBuildError(f"{field}: {error}") from error
