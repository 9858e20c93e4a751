"""The unstructured archive: each insertion rule by hand, a loop reference, invariants, size control."""

import math

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from pydantic import ValidationError

from qdframe.archives import (
    IMPROVED,
    NEW_NICHE,
    NOT_ADDED,
    UnstructuredArchiveConfig,
)
from qdframe.core.protocols import Archive
from qdframe.core.spaces import Unbounded
from qdframe.descriptors import AbstractFixedDescriptor

from helpers import unstructured_archive

GENOTYPE = {"w": jnp.zeros(3)}


def make(capacity=4, threshold=0.2, extras=None, **options):
    """An empty 2-d archive; the size control is off unless asked for."""
    options.setdefault("control", False)
    return unstructured_archive(capacity, 2, GENOTYPE, extras, threshold=threshold, **options)


@eqx.filter_jit
def compiled_add(archive, genotypes, descriptors, fitness, extras):
    return archive.add(genotypes, fitness, descriptors, extras)


def add(archive, descriptors, fitness, genotypes=None, extras=None):
    """``archive.add`` (compiled once per shape) from NumPy; genotypes default to rows holding the fitness."""
    descriptors = np.asarray(descriptors, np.float32)
    fitness = np.asarray(fitness, np.float32)
    if genotypes is None:
        genotypes = fitness[:, None] * np.ones((1, 3), np.float32)
    archive, status, improvement = compiled_add(
        archive, {"w": jnp.asarray(genotypes)}, jnp.asarray(descriptors), jnp.asarray(fitness), extras
    )
    return archive, np.asarray(status), np.asarray(improvement)


@eqx.filter_jit
def redescribe(archive):
    """Every elite re-described where it already is (compiled once)."""
    return archive.redescribe(archive.descriptors)


def rows(archive):
    """The filled slots as a sorted list of (descriptor, fitness, genotype) tuples."""
    filled = np.asarray(archive.filled)
    return sorted(
        (tuple(d.tolist()), float(f), tuple(g.tolist()))
        for d, f, g in zip(
            np.asarray(archive.descriptors)[filled],
            np.asarray(archive.fitness)[filled],
            np.asarray(archive.genotypes["w"])[filled],
            strict=True,
        )
    )


def elite(descriptor, fitness):
    return (
        tuple(float(np.float32(x)) for x in descriptor),
        float(np.float32(fitness)),
        (float(fitness),) * 3,
    )


# --- each rule by hand (l = 0.2) --------------------------------------------------------------------


def test_a_candidate_between_two_elites_is_rejected_even_if_fitter():
    archive, status, _ = add(make(), [[0.0, 0.0], [0.3, 0.0]], [1.0, 2.0])
    np.testing.assert_array_equal(status, [NEW_NICHE, NEW_NICHE])
    # 0.14 from (0, 0) and 0.16 from (0.3, 0): both within l. 0.45 is within l of (0.3, 0) only.
    after, status, improvement = add(archive, [[0.14, 0.0], [0.45, 0.0]], [10.0, 10.0])
    np.testing.assert_array_equal(status, [NOT_ADDED, IMPROVED])
    np.testing.assert_allclose(improvement, [9.0, 8.0])  # over the nearest elite, even when rejected
    assert rows(after) == [elite([0.0, 0.0], 1.0), elite([0.45, 0.0], 10.0)]


def test_the_nearest_elite_within_l_is_replaced_only_by_a_strictly_fitter_candidate():
    archive, _, _ = add(make(), [[0.0, 0.0], [1.0, 1.0]], [1.0, 5.0])
    slot = int(np.flatnonzero(np.asarray(archive.fitness) == 1.0)[0])
    after, status, improvement = add(archive, [[0.1, 0.0], [1.0, 0.9], [0.9, 1.0]], [3.0, 4.0, 5.0])
    np.testing.assert_array_equal(status, [IMPROVED, NOT_ADDED, NOT_ADDED])  # 4 < 5, and 5 only ties
    np.testing.assert_allclose(improvement, [2.0, -1.0, 0.0])
    assert rows(after) == [elite([0.1, 0.0], 3.0), elite([1.0, 1.0], 5.0)]
    # The improved elite keeps its slot: the new one takes the old one's place.
    assert float(after.fitness[slot]) == 3.0 and np.asarray(after.genotypes["w"][slot]).tolist() == [3.0] * 3


