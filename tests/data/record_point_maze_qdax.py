"""Record Point-Maze episodes from QDax 0.5.0 (the paper's stack) for qdframe's differential test.

Run in the reference environment of ``../shared/reference`` (QDax 0.5.0, brax 0.10.5, jax 0.4.30),
from the repository root:

    /path/to/venv-qdax/bin/python tests/data/record_point_maze_qdax.py

It writes ``tests/data/point_maze_qdax.npz``: for each episode the start position, the
actions QDax applied and the positions and done flags that followed. Four kinds of
episodes, 60 each: uniform random actions in [-1, 1] ("random"); large actions in
[-5, 5], clipped by the task ("large"); a controller that goes to one wall's open end
and then moves up and down across the wall's line near that end, from both sides
("grazing"); and a noisy controller that steers through both open ends to the goal
("through"), so that the goal step is compared too.
"""

from __future__ import annotations

from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
from qdax.tasks.brax.v1.envs.pointmaze import PointMaze

EPISODES_PER_KIND = 60
STEPS = 200
# Waypoints just past each wall's open end, then the goal.
WAYPOINTS = jnp.array([[-0.5, -0.48], [0.5, 0.22], [-0.5, 0.8]])
# The open ends: (-0.5, -0.5) of the lower wall, (0.5, 0.2) of the upper one.
OPEN_ENDS = jnp.array([[-0.5, -0.495], [0.5, 0.205]])


def through_action(position: jax.Array, step: jax.Array, key: jax.Array) -> jax.Array:
    """Head for the first waypoint not yet passed, at full speed, with noise around the wall ends."""
    stage = jnp.where(position[1] < -0.49, 0, jnp.where(position[1] < 0.21, 1, 2))
    target = WAYPOINTS[stage]
    noise = 0.6 * jax.random.normal(key, (2,))
    return 10.0 * (target - position) + noise


def grazing_action(position: jax.Array, step: jax.Array, key: jax.Array, end: jax.Array) -> jax.Array:
    """Reach a wall's open end, then cross its line up and down within about 0.03 of the end."""
    x_key, y_key = jax.random.split(key)
    swing = jnp.where((step // 3) % 2 == 0, 0.07, -0.07)
    target = end + jnp.stack([0.03 * jax.random.normal(x_key), swing + 0.02 * jax.random.normal(y_key)])
    return 10.0 * (target - position)


def main() -> None:
    env = PointMaze()
    reset_keys = jax.random.split(jax.random.PRNGKey(2024), 4 * EPISODES_PER_KIND)
    starts = jax.vmap(env.reset)(reset_keys)
    key_random, key_large, key_grazing = jax.random.split(jax.random.PRNGKey(7), 3)
    kinds = {
        "random": jax.random.uniform(key_random, (EPISODES_PER_KIND, STEPS, 2), minval=-1.0, maxval=1.0),
        "large": jax.random.uniform(key_large, (EPISODES_PER_KIND, STEPS, 2), minval=-5.0, maxval=5.0),
    }

    def replay(start, actions):
        def step(state, action):
            state = env.step(state, action)
            return state, (state.obs, state.done)

        _, (positions, dones) = jax.lax.scan(step, start, actions)
        return actions, positions, dones

    def steer(controller, start, key):
        def step(state, inputs):
            index, key = inputs
            action = controller(state.obs, index, key)
            state = env.step(state, action)
            return state, (action, state.obs, state.done)

        inputs = (jnp.arange(STEPS), jax.random.split(key, STEPS))
        _, (actions, positions, dones) = jax.lax.scan(step, start, inputs)
        return actions, positions, dones

    def episodes(index):
        return jax.tree_util.tree_map(lambda leaf: leaf[index], starts)

    parts = []
    for number, actions in enumerate(kinds.values()):
        rows = slice(number * EPISODES_PER_KIND, (number + 1) * EPISODES_PER_KIND)
        parts.append(jax.jit(jax.vmap(replay))(episodes(rows), actions))
    grazing_keys = jax.random.split(key_grazing, 2 * EPISODES_PER_KIND)
    ends = OPEN_ENDS[jnp.arange(EPISODES_PER_KIND) % 2]
    rows = slice(2 * EPISODES_PER_KIND, 3 * EPISODES_PER_KIND)
    graze = jax.vmap(lambda s, k, e: steer(lambda p, i, k: grazing_action(p, i, k, e), s, k))
    parts.append(jax.jit(graze)(episodes(rows), grazing_keys[:EPISODES_PER_KIND], ends))
    rows = slice(3 * EPISODES_PER_KIND, 4 * EPISODES_PER_KIND)
    through = jax.vmap(lambda s, k: steer(through_action, s, k))
    parts.append(jax.jit(through)(episodes(rows), grazing_keys[EPISODES_PER_KIND:]))
    actions, positions, dones = (np.concatenate([np.asarray(p[i]) for p in parts]) for i in range(3))
    kind = np.repeat(np.array(["random", "large", "grazing", "through"]), EPISODES_PER_KIND)
    out = Path(__file__).with_name("point_maze_qdax.npz")
    np.savez_compressed(
        out,
        starts=np.asarray(starts.obs, np.float32),
        actions=actions.astype(np.float32),
        positions=positions.astype(np.float32),
        dones=dones.astype(np.float32),
        kind=kind,
    )
    reached = dones.max(axis=1) > 0
    counts = {name: int(reached[kind == name].sum()) for name in sorted(set(kind.tolist()))}
    print(f"wrote {out}: {len(kind)} episodes; goal reached in", counts)


if __name__ == "__main__":
    main()
