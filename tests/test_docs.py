"""Code in the docs runs: the stateful plugin descriptor of the configuration page."""

import re
import sys
import types
from pathlib import Path

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from qdframe import Experiment
from qdframe.engine.assembly import features_example
from qdframe.engine.map_elites import MAPElites

from helpers import unstructured_archive

DOCS = Path(__file__).resolve().parents[1] / "docs"


def example(name: str) -> types.ModuleType:
    """The Python block after ``<!-- example: name -->`` in the docs, run as a module."""
    text = (DOCS / "configuration.md").read_text()
    code = re.search(rf"<!-- example: {name} -->\n```python\n(.*?)```", text, re.S).group(1)
    module = types.ModuleType(f"docs_example_{name}")
    sys.modules[module.__name__] = module  # equinox and pydantic resolve annotations through it
    exec(compile(code, f"docs/configuration.md ({name})", "exec"), module.__dict__)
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
        emitter=experiment.emitter.build(env, 16),
        fitness_offset=env.fitness_offset,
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
