"""The sliced earth mover's distance against Sinkhorn and the exact program, and what niching by it costs.

On Point-Maze's occupancy histograms (`pointmaze-authors-occupancy`: 501 bins
of the 4-dimensional state-action cube; the histograms of its first population,
128 random policies) this prints:
1. for ``--pairs`` pairs of histograms, and as many pairs of a histogram and one
   of the archive's Dirichlet centroids: the exact distance (SciPy's HiGHS),
   Sinkhorn's relative error, and the ratio of the sliced distance to the exact
   one for each number of ``--directions`` (median, min, max);
2. for ``--queries`` histograms, the nearest of ``--candidates`` Dirichlet
   centroids by the exact distance, and how often the sliced distance and the
   Euclidean one pick the same; and how far apart the centroids are, seen from
   a histogram, under each distance (the nearest over the median distance: near
   1, every centroid looks alike);
3. the time of one archive niche search, 128 histograms against the archive's
   1001 centroids, Euclidean and sliced, interleaved over ``--rounds``.

    python benchmarks/earth_movers.py [--pairs 40] [--directions 4 8 16 64] [--rounds 5]
"""

from __future__ import annotations

import argparse
import time

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from qdframe import Experiment
from qdframe.app.sources import load_raw
from qdframe.core.transport import SlicedWasserstein, exact_wasserstein, sinkhorn_wasserstein
from qdframe.core.types import policy_keys
from qdframe.engine.assembly import draw_population


def first_histograms(experiment: Experiment):
    """The occupancy histograms of the first population, the descriptor and the (Euclidean) archive."""
    assembly = experiment.build()
    algorithm = assembly.algorithm
    keys = experiment.keys()
    population, _ = draw_population(experiment.policy.build(assembly.env), keys["population"], 128)
    rollout = eqx.filter_jit(algorithm.scorer)(population, keys=policy_keys(keys["run"], 128))[1]
    histograms = eqx.filter_jit(algorithm.descriptor)(None, rollout, keys=policy_keys(keys["run"], 128))
    return np.asarray(histograms), algorithm.descriptor, assembly.state.archive


def ratio_summary(values: np.ndarray) -> str:
    return f"{np.median(values):6.3f} [{values.min():.3f}, {values.max():.3f}]"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--pairs", type=int, default=40)
    parser.add_argument("--queries", type=int, default=16)
    parser.add_argument("--candidates", type=int, default=100)
    parser.add_argument("--directions", type=int, nargs="+", default=[4, 8, 16, 64])
    parser.add_argument("--epsilon", type=float, default=1e-2, help="Sinkhorn's regularisation")
    parser.add_argument("--rounds", type=int, default=5)
    arguments = parser.parse_args()
    experiment = Experiment.model_validate(load_raw("pointmaze-authors-occupancy") | {"output_dir": None})
    histograms, descriptor, archive = first_histograms(experiment)
    bins = np.asarray(descriptor.bins)
    centroids = np.asarray(archive.centroids)
    rng = np.random.default_rng(0)
    print(f"{len(histograms)} histograms over {len(bins)} bins; {len(centroids)} Dirichlet centroids")
    print(f"mean bins visited per histogram: {np.mean((histograms > 0).sum(axis=1)):.1f}")

    slicers = {
        n: SlicedWasserstein(jnp.asarray(bins), n, key=jax.random.key(n)) for n in arguments.directions
    }
    sinkhorn = jax.jit(lambda p, q: sinkhorn_wasserstein(p, q, jnp.asarray(bins), epsilon=arguments.epsilon))
    for kind in ("histogram-histogram", "histogram-centroid"):
        first = histograms[rng.integers(len(histograms), size=arguments.pairs)]
        other = (histograms if kind == "histogram-histogram" else centroids)[
            rng.integers(
                len(histograms) if kind == "histogram-histogram" else len(centroids), size=arguments.pairs
            )
        ]
        keep = ~np.all(first == other, axis=1)
        first, other = first[keep], other[keep]
        exact = np.array([exact_wasserstein(p, q, bins) for p, q in zip(first, other, strict=True)])
        reference = np.array(
            [float(sinkhorn(jnp.asarray(p), jnp.asarray(q))) for p, q in zip(first, other, strict=True)]
        )
        print(f"\n{kind}, {len(exact)} pairs: exact distance {ratio_summary(exact)}")
        error = ratio_summary(np.abs(reference / exact - 1))
        print(f"  Sinkhorn (epsilon {arguments.epsilon}) relative error: {error}")
        for n, slicer in slicers.items():
            sliced = np.asarray(slicer(jnp.asarray(first), jnp.asarray(other)))
            print(f"  sliced / exact, {n:3d} directions: {ratio_summary(sliced / exact)}")

    queries = histograms[rng.choice(len(histograms), arguments.queries, replace=False)]
    candidates = centroids[rng.choice(len(centroids), arguments.candidates, replace=False)]
    exact = np.array([[exact_wasserstein(h, c, bins) for c in candidates] for h in queries])
    euclidean = np.linalg.norm(queries[:, None] - candidates[None], axis=-1)
    print(f"\nnearest of {arguments.candidates} centroids for {arguments.queries} histograms")
    print(f"  exact: nearest / median distance {ratio_summary(exact.min(1) / np.median(exact, 1))}")
    print(
        f"  euclidean: nearest / median distance {ratio_summary(euclidean.min(1) / np.median(euclidean, 1))}"
    )
    print(f"  euclidean picks the exact nearest: {np.mean(euclidean.argmin(1) == exact.argmin(1)):.0%}")
    for n, slicer in slicers.items():
        embedded = np.asarray(slicer.embed(jnp.asarray(candidates)))
        sliced = np.abs(np.asarray(slicer.embed(jnp.asarray(queries)))[:, None] - embedded[None]).sum(-1)
        agree = np.mean(sliced.argmin(1) == exact.argmin(1))
        print(f"  sliced, {n:3d} directions, picks the exact nearest: {agree:.0%}")

    batch = jnp.asarray(histograms)
    search = eqx.filter_jit(lambda chosen, descriptors: chosen.niche_of(descriptors))
    archives = {"euclidean": archive}
    for n in arguments.directions:
        config = experiment.archive.model_copy(update={"distance": "sliced-wasserstein", "directions": n})
        archives[f"sliced {n}"] = config.build(
            descriptor, jnp.zeros(1), None, key=experiment.keys()["archive"]
        )
    times: dict[str, list[float]] = {name: [] for name in archives}
    for chosen in archives.values():
        search(chosen, batch).block_until_ready()
    for _ in range(arguments.rounds):
        for name, chosen in archives.items():
            start = time.perf_counter()
            search(chosen, batch).block_until_ready()
            times[name].append(time.perf_counter() - start)
    print(
        f"\nniche search, 128 histograms x {len(centroids)} centroids, median of {arguments.rounds} rounds:"
    )
    for name, values in times.items():
        print(f"  {name:<12} {1e3 * np.median(values):8.2f} ms")


if __name__ == "__main__":
    main()
