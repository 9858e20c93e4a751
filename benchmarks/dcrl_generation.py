"""Seconds per generation of DCRL-MAP-Elites beside PGA-MAP-Elites on Point-Maze, and QDax 0.5.0's DCRL-ME.

qdframe's two run in this process at the authors' iso-line sizes
(``pointmaze-authors-dcrl-custom`` and ``pointmaze-authors-pga-custom``: batch 128,
200 steps, policy and critic 64x64, a CVT archive of 1001 centroids). Each compiles
a loop of ``--chunk`` generations (`run_compiled`), runs one chunk untimed, and then
they take turns, one chunk each per round for ``--rounds`` rounds, so that both see
the same drift in the machine's load. With ``--qdax`` (the default when the
reference venv exists) QDax 0.5.0's ``DCRLMEEmitter`` runs the same configuration
in a child process of the reference venv (``--qdax-venv``) and takes its turn in
each round: brax.v1's ``pointmaze`` with QDax's reward offset and clip (as its
DCRL-ME example), the qdframe side's centroids, the same sizes and DCRL options,
and its fixed start state (qdframe's authors' presets draw a fresh start per
evaluation; a reset costs nothing beside a generation). It prints the median
seconds per generation of each and their ratios.

    python benchmarks/dcrl_generation.py
    python benchmarks/dcrl_generation.py --chunk 1 --rounds 3 --no-qdax
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import tempfile
import time
from pathlib import Path

from side_by_side import Child

PRESETS = {"dcrl-me": "pointmaze-authors-dcrl-custom", "pga-me": "pointmaze-authors-pga-custom"}
DEFAULT_VENV = Path("/root/venv-qdax")


def qdframe_loop(preset: str, chunk: int, overrides: dict):
    """A call running ``chunk`` compiled generations of ``preset``, and the run's archive centroids."""
    import jax
    import numpy as np

    from qdframe import Experiment
    from qdframe.app.sources import apply_override, load_raw
    from qdframe.engine.map_elites import run_compiled

    raw = load_raw(preset) | {"output_dir": None}
    for setting in overrides:
        apply_override(raw, setting)
    assembly = Experiment.model_validate(raw).build()
    algorithm, held = assembly.algorithm, {"state": assembly.state}

    def call() -> None:
        held["state"], metrics = run_compiled(algorithm, held["state"], chunk)
        jax.block_until_ready(metrics)

    return call, np.asarray(held["state"].archive.centroids)


def qdax_loop(chunk: int, centroids: Path, critic_steps: int):
    """QDax 0.5.0's DCRL-ME on brax.v1's Point-Maze at the authors' sizes (the reference venv only)."""
    import functools

    import jax
    import jax.numpy as jnp
    import numpy as np
    from qdax.core.emitters.dcrl_me_emitter import DCRLMEConfig, DCRLMEEmitter
    from qdax.core.emitters.mutation_operators import isoline_variation
    from qdax.core.map_elites import MAPElites
    from qdax.core.neuroevolution.buffers.buffer import DCRLTransition
    from qdax.core.neuroevolution.networks.networks import MLP, MLPDC
    from qdax.tasks.brax import v1 as environments
    from qdax.tasks.brax.descriptor_extractors import get_final_xy_position
    from qdax.tasks.brax.v1.env_creators import scoring_function_brax_envs
    from qdax.tasks.brax.v1.wrappers.reward_wrappers import ClipRewardWrapper, OffsetRewardWrapper
    from qdax.utils.metrics import default_qd_metrics

    batch, episode_length = 128, 200
    env = environments.create("pointmaze", episode_length=episode_length)
    env = ClipRewardWrapper(
        OffsetRewardWrapper(env, offset=environments.reward_offset["pointmaze"]), clip_min=0.0
    )
    # QDax's `_normalize_desc` subtracts `descriptor_limits` from an array, which fails on brax.v1's
    # Point-Maze, whose limits are Python lists (a QDax bug): the limits are given as arrays.
    limits = tuple(jnp.asarray(side) for side in env.descriptor_limits)

    class ArrayLimits(type(env)):
        @property
        def descriptor_limits(self):
            return limits

    env.__class__ = ArrayLimits
    layers = (64, 64, env.action_size)
    init = jax.nn.initializers.lecun_uniform()
    policy = MLP(layer_sizes=layers, kernel_init=init, final_activation=jnp.tanh)
    actor = MLPDC(layer_sizes=layers, kernel_init=init, final_activation=jnp.tanh)
    start = env.reset(jax.random.PRNGKey(1))
    nothing = jnp.full((env.descriptor_length,), jnp.nan)

    def play_step(state, params, key):
        actions = policy.apply(params, state.obs)
        next_state = env.step(state, actions)
        transition = DCRLTransition(
            obs=state.obs,
            next_obs=next_state.obs,
            rewards=next_state.reward,
            dones=next_state.done,
            truncations=next_state.info["truncation"],
            actions=actions,
            state_desc=state.info["state_descriptor"],
            next_state_desc=next_state.info["state_descriptor"],
            desc=nothing,
            desc_prime=nothing,
        )
        return next_state, params, key, transition

    scoring = functools.partial(
        scoring_function_brax_envs,
        episode_length=episode_length,
        play_reset_fn=lambda _: start,
        play_step_fn=play_step,
        descriptor_extractor=get_final_xy_position,
    )
    config = DCRLMEConfig(
        ga_batch_size=64,
        dcrl_batch_size=32,
        ai_batch_size=32,
        critic_hidden_layer_size=(64, 64),
        num_critic_training_steps=critic_steps,
    )
    variation = functools.partial(isoline_variation, iso_sigma=0.05, line_sigma=0.1)
    emitter = DCRLMEEmitter(
        config=config, policy_network=policy, actor_network=actor, env=env, variation_fn=variation
    )
    offset = environments.reward_offset["pointmaze"] * episode_length
    map_elites = MAPElites(scoring, emitter, functools.partial(default_qd_metrics, qd_offset=offset))
    key, init_key, policy_key = jax.random.split(jax.random.PRNGKey(0), 3)
    genotypes = jax.vmap(policy.init, in_axes=(0, None))(
        jax.random.split(policy_key, batch), jnp.zeros((env.observation_size,))
    )
    repertoire, emitter_state, _ = map_elites.init(genotypes, jnp.asarray(np.load(centroids)), init_key)
    loop = jax.jit(lambda carry: jax.lax.scan(map_elites.scan_update, carry, (), length=chunk))
    held = {"carry": (repertoire, emitter_state, key)}

    def call() -> None:
        held["carry"], metrics = loop(held["carry"])
        jax.block_until_ready(metrics)

    return call


