"""Re-evaluating a final archive: the corrected archive, the descriptor spread, the command and its table."""

import json

import jax
import numpy as np
import pytest

from qdframe import Experiment
from qdframe.analysis.report import Study, corrected_table, discover
from qdframe.app.cli import main
from qdframe.engine.map_elites import run_compiled
from qdframe.engine.reevaluation import REEVALUATION_FILE, reevaluate

from helpers import rows_of


def experiment(**scorer) -> Experiment:
    return Experiment.model_validate(
        {
            "batch_size": 16,
            "generations": 3,
            "env": {"name": "point-maze", "episode_length": 40},
            "descriptor": {"name": "last-position"},
            "archive": {"name": "cvt", "centroids": 32, "samples": 2000},
            "policy": {"name": "mlp", "hidden": [8]},
            "scorer": {"name": "rollout", **scorer},
        }
    )


def final_state(chosen: Experiment):
    assembly = chosen.build()
    state, _ = run_compiled(assembly.algorithm, assembly.state, 3)
    return assembly.algorithm, state


def test_a_deterministic_task_s_corrected_archive_is_its_archive_and_its_spread_zero():
    algorithm, state = final_state(experiment())
    result = reevaluate(
        algorithm.scorer, algorithm.descriptor, None, state.archive, times=4, key=jax.random.key(0)
    )
    filled = np.asarray(state.archive.filled)
    np.testing.assert_array_equal(result.corrected.filled, filled)
    np.testing.assert_allclose(result.corrected.fitness[filled], state.archive.fitness[filled], rtol=1e-6)
    np.testing.assert_allclose(result.spread[filled], 0.0, atol=1e-6)
    assert np.isnan(result.spread[~filled]).all()
    assert float(result.descriptor_spread) == pytest.approx(0.0, abs=1e-6)


def test_a_noisy_task_s_elites_scatter_and_the_corrected_archive_holds_no_more_than_the_archive():
    algorithm, state = final_state(experiment(random_starts=True, action_noise=0.5))
    archive = state.archive
    once = reevaluate(algorithm.scorer, algorithm.descriptor, None, archive, times=1, key=jax.random.key(0))
    many = reevaluate(algorithm.scorer, algorithm.descriptor, None, archive, times=8, key=jax.random.key(0))
    filled = np.asarray(archive.filled)
    assert (np.asarray(many.spread)[filled] > 0).all()
    assert np.asarray(once.spread)[filled] == pytest.approx(0.0, abs=1e-6)  # one pass: its own mean
    for result in (once, many):
        corrected = np.asarray(result.corrected.filled)
        assert 0 < corrected.sum() <= filled.sum()
        assert np.isfinite(np.asarray(result.corrected.fitness)[corrected]).all()
    # The elites kept their niches by episodes at least as lucky as their mean ones, on the whole.
    assert float(many.corrected.metrics(0.0)["mean_fitness"]) < float(archive.metrics(0.0)["mean_fitness"])


@pytest.mark.slow
def test_the_command_writes_corrected_metrics_once_and_the_report_sets_them_beside_the_run_s(
    tmp_path, capsys
):
    chosen = experiment(random_starts=True, action_noise=0.5)
    spec = tmp_path / "noisy.json"
    spec.write_text(chosen.model_dump_json())
    run = tmp_path / "runs" / "noisy"
    assert main(["run", str(spec), "--out", str(run), "--quiet"]) == 0
    assert main(["reevaluate", str(tmp_path / "runs"), "--times", "4"]) == 0
    record = json.loads((run / REEVALUATION_FILE).read_text())
    assert record["times"] == 4 and record["seed"] == 0
    assert 0 < record["coverage"] <= 32 / 32 and record["descriptor_spread"] > 0
    capsys.readouterr()
    assert main(["reevaluate", str(tmp_path / "runs"), "--times", "4"]) == 0
    assert "done before" in capsys.readouterr().out
    [table_run] = discover([tmp_path / "runs"])
    table = corrected_table(Study.of([table_run]))
    [row] = rows_of(table)
    values = dict(zip(table.columns, row, strict=True))
    assert values["QD score (corrected)"] == pytest.approx(record["qd_score"])
    assert values["coverage % (corrected)"] == pytest.approx(100 * record["coverage"])
    assert values["max fitness"] == pytest.approx(table_run.best_fitness)
    threshold = Study.of([table_run]).tasks["point-maze"].solved_threshold
    assert values["solved (corrected)"] == f"{int(record['max_fitness'] >= threshold)}/1"
    assert main(["report", str(tmp_path / "runs"), "--out", str(tmp_path / "report")]) == 0
    report = (tmp_path / "report" / "report.md").read_text()
    assert "## Corrected metrics" in report and "Mann-Whitney U tests of the corrected QD score" in report
    (run / REEVALUATION_FILE).write_text("{}")
    assert main(["report", str(tmp_path / "runs"), "--out", str(tmp_path / "report")]) == 2
    assert "holds no corrected metrics" in capsys.readouterr().err
