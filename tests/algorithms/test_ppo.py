"""The PPO baseline: the Brax shim, the budget rule, refused fields, and runs from the command line."""

import csv
import json

import jax
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from pydantic import ValidationError

from qdframe import Experiment
from qdframe.algorithms._brax_compat import MISSING, brax_numpy, replicated_shim
from qdframe.algorithms.ppo import COLUMNS_ADDED, plan_budget
from qdframe.app.cli import main
from qdframe.app.sources import load_raw
from qdframe.engine.metrics_log import METRIC_COLUMNS
from qdframe.envs.point_maze import PointMazeConfig

TINY_PPO = {"num_envs": 8, "minibatch_size": 8, "num_minibatches": 2, "unroll_length": 5}
"""One training step: 8 x 2 x 5 = 80 transitions."""


def read_rows(path):
    with path.open() as file:
        return list(csv.DictReader(file))


@given(
    generations=st.integers(1, 3000),
    batch=st.integers(1, 512),
    episode=st.integers(1, 3000),
    per_step=st.integers(1, 400_000),
)
@settings(max_examples=300, deadline=None)
def test_the_budget_covers_the_qd_run_and_overshoots_by_less_than_one_training_step(
    generations, batch, episode, per_step
):
    budget = plan_budget(generations, batch, episode, per_step)
    assert budget.transitions == (1 + generations) * batch * episode
    assert budget.transitions <= budget.total < budget.transitions + per_step
    assert budget.steps % budget.steps_per_evaluation == 0
    between = budget.steps_per_evaluation * per_step  # transitions between two evaluations
    assert between <= budget.per_generation or budget.steps_per_evaluation == 1


def test_the_budget_of_the_point_maze_preset():
    budget = plan_budget(1000, 128, 200, 128 * 8 * 20)
    assert (budget.transitions, budget.steps, budget.total) == (25_625_600, 1252, 25_640_960)
    assert budget.steps_per_evaluation == 1 and budget.evaluations == 1252


@pytest.mark.slow
def test_brax_ppo_needs_the_shim_on_this_jax_and_trains_with_it():
    """Fails without `replicated_shim` where JAX lacks ``device_put_replicated``; passes with it."""
    from brax.training.agents.ppo import train

    env = PointMazeConfig(episode_length=20).build()
    options = {
        "environment": env,
        "num_timesteps": 160,
        "episode_length": 20,
        "num_envs": 8,
        "batch_size": 8,
        "num_minibatches": 2,
        "unroll_length": 5,
        "num_evals": 2,
        "run_evals": False,
        "max_devices_per_host": 1,
    }
    if hasattr(jax, MISSING):
        pytest.skip("this JAX still has device_put_replicated: the shim does nothing")
    with brax_numpy():  # Brax's trainer is not written for the tests' strict promotion
        with pytest.raises(AttributeError, match=MISSING):
            train.train(**options)
        with replicated_shim():
            _, params, _ = train.train(**options)
    assert not hasattr(jax, MISSING)  # the block leaves JAX as it found it
    assert all(np.all(np.isfinite(leaf)) for leaf in jax.tree.leaves(params))


def test_fields_ppo_does_not_use_are_refused_with_their_names():
    with pytest.raises(ValidationError, match="descriptor, emitter: not used by the ppo algorithm"):
        Experiment.model_validate(
            load_raw("pointmaze-ppo") | {"descriptor": {"name": "random"}, "emitter": {"name": "pga-me"}}
        )
    # at their defaults they are what a run's config.json holds, which reads back
    experiment = Experiment.model_validate(load_raw("pointmaze-ppo"))
    assert Experiment.model_validate_json(experiment.model_dump_json()) == experiment
    with pytest.raises(ValidationError, match=r"(?s)algorithm\.ppo.*multiple of num_envs \(100\)"):
        Experiment.model_validate({"algorithm": {"name": "ppo", "num_envs": 100}})
    with pytest.raises(ValueError, match="a ppo experiment runs with run"):
        Experiment.model_validate(load_raw("pointmaze-ppo")).build()


def test_every_task_has_a_ppo_preset_that_validates():
    for task in ("pointmaze", "walker2d", "ant-trap", "ant-maze", "ant-maze-nojump"):
        experiment = Experiment.model_validate(load_raw(f"{task}-ppo"))
        assert experiment.algorithm.name == "ppo"
        assert (experiment.batch_size, experiment.generations) == (128, 1000)


