"""Autoencoders for AURORA: sequences of observations in, a few latent numbers out, and back.

The `autoencoder` descriptor trains one of these on the archive's elites and
uses its encoding as the behaviour descriptor. Both take one sequence
(``time feature``, already normalised) at a time; callers vmap over elites.
"""

from __future__ import annotations

import abc

import equinox as eqx
import jax
import jax.numpy as jnp
from jaxtyping import Array, Float, PRNGKeyArray


class AbstractAutoencoder(eqx.Module):
    """An encoder to ``latent`` numbers and a decoder back to the sequence."""

    latent: eqx.AbstractVar[int]

    @abc.abstractmethod
    def encode(self, sequence: Float[Array, "sample feature"]) -> Float[Array, " latent"]:
        """The sequence's code: its behaviour descriptor."""

    @abc.abstractmethod
    def reconstruct(self, sequence: Float[Array, "sample feature"]) -> Float[Array, "sample feature"]:
        """The sequence decoded from its code (what the training loss compares to the sequence)."""

    def loss(self, batch: Float[Array, "batch sample feature"]) -> Float[Array, ""]:
        """Mean squared reconstruction error over every step and feature of ``batch``."""
        return jnp.mean((jax.vmap(self.reconstruct)(batch) - batch) ** 2)


class LSTMAutoencoder(AbstractAutoencoder):
    """QDax's sequence autoencoder: an LSTM encoder whose final cell state is the code.

    The decoder is an LSTM started from the encoder's final state; at each step
    it reads the previous observation (``teacher_forcing``, as QDax's AURORA
    example) or its own previous output, and a linear readout of its hidden
    state reconstructs the observation. It differs from QDax 0.5.0 where that
    is wrong: the decoder's state advances from step to step (QDax's never
    leaves the encoder's), every step is reconstructed (QDax drops the last),
    and the first input is a zero observation rather than -1000.
    """

    encoder: eqx.nn.LSTMCell
    decoder: eqx.nn.LSTMCell
    readout: eqx.nn.Linear
    latent: int = eqx.field(static=True)
    teacher_forcing: bool = eqx.field(static=True)

    def __init__(self, features: int, latent: int, *, teacher_forcing: bool, key: PRNGKeyArray):
        encoder_key, decoder_key, readout_key = jax.random.split(key, 3)
        self.encoder = eqx.nn.LSTMCell(features, latent, key=encoder_key)
        self.decoder = eqx.nn.LSTMCell(features, latent, key=decoder_key)
        self.readout = eqx.nn.Linear(latent, features, key=readout_key)
        self.latent, self.teacher_forcing = latent, teacher_forcing

    def _final_state(
        self, sequence: Float[Array, "sample feature"]
    ) -> tuple[Float[Array, " latent"], Float[Array, " latent"]]:
        start = (jnp.zeros(self.latent), jnp.zeros(self.latent))
        final, _ = jax.lax.scan(lambda state, x: (self.encoder(x, state), None), start, sequence)
        return final

    def encode(self, sequence: Float[Array, "sample feature"]) -> Float[Array, " latent"]:
        """The encoder's final cell state (QDax's code)."""
        return self._final_state(sequence)[1]

    def reconstruct(self, sequence: Float[Array, "sample feature"]) -> Float[Array, "sample feature"]:
        """Decoded step by step from the encoder's final state."""
        start = jnp.zeros_like(sequence[0])
        previous = jnp.concatenate([start[None], sequence[:-1]])

        def step(carry, observed):
            state, output = carry
            state = self.decoder(observed if self.teacher_forcing else output, state)
            output = self.readout(state[0])
            return (state, output), output

        _, outputs = jax.lax.scan(step, (self._final_state(sequence), start), previous)
        return outputs


class MLPAutoencoder(AbstractAutoencoder):
    """The cheaper alternative: the flattened sequence through an MLP to the code and back."""

    encoder: eqx.nn.MLP
    decoder: eqx.nn.MLP
    latent: int = eqx.field(static=True)

    def __init__(self, time: int, features: int, latent: int, *, hidden: int, key: PRNGKeyArray):
        encoder_key, decoder_key = jax.random.split(key)
        self.encoder = eqx.nn.MLP(time * features, latent, hidden, 1, activation=jax.nn.tanh, key=encoder_key)
        self.decoder = eqx.nn.MLP(latent, time * features, hidden, 1, activation=jax.nn.tanh, key=decoder_key)
        self.latent = latent

    def encode(self, sequence: Float[Array, "sample feature"]) -> Float[Array, " latent"]:
        """The encoder's linear output."""
        return self.encoder(sequence.reshape(-1))

    def reconstruct(self, sequence: Float[Array, "sample feature"]) -> Float[Array, "sample feature"]:
        """The decoded code, reshaped to the sequence."""
        return self.decoder(self.encode(sequence)).reshape(sequence.shape)
