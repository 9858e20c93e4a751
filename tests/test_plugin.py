"""The example plugin (plugins/qdframe-example): a separately installed descriptor.

The plugin is installed with pip into a temporary directory that is put on
``PYTHONPATH`` of a ``python -m qdframe`` subprocess, so its entry point is
found by ``importlib.metadata`` exactly as an installed third-party package's
would be; without that directory the same run must be refused at validation.
"""

from __future__ import annotations

import csv
import importlib
import json
import os
import shutil
import subprocess
import sys
from importlib.metadata import entry_points
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from jaxtyping import install_import_hook

from qdframe.core.protocols import Descriptor
from qdframe.core.spaces import Box
from qdframe.core.types import Rollout
from qdframe.envs.point_maze import PointMazeConfig

from helpers import cvt_archive, describe, make_evaluation

PLUGIN = Path(__file__).resolve().parents[1] / "plugins" / "qdframe-example"
TIMEOUT = 600

RUN = [
    "run",
    "pointmaze-custom",
    "--set",
    "descriptor.name=mean-position",
    "--set",
    "generations=4",
    "--set",
    "log_every=2",
    "--set",
    "batch_size=8",
    "--set",
    "archive.centroids=32",
    "--set",
    "archive.samples=2000",
    "--quiet",
]


def _pip_install(source: Path, target: Path, *extra: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "pip", "install", "--no-deps", *extra, "--target", str(target)]
        + [str(source)],
        capture_output=True,
        text=True,
        timeout=TIMEOUT,
    )


