"""QDax's QD-suite tasks (the Archimedean spiral, deceptive evolvability, the SSF) as black boxes."""

import math
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from pydantic import ValidationError

from qdframe import Experiment
from qdframe.app.sources import load_raw
from qdframe.core.protocols import BlackBox
from qdframe.core.registry import components
from qdframe.envs.ssf import plateau_end, plateau_start

FIXTURE = Path(__file__).parents[1] / "data" / "qd_suite_qdax.npz"

QDAX_TASKS = {
    "archimedean_spiral_v0_angle_euclidean": ("archimedean-spiral", {}),
    "archimedean_spiral_v0_angle_geodesic": ("archimedean-spiral", {"measures": "geodesic"}),
    "archimedean_spiral_v0_arc_length_euclidean": ("archimedean-spiral", {"parameterization": "arc-length"}),
    "archimedean_spiral_v0_arc_length_geodesic": (
        "archimedean-spiral",
        {"parameterization": "arc-length", "measures": "geodesic"},
    ),
    "deceptive_evolvability_v0": ("deceptive-evolvability", {}),
    "ssf_v0_param_size_1": ("ssf", {}),
    "ssf_v0_param_size_2": ("ssf", {"dimension": 2}),
}
"""Each task QDax 0.5.0 ships in ``qdax.tasks.qd_suite`` and the qdframe env and options that are it."""

TOLERANCES = {
    # QDax's sigma is a float32 square root, qdframe's a double: sigma^2 differs by about an ulp,
    # which the density's exponent (up to about 15 where the wide bump dominates) multiplies
    "deceptive_evolvability_v0": (1e-5, 0.0),
    # an ulp in an arc length can flip one bisection step, moving the angle by up to the precision
    # (1.26e-5 rad) and the point by up to amplitude * sqrt(1 + theta^2) times that, 1.6e-5
    "archimedean_spiral_v0_arc_length_euclidean": (1e-6, 2e-5),
}
"""(rtol, atol) of the measures where float32 rounding is amplified; (1e-6, 0), about 8 ulps, elsewhere."""


def build(env: str, **options) -> BlackBox:
    return components("envs")[env](**options).build()


@pytest.fixture(scope="module")
def fixture():
    return np.load(FIXTURE)


@pytest.mark.parametrize("qdax_name", QDAX_TASKS)
def test_scores_qdax_recorded_solutions_as_qdax_does(fixture, qdax_name):
    # Recorded from QDax 0.5.0 by tests/data/record_qd_suite_qdax.py: 64 uniform draws in the
    # genotype bounds and edge points (bounds, QDax's start, the SSF's plateau edges). Equal to
    # float32 rounding, not bit for bit: the XLA versions differ (an ulp in a cosine or a norm),
    # and so do the programs' optimisation levels; measured here at most 1e-6 relative.
    env, options = QDAX_TASKS[qdax_name]
    task = build(env, **options)
    solutions = fixture[f"{qdax_name}.solutions"]
    fitness, measures = jax.jit(task.evaluate)(jnp.asarray(solutions))
    np.testing.assert_array_equal(fitness, fixture[f"{qdax_name}.fitness"])
    rtol, atol = TOLERANCES.get(qdax_name, (1e-6, 0.0))
    np.testing.assert_allclose(measures, fixture[f"{qdax_name}.descriptors"], rtol=rtol, atol=atol)
    # QDax's bounds are float32 scalars, one for every axis
    (low, high), qdax_low_high = task.measure_bounds, fixture[f"{qdax_name}.descriptor_bounds"]
    np.testing.assert_allclose([low, high], np.broadcast_to(qdax_low_high[:, None], (2, len(low))), rtol=1e-6)
    if env != "ssf":  # QDax's SSF genotype is unbounded
        (low, high), qdax_low_high = task.solution_bounds, fixture[f"{qdax_name}.param_bounds"]
        np.testing.assert_allclose(
            [low, high], np.broadcast_to(qdax_low_high[:, None], (2, len(low))), rtol=1e-6
        )


