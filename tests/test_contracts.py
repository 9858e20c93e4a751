"""Every registered component honours its protocol when it runs: built small, compiled, scanned.

Each component of each group (qdframe's own and any installed plugin's) takes the
place of its group's member in `tiny.TINY` (or `tiny.TINY_BLACK_BOX`, for a
component of black-box tasks only), at smoke size (`qdframe.app.smoke`), and the
experiment runs: the loop's generations in one ``lax.scan`` under ``jit``
(`MAPElites.run`), so that every protocol method is traced and run, the jaxtyping
hook checks each call's shapes, and the scan refuses a state whose tree
structure changes from one generation to the next. A component registered later
is covered without a test of its own.
"""

import copy

import equinox as eqx
import jax
import numpy as np
import pytest

from qdframe import Experiment
from qdframe.app.smoke import smoke_size
from qdframe.core.protocols import Archive, BlackBox, Descriptor, Emitter, Env, Scorer
from qdframe.core.registry import components
from qdframe.engine.map_elites import run_compiled

from helpers import extra_marks
from tiny import HEAVY_TASKS, TINY, TINY_BLACK_BOX

FIELDS = {
    "envs": "env",
    "policies": "policy",
    "scorers": "scorer",
    "descriptors": "descriptor",
    "archives": "archive",
    "emitters": "emitter",
    "algorithms": "algorithm",
}
"""Each component group and the experiment field that names its member."""

BASES = {"episodic": TINY, "black-box": TINY_BLACK_BOX}

SPACELESS_ARCHIVE = {"name": "unstructured", "capacity": 16}
"""The archive of a descriptor whose space has no box (a learned latent), which CVT centroids need."""


def tasks_it_fits(name: str, kind: str) -> list[str]:
    """The tasks of ``kind`` that record every extra the descriptor ``name`` reads, the tiny task first."""
    needs = set(components("descriptors")[name].model_construct().needs)
    tiny = BASES[kind]["env"]["name"]
    tasks = components("envs").items()
    fitting = [task for task, config in tasks if config.kind == kind and needs <= set(config.records)]
    return sorted(fitting, key=lambda task: task != tiny)


def cases() -> list:
    """One case per registered component: its group, name, the kind of task it runs on and its marks.

    A physics task compiles its step for tens of seconds (``brax``), and so does a
    descriptor that needs one (the walker's foot contacts); a trainer of its own
    (PPO) compiles whole (``slow``).
    """
    found = []
    for group, field in FIELDS.items():
        for name, config in components(group).items():
            kind = config.kind if group == "envs" else config.tasks[0]
            marks = []
            if (group == "envs" and ("backend" in config.model_fields or config.extra is not None)) or (
                group == "descriptors" and tasks_it_fits(name, kind)[:1] != [BASES[kind]["env"]["name"]]
            ):
                marks.append(pytest.mark.brax)
            if group == "envs" and name in HEAVY_TASKS:
                marks.append(pytest.mark.heavy)
            if group == "algorithms" and not config.keeps_archive:
                marks.append(pytest.mark.slow)
            marks += extra_marks(config)
            found.append(pytest.param(field, name, kind, id=f"{group}-{name}", marks=marks))
    return found


def experiment_with(field: str, name: str, kind: str) -> Experiment:
    """The tiny experiment of ``kind`` with the component ``name`` as its ``field``, at smoke size.

    A descriptor that reads an extra the tiny task does not record runs on the first task that does.
    """
    raw = copy.deepcopy(BASES[kind])
    raw[field] = {"name": name}
    if field == "descriptor" and (task := tasks_it_fits(name, kind)[0]) != raw["env"]["name"]:
        raw["env"] = {"name": task, "episode_length": raw["env"]["episode_length"]}
    algorithm = components("algorithms")[raw.get("algorithm", {}).get("name", "map-elites")]
    for unused in algorithm.unused:
        raw.pop(unused, None)
    return Experiment.model_validate(smoke_size(raw))


def partnered(field: str, name: str, kind: str) -> Experiment:
    """`experiment_with`, its other members changed where the component needs other partners.

    An archive that does not fit the tiny descriptor runs with the first descriptor
    it fits; a descriptor whose space has no box, with an unstructured archive.
    """
    experiment = experiment_with(field, name, kind)
    if "archive" in experiment.algorithm.unused:
        return experiment
    if field == "archive" and not builds(experiment, "archive"):
        for descriptor, config in components("descriptors").items():
            if kind not in config.tasks or experiment.env.name not in tasks_it_fits(descriptor, kind):
                continue
            trial = experiment.replace(descriptor={"name": descriptor})
            if builds(trial, "archive"):
                experiment = trial
                break
    elif field != "archive":
        descriptor = experiment.descriptor.build(experiment.env.build(), key=jax.random.key(0))
        try:
            descriptor.space.bounding_box(descriptor=name)
        except ValueError:
            experiment = experiment.replace(archive=SPACELESS_ARCHIVE)
    return experiment


def builds(experiment: Experiment, field: str) -> bool:
    """Whether ``experiment``'s ``field`` (its descriptor, or its archive) builds, nothing compiled."""
    env = experiment.env.build()
    try:
        descriptor = experiment.descriptor.build(env, key=jax.random.key(0))
        if field == "archive":
            example = experiment.policy.build(env)(jax.random.key(0))
            experiment.archive.build(descriptor, example, {}, key=jax.random.key(1))
    except ValueError:
        return False
    return True


@pytest.mark.parametrize(("field", "name", "kind"), cases())
def test_every_registered_component_runs_its_protocol_compiled_and_scanned(field, name, kind):
    experiment = partnered(field, name, kind)
    if not experiment.algorithm.keeps_archive:
        result = experiment.run(progress=False)
        assert result.metrics["generation"].size > 0
        assert np.all(np.isfinite(result.metrics["max_fitness"]))
        return
    assembly = experiment.build()
    qd, state = assembly.algorithm, assembly.state
    assert isinstance(assembly.env, Env | BlackBox)
    assert isinstance(qd.scorer, Scorer) and isinstance(qd.descriptor, Descriptor)
    assert isinstance(qd.emitter, Emitter) and isinstance(state.archive, Archive)
    before = jax.tree.structure(eqx.filter(state, eqx.is_array))
    final, metrics = run_compiled(qd, state, experiment.generations)
    assert jax.tree.structure(eqx.filter(final, eqx.is_array)) == before
    assert int(final.generation) == experiment.generations
    assert metrics["max_fitness"].shape == (experiment.generations,)
    assert bool(np.any(np.asarray(final.archive.filled)))
