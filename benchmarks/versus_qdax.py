"""qdframe beside QDax 0.5.0: seconds per generation or per rollout, side by side, and their ratio.

Three Point-Maze configurations, each at one preset's sizes (batch 128, 200
steps, policy 64x64, a CVT archive of 1001 centroids), and two on QDax's Brax suite
(``ga-ant-omni``, ``ga-walker2d-uni``: iso-line MAP-Elites at the ``*-me`` presets' sizes,
QDax's example notebook's, on the spring pipeline, each side with QDax's descriptor):
- ``ga-occupancy``: iso-line MAP-Elites, occupancy over 501 state-action bins
  (``pointmaze-occupancy``);
- ``ga-custom``: the same with the final position (``pointmaze-custom``);
- ``pga-occupancy``: PGA-MAP-Elites, table 4, critic 64x64 (``pointmaze-pga-occupancy``);
and physics ones, 128 robots stepped 200 steps under uniform random actions:
``ant-trap-steps`` and ``ant-maze-steps`` (the ``*-occupancy`` presets' task, walls
included) against QDax's brax.v1 ``anttrap`` and ``antmaze``, and ``ant-omni-steps``
and ``walker2d-uni-steps`` (the suite's tasks on ``spring``) against QDax's
``qdax.tasks.brax.v2`` ones on the same pipeline.

Each side runs in its own process (the two stacks need different JAX versions):
qdframe from this venv, QDax 0.5.0 with brax.v1's Point-Maze from the reference
venv (``--qdax-venv``), built from ``qdax-0.5.0-requirements.txt`` beside this
script when missing. QDax has no occupancy descriptor: its side bins the
transitions itself, as the authors' notebook does (``approx_min_k`` over
``|c|^2 - 2 c.y``, the Euclidean rule where the notebook's formula is wrong),
with the very bins and centroids the qdframe side drew. Every process compiles
a loop of ``--chunk`` generations (QDax: ``jax.lax.scan`` of ``scan_update``
under ``jax.jit``; qdframe: `run_compiled`), runs one chunk untimed, and then
the processes take turns, one chunk each per round for ``--rounds`` rounds, so
that all of them see the same drift in the machine's load. It prints the
median seconds per generation of each and the ratios, and appends one JSON line
per configuration, with the commit, to ``versus_qdax.jsonl`` beside this script.

    python benchmarks/versus_qdax.py
    python benchmarks/versus_qdax.py --configs ga-occupancy ga-custom --rounds 9
"""

from __future__ import annotations

import argparse
import datetime
import importlib
import json
import os
import platform
import statistics
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

from side_by_side import Child, binned_occupancy, commit, venv_python

from timing import random_rollout

HERE = Path(__file__).resolve().parent
RECORD = HERE / "versus_qdax.jsonl"
REQUIREMENTS = HERE / "qdax-0.5.0-requirements.txt"
PRESETS = {
    "ga-occupancy": "pointmaze-occupancy",
    "ga-custom": "pointmaze-custom",
    "pga-occupancy": "pointmaze-pga-occupancy",
    "ga-ant-omni": "ant-omni-me",
    "ga-walker2d-uni": "walker2d-uni-me",
}
SUITE = {"ga-ant-omni": "ant_omni", "ga-walker2d-uni": "walker2d_uni"}
"""The configurations on QDax's Brax suite (``qdax.tasks.brax.v2``), at the presets' sizes: QDax's
``examples/mapelites.ipynb`` (batch 100, 100 steps from a fresh reset each, 64x64, 1024 niches)."""
STEPS = {
    "ant-trap-steps": ("ant-trap-occupancy", "v1", "anttrap"),
    "ant-maze-steps": ("ant-maze-occupancy", "v1", "antmaze"),
    "ant-omni-steps": ("ant-omni-me", "v2", "ant_omni"),
    "walker2d-uni-steps": ("walker2d-uni-me", "v2", "walker2d_uni"),
}
"""The physics configurations: qdframe's preset whose task is stepped, and QDax's task (its
``qdax.tasks.brax`` module and name)."""
CHUNKS = {"ga-occupancy": 50, "ga-custom": 50, "pga-occupancy": 4} | dict.fromkeys([*STEPS, *SUITE], 1)
"""Generations (rollouts, for the physics) per timed call: a GA generation takes tens of
milliseconds, a PGA one seconds."""
ROLLOUT = (128, 200)
"""The physics configurations' batch of ants and steps per call."""


