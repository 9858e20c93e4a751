"""AURORA's learned descriptor: the code of an autoencoder trained on the archive's elites."""

from __future__ import annotations

from typing import ClassVar, Literal

import equinox as eqx
import jax
import jax.numpy as jnp
import optax
from jaxtyping import Array, Bool, Float, Int, PyTree
from pydantic import Field, NonNegativeInt, PositiveFloat, PositiveInt

from ..core.config import DescriptorConfig
from ..core.protocols import Archive, Env
from ..core.spaces import Unbounded
from ..core.types import Descriptors, Evaluation, Key, Keys, Rollout
from ..nn.optimise import adam, descend
from ._autoencoders import AbstractAutoencoder, LSTMAutoencoder, MLPAutoencoder

Inputs = Literal["observations", "observations-and-position", "position"]


class AutoencoderState(eqx.Module):
    """What the descriptor learns: the network's arrays, Adam's moments, normalisation, last loss.

    ``network`` holds only the arrays (``None`` elsewhere), so that the state is
    a pytree of arrays to scan, vmap and checkpoint; ``mean`` and ``std`` are
    the statistics of the data of the last training, per feature.
    """

    network: PyTree
    opt_state: optax.OptState
    mean: Float[Array, " feature"]
    std: Float[Array, " feature"]
    loss: Float[Array, ""]


