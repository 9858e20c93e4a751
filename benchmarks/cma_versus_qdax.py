"""qdframe's CMA-ME beside QDax 0.5.0's on the 100-d sphere: QD score, coverage, seconds per generation.

The task of the CMA-ME paper and pyribs' tutorial: the sphere with
linear-projection measures in 100 dimensions (qdframe's ``sphere`` task; in
JAX on QDax's side, the same formula), a 100 x 100 grid over [-256, 256]^2,
15 CMA-ES searches of 36 offspring from x0 = 0 with sigma0 0.5, one
generation = 540 evaluations, after an initial population of 540 copies of x0.

qdframe runs its preset ``sphere-cma-me``: pyribs' CMA-ME emitters (two-stage
improvement ranking, filter selection: as many parents as offspring were
admitted, restart when none was) over the grid without annealing (the threshold
archive at learning rate 1: plain MAP-Elites elites, pyribs' count of admitted offspring).

QDax runs the closest it offers to 15 emitters in parallel: a ``MultiEmitter``
of 15 ``CMAImprovementEmitter`` (36 offspring each, ``sigma_g`` 0.5, its
default ``min_count``, ``max_count`` and uniform restart selector), under
``MAPElites`` with a ``MapElitesRepertoire`` on ``compute_euclidean_centroids``
of the same grid (nearest-centroid binning: the grid's cells, ties at cell
borders aside). ``CMAPoolEmitter``, the other CMA-ME layout QDax has, runs one
search of the pool per generation (36 evaluations), not 15 side by side.
Where QDax 0.5.0's CMA-ME differs from pyribs' (and qdframe's):

- recombination: QDax's emitter builds its CMA-ES with ``num_best`` = the
  batch, so all 36 offspring are parents, with log weights ``log(36.5 / i)``
  over the whole ranking (mu_eff about 19.7), whichever improved the archive
  (QDax's docstring says they found this better than the paper's mask);
  pyribs' filter selection takes only the admitted ones, mu selection the best half;
- ranking: offspring that found an empty cell first (by fitness), then the rest
  by improvement over the cell's elite, negative ones included: pyribs'
  two-stage improvement ranking up to ties (QDax's ``flip(argsort)`` reverses
  them, as pyribs does). The elites compared against are the archive as the
  emitter last saw it, which before the first update is an empty archive, not
  the initial population;
- restart: when every offspring's improvement is negative (nothing admitted:
  pyribs' ``no_improvement`` rule), when the ranking values are flat, or on
  QDax's CMA-ES stop tests (NaN, condition number above 1e14, sigma times the
  largest root eigenvalue below 1e-11, eigenvalues all below 1e-7 or above
  1e7), at an elite drawn uniformly, with sigma, C and the paths reset;
- CMA-ES: QDax's own (``qdax.baselines.cmaes``): samples with
  ``jax.random.multivariate_normal`` on ``sigma^2 C`` (a fresh factorisation
  each generation) but whitens the step with an eigendecomposition refreshed
  every ``0.5 lambda / (n (c1 + c_mu))`` updates (about 50 here), c1 used once,
  step size by ``exp(cs / damps (|ps| / chi_n - 1))``; the stop tests read the
  eigenvalues of that lagging decomposition.

Each side runs in its own process (the two stacks need different JAX
versions): qdframe from this venv, QDax from ``--qdax-venv`` (built from
``qdax-0.5.0-requirements.txt`` beside this script when missing). For every
seed (0 .. ``--seeds`` - 1, the experiment's seed on qdframe's side,
``PRNGKey(seed)`` on QDax's) the two processes each compile a loop of
``--chunk`` generations (qdframe: `run_compiled`; QDax: ``jax.lax.scan`` of
``scan_update`` under ``jax.jit``) and run its first chunk untimed, then take
turns, one chunk each, until both have run ``--generations``, so that both see
the same drift in the machine's load. Per seed and as mean ± std it prints the
final QD score (sum of the filled cells' fitness, offset 0), coverage, and the
median seconds per generation over the timed chunks, with the ratio qdframe /
QDax, and appends one JSON line per run, with the commit, to
``cma_versus_qdax.jsonl`` beside this script.

    python benchmarks/cma_versus_qdax.py
    python benchmarks/cma_versus_qdax.py --generations 200 --chunk 20 --seeds 2 --no-record
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import platform
import statistics
import sys
import time
from collections.abc import Callable
from pathlib import Path

from side_by_side import Child, commit, venv_python

HERE = Path(__file__).resolve().parent
RECORD = HERE / "cma_versus_qdax.jsonl"
REQUIREMENTS = HERE / "qdax-0.5.0-requirements.txt"
PRESET = "sphere-cma-me"
DIMENSION, CELLS, EMITTERS, BATCH, SIGMA0 = 100, 100, 15, 36, 0.5
SIDES = ("qdframe", "qdax")

Call = Callable[[], dict[str, float]]
"""One chunk of generations; the archive's QD score and coverage (a fraction) after it."""