def test_of_two_siblings_within_l_only_the_fitter_enters_and_the_first_of_equals():
    batch = [[0.5, 0.5], [0.6, 0.5], [0.9, 0.9], [0.1, 0.1], [0.1, 0.2]]
    archive, status, improvement = add(make(capacity=5), batch, [1.0, 2.0, 0.0, 3.0, 3.0])
    np.testing.assert_array_equal(status, [NOT_ADDED, NEW_NICHE, NEW_NICHE, NEW_NICHE, NOT_ADDED])
    np.testing.assert_allclose(improvement, [1.0, 2.0, 0.0, 3.0, 3.0])  # the archive was empty
    assert rows(archive) == sorted([elite([0.6, 0.5], 2.0), elite([0.9, 0.9], 0.0), elite([0.1, 0.1], 3.0)])


def test_two_candidates_far_apart_that_want_one_elite_the_fittest_wins():
    archive, _, _ = add(make(), [[0.5, 0.5]], [0.0])
    # 0.3 apart (so both survive the batch), each 0.15 from the elite.
    pair = [[0.35, 0.5], [0.65, 0.5]]
    after, status, improvement = add(archive, pair, [2.0, 3.0])
    np.testing.assert_array_equal(status, [NOT_ADDED, IMPROVED])
    np.testing.assert_allclose(improvement, [2.0, 3.0])
    assert rows(after) == [elite([0.65, 0.5], 3.0)]
    after, status, _ = add(archive, pair, [3.0, 3.0])
    np.testing.assert_array_equal(status, [IMPROVED, NOT_ADDED])  # equals: the first wins
    assert rows(after) == [elite([0.35, 0.5], 3.0)]


def test_novel_candidates_fill_the_free_slots_in_order_most_novel_first():
    archive, _, _ = add(make(capacity=5), [[0.5, 0.5]], [0.0])
    # Novelty 0.3, 0.4 and 0.57: they take slots 3, 2 and 1.
    after, status, improvement = add(archive, [[0.5, 0.8], [0.5, 0.1], [0.9, 0.9]], [1.0, 2.0, -1.0])
    np.testing.assert_array_equal(status, [NEW_NICHE] * 3)
    np.testing.assert_allclose(improvement, [1.0, 2.0, -1.0])
    np.testing.assert_allclose(after.descriptors[:4], [[0.5, 0.5], [0.9, 0.9], [0.5, 0.1], [0.5, 0.8]])
    np.testing.assert_array_equal(after.filled, [True, True, True, True, False])
    # Into an empty archive every candidate is infinitely novel: the fittest take the slots.
    full, status, _ = add(make(capacity=2), [[0.0, 0.0], [0.5, 0.5], [1.0, 1.0]], [1.0, 3.0, 2.0])
    np.testing.assert_array_equal(status, [NOT_ADDED, NEW_NICHE, NEW_NICHE])
    np.testing.assert_allclose(full.fitness, [3.0, 2.0])


