"""The paper's walker (``brax.v1``, the engine QDax 0.5.0 ran on) under two fixed controllers.

Runs only in the reference environment of ``shared/reference`` (brax 0.10.5 still
ships ``brax.v1``), from the repository root:

    /path/to/venv-qdax/bin/python scripts/walker_v1_reference.py

It prints the return and episode length (the walker falls, ending the episode)
of ``still`` (zero torques) and ``sine`` (torques ``0.25 sin(2 pi 2 t + phase)``,
legs in antiphase, ankles at half amplitude): the two open-loop controllers of
``scripts/walker_pipelines.py``, to set the old engine beside the current
pipelines. Start states come from the v1 env's own reset, 8 keys.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
from brax.v1 import envs

STEPS = 1000
EPISODES = 8


def main() -> None:
    env = envs.get_environment("walker2d")
    dt = env.sys.config.dt
    sides = jnp.array([0.0, 0.0, 0.0, jnp.pi, jnp.pi, jnp.pi])
    share = jnp.array([1.0, 1.0, 0.5, 1.0, 1.0, 0.5])
    controllers = {
        "still": lambda t: jnp.zeros(6),
        "sine": lambda t: 0.25 * share * jnp.sin(2 * jnp.pi * 2.0 * t * dt + sides),
    }

    def episode(key, controller):
        def step(carry, t):
            state, alive, total, length = carry
            after = env.step(state, controller(t))
            total = total + jnp.where(alive, after.reward, 0.0)
            return (after, alive & (after.done == 0), total, length + alive), None

        start = (env.reset(key), jnp.array(True), jnp.zeros(()), jnp.zeros((), jnp.int32))
        (_, _, total, length), _ = jax.lax.scan(step, start, jnp.arange(STEPS))
        return total, length

    keys = jax.random.split(jax.random.PRNGKey(0), EPISODES)
    print(f"brax.v1 walker2d, dt {dt:.3f}, {EPISODES} starts, {STEPS} steps at most")
    print(f"{'controller':<10} {'return (mean)':>14} {'length (mean)':>14}  lengths")
    for name, controller in controllers.items():
        total, length = jax.jit(jax.vmap(lambda k, c=controller: episode(k, c)))(keys)
        print(f"{name:<10} {float(total.mean()):>14.1f} {float(length.mean()):>14.1f}  {length.tolist()}")


if __name__ == "__main__":
    main()