class Autoencoder(eqx.Module):
    """Descriptors are an autoencoder's codes of each rollout's subsampled observations (AURORA).

    Features (kept per elite): the observations at steps ``0, every, 2 every,
    ...`` (the last valid one held after the episode ends), their first ``dims``
    coordinates and/or the position, averaged over repeats. Trainings, on the
    archive's elites, happen once on the initial population (`init`) and then
    at generations ``base x`` the triangular numbers (10, 30, 60, 100, ... for
    ``base = 10``); each runs ``epochs`` epochs (``late_epochs`` after
    generation ``late_after``) of ``steps_per_epoch`` Adam steps on
    ``batch_size`` elites drawn with replacement, on data normalised by its own
    mean and deviation. ``restart`` trains from the initial weights each time
    (as QDax's example passes its initial parameters to every training), and
    ``keep_opt_state`` carries the ``optimizer``'s moments over (QDax starts fresh ones).
    """

    initial: AbstractAutoencoder
    space: Unbounded
    every: int = eqx.field(static=True)
    dims: int = eqx.field(static=True)
    inputs: Inputs = eqx.field(static=True)
    base: int = eqx.field(static=True)
    epochs: int = eqx.field(static=True)
    late_epochs: int = eqx.field(static=True)
    late_after: int = eqx.field(static=True)
    steps_per_epoch: int = eqx.field(static=True)
    batch_size: int = eqx.field(static=True)
    optimizer: optax.GradientTransformation = eqx.field(static=True)
    restart: bool = eqx.field(static=True)
    keep_opt_state: bool = eqx.field(static=True)
    learned: ClassVar[bool] = True

    @property
    def size(self) -> int:
        """Number of latent coordinates."""
        return self.initial.latent

    def features(self, rollout: Rollout) -> dict[str, Float[Array, "policies sample feature"]]:
        """``{"observations": ...}``: the subsampled inputs of each policy's rollouts."""
        steps = jnp.arange(0, rollout.mask.shape[1], self.every)
        held = jnp.minimum(steps[None, :], rollout.lengths[:, None] - 1)[:, :, None]
        parts = []
        if self.inputs != "position":
            observations = jnp.take_along_axis(rollout.observations[:, :, : self.dims], held, axis=1)
            parts.append(observations)
        if self.inputs != "observations":
            parts.append(jnp.take_along_axis(rollout.extras["position"], held, axis=1))
        return {"observations": rollout.per_policy(jnp.concatenate(parts, axis=-1))}

    def _network(self, arrays: PyTree) -> AbstractAutoencoder:
        return eqx.combine(arrays, eqx.filter(self.initial, eqx.is_array, inverse=True))

    def _normalised(
        self, state: AutoencoderState, data: Float[Array, "rows sample feature"]
    ) -> Float[Array, "rows sample feature"]:
        mean, std = state.mean[None, None, :], state.std[None, None, :]
        return jnp.where(std > 0, (data - mean) / jnp.where(std > 0, std, 1.0), 0.0)

    def describe(self, state: AutoencoderState, features: dict[str, Array]) -> Descriptors:
        """The code of each row's normalised observations."""
        network = self._network(state.network)
        return jax.vmap(network.encode)(self._normalised(state, features["observations"]))

    def __call__(self, state: AutoencoderState, rollout: Rollout, *, keys: Keys) -> Descriptors:
        """The codes of the rollouts' features."""
        return self.describe(state, self.features(rollout))

    def init(self, features: dict[str, Array], *, key: Key) -> AutoencoderState:
        """The initial network trained on the initial population (``epochs`` epochs)."""
        data = features["observations"]
        network = eqx.filter(self.initial, eqx.is_array)
        empty = AutoencoderState(
            network=network,
            opt_state=self.optimizer.init(network),
            mean=jnp.zeros(data.shape[-1]),
            std=jnp.ones(data.shape[-1]),
            loss=jnp.full((), jnp.nan),
        )
        return self._train(empty, data, jnp.ones(data.shape[0], bool), jnp.asarray(self.epochs), key)

    def due(self, generation: Int[Array, ""]) -> Bool[Array, ""]:
        """Whether the descriptor trains after ``generation``: ``base`` times a triangular number."""
        n = generation // self.base
        root = jnp.round(jnp.sqrt((8 * n + 1).astype(jnp.float32))).astype(n.dtype)
        return (generation % self.base == 0) & (n > 0) & (root * root == 8 * n + 1)

    def update(
        self,
        state: AutoencoderState,
        archive: Archive,
        evaluation: Evaluation,
        *,
        generation: Int[Array, ""],
        key: Key,
    ) -> tuple[AutoencoderState, Bool[Array, ""]]:
        """Train on the archive's elites where the schedule says so; then the loop re-describes them."""
        due = self.due(generation)
        epochs = jnp.where(generation > self.late_after, self.late_epochs, self.epochs)
        data = archive.extras["observations"]
        trained = jax.lax.cond(
            due,
            lambda s: self._train(s, data, archive.filled, epochs, key),
            lambda s: s,
            state,
        )
        return trained, due

    def _train(
        self,
        state: AutoencoderState,
        data: Float[Array, "rows sample feature"],
        valid: Bool[Array, " rows"],
        epochs: Int[Array, ""],
        key: Key,
    ) -> AutoencoderState:
        """``epochs`` epochs on the ``valid`` rows of ``data``, normalised by their own statistics."""
        weight = valid.astype(data.dtype)
        count = jnp.maximum(jnp.sum(weight), 1.0) * data.shape[1]
        mean = jnp.einsum("r,rtf->f", weight, data) / count
        std = jnp.sqrt(jnp.einsum("r,rtf->f", weight, (data - mean[None, None, :]) ** 2) / count)
        state = eqx.tree_at(lambda s: (s.mean, s.std), state, (mean, std))
        normalised = self._normalised(state, data)
        network = eqx.filter(self.initial, eqx.is_array) if self.restart else state.network
        opt_state = state.opt_state if self.keep_opt_state else self.optimizer.init(network)
        static = eqx.filter(self.initial, eqx.is_array, inverse=True)
        draw = jnp.where(jnp.any(valid), weight, 1.0)

        def step(carry, rows):
            network, opt_state = carry
            loss, grads = eqx.filter_value_and_grad(lambda n: eqx.combine(n, static).loss(normalised[rows]))(
                network
            )
            return descend(self.optimizer, grads, opt_state, network), loss

        def epoch(carry, inputs):
            index, epoch_key = inputs

            def run(carry):
                network, opt_state, _ = carry
                rows = jax.random.choice(
                    epoch_key, data.shape[0], (self.steps_per_epoch, self.batch_size), p=draw / jnp.sum(draw)
                )
                (network, opt_state), losses = jax.lax.scan(step, (network, opt_state), rows)
                return network, opt_state, jnp.mean(losses)

            return jax.lax.cond(index < epochs, run, lambda c: c, carry), None

        most = max(self.epochs, self.late_epochs)
        start = (network, opt_state, state.loss)
        (network, opt_state, loss), _ = jax.lax.scan(
            epoch, start, (jnp.arange(most), jax.random.split(key, most))
        )
        return AutoencoderState(network=network, opt_state=opt_state, mean=mean, std=std, loss=loss)


