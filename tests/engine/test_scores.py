"""The normalised QD and CQD scores against pyribs 0.12's own (tests/data/cqd_ribs.npz), and edge cases."""

import csv
import json
import math
import re
from pathlib import Path

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from qdframe import Experiment
from qdframe.analysis.report import Study, discover, read_metrics, write_report
from qdframe.analysis.run_record import write_record
from qdframe.archives import GridArchive
from qdframe.core.spaces import Box, Simplex
from qdframe.core.types import TaskFacts
from qdframe.engine.scores import (
    CQD_PENALTIES,
    CQD_TARGETS,
    SCORES_FILE,
    CQDScore,
    ScoreInputError,
    cqd_score,
    normalised_qd_score,
    run_scores,
)

from tiny import TINY

ROOT = Path(__file__).resolve().parents[2]
RIBS = np.load(ROOT / "tests" / "data" / "cqd_ribs.npz")
"""pyribs 0.12.2's archive, stats and CQD scores (`tests/data/record_cqd_ribs.py`)."""
CASES = ("euclidean", "l1", "max")


@pytest.fixture(scope="module")
def archive() -> GridArchive:
    """qdframe's grid over pyribs' ranges and dims, given the solutions pyribs was given, in its order."""
    empty = GridArchive(
        jnp.asarray(RIBS["lower"], jnp.float32),
        jnp.asarray(RIBS["upper"], jnp.float32),
        tuple(int(cells) for cells in RIBS["dims"]),
        jnp.zeros(3),
    )
    add = eqx.filter_jit(lambda a, g, f, d: a.add(g, f, d)[0])
    return add(
        empty, jnp.asarray(RIBS["solutions"]), jnp.asarray(RIBS["objectives"]), jnp.asarray(RIBS["measures"])
    )


def ribs_options(case: str) -> dict:
    """The keyword arguments of `cqd_score` that pyribs' call of ``case`` had."""
    order = float(RIBS[f"{case}.dist_ord"])
    return {
        "target_points": jnp.asarray(RIBS[f"{case}.target_points"]),
        "penalties": jnp.asarray(RIBS[f"{case}.penalties"]),
        "fitness_min": float(RIBS[f"{case}.obj_min"]),
        "fitness_max": float(RIBS[f"{case}.obj_max"]),
        "distance_max": float(RIBS[f"{case}.dist_max"]),
        "distance_ord": 2.0 if math.isnan(order) else order,
    }


def test_the_archive_holds_the_elites_pyribs_holds_cell_for_cell(archive):
    order = np.argsort(RIBS["index"])
    rows = np.flatnonzero(np.asarray(archive.filled))
    np.testing.assert_array_equal(rows, RIBS["index"][order])
    np.testing.assert_array_equal(np.asarray(archive.fitness)[rows], RIBS["elite_objective"][order])
    np.testing.assert_array_equal(np.asarray(archive.descriptors)[rows], RIBS["elite_measures"][order])
    np.testing.assert_array_equal(np.asarray(archive.genotypes)[rows], RIBS["elite_solution"][order])


def test_the_normalised_qd_score_is_pyribs_norm_qd_score(archive):
    offset = float(RIBS["offset"])
    score = normalised_qd_score(archive.fitness, archive.filled, offset)
    np.testing.assert_allclose(float(score), float(RIBS["norm_qd_score"]), rtol=1e-6)
    qd_score = archive.metrics(offset)["qd_score"]
    np.testing.assert_allclose(float(qd_score), float(RIBS["qd_score"]), rtol=1e-6)


@pytest.mark.parametrize("case", CASES)
def test_the_cqd_score_is_pyribs_to_float32_rounding(archive, case):
    score = cqd_score(archive.fitness, archive.descriptors, archive.filled, **ribs_options(case))
    np.testing.assert_allclose(np.asarray(score.scores), RIBS[f"{case}.scores"], rtol=1e-6)
    np.testing.assert_allclose(float(score.mean), float(RIBS[f"{case}.mean"]), rtol=1e-6)


