"""Reports over finished runs: discovery and labels, the paper's tables, tests, files and the command."""

import csv
import json
import re

import numpy as np
import pytest
from scipy.stats import mannwhitneyu

from qdframe.analysis.report import (
    PAPER_METHODS,
    PAPER_TASKS,
    ReportError,
    Study,
    best_table,
    discover,
    key_figures_table,
    load_paper_tables,
    mann_whitney,
    on_common_grid,
    paper_method,
    runs_table,
    solved_table,
    texts,
    unfinished,
    versus_table,
    write_report,
)
from qdframe.app.cli import main

from helpers import rows_of

QD_COLUMNS = ("generation", "max_fitness", "mean_fitness", "qd_score", "coverage", "rejected", "seconds")
PNG = b"\x89PNG\r\n\x1a\n"

# Point-Maze's solved threshold is -30. Per method and seed: best fitness over 4 generations
# (best so far), and the last row's mean fitness, QD score, coverage and seconds.
QD_RUNS = {
    "pointmaze-occupancy": {
        0: ([-60, -40, -20, -20], -150, 300, 0.2, 8),
        1: ([-90, -50, -35, -28], -170, 100, 0.1, 12),
    },
    "pointmaze-custom": {
        0: ([-80, -80, -40, -25], -120, 900, 0.9, 4),
        1: ([-70, -60, -50, -40], -140, 700, 0.7, 6),
    },
}
UNMAPPED = {0: ([-100, -95, -90, -45], -200, 50, 0.05, 20), 1: ([-100, -99, -98, -97], -210, 40, 0.04, 16)}
# PPO: evaluations at fractional generations, QD columns empty.
PPO_RUNS = {
    0: ([0.0, 0.5, 1.0, 1.5], [-150, -120, -120, -110], 3.0),
    1: ([0.0, 0.5, 1.0, 1.5], [-140, -140, -105, -105], 6.0),
}


DESCRIPTORS = {"pointmaze-occupancy": "occupancy", "pointmaze-custom": "last-position"}
"""What the test's QD methods ran; the variant's descriptor (a plugin's) is none of the paper's."""


