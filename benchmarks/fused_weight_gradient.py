"""Whether fusing the policies' weight gradients pays, with one seed and with one seed per core.

The policy-gradient phase of PGA-MAP-Elites spends most of its time in batched
matrix products, the slowest of which are the policies' weight gradients
(``dW = g^T x``, summed over the 256 sampled states). XLA can instead compute
each as one element-wise multiply fused into its sum. This script times the
TD3 emitter's ``ask`` and the whole generation of a PGA preset twice: with the
policy as qdframe builds it (autodiff emits dot products), and with the same
weights in an MLP whose dense layers have a custom backward pass that computes
the weight gradient as that fused multiply-and-sum. It does so for one seed,
then for one seed per CPU core split over the devices (as ``qdframe run
--seeds`` runs them), and prints each time (median of ``--repeats`` after
compilation) and the speed-up of the fused form.

    python benchmarks/fused_weight_gradient.py
"""

from __future__ import annotations

import argparse

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float

from qdframe import Experiment
from qdframe.app.sources import load_raw
from qdframe.engine.devices import expose_cpu_cores, shard_seeds
from qdframe.engine.map_elites import run_compiled
from qdframe.engine.run import run_vmapped, stack_trees
from qdframe.policies.mlp import ACTIVATIONS, MLPPolicy

from timing import median_seconds


@jax.custom_vjp
def dense(
    weight: Float[Array, "out in"], bias: Float[Array, " out"], x: Float[Array, " in"]
) -> Float[Array, " out"]:
    """``weight @ x + bias``, whose weight gradient is a product that vmap turns into multiply-and-sum."""
    return weight @ x + bias


def _dense_forward(weight, bias, x):
    return weight @ x + bias, (weight, x)


def _dense_backward(residuals, cotangent):
    weight, x = residuals
    # Per input an outer product; vmap over the states sums it, and XLA fuses the two.
    return cotangent[:, None] * x[None, :], cotangent, weight.T @ cotangent


dense.defvjp(_dense_forward, _dense_backward)


class FusedGradientMLP(MLPPolicy):
    """`MLPPolicy`'s weights and output, with `dense` layers."""

    def __call__(self, observation: Float[Array, " obs"]) -> Float[Array, " action"]:
        """The action for one observation."""
        hidden = observation
        for layer in self.layers[:-1]:
            hidden = ACTIVATIONS[self.activation](dense(layer.weight, layer.bias, hidden))
        last = self.layers[-1]
        return jnp.tanh(dense(last.weight, last.bias, hidden))


def with_fused_policies(tree, structure):
    """``tree`` with every `MLPPolicy` in it (batched or not) rebuilt as ``structure``, a fused one's."""
    return jax.tree.map(
        lambda node: (
            jax.tree.unflatten(structure, jax.tree.leaves(node)) if isinstance(node, MLPPolicy) else node
        ),
        tree,
        is_leaf=lambda node: isinstance(node, MLPPolicy),
    )


def check_gradients(policy: MLPPolicy, fused: FusedGradientMLP, observations: Float[Array, "n obs"]) -> None:
    """Both forms give the same gradient of a batch loss, or the timings compare different work."""

    def loss(p):
        return jnp.sum(jax.vmap(p)(observations) ** 2)

    for expected, got in zip(
        jax.tree.leaves(jax.grad(loss)(policy)), jax.tree.leaves(jax.grad(loss)(fused)), strict=True
    ):
        np.testing.assert_allclose(np.asarray(got), np.asarray(expected), rtol=1e-4, atol=1e-5)


def seconds(ask, advance, algorithm, state, key, arguments) -> dict[str, float]:
    """Seconds of ``ask`` and of one generation of ``advance`` (which donates the state it is given)."""
    held = {"state": jax.tree.map(jnp.copy, state)}

    def fresh() -> None:
        held["state"] = jax.tree.map(jnp.copy, state)

    generations = arguments.generations
    return {
        "policy gradient": median_seconds(lambda: ask(algorithm, state, key), arguments.repeats),
        "generation": median_seconds(
            lambda: advance(algorithm, held["state"], generations), arguments.repeats, fresh
        )
        / generations,
    }


def main() -> None:
    expose_cpu_cores()
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--preset", default="pointmaze-pga-occupancy")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--generations", type=int, default=3, help="generations per compiled loop call")
    arguments = parser.parse_args()
    raw = load_raw(arguments.preset) | {"output_dir": None}
    experiment = Experiment.model_validate(raw)
    env = experiment.env.build()
    seeds = len(jax.devices())
    assemblies = [Experiment.model_validate(raw | {"seed": seed}).build(env) for seed in range(seeds)]
    policy = jax.tree.map(lambda leaf: leaf[0], assemblies[0].state.archive.genotypes)
    structure = jax.tree.structure(
        FusedGradientMLP(1, 1, experiment.policy.hidden, experiment.policy.activation, key=jax.random.key(0))
    )
    check_gradients(
        policy,
        with_fused_policies(policy, structure),
        jax.random.normal(jax.random.key(1), (256, env.observation_size)),
    )

    def ask(algorithm, state, key):
        return algorithm.emitter.emitters[0].ask(state.emitter_state[0], state.archive, key=key)

    # One seed runs as `qdframe run` runs it, unbatched; several as one program vmapped over seeds.
    forms = {
        "one seed": (assemblies[:1], eqx.filter_jit(ask), run_compiled),
        f"{seeds} seeds, one per device": (assemblies, eqx.filter_jit(eqx.filter_vmap(ask)), run_vmapped),
    }
    print(
        f"{arguments.preset}: batch {experiment.batch_size}, policies {experiment.policy.hidden}; "
        f"median of {arguments.repeats} after compilation"
    )
    print(f"{'':<46}{'autodiff':>10}{'fused':>10}{'speed-up':>10}")
    for label, (group, ask_compiled, advance) in forms.items():
        if label != "one seed" and seeds == 1:
            continue
        timings = {}
        for form in ("autodiff", "fused"):
            if len(group) == 1:
                algorithm, state, key = group[0].algorithm, group[0].state, jax.random.key(2)
            else:
                algorithm = shard_seeds(stack_trees([a.algorithm for a in group]), len(group))
                state = shard_seeds(stack_trees([a.state for a in group]), len(group))
                key = jax.random.split(jax.random.key(2), len(group))
            if form == "fused":
                state = with_fused_policies(state, structure)
            timings[form] = seconds(ask_compiled, advance, algorithm, state, key, arguments)
        for phase in ("policy gradient", "generation"):
            plain, fused = timings["autodiff"][phase], timings["fused"][phase]
            print(f"{label + ': ' + phase + ' (s)':<46}{plain:10.3f}{fused:10.3f}{plain / fused:9.2f}x")


if __name__ == "__main__":
    main()
