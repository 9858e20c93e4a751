"""Where a PGA-MAP-Elites generation's time goes, and how far it is from the machine's limit.

For a PGA preset (default ``pointmaze-pga-occupancy``) it prints the seconds per
generation of the compiled loop and of its three heavy phases, each compiled and
timed alone (median of ``--repeats``): scoring the batch, critic training
(``tell``: buffer insert and ``critic_training_steps`` TD3 steps) and the
policy-gradient variation (``ask`` of the TD3 emitter). It then counts the
floating-point operations of one generation from the layer shapes (a dense
layer of ``n_in x n_out`` on one input costs ``2 n_in n_out``; a backward pass
costs twice its forward pass, or once when only input gradients are needed),
measures the rate this machine's JAX reaches on matrix products of the same
shapes (the fastest of 30 calls), and prints the fraction of that rate each
phase reaches, and that of the policy-gradient phase's matrix products run
alone, without its element-wise work (the phase's ceiling). Last, as
multi-seed runs use the machine, it times one seed per CPU core run together
(`qdframe.engine.devices`) and prints their combined rate.

    python benchmarks/pga_generation.py
"""

from __future__ import annotations

import argparse

import equinox as eqx
import jax
import jax.numpy as jnp

from qdframe import Experiment, MAPElites
from qdframe.app.sources import load_raw
from qdframe.core.types import policy_keys, population_size
from qdframe.engine.devices import expose_cpu_cores, shard_seeds
from qdframe.engine.map_elites import run_compiled
from qdframe.engine.run import run_vmapped, stack_trees

from timing import median_seconds


def dense_flops(sizes: tuple[int, ...]) -> int:
    """Forward flops of an MLP with these layer sizes, for one input."""
    return sum(2 * a * b for a, b in zip(sizes[:-1], sizes[1:], strict=True))


def matmul_rate(batch: int, rows: int, inner: int, cols: int, repeats: int) -> float:
    """Flop/s of a batched ``rows x inner`` by ``inner x cols`` product, from its fastest of ``repeats``.

    The fastest call is the machine's rate with the least interference from
    other load; a median would move with whatever else shares the CPU.
    """
    keys = jax.random.split(jax.random.key(0), 2)
    left = jax.random.normal(keys[0], (batch, rows, inner))
    right = jax.random.normal(keys[1], (batch, inner, cols))
    product = jax.jit(lambda a, b: jnp.einsum("bij,bjk->bik", a, b))
    jax.block_until_ready(product(left, right))
    seconds = min(median_seconds(lambda: product(left, right), 1) for _ in range(repeats))
    return 2 * batch * rows * inner * cols / seconds


def products_only_seconds(
    offspring: int, n: int, policy: tuple[int, ...], critic: tuple[int, ...], steps: int, repeats: int
) -> tuple[float, float]:
    """Seconds and flops of the policy-gradient phase's matrix products alone.

    The same products as ``steps`` policy-gradient steps of ``offspring``
    policies on ``n`` states (policy forward; the critic after its state part,
    forward and back to its action input; the policy's weight and input
    gradients), chained so that none can be skipped, with no element-wise work
    on the activations: the fastest this phase could run if every bias,
    activation and Adam pass were free.
    """
    keys = iter(jax.random.split(jax.random.key(2), len(policy) + len(critic) + 1))
    policy_shapes = list(zip(policy[:-1], policy[1:], strict=True))
    critic_shapes = list(zip(critic[:-1], critic[1:], strict=True))
    # Weights are (out, in), as equinox stores them: the layout decides which kernels XLA
    # picks (a weight gradient of 2 outputs ran 6.6x faster as "bno,bni->boi" than as
    # "bni,bno->bio" here), so the products must be the ones autodiff emits.
    policy_weights = [0.1 * jax.random.normal(next(keys), (offspring, b, a)) for a, b in policy_shapes]
    critic_weights = [0.1 * jax.random.normal(next(keys), (b, a)) for a, b in critic_shapes]
    states = jax.random.normal(next(keys), (steps, n, policy[0]))

    def step(weights, observations):
        x = jnp.broadcast_to(observations, (offspring, *observations.shape))
        inputs = []
        for w in weights:
            inputs.append(x)
            x = jnp.einsum("bni,boi->bno", x, w)
        for v in critic_weights:
            x = jnp.einsum("bni,oi->bno", x, v)
        for v in reversed(critic_weights):
            x = jnp.einsum("bno,oi->bni", x, v)
        gradients = []
        for i in reversed(range(len(weights))):
            gradients.insert(0, jnp.einsum("bno,bni->boi", x, inputs[i]))
            if i:
                x = jnp.einsum("bno,boi->bni", x, weights[i])
        return [w - 1e-6 * g for w, g in zip(weights, gradients, strict=True)], None

    phase = jax.jit(lambda weights: jax.lax.scan(step, weights, states)[0])
    seconds = median_seconds(lambda: phase(policy_weights), repeats)
    layers = sum(a * b for a, b in policy_shapes)
    shared = sum(a * b for a, b in critic_shapes)
    first_input = policy[0] * policy[1]
    flops = steps * offspring * n * 2 * (3 * layers - first_input + 2 * shared)
    return seconds, flops