def qdframe_side(
    config: str, chunk: int, tessellations: Path, devices: str
) -> tuple[Callable[[], None], str]:
    """The compiled qdframe loop of ``config`` on ``devices``; bins and centroids go to ``tessellations``."""
    if devices != "1":
        from qdframe.engine.devices import expose_cpu_cores

        expose_cpu_cores()  # before JAX starts, as the qdframe command does: every core a device
    import jax
    import numpy as np

    from qdframe import Experiment
    from qdframe.app.sources import load_raw
    from qdframe.engine.map_elites import run_compiled

    if config in STEPS:
        env = Experiment.model_validate(load_raw(STEPS[config][0])).env.build()
        call = random_rollout(env, jax.random.split(jax.random.key(0), ROLLOUT[0]), ROLLOUT[1])
        return lambda: jax.block_until_ready(call()), jax.__version__
    algorithm = {"name": "map-elites", "devices": devices if devices == "all" else int(devices)}
    raw = load_raw(PRESETS[config]) | {"output_dir": None, "algorithm": algorithm}
    assembly = Experiment.model_validate(raw).build()
    algorithm, held = assembly.algorithm, {"state": assembly.state}
    arrays = {"centroids": np.asarray(held["state"].archive.centroids)}
    if hasattr(algorithm.descriptor, "bins"):
        low, high = algorithm.descriptor.bounds
        arrays |= {
            "bins": np.asarray(algorithm.descriptor.bins),
            "low": np.asarray(low),
            "high": np.asarray(high),
        }
    np.savez(tessellations, **arrays)

    def call() -> None:
        held["state"], metrics = run_compiled(algorithm, held["state"], chunk)
        jax.block_until_ready(metrics)

    return call, jax.__version__


def qdax_side(config: str, chunk: int, tessellations: Path, devices: str) -> tuple[Callable[[], None], str]:
    """The compiled QDax 0.5.0 loop of ``config`` on one device, with the qdframe side's tessellations."""
    del devices  # QDax's MAPElites has no population split
    import functools

    import jax
    import jax.numpy as jnp
    import numpy as np
    from qdax.tasks.brax import v1 as environments

    if config in STEPS:
        _, module, name = STEPS[config]
        tasks = environments if module == "v1" else importlib.import_module("qdax.tasks.brax.v2")
        env = tasks.create(name, episode_length=1000)
        call = random_rollout(env, jax.random.split(jax.random.PRNGKey(0), ROLLOUT[0]), ROLLOUT[1])
        return lambda: jax.block_until_ready(call()), jax.__version__
    if config in SUITE:
        return qdax_suite_side(SUITE[config], chunk, tessellations), jax.__version__
    from qdax.core.emitters.mutation_operators import isoline_variation
    from qdax.core.emitters.pga_me_emitter import PGAMEConfig, PGAMEEmitter
    from qdax.core.emitters.standard_emitters import MixingEmitter
    from qdax.core.map_elites import MAPElites
    from qdax.core.neuroevolution.networks.networks import MLP
    from qdax.tasks.brax.descriptor_extractors import get_final_xy_position
    from qdax.tasks.brax.v1.env_creators import (
        make_policy_network_play_step_fn_brax,
        scoring_function_brax_envs,
    )
    from qdax.utils.metrics import default_qd_metrics

    batch, episode_length = 128, 200
    arrays = np.load(tessellations)
    env = environments.create("pointmaze", episode_length=episode_length)
    policy = MLP(layer_sizes=(64, 64, env.action_size), final_activation=jnp.tanh)
    start = env.reset(jax.random.PRNGKey(1))

    def occupancy(data, mask):
        bins, low, high = (jnp.asarray(arrays[name]) for name in ("bins", "low", "high"))
        pairs = jnp.concatenate([data.obs, data.actions], axis=-1)
        points = (2.0 * (pairs - low) / (high - low) - 1.0).reshape(-1, bins.shape[1])
        distances = jnp.sum(bins**2, axis=1) - 2.0 * points @ bins.T
        return binned_occupancy(distances, mask)

    scoring = functools.partial(
        scoring_function_brax_envs,
        episode_length=episode_length,
        play_reset_fn=lambda _: start,
        play_step_fn=make_policy_network_play_step_fn_brax(env, policy),
        descriptor_extractor=get_final_xy_position if config == "ga-custom" else occupancy,
    )
    variation = functools.partial(isoline_variation, iso_sigma=0.005, line_sigma=0.05)
    if config.startswith("pga"):
        emitter = PGAMEEmitter(
            config=PGAMEConfig(env_batch_size=batch, critic_hidden_layer_size=(64, 64)),
            policy_network=policy,
            env=env,
            variation_fn=variation,
        )
    else:
        emitter = MixingEmitter(
            mutation_fn=None, variation_fn=variation, variation_percentage=1.0, batch_size=batch
        )
    offset = environments.reward_offset["pointmaze"] * episode_length
    map_elites = MAPElites(scoring, emitter, functools.partial(default_qd_metrics, qd_offset=offset))
    call = qdax_loop(map_elites, policy, batch, env.observation_size, arrays["centroids"], chunk)
    return call, jax.__version__


