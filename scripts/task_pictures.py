"""Draw the ant arenas with the torso paths of ants driven at the walls (docs/img/*-walls.png).

Ants start with their torso moving at 10 m/s, legs idle, in a fan of
directions; the paths show where the walls stop them. The same drive is what
``tests/envs/test_physics_tasks.py`` checks.

    python scripts/task_pictures.py
"""

from __future__ import annotations

from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from qdframe.engine.plots import plot_arena
from qdframe.envs._brax_task import brax_numerics
from qdframe.envs.ant_maze import AntMazeConfig
from qdframe.envs.ant_trap import AntTrapConfig

OUT = Path(__file__).resolve().parent.parent / "docs" / "img"


def driven_paths(env, start: tuple[float, float], angles: np.ndarray, speed: float, steps: int) -> list:
    """Torso ``(x, y)`` after every step of ants pushed from ``start`` along each angle."""

    def episode(angle):
        state = env.reset(jax.random.key(0))
        q = state.pipeline_state.q.at[0].set(start[0]).at[1].set(start[1])
        qd = state.pipeline_state.qd.at[0].set(speed * jnp.cos(angle)).at[1].set(speed * jnp.sin(angle))
        with brax_numerics():
            state = state.replace(pipeline_state=env.inner.pipeline_init(q, qd))

        def step(state, _):
            state = env.step(state, jnp.zeros(env.action_size))
            return state, state.info["position"]

        return jax.lax.scan(step, state, length=steps)[1]

    paths = np.asarray(jax.jit(jax.vmap(episode))(jnp.asarray(angles, dtype=jnp.float32)))
    return [np.concatenate([np.asarray([start]), path]) for path in paths]


def main() -> None:
    trap = AntTrapConfig().build()
    paths = driven_paths(trap, (8.0, 0.0), np.linspace(-0.5, 0.5, 9), 10.0, 80)
    title = "torsos pushed at 10 m/s, legs idle"
    plot_arena(
        trap.facts.layout, paths, 4, OUT / "ant-trap-walls.png", title=title, best_label="straight ahead"
    )
    maze = AntMazeConfig().build()
    paths = driven_paths(maze, (16.0, 0.0), np.linspace(-0.6, 0.6, 9), 12.0, 80)
    title = "torsos pushed at 12 m/s, legs idle"
    plot_arena(
        maze.facts.layout, paths, 4, OUT / "ant-maze-walls.png", title=title, best_label="straight ahead"
    )
    print(f"wrote {OUT / 'ant-trap-walls.png'} and {OUT / 'ant-maze-walls.png'}")


if __name__ == "__main__":
    main()
