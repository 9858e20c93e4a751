"""DCRL-MAP-Elites: a descriptor-conditioned TD3 critic and actor (Faldor et al., 2023), as QDax 0.5.0's.

The critic ``Q(s, a | d)`` and the greedy actor ``pi(s | d)`` read a target
descriptor ``d`` (normalised to [-1, 1] by ``descriptor_bounds``) beside the
observation; a transition that aimed at ``d'`` and reached ``d`` is rewarded
``exp(-|d - d'| / lengthscale) r``. Each generation gives ``pg_batch``
policy-gradient offspring (elites climbing ``Q1(s, pi(s) | d')`` at their own
descriptor) and ``ai_batch`` actor-injected ones (the actor with an elite's
descriptor folded into its first layer's bias). The conditioning is `TD3`'s own
training on conditioned observations ``[s, d']``, so its critic step, greedy
actor step and policy-gradient climb run unchanged. ``docs/dcrl.md`` has the
options; ``docs/differences.md`` where this differs from QDax, and why.
"""

from __future__ import annotations

from typing import Literal

import equinox as eqx
import jax
import jax.numpy as jnp
from jaxtyping import Array, Float, PyTree
from pydantic import Field, PositiveFloat, field_validator, model_validator

from ..core.config import EmitterConfig
from ..core.protocols import Archive, Env
from ..core.spaces import AbstractSpace
from ..core.types import Evaluation, Genotypes, Key
from ..nn.layers import linear
from ..nn.replay import Transitions
from .iso_line import IsoLineConfig
from .mixture import Mixture
from .td3 import CRITIC_INIT, TD3, TD3Config, TD3State, TwinCritic


def similarity(
    reached: Float[Array, "n descriptor"], target: Float[Array, "n descriptor"], lengthscale: float
) -> Float[Array, " n"]:
    """``exp(-|reached - target| / lengthscale)``: 1 where a policy reached its target descriptor."""
    return jnp.exp(-jnp.linalg.norm(reached - target, axis=-1) / lengthscale)


def linears(tree: PyTree) -> list[eqx.nn.Linear]:
    """The `eqx.nn.Linear` layers of ``tree``, in pytree order."""
    nodes = jax.tree.leaves(tree, is_leaf=lambda node: isinstance(node, eqx.nn.Linear))
    return [node for node in nodes if isinstance(node, eqx.nn.Linear)]


def input_layer(policy: PyTree, observation_size: int) -> int:
    """Which of ``policy``'s linear layers reads the observation; refused unless exactly one does."""
    layers = linears(policy)
    if not layers or layers[0].in_features != observation_size or not layers[0].use_bias:
        raise ValueError(
            f"policy: dcrl-me folds a descriptor into the bias of the policy's first layer, so it needs "
            f"a policy whose first linear layer reads the {observation_size} observation coordinates and "
            f"has a bias (an mlp); {type(policy).__name__} has no such layer"
        )
    return 0


class DCRLState(eqx.Module):
    """What the emitter learns (``learner``: TD3's state over conditioned observations) and its next batch.

    ``parents`` are the elites the next policy-gradient offspring start from;
    ``targets`` the raw descriptors the next batch aims at (the parents' own, then
    the actor injection's).
    """

    learner: TD3State
    parents: Genotypes
    targets: Float[Array, "batch descriptor"]