@pytest.mark.slow
def test_ppo_runs_from_the_command_line_on_the_budget_and_writes_what_a_qd_run_writes(tmp_path, capsys):
    settings = ["generations=4", "batch_size=8", "env.episode_length=30"]
    settings += [f"algorithm.{name}={value}" for name, value in TINY_PPO.items()]
    arguments = ["run", "pointmaze-ppo", "--out", str(tmp_path), "--quiet", "--seeds", "0-1"]
    for setting in settings:
        arguments += ["--set", setting]
    assert main(arguments) == 0
    assert "pointmaze-ppo" in capsys.readouterr().out
    budget = plan_budget(4, 8, 30, 80)
    for seed in (0, 1):
        out = tmp_path / f"seed{seed}"
        rows = read_rows(out / "metrics.csv")
        assert list(rows[0]) == [*METRIC_COLUMNS, *COLUMNS_ADDED]
        assert int(rows[-1]["transitions"]) == budget.total
        assert len(rows) == 1 + budget.evaluations
        assert [float(row["generation"]) for row in rows] == [
            int(row["transitions"]) / (8 * 30) for row in rows
        ]
        assert all(row[column] == "" for row in rows for column in ("mean_fitness", "qd_score", "coverage"))
        best = [float(row["max_fitness"]) for row in rows]
        assert best == list(np.maximum.accumulate([float(row["fitness"]) for row in rows]))
        assert json.loads((out / "config.json").read_text())["seed"] == seed
        for picture in ("progress.png", "arena.png"):
            assert (out / picture).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        assert (out / "policy.npz").exists()
    assert (tmp_path / "summary.csv").exists()


@pytest.mark.slow
def test_ppo_on_point_maze_from_the_command_line_improves_on_its_first_evaluation(tmp_path):
    """Three generations' budget of the preset, with a quarter of its envs and a smaller value network.

    At these sizes the run compiles with most optimisation off, as the other tests' do,
    and still runs briefly.
    """
    smaller = ["generations=3", "algorithm.num_envs=64", "algorithm.minibatch_size=64"]
    arguments = ["run", "pointmaze-ppo", "--out", str(tmp_path), "--quiet"]
    for setting in [*smaller, "algorithm.value_hidden=[64,64]"]:
        arguments += ["--set", setting]
    assert main(arguments) == 0
    rows = read_rows(tmp_path / "metrics.csv")
    fitness = [float(row["fitness"]) for row in rows]
    assert float(rows[-1]["max_fitness"]) > fitness[0], fitness
    assert int(rows[-1]["transitions"]) == plan_budget(3, 128, 200, 64 * 8 * 20).total


@pytest.mark.slow
def test_the_best_policy_file_scores_the_best_fitness_of_the_run(tmp_path):
    """``best-policy.npz`` holds the parameters whose evaluation is the run's ``max_fitness``."""
    from brax.training.acme import running_statistics
    from brax.training.agents.ppo import networks

    from qdframe.algorithms.ppo import BraxPolicy, _score
    from qdframe.engine.archive_io import load_tree
    from qdframe.engine.outputs import run_scorer

    raw = load_raw("pointmaze-ppo") | {"generations": 4, "batch_size": 8, "output_dir": str(tmp_path)}
    raw["env"] = raw["env"] | {"episode_length": 30}
    raw["algorithm"] = raw["algorithm"] | TINY_PPO
    experiment = Experiment.model_validate(raw)
    result = experiment.run(progress=False)
    best, _ = load_tree(tmp_path / "best-policy.npz", result.state)
    env = experiment.env.build()
    factory = experiment.algorithm.network_factory()
    normalize = running_statistics.normalize
    ppo = factory(env.observation_size, env.action_size, preprocess_observations_fn=normalize)
    fitness = _score(run_scorer(experiment, env), BraxPolicy(best, networks.make_inference_fn(ppo)))[0]
    np.testing.assert_allclose(fitness, [result.metrics["max_fitness"][-1]], rtol=1e-6)


def test_ppo_refuses_to_resume():
    experiment = Experiment.model_validate(load_raw("pointmaze-ppo"))
    with pytest.raises(ValueError, match="no checkpoints"):
        experiment.run(resume=True)
