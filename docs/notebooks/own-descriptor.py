# ---
# jupyter:
#   jupytext:
#     formats: py:percent
#   kernelspec:
#     display_name: Python 3
#     language: python
#     name: python3
# ---

# %% [markdown]
# # A descriptor of your own, registered as a plugin
#
# A descriptor is two classes: an equinox module that maps a batch of rollouts to
# descriptors (what runs under `jit`), and a pydantic config that validates its options
# and builds it. A package registers the config under the `qdframe.descriptors` entry
# point, and experiments name it like any of qdframe's own. This notebook writes such
# a package, installs it, and runs an experiment with it.
#
# The descriptor: the share of an episode's valid steps the agent spends in the upper
# half of the maze, and its final `x`. Two paths that end at one point but take the
# maze's upper or lower corridor get different niches.

# %%
import importlib
import subprocess
import sys
import tempfile
import textwrap
from pathlib import Path

# %% [markdown]
# The package: a module with the two classes, and a `pyproject.toml` whose entry point
# names the config.

# %%
source = Path(tempfile.mkdtemp()) / "upper-half"
(source / "upper_half").mkdir(parents=True)
_ = (source / "upper_half" / "__init__.py").write_text("")
_ = (source / "upper_half" / "descriptor.py").write_text(
    textwrap.dedent(
        '''
        """The upper-half descriptor: the share of valid steps with y > 0, and the final x."""

        from typing import Literal

        import jax.numpy as jnp
        from jaxtyping import Array, Float

        from qdframe.config import DescriptorConfig
        from qdframe.descriptors import AbstractFixedDescriptor
        from qdframe.protocols import Env
        from qdframe.spaces import Box
        from qdframe.types import Key, Keys, Rollout


        class UpperHalf(AbstractFixedDescriptor):
            """Per policy: the share of its valid steps above y = 0, and its final x (first repeat)."""

            space: Box

            def __call__(self, state: None, rollout: Rollout, *, keys: Keys) -> Float[Array, "batch 2"]:
                position = rollout.extras["position"]  # (rollouts, time, 2)
                valid = rollout.mask.astype(position.dtype)
                above = jnp.sum(valid * (position[:, :, 1] > 0), axis=1) / jnp.sum(valid, axis=1)
                last = jnp.sum(valid, axis=1).astype(jnp.int32) - 1
                final_x = jnp.take_along_axis(position[:, :, 0], last[:, None], axis=1)[:, 0]
                both = jnp.stack([rollout.per_policy(above), rollout.per_policy(final_x)], axis=1)
                return jnp.clip(both, self.space.lower[None, :], self.space.upper[None, :])


        class UpperHalfConfig(DescriptorConfig):
            """Share of valid steps in the upper half (y > 0), and the final x."""

            name: Literal["upper-half"] = "upper-half"

            @property
            def needs(self) -> tuple[str, ...]:
                return ("position",)

            def build(self, env: Env, *, key: Key) -> UpperHalf:
                low, high = env.facts.position_bounds
                return UpperHalf(space=Box(jnp.asarray([0.0, low[0]]), jnp.asarray([1.0, high[0]])))
        '''
    )
)
_ = (source / "pyproject.toml").write_text(
    textwrap.dedent(
        """
        [build-system]
        requires = ["setuptools>=61"]
        build-backend = "setuptools.build_meta"

        [project]
        name = "upper-half"
        version = "0.1.0"
        dependencies = ["qdframe"]

        [project.entry-points."qdframe.descriptors"]
        upper-half = "upper_half.descriptor:UpperHalfConfig"

        [tool.setuptools]
        packages = ["upper_half"]
        """
    )
)

# %% [markdown]
# Installing it is what makes it a plugin: `pip install` records the entry point, and
# qdframe's registry reads the entry points. (Here it goes into a folder put on the
# path, so that the notebook leaves your environment as it was.)

# %%
target = source.parent / "site-packages"
subprocess.run(
    [sys.executable, "-m", "pip", "install", "--quiet", "--no-deps", "--no-build-isolation"]
    + ["--target", str(target), str(source)],
    check=True,
)
sys.path.insert(0, str(target))
importlib.invalidate_caches()

from qdframe.core.registry import components

components.cache_clear()  # the registry read the entry points once already; read them again
print(sorted(components("descriptors")))

# %% [markdown]
# An experiment names it like any descriptor. Validation checks what it reads:
# `upper-half` needs the `position` extra, which Point-Maze records.

# %%
from qdframe import Experiment
from qdframe.app.sources import load_raw

raw = load_raw("pointmaze-custom") | {
    "descriptor": {"name": "upper-half"},
    "archive": {"name": "grid", "cells": [10, 20]},
    "generations": 60,
    "batch_size": 64,
    "log_every": 20,
}
experiment = Experiment.model_validate(raw)
result = experiment.run(progress=False)
print(f"best fitness {result.best_fitness:.2f}, coverage {result.metrics['coverage'][-1]:.1%}")

# %% [markdown]
# Its archive, as a table: every niche holds the best elite for one share of time
# spent above the middle and one final `x`.

# %%
from qdframe.engine.archive_table import archive_table

elites = archive_table(result.state.archive)
elites.rename(columns={"descriptor_0": "share above y = 0", "descriptor_1": "final x"}).head()

# %%
axes = elites.plot.scatter(x="descriptor_0", y="descriptor_1", c="fitness", colormap="magma", s=14)
_ = axes.set(xlabel="share of steps above y = 0", ylabel="final x", title="upper-half archive")

# %% [markdown]
# On a task of another kind it is refused before anything compiles, naming what fits:
# the black-box sphere has no episodes, and so no positions to read.

# %%
from pydantic import ValidationError

try:
    Experiment.model_validate(
        {"env": {"name": "sphere"}, "scorer": {"name": "function"}, "descriptor": {"name": "upper-half"}}
    )
except ValidationError as error:
    print(str(error).splitlines()[0])
    print(str(error).splitlines()[1][:200])