def test_a_full_archive_replaces_the_weaker_of_its_closest_pair_by_a_more_novel_candidate():
    # A (fittest) and B are the closest pair (0.25); B's crowding is 0.25, C's and D's 1.0 (to A).
    corners = [[0.0, 0.0], [0.25, 0.0], [1.0, 0.0], [0.0, 1.0]]
    archive, status, _ = add(make(), corners, [4.0, 1.0, 2.0, 3.0])
    np.testing.assert_array_equal(status, [NEW_NICHE] * 4)
    np.testing.assert_allclose(archive.fitness, [4.0, 3.0, 2.0, 1.0])  # slots by fitness: B in slot 3
    # E (novelty 1.0) replaces B; G (novelty 0.56, from B) would need to beat the next crowding, 1.0.
    after, status, improvement = add(archive, [[1.0, 1.0], [0.5, 0.5]], [0.5, 0.7])
    np.testing.assert_array_equal(status, [NEW_NICHE, NOT_ADDED])
    np.testing.assert_allclose(improvement, [0.5, 0.7])
    np.testing.assert_allclose(after.descriptors[3], [1.0, 1.0])
    assert rows(after) == sorted(
        [elite([0.0, 0.0], 4.0), elite([1.0, 0.0], 2.0), elite([0.0, 1.0], 3.0), elite([1.0, 1.0], 0.5)]
    )
    # Novel (0.203 from A and from B) but less novel than every crowding (0.25 the least): not admitted.
    after, status, improvement = add(archive, [[0.125, 0.16]], [100.0])
    np.testing.assert_array_equal(status, [NOT_ADDED])
    np.testing.assert_allclose(improvement, [100.0])
    assert rows(after) == rows(archive)
    # Exactly as novel (0.25 from B) as B is crowded: not admitted either, the rule is strict.
    after, status, _ = add(archive, [[0.25, 0.25]], [100.0])
    np.testing.assert_array_equal(status, [NOT_ADDED])
    assert rows(after) == rows(archive)


def test_the_fittest_elite_is_never_replaced_by_the_full_archive_rule():
    # Two elites 0.3 apart: the weaker has crowding 0.3, the fitter +inf.
    archive, _, _ = add(make(capacity=2), [[0.0, 0.0], [0.3, 0.0]], [5.0, 1.0])
    after, status, _ = add(archive, [[1.0, 1.0], [0.0, 1.0]], [0.0, 0.0])
    # Both novel (1.22 and 1.0): the more novel replaces the weaker elite, the other finds no one.
    np.testing.assert_array_equal(status, [NEW_NICHE, NOT_ADDED])
    assert rows(after) == sorted([elite([0.0, 0.0], 5.0), elite([1.0, 1.0], 0.0)])


def test_non_finite_candidates_never_enter_and_never_block_a_sibling():
    batch = [[0.5, 0.5], [0.5, 0.55], [np.nan, 0.5], [np.inf, 0.0], [0.5, 0.52], [0.9, 0.9]]
    fitness = [np.nan, np.inf, 5.0, 5.0, 1.0, -np.inf]
    archive, status, improvement = add(make(), batch, fitness)
    np.testing.assert_array_equal(status, [NOT_ADDED] * 4 + [NEW_NICHE, NOT_ADDED])
    np.testing.assert_array_equal(improvement, [0.0] * 4 + [1.0, 0.0])
    assert rows(archive) == [elite([0.5, 0.52], 1.0)]
    # Next to a stored elite, a NaN or infinite candidate replaces nothing.
    after, status, improvement = add(archive, [[0.5, 0.5], [0.5, 0.5], [0.5, np.nan]], [np.nan, np.inf, 9.0])
    np.testing.assert_array_equal(status, [NOT_ADDED] * 3)
    np.testing.assert_array_equal(improvement, [0.0] * 3)
    assert rows(after) == rows(archive)