def test_a_count_of_penalties_spreads_them_over_zero_to_one_as_pyribs_does(archive):
    options = ribs_options("euclidean") | {"penalties": 5}  # the count pyribs' call was given
    score = cqd_score(archive.fitness, archive.descriptors, archive.filled, **options)
    np.testing.assert_allclose(np.asarray(score.scores), RIBS["euclidean.scores"], rtol=1e-6)


def test_the_cqd_score_of_two_elites_and_one_target_by_hand():
    # penalty 0: the best normalised fitness, 3 / 4; penalty 1: max(1/4 - 0, 3/4 - 1/2) = 1/4
    score = cqd_score(
        jnp.array([1.0, 3.0]),
        jnp.array([[0.0, 0.0], [1.0, 0.0]]),
        jnp.array([True, True]),
        target_points=jnp.zeros((1, 1, 2)),
        penalties=jnp.array([0.0, 1.0]),
        fitness_min=0.0,
        fitness_max=4.0,
        distance_max=2.0,
    )
    assert isinstance(score, CQDScore)
    np.testing.assert_allclose(np.asarray(score.scores), [1.0])


def test_fitness_min_divides_but_is_not_subtracted_as_in_pyribs():
    # with fitness_min -4 the range is 8: 4 / 8 = 0.5, not (4 + 4) / 8 = 1
    score = cqd_score(
        jnp.array([4.0]),
        jnp.zeros((1, 1)),
        jnp.array([True]),
        target_points=jnp.zeros((1, 1, 1)),
        penalties=1,
        fitness_min=-4.0,
        fitness_max=4.0,
        distance_max=1.0,
    )
    np.testing.assert_allclose(float(score.mean), 0.5)


def test_an_empty_archive_scores_zero_normalised_qd_and_minus_infinity_cqd():
    fitness, filled = jnp.full(4, -jnp.inf), jnp.zeros(4, bool)
    assert float(normalised_qd_score(fitness, filled, -1.0)) == 0.0
    score = cqd_score(
        fitness,
        jnp.zeros((4, 2)),
        filled,
        target_points=jnp.zeros((2, 3, 2)),
        penalties=2,
        fitness_min=0.0,
        fitness_max=1.0,
        distance_max=1.0,
    )
    assert np.all(np.asarray(score.scores) == -np.inf)


def test_the_normalised_qd_score_divides_by_every_niche_and_never_counts_nan():
    fitness = jnp.array([-jnp.inf, 2.0, jnp.nan, 4.0, jnp.inf])
    filled = jnp.array([False, True, True, True, True])
    assert float(normalised_qd_score(fitness, filled, 1.0)) == pytest.approx((1.0 + 3.0) / 5)


finite = st.floats(-10, 10, width=32, allow_subnormal=False)


@settings(max_examples=25, deadline=None)
@given(
    fitness=arrays(np.float32, 6, elements=finite),
    descriptors=arrays(np.float32, (6, 2), elements=finite),
    broken=arrays(bool, 6),
    which=st.sampled_from(["fitness", "descriptor"]),
)
def test_a_row_with_a_nan_is_never_counted_even_where_marked_filled(fitness, descriptors, broken, which):
    options = {
        "target_points": jnp.asarray(descriptors[None, :3]),
        "penalties": 3,
        "fitness_min": -10.0,
        "fitness_max": 10.0,
        "distance_max": 30.0,
    }
    spoilt_fitness = np.where(broken & (which == "fitness"), np.nan, fitness)
    spoilt_descriptors = np.where((broken & (which == "descriptor"))[:, None], np.nan, descriptors)
    spoilt = cqd_score(
        jnp.asarray(spoilt_fitness), jnp.asarray(spoilt_descriptors), jnp.ones(6, bool), **options
    )
    without = cqd_score(jnp.asarray(fitness), jnp.asarray(descriptors), jnp.asarray(~broken), **options)
    np.testing.assert_array_equal(np.asarray(spoilt.scores), np.asarray(without.scores))
    assert not np.isnan(np.asarray(spoilt.scores)).any()
    spoilt_qd = normalised_qd_score(jnp.asarray(spoilt_fitness), jnp.ones(6, bool), -10.0)
    without_qd = normalised_qd_score(
        jnp.asarray(fitness), jnp.asarray(~(broken & (which == "fitness"))), -10.0
    )
    assert float(spoilt_qd) == float(without_qd)


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"fitness_max": 0.0}, "must exceed fitness_min"),
        ({"distance_max": 0.0}, "must be positive"),
        ({"distance_ord": 0.5}, "no norm's order"),
    ],
)
def test_inputs_that_do_not_fit_are_refused_naming_what_would(change, message):
    options = {
        "target_points": jnp.zeros((1, 2, 2)),
        "penalties": 2,
        "fitness_min": 0.0,
        "fitness_max": 1.0,
        "distance_max": 1.0,
    } | change
    with pytest.raises(ScoreInputError, match=re.escape(message)):
        cqd_score(jnp.zeros(3), jnp.zeros((3, 2)), jnp.ones(3, bool), **options)