class DCRL(eqx.Module):
    """Descriptor-conditioned policy gradient and actor injection: ``pg_batch + ai_batch`` offspring.

    ``learner`` is a `TD3` over the observation and the normalised target descriptor
    (``observation_size + descriptor size`` inputs); its critic and greedy actor
    are the conditioned ones. ``lower`` and ``upper`` bound the descriptor (each
    coordinate is mapped to [-1, 1] as QDax's ``_normalize_desc`` does).
    Told about a larger batch (the whole `Mixture`'s), it takes its own offspring to
    be the first ``batch_size`` candidates; the others aimed at what they reached.
    """

    learner: TD3
    lower: Float[Array, " descriptor"]
    upper: Float[Array, " descriptor"]
    pg_batch: int = eqx.field(static=True)
    ai_batch: int = eqx.field(static=True)
    observation_size: int = eqx.field(static=True)
    lengthscale: float = eqx.field(static=True)
    reward_offset: float = eqx.field(static=True)
    clip_rewards: bool = eqx.field(static=True)

    @property
    def batch_size(self) -> int:
        """Policy-gradient offspring and actor-injected ones."""
        return self.pg_batch + self.ai_batch

    @property
    def descriptor_size(self) -> int:
        """Coordinates of the descriptor the networks are conditioned on."""
        return self.lower.shape[0]

    def normalise(self, descriptors: Float[Array, "n descriptor"]) -> Float[Array, "n descriptor"]:
        """Descriptors mapped from ``[lower, upper]`` to [-1, 1]."""
        return 2.0 * (descriptors - self.lower[None, :]) / (self.upper - self.lower)[None, :] - 1.0

    def init(self, archive: Archive, evaluation: Evaluation, *, key: Key) -> DCRLState:
        """Fresh conditioned critic and actor, the initial population's transitions, the first batch's plan.

        The initial population aimed at nothing: each transition is conditioned on
        the descriptor its episode reached (as in QDax's ``init``). Nothing trains yet.
        """
        if evaluation.descriptors.shape[1] != self.descriptor_size:
            raise ValueError(
                f"descriptor_bounds: dcrl-me conditions on the archive's descriptor, which has "
                f"{evaluation.descriptors.shape[1]} coordinates, but its bounds have {self.descriptor_size}; "
                "give descriptor_bounds for this descriptor, or none for the box of its space"
            )
        template = jax.tree.map(lambda leaf: leaf[0], evaluation.genotypes)
        input_layer(template, self.observation_size)
        critic_key, actor_key, plan_key = jax.random.split(key, 3)
        actor = self.conditioned_actor(template, key=actor_key)
        state = self.learner.fresh_state(actor, critic_key=critic_key)
        state = self.store(state, evaluation, evaluation.descriptors)
        parents, targets = self.plan(archive, key=plan_key)
        return DCRLState(learner=state, parents=parents, targets=targets)

    def conditioned_actor(self, template: PyTree, *, key: Key) -> PyTree:
        """A freshly drawn network of ``template``'s shape whose first layer also reads the descriptor.

        Every linear layer is drawn with the critic's initialisation; the first one's
        fan-in is the observation and the descriptor together (QDax's ``MLPDC``).
        """
        layers = linears(template)
        keys = jax.random.split(key, len(layers))
        joint = self.observation_size + self.descriptor_size
        fresh = [
            linear(
                joint if i == 0 else layer.in_features,
                layer.out_features,
                init=CRITIC_INIT,
                use_bias=layer.use_bias,
                key=k,
            )
            for i, (layer, k) in enumerate(zip(layers, keys, strict=True))
        ]
        return eqx.tree_at(linears, template, fresh)

    def plan(self, archive: Archive, *, key: Key) -> tuple[Genotypes, Float[Array, "batch descriptor"]]:
        """The next batch: ``pg_batch`` parents, and the descriptors it aims at (parents', then drawn).

        Two independent uniform draws among the filled niches, as QDax's two ``select`` calls.
        """
        parents_key, injected_key = jax.random.split(key)
        parents = archive.sample(self.pg_batch, key=parents_key)
        injected = archive.sample(self.ai_batch, key=injected_key)
        return parents.genotypes, jnp.concatenate([parents.descriptors, injected.descriptors])

    def store(
        self, state: TD3State, evaluation: Evaluation, targets: Float[Array, "batch descriptor"]
    ) -> TD3State:
        """The valid transitions of ``evaluation``, conditioned on ``targets`` and reweighted, in the buffer.

        Candidate ``i`` aimed at ``targets[i]``; its steps are stored as ``[s, d']``,
        ``[s', d']`` with reward ``similarity(d, d') * shaped(r) * reward_scale``
        (``d`` its descriptor; ``shaped``: ``reward_offset`` added, clipped at 0 with
        ``clip_rewards``).
        """
        rollout = evaluation.trace
        repeats = rollout.repeats
        reached = self.normalise(evaluation.descriptors)
        aimed = self.normalise(targets)
        weight = similarity(reached, aimed, self.lengthscale)
        finite = jnp.all(jnp.isfinite(reached), axis=1) & jnp.all(jnp.isfinite(aimed), axis=1)
        transitions, valid = Transitions.from_rollout(rollout)
        time = rollout.observations.shape[1]

        def per_step(values: Array) -> Array:
            """A candidate's value on each of its rollouts' steps (candidate-major, as the transitions)."""
            return jnp.repeat(values, repeats * time, axis=0)

        conditioning = per_step(aimed)
        rewards = transitions.rewards + self.reward_offset
        rewards = jnp.maximum(rewards, 0.0) if self.clip_rewards else rewards
        transitions = Transitions(
            observations=jnp.concatenate([transitions.observations, conditioning], axis=1),
            actions=transitions.actions,
            rewards=per_step(weight) * rewards * self.learner.reward_scale,
            next_observations=jnp.concatenate([transitions.next_observations, conditioning], axis=1),
            terminals=transitions.terminals,
            truncations=transitions.truncations,
        )
        return eqx.tree_at(lambda s: s.buffer, state, state.buffer.add(transitions, valid & per_step(finite)))

    def tell(self, state: DCRLState, archive: Archive, evaluation: Evaluation, *, key: Key) -> DCRLState:
        """Store the batch's transitions (own offspring aimed at their targets), train, plan the next."""
        told = evaluation.fitness.shape[0]
        if told < self.batch_size:
            raise ValueError(f"dcrl-me proposed {self.batch_size} offspring but was told about {told}")
        targets = jnp.concatenate([state.targets, evaluation.descriptors[self.batch_size :]], axis=0)
        train_key, plan_key = jax.random.split(key)
        learner = self.learner.train(self.store(state.learner, evaluation, targets), train_key)
        parents, targets = self.plan(archive, key=plan_key)
        return DCRLState(learner=learner, parents=parents, targets=targets)

    def ask(self, state: DCRLState, archive: Archive, *, key: Key) -> Genotypes:
        """The planned parents improved towards their own descriptors, then the actor injected at targets."""
        aims = self.normalise(state.targets)
        steps = self.learner.pg_training_steps
        keys = jax.random.split(key, steps)
        batch = self.learner.transitions_batch
        observations = jax.vmap(lambda k: state.learner.buffer.sample(batch, key=k).observations)(keys)
        improved = self.improve(state.learner.critic, state.parents, observations, aims[: self.pg_batch])
        template = jax.tree.map(lambda leaf: leaf[0], archive.genotypes)
        injected = jax.vmap(lambda aim: self.inject(state.learner.actor, template, aim))(
            aims[self.pg_batch :]
        )
        return jax.tree.map(lambda *parts: jnp.concatenate(parts, axis=0), improved, injected)

    def improve(
        self,
        critic: TwinCritic,
        parents: Genotypes,
        conditioned: Float[Array, "steps n conditioned"],
        aims: Float[Array, "pg descriptor"],
    ) -> Genotypes:
        """Each parent after one Adam step up ``Q1(s, pi(s) | aim)`` per row of ``conditioned``.

        ``conditioned`` are buffer samples ``[s, d]``; the parents act on ``s`` and the
        critic sees ``[s, aim]``. Its first layer is split: the observation's share
        is computed once per step for all parents, the aim's once per parent.
        """
        q = critic.first
        observations = conditioned[..., : self.observation_size]
        zeros = jnp.zeros((*observations.shape[:2], self.descriptor_size))
        shared = jax.vmap(jax.vmap(q.features))(jnp.concatenate([observations, zeros], axis=-1))
        aim_weight = q.state_layer.weight[:, self.observation_size :]

        def climb(policy: PyTree, aim: Float[Array, " descriptor"]) -> PyTree:
            return self.learner.climb(q, policy, observations, shared + (aim_weight @ aim)[None, None, :])

        return jax.vmap(climb)(parents, aims)

    def inject(self, actor: PyTree, template: PyTree, aim: Float[Array, " descriptor"]) -> PyTree:
        """The conditioned ``actor`` with ``aim`` folded into its first layer, in ``template``'s shape."""
        layers = linears(actor)
        first = layers[0]
        weight = first.weight[:, : self.observation_size]
        bias = first.bias + first.weight[:, self.observation_size :] @ aim
        folded = [weight, bias] + [leaf for layer in layers[1:] for leaf in (layer.weight, layer.bias)]

        def slots(policy: PyTree) -> list:
            return [leaf for layer in linears(policy) for leaf in (layer.weight, layer.bias)]

        return eqx.tree_at(slots, template, folded)


