"""AURORA's descriptor: features, the networks, the training schedule and what a training changes."""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from qdframe.descriptors import AutoencoderConfig, AutoencoderState, LSTMAutoencoder, MLPAutoencoder
from qdframe.envs.point_maze import PointMazeConfig

from helpers import cvt_archive, make_evaluation, make_rollout, prefix_mask

ENV = PointMazeConfig(episode_length=30).build()
SMALL = {"epochs": 3, "late_epochs": 1, "late_after": 20, "steps_per_epoch": 4, "batch_size": 8}


def build(**options):
    return AutoencoderConfig(**(SMALL | options)).build(ENV, key=jax.random.key(0))


def counting_rollout(lengths, *, time=30, obs=2, repeats=1):
    """Observation ``t`` of rollout ``b`` is ``[100 b + t, -(100 b + t)]``; positions are 10x that."""
    batch = len(lengths)
    values = 100.0 * np.arange(batch)[:, None] + np.arange(time)[None, :]
    observations = np.stack([values, -values], axis=-1)[..., :obs]
    return make_rollout(
        observations,
        np.zeros((batch, time, 2)),
        prefix_mask(lengths, time),
        positions=10.0 * np.stack([values, -values], axis=-1),
        repeats=repeats,
    )


def test_features_keep_every_nth_step_and_hold_the_last_valid_one():
    descriptor = build(every=10)
    rollout = counting_rollout([30, 15])
    features = np.asarray(descriptor.features(rollout)["observations"])
    assert features.shape == (2, 3, 2)
    np.testing.assert_array_equal(features[0, :, 0], [0, 10, 20])
    np.testing.assert_array_equal(features[1, :, 0], [100, 110, 114])  # step 20 is past the end: step 14


def test_features_slice_observations_add_the_position_and_average_repeats():
    rollout = counting_rollout([30, 30, 30, 30], repeats=2)
    both = np.asarray(build(every=15, inputs="observations-and-position").features(rollout)["observations"])
    assert both.shape == (2, 2, 4)
    np.testing.assert_allclose(both[1, 1], [265.0, -265.0, 2650.0, -2650.0])  # rollouts 2 and 3, step 15
    first = np.asarray(build(every=15, observation_dims=1).features(rollout)["observations"])
    np.testing.assert_allclose(first[:, :, 0], both[:, :, 0])
    assert first.shape == (2, 2, 1)
    position = np.asarray(build(every=15, inputs="position").features(rollout)["observations"])
    np.testing.assert_allclose(position, both[:, :, 2:])


def test_trainings_fall_at_ten_times_the_triangular_numbers():
    descriptor = build()
    due = [g for g in range(0, 400) if bool(descriptor.due(jnp.asarray(g)))]
    assert due == [10, 30, 60, 100, 150, 210, 280, 360]
    assert [g for g in range(0, 40) if bool(build(base=2).due(jnp.asarray(g)))] == [2, 6, 12, 20, 30]


def test_the_lstm_decoder_advances_its_state_every_step():
    """QDax 0.5.0's decoder keeps the encoder's state at every step; this one must not."""
    for teacher_forcing in (True, False):
        network = LSTMAutoencoder(3, 4, teacher_forcing=teacher_forcing, key=jax.random.key(1))
        sequence = jax.random.normal(jax.random.key(2), (6, 3))
        state = (jnp.zeros(4), jnp.zeros(4))
        for x in sequence:
            state = network.encoder(x, state)
        np.testing.assert_allclose(network.encode(sequence), state[1], rtol=1e-6)
        expected, previous = [], jnp.zeros(3)
        for t in range(6):
            state = network.decoder(sequence[t - 1] if teacher_forcing and t else previous, state)
            previous = network.readout(state[0])
            expected.append(previous)
        np.testing.assert_allclose(network.reconstruct(sequence), jnp.stack(expected), rtol=1e-5, atol=1e-6)


def test_mlp_autoencoder_codes_and_reconstructs_the_whole_sequence():
    network = MLPAutoencoder(6, 3, 4, hidden=16, key=jax.random.key(1))
    sequence = jax.random.normal(jax.random.key(2), (6, 3))
    assert network.encode(sequence).shape == (4,)
    assert network.reconstruct(sequence).shape == (6, 3)


@pytest.mark.parametrize("network", ["lstm", "mlp"])
def test_the_first_training_lowers_the_reconstruction_loss(network):
    descriptor = build(network=network, epochs=30, steps_per_epoch=8, learning_rate=3e-3)
    rollout = counting_rollout(list(range(5, 30)) + [30] * 7)
    features = descriptor.features(rollout)
    state = eqx.filter_jit(descriptor.init)(features, key=jax.random.key(3))
    untrained = eqx.tree_at(lambda s: s.network, state, eqx.filter(descriptor.initial, eqx.is_array))
    data = descriptor._normalised(state, features["observations"])
    before = float(descriptor._network(untrained.network).loss(data))
    after = float(descriptor._network(state.network).loss(data))
    assert after < 0.7 * before, (before, after)
    np.testing.assert_allclose(float(state.loss), after, rtol=0.3)
    assert descriptor.describe(state, features).shape == (32, 5)