def test_extras_move_with_their_elite():
    extras_example = {
        "features": jax.ShapeDtypeStruct((2,), jnp.float32),
        "count": jax.ShapeDtypeStruct((), jnp.int32),
    }
    archive = make(extras=extras_example)
    assert archive.extras["features"].shape == (4, 2) and archive.extras["count"].dtype == jnp.int32

    def extras(*values):
        return {
            "features": jnp.asarray([[v, -v] for v in values], jnp.float32),
            "count": jnp.asarray(values, jnp.int32),
        }

    archive, _, _ = add(archive, [[0.0, 0.0], [1.0, 1.0]], [1.0, 2.0], extras=extras(1, 2))
    near = [[0.05, 0.0], [0.95, 1.0], [0.0, 0.05]]
    archive, status, _ = add(archive, near, [4.0, 0.0, 3.0], extras=extras(4, 5, 3))
    np.testing.assert_array_equal(status, [IMPROVED, NOT_ADDED, NOT_ADDED])
    by_fitness = {float(f): i for i, f in enumerate(np.asarray(archive.fitness)) if np.isfinite(f)}
    assert archive.extras["count"][by_fitness[4.0]] == 4 and archive.extras["count"][by_fitness[2.0]] == 2
    np.testing.assert_array_equal(archive.extras["features"][by_fitness[4.0]], [4.0, -4.0])
    assert int(jnp.sum(archive.extras["count"])) == 6  # nothing else was stored


def test_redescribe_reinserts_every_elite_under_the_current_l_without_counting_as_an_add():
    archive = make(capacity=5, extras={"features": jax.ShapeDtypeStruct((1,), jnp.float32)}, control=True)
    features = {"features": jnp.array([[10.0], [30.0], [20.0]])}
    archive, _, _ = add(archive, [[0.0, 0.0], [0.5, 0.0], [1.0, 1.0]], [1.0, 3.0, 2.0], extras=features)
    np.testing.assert_allclose(archive.fitness[:3], [3.0, 2.0, 1.0])
    # Slot 2's elite now lies 0.05 from slot 0's: the fitter stays. Rows of empty slots are ignored.
    moved = jnp.array([[0.5, 0.5], [1.0, 0.9], [0.45, 0.5], [np.nan, np.nan], [0.0, 0.0]])
    redescribed = archive.redescribe(moved)
    np.testing.assert_array_equal(redescribed.filled, [True, True, False, False, False])
    np.testing.assert_array_equal(redescribed.fitness[:2], [3.0, 2.0])
    np.testing.assert_allclose(redescribed.descriptors[:2], [[0.5, 0.5], [1.0, 0.9]])
    np.testing.assert_array_equal(redescribed.genotypes["w"][:2], [[3.0] * 3, [2.0] * 3])
    np.testing.assert_array_equal(redescribed.extras["features"][:2, 0], [30.0, 20.0])
    assert not np.asarray(redescribed.genotypes["w"][2:]).any()
    assert not np.asarray(redescribed.extras["features"][2:]).any()
    assert int(redescribed.additions) == int(archive.additions) == 1
    assert float(redescribed.threshold) == float(archive.threshold)
    # With a larger l the two (now 0.4 apart in the first slots) compete again.
    wider = eqx.tree_at(lambda a: a.threshold, archive, jnp.asarray(0.45, jnp.float32))
    squeezed = wider.redescribe(jnp.array([[0.5, 0.5], [0.5, 0.9], [0.0, 0.0], [0.0, 0.0], [0.0, 0.0]]))
    assert rows(squeezed) == sorted([elite([0.5, 0.5], 3.0), elite([0.0, 0.0], 1.0)])


def test_metrics_report_the_threshold_and_the_archive_size():
    empty = make(capacity=5).metrics(offset=0.0)
    assert np.isnan(float(empty["mean_fitness"])) and float(empty["archive_size"]) == 0.0
    archive, _, _ = add(make(capacity=5), [[0.0, 0.0], [1.0, 1.0]], [-10.0, -30.0])
    metrics = archive.metrics(offset=-100.0)
    assert all(value.dtype == jnp.float32 and value.shape == () for value in metrics.values())
    assert {name: float(value) for name, value in metrics.items()} == pytest.approx(
        {
            "max_fitness": -10.0,
            "mean_fitness": -20.0,
            "qd_score": 160.0,
            "coverage": 0.4,
            "threshold": 0.2,
            "archive_size": 2.0,
        }
    )