DCRL_TD3 = {
    "critic_hidden": (256, 256),
    "transitions_batch": 100,
    "critic_training_steps": 3000,
    "pg_training_steps": 150,
}
"""Where QDax 0.5.0's ``DCRLMEConfig`` departs from the paper's TD3 (table 4, `TD3Config`'s defaults)."""


class DCRLMEConfig(EmitterConfig):
    """DCRL-MAP-Elites: a `Mixture` of the descriptor-conditioned emitter and the iso-line GA.

    Of a batch of ``B``, ``int(proportion_pg * B)`` offspring are policy-gradient ones,
    ``int(proportion_ai * B)`` actor-injected and the rest the GA's (QDax's defaults:
    64, 64 and 128 of 256). ``td3`` holds the learning options, `TD3Config`'s, at QDax
    0.5.0's ``DCRLMEConfig`` defaults (`DCRL_TD3` where they differ from the paper's
    TD3): ``transitions_batch`` is QDax's ``batch_size``, ``greedy_learning_rate`` its
    ``actor_learning_rate``.
    """

    name: Literal["dcrl-me"] = "dcrl-me"
    proportion_pg: float = Field(default=0.25, gt=0.0, lt=1.0)
    proportion_ai: float = Field(default=0.25, gt=0.0, lt=1.0)
    lengthscale: PositiveFloat = 0.1
    descriptor_bounds: tuple[tuple[float, ...], tuple[float, ...]] | None = Field(
        default=None,
        description="(lower, upper) of the descriptor the networks are conditioned on; None: the "
        "smallest box holding the descriptor's space",
    )
    reward_offset: float = Field(
        default=0.0, description="added to every reward the critic learns (QDax: 2.3431 on Point-Maze)"
    )
    clip_rewards: bool = Field(default=True, description="offset rewards below 0 count as 0, as in QDax")
    td3: TD3Config = Field(default_factory=lambda: TD3Config(**DCRL_TD3))
    iso_line: IsoLineConfig = Field(default_factory=lambda: IsoLineConfig(iso_sigma=0.005, line_sigma=0.05))

    @field_validator("td3", mode="before")
    @classmethod
    def _over_dcrl_defaults(cls, td3: object) -> object:
        """A ``td3`` section changes QDax's DCRL defaults, not the paper's TD3 ones it would start from."""
        return DCRL_TD3 | td3 if isinstance(td3, dict) else td3

    @model_validator(mode="after")
    def _shares_and_bounds(self) -> DCRLMEConfig:
        if self.proportion_pg + self.proportion_ai >= 1.0:
            raise ValueError(
                f"proportion_pg + proportion_ai must leave the GA a share, got "
                f"{self.proportion_pg} + {self.proportion_ai}"
            )
        if self.descriptor_bounds is not None:
            lower, upper = self.descriptor_bounds
            if (
                len(lower) != len(upper)
                or not lower
                or any(lo >= hi for lo, hi in zip(lower, upper, strict=True))
            ):
                raise ValueError(
                    f"descriptor_bounds: need lower < upper, coordinate by coordinate, got {lower}, {upper}"
                )
        return self

    def shares(self, batch_size: int) -> tuple[int, int, int]:
        """Policy-gradient, actor-injected and GA offspring of a batch of ``batch_size``."""
        pg, ai = int(self.proportion_pg * batch_size), int(self.proportion_ai * batch_size)
        ga = batch_size - pg - ai
        if pg < 1 or ai < 1 or ga < 1:
            raise ValueError(
                f"proportion_pg, proportion_ai: a batch of {batch_size} gives {pg} policy-gradient, {ai} "
                f"actor-injected and {ga} GA offspring; each needs at least 1"
            )
        return pg, ai, ga

    def build(self, env: Env, space: AbstractSpace, batch_size: int) -> Mixture:
        """The conditioned emitter for its shares of ``batch_size`` (told the whole batch), then the GA."""
        pg, ai, ga = self.shares(batch_size)
        dcrl = self.emitter(pg, ai, env.observation_size, env.action_size, self.bounds(space))
        return Mixture(emitters=(dcrl, self.iso_line.build(env, space, ga)), sees_all=(True, False))

    def bounds(self, space: AbstractSpace) -> tuple[tuple[float, ...], tuple[float, ...]]:
        """``descriptor_bounds``, or the smallest box holding the descriptor's ``space``."""
        if self.descriptor_bounds is not None:
            return self.descriptor_bounds
        try:
            lower, upper = space.bounding_box(descriptor="conditioning")
        except ValueError:
            raise ValueError(
                f"descriptor_bounds: the descriptor's {type(space).__name__} space has no box, so there is "
                "no default for the descriptor dcrl-me conditions on; give descriptor_bounds"
            ) from None
        return tuple(map(float, lower)), tuple(map(float, upper))

    def emitter(
        self,
        pg_batch: int,
        ai_batch: int,
        observation_size: int,
        action_size: int,
        bounds: tuple[tuple[float, ...], tuple[float, ...]],
    ) -> DCRL:
        """The conditioned emitter alone, for tasks of these sizes and a descriptor within ``bounds``."""
        lower, upper = (jnp.asarray(side, jnp.float32) for side in bounds)
        return DCRL(
            learner=self.td3.emitter(pg_batch, observation_size + lower.shape[0], action_size),
            lower=lower,
            upper=upper,
            pg_batch=pg_batch,
            ai_batch=ai_batch,
            observation_size=observation_size,
            lengthscale=self.lengthscale,
            reward_offset=self.reward_offset,
            clip_rewards=self.clip_rewards,
        )
