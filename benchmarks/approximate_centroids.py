"""Recall and speed of the approximate nearest-centroid search (``approx_min_k``) against the exact one.

Two tessellations as qdframe makes them, at each of ``--centroids`` (default
501 and 1001): ``occupancy``, k-means bins of the cube [-1, 1]^4 that
Point-Maze's (x, y, ax, ay) pairs are mapped into, searched by ``--points``
uniform pairs of the cube (default 25600: one generation of 128 policies x 200
steps); ``archive``, Dirichlet(1) centroids on the simplex of 501 bins (the
CVT archive's generator for occupancy descriptors), searched by
``--descriptors`` Dirichlet(1) histograms. For each ``--recall-target`` it
prints the recall (share of points whose approximate nearest centroid is the
exact one), the mean ratio of the approximate to the exact Euclidean
distance, and the median milliseconds per call of each search (``--repeats``
calls after compilation, the searches taking turns). Off a TPU,
JAX hands ``approx_min_k`` to XLA's exact fallback (sort and slice, per JAX's
docs; on CPU, for k=1, one paired reduce), so there the figures say what that
fallback costs; on a TPU it is TPU-KNN, where the approximation bites and the
recall can fall below 1.

    python benchmarks/approximate_centroids.py [--recall-target 0.9 0.95] [--centroids 501 1001]
"""

from __future__ import annotations

import argparse
import functools

import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float

from qdframe.core.cvt import dirichlet_centroids, kmeans_centroids, nearest_centroid

from timing import interleaved_median_seconds

OCCUPANCY_DIM = 4
"""Point-Maze's state-action coordinates: x, y, ax, ay."""
ARCHIVE_DIM = 501
"""The occupancy descriptor's bins: the coordinates of the archive's simplex."""


def tessellations(
    n_centroids: int, points: int, descriptors: int, key: jax.Array
) -> dict[str, tuple[Float[Array, "centroids dim"], Float[Array, "points dim"]]]:
    """Per case, its centroids (as qdframe draws them) and the points searched."""
    keys = jax.random.split(key, 4)
    lower, upper = -jnp.ones(OCCUPANCY_DIM), jnp.ones(OCCUPANCY_DIM)
    return {
        "occupancy": (
            kmeans_centroids(n_centroids, lower, upper, key=keys[0]),
            jax.random.uniform(keys[1], (points, OCCUPANCY_DIM), minval=lower, maxval=upper),
        ),
        "archive": (
            dirichlet_centroids(n_centroids, ARCHIVE_DIM, key=keys[2], alpha=1.0),
            jax.random.dirichlet(keys[3], jnp.ones(ARCHIVE_DIM), (descriptors,)),
        ),
    }


def agreement(
    points: Float[Array, "points dim"],
    centroids: Float[Array, "centroids dim"],
    exact: np.ndarray,
    found: np.ndarray,
) -> tuple[float, float]:
    """Recall (share of ``found`` equal to ``exact``) and the mean ratio of their Euclidean distances."""
    x, c = np.asarray(points, dtype=np.float64), np.asarray(centroids, dtype=np.float64)
    exact_distance = np.linalg.norm(x - c[exact], axis=1)
    found_distance = np.linalg.norm(x - c[found], axis=1)
    ratio = np.divide(
        found_distance, exact_distance, out=np.ones_like(exact_distance), where=exact_distance > 0
    )
    return float(np.mean(found == exact)), float(np.mean(ratio))


def measure(
    centroids: Float[Array, "centroids dim"],
    points: Float[Array, "points dim"],
    recall_targets: list[float],
    repeats: int,
) -> dict[float, dict[str, float]]:
    """Per recall target: recall, distance ratio, and seconds per call of the exact and approximate search."""
    searches = {"exact": {}} | {
        target: {"search": "approximate", "recall_target": target} for target in recall_targets
    }
    compiled = {
        name: jax.jit(functools.partial(nearest_centroid, **options)) for name, options in searches.items()
    }
    found = {name: np.asarray(search(points, centroids)) for name, search in compiled.items()}
    seconds = interleaved_median_seconds(
        {name: functools.partial(search, points, centroids) for name, search in compiled.items()}, repeats
    )
    rows = {}
    for target in recall_targets:
        recall, ratio = agreement(points, centroids, found["exact"], found[target])
        rows[target] = {
            "recall": recall,
            "ratio": ratio,
            "exact_s": seconds["exact"],
            "approximate_s": seconds[target],
        }
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--centroids", type=int, nargs="+", default=[501, 1001])
    parser.add_argument("--recall-target", type=float, nargs="+", default=[0.95])
    parser.add_argument("--points", type=int, default=25_600, help="occupancy pairs searched")
    parser.add_argument("--descriptors", type=int, default=4096, help="archive descriptors searched")
    parser.add_argument("--repeats", type=int, default=11)
    parser.add_argument("--seed", type=int, default=0)
    arguments = parser.parse_args()
    print(f"JAX {jax.__version__}, {jax.default_backend()} ({jax.devices()[0].device_kind})")
    print(
        f"{'case':<10} {'centroids':>9} {'target':>7} {'recall':>8} {'distance ratio':>14} "
        f"{'exact ms':>9} {'approx ms':>9} {'approx/exact':>12}"
    )
    for n_centroids in arguments.centroids:
        key = jax.random.key(arguments.seed)
        cases = tessellations(n_centroids, arguments.points, arguments.descriptors, key)
        for case, (centroids, points) in cases.items():
            for target, row in measure(centroids, points, arguments.recall_target, arguments.repeats).items():
                print(
                    f"{case:<10} {n_centroids:>9} {target:>7.3f} {row['recall']:>8.4f} {row['ratio']:>14.6f} "
                    f"{1e3 * row['exact_s']:>9.2f} {1e3 * row['approximate_s']:>9.2f} "
                    f"{row['approximate_s'] / row['exact_s']:>12.2f}",
                    flush=True,
                )


if __name__ == "__main__":
    main()