def test_sampling_draws_only_filled_slots():
    archive, _, _ = add(make(), [[1.0, 0.0], [0.0, 1.0]], [7.0, 9.0])
    drawn = np.asarray(archive.sample(500, key=jax.random.key(0)).genotypes["w"][:, 0])
    assert set(np.unique(drawn)) == {7.0, 9.0}


# --- container size control ------------------------------------------------------------------------

SPREAD = np.stack(np.meshgrid(np.arange(5) * 0.3, np.arange(2) * 0.3), -1).reshape(-1, 2)
"""Ten descriptors 0.3 apart: all novel at l = 0.2."""


def test_the_default_gain_moves_l_down_when_too_few_elites_and_up_when_too_many():
    archive = unstructured_archive(1024, 2, GENOTYPE, threshold=0.2, target_size=500, control_every=1)
    assert archive.gain == 1e-5
    archive, _, _ = add(archive, SPREAD, np.arange(10.0))
    # error = 10 - 500; l += gain * error + gain * (error - 0)
    assert float(archive.threshold) == pytest.approx(0.2 - 2 * 490e-5)
    assert float(archive.previous_error) == -490.0
    archive, _, _ = add(archive, SPREAD + 5.0, np.arange(10.0))
    assert float(archive.threshold) == pytest.approx(0.2 - 2 * 490e-5 - 480e-5 + 10e-5)
    crowded = unstructured_archive(1024, 2, GENOTYPE, threshold=0.2, target_size=2, control_every=1)
    crowded, _, _ = add(crowded, SPREAD, np.arange(10.0))
    assert float(crowded.threshold) == pytest.approx(0.2 + 2 * 8e-5)


def test_l_moves_only_every_control_every_calls_stays_positive_and_not_at_all_without_control():
    archive = unstructured_archive(8, 2, GENOTYPE, threshold=0.2, target_size=4, control_every=3, gain=1.0)
    for call in range(1, 4):
        archive, _, _ = add(archive, SPREAD[call : call + 1], [1.0])
        assert int(archive.additions) == call
        assert float(archive.threshold) == pytest.approx(0.2 if call < 3 else 1e-6)  # 0.2 - 2: clamped
    still = make(capacity=8, target_size=4, control_every=1, gain=1.0)
    still, _, _ = add(still, SPREAD, np.arange(10.0))
    assert float(still.threshold) == pytest.approx(0.2) and int(still.additions) == 1


def stream(archive, steps, seed):
    """``steps`` batches of 64 uniform descriptors in the unit square; the size after each call."""

    def step(archive, key):
        where, how = jax.random.split(key)
        genotypes = {"w": jnp.zeros((64, 3))}
        archive, _, _ = archive.add(
            genotypes, jax.random.uniform(how, (64,)), jax.random.uniform(where, (64, 2))
        )
        return archive, jnp.sum(archive.filled)

    return jax.lax.scan(step, archive, jax.random.split(jax.random.key(seed), steps))


@pytest.mark.slow
@pytest.mark.usefixtures("optimised_programs")  # 1400 additions of 64 candidates: mostly running
def test_size_control_brings_the_archive_within_ten_percent_of_its_target():
    # Vmapped over seeds, as experiments run them. A tenfold gain settles in 300 calls.
    fast = unstructured_archive(
        1024, 2, GENOTYPE, threshold=0.2, target_size=500, control_every=10, gain=1e-4
    )
    archives, sizes = eqx.filter_jit(jax.vmap(lambda seed: stream(fast, 300, seed)))(jnp.arange(2))
    final, thresholds = np.asarray(sizes[:, -1]), np.asarray(archives.threshold)
    assert (np.abs(final - 500) <= 50).all(), f"sizes {final} (target 500), l {thresholds}"
    assert (thresholds < 0.2).all(), f"l {thresholds} should have shrunk from 0.2"
    # The default gain gets there too, in 1000 calls; without control l = 0.2 keeps ~25 elites.
    default = unstructured_archive(1024, 2, GENOTYPE, threshold=0.2, target_size=500, control_every=10)
    archive, sizes = eqx.filter_jit(stream)(default, 1000, 0)
    assert abs(int(sizes[-1]) - 500) <= 50, (
        f"size {int(sizes[-1])} (target 500), l {float(archive.threshold)}"
    )
    off = unstructured_archive(1024, 2, GENOTYPE, threshold=0.2, control=False)
    _, sizes = eqx.filter_jit(stream)(off, 100, 0)
    assert int(sizes[-1]) < 50, f"without control: {int(sizes[-1])} elites"


