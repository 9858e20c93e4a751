"""AURORA end to end: the encoder learns on Point-Maze, and seeds side by side train on one branch."""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from qdframe import Experiment
from qdframe.app.sources import load_raw
from qdframe.core.types import policy_keys, population_size
from qdframe.engine.map_elites import run_compiled
from qdframe.engine.run import run_vmapped, stack_trees

SMALL_TRAINING = {"epochs": 3, "late_epochs": 1, "steps_per_epoch": 2, "batch_size": 8}


def r_squared(features, targets, train, test):
    """R^2 per target coordinate of a least-squares linear map (with intercept) fitted on ``train``."""
    design = np.concatenate([features, np.ones((features.shape[0], 1))], axis=1)
    weights, *_ = np.linalg.lstsq(design[train], targets[train], rcond=None)
    residual = targets[test] - design[test] @ weights
    total = targets[test] - targets[test].mean(axis=0)
    return 1.0 - (residual**2).sum(axis=0) / (total**2).sum(axis=0)


@pytest.mark.slow
@pytest.mark.usefixtures("optimised_programs")
def test_the_encoder_learns_point_maze_positions_in_200_generations(capsys):
    """The loss on the elites falls, and a linear probe reads their final (x, y) from the 5-d code."""
    experiment = Experiment.model_validate(load_raw("pointmaze-aurora") | {"generations": 200})
    assembly = experiment.build()
    algorithm, start = assembly.algorithm, assembly.state
    initial = jax.tree.map(jnp.copy, start.descriptor_state)  # the run donates its start state
    state, metrics = run_compiled(algorithm, start, 200)
    descriptor, archive = algorithm.descriptor, state.archive
    filled = np.flatnonzero(np.asarray(archive.filled))
    data = descriptor._normalised(state.descriptor_state, archive.extras["observations"][filled])

    def loss(arrays):
        return float(descriptor._network(arrays).loss(data))

    untrained = loss(eqx.filter(descriptor.initial, eqx.is_array))
    first, last = loss(initial.network), loss(state.descriptor_state.network)
    genotypes = jax.tree.map(lambda leaf: leaf[filled], archive.genotypes)
    rollout = algorithm.scorer(genotypes, keys=policy_keys(jax.random.key(0), population_size(genotypes)))[1]
    final = np.asarray(rollout.per_policy(rollout.at_last_valid_step(rollout.extras["position"])))
    codes = np.asarray(archive.descriptors)[filled]
    order = np.random.default_rng(0).permutation(filled.size)
    train, test = order[: filled.size // 2], order[filled.size // 2 :]
    fit = r_squared(codes, final, train, test)
    with capsys.disabled():
        print(
            f"\nAURORA on Point-Maze, 200 generations: {filled.size} elites, loss on them "
            f"untrained {untrained:.4f}, after the first training {first:.4f}, now {last:.4f}; "
            f"held-out R^2 of a linear probe to the final (x, y): {fit[0]:.3f}, {fit[1]:.3f}; "
            f"threshold {float(metrics['threshold'][-1]):.4f}"
        )
    assert last < first < untrained
    assert fit.mean() >= 0.7, fit


@pytest.mark.slow
def test_seeds_side_by_side_run_the_training_as_a_branch():
    """In the vmapped program the training is a conditional, not computed for every seed every generation."""
    raw = load_raw("pointmaze-aurora")
    config = raw | {
        "env": {"name": "point-maze", "episode_length": 30},
        "batch_size": 8,
        "descriptor": raw["descriptor"] | SMALL_TRAINING,
        "archive": raw["archive"] | {"capacity": 32},
    }
    assemblies = [Experiment.model_validate(config | {"seed": seed}).build() for seed in (0, 1)]
    algorithms = stack_trees([a.algorithm for a in assemblies])
    states = stack_trees([a.state for a in assemblies])
    text = run_vmapped.lower(algorithms, states, 12).as_text()
    # Conditionals: the training, its epochs, the re-description; a select of both sides has none.
    assert text.count("stablehlo.case") >= 3
    together, metrics = run_vmapped(algorithms, states, 12)
    assert together.generation.tolist() == [12, 12]
    assert np.all(np.isfinite(np.asarray(metrics["threshold"])))
    assert jnp.all(together.descriptor_state.loss > 0)
