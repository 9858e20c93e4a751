"""Descriptors on hand-built rollouts, plus invariants under random rollouts (hypothesis)."""

import dataclasses
import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from pydantic import ValidationError

from qdframe.core.cvt import fitted_centroids, nearest_centroid
from qdframe.core.spaces import Box
from qdframe.descriptors.foot_contact import FootContact, FootContactConfig
from qdframe.descriptors.last_position import LastPosition
from qdframe.descriptors.occupancy import FittedOccupancy, Occupancy, OccupancyConfig
from qdframe.descriptors.random import RandomNiche
from qdframe.descriptors.snapshots import Snapshots, SnapshotsConfig
from qdframe.envs.point_maze import PointMaze, PointMazeConfig

from helpers import defaults, describe, make_rollout, occupancy, prefix_mask, primitive_names

KEY = jax.random.key(0)
POINT_MAZE = defaults(PointMazeConfig, "episode_length")
"""The options of a Point-Maze subclass made directly."""
UNBOUNDED = ((-math.inf, -math.inf), (math.inf, math.inf))
SQUASHES = ("all", "unbounded", "none")


def corner_bins() -> Occupancy:
    """Four bins in the (unbounded) state plane at the corners of [-0.5, 0.5]^2."""
    bins = jnp.array([[-0.5, -0.5], [0.5, -0.5], [-0.5, 0.5], [0.5, 0.5]])
    return occupancy(bins, UNBOUNDED, parts="state")


class HalfBounded(PointMaze):
    """Point-Maze declaring x bounded, y unbounded, actions in [-1, 1]: both branches of ``unbounded``."""

    @property
    def observation_bounds(self):
        return (-1.0, -math.inf), (1.0, math.inf)


def test_occupancy_counts_valid_steps_in_their_nearest_bin():
    observations = np.array([[[-2.0, -2.0], [2.0, -2.0], [2.0, -2.0], [2.0, 2.0], [-2.0, 2.0]]])
    mask = prefix_mask([4], 5)  # the last step is past done and must not count
    rollout = make_rollout(observations, np.zeros((1, 5, 2)), mask)
    histogram = describe(corner_bins(), rollout)
    np.testing.assert_allclose(histogram, [[0.25, 0.5, 0.0, 0.25]])


def test_occupancy_squashes_unbounded_coordinates_with_tanh_before_binning():
    # atanh(0.45) ~ 0.48: squashed it sits closer to 0.5 than to -0.5; unsquashed 3.0 also does.
    observations = np.array([[[0.48, 0.48], [-3.0, 3.0]]])
    rollout = make_rollout(observations, np.zeros((1, 2, 2)), np.ones((1, 2)))
    np.testing.assert_allclose(describe(corner_bins(), rollout), [[0.0, 0.0, 0.5, 0.5]])


class ThreeActions(PointMaze):
    @property
    def action_size(self) -> int:
        return 3

    @property
    def action_bounds(self):
        return (-1.0, -2.0, -math.inf), (1.0, 2.0, math.inf)


@pytest.mark.parametrize(("parts", "dim"), [("state", 2), ("action", 3), ("state-action", 5)])
def test_occupancy_parts_choose_the_binned_dimensions_and_their_bounds(parts, dim):
    config = OccupancyConfig(bins=8, samples=500, parts=parts)
    descriptor = config.build(ThreeActions(**POINT_MAZE), key=KEY)
    assert descriptor.bins.shape == (8, dim)
    assert descriptor.space.size == 8 and descriptor.size == 8
    np.testing.assert_array_equal(descriptor.space.bin_positions(descriptor="occupancy"), descriptor.bins)
    low = {"state": [-1, -1], "action": [-1, -2, -np.inf], "state-action": [-1, -1, -1, -2, -np.inf]}[parts]
    np.testing.assert_array_equal(descriptor.bounds[0], low)
    np.testing.assert_array_equal(descriptor.bounds[1], -np.asarray(low))


