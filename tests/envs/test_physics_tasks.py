"""The Brax tasks: walls that really stop the ant, the no-jump rows, feet contacts, one run each."""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from qdframe.app.cli import main
from qdframe.core.types import policy_keys, population_size
from qdframe.descriptors.foot_contact import FootContactConfig
from qdframe.envs._brax_task import brax_numerics
from qdframe.envs.ant_maze import AntMazeConfig, AntMazeNoJumpConfig
from qdframe.envs.ant_trap import AntTrapConfig
from qdframe.envs.walker2d import Walker2DConfig
from qdframe.policies.mlp import MLPConfig
from qdframe.scorers.rollout import RolloutScorerConfig

from helpers import describe

pytestmark = pytest.mark.brax


def drive(env, x, y, speed, steps=60, n=4):
    """Torso positions of ``n`` ants started at ``(x, y)`` moving at ``speed`` along +x, legs idle."""

    def episode(key):
        state = env.reset(key)
        q = state.pipeline_state.q.at[0].set(x).at[1].set(y)
        qd = state.pipeline_state.qd.at[0].set(speed)
        with brax_numerics():
            state = state.replace(pipeline_state=env.inner.pipeline_init(q, qd))

        def step(state, _):
            state = env.step(state, jnp.zeros(env.action_size))
            return state, state.pipeline_state.x.pos[0]

        return jax.lax.scan(step, state, length=steps)[1]

    return np.asarray(jax.jit(jax.vmap(episode))(jax.random.split(jax.random.key(0), n)))


def test_the_trap_stops_a_torso_driven_at_its_far_wall():
    # The far wall's face is at x = 11.5; the torso (radius 0.25) must stay before it.
    trapped = drive(AntTrapConfig().build(), 8.0, 0.0, 10.0)
    free = drive(AntTrapConfig(walls=False).build(), 8.0, 0.0, 10.0)
    assert np.all(np.isfinite(trapped))
    assert trapped[..., 0].max() < 11.5
    assert free[..., 0].max() > 12.5


def test_the_maze_walls_stop_the_torso():
    # The inner wall at x = 20 spans y in [-5, 20]; its face is at x = 19.5.
    walled = drive(AntMazeConfig().build(), 17.0, 0.0, 10.0)
    open_floor = drive(AntMazeConfig(walls=False).build(), 17.0, 0.0, 10.0)
    assert walled[..., 0].max() < 19.5
    assert open_floor[..., 0].max() > 20.5


def wall_tops(env) -> np.ndarray:
    """Top height of every wall geom: the capsule's axis height plus its radius."""
    names = env.inner.sys.mj_model.names
    model = env.inner.sys.mj_model
    tops = []
    for geom in range(model.ngeom):
        start = model.name_geomadr[geom]
        name = names[start : names.index(b"\0", start)].decode()
        if name.startswith("wall_"):
            tops.append(model.geom_pos[geom][2] + model.geom_size[geom][0])
    return np.asarray(tops)


def test_the_nojump_walls_are_twice_as_high():
    single, double = AntMazeConfig().build(), AntMazeNoJumpConfig().build()
    assert wall_tops(double).size == 2 * wall_tops(single).size == 14
    assert wall_tops(single).max() == pytest.approx(1.0)
    assert wall_tops(double).max() == pytest.approx(2.0)
    assert single.observation_size == double.observation_size == 29


def test_walker_foot_contacts_lie_in_the_unit_interval_and_follow_the_gait(key):
    env = Walker2DConfig(episode_length=120).build()
    descriptor = FootContactConfig().build(env, key=key)
    population = eqx.filter_vmap(MLPConfig(hidden=(32, 32)).build(env))(jax.random.split(key, 8))
    _, rollout = eqx.filter_jit(RolloutScorerConfig().build(env, key=key))(
        population, keys=policy_keys(key, population_size(population))
    )
    contacts = np.asarray(describe(descriptor, rollout))
    assert contacts.shape == (8, 2)
    assert np.all((contacts >= 0.0) & (contacts <= 1.0))
    # Different random policies walk (and fall) differently.
    assert np.ptp(contacts, axis=0).max() > 0.1
    feet = np.asarray(rollout.extras["feet"])
    assert set(np.unique(feet)) <= {0.0, 1.0} and feet.max() == 1.0


def test_ant_maze_fitness_is_minus_the_final_distance_and_rewards_stay_per_step(key):
    env = AntMazeNoJumpConfig(episode_length=5).build()
    state = jax.jit(env.reset)(key)
    after = jax.jit(env.step)(state, jnp.zeros(env.action_size))
    position = np.asarray(after.info["position"])
    assert float(after.reward) == pytest.approx(-np.linalg.norm(position - np.array([35.0, 0.0])), rel=1e-5)
    assert env.observation_size == after.obs.shape[0]
    np.testing.assert_allclose(after.obs[:2], (position - 17.5) / 22.5, rtol=1e-5)


@pytest.mark.heavy
def test_the_mjx_pipeline_steps_the_walled_ant():
    positions = drive(AntTrapConfig(backend="mjx").build(), 0.0, 0.0, 0.0, steps=20, n=2)
    assert np.all(np.isfinite(positions))


@pytest.mark.heavy
@pytest.mark.parametrize(
    "preset", ["walker2d-smoke", "ant-trap-smoke", "ant-maze-smoke", "ant-maze-nojump-smoke"]
)
def test_each_smoke_preset_runs_end_to_end(preset, tmp_path):
    assert main(["run", preset, "--out", str(tmp_path), "--quiet"]) == 0
    rows = (tmp_path / "metrics.csv").read_text().splitlines()
    assert len(rows) == 11
    pictures = {"archive.png"} if preset == "walker2d-smoke" else {"archive.png", "arena.png"}
    assert pictures <= {path.name for path in tmp_path.iterdir()}
