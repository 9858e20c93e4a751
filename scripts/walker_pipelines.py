"""Walker 2D on several Brax pipelines: the same controllers and the same PGA-MAP-Elites run on each.

Part one rolls out fixed controllers, the same on every pipeline, from the
start state that qdframe's scorer draws for seed ``--seed`` (``--steps`` steps;
an episode ends when the walker falls):

- ``still``: zero torques, the walker left to itself;
- ``sine``: an open-loop gait, torques ``A sin(2 pi f t + phase)`` per joint
  (right and left legs in antiphase, knee in phase with the hip, ankle at half
  the amplitude);
- ``balanced sine``: such a wave (knee a quarter period behind the hip, ankle
  still) as joint-angle targets tracked by a PD law, plus feedback of the
  torso's pitch to hips and ankles (fixed gains; the one fixed controller that
  reads the observation);
- ``mlp <k>``: ``--policies`` random MLP policies, the ``walker2d-occupancy``
  preset's (64x64, QDax's LeCun-uniform draw), keyed as ``Experiment.build``
  keys a first population, scored by qdframe's ``RolloutScorer``.

For each it prints the return, the episode length, the ``foot-contact``
descriptor (fraction of valid steps each foot touches the ground) and the
torso's final x. ``--sweep`` first prints the gaits tried before choosing
these (episode length per pipeline, and how many stay up for all steps).

Part two runs the ``walker2d-smoke`` preset (PGA-MAP-Elites, foot-contact
archive) for ``--generations`` per pipeline and seed, with the episode
``--episode`` steps long, and prints best fitness, coverage and seconds per
generation after the first, compiling, chunk. Each run's elites are then
re-scored on every pipeline (same scorer and start state): how much of what was
learnt on one pipeline carries over to another. ``--generations 0`` skips part two.

    python scripts/walker_pipelines.py
    python scripts/walker_pipelines.py --sweep --generations 0 --backends spring generalized mjx
    python scripts/walker_pipelines.py --generations 200 --episode 200 --seeds 0 1 2
"""

from __future__ import annotations

import argparse
import time
from typing import NamedTuple

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from qdframe import Experiment
from qdframe.app.commands.options import COMPILE_CACHE, use_compile_cache
from qdframe.app.sources import load_raw
from qdframe.core.types import Rollout, policy_keys, population_size
from qdframe.descriptors.foot_contact import FootContactConfig
from qdframe.envs.walker2d import Walker2DConfig
from qdframe.scorers.rollout import RolloutScorerConfig

POSTURE = jnp.array([-0.2, -0.3, 0.0, -0.2, -0.3, 0.0])
"""Joint-angle targets of the PD gaits: hips and knees slightly bent, ankles level."""


class Gait(NamedTuple):
    """A fixed controller: an open-loop torque wave, a PD-tracked angle wave and pitch feedback.

    The wave of joint ``(side, j)`` is ``sin(2 pi f t + side_phase + j lag)``,
    with ``side_phase`` 0 (right) or pi (left), ``j`` 0 (hip), 1 (knee), 2
    (ankle); the ankle's wave is scaled by ``ankle_share``. Torque:
    ``open_amp wave + kp (POSTURE + track_amp wave - q) - kd qd + (pitch + 0.3 pitch rate) g``,
    ``g`` being ``hip_gain`` on the hips and ``ankle_gain`` on the ankles,
    clipped to [-1, 1]. ``kp = 0`` (and no gains) is a pure open-loop gait.
    """

    open_amp: float = 0.0
    track_amp: float = 0.0
    frequency: float = 1.0
    lag: float = 0.0
    ankle_share: float = 0.5
    kp: float = 0.0
    kd: float = 0.0
    hip_gain: float = 0.0
    ankle_gain: float = 0.0

    def label(self) -> str:
        if self.kp == 0:
            return f"open A={self.open_amp:.2f} f={self.frequency:.1f} lag={self.lag:+.2f}"
        return (
            f"PD A={self.track_amp:.2f} f={self.frequency:.1f} "
            f"hip {self.hip_gain:+.1f} ankle {self.ankle_gain:+.1f}"
        )