class AutoencoderConfig(DescriptorConfig):
    """AURORA's descriptor (`Autoencoder`); defaults are the paper's and QDax's."""

    name: Literal["autoencoder"] = "autoencoder"
    network: Literal["lstm", "mlp"] = Field(
        default="lstm", description="QDax's LSTM sequence autoencoder, or a cheaper MLP on the flat sequence"
    )
    latent: PositiveInt = Field(default=5, description="descriptor coordinates (the paper's 5)")
    every: PositiveInt = Field(default=10, description="keep every n-th step (the sampling frequency)")
    inputs: Inputs = Field(
        default="observations",
        description="what is encoded: the first observation_dims coordinates, the position, or both",
    )
    observation_dims: PositiveInt = Field(default=25, description="leading observation coordinates kept")
    teacher_forcing: bool = Field(
        default=True, description="the LSTM decoder reads the previous true observation (QDax's example)"
    )
    hidden: PositiveInt = Field(default=64, description="hidden width of the MLP autoencoder")
    learning_rate: PositiveFloat = 1e-4
    batch_size: PositiveInt = 128
    steps_per_epoch: PositiveInt = Field(
        default=8, description="Adam steps per epoch (QDax: archive capacity // batch size)"
    )
    epochs: PositiveInt = 100
    late_epochs: PositiveInt = Field(default=25, description="epochs per training after late_after")
    late_after: NonNegativeInt = Field(
        default=500, description="generation after which trainings are shorter (QDax: 100 rounds of 5)"
    )
    base: PositiveInt = Field(default=10, description="trainings at base x 1, 3, 6, 10, ... generations")
    restart: bool = Field(default=False, description="train from the initial weights every time")
    keep_opt_state: bool = Field(default=False, description="carry Adam's moments from one training on")

    @property
    def needs(self) -> tuple[str, ...]:
        """The per-step position, where it is encoded."""
        return () if self.inputs == "observations" else ("position",)

    def build(self, env: Env, *, key: Key) -> Autoencoder:
        """An untrained autoencoder sized for ``env``'s subsampled observations."""
        dims = min(self.observation_dims, env.observation_size)
        if self.inputs != "observations" and "position" not in env.rollout_extras:
            raise ValueError(f"inputs {self.inputs!r} needs the task's 'position' extra, which it lacks")
        position = len(env.facts.position_bounds[0]) if env.facts.position_bounds else 0
        features = {
            "observations": dims,
            "position": position,
            "observations-and-position": dims + position,
        }[self.inputs]
        time = -(-env.episode_length // self.every)
        if self.network == "lstm":
            initial: AbstractAutoencoder = LSTMAutoencoder(
                features, self.latent, teacher_forcing=self.teacher_forcing, key=key
            )
        else:
            initial = MLPAutoencoder(time, features, self.latent, hidden=self.hidden, key=key)
        return Autoencoder(
            initial=initial,
            space=Unbounded(self.latent),
            every=self.every,
            dims=dims,
            inputs=self.inputs,
            base=self.base,
            epochs=self.epochs,
            late_epochs=self.late_epochs,
            late_after=self.late_after,
            steps_per_epoch=self.steps_per_epoch,
            batch_size=self.batch_size,
            optimizer=adam(self.learning_rate),
            restart=self.restart,
            keep_opt_state=self.keep_opt_state,
        )
