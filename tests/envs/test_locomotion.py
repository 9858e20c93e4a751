"""QDax's Brax suite tasks beside QDax 0.5.0 on brax 0.10.5 (``tests/data/locomotion_qdax.npz``).

The fixture holds, for each task, a fixed action sequence from QDax's fixed initial state
and what followed. Descriptors computed here from QDax's own link poses must equal QDax's;
the physics of the two Brax versions may drift apart, and the tests bound by how much.
"""

from functools import cache
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from brax.base import Transform

from qdframe.envs._brax_task import brax_numerics
from qdframe.envs.locomotion import (
    AntOmniConfig,
    AntUniConfig,
    HalfCheetahUniConfig,
    HopperUniConfig,
    HumanoidOmniConfig,
    HumanoidUniConfig,
    LocomotionTask,
    Walker2DUniConfig,
)

pytestmark = pytest.mark.brax

FIXTURE = np.load(Path(__file__).parents[1] / "data" / "locomotion_qdax.npz")
CONFIGS = {
    "ant_uni": AntUniConfig,
    "ant_omni": AntOmniConfig,
    "walker2d_uni": Walker2DUniConfig,
    "halfcheetah_uni": HalfCheetahUniConfig,
    "hopper_uni": HopperUniConfig,
    "humanoid_uni": HumanoidUniConfig,
    "humanoid_omni": HumanoidOmniConfig,
}
STEPS = 100


def qdax(task: str, name: str) -> np.ndarray:
    """QDax's record ``name`` of ``task``: the reset's first, then one row per step."""
    return FIXTURE[f"{task}/{name}"]


@cache
def task(name: str) -> LocomotionTask:
    return CONFIGS[name](episode_length=STEPS, fixed_start=True).build()


@cache
def replay(name: str) -> dict[str, np.ndarray]:
    """The fixture's actions from the fixed start here: rewards, dones, joint positions, extras."""
    env = task(name)

    @jax.jit
    def episode(key):
        start = env.reset(key)

        def step(state, action):
            after = env.step(state, action)
            keep = {"reward": after.reward, "done": after.done, "q": after.pipeline_state.q}
            return after, keep | {name: after.info[name] for name in after.info if name in EXTRAS}

        return start, jax.lax.scan(step, start, jnp.asarray(qdax(name, "actions")))[1]

    start, steps = episode(jax.random.key(0))
    return {"start_q": np.asarray(start.pipeline_state.q)} | jax.tree.map(np.asarray, steps)


EXTRAS = ("position", "feet", "now_position", "now_feet")


@pytest.mark.parametrize("name", CONFIGS)
def test_descriptors_from_qdax_link_poses_equal_qdax_s(name):
    """Feet contacts and torso x-y from QDax's poses after each step are QDax's state descriptors.

    The reset's is left out: QDax's fixed initial state keeps the descriptor of the random
    reset it replaced, where qdframe describes the fixed pose. QDax's ant has no feet (its
    ``brax.v1`` names match no link), so its descriptor is empty and qdframe's has four.
    """
    env, descriptor = task(name), qdax(name, "descriptor")[1:]
    poses = Transform(pos=jnp.asarray(qdax(name, "x_pos"))[1:], rot=jnp.asarray(qdax(name, "x_rot"))[1:])
    if env.omni:
        np.testing.assert_array_equal(np.asarray(poses.pos[:, 0, :2]), descriptor)
        return
    with brax_numerics():
        feet = np.asarray(jax.jit(jax.vmap(env.touching))(poses))
    if name == "ant_uni":
        assert descriptor.shape == (STEPS, 0) and feet.shape == (STEPS, 4)
        assert 0 < feet.mean() < 1
    else:
        np.testing.assert_array_equal(feet, descriptor)


# Bounds on |qdframe - QDax| of the reward and of every joint position after 1, 10 and 100 steps:
# about 10 times the largest seen (brax 0.14.2 against 0.10.5, jax 0.10.2 against 0.4.30, x86-64).
# After 1 step every task agrees to float32 rounding; after 100, only the half-cheetah has drifted
# far (0.28 in the reward, 0.92 in a joint), the others by 3e-4 at most. `-s` prints the figures.
DRIFT = {1: (1e-5, 3e-4), 10: (5e-4, 1e-3), 100: (3.0, 10.0)}


@pytest.mark.parametrize("name", CONFIGS)
def test_the_same_actions_from_the_same_start_follow_qdax(name):
    ours = replay(name)
    np.testing.assert_array_equal(ours["start_q"], qdax(name, "q")[0])
    seen = []
    for step, (reward_atol, q_atol) in DRIFT.items():
        reward = abs(float(ours["reward"][step - 1]) - float(qdax(name, "reward")[step]))
        joints = float(np.abs(ours["q"][step - 1] - qdax(name, "q")[step]).max())
        seen.append(f"step {step}: reward {reward:.1e}, joints {joints:.1e}")
        assert reward <= reward_atol and joints <= q_atol, seen[-1]
    print(f"{name}: " + "; ".join(seen))
    # QDax's last step is done by truncation; before it, the two stacks end episodes alike.
    np.testing.assert_array_equal(ours["done"][: STEPS - 1], qdax(name, "done")[1:STEPS])


@pytest.mark.parametrize("name", ["walker2d_uni", "ant_omni"])
def test_a_step_records_the_extras_of_the_state_its_action_was_taken_in(name):
    """QDax's transitions carry the descriptor of the state before each step; so do these tasks."""
    ours = replay(name)
    for extra in ("position", "feet") if "now_feet" in ours else ("position",):
        np.testing.assert_array_equal(ours[extra][1:], ours[f"now_{extra}"][:-1])


def test_the_facts_give_qdax_s_qd_offset_and_the_omni_box():
    omni, uni = AntOmniConfig(episode_length=250).build(), Walker2DUniConfig(episode_length=100).build()
    assert omni.facts.fitness_offset == -3.0 * 250
    assert omni.facts.position_bounds == ((-30.0, -30.0), (30.0, 30.0))
    assert uni.facts.fitness_offset == pytest.approx(-1.413 * 100)
    assert uni.facts.position_bounds == omni.facts.position_bounds
    assert omni.rollout_extras == ("position",) and uni.rollout_extras == ("position", "feet")