BALANCE = {"kp": 1.0, "kd": 0.3, "lag": np.pi / 2, "ankle_share": 0.0, "ankle_gain": -2.0}
"""The PD and pitch-feedback settings of the balanced gaits."""

CONTROLLERS = {
    "still": Gait(),
    "sine": Gait(open_amp=0.25, frequency=2.0),
    "balanced sine": Gait(track_amp=0.5, frequency=2.0, hip_gain=0.5, **BALANCE),
}
"""The fixed controllers of part one."""


def sweep_gaits() -> list[Gait]:
    """The gaits tried before choosing ``CONTROLLERS``: open-loop waves and balanced waves."""
    open_loop = [
        Gait(open_amp=amp, frequency=f, lag=lag)
        for amp in (0.25, 0.5, 0.75, 1.0)
        for f in (0.5, 1.0, 1.5, 2.0, 3.0)
        for lag in (0.0, np.pi / 2, -np.pi / 2)
    ]
    balanced = [
        Gait(track_amp=amp, frequency=f, hip_gain=hip, **BALANCE)
        for hip in (0.0, 0.5)
        for amp in (0.0, 0.1, 0.2, 0.3, 0.5)
        for f in (0.5, 1.0, 2.0)
    ]
    return open_loop + balanced


def start_key(seed: int) -> jax.Array:
    """The key qdframe's scorer draws its fixed start state from (as ``Experiment.build`` splits it)."""
    return jax.random.split(jax.random.key(seed), 5)[0]


def gait_rollouts(env, gaits: list[Gait], steps: int, seed: int) -> Rollout:
    """Roll every gait out from the scorer's start state, recorded exactly as ``RolloutScorer`` records."""
    params = jnp.asarray(np.array(gaits, dtype=np.float32))
    start = env.reset(start_key(seed))
    extras = env.rollout_extras

    def episode(p):
        g = Gait(*p)
        sides = jnp.array([0.0, 0.0, 0.0, jnp.pi, jnp.pi, jnp.pi])
        joint = jnp.array([0.0, 1.0, 2.0, 0.0, 1.0, 2.0])
        share = jnp.where(joint == 2, g.ankle_share, 1.0)
        pitch_gains = jnp.array([g.hip_gain, 0.0, g.ankle_gain, g.hip_gain, 0.0, g.ankle_gain])

        def one_step(carry, t):
            state, alive = carry
            obs = state.obs  # z, pitch, 6 joint angles, x/z velocity, pitch rate, 6 joint velocities
            wave = share * jnp.sin(2 * jnp.pi * g.frequency * t * env.inner.dt + sides + joint * g.lag)
            torque = (
                g.open_amp * wave
                + g.kp * (POSTURE + g.track_amp * wave - obs[2:8])
                - g.kd * obs[11:17]
                + (obs[1] + 0.3 * obs[10]) * pitch_gains
            )
            action = jnp.clip(torque, -1.0, 1.0)
            after = env.step(state, action)
            done = after.done > 0
            record = (state.obs, action, after.reward, done, alive, {k: after.info[k] for k in extras})
            return (after, alive & ~done), record

        (final, _), records = jax.lax.scan(one_step, (start, jnp.array(True)), jnp.arange(steps))
        return (*records, final.obs)

    obs, actions, rewards, dones, mask, info, final = jax.jit(jax.vmap(episode))(params)
    return Rollout(
        observations=obs,
        actions=actions,
        rewards=rewards,
        dones=dones,
        mask=mask,
        final_observations=final,
        extras=info,
    )