def test_occupancy_maps_bounded_coordinates_affinely_and_squashes_the_rest():
    # Bounded [-1, 1] and [0, 4], one-sided [0, inf) (squashed), unbounded.
    bounds = ((-1.0, 0.0, 0.0, -math.inf), (1.0, 4.0, math.inf, math.inf))
    # The third row lies past its bounded coordinates' bounds: onto the cube's faces.
    points = jnp.array([[0.5, 3.0, 2.0, -0.3], [-1.0, 0.0, 0.5, 5.0], [1.5, -2.0, 0.5, 5.0]])
    expected = {
        "unbounded": [
            [0.5, 0.5, np.tanh(2.0), np.tanh(-0.3)],
            [-1.0, -1.0, np.tanh(0.5), np.tanh(5.0)],
            [1.0, -1.0, np.tanh(0.5), np.tanh(5.0)],
        ],
        "all": np.tanh(np.asarray(points)),
        "none": points,
    }
    for squash in SQUASHES:
        descriptor = occupancy(jnp.zeros((3, 4)), bounds, parts="state", squash=squash)
        np.testing.assert_allclose(descriptor.to_cube(points), expected[squash], rtol=1e-6, err_msg=squash)


def corner_run(steps: int = 30):
    """A Point-Maze rollout that moves at full speed (+1, -1), into the arena's corner (1, -1)."""
    env = PointMazeConfig().build()
    action = jnp.array([1.0, -1.0])

    def step(state, _):
        return env.step(state, action), (state.obs, action)

    _, (observations, actions) = jax.lax.scan(step, env.reset(KEY), length=steps)
    return make_rollout(observations[None], actions[None], np.ones((1, steps)))


@pytest.mark.parametrize("squash", SQUASHES)
def test_point_maze_pairs_reach_the_outer_bins_unless_all_are_squashed(squash):
    # An inner and an outer bin towards the corner pair (1, -1, 1, -1): tanh keeps every
    # coordinate below tanh(1) = 0.76 < 0.8, nearer to the inner bin; the arena's and the
    # actions' bounds, mapped as they are, reach the outer one.
    corner = jnp.array([1.0, -1.0, 1.0, -1.0])
    built = OccupancyConfig(bins=2, samples=100, squash=squash).build(PointMazeConfig().build(), key=KEY)
    bounds = tuple(tuple(np.asarray(side).tolist()) for side in built.bounds)
    descriptor = occupancy(jnp.stack([0.6 * corner, corner]), bounds, squash=squash)
    rollout = corner_run()
    assert np.asarray(rollout.observations)[0, -1].tolist() == [1.0, -1.0]  # the corner was reached
    inner, outer = np.asarray(describe(descriptor, rollout))[0]
    if squash == "all":
        assert outer == 0.0
    else:
        assert outer > 0.5 and inner + outer == pytest.approx(1.0)


def test_occupancy_squash_defaults_to_the_papers_and_names_the_choices():
    assert OccupancyConfig().squash == "unbounded"
    with pytest.raises(ValidationError, match="squash") as error:
        OccupancyConfig(squash="some")
    assert all(f"'{choice}'" in str(error.value) for choice in SQUASHES)


def test_occupancy_search_option_reaches_the_bins_search_and_agrees_on_cpu():
    rollout = make_rollout(
        jax.random.uniform(jax.random.key(1), (4, 30, 2), minval=-1.0, maxval=1.0),
        jax.random.uniform(jax.random.key(2), (4, 30, 2), minval=-1.0, maxval=1.0),
        prefix_mask([30, 20, 10, 1], 30),
    )
    exact, approximate = (
        OccupancyConfig(bins=64, samples=500, search=search, recall_target=0.9).build(
            PointMazeConfig().build(), key=KEY
        )
        for search in ("exact", "approximate")
    )
    assert (approximate.search, approximate.recall_target) == ("approximate", 0.9)
    assert "approx_top_k" in primitive_names(approximate.bin_indices, rollout)
    assert "approx_top_k" not in primitive_names(exact.bin_indices, rollout)
    np.testing.assert_array_equal(approximate.bin_indices(rollout), exact.bin_indices(rollout))


