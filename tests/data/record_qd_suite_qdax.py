"""Record QDax 0.5.0's QD-suite scores for qdframe's differential test of its QD-suite tasks.

Run with the reference environment's Python (QDax 0.5.0, jax 0.4.30), from the repository root:

    /path/to/venv-qdax/bin/python tests/data/record_qd_suite_qdax.py

It writes ``tests/data/qd_suite_qdax.npz``. For each of the seven tasks QDax ships in
``qdax.tasks.qd_suite`` (the four ``archimedean_spiral_v0_*``, ``deceptive_evolvability_v0``,
``ssf_v0_param_size_1`` and ``_2``) it keeps, under ``<task>.<field>``: ``solutions``,
64 seeded uniform draws in the task's genotype bounds and a few edge points, and the
``fitness`` and ``descriptors`` QDax's ``scoring_function`` gives them; ``param_bounds``
and ``descriptor_bounds`` (QDax's ``get_min_max_params`` and ``get_bounded_min_max_descriptor``).

The edge points: both genotype bounds and the centre (the spiral, deceptive evolvability),
QDax's start (``get_initial_parameters``), both means and the saddle point (deceptive
evolvability). The SSF's genotype is unbounded, so its draws are in qdframe's box
``[-1000 / sqrt(n), 1000 / sqrt(n)]^n``; its edge points are the origin, points at each
norm where a plateau starts or ends (up to 2^24) and just beside them, and norms beyond 1000.
"""

from __future__ import annotations

from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
from qdax.tasks import qd_suite

DRAWS = 64
TASKS = {
    "archimedean_spiral_v0_angle_euclidean": qd_suite.archimedean_spiral_v0_angle_euclidean_task,
    "archimedean_spiral_v0_angle_geodesic": qd_suite.archimedean_spiral_v0_angle_geodesic_task,
    "archimedean_spiral_v0_arc_length_euclidean": qd_suite.archimedean_spiral_v0_arc_length_euclidean_task,
    "archimedean_spiral_v0_arc_length_geodesic": qd_suite.archimedean_spiral_v0_arc_length_geodesic_task,
    "deceptive_evolvability_v0": qd_suite.deceptive_evolvability_v0_task,
    "ssf_v0_param_size_1": qd_suite.ssf_v0_param_size_1_task,
    "ssf_v0_param_size_2": qd_suite.ssf_v0_param_size_2_task,
}


def ssf_norms() -> np.ndarray:
    """Norms at the SSF's plateau edges (and one float32 step either side) and beyond 1000."""
    k = np.arange(0, 64, dtype=np.float64)
    edges = np.concatenate([k**4 + k**2 + 2 * k + 1, (k * (k + 1)) ** 2 + 2 * k + 2])
    edges = edges[edges < 2.0**24].astype(np.float32)
    beside = np.concatenate([np.nextafter(edges, np.float32(0)), np.nextafter(edges, np.float32(np.inf))])
    return np.concatenate([edges, beside, np.float32([0.0, 0.5, 999.0, 1000.0, 1500.0, 1e4, 1e5, 1e6])])


def solutions_of(name: str, task, key: jax.Array) -> np.ndarray:
    """The draws and edge points ``task`` is scored on."""
    if name.startswith("ssf"):
        size = task.param_size
        half = 1000.0 / np.sqrt(size)
        draws = np.asarray(jax.random.uniform(key, (DRAWS, size), minval=-half, maxval=half))
        norms = ssf_norms()
        direction = np.ones(size, np.float32) / np.float32(np.sqrt(size))  # exact norms in 1-d only
        axis = np.zeros(size, np.float32)
        axis[0] = 1.0
        edges = np.concatenate([norms[:, None] * axis[None, :], norms[:, None] * direction[None, :]])
        if size == 1:
            edges = np.concatenate([edges[: len(norms)], -edges[: len(norms)]])
        return np.concatenate([draws, edges]).astype(np.float32)
    low, high = (np.asarray(bound, np.float32) for bound in task.get_min_max_params())
    size = 2 if name.startswith("deceptive") else 1
    draws = np.asarray(jax.random.uniform(key, (DRAWS, size), minval=low, maxval=high))
    edges = [np.full(size, low), np.full(size, high), np.full(size, (low + high) / 2)]
    edges.append(np.asarray(task.get_initial_parameters(1))[0])
    if name.startswith("deceptive"):
        edges += [np.asarray(task.mu_1), np.asarray(task.mu_2), np.asarray(task.get_saddle_point())]
        edges += [np.array([low, high], np.float32), np.array([high, low], np.float32)]
    return np.concatenate([draws, np.stack(edges)]).astype(np.float32)


def main() -> None:
    record = {}
    keys = jax.random.split(jax.random.PRNGKey(41), len(TASKS))
    for (name, task), key in zip(TASKS.items(), keys, strict=True):
        solutions = solutions_of(name, task, key)
        fitness, descriptors, _ = jax.jit(task.scoring_function)(jnp.asarray(solutions), key)
        record[f"{name}.solutions"] = solutions
        record[f"{name}.fitness"] = np.asarray(fitness, np.float32).reshape(len(solutions))
        record[f"{name}.descriptors"] = np.asarray(descriptors, np.float32).reshape(len(solutions), -1)
        record[f"{name}.param_bounds"] = np.asarray(task.get_min_max_params(), np.float32)
        record[f"{name}.descriptor_bounds"] = np.asarray(task.get_bounded_min_max_descriptor(), np.float32)
        print(f"{name}: {len(solutions)} solutions, descriptors {record[f'{name}.descriptors'].shape[1]}-d")
    out = Path(__file__).with_name("qd_suite_qdax.npz")
    np.savez_compressed(out, **record)
    print(f"wrote {out} ({out.stat().st_size} bytes)")


if __name__ == "__main__":
    main()