# --- the config -------------------------------------------------------------------------------------


class Latent(AbstractFixedDescriptor):
    """A stand-in for a learned encoder: three unbounded coordinates."""

    space: Unbounded

    def __call__(self, state, rollout, *, keys):
        return jnp.zeros((rollout.policies, self.size))


def test_the_config_builds_an_archive_over_an_unbounded_space_and_refuses_a_target_above_capacity():
    config = UnstructuredArchiveConfig()
    assert (config.capacity, config.threshold, config.control_every, config.gain) == (1024, 0.2, 10, 1e-5)
    features = {"f": jax.ShapeDtypeStruct((4,), jnp.float32)}
    archive = config.build(Latent(space=Unbounded(3)), GENOTYPE, features, key=jax.random.key(0))
    assert isinstance(archive, Archive)
    assert archive.descriptors.shape == (1024, 3) and archive.extras["f"].shape == (1024, 4)
    assert archive.target_size == math.floor(0.9 * 1024) and archive.control
    assert float(archive.threshold) == pytest.approx(0.2) and not archive.filled.any()
    far_apart = jnp.array([[0.0, 0.0, 50.0], [-40.0, 0.0, 0.0]])
    archive, status, _ = eqx.filter_jit(archive.add)(
        {"w": jnp.zeros((2, 3))}, jnp.ones(2), far_apart, {"f": jnp.ones((2, 4))}
    )
    np.testing.assert_array_equal(status, [NEW_NICHE, NEW_NICHE])
    assert UnstructuredArchiveConfig(capacity=10, target_size=10).target_size == 10
    with pytest.raises(ValidationError, match=r"target_size \(11\) must not exceed capacity \(10\)"):
        UnstructuredArchiveConfig(capacity=10, target_size=11)
    with pytest.raises(ValidationError):
        UnstructuredArchiveConfig(threshold=0.0)
    with pytest.raises(ValidationError):
        UnstructuredArchiveConfig(gain=-1.0)


# --- properties -------------------------------------------------------------------------------------

L = 0.25
CAPACITY, BATCH = 4, 8
GRID = np.arange(65, dtype=np.float32) / 64
"""Descriptors on a 1/64 grid and l = 1/4: every squared distance is exact, ties included."""


def corrupted(batch):
    descriptors, fitness, corruptions = batch
    descriptors, fitness = descriptors.copy(), fitness.copy()
    for row, column, value in corruptions:
        if column == 2:
            fitness[row] = value
        else:
            descriptors[row, column] = value
    return descriptors, fitness


grid_batches = st.tuples(
    arrays(np.float32, (BATCH, 2), elements=st.sampled_from(GRID)),
    arrays(
        np.float32,
        (BATCH,),
        elements=st.one_of(
            st.integers(-3, 3).map(float), st.floats(-10, 10, width=32, allow_subnormal=False)
        ),
    ),
    st.lists(
        st.tuples(st.integers(0, BATCH - 1), st.integers(0, 2), st.sampled_from([np.nan, np.inf, -np.inf])),
        max_size=2,
    ),
).map(corrupted)


def squared(a, b):
    return float(((np.float64(a) - np.float64(b)) ** 2).sum())


def crowding(fitness, descriptors, slot):
    """Squared distance to the nearest fitter elite (the lower slot among equals); inf for the fittest."""
    return min(
        (
            squared(descriptors[slot], descriptors[j])
            for j in np.flatnonzero(fitness > -np.inf)
            if j != slot and (fitness[j] > fitness[slot] or (fitness[j] == fitness[slot] and j < slot))
        ),
        default=math.inf,
    )