@pytest.mark.parametrize("squash", SQUASHES)
def test_occupancy_bins_through_its_cell_index_where_pairs_stay_in_the_cube(squash):
    """An exact search in 4-D goes through a `CellIndex`, unless ``none`` lets pairs leave the cube."""
    rollout = make_rollout(
        jax.random.uniform(jax.random.key(1), (4, 30, 2), minval=-1.5, maxval=1.5),
        jax.random.uniform(jax.random.key(2), (4, 30, 2), minval=-1.5, maxval=1.5),
        prefix_mask([30, 20, 10, 1], 30),
    )
    config = OccupancyConfig(bins=64, samples=500, squash=squash)
    descriptor = config.build(PointMazeConfig().build(), key=KEY)
    assert (descriptor.cells is None) == (squash == "none")
    pairs = jnp.concatenate([rollout.observations, rollout.actions], axis=-1).reshape(-1, 4)
    brute = nearest_centroid(descriptor.to_cube(pairs), descriptor.bins).reshape(4, 30)
    np.testing.assert_array_equal(descriptor.bin_indices(rollout), brute)


def test_occupancy_build_checks_the_tasks_bounds():
    class TooFew(PointMaze):
        @property
        def action_bounds(self):
            return (-1.0,), (1.0,)

    class Empty(PointMaze):
        @property
        def observation_bounds(self):
            return (-1.0, 0.0), (1.0, 0.0)

    with pytest.raises(ValueError, match="3 and 3 bounds for 4 state-action coordinates"):
        OccupancyConfig(bins=8, samples=100).build(TooFew(**POINT_MAZE), key=KEY)
    with pytest.raises(ValueError, match="state bounds need low < high"):
        OccupancyConfig(bins=8, samples=100, parts="state").build(Empty(**POINT_MAZE), key=KEY)


def test_occupancy_pools_repeats_before_normalising():
    observations = np.array(
        [[[-2.0, -2.0], [-2.0, -2.0]], [[2.0, 2.0], [0.0, 0.0]]]
    )  # policy 0, repeats 0 and 1
    mask = np.array([[True, True], [True, False]])
    rollout = make_rollout(observations, np.zeros((2, 2, 2)), mask, repeats=2)
    histogram = describe(corner_bins(), rollout)
    # 2 valid steps in bin 0 and 1 in bin 3: pooled over 3 valid steps.
    np.testing.assert_allclose(histogram, [[2 / 3, 0.0, 0.0, 1 / 3]], rtol=1e-6)


def test_discounted_occupancy_weighs_step_t_by_gamma_to_the_t_over_the_valid_steps_of_all_repeats():
    observations = np.array([[[-2.0, -2.0], [2.0, 2.0], [2.0, 2.0]], [[2.0, 2.0], [-2.0, -2.0], [0.0, 0.0]]])
    mask = np.array([[True, True, True], [True, True, False]])  # policy 0, repeats 0 and 1
    rollout = make_rollout(observations, np.zeros((2, 3, 2)), mask, repeats=2)
    bins = corner_bins()
    discounted = occupancy(bins.bins, UNBOUNDED, parts="state", discount=0.5)
    # By hand: bin 0 gets 1 (repeat 0, t=0) + 0.5 (repeat 1, t=1); bin 3 gets 0.5 + 0.25 + 1.
    total = 1 + 0.5 + 0.5 + 0.25 + 1
    np.testing.assert_allclose(describe(discounted, rollout), [[1.5 / total, 0, 0, 1.75 / total]], rtol=1e-6)
    np.testing.assert_allclose(describe(bins, rollout), [[2 / 5, 0, 0, 3 / 5]], rtol=1e-6)  # undiscounted
    with pytest.raises(ValidationError, match="discount"):
        OccupancyConfig(discount=0.0)


@pytest.mark.parametrize("squash", SQUASHES)
@settings(max_examples=25, deadline=None)
@given(
    observations=arrays(np.float32, (3, 7, 2), elements=st.floats(-50, 50, width=32, allow_subnormal=False)),
    actions=arrays(np.float32, (3, 7, 2), elements=st.floats(-1, 1, width=32)),
    lengths=st.lists(st.integers(1, 7), min_size=3, max_size=3),
)
def test_occupancy_is_a_distribution_over_bins(squash, observations, actions, lengths):
    descriptor = OccupancyConfig(bins=16, samples=200, squash=squash).build(
        HalfBounded(**POINT_MAZE), key=KEY
    )
    rollout = make_rollout(observations, actions, prefix_mask(lengths, 7))
    histogram = np.asarray(describe(descriptor, rollout))
    assert histogram.shape == (3, 16)
    assert (histogram >= 0).all()
    np.testing.assert_allclose(histogram.sum(axis=1), 1.0, rtol=1e-5)
    # Every mass is a multiple of 1 / (valid steps).
    counts = histogram * np.asarray(lengths)[:, None]
    np.testing.assert_allclose(counts, np.round(counts), atol=1e-4)


