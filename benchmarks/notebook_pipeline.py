"""The authors' notebook's pipeline on QDax 0.5.0: PGA-MAP-Elites on Point-Maze, coverage per generation.

Runs on the reference stack (``--qdax-venv``, built from
``qdax-0.5.0-requirements.txt`` beside this script when missing), one seed, the
notebook (QDax pull request #240, ``pgame_occupancy.ipynb``) as docs/reproducing.md
reads it: `PGAMEEmitter` (table 4, critic 64x64, iso-line 0.05 / 0.1 for the GA
half), batch 100, 200 steps, LeCun-uniform policies, a random start per
evaluation, ``tanh`` on every observation and action coordinate, 512 bins from
QDax's CVT of [-1, 1]^4, the notebook's bin rule (``approx_min_k`` over
``|c|^2 + |y|^2 (c . y)``), and 512 archive centroids from scikit-learn's
k-means++ (one initialisation) over 50,000 Dirichlet(1) draws. It asks whether
the paper's 13.8% coverage for occupancy comes from QDax's side.

Prints every ``--every`` generations QDax's best fitness, coverage (QDax's
percentage) and QD score (offset as QDax's ``reward_offset``), with a qdframe
run's logged rows beside where ``--beside`` names its run directory or record
(e.g. the study record of the same seed), and appends the per-generation series
to ``notebook_pipeline.jsonl`` beside this script.

    python benchmarks/notebook_pipeline.py --generations 300 \\
        --beside docs/results/pointmaze-authors/records/point-maze/pga-occupancy/seed0
"""

from __future__ import annotations

import argparse
import csv
import datetime
import json
import subprocess
import sys
import time
from pathlib import Path

from side_by_side import binned_occupancy, commit, venv_python

HERE = Path(__file__).resolve().parent
RECORD = HERE / "notebook_pipeline.jsonl"
REQUIREMENTS = HERE / "qdax-0.5.0-requirements.txt"
EPISODE_LENGTH = 200
NOTEBOOK = {"batch": 100, "bins": 512, "centroids": 512, "draws": 50_000}
"""The notebook's sizes: batch, state-action bins, archive centroids, Dirichlet draws for its k-means."""


def qdax_run(seed: int, generations: int, every: int) -> None:
    """Run the notebook's PGA-ME; print one JSON line per ``every`` generations with their metrics."""
    import functools

    import jax
    import jax.numpy as jnp
    import numpy as np
    from qdax.core.containers.mapelites_repertoire import compute_cvt_centroids
    from qdax.core.emitters.mutation_operators import isoline_variation
    from qdax.core.emitters.pga_me_emitter import PGAMEConfig, PGAMEEmitter
    from qdax.core.map_elites import MAPElites
    from qdax.core.neuroevolution.networks.networks import MLP
    from qdax.tasks.brax import v1 as environments
    from qdax.tasks.brax.v1.env_creators import (
        make_policy_network_play_step_fn_brax,
        scoring_function_brax_envs,
    )
    from qdax.utils.metrics import default_qd_metrics
    from sklearn.cluster import KMeans

    key = jax.random.PRNGKey(seed)
    env = environments.create("pointmaze", episode_length=EPISODE_LENGTH)
    policy = MLP(
        layer_sizes=(64, 64, env.action_size),
        kernel_init=jax.nn.initializers.lecun_uniform(),
        final_activation=jnp.tanh,
    )
    batch = NOTEBOOK["batch"]
    key, cvt_key, _ = jax.random.split(key, 3)  # the measured run's split (its third key unused)
    bins = compute_cvt_centroids(4, 25_000, NOTEBOOK["bins"], -1.0, 1.0, cvt_key)
    draws = np.random.default_rng(seed).dirichlet(np.ones(NOTEBOOK["bins"]), NOTEBOOK["draws"])
    kmeans = KMeans(n_clusters=NOTEBOOK["centroids"], init="k-means++", n_init=1, random_state=seed)
    centroids = jnp.asarray(kmeans.fit(draws).cluster_centers_, jnp.float32)

    def occupancy(data, mask):
        pairs = jnp.tanh(jnp.concatenate([data.obs, data.actions], axis=-1).reshape(-1, bins.shape[1]))
        # the notebook's rule, as it is written there (not the nearest bin)
        distances = jnp.sum(bins**2, axis=1) + jnp.sum(pairs**2, axis=1, keepdims=True) * (pairs @ bins.T)
        return binned_occupancy(distances, mask)

    scoring = functools.partial(
        scoring_function_brax_envs,
        episode_length=EPISODE_LENGTH,
        play_reset_fn=env.reset,  # a fresh random start per evaluation
        play_step_fn=make_policy_network_play_step_fn_brax(env, policy),
        descriptor_extractor=occupancy,
    )
    emitter = PGAMEEmitter(
        config=PGAMEConfig(env_batch_size=batch, critic_hidden_layer_size=(64, 64)),
        policy_network=policy,
        env=env,
        variation_fn=functools.partial(isoline_variation, iso_sigma=0.05, line_sigma=0.1),
    )
    offset = environments.reward_offset["pointmaze"] * EPISODE_LENGTH
    map_elites = MAPElites(scoring, emitter, functools.partial(default_qd_metrics, qd_offset=offset))
    key, init_key, policy_key = jax.random.split(key, 3)
    genotypes = jax.vmap(policy.init, in_axes=(0, None))(
        jax.random.split(policy_key, batch), jnp.zeros((env.observation_size,))
    )
    repertoire, emitter_state, _ = map_elites.init(genotypes, centroids, init_key)
    loop = jax.jit(lambda carry: jax.lax.scan(map_elites.scan_update, carry, (), length=every))
    carry = (repertoire, emitter_state, key)
    started = time.perf_counter()
    for done in range(every, generations + 1, every):
        carry, metrics = loop(carry)
        rows = {name: np.asarray(value).tolist() for name, value in metrics.items()}
        line = {"generation": done, "seconds": time.perf_counter() - started} | rows
        print(json.dumps(line), flush=True)


