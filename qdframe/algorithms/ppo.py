"""Brax's PPO, the paper's baseline: the same tasks, the same transition budget, the same outputs.

PPO learns from the task's per-step reward with ``brax.training.agents.ppo``
(not a copy of it). What qdframe adds is the comparison: the budget of a QD run
of ``generations`` generations of ``batch_size`` episodes, and the task's
fitness of the deterministic policy, scored from the same start state as the
QD run's elites, logged in the same ``metrics.csv`` columns.
"""

from __future__ import annotations

import functools
import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, ClassVar, Literal

import equinox as eqx
import jax
import numpy as np
from jaxtyping import Array, Float, PyTree
from pydantic import Field, NonNegativeFloat, PositiveFloat, PositiveInt, model_validator
from tqdm.auto import tqdm

from ..core.config import AlgorithmConfig
from ..engine.distributed import DistributedError
from ._brax_compat import brax_numpy, replicated_shim

if TYPE_CHECKING:
    from ..core.protocols import Env, Scorer
    from ..core.results import RunOptions, RunResult
    from ..core.types import Fitness, Rollout
    from ..experiment import Experiment

COLUMNS_ADDED = ("fitness", "transitions")
"""PPO's columns after the QD ones: this evaluation's fitness and the transitions trained on so far."""


@dataclass(frozen=True)
class Budget:
    """PPO's share of a QD run's budget: ``steps`` training steps of ``per_step`` transitions.

    ``transitions`` is the QD run's ``(1 + generations) x batch x episode length``
    (the initial population and every generation); the training runs the fewest
    whole steps that reach it, so at most one PPO batch (``per_step``) more. The
    policy is evaluated every ``steps_per_evaluation`` steps: the most steps that
    stay within one QD generation's transitions and divide ``steps`` (every step,
    where one step is already longer than a generation).
    """

    transitions: int
    per_generation: int
    per_step: int
    steps: int
    steps_per_evaluation: int

    @property
    def total(self) -> int:
        """Transitions PPO trains on."""
        return self.steps * self.per_step

    @property
    def evaluations(self) -> int:
        """Evaluations after the initial one."""
        return self.steps // self.steps_per_evaluation