def test_last_position_is_the_position_at_the_last_valid_step_clipped():
    positions = np.array([[[0.1, 0.2], [0.3, 0.4], [9.0, 9.0]], [[0.5, 0.5], [5.0, -5.0], [0.0, 0.0]]])
    mask = prefix_mask([2, 2], 3)
    rollout = make_rollout(np.zeros((2, 3, 2)), np.zeros((2, 3, 2)), mask, positions=positions)
    descriptor = LastPosition(space=Box(-jnp.ones(2), jnp.ones(2)))
    np.testing.assert_allclose(describe(descriptor, rollout), [[0.3, 0.4], [1.0, -1.0]])


def feet_rollout(feet, lengths, repeats=1):
    feet = np.asarray(feet, dtype=np.float32)
    batch, time = feet.shape[:2]
    rollout = make_rollout(np.zeros((batch, time, 2)), np.zeros((batch, time, 2)), prefix_mask(lengths, time))
    return dataclasses.replace(rollout, extras={"feet": jnp.asarray(feet)}, repeats=repeats)


def test_foot_contact_is_the_fraction_of_valid_steps_each_foot_touches():
    # Two feet, four steps; the second rollout's last two steps are invalid and must not count.
    feet = [[[1, 0], [1, 1], [0, 1], [0, 1]], [[1, 1], [0, 1], [1, 1], [1, 1]]]
    descriptor = FootContact(space=Box(jnp.zeros(2), jnp.ones(2)))
    np.testing.assert_allclose(describe(descriptor, feet_rollout(feet, [4, 2])), [[0.5, 0.75], [0.5, 1.0]])
    # Repeats pool their valid steps: (2 + 1) / (4 + 2) and (3 + 2) / 6.
    pooled = describe(descriptor, feet_rollout(feet, [4, 2], repeats=2))
    np.testing.assert_allclose(pooled, [[3 / 6, 5 / 6]], rtol=1e-6)


@settings(deadline=None, max_examples=30)
@given(
    feet=arrays(np.float32, (3, 6, 2), elements=st.sampled_from([0.0, 1.0])),
    lengths=st.lists(st.integers(1, 6), min_size=3, max_size=3),
)
def test_foot_contact_lies_in_the_unit_box(feet, lengths):
    descriptor = FootContact(space=Box(jnp.zeros(2), jnp.ones(2)))
    values = np.asarray(describe(descriptor, feet_rollout(feet, lengths)))
    assert values.shape == (3, 2) and (values >= 0).all() and (values <= 1).all()


def test_foot_contact_needs_a_task_that_records_feet():
    with pytest.raises(
        ValueError, match=r"records no 'feet' contacts for foot-contact \(its rollouts' extras: position"
    ):
        FootContactConfig().build(PointMazeConfig().build(), key=KEY)


def test_snapshots_take_evenly_spaced_valid_states_ending_with_the_final_one():
    time = 8
    observations = np.stack([np.arange(time), -np.arange(time)], axis=-1)[None].astype(np.float32) / 10
    rollout = make_rollout(observations, np.zeros((1, time, 2)), prefix_mask([6], time))
    descriptor = Snapshots(n=3, bounds=((-np.inf,) * 2, (np.inf,) * 2), **defaults(SnapshotsConfig, "squash"))
    # 6 valid steps: the states after steps 1, 3 and 5 (= observations 2, 4 and 6).
    expected = np.tanh(np.array([[0.2, -0.2, 0.4, -0.4, 0.6, -0.6]]))
    np.testing.assert_allclose(describe(descriptor, rollout), expected, rtol=1e-6)
    assert descriptor.size == 6


@pytest.mark.parametrize(
    ("squash", "expected"),
    [("unbounded", [0.9, -0.45]), ("all", [np.tanh(0.9), np.tanh(-0.9)]), ("none", [0.9, -0.9])],
)
def test_snapshots_squash_only_what_the_task_leaves_unbounded(squash, expected):
    # x bounded in [-1, 1] is kept; y bounded in [-2, 2] is halved; under 'all', tanh on both.
    rollout = make_rollout(np.full((1, 4, 2), [0.9, -0.9], np.float32), np.zeros((1, 4, 2)), np.ones((1, 4)))
    descriptor = Snapshots(n=1, bounds=((-1.0, -2.0), (1.0, 2.0)), squash=squash)
    np.testing.assert_allclose(describe(descriptor, rollout), [expected], rtol=1e-6)