def reference_add(archive, descriptors, fitness, genotypes):
    """Rules 1-6 one candidate at a time: stored fitness, descriptors, genotypes, status, improvement."""
    stored_f, stored_d = np.asarray(archive.fitness), np.asarray(archive.descriptors)
    stored_g = np.asarray(archive.genotypes["w"]).copy()
    limit = float(np.float32(archive.threshold) ** 2)
    batch = len(fitness)
    valid = np.isfinite(fitness) & np.isfinite(descriptors).all(axis=1)
    elites = [int(s) for s in np.flatnonzero(stored_f > -np.inf)]
    status, improvement = np.zeros(batch, np.int32), np.zeros(batch, np.float32)
    claims, novel, novelty = {}, [], {}
    for i in np.flatnonzero(valid):
        ranked = sorted(elites, key=lambda s: (squared(descriptors[i], stored_d[s]), s))
        distance = squared(descriptors[i], stored_d[ranked[0]]) if ranked else math.inf
        close = distance < limit
        improvement[i] = fitness[i] - stored_f[ranked[0]] if close else fitness[i]
        beaten = any(
            valid[j]
            and j != i
            and squared(descriptors[i], descriptors[j]) < limit
            and (fitness[j] > fitness[i] or (fitness[j] == fitness[i] and j < i))
            for j in range(batch)
        )
        if beaten or (len(ranked) > 1 and squared(descriptors[i], stored_d[ranked[1]]) < limit):
            continue
        if close:
            claims.setdefault(ranked[0], []).append(i)
        else:
            novel.append(i)
            novelty[i] = distance
    target = {}
    for slot, claimants in claims.items():
        winner = max(claimants, key=lambda i: (fitness[i], -i))
        if fitness[winner] > stored_f[slot]:
            status[winner], target[slot] = IMPROVED, winner
    free = [s for s in range(len(stored_f)) if s not in elites]
    replaceable = sorted(
        (s for s in elites if s not in target), key=lambda s: (crowding(stored_f, stored_d, s), s)
    )
    for k, i in enumerate(sorted(novel, key=lambda i: (-novelty[i], -fitness[i], i))):
        if k < len(free):
            slot = free[k]
        elif k - len(free) < len(replaceable):
            slot = replaceable[k - len(free)]
            if not novelty[i] > crowding(stored_f, stored_d, slot):
                continue
        else:
            continue
        status[i], target[slot] = NEW_NICHE, i
    new_f, new_d = stored_f.copy(), stored_d.copy()
    for slot, i in target.items():
        new_f[slot], new_d[slot], stored_g[slot] = fitness[i], descriptors[i], genotypes[i]
    return new_f, new_d, stored_g, status, improvement


def ids(step):
    """Genotypes naming each candidate: ``100 * step + index``."""
    return (100.0 * step + np.arange(BATCH, dtype=np.float32))[:, None] * np.ones((1, 3), np.float32)


@settings(max_examples=100, deadline=None)
@given(batches=st.lists(grid_batches, min_size=1, max_size=4))
def test_add_matches_a_reference_that_applies_the_rules_one_candidate_at_a_time(batches):
    archive = make(capacity=CAPACITY, threshold=L)
    for step, (descriptors, fitness) in enumerate(batches):
        expected = reference_add(archive, descriptors, fitness, ids(step))
        archive, status, improvement = add(archive, descriptors, fitness, ids(step))
        np.testing.assert_array_equal(status, expected[3])
        np.testing.assert_array_equal(improvement, expected[4])
        np.testing.assert_array_equal(archive.fitness, expected[0])
        filled = expected[0] > -np.inf
        np.testing.assert_array_equal(np.asarray(archive.descriptors)[filled], expected[1][filled])
        np.testing.assert_array_equal(np.asarray(archive.genotypes["w"])[filled], expected[2][filled])