def serve(chunk: int, centroids: Path, critic_steps: int) -> None:
    """The QDax child: compile, run one chunk untimed, then time one chunk per line read."""
    call = qdax_loop(chunk, centroids, critic_steps)
    call()
    print(json.dumps({"ready": True}), flush=True)
    for _ in sys.stdin:
        begin = time.perf_counter()
        call()
        print(json.dumps({"seconds": time.perf_counter() - begin}), flush=True)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--chunk", type=int, default=2, help="generations per timed call")
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--qdax-venv", type=Path, default=DEFAULT_VENV)
    parser.add_argument("--no-qdax", action="store_true", help="time qdframe's two only")
    parser.add_argument(
        "--critic-steps",
        type=int,
        default=None,
        help="DCRL critic steps per generation (default: QDax's 3000)",
    )
    parser.add_argument("--serve", action="store_true", help=argparse.SUPPRESS)
    parser.add_argument("--centroids", type=Path, help=argparse.SUPPRESS)
    arguments = parser.parse_args()
    if arguments.serve:
        serve(arguments.chunk, arguments.centroids, arguments.critic_steps)
        return
    import jax

    from qdframe.emitters.dcrl_me import DCRL_TD3

    critic_steps = arguments.critic_steps or DCRL_TD3["critic_training_steps"]
    overrides = [f"emitter.td3.critic_training_steps={critic_steps}"]
    calls, centroids = {}, None
    for method, preset in PRESETS.items():
        started = time.perf_counter()
        call, arrays = qdframe_loop(preset, arguments.chunk, overrides if method == "dcrl-me" else [])
        call()
        centroids = arrays if centroids is None else centroids
        calls[f"qdframe {method}"] = call
        print(
            f"qdframe {method} ({preset}) compiled and warm in {time.perf_counter() - started:.1f} s",
            flush=True,
        )
    child = None
    python = arguments.qdax_venv / "bin" / "python"
    if not arguments.no_qdax and python.exists():
        import numpy as np

        scratch = Path(tempfile.mkdtemp(prefix="dcrl-bench-"))
        np.save(scratch / "centroids.npy", centroids)
        started = time.perf_counter()
        command = [str(python), __file__, "--serve", "--chunk", str(arguments.chunk)]
        command += ["--centroids", str(scratch / "centroids.npy"), "--critic-steps", str(critic_steps)]
        child = Child(command, scratch / "qdax.log")
        child.read()  # ready
        calls["qdax dcrl-me"] = lambda: child.time_chunk()["seconds"]
        print(
            f"qdax dcrl-me (QDax 0.5.0) compiled and warm in {time.perf_counter() - started:.1f} s",
            flush=True,
        )

    def timed(call):
        begin = time.perf_counter()
        seconds = call()
        return seconds if isinstance(seconds, float) else time.perf_counter() - begin

    times = {name: [] for name in calls}
    for _ in range(arguments.rounds):
        for name, call in calls.items():
            times[name].append(timed(call) / arguments.chunk)
    if child is not None:
        child.close()
    print(
        f"Point-Maze, batch 128, 200 steps, {jax.devices()[0].device_kind}; DCRL critic steps {critic_steps},"
        f" {arguments.rounds} rounds of {arguments.chunk} generations"
    )
    print(f"{'':<16}{'s/generation':>14}{'rounds':>40}")
    for name, values in times.items():
        print(f"{name:<16}{statistics.median(values):14.3f}{'  '.join(f'{v:.3f}' for v in values):>40}")
    dcrl = statistics.median(times["qdframe dcrl-me"])
    print(f"qdframe dcrl-me / qdframe pga-me: {dcrl / statistics.median(times['qdframe pga-me']):.2f}")
    if "qdax dcrl-me" in times:
        print(f"qdframe dcrl-me / qdax dcrl-me:   {dcrl / statistics.median(times['qdax dcrl-me']):.2f}")


if __name__ == "__main__":
    main()
