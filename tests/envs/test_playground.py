"""MuJoCo Playground's DM Control Suite tasks through the adapter (``make test-extras``).

The adapter adds nothing to Playground's dynamics: from each of its states,
Playground's own step gives the same next observation and reward. The feet's
contacts and the torso's position, read from MJX's data, agree with MuJoCo's C
engine at the state each step started from. Without the extra, building the
task fails naming the command that installs it.
"""

import sys

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
import pytest

from qdframe import Experiment
from qdframe.core.optional import MissingPackageError
from qdframe.envs._brax_task import brax_numerics
from qdframe.envs.playground import FAMILIES, PLAYGROUND, PlaygroundConfig

from helpers import extra_marks
from tiny import TINY

needs_playground = extra_marks(PlaygroundConfig)
"""The marks of a test that runs Playground: ``extra``, and a skip where it is not installed."""
STEPS = 60
MARGIN = 0.01
"""Metres from the floor within which MJX's and MuJoCo C's contacts may differ."""


def random_actions(env, steps: int) -> jnp.ndarray:
    key = jax.random.key(3)
    return jax.random.uniform(key, (steps, env.action_size), minval=-1.0, maxval=1.0)


@pytest.mark.parametrize(
    "task",
    [
        pytest.param(family.tasks[-1], marks=[pytest.mark.brax, *needs_playground])
        for family in FAMILIES.values()
    ],
)
def test_the_adapter_steps_playground_s_own_states(task):
    env = PlaygroundConfig(task=task, episode_length=STEPS).build()
    actions = random_actions(env, STEPS)

    def ours(key):
        def step(state, action):
            after = env.step(state, action)
            data = after.pipeline_state
            return after, (state, after, after.info["feet"], after.info["position"], data.qpos, data.qvel)

        return jax.lax.scan(step, env.reset(key), actions)[1]

    states, afters, feet, positions, qpos, qvel = jax.jit(ours)(jax.random.key(0))
    # Playground's own step from each of the adapter's states: the same next state, to the rounding
    # of two programs compiled apart (largest gap seen: 1.6e-4 in a velocity of 12, through the
    # contact solver's few iterations)
    with brax_numerics():
        theirs = jax.jit(jax.vmap(env.inner.step))(
            env.inner_state(
                data=states.pipeline_state,
                obs=states.obs,
                reward=states.reward,
                done=states.done,
                metrics=states.metrics,
                info=states.info,
            ),
            actions,
        )
    np.testing.assert_allclose(afters.obs, theirs.obs, rtol=1e-3, atol=1e-3)
    np.testing.assert_allclose(afters.reward, theirs.reward, rtol=1e-3, atol=1e-5)
    assert feet.shape == (STEPS, len(next(f.feet for f in FAMILIES.values() if task in f.tasks)))
    low, high = env.facts.position_bounds
    assert np.all((np.asarray(positions) >= low) & (np.asarray(positions) <= high))
    # MuJoCo's C engine at the state each step reached: the same torso position, and every foot
    # clearly on the floor (deeper than MARGIN) touching, every foot clearly off it not. Within
    # MARGIN, MJX's capsule-plane contacts and C's disagree by millimetres.
    model = env.inner.mj_model
    data = mujoco.MjData(model)
    feet_geoms = [np.flatnonzero(np.asarray(env.foot_of_geom) == foot) for foot in range(env.feet)]
    clear, offsets = 0, []
    for t in range(STEPS):
        data.qpos[:], data.qvel[:] = np.asarray(qpos[t]), np.asarray(qvel[t])
        mujoco.mj_forward(model, data)
        offsets.append(np.max(np.abs(data.xpos[env.torso, :2] - np.asarray(positions[t]))))
        for foot, geoms in enumerate(feet_geoms):
            gap = min(mujoco.mj_geomDistance(model, data, env.floor_geom, g, 1.0, None) for g in geoms)
            if abs(gap) > MARGIN:
                assert feet[t, foot] == float(gap < 0), (t, foot, gap)
                clear += 1
    print(f"{task}: {clear} foot-steps clear of the floor's margin, all as MuJoCo C has them")
    assert clear >= STEPS // 2 and max(offsets) < 1e-4


@pytest.mark.parametrize("task", [pytest.param("WalkerWalk", marks=[pytest.mark.brax, *needs_playground])])
def test_a_tiny_run_finishes_with_feet_contact_descriptors(task):
    env = {"name": "playground", "task": task, "episode_length": 20}
    experiment = Experiment.model_validate(TINY | {"env": env, "descriptor": {"name": "foot-contact"}})
    result = experiment.run(progress=False)
    assert np.all(np.isfinite(result.metrics["max_fitness"]))
    archive = result.state.archive
    descriptors = np.asarray(archive.descriptors)[np.asarray(archive.filled)]
    assert descriptors.shape[1] == 2 and np.all((descriptors >= 0) & (descriptors <= 1))


def test_without_the_extra_the_task_fails_when_built_naming_the_install(monkeypatch):
    monkeypatch.setitem(sys.modules, PLAYGROUND.module, None)
    assert not PLAYGROUND.installed()
    config = PlaygroundConfig(task="HopperHop")  # validates: the names are qdframe's
    with pytest.raises(MissingPackageError, match=r"mujoco_playground.*pip install 'qdframe\[playground\]'"):
        config.build()