CORNERS = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0], [1.0, 1.0]], np.float32)


def archive_with(descriptor, features, filled):
    """A CVT archive whose niche ``i`` holds row ``i`` of ``features`` where ``filled`` (geometry unused)."""
    example = jax.tree.map(lambda leaf: jax.ShapeDtypeStruct(leaf.shape[1:], leaf.dtype), features)
    archive = cvt_archive(jnp.asarray(CORNERS), {"w": jnp.zeros(1)}, example)
    rows = np.flatnonzero(filled)
    taken = jax.tree.map(lambda leaf: leaf[rows], features)
    return eqx.filter_jit(archive.add)(
        {"w": jnp.zeros((rows.size, 1))}, jnp.zeros(rows.size), jnp.asarray(CORNERS[rows]), taken
    )[0]


def test_an_update_trains_only_when_due_on_the_stored_elites_only():
    descriptor = build()
    rollout = counting_rollout([30, 30, 30, 30])
    features = eqx.filter_jit(descriptor.features)(rollout)
    state = eqx.filter_jit(descriptor.init)(features, key=jax.random.key(1))
    archive = archive_with(descriptor, features, [True, False, True, False])
    evaluation = make_evaluation({}, rollout)
    update = eqx.filter_jit(descriptor.update)
    same, changed = update(state, archive, evaluation, generation=jnp.asarray(11), key=jax.random.key(2))
    assert not bool(changed)
    for a, b in zip(jax.tree.leaves(same), jax.tree.leaves(state), strict=True):
        np.testing.assert_array_equal(a, b)
    trained, changed = update(state, archive, evaluation, generation=jnp.asarray(10), key=jax.random.key(2))
    assert bool(changed)
    stored = np.asarray(features["observations"])[[0, 2]]
    np.testing.assert_allclose(trained.mean, stored.mean(axis=(0, 1)), rtol=1e-5)
    np.testing.assert_allclose(trained.std, stored.std(axis=(0, 1)), rtol=1e-5)
    assert not np.allclose(jax.tree.leaves(trained.network)[0], jax.tree.leaves(state.network)[0])


@pytest.mark.slow
def test_restart_and_keep_opt_state_choose_where_a_training_starts():
    rollout = counting_rollout([30, 30, 30, 30])
    archive_features = build().features(rollout)
    evaluation = make_evaluation({}, rollout)
    results = {}
    for restart in (False, True):
        descriptor = build(restart=restart, keep_opt_state=not restart)
        state = descriptor.init(archive_features, key=jax.random.key(1))
        archive = archive_with(descriptor, archive_features, [True] * 4)
        trained, _ = descriptor.update(
            state, archive, evaluation, generation=jnp.asarray(10), key=jax.random.key(2)
        )
        fresh = descriptor.init(archive_features, key=jax.random.key(2))
        results[restart] = (trained, fresh, state)
    trained, fresh, _ = results[True]
    # From the initial weights with fresh moments, a training is the first training again.
    np.testing.assert_allclose(
        jax.tree.leaves(trained.network)[0], jax.tree.leaves(fresh.network)[0], rtol=1e-5
    )
    trained, fresh, state = results[False]
    assert int(trained.opt_state[0].count) == 2 * int(state.opt_state[0].count)


def test_a_vmapped_update_branches_on_an_unbatched_generation():
    """Seeds side by side share the generation, so the training stays a branch, not a select."""
    descriptor = build()
    rollout = counting_rollout([30, 30, 30, 30])
    features = descriptor.features(rollout)
    state = descriptor.init(features, key=jax.random.key(1))
    archive = archive_with(descriptor, features, [True] * 4)
    evaluation = make_evaluation({}, rollout)
    stack = lambda tree: jax.tree.map(lambda leaf: jnp.stack([leaf, leaf]), tree)  # noqa: E731
    keys = jax.random.split(jax.random.key(2))

    def primitives(generation_axis):
        def one(s, a, k, g):
            return descriptor.update(s, a, evaluation, generation=g, key=k)

        g = jnp.asarray(10) if generation_axis is None else jnp.asarray([10, 10])
        jaxpr = jax.make_jaxpr(jax.vmap(one, in_axes=(0, 0, 0, generation_axis)))(
            stack(state), stack(archive), keys, g
        )
        return {eqn.primitive.name for eqn in jaxpr.jaxpr.eqns}

    assert "cond" in primitives(None)
    assert "cond" not in primitives(0)  # the check can fail: a batched generation turns it into a select


def test_a_state_is_only_arrays_so_it_scans_and_saves():
    descriptor = build(network="mlp")
    state = descriptor.init(descriptor.features(counting_rollout([30, 30])), key=jax.random.key(1))
    assert isinstance(state, AutoencoderState)
    assert all(isinstance(leaf, jax.Array) for leaf in jax.tree.leaves(state))


def test_inputs_that_need_a_position_are_refused_for_a_task_without_one():
    class NoPosition:
        """Point-Maze without its recorded position."""

        rollout_extras = ()

        def __getattr__(self, name):
            return getattr(ENV, name)

    with pytest.raises(ValueError, match="position"):
        AutoencoderConfig(inputs="position").build(NoPosition(), key=jax.random.key(0))