@pytest.fixture(scope="module")
def plugin_path(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A directory holding the installed plugin (package and ``.dist-info``)."""
    # pip builds a local directory in place; a copy keeps build/ and *.egg-info out of the tree
    source = tmp_path_factory.mktemp("source") / PLUGIN.name
    skip = shutil.ignore_patterns("build", "*.egg-info", "__pycache__")
    shutil.copytree(PLUGIN, source, ignore=skip)
    target = tmp_path_factory.mktemp("plugin")
    done = _pip_install(source, target, "--no-build-isolation")
    assert done.returncode == 0, f"pip install failed:\n{done.stdout}\n{done.stderr}"
    assert (target / "qdframe_example" / "mean_position.py").is_file()
    return target


def _qdframe(args: list[str], *, cwd: Path, pythonpath: Path | None) -> subprocess.CompletedProcess[str]:
    env = {key: value for key, value in os.environ.items() if key != "PYTHONPATH"}
    if pythonpath is not None:
        env["PYTHONPATH"] = str(pythonpath)
    return subprocess.run(
        [sys.executable, "-m", "qdframe", *args],
        cwd=cwd,
        env=env,
        capture_output=True,
        text=True,
        timeout=TIMEOUT,
    )


def _listed(output: str, group: str) -> list[str]:
    """The component names printed under ``group:`` by ``qdframe list``."""
    names: list[str] = []
    inside = False
    for line in output.splitlines():
        if not line.startswith(" "):
            inside = line == f"{group}:"
        elif inside and line.strip():
            names.append(line.split()[0])
    return names


def test_mean_position_averages_valid_steps_and_repeats(monkeypatch: pytest.MonkeyPatch) -> None:
    """The descriptor itself, imported from the plugin's source under the jaxtyping hook."""
    monkeypatch.syspath_prepend(str(PLUGIN))
    monkeypatch.delitem(sys.modules, "qdframe_example.mean_position", raising=False)
    monkeypatch.delitem(sys.modules, "qdframe_example", raising=False)
    with install_import_hook("qdframe_example", "beartype.beartype"):
        module = importlib.import_module("qdframe_example.mean_position")
    env = PointMazeConfig(episode_length=3).build()
    descriptor = module.MeanPositionConfig().build(env, key=jax.random.key(0))
    assert isinstance(descriptor, Descriptor)
    assert descriptor.size == 2 and isinstance(descriptor.space, Box) and not descriptor.learned
    np.testing.assert_array_equal(descriptor.space.lower, [-1.0, -1.0])
    np.testing.assert_array_equal(descriptor.space.upper, [1.0, 1.0])

    # two policies rolled out twice each (policy-major rows), three steps
    position = jnp.asarray(
        [
            [[0.2, 0.4], [0.4, 0.8], [9.0, 9.0]],  # last step invalid: mean (0.3, 0.6)
            [[0.1, 0.0], [0.2, 0.0], [0.3, 0.0]],  # mean (0.2, 0.0)
            [[-3.0, 0.5], [-3.0, 0.5], [-3.0, 0.5]],  # outside the bounds
            [[-3.0, 0.5], [5.0, 5.0], [5.0, 5.0]],  # only the first step valid
        ]
    )
    mask = jnp.asarray([[True, True, False], [True, True, True], [True, True, True], [True, False, False]])
    batch, time = mask.shape
    rollout = Rollout(
        observations=jnp.zeros((batch, time, env.observation_size)),
        actions=jnp.zeros((batch, time, env.action_size)),
        rewards=jnp.zeros((batch, time)),
        dones=jnp.zeros((batch, time), dtype=bool),
        mask=mask,
        final_observations=jnp.zeros((batch, env.observation_size)),
        extras={"position": position},
        repeats=2,
    )
    assert descriptor.features(rollout) == {}
    state = descriptor.init({}, key=jax.random.key(1))
    values = describe(descriptor, rollout, state)
    np.testing.assert_allclose(values, [[0.25, 0.3], [-1.0, 0.5]], rtol=1e-6)
    archive = cvt_archive(jnp.eye(2), {"w": jnp.zeros(1)})
    state, changed = descriptor.update(
        state,
        archive,
        make_evaluation({}, rollout),
        generation=jnp.ones((), jnp.int32),
        key=jax.random.key(3),
    )
    assert state is None and not changed


@pytest.mark.slow
def test_installed_plugin_is_listed_and_runs(plugin_path: Path, tmp_path: Path) -> None:
    listing = _qdframe(["list"], cwd=tmp_path, pythonpath=plugin_path)
    assert listing.returncode == 0, listing.stderr
    assert "mean-position" in _listed(listing.stdout, "descriptors"), listing.stdout

    out = tmp_path / "run"
    done = _qdframe([*RUN, "--out", str(out)], cwd=tmp_path, pythonpath=plugin_path)
    assert done.returncode == 0, f"{done.stdout}\n{done.stderr}"
    with (out / "metrics.csv").open(newline="") as file:
        rows = list(csv.DictReader(file))
    assert [int(row["generation"]) for row in rows] == [1, 2, 3, 4]
    assert all(np.isfinite(float(row["max_fitness"])) for row in rows)
    config = json.loads((out / "config.json").read_text())
    assert config["descriptor"]["name"] == "mean-position"


@pytest.mark.slow
def test_run_without_plugin_fails_validation(tmp_path: Path) -> None:
    if any(point.name == "mean-position" for point in entry_points(group="qdframe.descriptors")):
        pytest.skip("mean-position is installed in this environment itself")
    out = tmp_path / "run"
    done = _qdframe([*RUN, "--out", str(out)], cwd=tmp_path, pythonpath=None)
    assert done.returncode != 0
    assert "invalid experiment" in done.stderr, done.stderr
    assert "descriptor" in done.stderr
    assert "mean-position" in done.stderr
    for known in ("occupancy", "last-position", "snapshots", "random"):
        assert known in done.stderr, done.stderr
    assert not (out / "metrics.csv").exists()


@pytest.mark.slow
def test_a_plugin_that_fails_to_load_is_skipped_with_a_warning_naming_it(tmp_path: Path) -> None:
    """Its import error must not take ``import qdframe`` or the other components with it."""
    (tmp_path / "broken_plugin.py").write_text(
        "raise ImportError('a dependency of broken_plugin is missing')\n"
    )
    info = tmp_path / "broken_plugin-0.1.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: broken-plugin\nVersion: 0.1\n")
    (info / "entry_points.txt").write_text("[qdframe.descriptors]\nbroken = broken_plugin:BrokenConfig\n")
    listing = _qdframe(["list"], cwd=tmp_path, pythonpath=tmp_path)
    assert listing.returncode == 0, listing.stderr
    assert "skipping the descriptor 'broken' (broken_plugin:BrokenConfig)" in listing.stderr
    assert "a dependency of broken_plugin is missing" in listing.stderr
    assert {"occupancy", "last-position"} <= set(_listed(listing.stdout, "descriptors"))