@pytest.mark.parametrize("qdax_name", QDAX_TASKS)
def test_shapes_and_measures_within_their_bounds_for_solutions_in_theirs(qdax_name):
    env, options = QDAX_TASKS[qdax_name]
    task = build(env, **options)
    assert isinstance(task, BlackBox)
    low, high = (np.asarray(bound) for bound in task.solution_bounds)
    assert low.shape == high.shape == (task.dimension,)
    solutions = jax.random.uniform(jax.random.key(3), (200, task.dimension), minval=low, maxval=high)
    fitness, measures = (np.asarray(result) for result in task.evaluate(solutions))
    measure_low, measure_high = (np.asarray(bound) for bound in task.measure_bounds)
    assert fitness.shape == (200,) and measures.shape == (200, len(measure_low))
    np.testing.assert_array_equal(fitness, 1.0)
    # the bounds are in double precision, the measures in float32
    slack = 1e-6 * np.maximum(np.abs(measure_low), np.abs(measure_high))
    assert np.all(measures >= measure_low - slack) and np.all(measures <= measure_high + slack)
    assert task.facts.solved_threshold == 1.0 and task.facts.fitness_offset == 0.0


def test_the_spiral_is_qdax_s_with_its_defaults():
    task = build("archimedean-spiral")
    assert (task.parameterization, task.measures) == ("angle", "euclidean")
    assert (task.amplitude, task.alpha) == (0.01, 40.0)
    assert task.precision == pytest.approx(40.0 * math.pi / 1e7)
    # a full turn later the spiral is 2 pi amplitude further out along the same ray
    _, points = task.evaluate(jnp.array([[2.0 * math.pi], [4.0 * math.pi], [math.pi / 2]]))
    np.testing.assert_allclose(
        points, [[0.02 * math.pi, 0.0], [0.04 * math.pi, 0.0], [0.0, 0.005 * math.pi]], atol=1e-6
    )


@pytest.mark.parametrize("measures", ["euclidean", "geodesic"])
def test_the_spiral_s_arc_length_and_angle_parameterisations_agree(measures):
    by_angle = build("archimedean-spiral", measures=measures)
    by_length = build("archimedean-spiral", measures=measures, parameterization="arc-length")
    angles = jnp.linspace(0.5, 120.0, 50)[:, None]
    lengths = by_angle.arc_length(angles[:, 0])[:, None]
    np.testing.assert_allclose(by_length.evaluate(lengths)[1], by_angle.evaluate(angles)[1], atol=5e-5)


def test_the_bisection_ends_where_the_precision_is_finer_than_float32():
    task = build("archimedean-spiral", parameterization="arc-length", alpha=42.0, precision=1e-12)
    lengths = jnp.linspace(0.0, task.solution_bounds[1][0], 9)[:, None]
    _, points = task.evaluate(lengths)
    assert np.all(np.isfinite(points))
    coarse = build("archimedean-spiral", parameterization="arc-length", alpha=42.0)
    np.testing.assert_allclose(points, coarse.evaluate(lengths)[1], atol=1e-4)


def test_solutions_outside_the_bounds_score_as_the_bound_except_the_ssf_s():
    for env in ("archimedean-spiral", "deceptive-evolvability"):
        task = build(env)
        low, high = (np.asarray(bound, np.float32) for bound in task.solution_bounds)
        outside = jnp.asarray(np.stack([low - 10.0, high + 10.0]))
        np.testing.assert_array_equal(
            task.evaluate(outside)[1], task.evaluate(jnp.asarray(np.stack([low, high])))[1]
        )
    _, beyond = build("ssf").evaluate(jnp.array([[2000.0], [-2000.0]]))  # between plateaus, past 1000
    np.testing.assert_array_equal(beyond, [[2000.0], [2000.0]])