def write_run(
    directory, seed, columns, rows, *, algorithm="map-elites", descriptor="mean-position", repeats=None
):
    directory.mkdir(parents=True)
    config = {
        "algorithm": {"name": algorithm},
        "env": {"name": "point-maze", "episode_length": 200},
        "seed": seed,
    } | ({} if algorithm == "ppo" else {"descriptor": {"name": descriptor}})
    if repeats is not None:
        config["scorer"] = {"name": "rollout", "repeats": repeats}
    (directory / "config.json").write_text(json.dumps(config))
    with (directory / "metrics.csv").open("w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(columns)
        writer.writerows(rows)
    (directory / ("policy.npz" if algorithm == "ppo" else "archive.npz")).touch()  # finished


def write_qd_run(directory, seed, best, mean, qd_score, coverage, seconds, descriptor="mean-position"):
    rows = [[g + 1, b, mean - 10 + g, qd_score, coverage, 0.0, seconds] for g, b in enumerate(best)]
    rows[-1][2] = mean
    write_run(directory, seed, QD_COLUMNS, rows, descriptor=descriptor)


def make_study(root):
    """Two QD methods of seed directories, one labelled by method.txt, and PPO: eight runs."""
    for method, seeds in QD_RUNS.items():
        for seed, numbers in seeds.items():
            write_qd_run(root / "study" / method / f"seed{seed}", seed, *numbers, DESCRIPTORS[method])
    (root / "study" / "tuned").mkdir(parents=True)
    (root / "study" / "tuned" / "method.txt").write_text("  pointmaze-variant\n")
    for seed, numbers in UNMAPPED.items():
        write_qd_run(root / "study" / "tuned" / f"seed{seed}", seed, *numbers)
    for seed, (generation, best, seconds) in PPO_RUNS.items():
        rows = [
            [g, b, "", "", "", "", seconds * (i + 1) / len(best), b, int(g * 25600)]
            for i, (g, b) in enumerate(zip(generation, best, strict=True))
        ]
        columns = (*QD_COLUMNS, "fitness", "transitions")
        write_run(root / "ppo" / f"pointmaze-ppo-{seed}", seed, columns, rows, algorithm="ppo")
        (root / "ppo" / f"pointmaze-ppo-{seed}" / "method.txt").write_text("pointmaze-ppo")
    return root


@pytest.fixture(scope="module")
def root(tmp_path_factory):
    return make_study(tmp_path_factory.mktemp("runs"))


@pytest.fixture(scope="module")
def study(root):
    return Study.of(discover([root / "study", root / "ppo"]))


def test_discovery_labels_seed_directories_by_their_parent_and_honours_method_txt(root, study):
    assert study.methods == ("pointmaze-occupancy", "pointmaze-custom", "pointmaze-ppo", "pointmaze-variant")
    assert list(study.tasks) == ["point-maze"]
    assert study.tasks["point-maze"].solved_threshold == -30.0
    assert study.tasks["point-maze"].fitness_offset == pytest.approx(-444.81)
    assert len(study.runs) == 8
    assert [run.seed for run in study.runs_of("pointmaze-variant", "point-maze")] == [0, 1]
    [ppo] = [run for run in study.runs if run.method == "pointmaze-ppo" and run.seed == 0]
    assert ppo.algorithm == "ppo" and np.isnan(ppo.final("qd_score"))
    # the directory given is searched too, and a run found twice is read once
    alone = discover([root / "study" / "pointmaze-custom" / "seed1", root / "study"])
    assert len(alone) == 6
    assert {run.method for run in alone} == {"pointmaze-occupancy", "pointmaze-custom", "pointmaze-variant"}


def test_two_runs_of_one_method_task_and_seed_are_refused_naming_both(tmp_path):
    write_qd_run(tmp_path / "a" / "pointmaze-custom", 3, *QD_RUNS["pointmaze-custom"][0])
    write_qd_run(tmp_path / "b" / "pointmaze-custom", 3, *QD_RUNS["pointmaze-custom"][1])
    with pytest.raises(ReportError, match="seed 3") as refused:
        discover([tmp_path])
    assert str(tmp_path / "a" / "pointmaze-custom") in str(refused.value)
    assert str(tmp_path / "b" / "pointmaze-custom") in str(refused.value)
    (tmp_path / "a" / "pointmaze-custom" / "method.txt").write_text("pointmaze-other")
    assert {run.method for run in discover([tmp_path])} == {"pointmaze-custom", "pointmaze-other"}
    with pytest.raises(ReportError, match="not a directory"):
        discover([tmp_path / "missing"])


def test_tables_count_solved_runs_take_the_best_and_average_the_last_rows(study):
    solved = solved_table(study)
    assert tuple(solved.columns) == ("method", "point-maze")
    assert dict(rows_of(solved)) == {
        "pointmaze-occupancy": "2/2",
        "pointmaze-custom": "1/2",
        "pointmaze-ppo": "0/2",
        "pointmaze-variant": "0/2",
    }
    assert dict(rows_of(best_table(study))) == {
        "pointmaze-occupancy": -20.0,
        "pointmaze-custom": -25.0,
        "pointmaze-ppo": -105.0,
        "pointmaze-variant": -45.0,
    }
    figures = key_figures_table(study)
    assert tuple(figures.columns) == (
        "task",
        "method",
        "runs",
        "top score",
        "s/gen",
        "QD score",
        "mean score",
        "coverage (%)",
    )
    rows = {row[1]: row[2:] for row in rows_of(figures)}
    assert rows["pointmaze-occupancy"] == pytest.approx((2, -24.0, (8 / 4 + 12 / 4) / 2, 200.0, -160.0, 15.0))
    assert rows["pointmaze-custom"] == pytest.approx((2, -32.5, 1.25, 800.0, -130.0, 80.0))
    runs, top, per_generation, *archive = rows["pointmaze-ppo"]
    assert (runs, top, per_generation) == (2, pytest.approx(-107.5), pytest.approx((3 / 1.5 + 6 / 1.5) / 2))
    assert all(np.isnan(value) for value in archive)
    shown = texts(figures).set_index("method")
    assert shown.loc["pointmaze-ppo"].tolist()[-3:] == ["n/a"] * 3


def test_mann_whitney_is_scipys_on_the_runs_best_fitness(study):
    best = {"pointmaze-occupancy": [-20, -28], "pointmaze-custom": [-25, -40], "pointmaze-ppo": [-110, -105]}
    best["pointmaze-variant"] = [-45, -97]
    pairs = mann_whitney(study)["point-maze"]
    assert len(pairs) == 6
    for first, second, runs_a, runs_b, u, p in pairs:
        expected = mannwhitneyu(best[first], best[second], alternative="two-sided")
        assert (u, p) == (pytest.approx(expected.statistic), pytest.approx(expected.pvalue))
        assert (runs_a, runs_b) == (2, 2)


def test_best_fitness_curves_hold_their_last_value_on_a_common_grid(study):
    grid, values = on_common_grid(
        [(np.array([1.0, 2.0, 4.0]), np.array([1.0, 2.0, 5.0])), (np.array([0.0, 3.0]), np.array([0.0, 3.0]))]
    )
    np.testing.assert_array_equal(grid, [1.0, 2.0, 3.0, 4.0])
    np.testing.assert_array_equal(values, [[1.0, 2.0, 2.0, 5.0], [0.0, 0.0, 3.0, 3.0]])
    qd = study.runs_of("pointmaze-custom", "point-maze")[0]
    ppo = study.runs_of("pointmaze-ppo", "point-maze")[0]
    np.testing.assert_array_equal(qd.budget, [2, 3, 4, 5])  # generation g has seen g + 1 batches
    np.testing.assert_array_equal(ppo.budget, [0.0, 0.5, 1.0, 1.5])


def read_csv(path):
    with path.open(newline="") as handle:
        return list(csv.reader(handle))


def test_report_writes_markdown_csv_latex_and_pngs(study, tmp_path):
    report = write_report(study, tmp_path / "report", command="qdframe report runs")
    text = report.read_text()
    assert "made by `qdframe report runs`" in text
    for name in ("tasks", "solved", "best", "key_figures", "mann_whitney", "runs"):
        rows = read_csv(tmp_path / "report" / "tables" / f"{name}.csv")
        assert len({len(row) for row in rows}) == 1 and len(rows) > 1
        tex = (tmp_path / "report" / "tables" / f"{name}.tex").read_text()
        align = re.search(r"\\begin\{tabular\}\{([lr]+)\}", tex).group(1)
        body = tex[tex.index("\\toprule") : tex.index("\\bottomrule")]
        lines = [line for line in body.splitlines() if line.endswith("\\\\")]
        assert len(lines) == len(rows) and all(line.count(" & ") == len(align) - 1 for line in lines)
        assert "\\midrule" in body and tex.rstrip().endswith("\\end{tabular}")
        assert f"(tables/{name}.csv)" in text
    key = read_csv(tmp_path / "report" / "tables" / "key_figures.csv")
    ppo = next(row for row in key if row[1] == "pointmaze-ppo")
    assert ppo[-3:] == ["n/a"] * 3 and float(ppo[3]) == -107.5
    assert re.search(r"\| pointmaze-occupancy +\| 2/2 +\|", text)
    for figure in ("best_fitness_point-maze.png", "mann_whitney.png", "scaled_best.png"):
        assert (tmp_path / "report" / "figures" / figure).read_bytes().startswith(PNG)
        assert f"(figures/{figure})" in text
    for run in study.runs:
        assert str(run.path) in text


def test_the_paper_beside_each_table_with_the_difference(study):
    paper = load_paper_tables()
    assert set(paper["solved"]) == set(paper["best"]) == set(PAPER_METHODS.values())
    assert all(set(tasks) == set(PAPER_TASKS.values()) for tasks in paper["best"].values())
    assert all(set(methods) == set(PAPER_METHODS.values()) for methods in paper["key_figures"].values())
    # the paper's row of a method is what its runs ran, whatever the label says
    assert study.paper_methods == {
        "pointmaze-occupancy": "CVT-ME, Occupancy",
        "pointmaze-custom": "ME, Custom",
        "pointmaze-ppo": "PPO",
        "pointmaze-variant": None,
    }
    occupancy, custom = (
        study.runs_of("pointmaze-occupancy", "point-maze")[0],
        study.runs_of("pointmaze-custom", "point-maze")[0],
    )
    assert (
        paper_method([occupancy, occupancy]) == "CVT-ME, Occupancy"
        and paper_method([occupancy, custom]) is None
    )
    solved = solved_table(study, paper)
    assert tuple(solved.columns) == ("method", "point-maze", "point-maze (paper)", "point-maze (diff, pp)")
    rows = {row[0]: row[1:] for row in rows_of(solved)}
    assert rows["pointmaze-custom"] == ("1/2", "10/10", pytest.approx(-50.0))
    assert rows["pointmaze-ppo"] == ("0/2", "0/10", pytest.approx(0.0))
    assert rows["pointmaze-variant"] == ("0/2", "", "")
    best = {row[0]: row[1:] for row in rows_of(best_table(study, paper))}
    assert best["pointmaze-occupancy"] == (-20.0, -22.9, pytest.approx(2.9))
    assert best["pointmaze-ppo"] == (-105.0, -66.5, pytest.approx(-38.5))
    figures = key_figures_table(study, paper)
    assert tuple(figures.columns[:7]) == (
        "task",
        "method",
        "runs",
        "paper method",
        "top score",
        "top score (paper)",
        "top score (diff)",
    )
    rows = {row[1]: row for row in rows_of(figures)}
    occupancy = rows["pointmaze-occupancy"]
    assert occupancy[3] == "CVT-ME, Occupancy"
    assert occupancy[4:7] == (-24.0, -23.8, pytest.approx(-0.2))
    assert occupancy[-3:] == (15.0, 13.8, pytest.approx(1.2))
    assert rows["pointmaze-ppo"][-3:] == (pytest.approx(np.nan, nan_ok=True), None, None)
    assert rows["pointmaze-variant"][3:7] == ("", -71.0, "", "")


def test_the_command_writes_a_report_and_refuses_a_directory_without_runs(root, tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["report", str(root / "study"), str(root / "ppo"), "--out", str(out), "--paper"]) == 0
    assert "8 runs of 4 methods on 1 task\n" in capsys.readouterr().out
    text = (out / "report.md").read_text()
    assert "--paper" in text and "point-maze (paper)" in text
    (tmp_path / "empty").mkdir()
    assert main(["report", str(tmp_path / "empty"), "--out", str(out)]) == 2
    assert "no finished runs under" in capsys.readouterr().err


def test_a_run_of_several_rollouts_per_policy_counts_each_generation_s_episodes_in_its_budget(tmp_path):
    columns = ("generation", "max_fitness", "seconds")
    write_run(tmp_path / "four", 0, columns, [(0, -50, 1), (10, -40, 2)], repeats=4)
    write_run(tmp_path / "one", 0, columns, [(0, -50, 1), (10, -40, 2)])
    runs = {run.method: run for run in discover([tmp_path])}
    np.testing.assert_array_equal(runs["four"].budget, [4, 44])
    np.testing.assert_array_equal(runs["one"].budget, [1, 11])


def test_runs_record_their_first_solved_generation_and_coverage(study):
    table = runs_table(study)
    rows = {(row[0], row[2]): dict(zip(table.columns, row, strict=True)) for row in rows_of(table)}
    assert rows["pointmaze-occupancy", 0]["first solved"] == 3.0  # best -20 from generation 3 on
    assert rows["pointmaze-occupancy", 1]["first solved"] == 4.0
    assert np.isnan(rows["pointmaze-custom", 1]["first solved"])  # never reached -30
    assert rows["pointmaze-custom", 0]["coverage (%)"] == pytest.approx(90.0)


def test_versus_sets_each_method_beside_its_baseline_method_with_their_test(root, study, tmp_path):
    baseline = Study.of(discover([root / "study"]))
    table = versus_table(study, baseline, [("pointmaze-occupancy", "pointmaze-custom")])
    [row] = rows_of(table)
    cells = dict(zip(table.columns, row, strict=True))
    assert (cells["method"], cells["baseline method"]) == ("pointmaze-occupancy", "pointmaze-custom")
    assert (cells["solved"], cells["solved (baseline)"]) == ("2/2", "1/2")
    assert (cells["median best"], cells["median best (baseline)"]) == (-24.0, -32.5)
    assert (cells["coverage (%)"], cells["coverage (%) (baseline)"]) == pytest.approx((15.0, 80.0))
    assert (cells["first solved"], cells["first solved (baseline)"]) == (3.5, 4.0)
    expected = mannwhitneyu([-20, -28], [-25, -40], alternative="two-sided")
    assert (cells["U"], cells["p"]) == (pytest.approx(expected.statistic), pytest.approx(expected.pvalue))
    # a pair whose baseline method has no runs gives no row
    assert rows_of(versus_table(study, baseline, [("pointmaze-occupancy", "pointmaze-ppo")])) == ()
    out = tmp_path / "versus"
    arguments = ["report", str(root / "study"), "--out", str(out), "--versus", str(root / "study")]
    assert main([*arguments, "--pair", "pointmaze-variant=pointmaze-custom"]) == 0
    _, *rows = read_csv(out / "tables" / "versus.csv")
    pairs = [(row[1], row[2]) for row in rows]
    assert pairs == [
        ("pointmaze-occupancy", "pointmaze-occupancy"),
        ("pointmaze-custom", "pointmaze-custom"),
        ("pointmaze-variant", "pointmaze-variant"),
        ("pointmaze-variant", "pointmaze-custom"),
    ]
    assert "--pair pointmaze-variant=pointmaze-custom" in (out / "report.md").read_text()


def test_unfinished_runs_are_left_out_and_named_in_the_report(root, tmp_path, capsys):
    running = tmp_path / "study" / "pointmaze-occupancy" / "seed7"
    write_qd_run(running, 7, *QD_RUNS["pointmaze-occupancy"][0])
    (running / "archive.npz").unlink()  # still running: no results yet
    write_qd_run(tmp_path / "study" / "pointmaze-occupancy" / "seed0", 0, *QD_RUNS["pointmaze-occupancy"][0])
    assert [run.seed for run in discover([tmp_path / "study"])] == [0]
    assert unfinished([tmp_path / "study"]) == [running]
    out = tmp_path / "report"
    assert main(["report", str(tmp_path / "study"), "--out", str(out)]) == 0
    assert "1 unfinished runs left out" in capsys.readouterr().out
    assert f"not finished when the report was made (1): `{running}`" in (out / "report.md").read_text()
    (tmp_path / "study" / "pointmaze-occupancy" / "seed0" / "archive.npz").unlink()
    with pytest.raises(ReportError, match="no finished runs"):
        discover([tmp_path / "study"])