def elite_rows(archive):
    """Filled slots as {genotype id: (fitness, descriptor)}."""
    filled = np.asarray(archive.filled)
    return {
        float(g[0]): (float(f), d)
        for g, f, d in zip(
            np.asarray(archive.genotypes["w"])[filled],
            np.asarray(archive.fitness)[filled],
            np.asarray(archive.descriptors)[filled],
            strict=True,
        )
    }


@settings(max_examples=60, deadline=None)
@given(batches=st.lists(grid_batches, min_size=1, max_size=4))
def test_stored_elites_are_finite_at_least_l_apart_and_exactly_the_kept_and_admitted_ones(batches):
    archive = make(capacity=CAPACITY, threshold=L)
    for step, (descriptors, fitness) in enumerate(batches):
        before = elite_rows(archive)
        archive, status, _ = add(archive, descriptors, fitness, ids(step))
        after = elite_rows(archive)
        filled = np.asarray(archive.filled)
        assert filled.sum() <= CAPACITY and len(after) == filled.sum()  # ids unique: no elite twice
        assert np.isfinite(np.asarray(archive.fitness)[filled]).all()
        assert np.isfinite(np.asarray(archive.descriptors)[filled]).all()
        admitted = {100.0 * step + i for i in np.flatnonzero(status != NOT_ADDED)}
        assert set(after) == admitted | (set(after) & set(before)) and admitted <= set(after)
        points = [d for _, d in after.values()]
        for a in range(len(points)):
            for b in range(a):
                assert squared(points[a], points[b]) >= L**2, (points[a], points[b])
        # So re-describing them where they are keeps every one.
        assert elite_rows(redescribe(archive)).keys() == after.keys()


@settings(max_examples=60, deadline=None)
@given(batches=st.lists(grid_batches, min_size=2, max_size=4))
def test_an_elite_leaves_only_for_a_fitter_one_within_l_or_a_candidate_farther_than_l_from_all(batches):
    archive = make(capacity=CAPACITY, threshold=L)
    for step, (descriptors, fitness) in enumerate(batches):
        before = elite_rows(archive)
        old = [d for _, d in before.values()]
        archive, _, _ = add(archive, descriptors, fitness, ids(step))
        after = elite_rows(archive)
        for name in before.keys() - after.keys():
            gone_fitness, gone = before[name]
            fitter_within_l = any(
                squared(d, gone) < L**2 and f >= gone_fitness
                for key, (f, d) in after.items()
                if key not in before
            )
            novel_replacement = any(
                all(squared(d, o) >= L**2 for o in old) for key, (_, d) in after.items() if key not in before
            )
            assert fitter_within_l or novel_replacement, (name, before[name])
            # A novel candidate only removes an elite that has a fitter one (or an equal in a lower slot).
            if not fitter_within_l:
                assert any(f >= gone_fitness for key, (f, _) in before.items() if key != name)
        if before:
            assert max(f for f, _ in after.values()) >= max(f for f, _ in before.values())


@settings(max_examples=60, deadline=None)
@given(
    descriptors=arrays(np.float32, (16, 2), elements=st.floats(-0.5, 1.5, width=32, allow_subnormal=False)),
    fitness=arrays(np.float32, (16,), elements=st.floats(-10, 10, width=32, allow_subnormal=False)),
)
def test_candidates_admitted_into_an_empty_archive_are_pairwise_at_least_l_apart(descriptors, fitness):
    archive, status, _ = add(make(capacity=8, threshold=L), descriptors, fitness)
    admitted = descriptors[status == NEW_NICHE]
    assert (status != IMPROVED).all() and len(admitted) == int(archive.filled.sum())
    for a in range(len(admitted)):
        for b in range(a):
            # float32 rounding of |a|^2 + |b|^2 - 2ab (|a| <= 2.2 here): a margin of 1e-5
            assert squared(admitted[a], admitted[b]) >= L**2 - 1e-5, (admitted[a], admitted[b])
