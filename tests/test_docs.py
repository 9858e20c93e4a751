"""Code in the docs runs: the stateful plugin descriptor of the configuration page."""

import os
import re
import shlex
import subprocess
import sys
import types
from pathlib import Path

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from qdframe import Env, Experiment
from qdframe.engine.assembly import features_example
from qdframe.engine.map_elites import MAPElites, run_compiled

from helpers import cvt_archive, unstructured_archive

DOCS = Path(__file__).resolve().parents[1] / "docs"


def example(name: str, page: str = "configuration.md") -> types.ModuleType:
    """The Python block after ``<!-- example: name -->`` on the docs ``page``, run as a module."""
    text = (DOCS / page).read_text()
    code = re.search(rf"<!-- example: {name} -->\n```python\n(.*?)```", text, re.S).group(1)
    module = types.ModuleType(f"docs_example_{name.replace('-', '_')}")
    sys.modules[module.__name__] = module  # equinox and pydantic resolve annotations through it
    exec(compile(code, f"docs/{page} ({name})", "exec"), module.__dict__)
    return module


@pytest.mark.slow
def test_the_stateful_plugin_descriptor_of_the_docs_recentres_and_the_loop_redescribes():
    recentred = example("recentred")
    experiment = Experiment.model_validate(
        {
            "env": {"name": "point-maze", "episode_length": 30},
            "batch_size": 16,
            "descriptor": {"name": "random"},
        }
    )
    env = experiment.env.build()
    descriptor = recentred.RecentredConfig(every=3).build(env, key=jax.random.key(0))
    scorer = experiment.scorer.build(env, key=jax.random.key(1))
    make_policy = experiment.policy.build(env)
    population = eqx.filter_vmap(make_policy)(jax.random.split(jax.random.key(2), 16))
    extras = features_example(scorer, descriptor, population)
    archive = unstructured_archive(64, 2, make_policy(jax.random.key(3)), extras, threshold=0.05)
    algorithm = MAPElites(
        scorer=scorer,
        descriptor=descriptor,
        emitter=experiment.emitter.build(env, descriptor.space, 16),
        fitness_offset=env.facts.fitness_offset,
    )
    state = eqx.filter_jit(MAPElites.init)(algorithm, archive, population, key=jax.random.key(4))
    step = eqx.filter_jit(MAPElites.step)
    for generation in range(1, 4):
        centre = state.descriptor_state
        state, _ = step(algorithm, state)
        moved = not np.allclose(state.descriptor_state, centre)
        assert moved == (generation == 3)
    filled = np.asarray(state.archive.filled)
    expected = state.archive.extras["final"] - state.descriptor_state[None, :]
    np.testing.assert_allclose(state.archive.descriptors[filled], expected[filled], rtol=1e-5, atol=1e-6)
    assert jnp.sum(state.archive.filled) > 0


SPHERE = {
    "env": {"name": "sphere", "dimension": 10},
    "policy": {"name": "vector", "init": "uniform"},
    "scorer": {"name": "function"},
    "descriptor": {"name": "measures"},
    "archive": {"name": "grid", "cells": [20, 20]},
    "emitter": {"name": "iso-line", "iso_sigma": 0.1, "line_sigma": 0.2},
    "batch_size": 32,
}


def test_the_numpy_sphere_of_the_docs_is_the_sphere_task():
    numpy_sphere = example("numpy-sphere", "ask-tell.md").sphere
    solutions = np.random.default_rng(0).uniform(-7.0, 7.0, (64, 10)).astype(np.float32)
    fitness, measures = Experiment.model_validate(SPHERE).env.build().evaluate(jnp.asarray(solutions))
    expected_fitness, expected_measures = numpy_sphere(solutions)
    np.testing.assert_allclose(fitness, expected_fitness, rtol=1e-5, atol=1e-4)
    np.testing.assert_allclose(measures, expected_measures, rtol=1e-5, atol=1e-5)


@pytest.mark.slow
def test_the_ask_tell_loop_of_the_docs_fills_the_archive_the_compiled_loop_fills():
    generations = 30
    experiment = Experiment.model_validate(SPHERE | {"generations": generations})
    state, history = example("numpy-sphere", "ask-tell.md").run_outside_jax(experiment, generations)
    assembly = experiment.build()
    compiled, metrics = run_compiled(assembly.algorithm, assembly.state, generations)
    np.testing.assert_array_equal(state.archive.filled, compiled.archive.filled)
    np.testing.assert_allclose(state.archive.fitness, compiled.archive.fitness, rtol=1e-5)
    np.testing.assert_allclose(state.archive.genotypes, compiled.archive.genotypes, rtol=1e-5, atol=1e-6)
    for name in ("qd_score", "coverage", "max_fitness"):
        np.testing.assert_allclose([row[name] for row in history], metrics[name], rtol=1e-5)
    assert int(state.generation) == int(compiled.generation) == generations
    assert float(metrics["coverage"][-1]) > float(metrics["coverage"][0])  # the run did fill niches


def test_the_task_and_the_emitter_of_write_a_component_run_in_the_loop():
    drift = example("new-task", "write-a-component.md")
    gaussian = example("new-emitter", "write-a-component.md")
    env = drift.DriftConfig().build()
    assert isinstance(env, Env)
    experiment = Experiment.model_validate(
        {"descriptor": {"name": "last-position"}, "policy": {"name": "mlp", "hidden": [8]}}
    )
    descriptor = experiment.descriptor.build(env, key=jax.random.key(0))
    make_policy = experiment.policy.build(env)
    population = eqx.filter_vmap(make_policy)(jax.random.split(jax.random.key(1), 16))
    centroids = jax.random.uniform(jax.random.key(2), (32, 2), minval=-1)
    archive = cvt_archive(centroids, make_policy(jax.random.key(3)))
    algorithm = MAPElites(
        scorer=experiment.scorer.build(env, key=jax.random.key(4)),
        descriptor=descriptor,
        emitter=gaussian.GaussianConfig().build(env, descriptor.space, 16),
        fitness_offset=env.facts.fitness_offset,
    )
    state = eqx.filter_jit(MAPElites.init)(algorithm, archive, population, key=jax.random.key(5))
    first = int(jnp.sum(state.archive.filled))
    state, metrics = run_compiled(algorithm, state, 5)
    assert int(jnp.sum(state.archive.filled)) > first
    assert np.all(np.diff(np.asarray(metrics["max_fitness"])) >= 0)


def command_and_output(name: str, page: str) -> tuple[list[str], str]:
    """The command after ``<!-- command: name -->`` on the docs ``page``, and the output the page shows."""
    text = (DOCS / page).read_text()
    found = re.search(rf"<!-- command: {name} -->\n```bash\n(.*?)```.*?```text\n(.*?)```", text, re.S)
    return shlex.split(found.group(1).replace("\\\n", " ")), found.group(2)


@pytest.mark.slow
def test_getting_started_prints_what_its_two_seed_comparison_prints_today(tmp_path):
    """The page shows the command's output, from a process compiled as ``qdframe run`` compiles."""
    command, shown = command_and_output("seeds", "getting-started.md")
    out = command[command.index("--out") + 1]
    command[command.index("--out") + 1] = str(tmp_path)
    tests_only = ("XLA_FLAGS", "JAX_DISABLE_MOST_OPTIMIZATIONS")
    env = {name: value for name, value in os.environ.items() if name not in tests_only}
    done = subprocess.run(
        [sys.executable, "-m", "qdframe", *command[1:]], capture_output=True, text=True, env=env, timeout=900
    )
    assert done.returncode == 0, done.stderr
    assert done.stdout.replace(str(tmp_path), out) == shown