def qdax_suite_side(name: str, chunk: int, tessellations: Path) -> Callable[[], None]:
    """QDax 0.5.0's MAP-Elites on its suite task ``name`` as its ``examples/mapelites.ipynb`` runs it."""
    import functools

    import jax
    import jax.numpy as jnp
    import numpy as np
    import qdax.tasks.brax.v2 as environments
    from qdax.core.emitters.mutation_operators import isoline_variation
    from qdax.core.emitters.standard_emitters import MixingEmitter
    from qdax.core.map_elites import MAPElites
    from qdax.core.neuroevolution.networks.networks import MLP
    from qdax.tasks.brax.v2.env_creators import (
        make_policy_network_play_step_fn_brax,
        scoring_function_brax_envs,
    )
    from qdax.utils.metrics import default_qd_metrics

    batch, episode_length = 100, 100
    env = environments.create(name, episode_length=episode_length)
    policy = MLP(
        layer_sizes=(64, 64, env.action_size),
        kernel_init=jax.nn.initializers.lecun_uniform(),
        final_activation=jnp.tanh,
    )
    scoring = functools.partial(
        scoring_function_brax_envs,
        episode_length=episode_length,
        play_reset_fn=jax.jit(env.reset),
        play_step_fn=make_policy_network_play_step_fn_brax(env, policy),
        descriptor_extractor=environments.descriptor_extractor[name],
    )
    variation = functools.partial(isoline_variation, iso_sigma=0.005, line_sigma=0.05)
    emitter = MixingEmitter(
        mutation_fn=None, variation_fn=variation, variation_percentage=1.0, batch_size=batch
    )
    offset = environments.reward_offset[name] * episode_length
    map_elites = MAPElites(scoring, emitter, functools.partial(default_qd_metrics, qd_offset=offset))
    centroids = np.load(tessellations)["centroids"]
    return qdax_loop(map_elites, policy, batch, env.observation_size, centroids, chunk)


def qdax_loop(
    map_elites, policy, batch: int, observation_size: int, centroids, chunk: int
) -> Callable[[], None]:
    """QDax's ``map_elites`` from ``batch`` policies drawn from key 0, compiled as ``chunk``
    generations per call; each call runs one chunk and waits for it."""
    import jax
    import jax.numpy as jnp

    key, init_key, policy_key = jax.random.split(jax.random.PRNGKey(0), 3)
    genotypes = jax.vmap(policy.init, in_axes=(0, None))(
        jax.random.split(policy_key, batch), jnp.zeros((observation_size,))
    )
    repertoire, emitter_state, _ = map_elites.init(genotypes, jnp.asarray(centroids), init_key)
    loop = jax.jit(lambda carry: jax.lax.scan(map_elites.scan_update, carry, (), length=chunk))
    held = {"carry": (repertoire, emitter_state, key)}

    def call() -> None:
        held["carry"], metrics = loop(held["carry"])
        jax.block_until_ready(metrics)

    return call