def qdframe_side(seed: int, chunk: int) -> tuple[Call, str]:
    """The compiled qdframe loop of the preset for ``seed``."""
    import jax

    from qdframe import Experiment
    from qdframe.app.sources import load_raw
    from qdframe.engine.map_elites import run_compiled

    experiment = Experiment.model_validate(load_raw(PRESET) | {"seed": seed, "output_dir": None})
    assembly = experiment.build()
    algorithm, held = assembly.algorithm, {"state": assembly.state}

    def call() -> dict[str, float]:
        held["state"], metrics = run_compiled(algorithm, held["state"], chunk)
        jax.block_until_ready(metrics)
        return {"qd_score": float(metrics["qd_score"][-1]), "coverage": float(metrics["coverage"][-1])}

    return call, jax.__version__


def qdax_side(seed: int, chunk: int) -> tuple[Call, str]:
    """QDax 0.5.0's CMA-ME, 15 improvement emitters side by side, compiled for ``seed``."""
    import functools

    import jax
    import jax.numpy as jnp
    from qdax.core.containers.mapelites_repertoire import compute_euclidean_centroids
    from qdax.core.emitters.cma_improvement_emitter import CMAImprovementEmitter
    from qdax.core.emitters.multi_emitter import MultiEmitter
    from qdax.core.map_elites import MAPElites
    from qdax.utils.metrics import default_qd_metrics

    bound, shift, half = 5.12, 0.4 * 5.12, DIMENSION // 2

    def scoring(solutions, key):
        """qdframe's ``sphere``: fitness normalised to 100 at the optimum, 0 at the corner -5.12."""
        del key
        worst = DIMENSION * (-bound - shift) ** 2
        fitness = 100.0 * (1.0 - jnp.sum(jnp.square(solutions - shift), axis=1) / worst)
        outside = jnp.abs(solutions) > bound
        folded = jnp.where(outside, bound / jnp.where(outside, solutions, 1.0), solutions)
        measures = jnp.stack([jnp.sum(folded[:, :half], axis=1), jnp.sum(folded[:, half:], axis=1)], axis=1)
        return fitness, measures, {}

    extent = bound * half
    centroids = compute_euclidean_centroids((CELLS, CELLS), minval=-extent, maxval=extent)
    emitter = MultiEmitter(
        tuple(
            CMAImprovementEmitter(
                batch_size=BATCH, genotype_dim=DIMENSION, centroids=centroids, sigma_g=SIGMA0
            )
            for _ in range(EMITTERS)
        )
    )
    map_elites = MAPElites(scoring, emitter, functools.partial(default_qd_metrics, qd_offset=0.0))
    key, init_key = jax.random.split(jax.random.PRNGKey(seed))
    start = jnp.zeros((EMITTERS * BATCH, DIMENSION))  # x0 for every row, as qdframe's ``init: centre``
    repertoire, emitter_state, _ = map_elites.init(start, centroids, init_key)
    loop = jax.jit(lambda carry: jax.lax.scan(map_elites.scan_update, carry, (), length=chunk))
    carry = (repertoire, emitter_state, key)
    # QDax's initial emitter states hold Python scalars (sigma, the counters): weakly typed, unlike what
    # the loop returns, so the second call would compile again, inside the first timed chunk.
    returned = jax.eval_shape(loop, carry)[0]
    held = {"carry": jax.tree.map(lambda leaf, like: jnp.asarray(leaf, like.dtype), carry, returned)}

    def call() -> dict[str, float]:
        held["carry"], metrics = loop(held["carry"])
        jax.block_until_ready(metrics)
        # default_qd_metrics' coverage is a percentage; qdframe's, and this script's, a fraction
        return {"qd_score": float(metrics["qd_score"][-1]), "coverage": float(metrics["coverage"][-1]) / 100}

    return call, jax.__version__


def serve(side: str, seed: int, chunk: int) -> None:
    """A child process: compile, run one chunk untimed, then time one chunk per line read."""
    started = time.perf_counter()
    build = qdframe_side if side == "qdframe" else qdax_side
    call, jax_version = build(seed, chunk)
    first = call()
    print(json.dumps(first | {"jax": jax_version, "compile_s": time.perf_counter() - started}), flush=True)
    for _ in sys.stdin:
        begin = time.perf_counter()
        metrics = call()
        print(json.dumps(metrics | {"seconds": time.perf_counter() - begin}), flush=True)


