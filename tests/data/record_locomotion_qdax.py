"""Record QDax 0.5.0's Brax suite tasks (``qdax.tasks.brax.v2``) under a fixed action sequence.

Run in the reference environment of ``../shared/reference`` (QDax 0.5.0, brax 0.10.5, jax 0.4.30),
from the repository root:

    /path/to/venv-qdax/bin/python tests/data/record_locomotion_qdax.py

It writes ``tests/data/locomotion_qdax.npz``. For each task (``ant_uni`` ... ``humanoid_omni``),
created as QDax's examples create it but with its fixed initial state (so that both stacks
start from one pose) and without auto-reset, on the spring pipeline: the actions (uniform in
[-1, 1], seed 0), and after the reset and each of ``STEPS`` steps the reward, done flag,
QDax's ``state_descriptor``, the forward-reward metric, the joint positions and velocities
and the links' world positions and rotations (what contacts are computed from); the
observations of the reset and the first step only.
"""

from __future__ import annotations

from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import qdax.tasks.brax.v2 as environments
from qdax.tasks.brax.v2.wrappers.locomotion_wrappers import FORWARD_REWARD_NAMES

STEPS = 100
TASKS = (
    "ant_uni",
    "ant_omni",
    "walker2d_uni",
    "halfcheetah_uni",
    "hopper_uni",
    "humanoid_uni",
    "humanoid_omni",
)
OUT = Path(__file__).with_name("locomotion_qdax.npz")


def record(task: str) -> dict[str, np.ndarray]:
    """One task's episode under seeded uniform actions, every state's records stacked over time."""
    env = environments.create(task, episode_length=STEPS, auto_reset=False, fixed_init_state=True)
    robot = environments._qdax_custom_envs[task]["env"]
    forward = FORWARD_REWARD_NAMES[robot]
    actions = np.random.default_rng(0).uniform(-1.0, 1.0, (STEPS, env.action_size)).astype(np.float32)

    def view(state):
        pipeline = state.pipeline_state
        return {
            "reward": state.reward,
            "done": state.done,
            "descriptor": state.info["state_descriptor"],
            "forward": state.metrics[forward],
            "q": pipeline.q,
            "qd": pipeline.qd,
            "x_pos": pipeline.x.pos,
            "x_rot": pipeline.x.rot,
            "obs": state.obs,
        }

    @jax.jit
    def episode(key):
        start = env.reset(key)

        def step(state, action):
            after = env.step(state, action)
            return after, view(after)

        _, steps = jax.lax.scan(step, start, jnp.asarray(actions))
        return jax.tree.map(lambda first, rest: jnp.concatenate([first[None], rest]), view(start), steps)

    records = jax.tree.map(np.asarray, episode(jax.random.PRNGKey(0)))
    return {"actions": actions, **records, "obs": records["obs"][:2]}


def main() -> None:
    arrays = {}
    for task in TASKS:
        for name, array in record(task).items():
            arrays[f"{task}/{name}"] = array
        print(
            task, "done:", int(arrays[f"{task}/done"].any()), "descriptor", arrays[f"{task}/descriptor"].shape
        )
    np.savez_compressed(OUT, **arrays)
    print(f"wrote {OUT} ({OUT.stat().st_size / 1000:.0f} kB)")


if __name__ == "__main__":
    main()