def serve(side: str, config: str, chunk: int, tessellations: Path, devices: str) -> None:
    """A child process: compile, run one chunk untimed, then time one chunk per line read."""
    started = time.perf_counter()
    build = qdframe_side if side == "qdframe" else qdax_side
    call, jax_version = build(config, chunk, tessellations, devices)
    call()
    ready = {"ready": True, "jax": jax_version, "compile_s": time.perf_counter() - started}
    print(json.dumps(ready), flush=True)
    for _ in sys.stdin:
        begin = time.perf_counter()
        call()
        print(json.dumps({"seconds": time.perf_counter() - begin}), flush=True)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--configs", nargs="+", default=list(PRESETS), choices=[*PRESETS, *STEPS])
    parser.add_argument("--rounds", type=int, default=5, help="timed chunks per process, taken in turns")
    parser.add_argument(
        "--chunk", type=int, default=None, help="generations per timed call (default: per config)"
    )
    parser.add_argument(
        "--devices", default="1", help="qdframe's algorithm.devices: CPU cores sharing a batch, or all"
    )
    parser.add_argument("--qdax-venv", type=Path, default=HERE.parent / ".venv-qdax")
    parser.add_argument("--no-record", action="store_true", help=f"do not append to {RECORD.name}")
    parser.add_argument("--serve", choices=("qdframe", "qdax"), help=argparse.SUPPRESS)
    parser.add_argument("--tessellations", type=Path, help=argparse.SUPPRESS)
    arguments = parser.parse_args()
    if arguments.serve:
        serve(
            arguments.serve, arguments.configs[0], arguments.chunk, arguments.tessellations, arguments.devices
        )
        return

    qdax_python = venv_python(arguments.qdax_venv, REQUIREMENTS, "QDax 0.5.0 reference")
    children: dict[tuple[str, str], Child] = {}
    readies: dict[tuple[str, str], dict] = {}
    with tempfile.TemporaryDirectory() as scratch:
        for config in arguments.configs:
            chunk = arguments.chunk or CHUNKS[config]
            tessellations = Path(scratch) / f"{config}.npz"
            for side, python in (("qdframe", sys.executable), ("qdax", qdax_python)):
                command = [python, __file__, "--serve", side, "--configs", config, "--chunk", str(chunk)]
                command += ["--tessellations", str(tessellations), "--devices", arguments.devices]
                children[config, side] = Child(command, tessellations.with_suffix(f".{side}.log"))
                ready = readies[config, side] = children[config, side].read()
                print(
                    f"{config:<20}{side:<9}ready: JAX {ready['jax']}, {ready['compile_s']:.0f} s", flush=True
                )
        times: dict[tuple[str, str], list[float]] = {name: [] for name in children}
        for _ in range(arguments.rounds):
            for name, child in children.items():
                times[name].append(child.time_chunk()["seconds"] / (arguments.chunk or CHUNKS[name[0]]))
        for child in children.values():
            child.close()

    print(
        f"\nseconds per generation (physics: per rollout of {ROLLOUT[0]} x {ROLLOUT[1]} steps), median of "
        f"{arguments.rounds} rounds taken in turns ({commit(RECORD)}; "
        f"qdframe on {arguments.devices} device(s))"
    )
    print(f"{'config':<20}{'qdframe':>10}{'QDax 0.5.0':>12}{'ratio':>8}{'ratio range':>16}")
    records = []
    for config in arguments.configs:
        ours, theirs = times[config, "qdframe"], times[config, "qdax"]
        ratios = [a / b for a, b in zip(ours, theirs, strict=True)]
        ratio = statistics.median(ours) / statistics.median(theirs)
        print(
            f"{config:<20}{1e3 * statistics.median(ours):8.1f}ms{1e3 * statistics.median(theirs):10.1f}ms"
            f"{ratio:8.2f}{min(ratios):8.2f}-{max(ratios):.2f}"
        )
        records.append(
            {
                "date": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
                "commit": commit(RECORD),
                "machine": f"{platform.machine()}, {os.cpu_count()} cores",
                "config": config,
                "chunk": arguments.chunk or CHUNKS[config],
                "qdframe_devices": arguments.devices,
                "rounds": arguments.rounds,
                "jax": {side: readies[config, side]["jax"] for side in ("qdframe", "qdax")},
                "qdframe_s": ours,
                "qdax_s": theirs,
                "ratio": ratio,
            }
        )
    if "ga-occupancy" in arguments.configs and "ga-custom" in arguments.configs:
        occupancy, custom = (statistics.median(times[c, "qdframe"]) for c in ("ga-occupancy", "ga-custom"))
        print(f"qdframe occupancy / last-position, same run: {occupancy / custom:.2f}x")
    if not arguments.no_record:
        with RECORD.open("a") as record:
            record.writelines(json.dumps(line) + "\n" for line in records)
        print(f"appended to {RECORD.relative_to(HERE.parent)}")


if __name__ == "__main__":
    main()