def run_seed(pythons: dict[str, str], seed: int, generations: int, chunk: int, logs: Path) -> dict:
    """Both sides for ``seed``, their timed chunks taken in turns; per side its run's record."""

    def child(side: str) -> Child:
        command = [pythons[side], __file__, "--serve", side, "--seeds", str(seed), "--chunk", str(chunk)]
        return Child(command, logs / f"{side}-{seed}.log")

    children = {side: child(side) for side in SIDES}  # compile together
    runs = {}
    for side, child in children.items():
        ready = child.read()
        runs[side] = {"jax": ready.pop("jax"), "compile_s": ready.pop("compile_s"), "seconds": []} | ready
    for _ in range(generations // chunk - 1):
        for side, child in children.items():
            result = child.time_chunk()
            runs[side]["seconds"].append(result.pop("seconds"))
            runs[side] |= result
    for child in children.values():
        child.close()
    return runs


def per_generation(run: dict, chunk: int) -> float:
    """Median seconds per generation over the timed chunks."""
    return statistics.median(run["seconds"]) / chunk


def mean_std(values: list[float]) -> tuple[float, float]:
    """The mean and the sample standard deviation (0 for one value)."""
    return statistics.mean(values), statistics.stdev(values) if len(values) > 1 else 0.0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=5, help="seeds 0 .. seeds - 1 for both libraries")
    parser.add_argument("--generations", type=int, default=1000, help="generations after the initial batch")
    parser.add_argument("--chunk", type=int, default=50, help="generations per compiled call")
    parser.add_argument("--qdax-venv", type=Path, default=Path("/root/venv-qdax"))
    parser.add_argument("--no-record", action="store_true", help=f"do not append to {RECORD.name}")
    parser.add_argument("--serve", choices=SIDES, help=argparse.SUPPRESS)
    arguments = parser.parse_args()
    if arguments.serve:
        serve(arguments.serve, arguments.seeds, arguments.chunk)
        return
    if arguments.generations % arguments.chunk or arguments.generations // arguments.chunk < 2:
        parser.error("--generations must be a multiple of --chunk, two chunks at least (one untimed)")

    import tempfile

    pythons = {
        "qdframe": sys.executable,
        "qdax": venv_python(arguments.qdax_venv, REQUIREMENTS, "QDax 0.5.0 reference"),
    }
    chunk, generations = arguments.chunk, arguments.generations
    load_before = os.getloadavg()
    began = time.perf_counter()
    runs: dict[str, list[dict]] = {side: [] for side in SIDES}
    with tempfile.TemporaryDirectory() as logs:
        for seed in range(arguments.seeds):
            for side, run in run_seed(pythons, seed, generations, chunk, Path(logs)).items():
                runs[side].append(run)
                print(
                    f"seed {seed} {side:<8} JAX {run['jax']:<7} compile {run['compile_s']:5.1f} s  QD score "
                    f"{run['qd_score']:11,.0f}  coverage {run['coverage']:6.1%}  "
                    f"{1e3 * per_generation(run, chunk):8.2f} ms/gen",
                    flush=True,
                )
    load_after = os.getloadavg()
    minutes = (time.perf_counter() - began) / 60

    columns = (
        ("QD score", lambda run: run["qd_score"], "{:,.0f}"),
        ("coverage %", lambda run: 100 * run["coverage"], "{:.2f}"),
        ("ms/gen", lambda run: 1e3 * per_generation(run, chunk), "{:.2f}"),
    )
    print(
        f"\nCMA-ME, sphere 100-d, {generations} generations of {EMITTERS} x {BATCH} (chunks of {chunk}, "
        f"the first untimed), {commit(RECORD)}, {platform.machine()} {os.cpu_count()} cores, load average "
        f"{load_before[0]:.1f} before, {load_after[0]:.1f} after, {minutes:.1f} min"
    )
    print(f"{'':<16}{'qdframe':>22}{'QDax 0.5.0':>22}{'ratio':>8}")
    for label, measure, form in columns:
        print(label)
        for seed in range(arguments.seeds):
            ours, theirs = measure(runs["qdframe"][seed]), measure(runs["qdax"][seed])
            print(
                f"{f'  seed {seed}':<16}{form.format(ours):>22}{form.format(theirs):>22}{ours / theirs:8.2f}"
            )
        spreads = [mean_std([measure(run) for run in runs[side]]) for side in SIDES]
        cells = "".join(f"{form.format(mean) + ' ± ' + form.format(std):>22}" for mean, std in spreads)
        print(f"{'  mean ± std':<16}{cells}{spreads[0][0] / spreads[1][0]:8.2f}")

    if not arguments.no_record:
        date = datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds")
        with RECORD.open("a") as record:
            for side in SIDES:
                for seed, run in enumerate(runs[side]):
                    line = {
                        "date": date,
                        "commit": commit(RECORD),
                        "machine": f"{platform.machine()}, {os.cpu_count()} cores",
                        "load_average": [round(load_before[0], 2), round(load_after[0], 2)],
                        "library": side,
                        "jax": run["jax"],
                        "method": "cma-me",
                        "seed": seed,
                        "generations": generations,
                        "chunk": chunk,
                        "qd_score": run["qd_score"],
                        "coverage": run["coverage"],
                        "compile_s": run["compile_s"],
                        "seconds": run["seconds"],
                        "seconds_per_generation": per_generation(run, chunk),
                    }
                    record.write(json.dumps(line) + "\n")
        print(f"appended to {RECORD.relative_to(HERE.parent)}")


if __name__ == "__main__":
    main()
