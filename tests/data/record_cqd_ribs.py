"""Record pyribs 0.12's scores of a small archive for qdframe's test of `qdframe.engine.scores`.

Run with a Python that has ribs 0.12 (``make test-extras`` builds ``.venv-extras`` with it),
from the repository root:

    .venv-extras/bin/python tests/data/record_cqd_ribs.py

It writes ``tests/data/cqd_ribs.npz``. A pyribs ``GridArchive`` (20 x 20 cells over
``[-1, 1]^2``, 3-d solutions, QD score offset ``OFFSET``) receives 300 solutions drawn with
NumPy's generator of seed 0, some with measures outside the box; every input is a float32
value, so that qdframe's float32 archive receives the very same numbers. Recorded:

- ``solutions``, ``objectives``, ``measures``: the inputs, in the order they were added;
- ``index``, ``elite_objective``, ``elite_measures``, ``elite_solution``: the archive's elites
  (``archive.data``), with ``dims``, ``lower``, ``upper`` and ``offset``;
- ``qd_score``, ``norm_qd_score``, ``num_elites``, ``coverage``: ``archive.stats``;
- for each case ``<case>`` of ``CASES``: ``<case>.target_points`` (drawn with seed 1, passed
  explicitly), ``<case>.penalties`` (as ``cqd_score`` returns them), ``<case>.obj_min``,
  ``<case>.obj_max``, ``<case>.dist_max``, ``<case>.dist_ord`` (``nan`` for the default, the
  Euclidean norm), and ``<case>.mean`` and ``<case>.scores``: ``ribs.archives.cqd_score``'s result.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import ribs
from ribs.archives import GridArchive, cqd_score

DIMS = (20, 20)
RANGES = ((-1.0, 1.0), (-1.0, 1.0))
OFFSET = -3.0
SOLUTIONS = 300
CASES = {
    # penalties as a count (pyribs spreads them over [0, 1]), Euclidean distances
    "euclidean": {"iterations": 3, "targets": 40, "penalties": 5, "dist_ord": None},
    # explicit penalties beyond 1, L1 and max-norm distances
    "l1": {"iterations": 2, "targets": 25, "penalties": np.array([0.0, 0.3, 1.0, 2.5]), "dist_ord": 1},
    "max": {"iterations": 2, "targets": 25, "penalties": np.array([0.1, 0.9]), "dist_ord": np.inf},
}
OBJ_MIN, OBJ_MAX = -3.0, 0.5


def inputs() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Solutions, objectives (minus their squared norm, plus noise) and measures, all float32 values."""
    rng = np.random.default_rng(0)
    solutions = rng.uniform(-1.0, 1.0, (SOLUTIONS, 3)).astype(np.float32)
    objectives = (-np.sum(solutions**2, axis=1) + rng.normal(0.0, 0.1, SOLUTIONS)).astype(np.float32)
    measures = rng.uniform(-1.1, 1.1, (SOLUTIONS, 2)).astype(np.float32)
    return solutions, objectives, measures


def main() -> None:
    assert ribs.__version__.startswith("0.12"), ribs.__version__
    solutions, objectives, measures = inputs()
    archive = GridArchive(solution_dim=3, dims=DIMS, ranges=RANGES, qd_score_offset=OFFSET)
    archive.add(solutions.astype(np.float64), objectives.astype(np.float64), measures.astype(np.float64))
    elites = archive.data()
    stats = archive.stats
    record = {
        "solutions": solutions,
        "objectives": objectives,
        "measures": measures,
        "index": elites["index"],
        "elite_objective": elites["objective"],
        "elite_measures": elites["measures"],
        "elite_solution": elites["solution"],
        "dims": np.array(DIMS),
        "lower": np.array([low for low, _ in RANGES]),
        "upper": np.array([high for _, high in RANGES]),
        "offset": np.array(OFFSET),
        "qd_score": np.array(stats.qd_score),
        "norm_qd_score": np.array(stats.norm_qd_score),
        "num_elites": np.array(stats.num_elites),
        "coverage": np.array(stats.coverage),
    }
    rng = np.random.default_rng(1)
    dist_max = float(np.linalg.norm(np.subtract(*zip(*RANGES, strict=True))))
    for case, options in CASES.items():
        shape = (options["iterations"], options["targets"], len(DIMS))
        target_points = rng.uniform(-1.0, 1.0, shape).astype(np.float32).astype(np.float64)
        result = cqd_score(
            archive,
            iterations=options["iterations"],
            target_points=target_points,
            penalties=options["penalties"],
            obj_min=OBJ_MIN,
            obj_max=OBJ_MAX,
            dist_max=dist_max,
            dist_ord=options["dist_ord"],
        )
        record |= {
            f"{case}.target_points": result.target_points,
            f"{case}.penalties": result.penalties,
            f"{case}.obj_min": np.array(result.obj_min),
            f"{case}.obj_max": np.array(result.obj_max),
            f"{case}.dist_max": np.array(result.dist_max),
            f"{case}.dist_ord": np.array(np.nan if result.dist_ord is None else result.dist_ord),
            f"{case}.mean": np.array(result.mean),
            f"{case}.scores": result.scores,
        }
        print(f"{case}: cqd {result.mean:.6f} (per iteration {np.round(result.scores, 4)})")
    out = Path(__file__).with_name("cqd_ribs.npz")
    np.savez_compressed(out, **record)
    print(f"{stats.num_elites} elites, qd_score {stats.qd_score:.6f}, norm {stats.norm_qd_score:.6f}")
    print(f"wrote {out} ({out.stat().st_size} bytes)")


if __name__ == "__main__":
    main()