def mlp_rollouts(env, policies: int, seed: int) -> Rollout:
    """The paper-scale preset's random MLPs, keyed as ``Experiment.build`` keys them, scored."""
    population_key = jax.random.split(jax.random.key(seed), 5)[3]
    make = Experiment.model_validate(load_raw("walker2d-occupancy")).policy.build(env)
    population = eqx.filter_vmap(make)(jax.random.split(population_key, policies))
    scorer = RolloutScorerConfig().build(env, key=start_key(seed))
    keys = policy_keys(jax.random.key(0), population_size(population))
    return eqx.filter_jit(scorer)(population, keys=keys)[1]


def summary(env, rollout: Rollout) -> dict[str, np.ndarray]:
    """Return, length, foot-contact fractions and final torso x of every rollout."""
    descriptor = FootContactConfig().build(env, key=jax.random.key(0))
    return {
        "return": np.asarray(rollout.returns),
        "length": np.asarray(rollout.lengths),
        "feet": np.asarray(
            descriptor(
                None,
                rollout,
                keys=policy_keys(jax.random.key(0), rollout.policies),
            )
        ),
        "x": np.asarray(rollout.at_last_valid_step(rollout.extras["position"])[:, 0]),
    }


def print_sweep(backends: list[str], steps: int, seed: int) -> None:
    gaits = sweep_gaits()
    lengths = {}
    for backend in backends:
        env = Walker2DConfig(backend=backend, episode_length=steps).build()
        lengths[backend] = np.asarray(gait_rollouts(env, gaits, steps, seed).lengths)
    print(f"\nGaits tried (episode length of {steps} steps; seed {seed}'s start state)")
    print(f"{'gait':<44}" + "".join(f"{b:>13}" for b in backends))
    for i, gait in enumerate(gaits):
        print(f"{gait.label():<44}" + "".join(f"{lengths[b][i]:13d}" for b in backends))
    print(f"\n{'family':<14}{'pipeline':<13}{'gaits':>6}{'stay up':>9}{'median length':>15}{'longest':>9}")
    for family, pick in (("open loop", lambda g: g.kp == 0), ("balanced", lambda g: g.kp > 0)):
        chosen = np.array([pick(g) for g in gaits])
        for backend in backends:
            values = lengths[backend][chosen]
            print(
                f"{family:<14}{backend:<13}{values.size:6d}{np.sum(values == steps):9d}"
                f"{np.median(values):15.0f}{values.max():9d}"
            )


def print_controllers(backends: list[str], steps: int, seed: int, policies: int) -> None:
    print(f"\nFixed controllers, {steps} steps from seed {seed}'s start state")
    print(
        f"{'controller':<16}{'pipeline':<13}{'return':>9}{'length':>8}"
        f"{'foot':>7}{'foot_left':>10}{'final x':>9}"
    )
    rows: dict[str, list[tuple[str, dict]]] = {}
    for backend in backends:
        env = Walker2DConfig(backend=backend, episode_length=steps).build()
        gaits = summary(env, gait_rollouts(env, list(CONTROLLERS.values()), steps, seed))
        mlps = summary(env, mlp_rollouts(env, policies, seed))
        for i, name in enumerate(CONTROLLERS):
            rows.setdefault(name, []).append((backend, {k: v[i] for k, v in gaits.items()}))
        for i in range(policies):
            rows.setdefault(f"mlp {i}", []).append((backend, {k: v[i] for k, v in mlps.items()}))
        rows.setdefault("mlp mean", []).append((backend, {k: v.mean(axis=0) for k, v in mlps.items()}))
    for name, entries in rows.items():
        for backend, row in entries:
            print(
                f"{name:<16}{backend:<13}{row['return']:9.1f}{row['length']:8.0f}"
                f"{row['feet'][0]:7.2f}{row['feet'][1]:10.2f}{row['x']:9.2f}"
            )