def test_the_ssf_measure_is_the_norm_but_on_plateaus_which_widen():
    task = build("ssf", dimension=2)
    norms = jnp.array([0.0, 0.5, 1.0, 1.5, 2.0, 3.0, 5.0, 7.9, 8.5, 30.0, 100.0])
    _, measures = task.evaluate(jnp.stack([jnp.zeros_like(norms), norms], axis=1))
    np.testing.assert_allclose(measures[:, 0], [0.0, 0.5, 1.0, 1.0, 1.0, 3.0, 5.0, 5.0, 8.5, 25.0, 97.0])
    rings = jnp.arange(6.0)
    np.testing.assert_array_equal(plateau_start(rings), [1, 5, 25, 97, 281, 661])
    np.testing.assert_array_equal(plateau_end(rings) - plateau_start(rings), 2 * rings**3 + 1)  # widening
    np.testing.assert_array_equal(plateau_start(rings[1:]) - plateau_end(rings[:-1]), 2 * rings[1:] ** 3 + 1)


def test_the_ssf_s_ring_is_the_first_whose_plateau_ends_at_or_beyond_the_norm():
    task = build("ssf")
    norms = np.concatenate([np.geomspace(1e-3, 1e7, 500), [np.inf, np.nan]]).astype(np.float32)
    rings = np.asarray(task.ring(jnp.asarray(norms)))
    ends = np.asarray(plateau_end(jnp.arange(64.0)))
    expected = np.searchsorted(ends, norms[:-2], side="left")  # the first end >= the norm
    np.testing.assert_array_equal(rings[:-2], expected)
    _, measures = task.evaluate(jnp.array([[np.inf], [np.nan]], jnp.float32))  # no endless loop
    assert np.isinf(measures[0, 0]) and np.isnan(measures[1, 0])


def test_deceptive_evolvability_is_qdax_s_with_its_defaults():
    task = build("deceptive-evolvability")
    assert (task.mu_1, task.mu_2, task.beta) == ((50.0, 125.0), (150.0, 125.0), 20.0)
    assert (task.sigma_1**2, task.sigma_2**2) == pytest.approx((70.0, 1000.0))
    np.testing.assert_allclose(task.solution_bounds, [[50 - 3 * 70**0.5] * 2, [150 + 3 * 1000**0.5] * 2])
    # the wide, weighted bump's peak is the higher: 20 / (2 pi 1000) against 1 / (2 pi 70)
    assert task.measure_bounds[1][0] == pytest.approx(20.0 / (2 * math.pi * 1000.0))
    _, at_means = task.evaluate(jnp.array([task.mu_1, task.mu_2]))
    np.testing.assert_allclose(
        at_means[:, 0], [task.measure_at(task.mu_1), task.measure_at(task.mu_2)], rtol=1e-6
    )
    assert task.measure_at(task.mu_1) == pytest.approx(1 / (2 * math.pi * 70.0), rel=1e-2)


@pytest.mark.parametrize(
    ("env", "options", "field"),
    [
        ("ssf", {"dimension": 0}, "dimension"),
        ("archimedean-spiral", {"parameterization": "radius"}, "parameterization"),
        ("archimedean-spiral", {"measures": "polar"}, "measures"),
        ("archimedean-spiral", {"amplitude": -0.01}, "amplitude"),
        ("archimedean-spiral", {"precision": 0.0}, "precision"),
        ("deceptive-evolvability", {"sigma_1": 0.0}, "sigma_1"),
        ("deceptive-evolvability", {"beta": -1.0}, "beta"),
        ("deceptive-evolvability", {"mu_1": ()}, "mu_1"),
        ("deceptive-evolvability", {"mu_2": (1.0, 2.0, 3.0)}, "mu_2"),
    ],
)
def test_invalid_options_are_refused_naming_the_field(env, options, field):
    with pytest.raises(ValidationError, match=field):
        components("envs")[env](**options)
    with pytest.raises(ValidationError, match=f"(?s)env.*{field}"):
        Experiment.model_validate({**load_raw(f"{env}-map-elites"), "env": {"name": env, **options}})


@pytest.mark.parametrize("env", ["archimedean-spiral", "deceptive-evolvability", "ssf"])
def test_each_task_s_preset_validates_with_map_elites_over_its_measures(env):
    experiment = Experiment.model_validate(load_raw(f"{env}-map-elites"))
    assert experiment.env.name == env and experiment.scorer.name == "function"
    task = experiment.env.build()
    assert len(experiment.archive.cells) == len(task.measure_bounds[0])
