"""Multi-seed runs: seeds side by side give each seed's own run, and a summary over seeds."""

import json
import time

import jax
import numpy as np
import pytest

from qdframe import Experiment, RunResult
from qdframe.analysis.plots import solved_lines
from qdframe.analysis.summary import write_summary
from qdframe.app.cli import main
from qdframe.app.sources import ConfigError, parse_seeds

from tiny import TINY


def test_seed_lists_and_ranges():
    assert parse_seeds("0-3") == [0, 1, 2, 3]
    assert parse_seeds("1,4-5,9") == [1, 4, 5, 9]
    for bad in ("a-b", "3,3", "-1", ""):
        with pytest.raises(ConfigError, match="--seeds"):
            parse_seeds(bad)


@pytest.mark.slow
def test_seeds_run_together_match_seeds_run_alone(tmp_path):
    experiment = Experiment.model_validate(TINY | {"output_dir": str(tmp_path)})
    begin = time.perf_counter()
    together = experiment.run_seeds([3, 5], parallel=2, progress=False)
    wall = time.perf_counter() - begin
    # each seed's seconds are its share of the wall time, so that seconds / generation is its cost
    assert all(0 < run.metrics["seconds"][-1] <= wall / 2 for run in together)
    alone = [Experiment.model_validate(TINY | {"seed": seed}).run(progress=False) for seed in (3, 5)]
    for joint, single in zip(together, alone, strict=True):
        np.testing.assert_allclose(joint.metrics["max_fitness"], single.metrics["max_fitness"], rtol=1e-5)
        np.testing.assert_allclose(joint.state.archive.fitness, single.state.archive.fitness, rtol=1e-5)
    assert not np.array_equal(together[0].state.archive.fitness, together[1].state.archive.fitness)
    for seed in (3, 5):
        config = json.loads((tmp_path / f"seed{seed}" / "config.json").read_text())
        assert config["seed"] == seed
        assert (tmp_path / f"seed{seed}" / "metrics.csv").read_text().count("\n") == 5


OCCUPANCY = {
    "env": {"name": "point-maze", "episode_length": 100},
    "descriptor": {"name": "occupancy", "bins": 64, "samples": 2000},
    "archive": {"name": "cvt", "centroids": 128},
    "batch_size": 32,
    "generations": 200,
    "log_every": 50,
}


@pytest.mark.slow
@pytest.mark.usefixtures("optimised_programs")
def test_a_seed_reproduces_alone_bit_for_bit_what_it_did_in_a_group_of_four():
    """Issue 14: vmapped, a group's shapes rounded a seed's floats otherwise, and MAP-Elites amplified it.

    The group runs over the test session's 2 CPU devices, 2 seeds each, mapped one after another.
    """
    experiment = Experiment.model_validate(OCCUPANCY)
    group = experiment.run_seeds([0, 1, 2, 3], parallel=4, progress=False)
    alone = Experiment.model_validate(OCCUPANCY | {"seed": 2}).run(progress=False)
    for name in ("max_fitness", "qd_score", "coverage"):
        np.testing.assert_array_equal(group[2].metrics[name], alone.metrics[name], err_msg=name)
    grouped, single = jax.tree.leaves(group[2].state.archive), jax.tree.leaves(alone.state.archive)
    for a, b in zip(grouped, single, strict=True):
        np.testing.assert_array_equal(a, b)
    assert not np.array_equal(group[1].state.archive.fitness, group[2].state.archive.fitness)


@pytest.mark.slow
def test_the_cli_summarises_several_methods_over_seeds(tmp_path, capsys):
    """Two configs, each a preset at small sizes (its archive's among them), over two seeds each."""
    for method, archive in (("custom", "{centroids: 32, samples: 1000}"), ("random", "{cells: [32]}")):
        (tmp_path / f"pointmaze-{method}.yaml").write_text(f"base: pointmaze-{method}\narchive: {archive}\n")
    configs = [str(tmp_path / f"pointmaze-{method}.yaml") for method in ("custom", "random")]
    arguments = ["run", *configs, "--seeds", "0-1", "--out", str(tmp_path / "runs"), "--quiet"]
    for setting in (
        "generations=3",
        "log_every=3",
        "batch_size=8",
        "env.episode_length=20",
        "policy.hidden=[8]",
    ):
        arguments += ["--set", setting]
    assert main(arguments) == 0
    out = capsys.readouterr().out
    assert "pointmaze-custom" in out and "pointmaze-random" in out
    summary = json.loads((tmp_path / "runs" / "summary.json").read_text())
    assert set(summary) == {"pointmaze-custom", "pointmaze-random"}
    for method in summary.values():
        assert method["over_seeds"]["seeds"] == 2
        assert [row["seed"] for row in method["per_seed"]] == [0, 1]
    assert (tmp_path / "runs" / "best_fitness.png").read_bytes()[:4] == b"\x89PNG"
    assert (tmp_path / "runs" / "pointmaze-random" / "seed1" / "archive.npz").exists()


def test_seed_batches_are_split_evenly_over_the_devices():
    # conftest shows JAX two CPU devices.
    import jax

    from qdframe.engine.devices import devices_for, shard_seeds

    assert len(jax.devices()) == 2
    assert [devices_for(seeds) for seeds in (1, 2, 3, 4)] == [1, 2, 1, 2]
    stacked = {"archive": jax.numpy.zeros((4, 5)), "name": "static"}
    placed = shard_seeds(stacked, 4)
    assert placed["name"] == "static"
    assert {shard.data.shape for shard in placed["archive"].addressable_shards} == {(2, 5)}
    assert len(placed["archive"].sharding.device_set) == 2


@pytest.mark.slow
def test_seed_batches_share_one_built_env(monkeypatch):
    from qdframe.envs.point_maze import PointMazeConfig

    builds = []
    build = PointMazeConfig.build
    monkeypatch.setattr(PointMazeConfig, "build", lambda self: builds.append(self) or build(self))
    tiny = TINY | {"generations": 2, "env": {"name": "point-maze", "episode_length": 10}}
    results = Experiment.model_validate(tiny).run_seeds([0, 1, 2], progress=False)
    assert len(results) == 3
    assert len(builds) == 1


def test_a_summary_over_tasks_draws_each_methods_own_solved_line(tmp_path, monkeypatch):
    def result(threshold: float) -> RunResult:
        metrics = {name: np.zeros(2) for name in ("max_fitness", "coverage", "qd_score")}
        return RunResult(
            state=None,
            metrics=metrics | {"generation": np.arange(1, 3)},
            solved_threshold=threshold,
            output_dir=None,
        )

    drawn = {}
    monkeypatch.setattr("qdframe.analysis.summary.plot_best_over_seeds", lambda c, t, p: drawn.update(t))
    write_summary(tmp_path, {"maze": ([0], [result(-30.0)]), "walker": ([0], [result(800.0)])})
    assert drawn == {"maze": -30.0, "walker": 800.0}
    assert solved_lines(drawn) == [(-30.0, "solved (-30): maze"), (800.0, "solved (800): walker")]
    assert solved_lines({"a": -30.0, "b": -30.0}) == solved_lines(-30.0) == [(-30.0, "solved (-30)")]