def logged(run: Path) -> dict[int, dict[str, float]]:
    """A qdframe run's (or record's) ``metrics.csv`` rows by generation."""
    with (run / "metrics.csv").open() as handle:
        return {
            int(float(row["generation"])): {k: float(v) for k, v in row.items()}
            for row in csv.DictReader(handle)
        }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--generations", type=int, default=300)
    parser.add_argument("--every", type=int, default=20, help="generations per compiled call and printed row")
    parser.add_argument("--beside", type=Path, default=None, help="a qdframe run or record to print beside")
    parser.add_argument("--qdax-venv", type=Path, default=HERE.parent / ".venv-qdax")
    parser.add_argument("--no-record", action="store_true", help=f"do not append to {RECORD.name}")
    parser.add_argument("--serve", action="store_true", help=argparse.SUPPRESS)
    arguments = parser.parse_args()
    if arguments.serve:
        qdax_run(arguments.seed, arguments.generations, arguments.every)
        return
    python = venv_python(arguments.qdax_venv, REQUIREMENTS, "QDax 0.5.0 reference")
    ours = logged(arguments.beside) if arguments.beside else {}
    series: dict[str, list[float]] = {"max_fitness": [], "coverage": [], "qd_score": []}
    command = [python, __file__, "--serve"]
    for option in ("seed", "generations", "every"):
        command += [f"--{option}", str(getattr(arguments, option))]
    print(f"QDax 0.5.0 PGA-ME, the notebook's pipeline, seed {arguments.seed}")
    print(f"{'gen':>5} {'best':>9} {'coverage %':>11} {'QD score':>10} {'s':>7}   qdframe: best, coverage %")
    with subprocess.Popen(command, stdout=subprocess.PIPE, text=True) as child:
        for text in child.stdout:
            line = json.loads(text)
            for name in series:
                series[name] += line[name]
            generation = line["generation"]
            row = ours.get(generation)
            beside = "" if row is None else f"   {row['max_fitness']:9.2f} {100 * row['coverage']:6.1f}"
            print(
                f"{generation:>5} {line['max_fitness'][-1]:9.2f} {line['coverage'][-1]:11.1f} "
                f"{line['qd_score'][-1]:10.0f} {line['seconds']:7.0f}{beside}",
                flush=True,
            )
    if child.returncode:
        sys.exit(f"the QDax side failed (exit {child.returncode})")
    if not arguments.no_record:
        entry = {
            "date": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
            "commit": commit(RECORD),
            "seed": arguments.seed,
            "coverage_percent": series["coverage"],
            "max_fitness": series["max_fitness"],
            "qd_score": series["qd_score"],
        }
        with RECORD.open("a") as record:
            record.write(json.dumps(entry) + "\n")
        print(f"appended to {RECORD.relative_to(HERE.parent)}")


if __name__ == "__main__":
    main()