def smoke_runs(backends: list[str], generations: int, episode: int, seeds: list[int]) -> None:
    print(f"\nwalker2d-smoke (PGA-MAP-Elites), {generations} generations, episodes of {episode} steps")
    print(
        f"{'pipeline':<13}{'seed':>5}{'best':>9}{'coverage':>10}{'s/gen':>8}{'total s':>9}"
        + "".join(f"{'elites on ' + b:>24}" for b in backends)
    )
    envs = {b: Walker2DConfig(backend=b, episode_length=episode).build() for b in backends}
    table = []
    for backend in backends:
        for seed in seeds:
            raw = load_raw("walker2d-smoke")
            raw["env"] = raw["env"] | {"backend": backend, "episode_length": episode}
            raw |= {"generations": generations, "seed": seed, "output_dir": None}
            experiment = Experiment.model_validate(raw)
            began = time.perf_counter()
            result = experiment.run(progress=False)
            total = time.perf_counter() - began
            seconds, chunk = result.metrics["seconds"], experiment.log_every
            per_generation = (seconds[-1] - seconds[chunk - 1]) / max(generations - chunk, 1)
            archive = result.state.archive
            filled = np.flatnonzero(np.asarray(archive.filled))
            elites = jax.tree.map(lambda leaf, rows=filled: leaf[rows], archive.genotypes)
            carried = []
            for other, env in envs.items():
                scorer = RolloutScorerConfig().build(env, key=start_key(seed))
                keys = policy_keys(jax.random.key(0), population_size(elites))
                fitness = np.asarray(eqx.filter_jit(scorer)(elites, keys=keys)[0])
                carried.append((other, fitness.max(), fitness.mean()))
            row = (backend, seed, result.best_fitness, float(result.metrics["coverage"][-1]), per_generation)
            table.append((*row, total, carried))
            print(
                f"{backend:<13}{seed:5d}{row[2]:9.1f}{100 * row[3]:9.1f}%{row[4]:8.2f}{total:9.0f}"
                + "".join(f"{f'best {best:.1f}, mean {mean:.1f}':>24}" for _, best, mean in carried),
                flush=True,
            )
    if len(seeds) > 1:
        print(f"\n{'pipeline':<13}{'best (mean +- s.e.)':>22}{'coverage':>10}{'s/gen':>8}")
        for backend in backends:
            rows = [r for r in table if r[0] == backend]
            best = np.array([r[2] for r in rows])
            error = best.std(ddof=1) / np.sqrt(len(best))
            coverage = 100 * np.mean([r[3] for r in rows])
            print(
                f"{backend:<13}{best.mean():13.1f} +- {error:5.1f}{coverage:9.1f}%"
                f"{np.mean([r[4] for r in rows]):8.2f}"
            )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--backends", nargs="+", default=["spring", "generalized"], help="Brax pipelines")
    parser.add_argument("--steps", type=int, default=1000, help="steps of the fixed controllers' rollouts")
    parser.add_argument("--policies", type=int, default=8, help="random MLP policies rolled out")
    parser.add_argument("--seed", type=int, default=0, help="seed of the start state and the MLPs")
    parser.add_argument("--sweep", action="store_true", help="also print the gaits tried")
    parser.add_argument("--generations", type=int, default=200, help="PGA-MAP-Elites generations (0: skip)")
    parser.add_argument("--episode", type=int, default=50, help="episode length of the PGA-MAP-Elites runs")
    parser.add_argument("--seeds", type=int, nargs="+", default=[0], help="seeds of the PGA-MAP-Elites runs")
    arguments = parser.parse_args()
    use_compile_cache(COMPILE_CACHE)
    print(f"pipelines {', '.join(arguments.backends)}, on {jax.devices()[0].device_kind}", flush=True)
    if arguments.sweep:
        print_sweep(arguments.backends, arguments.steps, arguments.seed)
    print_controllers(arguments.backends, arguments.steps, arguments.seed, arguments.policies)
    if arguments.generations > 0:
        smoke_runs(arguments.backends, arguments.generations, arguments.episode, arguments.seeds)


if __name__ == "__main__":
    main()