def main() -> None:
    expose_cpu_cores()
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--preset", default="pointmaze-pga-occupancy")
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--generations", type=int, default=3, help="generations per compiled loop call")
    arguments = parser.parse_args()
    experiment = Experiment.model_validate(load_raw(arguments.preset) | {"output_dir": None})
    assembly = experiment.build()
    algorithm, state = assembly.algorithm, assembly.state
    td3, ga = algorithm.emitter.emitters
    td3_state = state.emitter_state[0]
    key = jax.random.key(1)

    ask = eqx.filter_jit(lambda e, s, a, k: e.ask(s, a, key=k))
    tell = eqx.filter_jit(lambda e, s, a, evaluation, k: e.tell(s, a, evaluation, key=k))
    score = eqx.filter_jit(lambda scorer, g, k: scorer(g, keys=policy_keys(k, population_size(g))))
    offspring = state.archive.sample(experiment.batch_size, key=key).genotypes
    fitness, rollout = score(algorithm.scorer, offspring, key)
    features = algorithm.descriptor.features(rollout)
    descriptors = eqx.filter_jit(MAPElites.describe)(algorithm, state.descriptor_state, rollout, key=key)
    _, evaluation = eqx.filter_jit(MAPElites.insert)(
        algorithm, state.archive, offspring, fitness, rollout, features, descriptors
    )

    def copy(tree):
        return jax.tree.map(jnp.copy, tree)

    held = {"state": copy(state)}

    def fresh() -> None:
        held["state"] = copy(state)

    seconds = {
        "scoring": median_seconds(lambda: score(algorithm.scorer, offspring, key), arguments.repeats),
        "critic training": median_seconds(
            lambda: tell(td3, td3_state, state.archive, evaluation, key), arguments.repeats
        ),
        "policy gradient": median_seconds(lambda: ask(td3, td3_state, state.archive, key), arguments.repeats),
    }
    generation = median_seconds(
        lambda: run_compiled(algorithm, held["state"], arguments.generations), arguments.repeats, fresh
    )
    seconds["generation"] = generation / arguments.generations

    env = assembly.env
    obs, act = env.observation_size, env.action_size
    policy = (obs, *experiment.policy.hidden, act)
    critic = (obs + act, *td3.critic_hidden, 1)
    critic_after_state = dense_flops(critic) - 2 * obs * td3.critic_hidden[0]
    p, c, n = dense_flops(policy), dense_flops(critic), td3.transitions_batch
    pg_offspring = td3.batch_size - 1
    flops = {
        "scoring": experiment.batch_size * env.episode_length * p,
        # per step: target actor on s', both target critics, both critics forward and backward;
        # every policy_delay steps the greedy actor forward and backward through Q1.
        "critic training": td3.critic_training_steps
        * n
        * (p + 2 * c + 3 * 2 * c + (3 * p + 2 * c) / td3.policy_delay),
        # per step and offspring: the policy forward and backward, the critic after its state part
        # forward and backward to its input; the state part once per step for all offspring.
        "policy gradient": td3.pg_training_steps
        * n
        * (pg_offspring * (3 * p + 2 * critic_after_state) + 2 * obs * td3.critic_hidden[0]),
    }
    flops["generation"] = sum(flops.values())
    hidden = experiment.policy.hidden[0]
    rate = matmul_rate(pg_offspring, n, hidden, hidden, 30)

    print(
        f"{arguments.preset} on {jax.devices()[0].device_kind}: batch {experiment.batch_size}, "
        f"{td3.batch_size} policy-gradient offspring (greedy actor included), {ga.batch_size} from the GA"
    )
    print(
        f"matrix products {pg_offspring} x ({n} x {hidden}) @ ({hidden} x {hidden}), fastest of 30: "
        f"{rate / 1e9:.1f} GFLOP/s"
    )
    print(f"{'phase':<18}{'seconds':>10}{'GFLOP':>10}{'GFLOP/s':>10}{'of matmul rate':>16}")
    for phase in ("scoring", "critic training", "policy gradient", "generation"):
        achieved = flops[phase] / seconds[phase]
        print(
            f"{phase:<18}{seconds[phase]:10.3f}{flops[phase] / 1e9:10.2f}{achieved / 1e9:10.1f}"
            f"{100 * achieved / rate:15.0f}%"
        )

    alone, alone_flops = products_only_seconds(
        pg_offspring, n, policy, (act, *td3.critic_hidden, 1), td3.pg_training_steps, arguments.repeats
    )
    achieved = alone_flops / alone
    share = alone / seconds["policy gradient"]
    print(
        f"{'  products alone':<18}{alone:10.3f}{alone_flops / 1e9:10.2f}{achieved / 1e9:10.1f}"
        f"{100 * achieved / rate:15.0f}%   ({100 * share:.0f}% of the phase's time)"
    )

    # How PGA runs are used (several seeds): one seed per core, as `qdframe run --seeds` does.
    seeds = len(jax.devices())
    if seeds > 1:
        raw = load_raw(arguments.preset) | {"output_dir": None}
        assemblies = [Experiment.model_validate(raw | {"seed": seed}).build() for seed in range(seeds)]
        algorithms = shard_seeds(stack_trees([a.algorithm for a in assemblies]), seeds)
        states = shard_seeds(stack_trees([a.state for a in assemblies]), seeds)
        held["states"] = copy(states)

        def fresh_states() -> None:
            held["states"] = copy(states)

        together = median_seconds(
            lambda: run_vmapped(algorithms, held["states"], arguments.generations),
            arguments.repeats,
            fresh_states,
        )
        achieved = seeds * arguments.generations * flops["generation"] / together
        print(
            f"{seeds} seeds split over {seeds} devices: {together / arguments.generations:.3f} s "
            f"per generation of all seeds, {achieved / 1e9:.1f} GFLOP/s, "
            f"{100 * achieved / rate:.0f}% of matmul rate"
        )


if __name__ == "__main__":
    main()