@pytest.mark.slow
def test_the_scores_example_of_the_docs_runs():
    text = (ROOT / "docs" / "scores-and-formats.md").read_text()
    code = re.search(r"<!-- example: scores -->\n```python\n(.*?)```", text, re.S).group(1)
    namespace: dict = {}
    exec(compile(code, "docs/scores-and-formats.md (scores)", "exec"), namespace)
    assert 0.0 < float(namespace["normalised"]) < -namespace["offset"]  # each niche adds at most -offset
    assert np.isfinite(float(namespace["cqd"].mean))


@pytest.mark.slow
def test_a_run_writes_its_scores_and_its_report_and_record_carry_them(tmp_path):
    out = tmp_path / "runs" / "pointmaze-custom"
    Experiment.model_validate(TINY | {"output_dir": str(out)}).run(progress=False)
    scores = json.loads((out / SCORES_FILE).read_text())
    metrics = read_metrics(out / "metrics.csv")
    niches = TINY["archive"]["centroids"]
    assert scores["normalised_qd_score"] == pytest.approx(metrics["qd_score"][-1] / niches, rel=1e-5)
    # Point-Maze's fitness lies in [-444.81, 0]: each of the 5 x 1000 (target, penalty) terms in [-2, 0]
    bound = CQD_TARGETS * CQD_PENALTIES
    assert -2 * bound < scores["cqd_score"] < 0
    write_record(out, tmp_path / "record" / "pointmaze-custom")
    assert json.loads((tmp_path / "record" / "pointmaze-custom" / SCORES_FILE).read_text()) == scores
    report = write_report(Study.of(discover([tmp_path / "record"])), tmp_path / "report")
    assert "Scores the field reports" in report.read_text()
    [row] = read_csv_rows(tmp_path / "report" / "tables" / "scores.csv")
    assert float(row["normalised QD score"]) == pytest.approx(scores["normalised_qd_score"])


def test_a_simplex_descriptor_or_an_open_fitness_has_no_cqd_score():
    archive = GridArchive(jnp.zeros(2), jnp.ones(2), (4, 4), {"w": jnp.zeros(1)}, {})
    archive, _, _ = archive.add({"w": jnp.ones((1, 1))}, jnp.asarray([0.5]), jnp.asarray([[0.2, 0.3]]))
    box = Box(jnp.zeros(2), jnp.ones(2))
    bounded = TaskFacts(solved_threshold=1.0, fitness_offset=0.0, fitness_max=1.0)
    key = jax.random.key(0)
    assert run_scores(archive, box, bounded, key=key)["cqd_score"] is not None
    assert run_scores(archive, Simplex(2), bounded, key=key)["cqd_score"] is None
    assert run_scores(archive, box, bounded._replace(fitness_max=None), key=key)["cqd_score"] is None
    assert run_scores(archive, box, bounded, key=key)["normalised_qd_score"] == pytest.approx(0.5 / 16)


def read_csv_rows(path):
    with path.open(newline="") as handle:
        return list(csv.DictReader(handle))