def test_snapshots_read_point_maze_bounds_and_keep_its_positions():
    descriptor = SnapshotsConfig(n=2).build(PointMazeConfig().build(), key=KEY)
    rollout = make_rollout(np.full((1, 4, 2), 0.95, np.float32), np.zeros((1, 4, 2)), np.ones((1, 4)))
    np.testing.assert_allclose(describe(descriptor, rollout), [[0.95] * 4], rtol=1e-6)


def test_random_niche_ignores_behaviour_and_is_uniform():
    rollout = make_rollout(np.zeros((4000, 2, 2)), np.zeros((4000, 2, 2)), np.ones((4000, 2)))
    values = np.asarray(RandomNiche(k=2)(None, rollout, keys=jax.random.split(KEY, 4000)))
    assert values.shape == (4000, 2)
    assert values.min() >= 0 and values.max() <= 1
    np.testing.assert_allclose(values.mean(axis=0), 0.5, atol=0.02)
    other = np.asarray(RandomNiche(k=2)(None, rollout, keys=jax.random.split(jax.random.key(1), 4000)))
    assert not np.allclose(values, other)
    # a policy's niche comes from its own key, whatever is drawn beside it
    alone = RandomNiche(k=2)(None, rollout, keys=jax.random.split(KEY, 4000)[7:8])
    np.testing.assert_array_equal(alone[0], values[7])


def test_fitted_centroids_follow_the_weighted_points_only():
    near = jax.random.normal(jax.random.key(1), (200, 2)) * 0.05 + jnp.array([0.5, 0.5])[None, :]
    far = jax.random.normal(jax.random.key(2), (200, 2)) * 0.05 - jnp.array([0.5, 0.5])[None, :]
    points = jnp.concatenate([near, far])
    weights = jnp.concatenate([jnp.ones(200), jnp.zeros(200)])
    centroids = fitted_centroids(points, weights, 5, key=KEY)
    assert float(jnp.min(centroids)) > 0.2  # all five among the weighted points
    [mean] = fitted_centroids(points, weights * 2.0, 1, key=KEY)
    np.testing.assert_allclose(mean, jnp.mean(near, axis=0), rtol=1e-5)


def test_the_first_population_prior_fits_bins_where_pairs_fall_and_describes_stored_pairs_alike():
    env = PointMaze(episode_length=30)
    descriptor = OccupancyConfig(bins=12, samples=500, prior="first-population").build(env, key=KEY)
    assert isinstance(descriptor, FittedOccupancy) and descriptor.learned
    observations = np.asarray(jax.random.uniform(jax.random.key(3), (6, 30, 2), minval=0.0, maxval=0.5))
    actions = np.asarray(jax.random.uniform(jax.random.key(4), (6, 30, 2), minval=-0.2, maxval=0.2))
    rollout = make_rollout(observations, actions, prefix_mask([30, 20, 30, 10, 30, 25], 30), repeats=2)
    features = descriptor.features(rollout)
    assert features["points"].shape == (3, 60, 4) and features["weights"].shape == (3, 60)
    bins = descriptor.init(features, key=KEY)
    cube = np.asarray(
        descriptor.occupancy.to_cube(jnp.concatenate([observations, actions], -1).reshape(-1, 4))
    )
    assert (np.asarray(bins) >= cube.min(axis=0) - 1e-6).all() and (
        np.asarray(bins) <= cube.max(axis=0) + 1e-6
    ).all()
    described = describe(descriptor, rollout, state=bins)
    np.testing.assert_allclose(jnp.sum(described, axis=1), 1.0, rtol=1e-6)
    np.testing.assert_allclose(described, describe(descriptor.occupancy.with_bins(bins), rollout), rtol=1e-6)
    np.testing.assert_allclose(descriptor.describe(bins, features), described, rtol=1e-6)
    assert descriptor.space.support is None  # no bin positions for an earth mover's archive