def plan_budget(generations: int, batch_size: int, episode_length: int, per_step: int) -> Budget:
    """The `Budget` of a QD run of ``generations`` generations of ``batch_size`` episodes."""
    per_generation = batch_size * episode_length
    transitions = (1 + generations) * per_generation
    steps = math.ceil(transitions / per_step)
    most = max(1, per_generation // per_step)
    every = max(k for k in range(1, most + 1) if steps % k == 0)
    return Budget(transitions, per_generation, per_step, steps, every)


class BraxPolicy(eqx.Module):
    """A trained Brax policy as a qdframe genotype: deterministic actions from its parameters."""

    params: PyTree
    make_policy: Callable = eqx.field(static=True)

    def __call__(self, observation: Float[Array, " obs"]) -> Float[Array, " action"]:
        """The policy's mode for ``observation`` (no exploration noise)."""
        action, _ = self.make_policy(self.params, deterministic=True)(observation, jax.random.key(0))
        return action


class PPOConfig(AlgorithmConfig):
    """Brax's PPO on the task's reward, on the budget of ``generations`` QD generations.

    Defaults suit Point-Maze (see the presets for the ant's and the walker's).
    The options are ``brax.training.agents.ppo.train``'s, named as there except
    ``minibatch_size`` (its ``batch_size``); one training step is
    ``minibatch_size x num_minibatches x unroll_length`` transitions.
    """

    name: Literal["ppo"] = "ppo"
    keeps_archive: ClassVar[bool] = False
    unused: ClassVar[tuple[str, ...]] = (
        "descriptor",
        "archive",
        "emitter",
        "policy",
        "log_every",
        "checkpoint_every",
        "checkpoint_keep",
    )

    num_envs: PositiveInt = Field(default=256, description="environments stepped in parallel")
    minibatch_size: PositiveInt = Field(default=128, description="Brax's batch_size: rollouts per minibatch")
    unroll_length: PositiveInt = Field(default=20, description="steps per rollout segment")
    num_minibatches: PositiveInt = 8
    num_updates_per_batch: PositiveInt = Field(default=4, description="passes over each batch")
    learning_rate: PositiveFloat = 3e-4
    entropy_cost: NonNegativeFloat = 1e-2
    discounting: float = Field(default=0.97, gt=0.0, le=1.0)
    reward_scaling: PositiveFloat = 1.0
    normalize_observations: bool = True
    policy_hidden: tuple[PositiveInt, ...] = Field(default=(32, 32, 32, 32), description="Brax's default")
    value_hidden: tuple[PositiveInt, ...] = Field(default=(256,) * 5, description="Brax's default")
    devices: PositiveInt = Field(default=1, description="local devices PPO trains on (Brax's pmap)")

    @model_validator(mode="after")
    def _batches_split_over_environments(self) -> PPOConfig:
        if (self.minibatch_size * self.num_minibatches) % self.num_envs:
            raise ValueError(
                f"minibatch_size x num_minibatches ({self.minibatch_size} x {self.num_minibatches}) must be "
                f"a multiple of num_envs ({self.num_envs})"
            )
        return self

    def network_factory(self) -> Callable:
        """Brax's ``make_ppo_networks`` with this config's layer sizes, as ``train`` builds its networks."""
        from brax.training.agents.ppo import networks

        return functools.partial(
            networks.make_ppo_networks,
            policy_hidden_layer_sizes=self.policy_hidden,
            value_hidden_layer_sizes=self.value_hidden,
        )

    @classmethod
    def budget(cls, generation: np.ndarray, repeats: int) -> np.ndarray:
        """PPO's ``generation`` column already counts units of ``batch_size x episode_length``."""
        return generation

    @property
    def per_step(self) -> int:
        """Transitions of one training step."""
        return self.minibatch_size * self.num_minibatches * self.unroll_length

    def run(
        self,
        experiment: Experiment,
        seeds: list[int] | None,
        options: RunOptions,
    ) -> list[RunResult]:
        """One PPO run per seed, one after another (Brax's trainer is not vmapped)."""
        if options.resume:
            raise ValueError("ppo runs keep no checkpoints, so --resume cannot continue one; rerun it")
        if jax.process_count() > 1:
            raise DistributedError("ppo runs in one process: run it without --coordinator or --distributed")
        env = experiment.env.build()
        if seeds is None:
            return [self._run(experiment, env, options)]
        return [self._run(experiment.for_seed(seed), env, options) for seed in seeds]

    def _run(self, experiment: Experiment, env: Env, options: RunOptions) -> RunResult:
        from brax.training.agents.ppo import train

        from ..core.results import RunResult
        from ..engine.metrics_log import METRIC_COLUMNS, RunLog
        from ..engine.outputs import claim_output, run_scorer

        log = RunLog(experiment)
        claim_output(experiment, options)
        start = time.perf_counter()
        budget = plan_budget(experiment.generations, experiment.batch_size, env.episode_length, self.per_step)
        scorer = run_scorer(experiment, env)  # the start state of a QD run of this seed
        columns = METRIC_COLUMNS + COLUMNS_ADDED
        log.start(columns, {})
        rows: dict[str, list] = {column: [] for column in columns}
        best: dict = {"fitness": -np.inf, "policy": None}
        bar = tqdm(
            total=experiment.generations,
            disable=not options.progress,
            unit="gen",
            dynamic_ncols=True,
            desc="ppo",
        )

        def evaluate(step: int, make_policy: Callable, params: PyTree) -> None:
            policy = BraxPolicy(params, make_policy)
            fitness = float(_score(scorer, policy)[0][0])
            if fitness > best["fitness"]:
                best.update(fitness=fitness, policy=policy)
            row = dict.fromkeys(columns)
            row |= {
                "generation": step / budget.per_generation,
                "max_fitness": best["fitness"],
                "seconds": time.perf_counter() - start,
                "fitness": fitness,
                "transitions": step,
            }
            for column in columns:
                rows[column].append(row[column])
            log.log({column: [row[column]] for column in columns})
            bar.update(min(row["generation"], experiment.generations) - bar.n)
            bar.set_postfix(best=f"{best['fitness']:.2f}")

        with replicated_shim(), brax_numpy():
            _, params, _ = train.train(
                environment=env,
                num_timesteps=budget.total,
                episode_length=env.episode_length,
                num_envs=self.num_envs,
                batch_size=self.minibatch_size,
                unroll_length=self.unroll_length,
                num_minibatches=self.num_minibatches,
                num_updates_per_batch=self.num_updates_per_batch,
                learning_rate=self.learning_rate,
                entropy_cost=self.entropy_cost,
                discounting=self.discounting,
                reward_scaling=self.reward_scaling,
                normalize_observations=self.normalize_observations,
                network_factory=self.network_factory(),
                seed=experiment.seed,
                num_evals=budget.evaluations + 1,
                run_evals=False,
                policy_params_fn=evaluate,
                max_devices_per_host=self.devices,
            )
        bar.close()
        log.close()
        history = {column: np.asarray(values, dtype=float) for column, values in rows.items()}
        if experiment.output_dir is not None:
            _write_results(experiment.output_dir, env, scorer, best["policy"], params, history)
        return RunResult(
            state=params,
            metrics=history,
            solved_threshold=env.facts.solved_threshold,
            output_dir=experiment.output_dir,
        )


def _score(scorer: Scorer, policy: BraxPolicy) -> tuple[Fitness, Rollout]:
    """``scorer`` on the one policy: its fitness (shape ``(1,)``) and `Rollout`, as every replay scores."""
    from ..engine.outputs import replay

    return replay(scorer, jax.tree.map(lambda leaf: leaf[None], policy))


def _write_results(
    out: Path, env: Env, scorer: Scorer, best: BraxPolicy, params: PyTree, history: dict
) -> None:
    """``policy.npz`` (final parameters), ``best-policy.npz`` (the best evaluation's), ``progress.png``,
    and ``arena.png`` with the best policy's path."""
    from ..engine.archive_io import save_tree
    from ..engine.outputs import episode_path, has_arena
    from ..engine.plots import plot_arena, plot_progress

    save_tree(out / "policy.npz", params)
    save_tree(out / "best-policy.npz", best.params)
    plot_progress(history, env.facts.solved_threshold, out / "progress.png")
    if has_arena(env):
        path = episode_path(_score(scorer, best)[1])
        plot_arena(env.facts.layout, [path], 0, out / "arena.png", title="PPO", best_label="best PPO policy")
